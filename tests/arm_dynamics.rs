//! Per-arm dynamics (issue 26 item 2) against independent computations: the kinetic energy of
//! each body from finite differences of its frame, the gravity torques as ∂V/∂q of the
//! potential energy, the velocity terms from the Lagrangian `C q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q`, and a
//! mimic arm against the same arm uncoupled (`M = Cᵀ M C`). Pinocchio's own algorithms on the URDF
//! export are compared in `tests/python/test_dynamics.py`.

use hd2::arm::{
    ArmData, ArmModel, DhConvention, DhRow, Joint, JointKind, Mimic, gravity_torques, mass_matrix,
    rnea,
};
use hd2::lie::{Inertia, Se3, So3};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

#[path = "common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[path = "common/bodies.rs"]
mod bodies;
use bodies::Stream;

/// A physical inertia: principal moments from three positive "half-extents" (a box), turned.
fn random_inertia(r: &mut Stream) -> Inertia {
    let m = 0.2 + r.next().abs();
    let e = r.vec3(0.1).abs() + Vector3::repeat(0.01);
    let d = Vector3::new(
        e.y * e.y + e.z * e.z,
        e.x * e.x + e.z * e.z,
        e.x * e.x + e.y * e.y,
    ) * (m / 3.0);
    let rot = So3::exp(&r.vec3(2.0));
    let i = rot.matrix() * Matrix3::from_diagonal(&d) * rot.matrix().transpose();
    Inertia::new(m, r.vec3(0.15), i, "random body").unwrap()
}

/// Three arms with bodies everywhere: a standard-DH 6-joint arm with a prismatic joint, a
/// URDF-like arm with general axes, and one with a spherical joint.
fn arms() -> Vec<ArmModel> {
    let mut r = Stream(7);
    let mut rows: Vec<DhRow> = (0..6)
        .map(|i| DhRow::revolute(0.4 * i as f64 - 1.0, 0.1 + 0.02 * i as f64, 0.05, 0.3))
        .collect();
    rows[2].kind = JointKind::Prismatic;
    let dh = ArmModel::from_dh("dh", &rows, DhConvention::Standard, None).unwrap();
    let mut joints = dh.joints().to_vec();
    joints[1].axis = Vector3::new(1.0, 2.0, 3.0);
    joints[4].axis = Vector3::new(-0.3, 0.1, 1.0);
    let general = ArmModel::new("general", joints.clone(), *dh.tip()).unwrap();
    joints[3] = Joint {
        name: "ball".into(),
        kind: JointKind::Spherical,
        active: false,
        offset: 0.0,
        limits: None,
        placement: Se3::new(So3::rx(0.4), Vector3::new(0.1, 0.0, 0.2)),
        axis: Vector3::z(),
    };
    let ball = ArmModel::new("ball", joints, *dh.tip()).unwrap();
    [dh, general, ball]
        .into_iter()
        .map(|a| {
            let n = a.joint_count();
            let inertias = (0..n).map(|_| random_inertia(&mut r)).collect();
            let armature = (0..n)
                .map(|i| {
                    if a.joints()[i].kind == JointKind::Spherical {
                        0.0
                    } else {
                        0.01 * (i as f64 + 1.0)
                    }
                })
                .collect();
            a.with_inertias(inertias)
                .unwrap()
                .with_armature(armature)
                .unwrap()
        })
        .collect()
}

fn random_q(arm: &ArmModel, r: &mut Stream) -> Vec<f64> {
    (0..arm.dof()).map(|_| r.next() * 1.5).collect()
}

/// `q ⊕ ε v` on the arm's chart (a spherical joint's rates are its local angular velocity).
fn step(arm: &ArmModel, q: &[f64], v: &[f64], eps: f64) -> Vec<f64> {
    let mut out = q.to_vec();
    let dv: Vec<f64> = v.iter().map(|x| x * eps).collect();
    arm.integrate(&mut out, &dv);
    out
}

/// Kinetic energy by finite differences of every body's frame (no spatial algebra): each body
/// twist in its own frame is `log(T(q)⁻¹ T(q ⊕ ε v)) / ε` (central, from q ⊖ ε v to q ⊕ ε v).
fn energy_by_frames(arm: &ArmModel, q: &[f64], v: &[f64]) -> f64 {
    let eps = 1e-6;
    let plus = arm.frames(&step(arm, q, v, eps)).unwrap();
    let minus = arm.frames(&step(arm, q, v, -eps)).unwrap();
    let mut e = 0.0;
    for i in 0..arm.joint_count() {
        let t = (minus[i + 1].inverse() * plus[i + 1]).log().to_vector() / (2.0 * eps);
        e += 0.5 * t.dot(&(arm.inertia(i).matrix() * t));
    }
    for (i, a) in arm.armature().iter().enumerate() {
        let (c, m, _) = arm.coupling(i);
        e += 0.5 * a * (m * v[c]).powi(2);
    }
    e
}

fn potential(arm: &ArmModel, q: &[f64], g: &Vector3<f64>) -> f64 {
    let frames = arm.frames(q).unwrap();
    (0..arm.joint_count())
        .map(|i| {
            let c = frames[i + 1].transform_point(arm.inertia(i).com());
            -arm.inertia(i).mass() * g.dot(&c)
        })
        .sum()
}

#[test]
fn mass_matrix_is_the_kinetic_energy_of_the_bodies() {
    let mut r = Stream(11);
    for arm in arms() {
        let mut data = ArmData::new(&arm);
        for _ in 0..5 {
            let q = random_q(&arm, &mut r);
            let v: Vec<f64> = (0..arm.dof()).map(|_| r.next()).collect();
            let m = mass_matrix(&arm, &mut data, &q).unwrap().clone();
            assert!(
                (&m - m.transpose()).amax() < 1e-15,
                "{}: M symmetric",
                arm.name()
            );
            assert!(
                m.clone().cholesky().is_some(),
                "{}: M positive definite",
                arm.name()
            );
            let vv = DVector::from_column_slice(&v);
            let e = 0.5 * vv.dot(&(&m * &vv));
            let fd = energy_by_frames(&arm, &q, &v);
            assert!(
                (e - fd).abs() < 1e-8 * e.max(1.0),
                "{}: ½vᵀMv {e} vs frames {fd}",
                arm.name()
            );
            // M q̈ = rnea(q, 0, q̈, 0).
            let a: Vec<f64> = (0..arm.dof()).map(|_| r.next()).collect();
            let zero = vec![0.0; arm.dof()];
            let tau = rnea(&arm, &mut data, &q, &zero, &a, &Vector3::zeros())
                .unwrap()
                .clone();
            let ma = &m * DVector::from_column_slice(&a);
            assert!(
                (tau - ma).amax() < 1e-13,
                "{}: rnea(q, 0, a, 0) = M a",
                arm.name()
            );
        }
    }
}

#[test]
fn gravity_torques_are_the_gradient_of_the_potential() {
    let mut r = Stream(13);
    let g = Vector3::new(0.3, -1.2, -9.81);
    for arm in arms() {
        let mut data = ArmData::new(&arm);
        for _ in 0..5 {
            let q = random_q(&arm, &mut r);
            let tau = gravity_torques(&arm, &mut data, &q, &g).unwrap().clone();
            let zero = vec![0.0; arm.dof()];
            let full = rnea(&arm, &mut data, &q, &zero, &zero, &g).unwrap().clone();
            assert!((&tau - &full).amax() < 1e-14, "{}", arm.name());
            for c in 0..arm.dof() {
                let mut e = vec![0.0; arm.dof()];
                e[c] = 1.0;
                let h = 1e-6;
                let dv = (potential(&arm, &step(&arm, &q, &e, h), &g)
                    - potential(&arm, &step(&arm, &q, &e, -h), &g))
                    / (2.0 * h);
                assert!(
                    (tau[c] - dv).abs() < 1e-7,
                    "{} coordinate {c}: {} vs ∂V {}",
                    arm.name(),
                    tau[c],
                    dv
                );
            }
        }
    }
}

#[test]
fn velocity_terms_follow_from_the_lagrangian() {
    // C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, both by central differences of M along straight
    // coordinate lines (arms without spherical joints: there q̇ is the coordinates' rate).
    let mut r = Stream(17);
    for arm in arms().into_iter().filter(|a| !a.has_spherical()) {
        let mut data = ArmData::new(&arm);
        let n = arm.dof();
        let mut m_at = |q: &[f64]| mass_matrix(&arm, &mut data, q).unwrap().clone();
        let q = random_q(&arm, &mut r);
        let v = DVector::from_fn(n, |_, _| r.next());
        let h = 1e-5;
        let shifted = |s: f64, dir: &DVector<f64>| -> Vec<f64> {
            q.iter().zip(dir.iter()).map(|(a, b)| a + s * b).collect()
        };
        let mdot = (m_at(&shifted(h, &v)) - m_at(&shifted(-h, &v))) / (2.0 * h);
        let mut grad = DVector::zeros(n);
        for k in 0..n {
            let e = DVector::from_fn(n, |i, _| if i == k { 1.0 } else { 0.0 });
            let dm: DMatrix<f64> = (m_at(&shifted(h, &e)) - m_at(&shifted(-h, &e))) / (2.0 * h);
            grad[k] = 0.5 * v.dot(&(&dm * &v));
        }
        let expected = &mdot * &v - grad;
        let zero = vec![0.0; n];
        let mut data = ArmData::new(&arm);
        let cv = rnea(&arm, &mut data, &q, v.as_slice(), &zero, &Vector3::zeros()).unwrap();
        assert!(
            (cv - &expected).amax() < 1e-7,
            "{}: {cv} vs {expected}",
            arm.name()
        );
    }
}

#[test]
fn a_mimic_joint_folds_into_its_master() {
    // Joint 4 follows joint 2 (q4 = −0.7 q2 + 0.2): the coupled arm's M is Cᵀ M C of the free
    // arm at the coupled configuration, and its torques Cᵀ τ.
    let free = arms().remove(1);
    let mut mimic = vec![None; free.joint_count()];
    mimic[4] = Some(Mimic {
        master: free.joints()[2].name.clone(),
        multiplier: -0.7,
        offset: 0.2,
    });
    let coupled = free.clone().with_couplings(mimic).unwrap();
    assert_eq!(coupled.dof(), free.dof() - 1);
    let mut r = Stream(19);
    let qc = random_q(&coupled, &mut r);
    let vc: Vec<f64> = (0..coupled.dof()).map(|_| r.next()).collect();
    let ac: Vec<f64> = (0..coupled.dof()).map(|_| r.next()).collect();
    // C: free coordinate i ← coupled coordinate.
    let mut c = DMatrix::zeros(free.dof(), coupled.dof());
    let mut q = vec![0.0; free.dof()];
    for i in 0..free.joint_count() {
        let (k, m, b) = coupled.coupling(i);
        c[(i, k)] = m;
        q[i] = m * qc[k] + b;
    }
    let v = &c * DVector::from_column_slice(&vc);
    let a = &c * DVector::from_column_slice(&ac);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let (mut df, mut dc) = (ArmData::new(&free), ArmData::new(&coupled));
    let mf = mass_matrix(&free, &mut df, &q).unwrap().clone();
    let mc = mass_matrix(&coupled, &mut dc, &qc).unwrap().clone();
    assert!((c.transpose() * &mf * &c - &mc).amax() < 1e-14);
    let tf = rnea(&free, &mut df, &q, v.as_slice(), a.as_slice(), &g)
        .unwrap()
        .clone();
    let tc = rnea(&coupled, &mut dc, &qc, &vc, &ac, &g).unwrap().clone();
    assert!((c.transpose() * tf - tc).amax() < 1e-13);
}

#[test]
fn dynamics_do_not_allocate_and_refuse_bad_input() {
    let arm = arms().remove(0);
    let mut data = ArmData::new(&arm);
    let q = vec![0.1; 6];
    let g = Vector3::new(0.0, 0.0, -9.81);
    rnea(&arm, &mut data, &q, &q, &q, &g).unwrap();
    let n = alloc_count::allocations_during(|| {
        for k in 0..100 {
            let x = [0.1 + k as f64 * 1e-3, 0.2, 0.3, 0.4, 0.5, 0.6];
            rnea(&arm, &mut data, &x, &x, &x, &g).unwrap();
            mass_matrix(&arm, &mut data, &x).unwrap();
            gravity_torques(&arm, &mut data, &x, &g).unwrap();
        }
    });
    assert_eq!(n, 0);
    let bad = [0.1, 0.2, f64::NAN, 0.4, 0.5, 0.6];
    let e = rnea(&arm, &mut data, &q, &bad, &q, &g)
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint rates v") && e.contains("NaN"), "{e}");
    let e = rnea(&arm, &mut data, &q, &q[..5], &q, &g)
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint rates v"), "{e}");
    let e = gravity_torques(&arm, &mut data, &q, &Vector3::new(0.0, f64::INFINITY, 0.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("gravity"), "{e}");
    let other = arms().remove(2);
    assert!(mass_matrix(&other, &mut data, &vec![0.0; other.dof()]).is_err());
    // A massless arm has a zero mass matrix (no NaN) and zero gravity torques.
    let bare = ArmModel::from_dh(
        "bare",
        &[DhRow::revolute(0.0, 1.0, 0.0, 0.0)],
        DhConvention::Standard,
        None,
    )
    .unwrap();
    assert!(!bare.has_inertia());
    let mut d = ArmData::new(&bare);
    assert_eq!(mass_matrix(&bare, &mut d, &[0.3]).unwrap()[(0, 0)], 0.0);
    assert_eq!(gravity_torques(&bare, &mut d, &[0.3], &g).unwrap()[0], 0.0);
}

#[test]
fn a_pendulum_has_its_closed_form() {
    // One revolute joint about z, a point mass m at distance l along x of its frame, gravity
    // along −y: M = m l² + I_zz, g(q) = m g l cos q (the textbook pendulum, derived by hand).
    let (m, l, izz, gval) = (0.7, 0.3, 0.002, 9.81);
    let rows = [DhRow::revolute(0.0, 0.0, 0.0, 0.0)];
    let arm = ArmModel::from_dh("pendulum", &rows, DhConvention::Modified, None)
        .unwrap()
        .with_inertias(vec![
            Inertia::new(
                m,
                Vector3::new(l, 0.0, 0.0),
                Matrix3::from_diagonal(&Vector3::new(0.001, 0.001, izz)),
                "bob",
            )
            .unwrap(),
        ])
        .unwrap();
    let mut d = ArmData::new(&arm);
    let g = Vector3::new(0.0, -gval, 0.0);
    for q in [0.0, 0.4, -1.3, 2.9] {
        assert!(
            (mass_matrix(&arm, &mut d, &[q]).unwrap()[(0, 0)] - (m * l * l + izz)).abs() < 1e-15
        );
        assert!(
            (gravity_torques(&arm, &mut d, &[q], &g).unwrap()[0] - m * gval * l * q.cos()).abs()
                < 1e-14
        );
        // With q̇ = 2 there is no velocity term for one joint: τ = M q̈ + g.
        let tau = rnea(&arm, &mut d, &[q], &[2.0], &[0.5], &g).unwrap()[0];
        assert!((tau - ((m * l * l + izz) * 0.5 + m * gval * l * q.cos())).abs() < 1e-14);
    }
}

/// `bias_acceleration` is `d/dt (J(q) q̇)` at constant rates: the central difference of the
/// spatial Jacobian along `q ⊕ t q̇` (a spherical joint's constant local angular velocity
/// included), times `q̇`, on all three arms.
#[test]
fn bias_acceleration_is_the_jacobian_derivative_along_the_rates() {
    use hd2::arm::{JacobianFrame, bias_acceleration};
    let mut r = Stream(41);
    let h = 1e-6;
    for arm in arms() {
        let mut data = ArmData::new(&arm);
        for _ in 0..5 {
            let q = random_q(&arm, &mut r);
            let v: Vec<f64> = (0..arm.dof()).map(|_| 2.0 * r.next()).collect();
            let vv = DVector::from_column_slice(&v);
            let jp = arm
                .jacobian_at(&step(&arm, &q, &v, h), JacobianFrame::Spatial)
                .unwrap();
            let jm = arm
                .jacobian_at(&step(&arm, &q, &v, -h), JacobianFrame::Spatial)
                .unwrap();
            let expected = (jp - jm) * &vv / (2.0 * h);
            let got = bias_acceleration(&arm, &mut data, &q, &v).unwrap();
            let err = (got - expected).amax();
            assert!(
                err <= 1e-7 * (1.0 + expected.amax()),
                "{}: |J̇q̇ − FD| = {err:e} (|J̇q̇| = {:e})",
                arm.name(),
                expected.amax()
            );
            assert!(expected.amax() > 1e-2, "the check must see a nonzero bias");
        }
        // Bad rates are errors.
        let q = random_q(&arm, &mut r);
        assert!(bias_acceleration(&arm, &mut data, &q, &[0.0]).is_err());
        let mut bad = vec![0.0; arm.dof()];
        bad[0] = f64::NAN;
        assert!(bias_acceleration(&arm, &mut data, &q, &bad).is_err());
    }
}
