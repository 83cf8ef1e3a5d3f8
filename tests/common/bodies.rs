//! Shared by the dynamics tests: a deterministic stream, physical random bodies and the HD²
//! with a body on every joint and a rotor on every motor.

#![allow(dead_code)]

use hd2::device::DeviceModel;
use hd2::lie::{Inertia, So3};
use nalgebra::{Matrix3, Vector3};

/// A deterministic pseudo-random stream in [−1, 1).
pub struct Stream(pub u64);
impl Stream {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    pub fn vec3(&mut self, s: f64) -> Vector3<f64> {
        Vector3::new(self.next() * s, self.next() * s, self.next() * s)
    }
}

/// A physical body: a turned box of random half-extents, its centre at `com`.
pub fn body(r: &mut Stream, com: Vector3<f64>) -> Inertia {
    let m = 0.05 + 0.3 * r.next().abs();
    let e = r.vec3(0.05).abs() + Vector3::repeat(0.005);
    let d = Vector3::new(
        e.y * e.y + e.z * e.z,
        e.x * e.x + e.z * e.z,
        e.x * e.x + e.y * e.y,
    ) * (m / 3.0);
    let rot = So3::exp(&r.vec3(2.0));
    let i = rot.matrix() * Matrix3::from_diagonal(&d) * rot.matrix().transpose();
    Inertia::new(m, com, i, "random body").unwrap()
}

/// The HD² with a random body on every joint and a rotor on every motor. With `on_axis`, the
/// last joint's bodies (what the handle spin turns) have their centres on that joint's axis,
/// so gravity does no work on the spin.
pub fn hd2_with_bodies(seed: u64, on_axis: bool) -> DeviceModel {
    let dev = DeviceModel::hd2().unwrap();
    let mut r = Stream(seed);
    let arms = dev
        .arms()
        .iter()
        .map(|da| {
            let mut da = da.clone();
            let n = da.arm.joint_count();
            let bodies: Vec<Inertia> = (0..n)
                .map(|i| {
                    let com = if on_axis && i == n - 1 {
                        da.arm.joints()[i].axis * (0.04 * r.next())
                    } else {
                        r.vec3(0.08)
                    };
                    body(&mut r, com)
                })
                .collect();
            let rotors: Vec<f64> = da
                .arm
                .joints()
                .iter()
                .map(|j| {
                    if j.active {
                        1e-5 * (1.0 + r.next().abs()) * 100.0
                    } else {
                        0.0
                    }
                })
                .collect();
            da.arm = da
                .arm
                .clone()
                .with_inertias(bodies)
                .unwrap()
                .with_armature(rotors)
                .unwrap();
            da
        })
        .collect();
    DeviceModel::new(dev.name(), arms, Some(dev.length_scale()))
        .unwrap()
        .with_home(dev.home().unwrap().to_vec())
        .unwrap()
}
