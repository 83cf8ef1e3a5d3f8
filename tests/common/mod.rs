//! Shared support for the top-level test suites: a dynamic adapter over the Lie groups (so one
//! identity suite runs over every group) and the proptest generators.
#![allow(dead_code)]

pub mod group;
pub mod strategies;

use nalgebra::DMatrix;

/// Largest absolute entry of `a − b`.
pub fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax()
}

pub mod k_chain;

/// The whole table of a workspace sweep of `grid` × `dirs` (threshold 20, no size limit),
/// through the one public entry, [`hd2::workspace::SweepPlan::run`].
pub fn sweep(
    dev: &hd2::device::DeviceModel,
    grid: &hd2::workspace::Grid,
    dirs: &[nalgebra::Vector3<f64>],
) -> Vec<hd2::workspace::PoseMeasures> {
    use hd2::workspace::{Collect, Directions, SweepPlan};
    let plan = SweepPlan::new(dev, *grid, &Directions::Axes(dirs.to_vec()), 20.0, true).unwrap();
    let mut table = Collect::default();
    plan.run(&mut table).unwrap().expect("not stopped");
    table.poses
}
