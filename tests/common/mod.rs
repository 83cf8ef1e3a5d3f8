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
