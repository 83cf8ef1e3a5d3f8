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

/// Device level: the handle twist per parameter against central differences of re-assembled
/// perturbed devices (same actives, the floated active adjusting as in assembly), at home and at
/// a moved configuration; and the tolerance bound.
#[test]
fn device_sensitivity_matches_reassembly() {
    use hd2::device::{AssemblyOptions, DeviceArm, DeviceModel};
    use hd2::lie::{Se3, Twist};
    use nalgebra::Vector3;

    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    // Away from home: there the arms are mirror images and |c| ties between A.q1 and B.q1, so
    // the floated active (and with it the gauge of the answer) is not unique.
    let mut configs = Vec::new();
    for (i, d) in [(0usize, 0.1), (4, -0.08), (2, 0.05)] {
        let mut a = dev.active_values(&home).unwrap();
        a[i] += d;
        // A deliberately inconsistent offset: the floated motor takes it back (any move).
        let floating = AssemblyOptions {
            max_floated_motion: f64::INFINITY,
            ..AssemblyOptions::default()
        };
        configs.push(dev.assemble(&a, Some(&home), &floating).unwrap().q);
    }
    let rebuild = |arm_k: usize, param: &str, h: f64| -> DeviceModel {
        let arms: Vec<DeviceArm> = dev
            .arms()
            .iter()
            .enumerate()
            .map(|(k, da)| {
                let mut da = da.clone();
                if k != arm_k {
                    return da;
                }
                if let Some(b) = param.strip_prefix("base.") {
                    let i = ["x", "y", "z"].iter().position(|s| b.ends_with(s)).unwrap();
                    let e = Vector3::ith(i, 1.0);
                    let o = *da.base.translation();
                    let xi = if b.starts_with('r') {
                        Twist::new(e * h, o.cross(&e) * h)
                    } else {
                        Twist::new(Vector3::zeros(), e * h)
                    };
                    da.base = Se3::exp(&xi) * da.base;
                } else {
                    let dh = da.arm.dh().unwrap().clone();
                    let (row, key) = param.strip_prefix("row").unwrap().split_once('.').unwrap();
                    let idx = 4 * row.parse::<usize>().unwrap()
                        + ["alpha", "a", "d", "theta"]
                            .iter()
                            .position(|s| *s == key)
                            .unwrap();
                    da.arm = ArmModel::from_dh(
                        da.arm.name(),
                        &perturbed(&dh.rows, idx, h),
                        dh.convention,
                        Some(dh.extra_tip),
                    )
                    .unwrap();
                }
                da
            })
            .collect();
        DeviceModel::new(dev.name(), arms, Some(dev.length_scale())).unwrap()
    };
    for q in &configs {
        let s = dev.sensitivity(q).unwrap();
        let axis = dev
            .handle_pose(0, &q[dev.arm_range(0)])
            .unwrap()
            .rotation()
            .rotate(&Vector3::z());
        assert_eq!(s.names.len(), 2 * (24 + 6));
        assert_eq!(s.names[0], "A.row0.alpha");
        assert_eq!(s.names[24], "A.base.x");
        let actives = dev.active_values(q).unwrap();
        let h = 1e-6;
        for (c, name) in s.names.iter().enumerate() {
            // a6 and α6 move a joint-6 axis off the handle axis: the perturbed device is another
            // mechanism (no dependent twist, one more DOF), so re-assembling it is no reference.
            if name.ends_with("row5.a") || name.ends_with("row5.alpha") {
                continue;
            }
            let (arm, param) = name.split_once('.').unwrap();
            let k = dev.arms().iter().position(|a| a.arm.name() == arm).unwrap();
            let state = |sgn: f64| {
                rebuild(k, param, sgn * h)
                    .assemble(&actives, Some(q), &AssemblyOptions::default())
                    .unwrap()
            };
            let (sp, sm) = (state(1.0), state(-1.0));
            assert_eq!(sp.floated[0].0, sm.floated[0].0);
            assert_eq!(
                Some(sp.floated[0].0),
                s.floated,
                "{name}: the same active floats"
            );
            let (p, m) = (sp.handle_pose, sm.handle_pose);
            let w = (*p.rotation() * m.rotation().inverse()).log() / (2.0 * h);
            let v = (p.translation() - m.translation()) / (2.0 * h);
            // The spin about the handle axis is the gauge (the design note, §4): perturbing B's last
            // row moves its joint-6 axis off the handle axis, so the rebuilt device has no
            // eliminated joint and a different gauge. Compare the controlled components there.
            let an_w = Vector3::new(s.matrix[(0, c)], s.matrix[(1, c)], s.matrix[(2, c)]);
            let (an_p, fd_p) = (an_w - axis * an_w.dot(&axis), w - axis * w.dot(&axis));
            for r in 0..3 {
                assert!(
                    (an_p[r] - fd_p[r]).abs() < 2e-6,
                    "{name} ω⊥{r}: {} vs {}",
                    an_p[r],
                    fd_p[r]
                );
                assert!(
                    (s.matrix[(r + 3, c)] - v[r]).abs() < 2e-6,
                    "{name} v{r}: {} vs {}",
                    s.matrix[(r + 3, c)],
                    v[r]
                );
            }
            if !name.contains("row5") {
                assert!(
                    (an_w.dot(&axis) - w.dot(&axis)).abs() < 2e-6,
                    "{name}: the spin agrees while the gauge is unchanged"
                );
            }
        }
        // Tolerance bound: 0.1 mm on lengths, 1 mrad on angles and base rotations.
        let tol: Vec<f64> = s
            .names
            .iter()
            .map(|n| {
                if n.ends_with(".a")
                    || n.ends_with(".d")
                    || n.ends_with(".x")
                    || n.ends_with(".y")
                    || n.ends_with(".z")
                {
                    1e-4
                } else {
                    1e-3
                }
            })
            .collect();
        let (pos, rot) = s.tolerance_bound(&tol).unwrap();
        assert!(
            pos > 1e-4 && pos < 0.05 && rot > 1e-3 && rot < 1.0,
            "{pos} m, {rot} rad"
        );
        assert!(s.tolerance_bound(&tol[1..]).is_err());
    }
}
