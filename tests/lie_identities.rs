//! One identity suite for every Lie group (SO(3), SE(3)), run on proptest samples and on the
//! curated edge cases (identity, 1e-8 rad, the series switch points, π − 1e-9, exactly π,
//! large translations). Targets from issue 2: `exp(log T) = T` to 1e-12 for every rotation
//! including exactly π; `log(exp ξ) = ξ` to 1e-10 for `|ω| ≤ π − 1e-6`.

mod common;

use std::f64::consts::PI;

use common::group::Group;
use common::max_abs_diff;
use common::strategies as gen_;
use hd2::lie::{Se3, So3, Twist, Wrench};
use nalgebra::{DMatrix, DVector, Matrix4, Vector3, Vector6};
use proptest::prelude::*;

type Check = Result<(), String>;

fn ensure(ok: bool, msg: impl FnOnce() -> String) -> Check {
    if ok { Ok(()) } else { Err(msg()) }
}

fn scale(x: &DVector<f64>) -> f64 {
    x.amax().max(1.0)
}

fn rot_norm<G: Group>(x: &DVector<f64>) -> f64 {
    x.rows(G::ROT.start, G::ROT.len()).norm()
}

// ---------------------------------------------------------------------------------------------
// The identities, each written once.

fn exp_of_log<G: Group>(t: &G) -> Check {
    let m = t.matrix();
    let back = G::exp(&t.log()).matrix();
    let err = max_abs_diff(&m, &back);
    let tol = 1e-12 * m.amax().max(1.0);
    ensure(err <= tol, || {
        format!(
            "{}: |exp(log T) − T| = {err:e} > {tol:e} for T = {m}",
            G::NAME
        )
    })
}

fn log_of_exp<G: Group>(x: &DVector<f64>) -> Check {
    assert!(rot_norm::<G>(x) <= PI - 1e-6 + 1e-15);
    let back = G::exp(x).log();
    let err = (&back - x).amax();
    let tol = 1e-13 * scale(x); // issue target 1e-10; we hold 1e-13
    ensure(err <= tol, || {
        format!(
            "{}: |log(exp ξ) − ξ| = {err:e} > {tol:e} for ξ = {x}",
            G::NAME
        )
    })
}

fn vee_of_hat<G: Group>(x: &DVector<f64>) -> Check {
    let back = G::vee(&G::hat(x));
    ensure(&back == x, || {
        format!("{}: vee(hat ξ) ≠ ξ for {x}", G::NAME)
    })
}

fn adjoint_is_similarity<G: Group>(a: &G, x: &DVector<f64>) -> Check {
    let lhs = a.adjoint() * x;
    let rhs = G::vee(&(a.matrix() * G::hat(x) * a.inverse().matrix()));
    let err = (&lhs - &rhs).amax();
    let tol = 1e-12 * scale(x) * a.matrix().amax().max(1.0).powi(2);
    ensure(err <= tol, || {
        format!("{}: |Ad(T)ξ − vee(T ξ̂ T⁻¹)| = {err:e}", G::NAME)
    })
}

fn adjoint_is_homomorphism<G: Group>(a: &G, b: &G) -> Check {
    let lhs = a.compose(b).adjoint();
    let rhs = a.adjoint() * b.adjoint();
    let err = max_abs_diff(&lhs, &rhs);
    let tol = 1e-12 * lhs.amax().max(1.0);
    ensure(err <= tol, || {
        format!("{}: |Ad(AB) − Ad(A)Ad(B)| = {err:e}", G::NAME)
    })
}

fn adjoint_of_inverse<G: Group>(a: &G) -> Check {
    let prod = a.inverse().adjoint() * a.adjoint();
    let err = max_abs_diff(&prod, &DMatrix::identity(G::DIM, G::DIM));
    let tol = 1e-12 * a.adjoint().amax().max(1.0).powi(2);
    ensure(err <= tol, || {
        format!("{}: |Ad(T⁻¹)Ad(T) − I| = {err:e}", G::NAME)
    })
}

fn inverse_of_product<G: Group>(a: &G, b: &G) -> Check {
    let lhs = a.compose(b).inverse().matrix();
    let rhs = b.inverse().compose(&a.inverse()).matrix();
    let err = max_abs_diff(&lhs, &rhs);
    let tol = 1e-12 * lhs.amax().max(1.0);
    ensure(err <= tol, || {
        format!("{}: |(AB)⁻¹ − B⁻¹A⁻¹| = {err:e}", G::NAME)
    })
}

/// Matrix exponential by scaling and squaring of a 30-term Taylor series (independent of the
/// closed forms under test).
fn expm_series(x: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = x.abs().row_sum().amax();
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let y = x / 2f64.powi(s);
    let n = x.nrows();
    let mut term = DMatrix::identity(n, n);
    let mut sum = term.clone();
    for k in 1..30 {
        term = &term * &y / k as f64;
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

fn exp_matches_series<G: Group>(x: &DVector<f64>) -> Check {
    let closed = G::exp(x).matrix();
    let series = expm_series(&G::hat(x));
    let mut series_group = series.clone();
    if G::N == 4 {
        series_group
            .row_mut(3)
            .copy_from_slice(&[0.0, 0.0, 0.0, 1.0]); // rounding in squaring
    }
    let err = max_abs_diff(&closed, &series_group);
    let tol = 1e-11 * scale(x);
    ensure(err <= tol, || {
        format!("{}: |exp(ξ) − Σ ξ̂ᵏ/k!| = {err:e} for ξ = {x}", G::NAME)
    })
}

fn bracket_is_commutator<G: Group>(x: &DVector<f64>, y: &DVector<f64>) -> Check {
    let lhs = G::hat(&(G::ad(x) * y));
    let (hx, hy) = (G::hat(x), G::hat(y));
    let rhs = &hx * &hy - &hy * &hx;
    let err = max_abs_diff(&lhs, &rhs);
    ensure(err <= 1e-12 * scale(x) * scale(y), || {
        format!("{}: hat(ad(x)y) ≠ [x̂, ŷ]: {err:e}", G::NAME)
    })
}

fn left_is_adjoint_of_right<G: Group>(x: &DVector<f64>) -> Check {
    let lhs = G::left_jacobian(x);
    let rhs = G::exp(x).adjoint() * G::right_jacobian(x);
    let err = max_abs_diff(&lhs, &rhs);
    let tol = 1e-12 * scale(x).powi(2);
    ensure(err <= tol, || {
        format!("{}: |J_l − Ad(exp ξ) J_r| = {err:e} for {x}", G::NAME)
    })
}

fn jacobian_inverses<G: Group>(x: &DVector<f64>) -> Check {
    let id = DMatrix::identity(G::DIM, G::DIM);
    let el = max_abs_diff(&(G::left_jacobian(x) * G::left_jacobian_inverse(x)), &id);
    let er = max_abs_diff(&(G::right_jacobian(x) * G::right_jacobian_inverse(x)), &id);
    // J_l⁻¹ grows like 1/(π − θ)·... only near 2π; on [0, π] its entries are O(|ξ|).
    let tol = 1e-11 * scale(x).powi(2);
    ensure(el <= tol && er <= tol, || {
        format!("{}: |J J⁻¹ − I| = {el:e}, {er:e} for {x}", G::NAME)
    })
}

/// Central differences of `f` at 0 along each tangent direction.
fn central_difference<G: Group>(f: impl Fn(&DVector<f64>) -> DVector<f64>, h: f64) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(G::DIM, G::DIM);
    for k in 0..G::DIM {
        let mut e = DVector::zeros(G::DIM);
        e[k] = h;
        let col = (f(&e) - f(&-e)) / (2.0 * h);
        j.set_column(k, &col);
    }
    j
}

fn jacobians_match_finite_differences<G: Group>(x: &DVector<f64>) -> Check {
    let h = 1e-6;
    let t = G::exp(x);
    let ti = t.inverse();
    // exp(ξ + δ) = exp(ξ) exp(J_r δ)  ⇒  J_r = d/dδ log(exp(ξ)⁻¹ exp(ξ + δ)).
    let jr = central_difference::<G>(|d| ti.compose(&G::exp(&(x + d))).log(), h);
    // exp(ξ + δ) = exp(J_l δ) exp(ξ)  ⇒  J_l = d/dδ log(exp(ξ + δ) exp(ξ)⁻¹).
    let jl = central_difference::<G>(|d| G::exp(&(x + d)).compose(&ti).log(), h);
    let tol = 1e-6 * scale(x);
    let er = max_abs_diff(&jr, &G::right_jacobian(x));
    let el = max_abs_diff(&jl, &G::left_jacobian(x));
    ensure(er <= tol && el <= tol, || {
        format!("{}: FD vs J_r {er:e}, J_l {el:e} for {x}", G::NAME)
    })
}

fn inverse_jacobians_match_finite_differences<G: Group>(x: &DVector<f64>) -> Check {
    // Only away from π, where log of a perturbed transform could jump to the other branch.
    assert!(rot_norm::<G>(x) <= PI - 1e-3 + 1e-15);
    let h = 1e-6;
    let t = G::exp(x);
    // log(exp(ξ) exp(δ)) = ξ + J_r⁻¹ δ and log(exp(δ) exp(ξ)) = ξ + J_l⁻¹ δ.
    let jri = central_difference::<G>(|d| t.compose(&G::exp(d)).log(), h);
    let jli = central_difference::<G>(|d| G::exp(d).compose(&t).log(), h);
    let tol = 1e-6 * scale(x).powi(2);
    let er = max_abs_diff(&jri, &G::right_jacobian_inverse(x));
    let el = max_abs_diff(&jli, &G::left_jacobian_inverse(x));
    ensure(er <= tol && el <= tol, || {
        format!("{}: FD vs J_r⁻¹ {er:e}, J_l⁻¹ {el:e} for {x}", G::NAME)
    })
}

fn power_is_invariant(t: &Se3, twist: &Vector6<f64>, wrench: &Vector6<f64>) -> Check {
    let (xi, w) = (Twist::from_vector(twist), Wrench::from_vector(wrench));
    let before = w.power(&xi);
    let after = (t.coadjoint() * wrench).dot(&(t.adjoint() * twist));
    let after_act = t.act_wrench(&w).power(&t.act_twist(&xi));
    let tol = 1e-12 * (twist.amax() * wrench.amax()).max(1.0) * t.translation().amax().max(1.0);
    ensure(
        (before - after).abs() <= tol && (before - after_act).abs() <= tol,
        || format!("power not invariant: {before} vs {after} vs {after_act}"),
    )
}

// ---------------------------------------------------------------------------------------------
// Drivers: every identity over every group.

/// All single-argument identities of a tangent vector.
fn tangent_identities<G: Group>(x: &DVector<f64>) -> Check {
    vee_of_hat::<G>(x)?;
    exp_of_log::<G>(&G::exp(x))?;
    if rot_norm::<G>(x) <= PI - 1e-6 {
        log_of_exp::<G>(x)?;
    }
    exp_matches_series::<G>(x)?;
    left_is_adjoint_of_right::<G>(x)?;
    jacobian_inverses::<G>(x)?;
    jacobians_match_finite_differences::<G>(x)?;
    if rot_norm::<G>(x) <= PI - 1e-3 {
        inverse_jacobians_match_finite_differences::<G>(x)?;
    }
    adjoint_of_inverse::<G>(&G::exp(x))?;
    Ok(())
}

/// All two-argument identities.
fn pair_identities<G: Group>(x: &DVector<f64>, y: &DVector<f64>) -> Check {
    let (a, b) = (G::exp(x), G::exp(y));
    adjoint_is_similarity::<G>(&a, y)?;
    adjoint_is_homomorphism::<G>(&a, &b)?;
    inverse_of_product::<G>(&a, &b)?;
    bracket_is_commutator::<G>(x, y)?;
    Ok(())
}

fn run_curated<G: Group>() {
    let cases = gen_::curated_tangents(G::DIM);
    let mut failures = Vec::new();
    for (i, x) in cases.iter().enumerate() {
        if let Err(e) = tangent_identities::<G>(x) {
            failures.push(e);
        }
        let y = &cases[(i * 7 + 3) % cases.len()];
        if let Err(e) = pair_identities::<G>(x, y) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} curated failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn curated_so3() {
    run_curated::<So3>();
}

#[test]
fn curated_se3() {
    run_curated::<Se3>();
}

/// Exact half turns `2aaᵀ − I` (the case `acos`-of-trace logs lose): exp(log R) = R to 1e-12,
/// in SO(3) and, with large translations, in SE(3).
#[test]
fn exact_half_turns() {
    for r in gen_::exact_half_turns() {
        let so3 = So3::from_matrix(r).unwrap();
        exp_of_log(&so3).unwrap();
        assert!((so3.log().norm() - PI).abs() < 1e-15);
        for &s in gen_::CURATED_SCALES {
            let mut m = Matrix4::identity();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            m.fixed_view_mut::<3, 1>(0, 3)
                .copy_from(&(Vector3::new(0.3, -0.2, 0.9) * s));
            exp_of_log(&Se3::from_matrix(&m).unwrap()).unwrap();
        }
    }
}

/// Rotations just short of π built from quaternions with a tiny scalar part: the log keeps the
/// angle to ~1e-15 where acos(trace) would lose ~1e-8.
#[test]
fn near_pi_angle_is_exact() {
    for eps in [1e-9, 1e-7, 1e-5] {
        let theta = PI - eps;
        let axis = Vector3::new(0.2, -0.9, 0.4).normalize();
        let r = So3::exp(&(axis * theta));
        let w = r.log();
        assert!(
            (w.norm() - theta).abs() < 1e-14,
            "angle {} vs {theta}",
            w.norm()
        );
        assert!((w.normalize() - axis).amax() < 1e-12);
    }
}

fn power_cases() -> Vec<(Se3, Vector6<f64>, Vector6<f64>)> {
    let t = Se3::exp(&Twist::new(
        Vector3::new(0.4, -1.2, 2.0),
        Vector3::new(3.0, -40.0, 7.0),
    ));
    vec![
        (
            Se3::identity(),
            Vector6::repeat(1.0),
            Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
        ),
        (
            t,
            Vector6::new(0.1, 0.2, -0.3, 1.0, -2.0, 0.5),
            Vector6::new(-1.0, 0.0, 2.0, 0.3, 0.1, -4.0),
        ),
    ]
}

#[test]
fn curated_power_invariance() {
    for (t, xi, w) in power_cases() {
        power_is_invariant(&t, &xi, &w).unwrap();
    }
}

fn vec6() -> impl Strategy<Value = Vector6<f64>> {
    proptest::collection::vec(-10.0..10.0f64, 6).prop_map(|v| Vector6::from_column_slice(&v))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_so3_identities(x in gen_::tangent(3, PI), y in gen_::tangent(3, PI)) {
        tangent_identities::<So3>(&x).map_err(TestCaseError::fail)?;
        pair_identities::<So3>(&x, &y).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn random_se3_identities(x in gen_::tangent(6, PI), y in gen_::tangent(6, PI)) {
        tangent_identities::<Se3>(&x).map_err(TestCaseError::fail)?;
        pair_identities::<Se3>(&x, &y).map_err(TestCaseError::fail)?;
    }

    /// exp(log R) = R on rotations drawn uniformly-ish from quaternions, not from exp.
    #[test]
    fn random_rotation_matrices(r in gen_::rotation_matrix(), p in vec6()) {
        let so3 = So3::from_matrix(r).unwrap();
        exp_of_log(&so3).map_err(TestCaseError::fail)?;
        let se3 = Se3::new(so3, Vector3::new(p[0], p[1], p[2]));
        exp_of_log(&se3).map_err(TestCaseError::fail)?;
    }

    /// The loop-closure difference: zero on equal poses, antisymmetric, and a world motion
    /// `L = (R, t)` applied to `a` differs from it by `[log R; R p_a + t − p_a]`.
    #[test]
    fn random_closure_difference(x in gen_::tangent(6, PI), l in gen_::tangent(6, PI - 1e-3)) {
        let a = Se3::exp(&Twist::from_vector(&Vector6::from_column_slice(x.as_slice())));
        let lm = Se3::exp(&Twist::from_vector(&Vector6::from_column_slice(l.as_slice())));
        let b = lm * a;
        prop_assert!(a.difference(&a).amax() == 0.0);
        let (ab, ba) = (a.difference(&b), b.difference(&a));
        prop_assert!((ab + ba).amax() < 1e-12, "{ab} vs {ba}");
        let rot = lm.rotation().log();
        let dp = lm.rotation().rotate(a.translation()) + lm.translation() - a.translation();
        let want = Vector6::new(rot.x, rot.y, rot.z, dp.x, dp.y, dp.z);
        prop_assert!((ab - want).amax() < 1e-11 * (1.0 + want.amax()), "{ab} vs {want}");
    }

    #[test]
    fn random_power_invariance(x in gen_::tangent(6, PI), xi in vec6(), w in vec6()) {
        let t = Se3::exp(&Twist::from_vector(&Vector6::from_column_slice(x.as_slice())));
        power_is_invariant(&t, &xi, &w).map_err(TestCaseError::fail)?;
    }
}

/// Issue 25: the Jacobians of the exponential were NaN past |ω| ≈ 1.3e154 (|ω|² and W²
/// overflow). They are finite at any finite size now, and equal their large-angle limits
/// (J_l → I + U², Q → ½P + U P U + ½(U²P + P U² − 3 U P U)) where those are exact to 1e-12; the
/// axis stays fixed by J_l and J_l⁻¹ (J u = u), and below the switch (1e99) the closed forms
/// agree with the unit-axis ones.
#[test]
fn lie_jacobians_are_finite_for_huge_rotation_vectors() {
    let u = Vector3::new(1.0, -2.0, 2.0) / 3.0;
    let v = Vector3::new(0.3, 0.1, -0.2);
    let uu = hd2::lie::skew(&u);
    let pp = hd2::lie::skew(&v);
    for &scale in &[1e100, 1.3e154, 1e200, 1e307] {
        let w = u * scale;
        let jl = So3::left_jacobian(&w);
        let ji = So3::left_jacobian_inverse(&w);
        assert!(
            jl.iter().chain(ji.iter()).all(|x| x.is_finite()),
            "scale {scale}"
        );
        assert!(
            (jl - (nalgebra::Matrix3::identity() + uu * uu)).amax() < 1e-12,
            "J_l limit at {scale}"
        );
        assert!(
            (jl * u - u).amax() < 1e-12,
            "J_l u at {scale}: {}",
            (jl * u - u).amax()
        );
        // J_l⁻¹ has entries of size θ/2: the identity holds to its rounding, 1e-15 of them.
        let rel = (ji * u - u).amax() / ji.amax();
        assert!(rel < 1e-14, "J_l⁻¹ u at {scale}: {rel:e}");
        let xi = Twist::new(w, v);
        let big = Se3::left_jacobian(&xi);
        let big_inv = Se3::left_jacobian_inverse(&xi);
        assert!(big.iter().all(|x| x.is_finite()), "SE(3) J_l at {scale}");
        // J_l⁻¹'s lower block J⁻¹ Q J⁻¹ truly has entries of size θ²/4: finite up to θ ≈ 1e154,
        // then out of f64's range (infinite), never NaN.
        assert!(
            big_inv.iter().all(|x| !x.is_nan()),
            "SE(3) J_l⁻¹ NaN at {scale}"
        );
        if scale < 1e150 {
            assert!(
                big_inv.iter().all(|x| x.is_finite()),
                "SE(3) J_l⁻¹ at {scale}"
            );
        }
        let q = big.fixed_view::<3, 3>(3, 0).into_owned();
        let limit =
            pp * 0.5 + uu * pp * uu + (uu * uu * pp + pp * uu * uu - uu * pp * uu * 3.0) * 0.5;
        assert!(
            (q - limit).amax() < 1e-12,
            "Q limit at {scale}: {}",
            (q - limit).amax()
        );
    }
    // Continuity across the switch: at 0.99e100 the closed forms and the unit-axis forms agree.
    let below = u * 0.99e100;
    let j = So3::left_jacobian(&below);
    assert!((j - (nalgebra::Matrix3::identity() + uu * uu)).amax() < 1e-12);
}

/// Issue 14's overflow cases: a rotation vector past 1.3e154 (|ω|² overflows) still gives a
/// rotation — the one of the unit axis and θ mod 2π — and a finite SE(3) transform; directions
/// of any finite size normalise; the inverse Jacobians refuse |ω| = 2πk instead of returning
/// 1e16-sized entries.
#[test]
fn huge_rotation_vectors_and_singular_jacobians() {
    for &scale in &[1e100, 1.3e154, 1e200, 1e307] {
        let axis = Vector3::new(1.0, -2.0, 2.0) / 3.0;
        let w = axis * scale;
        let r = So3::exp(&w);
        assert!(r.matrix().iter().all(|x| x.is_finite()), "scale {scale}");
        assert!(
            (r.matrix() * r.matrix().transpose() - nalgebra::Matrix3::identity()).amax() < 1e-14
        );
        // It is the rotation about the axis by θ mod 2π, θ = max|w_i| · |w / max|w_i|| (the
        // documented rounding of |w|; past 1e16 rad the mod-2π part is the rounding's).
        let m = w.amax();
        let theta = m * (w / m).norm();
        let expected = So3::exp(&(axis * (theta % (2.0 * PI))));
        assert!(
            (r.matrix() - expected.matrix()).amax() < 1e-12,
            "scale {scale}"
        );
        assert!((r.rotate(&axis) - axis).amax() < 1e-12, "the axis is fixed");
        let t = Se3::exp(&Twist::new(w, Vector3::new(0.3, 0.1, -0.2)));
        assert!(t.to_matrix().iter().all(|x| x.is_finite()), "scale {scale}");
        // Far past any physical angle the translation is the part of v along the axis, plus
        // (1 − sin θ/θ) u × (u × v) ≈ −(v − (u·v) u): v's component along u.
        let v = Vector3::new(0.3, 0.1, -0.2);
        let along = axis * axis.dot(&v);
        assert!((t.translation() - along).amax() < 1e-12, "scale {scale}");
    }
    // Directions.
    let big = Vector3::new(1e308, -1e308, 0.0);
    let u = hd2::lie::unit_direction(&big).unwrap();
    assert!((u - Vector3::new(1.0, -1.0, 0.0) / 2f64.sqrt()).amax() < 1e-15);
    assert!(hd2::lie::unit_direction(&Vector3::new(1e-13, 0.0, 0.0)).is_none());
    assert!(hd2::lie::unit_direction(&Vector3::new(f64::NAN, 1.0, 0.0)).is_none());
    assert_eq!(
        hd2::lie::unit_direction(&Vector3::new(0.0, 3.0, 4.0)),
        Some(Vector3::new(0.0, 0.6, 0.8))
    );
    let r = hd2::device::handle_rotation(&Vector3::new(0.0, 1e200, 0.0), 0.0).unwrap();
    assert!(
        (r.rotate(&Vector3::z()) - Vector3::y()).amax() < 1e-15,
        "not −z"
    );
    // Inverse Jacobians at |ω| = 2πk: refused; just off it and below 2π: returned and right.
    for k in 1..=3 {
        let w = Vector3::new(0.0, 0.6, 0.8) * (2.0 * PI * f64::from(k));
        assert!(matches!(
            So3::try_left_jacobian_inverse(&w),
            Err(hd2::Error::Singular { .. })
        ));
        let xi = Twist::new(w, Vector3::new(1.0, 0.0, 0.0));
        assert!(Se3::try_left_jacobian_inverse(&xi).is_err());
        assert!(Se3::try_right_jacobian_inverse(&xi).is_err());
    }
    for w in [
        Vector3::zeros(),
        Vector3::new(0.1, -0.2, 3.0),
        Vector3::new(0.0, 0.0, 2.0 * PI - 1e-3),
    ] {
        let ji = So3::try_left_jacobian_inverse(&w).unwrap();
        assert!((So3::left_jacobian(&w) * ji - nalgebra::Matrix3::identity()).amax() < 1e-9);
    }
}

/// A physical inertia from a mass, three box half-extents and a rotation vector.
fn inertia_from(m: f64, e: &Vector6<f64>, com: &Vector3<f64>) -> hd2::lie::Inertia {
    let (a, b, c) = (e[0].abs() + 1e-3, e[1].abs() + 1e-3, e[2].abs() + 1e-3);
    let d = Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b) * (m / 3.0);
    let r = So3::exp(&Vector3::new(e[3], e[4], e[5]));
    let i = r.matrix() * nalgebra::Matrix3::from_diagonal(&d) * r.matrix().transpose();
    hd2::lie::Inertia::new(m, *com, i, "proptest body").unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Issue 26: the spatial inertia is symmetric positive semi-definite (definite for m > 0),
    /// moves between frames by the co-adjoint congruence `Ad*(T) I Ad(T)⁻¹`, combining bodies
    /// adds their matrices, and kinetic energy is frame-invariant: `½ tᵀ I t` of a body equals
    /// `½ (Ad(T) t)ᵀ I' (Ad(T) t)` with `I'` the body seen from `T`'s target frame.
    #[test]
    fn random_inertia_identities(
        m in 0.01..10.0f64, e in vec6(), c in vec6(), x in gen_::tangent(6, PI), t in vec6(),
    ) {
        let b = inertia_from(m, &(e / 10.0), &Vector3::new(c[0], c[1], c[2]));
        let other = inertia_from(m * 0.5, &(e.map(|v| -v) / 7.0), &Vector3::new(c[3], c[4], c[5]));
        let mat = b.matrix();
        prop_assert!((mat - mat.transpose()).amax() == 0.0);
        prop_assert!(mat.cholesky().is_some());
        let tf = Se3::exp(&Twist::from_vector(&Vector6::from_column_slice(x.as_slice())));
        let moved = b.transformed(&tf).matrix();
        let want = tf.coadjoint() * mat * tf.inverse().adjoint();
        let scale = 1.0 + want.amax();
        prop_assert!((moved - want).amax() < 1e-11 * scale, "{}", (moved - want).amax());
        let sum = b.combined(&other).matrix() - mat - other.matrix();
        prop_assert!(sum.amax() < 1e-11 * (1.0 + mat.amax() + other.matrix().amax()));
        let e1 = 0.5 * t.dot(&(mat * t));
        let t2 = tf.adjoint() * t;
        let e2 = 0.5 * t2.dot(&(moved * t2));
        prop_assert!((e1 - e2).abs() < 1e-10 * (1.0 + e1.abs()), "{e1} vs {e2}");
        prop_assert!(e1 >= 0.0 && b.is_physical());
    }
}
