//! DH parameter sensitivities (issue 6, serial part) against central differences of the FK of
//! rebuilt arms, on random tables in both conventions.

mod common;

use std::f64::consts::PI;

use common::strategies as gen_;
use hd2::arm::{ArmModel, DhRow, parameter_jacobian};
use proptest::prelude::*;

fn perturbed(rows: &[DhRow], param: usize, h: f64) -> Vec<DhRow> {
    let mut r = rows.to_vec();
    let row = &mut r[param / 4];
    match param % 4 {
        0 => row.alpha += h,
        1 => row.a += h,
        2 => row.d += h,
        _ => row.theta += h,
    }
    r
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn parameter_jacobian_matches_finite_differences((rows, conv) in gen_::dh_table(), seed in proptest::collection::vec(-PI..PI, 10)) {
        let arm = ArmModel::from_dh("p", &rows, conv, None).unwrap();
        let q: Vec<f64> = seed[..rows.len()].iter().zip(&rows).map(|(s, r)| if r.kind == hd2::arm::JointKind::Prismatic { s / PI } else { *s }).collect();
        let (names, j) = parameter_jacobian(&arm, &q).unwrap();
        prop_assert_eq!(names.len(), 4 * rows.len());
        let h = 1e-6;
        for c in 0..4 * rows.len() {
            let plus = ArmModel::from_dh("p", &perturbed(&rows, c, h), conv, None).unwrap().forward(&q).unwrap();
            let minus = ArmModel::from_dh("p", &perturbed(&rows, c, -h), conv, None).unwrap().forward(&q).unwrap();
            let w = (*plus.rotation() * minus.rotation().inverse()).log() / (2.0 * h);
            let v = (plus.translation() - minus.translation()) / (2.0 * h);
            for k in 0..3 {
                prop_assert!((j[(k, c)] - w[k]).abs() < 1e-6, "{}: ω{k} {} vs {}", names[c], j[(k, c)], w[k]);
                prop_assert!((j[(k + 3, c)] - v[k]).abs() < 1e-6, "{}: v{k} {} vs {}", names[c], j[(k + 3, c)], v[k]);
            }
        }
    }
}

#[test]
fn theta_column_is_the_joint_column_and_urdf_arms_are_refused() {
    let rows = [
        DhRow::revolute(0.3, 0.2, 0.1, 0.0),
        DhRow::revolute(-0.5, 0.4, 0.0, 0.2),
    ];
    let arm = ArmModel::from_dh("two", &rows, hd2::arm::DhConvention::Standard, None).unwrap();
    let q = [0.4, -0.7];
    let (_, p) = parameter_jacobian(&arm, &q).unwrap();
    let j = arm
        .jacobian_at(&q, hd2::arm::JacobianFrame::Aligned)
        .unwrap();
    // A revolute joint's θ offset moves the tip exactly like the joint itself.
    for i in 0..2 {
        assert!((p.column(4 * i + 3) - j.column(i)).amax() < 1e-15);
    }
    let generic = ArmModel::new("g", arm.joints().to_vec(), *arm.tip()).unwrap();
    assert!(
        parameter_jacobian(&generic, &q)
            .unwrap_err()
            .to_string()
            .contains("not built from a DH table")
    );
    assert!(parameter_jacobian(&arm, &[0.0]).is_err());
}
