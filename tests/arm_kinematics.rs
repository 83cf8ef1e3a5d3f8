//! Serial-arm forward kinematics and Jacobians (issue 3): every frame against central finite
//! differences on random arms, frame relations, DH conventions, and the paper's Table 1.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use common::strategies as gen_;
use hd2::Error;
use hd2::arm::{ArmData, ArmModel, DhConvention, DhRow, JacobianFrame, JointKind, jacobian};
use hd2::lie::{Se3, So3};
use nalgebra::{Matrix6xX, Vector3};
use proptest::prelude::*;

const H: f64 = 1e-6;

fn perturbed(q: &[f64], i: usize, dx: f64) -> Vec<f64> {
    let mut q = q.to_vec();
    q[i] += dx;
    q
}

/// Central finite-difference Jacobian of the tip pose in `frame`, independent of the twist
/// assembly: spatial and body twists from the group log of the symmetric difference, the
/// aligned `v` from differences of tip (or body-point) positions.
fn finite_difference(arm: &ArmModel, q: &[f64], frame: JacobianFrame) -> Matrix6xX<f64> {
    let t0 = arm.forward(q).unwrap();
    let mut j = Matrix6xX::zeros(arm.dof());
    for i in 0..arm.dof() {
        let tp = arm.forward(&perturbed(q, i, H)).unwrap();
        let tm = arm.forward(&perturbed(q, i, -H)).unwrap();
        let spatial = (tp * tm.inverse()).log().to_vector() / (2.0 * H);
        let col = match frame {
            JacobianFrame::Spatial => spatial,
            JacobianFrame::Body => (tm.inverse() * tp).log().to_vector() / (2.0 * H),
            JacobianFrame::Aligned | JacobianFrame::AlignedAt(_) => {
                let point = match frame {
                    JacobianFrame::AlignedAt(p) => p,
                    _ => *t0.translation(),
                };
                let body_point = t0.inverse().transform_point(&point);
                let v =
                    (tp.transform_point(&body_point) - tm.transform_point(&body_point)) / (2.0 * H);
                let mut c = spatial;
                c.fixed_rows_mut::<3>(3).copy_from(&v);
                c
            }
        };
        j.set_column(i, &col);
    }
    j
}

fn frames_to_check(arm: &ArmModel, q: &[f64]) -> [JacobianFrame; 4] {
    let tip = arm.forward(q).unwrap();
    let elsewhere = tip.translation() + Vector3::new(0.3, -0.7, 0.2);
    [
        JacobianFrame::Spatial,
        JacobianFrame::Aligned,
        JacobianFrame::AlignedAt(elsewhere),
        JacobianFrame::Body,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// Every Jacobian frame matches finite differences of the forward kinematics.
    #[test]
    fn jacobians_match_finite_differences((arm, q) in gen_::arm_and_q()) {
        let mut data = ArmData::new(&arm);
        for frame in frames_to_check(&arm, &q) {
            let analytic = jacobian(&arm, &mut data, &q, frame).unwrap().clone();
            let fd = finite_difference(&arm, &q, frame);
            let err = (&analytic - &fd).amax();
            prop_assert!(err < 1e-6, "{frame:?}: |J − FD| = {err:e}\n{analytic}\n{fd}");
        }
    }

    /// `J_spatial = Ad(T_tip) J_body` and `aligned` is `spatial` shifted by `v ↦ v + ω × p`.
    #[test]
    fn frame_relations((arm, q) in gen_::arm_and_q()) {
        let tip = arm.forward(&q).unwrap();
        let js = arm.jacobian_at(&q, JacobianFrame::Spatial).unwrap();
        let jb = arm.jacobian_at(&q, JacobianFrame::Body).unwrap();
        let ja = arm.jacobian_at(&q, JacobianFrame::Aligned).unwrap();
        prop_assert!((&js - tip.adjoint() * &jb).amax() < 1e-12);
        let p = tip.translation();
        for i in 0..arm.dof() {
            let w: Vector3<f64> = js.fixed_view::<3, 1>(0, i).into();
            let v: Vector3<f64> = js.fixed_view::<3, 1>(3, i).into();
            let shifted = v + w.cross(p);
            prop_assert!((ja.fixed_view::<3, 1>(3, i) - shifted).amax() < 1e-12);
            prop_assert!((ja.fixed_view::<3, 1>(0, i) - w).amax() == 0.0);
        }
    }

    /// Standard DH ≡ modified DH with α, a shifted down one row plus the tip `Rx(α_n) Tx(a_n)`.
    #[test]
    fn standard_equals_shifted_modified((rows, _conv) in gen_::dh_table(), seed in proptest::collection::vec(-PI..PI, 10)) {
        let n = rows.len();
        let standard = ArmModel::from_dh("std", &rows, DhConvention::Standard, None).unwrap();
        let mut shifted = rows.clone();
        for i in 0..n {
            let (alpha, a) = if i == 0 { (0.0, 0.0) } else { (rows[i - 1].alpha, rows[i - 1].a) };
            shifted[i].alpha = alpha;
            shifted[i].a = a;
        }
        let tip = Se3::new(So3::rx(rows[n - 1].alpha), Vector3::zeros())
            * Se3::from_translation(Vector3::new(rows[n - 1].a, 0.0, 0.0));
        let modified = ArmModel::from_dh("mdh", &shifted, DhConvention::Modified, Some(tip)).unwrap();
        let q: Vec<f64> = seed[..n].to_vec();
        let (ts, tm) = (standard.forward(&q).unwrap(), modified.forward(&q).unwrap());
        prop_assert!((ts.to_matrix() - tm.to_matrix()).amax() < 1e-12);
        let (js, jm) = (standard.jacobian_at(&q, JacobianFrame::Aligned).unwrap(), modified.jacobian_at(&q, JacobianFrame::Aligned).unwrap());
        prop_assert!((js - jm).amax() < 1e-12);
    }
}

/// Standard DH by hand: the textbook product `Π Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)`.
#[test]
fn standard_dh_is_the_textbook_product() {
    let rows = [
        DhRow::revolute(FRAC_PI_2, 0.1, 0.3, 0.2),
        DhRow {
            kind: JointKind::Prismatic,
            ..DhRow::revolute(-0.4, 0.2, 0.5, 0.7)
        },
        DhRow::revolute(0.9, -0.3, 0.1, -1.0),
    ];
    let q = [0.5, 0.25, -0.8];
    let arm = ArmModel::from_dh("t", &rows, DhConvention::Standard, None).unwrap();
    let mut expected = Se3::identity();
    for (r, &qi) in rows.iter().zip(&q) {
        let (theta, d) = match r.kind {
            JointKind::Revolute => (r.theta + qi, r.d),
            JointKind::Prismatic => (r.theta, r.d + qi),
            JointKind::Spherical => unreachable!("no spherical row here"),
        };
        expected = expected
            * Se3::new(So3::rz(theta), Vector3::zeros())
            * Se3::from_translation(Vector3::new(0.0, 0.0, d))
            * Se3::from_translation(Vector3::new(r.a, 0.0, 0.0))
            * Se3::new(So3::rx(r.alpha), Vector3::zeros());
    }
    let got = arm.forward(&q).unwrap();
    assert!(
        (got.to_matrix() - expected.to_matrix()).amax() < 1e-14,
        "{got:?}\n{expected:?}"
    );
}

/// The paper's Table 1, standard-DH reading (see shared/design/kinematics.md §2):
/// α = (π/2, 0, π/2, −π/2, π/2, 0), a = (0, L2, 0, 0, L6, 0), d = (L1, 0, 0, L3, 0, −L7),
/// θ_ini = (0, 0, 0, π/2, −π/2, 0); joints 1–3 active.
fn table1(l: [f64; 6]) -> ArmModel {
    let [l1, l2, l3, l6, l7, _] = l;
    let alpha = [FRAC_PI_2, 0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0];
    let a = [0.0, l2, 0.0, 0.0, l6, 0.0];
    let d = [l1, 0.0, 0.0, l3, 0.0, -l7];
    let theta = [0.0, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
    let rows: Vec<DhRow> = (0..6)
        .map(|i| DhRow {
            active: i < 3,
            ..DhRow::revolute(alpha[i], a[i], d[i], theta[i])
        })
        .collect();
    ArmModel::from_dh("phantom", &rows, DhConvention::Standard, None).unwrap()
}

#[test]
fn table1_u_joint_centre_matches_closed_form() {
    let (l1, l2, l3) = (0.1, 0.2096, 0.1695);
    let arm = table1([l1, l2, l3, 0.02, 0.05, 0.0]);
    let cases: [[f64; 6]; 3] = [
        [0.0; 6],
        [0.3, 0.4, -0.2, 1.0, -0.5, 2.0],
        [-1.2, 1.1, 0.9, 0.0, 0.3, -1.0],
    ];
    for q in cases {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let r = l2 * c2 + l3 * s23;
        let expected = Vector3::new(r * c1, r * s1, l1 + l2 * s2 - l3 * c23);
        let frames = arm.frames(&q).unwrap();
        // Joint 5's frame sits at the U-joint centre (the forearm tip) ...
        let centre = frames[5].translation();
        assert!((centre - expected).amax() < 1e-15, "{centre} vs {expected}");
        // ... which lies on joint 4's axis, the forearm (joint 4's frame is at the elbow).
        let along = (expected - frames[4].translation()).normalize();
        let z4 = frames[4].rotation().rotate(&Vector3::z());
        assert!(
            along.cross(&z4).norm() < 1e-12,
            "the roll axis is the forearm"
        );
    }
}

#[test]
fn table1_passive_axes_at_zero() {
    let arm = table1([0.1, 0.21, 0.21, 0.0, 0.05, 0.0]);
    let frames = arm.frames(&[0.0; 6]).unwrap();
    let z = |k: usize| frames[k].rotation().rotate(&Vector3::z());
    let (z4, z5, z6) = (z(4), z(5), z(6));
    assert!(z4.dot(&z5).abs() < 1e-15 && z5.dot(&z6).abs() < 1e-15 && z4.dot(&z6).abs() < 1e-15);
    assert!(
        (z6 - Vector3::y()).amax() < 1e-15,
        "handle axis along base +y, got {z6}"
    );
    // The forearm points down and the roll axis is the forearm.
    assert!((z4 - Vector3::new(0.0, 0.0, -1.0)).amax() < 1e-15);
    // With all DH angles zero (no θ_ini) the U-joint is in gimbal lock: z4 ∥ z6.
    let rows: Vec<DhRow> = arm
        .joints()
        .iter()
        .enumerate()
        .map(|(i, _)| {
            let alpha = [FRAC_PI_2, 0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0][i];
            DhRow::revolute(alpha, 0.0, 0.0, 0.0)
        })
        .collect();
    let locked = ArmModel::from_dh("locked", &rows, DhConvention::Standard, None)
        .unwrap()
        .frames(&[0.0; 6])
        .unwrap();
    let (a, b) = (
        locked[4].rotation().rotate(&Vector3::z()),
        locked[6].rotation().rotate(&Vector3::z()),
    );
    assert!(a.cross(&b).norm() < 1e-15);
}

#[test]
fn active_joints_are_the_first_three() {
    let arm = table1([0.1, 0.21, 0.21, 0.0, 0.05, 0.0]);
    assert_eq!(arm.active_indices().collect::<Vec<_>>(), vec![0, 1, 2]);
}

#[test]
fn bad_input_is_an_error_naming_the_problem() {
    let arm = table1([0.1, 0.21, 0.21, 0.0, 0.05, 0.0]);
    match arm.forward(&[0.0; 5]) {
        Err(Error::WrongLength {
            expected: 6,
            got: 5,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let err = arm
        .forward(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(err.to_string().contains("joint 2 ('joint3')"), "{err}");
    let bad = [DhRow::revolute(f64::NAN, 0.0, 0.0, 0.0)];
    let err = ArmModel::from_dh("bad", &bad, DhConvention::Standard, None).unwrap_err();
    assert!(err.to_string().contains("DH row 0 alpha"), "{err}");
    let twice = [
        DhRow {
            name: Some("j".into()),
            ..DhRow::revolute(0.0, 0.0, 0.0, 0.0)
        },
        DhRow {
            name: Some("j".into()),
            ..DhRow::revolute(0.0, 0.0, 0.0, 0.0)
        },
    ];
    assert!(
        ArmModel::from_dh("dup", &twice, DhConvention::Standard, None)
            .unwrap_err()
            .to_string()
            .contains("duplicate")
    );
    let limited = [DhRow {
        limits: Some([1.0, -1.0]),
        ..DhRow::revolute(0.0, 0.0, 0.0, 0.0)
    }];
    assert!(ArmModel::from_dh("lim", &limited, DhConvention::Standard, None).is_err());
    // Data built for another model.
    let other = ArmModel::from_dh(
        "one",
        &[DhRow::revolute(0.0, 1.0, 0.0, 0.0)],
        DhConvention::Standard,
        None,
    )
    .unwrap();
    let mut data = ArmData::new(&other);
    assert!(jacobian(&arm, &mut data, &[0.0; 6], JacobianFrame::Spatial).is_err());
    let _ = PI;
}
