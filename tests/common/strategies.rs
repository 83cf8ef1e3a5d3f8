//! proptest generators and the curated edge cases, in one place.

use std::f64::consts::PI;

use nalgebra::{DVector, Matrix3, Vector3};
use proptest::prelude::*;

/// Rotation angles the series/closed-form switches and the π branch care about.
pub const CURATED_ANGLES: &[f64] = &[
    0.0,
    1e-12,
    1e-8,
    1e-4,
    0.25 * (1.0 - 1e-12),
    0.25,
    0.5 * (1.0 - 1e-12),
    0.5,
    1.0,
    PI / 2.0,
    3.0,
    PI - 1e-3,
    PI - 1e-6,
    PI - 1e-9,
    PI,
];

/// Translation magnitudes: none, unit, large.
pub const CURATED_SCALES: &[f64] = &[0.0, 1.0, 100.0];

/// Directions for the curated cases: axes, a diagonal, and an arbitrary one.
pub fn curated_axes() -> Vec<Vector3<f64>> {
    vec![
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, 1.0, 1.0).normalize(),
        Vector3::new(-0.3, 0.8, 0.52).normalize(),
    ]
}

/// Every curated tangent vector of dimension `dim` (3: rotation vectors, 6: twists).
pub fn curated_tangents(dim: usize) -> Vec<DVector<f64>> {
    let mut out = Vec::new();
    let lin = Vector3::new(0.6, -0.7, 0.4);
    for axis in curated_axes() {
        for &angle in CURATED_ANGLES {
            let w = axis * angle;
            if dim == 3 {
                out.push(DVector::from_column_slice(w.as_slice()));
            } else {
                for &s in CURATED_SCALES {
                    let v = lin * s;
                    out.push(DVector::from_vec(vec![w.x, w.y, w.z, v.x, v.y, v.z]));
                }
            }
        }
    }
    out
}

/// Half turns built exactly as `2aaᵀ − I` (not through `exp`, whose `sin π ≠ 0`).
pub fn exact_half_turns() -> Vec<Matrix3<f64>> {
    curated_axes()
        .into_iter()
        .map(|a| a * a.transpose() * 2.0 - Matrix3::identity())
        .collect()
}

/// A unit direction.
pub fn direction() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z))
        .prop_filter("non-degenerate direction", |v| v.norm() > 1e-3)
        .prop_map(|v| v.normalize())
}

/// An angle in `[0, max]`, with extra weight on the curated values not above `max`.
pub fn angle(max: f64) -> impl Strategy<Value = f64> {
    let curated: Vec<f64> = CURATED_ANGLES
        .iter()
        .copied()
        .filter(|&a| a <= max)
        .collect();
    prop_oneof![3 => 0.0..=max, 1 => proptest::sample::select(curated)]
}

/// A tangent vector of dimension `dim` with rotation angle in `[0, max_angle]` and
/// translation up to `max_trans` (with a chance of a large one).
pub fn tangent(dim: usize, max_angle: f64) -> impl Strategy<Value = DVector<f64>> {
    (
        direction(),
        angle(max_angle),
        direction(),
        prop_oneof![0.0..2.0f64, Just(100.0)],
    )
        .prop_map(move |(axis, th, dir, s)| {
            let w = axis * th;
            if dim == 3 {
                DVector::from_column_slice(w.as_slice())
            } else {
                let v = dir * s;
                DVector::from_vec(vec![w.x, w.y, w.z, v.x, v.y, v.z])
            }
        })
}

/// A rotation matrix from a random unit quaternion (covers SO(3) without going through exp).
pub fn rotation_matrix() -> impl Strategy<Value = Matrix3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-degenerate quaternion", |(a, b, c, d)| {
            a * a + b * b + c * c + d * d > 1e-2
        })
        .prop_map(|(w, x, y, z)| {
            let q =
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            *q.to_rotation_matrix().matrix()
        })
}

// ---------------------------------------------------------------------------------------------
// Serial arms.

use hd2::arm::{ArmModel, DhConvention, DhRow, JointKind};

/// One random DH row: α, θ ∈ [−π, π], a, d ∈ [−1, 1], 30 % prismatic.
pub fn dh_row() -> impl Strategy<Value = DhRow> {
    (
        -PI..PI,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -PI..PI,
        proptest::bool::weighted(0.3),
        any::<bool>(),
    )
        .prop_map(|(alpha, a, d, theta, prismatic, active)| DhRow {
            alpha,
            a,
            d,
            theta,
            kind: if prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            active,
            limits: None,
            name: None,
        })
}

/// A random DH table of 1–10 rows and a convention.
pub fn dh_table() -> impl Strategy<Value = (Vec<DhRow>, DhConvention)> {
    (
        proptest::collection::vec(dh_row(), 1..=10),
        prop_oneof![Just(DhConvention::Standard), Just(DhConvention::Modified)],
    )
}

/// A random arm and a joint vector for it (revolute in [−π, π], prismatic in [−1, 1]).
pub fn arm_and_q() -> impl Strategy<Value = (ArmModel, Vec<f64>)> {
    dh_table().prop_flat_map(|(rows, conv)| {
        let arm = ArmModel::from_dh("random", &rows, conv, None).expect("finite rows");
        let qs: Vec<_> = rows
            .iter()
            .map(|r| match r.kind {
                JointKind::Revolute => (-PI..PI).boxed(),
                JointKind::Prismatic => (-1.0..1.0f64).boxed(),
                JointKind::Spherical => unreachable!("dh_table draws revolute and prismatic rows"),
            })
            .collect();
        (Just(arm), qs)
    })
}
