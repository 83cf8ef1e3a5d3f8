//! Workspace sweeps: a grid of handle points × a set of handle-axis directions; at each pose the
//! inverse kinematics of every arm, the closure check, the device measures (dimensionless with
//! the length scale), the paper's three measures and the singularity class. Parallel over all
//! cores with rayon, one device data per worker.

mod dynamics;
mod evaluator;
mod grid;
mod plan;
mod summary;
mod sweeps;
mod tolerance;

pub use dynamics::*;
pub use evaluator::*;
pub use grid::*;
pub use plan::*;
pub use summary::*;
pub use sweeps::*;
pub use tolerance::*;

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::arm::{ArmModel, DhConvention, DhRow};
    use crate::device::{DeviceModel, handle_rotation};
    use crate::lie::Se3;

    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// The reach bound holds at random configurations of random revolute arms, and is attained
    /// by a stretched planar arm (it is not vacuous).
    #[test]
    fn reach_bound_bounds_the_last_joint_origin() {
        let mut s = 7u64;
        for conv in [DhConvention::Standard, DhConvention::Modified] {
            for _ in 0..20 {
                let rows: Vec<DhRow> = (0..5)
                    .map(|_| {
                        DhRow::revolute(
                            3.0 * lcg(&mut s),
                            lcg(&mut s),
                            lcg(&mut s),
                            3.0 * lcg(&mut s),
                        )
                    })
                    .collect();
                let arm = ArmModel::from_dh("r", &rows, conv, None).unwrap();
                let r = reach_bound(&arm).unwrap();
                for _ in 0..200 {
                    let q: Vec<f64> = (0..5).map(|_| 3.2 * lcg(&mut s)).collect();
                    let o = (arm.forward(&q).unwrap() * arm.tip().inverse())
                        .translation()
                        .norm();
                    assert!(o <= r * (1.0 + 1e-12), "{o} > {r}");
                }
            }
        }
        let planar = [
            DhRow::revolute(0.0, 1.0, 0.0, 0.0),
            DhRow::revolute(0.0, 0.5, 0.0, 0.0),
        ];
        let arm = ArmModel::from_dh("2R", &planar, DhConvention::Modified, None).unwrap();
        // Modified DH: joint origins at x = 1 and 1 + 0.5 along the stretched arm: attained.
        assert!((reach_bound(&arm).unwrap() - 1.5).abs() < 1e-15);
        let o = (arm.forward(&[0.0, 0.0]).unwrap() * arm.tip().inverse())
            .translation()
            .norm();
        assert!((o - 1.5).abs() < 1e-15);
    }

    /// Every pose the reach test rejects is one that full inverse kinematics cannot reach.
    #[test]
    fn reach_rejections_are_unreachable() {
        let dev = DeviceModel::hd2().unwrap();
        let c = *dev.home_handle().unwrap().unwrap().translation();
        let g = Grid::new(c - Vector3::repeat(0.5), c + Vector3::repeat(0.5), 0.1).unwrap();
        let mut ev = Evaluator::new(&dev);
        let mut rejected = 0;
        for i in 0..g.len() {
            let p = g.point(i);
            let h = Se3::new(handle_rotation(&Vector3::y(), 0.0).unwrap(), p);
            let out = dev.arms.iter().enumerate().any(|(k, a)| {
                let t = a.base.inverse() * h * a.handle.inverse();
                (t * a.arm.tip().inverse()).translation().norm()
                    > ev.reach[k].unwrap() * (1.0 + 1e-9)
            });
            if out {
                rejected += 1;
                assert!(!ev.evaluate(&p, &Vector3::y(), None).unwrap().reachable);
                assert!(dev.inverse(&p, &Vector3::y(), 0.0, None).is_err(), "{p:?}");
            }
        }
        assert!(rejected > 100, "{rejected}");
    }
}
