//! Trigonometric coefficient functions of the SO(3)/SE(3) exponential, accurate for all
//! angles `θ ≥ 0`: direct formulas away from zero, Taylor series (evaluated by Horner in `θ²`)
//! below a threshold chosen so that both the truncation error and the cancellation error of
//! the direct formula stay near machine precision.

/// Evaluates `Σ c_k x^k` by Horner's rule.
#[inline]
fn horner(x: f64, c: &[f64]) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * x + ck)
}

/// Below this angle the factorial-decaying series are used.
const SERIES_THETA: f64 = 0.5;

/// `sin θ / θ`.
#[inline]
pub(crate) fn sinc(theta: f64) -> f64 {
    if theta < 1e-4 {
        let t2 = theta * theta;
        1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
    } else {
        theta.sin() / theta
    }
}

/// `(1 − cos θ) / θ²`, computed as `sinc(θ/2)² / 2` (no cancellation at any angle).
#[inline]
pub(crate) fn one_minus_cos_over_t2(theta: f64) -> f64 {
    let s = sinc(0.5 * theta);
    0.5 * s * s
}

/// `(θ − sin θ) / θ³ = Σ (−1)^k θ^{2k} / (2k+3)!`.
#[inline]
pub(crate) fn t_minus_sin_over_t3(theta: f64) -> f64 {
    if theta < SERIES_THETA {
        const C: [f64; 7] = [
            1.0 / 6.0,
            -1.0 / 120.0,
            1.0 / 5040.0,
            -1.0 / 362_880.0,
            1.0 / 39_916_800.0,
            -1.0 / 6_227_020_800.0,
            1.0 / 1_307_674_368_000.0,
        ];
        horner(theta * theta, &C)
    } else {
        (theta - theta.sin()) / (theta * theta * theta)
    }
}

/// `(θ² + 2 cos θ − 2) / (2 θ⁴) = Σ (−1)^j θ^{2j} / (2j+4)!`.
#[inline]
pub(crate) fn q_coeff2(theta: f64) -> f64 {
    if theta < SERIES_THETA {
        const C: [f64; 7] = [
            1.0 / 24.0,
            -1.0 / 720.0,
            1.0 / 40_320.0,
            -1.0 / 3_628_800.0,
            1.0 / 479_001_600.0,
            -1.0 / 87_178_291_200.0,
            1.0 / 20_922_789_888_000.0,
        ];
        horner(theta * theta, &C)
    } else {
        let t2 = theta * theta;
        (t2 + 2.0 * theta.cos() - 2.0) / (2.0 * t2 * t2)
    }
}

/// `(2θ − 3 sin θ + θ cos θ) / (2 θ⁵) = Σ (−1)^j (j+1) θ^{2j} / (2j+5)!`.
#[inline]
pub(crate) fn q_coeff3(theta: f64) -> f64 {
    if theta < SERIES_THETA {
        const C: [f64; 7] = [
            1.0 / 120.0,
            -2.0 / 5040.0,
            3.0 / 362_880.0,
            -4.0 / 39_916_800.0,
            5.0 / 6_227_020_800.0,
            -6.0 / 1_307_674_368_000.0,
            7.0 / 355_687_428_096_000.0,
        ];
        horner(theta * theta, &C)
    } else {
        let t2 = theta * theta;
        (2.0 * theta - 3.0 * theta.sin() + theta * theta.cos()) / (2.0 * t2 * t2 * theta)
    }
}

/// `(1 − θ sin θ / (2 (1 − cos θ))) / θ² = 1/θ² − cot(θ/2) / (2θ)
///  = Σ_{n≥1} |B_{2n}| θ^{2n−2} / (2n)!`, the coefficient of `W²` in the inverse left Jacobian
/// of SO(3) (`B` are Bernoulli numbers). Valid for `θ < 2π`; used on `[0, π]`.
#[inline]
pub(crate) fn inv_jacobian_coeff(theta: f64) -> f64 {
    let half = 0.5 * theta;
    inv_jacobian_coeff_from_half_angle(theta, half.cos(), half.sin())
}

/// [`inv_jacobian_coeff`] given `cos(θ/2)` and `sin(θ/2)` (e.g. from a unit quaternion).
#[inline]
pub(crate) fn inv_jacobian_coeff_from_half_angle(theta: f64, cos_half: f64, sin_half: f64) -> f64 {
    if theta < 0.25 {
        const C: [f64; 7] = [
            1.0 / 12.0,
            1.0 / 720.0,
            1.0 / 30_240.0,
            1.0 / 1_209_600.0,
            1.0 / 47_900_160.0,
            691.0 / 1_307_674_368_000.0,
            1.0 / 74_724_249_600.0,
        ];
        horner(theta * theta, &C)
    } else {
        1.0 / (theta * theta) - cos_half / (sin_half * 2.0 * theta)
    }
}

/// `atan(x) / x`, accurate as `x → 0`.
#[inline]
pub(crate) fn atan_over_x(n: f64, w: f64) -> f64 {
    // Returns atan2(n, w) / n for n ≥ 0, w ≥ 0 (not both zero).
    if n < 1e-2 * w {
        let x2 = (n / w) * (n / w);
        horner(x2, &[1.0, -1.0 / 3.0, 1.0 / 5.0, -1.0 / 7.0, 1.0 / 9.0]) / w
    } else {
        n.atan2(w) / n
    }
}

/// Rotation angles from here on are past any physical meaning (`ulp(θ) > 1e84` rad) and their
/// squares near `f64`'s range: `exp` takes them through the unit axis and `θ mod 2π` instead of
/// `W` and `W²`, which overflow past `|ω| ≈ 1.3e154`.
pub(crate) const HUGE_ANGLE: f64 = 1e100;

/// `(unit axis, θ)` of a finite rotation vector of any magnitude: scaled by its largest entry
/// first, so `|w|` does not overflow (entries up to `f64::MAX`). `None` for a zero or
/// non-finite vector.
pub(crate) fn axis_angle_scaled(
    w: &nalgebra::Vector3<f64>,
) -> Option<(nalgebra::Vector3<f64>, f64)> {
    let m = w.amax();
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    let u = w / m;
    let n = u.norm();
    Some((u / n, m * n))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both branches agree at the switch points (a wrong series coefficient would show here).
    #[test]
    fn branches_meet_continuously() {
        type Coefficient = fn(f64) -> f64;
        let checks: [(Coefficient, f64); 4] = [
            (t_minus_sin_over_t3, SERIES_THETA),
            (q_coeff2, SERIES_THETA),
            (q_coeff3, SERIES_THETA),
            (inv_jacobian_coeff, 0.25),
        ];
        for (f, t) in checks {
            let below = f(t * (1.0 - 1e-12));
            let above = f(t);
            assert!(
                (below - above).abs() < 1e-12 * above.abs(),
                "{below} vs {above} at {t}"
            );
        }
    }

    /// Hand-computed values at θ = 1 (direct formulas) and limits at 0.
    #[test]
    fn values() {
        let (s1, c1) = (1f64.sin(), 1f64.cos());
        assert!((t_minus_sin_over_t3(1.0) - (1.0 - s1)).abs() < 1e-15);
        assert!((q_coeff2(1.0) - (1.0 + 2.0 * c1 - 2.0) / 2.0).abs() < 1e-15);
        assert!((one_minus_cos_over_t2(1.0) - (1.0 - c1)).abs() < 1e-15);
        assert_eq!(t_minus_sin_over_t3(0.0), 1.0 / 6.0);
        assert_eq!(q_coeff2(0.0), 1.0 / 24.0);
        assert_eq!(q_coeff3(0.0), 1.0 / 120.0);
        assert_eq!(inv_jacobian_coeff(0.0), 1.0 / 12.0);
        assert_eq!(sinc(0.0), 1.0);
        // At θ = π: cot(π/2) = 0, so the coefficient is 1/π².
        let d = inv_jacobian_coeff(std::f64::consts::PI);
        assert!((d - 1.0 / (std::f64::consts::PI.powi(2))).abs() < 1e-15);
        // atan2 helper: series branch against the direct one.
        assert!((atan_over_x(1e-5, 1.0) - 1e-5f64.atan() / 1e-5).abs() < 1e-16);
    }
}
