//! The C ABI's servo step against the Rust one, side by side in one run (issue 24: the C step
//! costs at most 1.1× the Rust step). The same lap of consistent encoder readings as
//! `benches/device.rs`'s `hd2_servo_step` (the device's IK around a 3 cm circle, 0.2 mm per
//! cycle); the Rust side reads the pose as the C side writes it (row-major 4 × 4) and the
//! torques. Each is measured twice, interleaved (rust, c, rust, c), so drift shows.

use std::ffi::CString;
use std::hint::black_box;
use std::ptr::{null, null_mut};

use criterion::{Criterion, criterion_group, criterion_main};
use hd2_c::*;
use hd2_core::device::{DeviceModel, Servo};
use hd2_core::lie::Wrench;
use nalgebra::Vector3;

fn lap(dev: &DeviceModel) -> Vec<Vec<f64>> {
    let c0 = *dev.home_handle().unwrap().unwrap().translation();
    let axis = dev.home_axis().unwrap().unwrap();
    let mut g = dev.home().unwrap().to_vec();
    (0..942)
        .map(|i| {
            let t = f64::from(i) * std::f64::consts::TAU / 942.0;
            let p = c0 + 0.03 * Vector3::new(t.cos() - 1.0, t.sin(), 0.0);
            let st = dev.inverse(&p, &axis, 0.0, Some(&g)).unwrap();
            g = st.q.clone();
            dev.active_values(&st.q).unwrap()
        })
        .collect()
}

fn bench_c_step(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let lap = lap(&dev);
    let wv = [0.01, 0.0, 0.02, 1.0, -0.5, 2.0];
    let w = Wrench::new(Vector3::new(0.01, 0.0, 0.02), Vector3::new(1.0, -0.5, 2.0));
    let mut rust = Servo::new(dev, None).unwrap();
    let name = CString::new("hd2").unwrap();
    let (mut d, mut s) = (null_mut(), null_mut());
    // SAFETY: valid pointers; the handles live to the end of the function.
    unsafe {
        assert_eq!(hd2_device_preset(name.as_ptr(), &mut d), hd2_status::HD2_OK);
        assert_eq!(hd2_servo_new(d, null(), &mut s), hd2_status::HD2_OK);
    }
    let (mut kr, mut kc) = (0usize, 0usize);
    let (mut pose, mut tau) = ([0.0; 16], [0.0; 6]);
    let mut g = c.benchmark_group("servo_step");
    for round in ["", "_again"] {
        g.bench_function(format!("rust{round}"), |b| {
            b.iter(|| {
                kr = (kr + 1) % lap.len();
                let st = rust.step(black_box(&lap[kr]), black_box(&w)).unwrap();
                let m = st.handle_pose.to_matrix();
                for (i, p) in pose.iter_mut().enumerate() {
                    *p = m[(i / 4, i % 4)];
                }
                tau.copy_from_slice(rust.torques());
                black_box((&pose, &tau));
            })
        });
        g.bench_function(format!("c_abi{round}"), |b| {
            b.iter(|| {
                kc = (kc + 1) % lap.len();
                // SAFETY: a live servo and buffers of the stated sizes.
                let st = unsafe {
                    hd2_servo_step(
                        s,
                        black_box(lap[kc].as_ptr()),
                        black_box(wv.as_ptr()),
                        pose.as_mut_ptr(),
                        tau.as_mut_ptr(),
                    )
                };
                assert_eq!(st, hd2_status::HD2_OK);
                black_box((&pose, &tau));
            })
        });
    }
    g.finish();
    // SAFETY: made above, freed once.
    unsafe {
        hd2_servo_free(s);
        hd2_device_free(d);
    }
}

criterion_group!(benches, bench_c_step);
criterion_main!(benches);
