//! Small dense linear algebra that works in preallocated buffers, for the per-cycle device
//! update: Householder QR with column pivoting (rank-revealing), applying `Qᵀ`, forming
//! selected columns of `Q`, and least-squares back-substitution. nalgebra's decompositions
//! allocate their results; these write into storage owned by the caller, so a haptic loop
//! never touches the heap.
//!
//! Every kernel works on the top-left `m × n` block of a column-major `DMatrix` buffer that
//! may be larger (its leading dimension is the buffer's row count), so one buffer serves
//! every rank the configuration produces.

/// Relative tolerance of the rank decisions in the per-cycle QR.
pub(crate) const RANK_TOL: f64 = 1e-10;

mod eig3;
mod qr;
mod solve;
mod svd;
#[cfg(test)]
mod tests;

pub(crate) use eig3::*;
pub(crate) use qr::*;
pub(crate) use solve::*;
pub(crate) use svd::*;

/// `max |a_i|` over a slice (0 when empty), as nalgebra's `amax`.
#[inline]
pub(crate) fn abs_max(a: &[f64]) -> f64 {
    a.iter()
        .fold(0.0, |m: f64, x| if x.abs() > m { x.abs() } else { m })
}
