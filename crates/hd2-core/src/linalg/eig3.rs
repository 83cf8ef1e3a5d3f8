//! The smallest eigenvalue of a symmetric 3 × 3 matrix in closed form.

/// Smallest eigenvalue of a symmetric 3 × 3 matrix in closed form (Smith, CACM 1961: the
/// trigonometric solution of the characteristic cubic), several times faster than an
/// iterative decomposition. Absolute accuracy a few `ε · λ_max` (right for a threshold test
/// on `σ_min² = λ_min`). Where the two smallest eigenvalues nearly coincide (`r → 1`, where
/// `acos` loses half the digits) it falls back to nalgebra's iterative solver.
pub(crate) fn symmetric3_min_eigenvalue(m: &nalgebra::Matrix3<f64>) -> f64 {
    let p1 = m[(0, 1)] * m[(0, 1)] + m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)];
    let q = (m[(0, 0)] + m[(1, 1)] + m[(2, 2)]) / 3.0;
    let (d0, d1, d2) = (m[(0, 0)] - q, m[(1, 1)] - q, m[(2, 2)] - q);
    let p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
    if p2 <= f64::MIN_POSITIVE {
        return q; // a multiple of the identity
    }
    let p = (p2 / 6.0).sqrt();
    // det((A − qI)/p) / 2, clamped against round-off.
    let b = (m - nalgebra::Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    if r > 1.0 - 1e-4 {
        return m.symmetric_eigenvalues().min();
    }
    let phi = r.acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

/// `true` when the symmetric positive semidefinite 3 × 3 `m` provably has
/// `√max(symmetric3_min_eigenvalue(m), 0) ≥ √threshold`, without computing the eigenvalue:
/// `λ_min ≥ 4 det m / (tr m)²` (the other two eigenvalues multiply to at most `(tr/2)²`), and
/// the bound must clear `threshold` by `1e-8 tr`, far above the rounding of the determinant and
/// of the closed form (a few `ε tr`). `false` means "not proven", never "below".
pub(crate) fn min_eigenvalue_clearly_above(m: &nalgebra::Matrix3<f64>, threshold: f64) -> bool {
    let tr = m.trace();
    tr > 0.0 && 4.0 * m.determinant() / (tr * tr) >= threshold + 1e-8 * tr
}
