//! Lie-group core: SO(3), SE(3), twists and wrenches.
//!
//! # Conventions
//!
//! <a id="conventions"></a>
//! **Twists are `[ω; v]`, wrenches are `[m; f]`.** A twist (paper Eq. 2–3) stacks the angular
//! velocity `ω` on top of the linear velocity `v`; a wrench stacks the moment `m` on top of the
//! force `f`. With both in these orders the power a wrench delivers on a twist is the plain dot
//! product `wᵀ t = m·ω + f·v` ([`Wrench::power`]), and the co-adjoint
//! ([`Se3::coadjoint`]) is `Ad(T)⁻ᵀ`. Every 6-vector and every 6×n Jacobian in this crate uses
//! these orders; Pinocchio's `Motion`/`Force` use `[v; ω]`/`[f; m]` instead, so swap the 3×3
//! blocks when comparing.
//!
//! A rigid transform `T = (R, p)` maps points of its *source* frame to its *target* frame:
//! `x_target = R x_source + p`. Name transforms `target_from_source`, so that compositions
//! check by eye: `world_from_handle * handle_from_tip = world_from_tip`.
//!
//! `exp` maps a twist to the transform obtained by following it for unit time, i.e. the
//! matrix exponential of [`Twist::hat`]; `log` is its inverse on rotation angles in `[0, π]`.
//! Both are closed-form and accurate everywhere: near `θ = 0` the trigonometric coefficients
//! are evaluated by Taylor series (no `0/0` and no cancellation), and `log` goes through a
//! quaternion chosen by the largest diagonal term (Shepperd's method), so it stays exact at
//! `θ = π` and just short of it, where `acos` of the trace loses half the digits.

mod inertia;
mod se3;
mod series;
mod so3;
mod twist;

pub use inertia::Inertia;
pub use se3::Se3;
pub use so3::{So3, skew, try_unskew, unskew};
pub use twist::{Twist, Wrench};

/// `v / |v|` for a direction given by the user (a handle axis, a joint axis, a wall normal),
/// computed without overflow or underflow: `|v|` is taken of `v` scaled by its largest entry,
/// so entries up to `f64::MAX` give the right unit vector (a plain `v.normalize()` turns
/// `|v| > 1.3e154` into zero or NaN). `None` for a non-finite vector or `|v| < 1e-12` (taken as
/// zero, as everywhere in hd2).
///
/// Identity: `|unit_direction(v)| = 1` and `unit_direction(s v) = unit_direction(v)`, `s > 0`.
#[must_use]
pub fn unit_direction(v: &nalgebra::Vector3<f64>) -> Option<nalgebra::Vector3<f64>> {
    if !v.iter().all(|x| x.is_finite()) {
        return None;
    }
    let n = v.norm();
    if n.is_finite() {
        // The ordinary range: exactly `v / |v|`.
        return (n >= 1e-12).then(|| v / n);
    }
    // |v| overflowed: scale first.
    series::axis_angle_scaled(v).map(|(u, _)| u)
}

/// Default tolerance on `max |RᵀR − I|` (and on skew-symmetry) used by the validating
/// constructors. Matrices computed in `f64` from exact rotations pass with a wide margin;
/// matrices rounded to ~9 significant digits do not, by design: use
/// [`So3::from_matrix_with_tolerance`] for those.
pub const DEFAULT_TOLERANCE: f64 = 1e-9;
