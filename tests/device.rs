//! In-parallel devices (issue 4): mobility, dependent twists, elimination, admissible rates,
//! J_T through every arm, finite differences along admissible motions, closure after assembly
//! and IK, statics by virtual work, and a configuration near each singularity class.

use std::f64::consts::{FRAC_PI_2, PI};

use hd2::Error;
use hd2::arm::{ArmModel, DhConvention, DhRow};
use hd2::device::{
    AssemblyOptions, Classification, DeviceArm, DeviceData, DeviceModel, Hd2Dimensions,
    compute_system_jacobian, handle_rotation, torques, update, wrench,
};
use hd2::lie::{Se3, So3, Wrench};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

fn hd2() -> DeviceModel {
    DeviceModel::hd2().unwrap()
}

fn actives(dev: &DeviceModel, q: &[f64]) -> Vec<f64> {
    dev.active_values(q).unwrap()
}

fn passives(dev: &DeviceModel, q: &[f64]) -> Vec<f64> {
    dev.passive_values(q).unwrap()
}

/// Deterministic pseudo-random numbers in [−1, 1].
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

/// Assembly that accepts any floated-motor move: for building configurations from motor
/// offsets that are deliberately inconsistent (the floated motor makes them compatible).
fn floating() -> AssemblyOptions {
    AssemblyOptions {
        max_floated_motion: f64::INFINITY,
        ..AssemblyOptions::default()
    }
}

/// A few assembled configurations around home (moved by random admissible-ish active offsets).
fn configurations(dev: &DeviceModel) -> Vec<Vec<f64>> {
    let home = dev.home().unwrap().to_vec();
    let mut out = vec![home.clone()];
    for seed in 1..6 {
        let mut a = actives(dev, &home);
        for (x, d) in a.iter_mut().zip(noise(6, seed)) {
            *x += 0.15 * d;
        }
        out.push(dev.assemble(&a, Some(&home), &floating()).unwrap().q);
    }
    out
}

#[test]
fn mobility_report_of_the_hd2() {
    let dev = hd2();
    let a = dev.analyze(dev.home().unwrap()).unwrap();
    let m = a.mobility;
    assert_eq!(
        (m.joints, m.loop_equations, m.rank, m.mobility),
        (12, 6, 6, 6)
    );
    assert_eq!((m.idle, m.controlled, m.active, m.redundancy), (1, 5, 6, 1));
    assert_eq!(a.classification, Classification::Regular);
    assert_eq!(a.passive_jacobian.shape(), (6, 5));
    assert_eq!(a.active_jacobian.shape(), (6, 6));
    assert_eq!(a.passive_rate_map.shape(), (5, 6));
    assert_eq!(a.admissible_basis.shape(), (6, 5));
    assert_eq!(a.device_jacobian.shape(), (6, 5));
}

#[test]
fn dependent_twist_is_detected_with_either_sign() {
    let dev = hd2();
    let d = dev.dependent_twists();
    assert_eq!(d.len(), 1);
    assert_eq!(
        (
            d[0].first_arm,
            d[0].first_joint,
            d[0].second_arm,
            d[0].second_joint,
            d[0].sign
        ),
        (0, 5, 1, 5, 1.0)
    );
    assert!(d[0].eliminated);
    assert_eq!(
        dev.passive_names(),
        ["A.q4", "A.q5", "A.q6", "B.q4", "B.q5"]
    );
    assert_eq!(
        dev.active_names(),
        ["A.q1", "A.q2", "A.q3", "B.q1", "B.q2", "B.q3"]
    );
    // A verbatim copy of Table 1 for B (d6 = −L7) needs its handle frame flipped to close the
    // loop, and then $6^B = −$6^A.
    let dims = Hd2Dimensions::default();
    let a = DeviceArm {
        arm: dims.arm("A", -1.0).unwrap(),
        base: Se3::identity(),
        handle: Se3::identity(),
    };
    let b = DeviceArm {
        arm: dims.arm("B", -1.0).unwrap(),
        base: Se3::from_translation(Vector3::new(0.0, -dims.spacing, 0.0)),
        handle: Se3::new(So3::rx(PI), Vector3::zeros()),
    };
    let verbatim = DeviceModel::new("verbatim", vec![a, b], Some(dims.l2)).unwrap();
    assert_eq!(verbatim.dependent_twists()[0].sign, -1.0);
    let state = verbatim
        .inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None)
        .unwrap();
    assert!(state.closure_residual < 1e-12);
    let an = verbatim.analyze(&state.q).unwrap();
    assert_eq!(an.classification, Classification::Regular);
    assert_eq!(an.mobility.controlled, 5);
    // The analysis at q reports the coincidence with its sign.
    assert!(
        an.dependent_twists
            .iter()
            .any(|t| t.first_joint == 5 && t.second_joint == 5 && t.sign == -1.0 && t.eliminated)
    );
}

#[test]
fn internal_wrench_is_the_handle_squeeze_when_l6_is_zero() {
    let dev = hd2();
    for q in configurations(&dev) {
        let a = dev.analyze(&q).unwrap();
        let n = a.internal_wrench.column(0);
        assert!((n.norm() - 1.0).abs() < 1e-14);
        // A pure force (no moment about {W}'s origin, the handle mid-point) ...
        assert!(n.rows(0, 3).amax() < 1e-12, "moment part {}", n.rows(0, 3));
        // ... along the handle axis.
        let axis = a.tip_poses[0].rotation().rotate(&Vector3::z());
        let f = Vector3::new(n[3], n[4], n[5]);
        assert!(f.cross(&axis).norm() < 1e-12);
    }
}

/// `c θ̇_a` is (up to sign) the rate of change of the distance between the two U-joint
/// centres, which with L6 = 0 depend on the actives only: the handle-length condition.
#[test]
fn compatibility_row_is_the_handle_length_rate() {
    let dev = hd2();
    let h = 1e-6;
    for (i, q) in configurations(&dev).into_iter().enumerate() {
        let a = dev.analyze(&q).unwrap();
        let c = a.compatibility.row(0).transpose();
        let rate = DVector::from_vec(noise(6, 100 + i as u64));
        let distance = |q: &[f64]| {
            let ua = dev.arms()[0].base.transform_point(
                dev.arms()[0].arm.frames(&q[dev.arm_range(0)]).unwrap()[5].translation(),
            );
            let ub = dev.arms()[1].base.transform_point(
                dev.arms()[1].arm.frames(&q[dev.arm_range(1)]).unwrap()[5].translation(),
            );
            (ua - ub).norm()
        };
        let shifted = |s: f64| {
            let mut qq = q.clone();
            for (g, &(k, j)) in dev.active_joints().iter().enumerate() {
                qq[dev.arm_range(k).start + j] += s * rate[g];
            }
            qq
        };
        let fd = (distance(&shifted(h)) - distance(&shifted(-h))) / (2.0 * h);
        let ct = c.dot(&rate);
        assert!(
            (ct.abs() - fd.abs()).abs() < 1e-8 && (ct.abs() > 1e-3),
            "c·θ̇ = {ct}, d|u_A − u_B|/dt = {fd}"
        );
    }
}

#[test]
fn admissible_basis_is_orthonormal_and_compatible() {
    let dev = hd2();
    for q in configurations(&dev) {
        let a = dev.analyze(&q).unwrap();
        let n = &a.admissible_basis;
        assert!((n.transpose() * n - DMatrix::identity(5, 5)).amax() < 1e-14);
        assert!((&a.compatibility * n).amax() < 1e-14, "c N = 0");
        assert!(a.closure_residual < 1e-12);
    }
}

#[test]
fn system_jacobian_agrees_through_both_arms_only_on_admissible_rates() {
    let dev = hd2();
    for q in configurations(&dev) {
        let a = dev.analyze(&q).unwrap();
        let on = ((&a.system_jacobian - &a.system_jacobian_b) * &a.admissible_basis).amax();
        assert!(on < 1e-12, "through A vs B on admissible rates: {on:e}");
        // Off the admissible set (along cᵀ) they differ.
        let c = a.compatibility.row(0).transpose();
        let off = ((&a.system_jacobian - &a.system_jacobian_b) * c.normalize()).amax();
        assert!(
            off > 1e-3,
            "the two J_T must differ off the admissible set: {off:e}"
        );
        assert!((&a.system_jacobian * &a.admissible_basis - &a.device_jacobian).amax() < 1e-14);
    }
}

/// `S` and `J_T` against central differences of assembled configurations along admissible
/// active motions (the floated active's second-order correction is measured, not ignored).
#[test]
fn passive_rate_map_and_device_jacobian_match_finite_differences() {
    let dev = hd2();
    let h = 1e-5;
    let opts = AssemblyOptions::default();
    for (i, q) in configurations(&dev).into_iter().enumerate() {
        let a = dev.analyze(&q).unwrap();
        let u = DVector::from_vec(noise(5, 200 + i as u64));
        let rate = &a.admissible_basis * u;
        let qa = actives(&dev, &q);
        let step = |s: f64| {
            let target: Vec<f64> = qa.iter().zip(rate.iter()).map(|(x, r)| x + s * r).collect();
            dev.assemble(&target, Some(&q), &opts).unwrap()
        };
        let (p, m) = (step(h), step(-h));
        let dq = |f: fn(&DeviceModel, &[f64]) -> Vec<f64>| {
            DVector::from_iterator(
                f(&dev, &p.q).len(),
                f(&dev, &p.q)
                    .iter()
                    .zip(f(&dev, &m.q))
                    .map(|(a, b)| (a - b) / (2.0 * h)),
            )
        };
        let active_rate = dq(actives);
        assert!(
            (&active_rate - &rate).amax() < 1e-4,
            "floated correction is second order"
        );
        let passive_rate = dq(passives);
        let err = (&a.passive_rate_map * &active_rate - passive_rate).amax();
        assert!(err < 1e-7, "S vs FD: {err:e}");
        // Handle twist in {W}: ω from the rotation log, v of {W}'s origin (the handle point).
        let (hp, hm) = (p.handle_pose, m.handle_pose);
        let w = (*hp.rotation() * hm.rotation().inverse()).log() / (2.0 * h);
        let v = (hp.translation() - hm.translation()) / (2.0 * h);
        let twist = Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z);
        let predicted = &a.system_jacobian * &active_rate;
        let err = (DVector::from_column_slice(twist.as_slice()) - predicted).amax();
        assert!(err < 1e-7, "J_T vs FD: {err:e}");
    }
}

#[test]
fn assembly_and_ik_close_the_loop() {
    let dev = hd2();
    let dims = Hd2Dimensions::default();
    let home = dev.home().unwrap().to_vec();
    // IK golden: the home handle is the nominal pose.
    let st = dev
        .inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None)
        .unwrap();
    assert!(st.closure_residual < 1e-12);
    assert!((st.handle_pose.translation() - dims.nominal_point()).amax() < 1e-12);
    assert!((st.handle_pose.rotation().rotate(&Vector3::z()) - Vector3::y()).amax() < 1e-12);
    // IK at other poses, tilted and spun.
    for (i, d) in [(0.02, 0.01, -0.03), (-0.03, 0.02, 0.04), (0.0, -0.02, 0.0)]
        .iter()
        .enumerate()
    {
        let point = dims.nominal_point() + Vector3::new(d.0, d.1, d.2);
        let axis = Vector3::new(0.2 * d.0 * 10.0, 1.0, -0.1 * i as f64).normalize();
        let st = dev
            .inverse(&point, &axis, 0.3 * i as f64, Some(&home))
            .unwrap();
        assert!(
            st.closure_residual < 1e-12,
            "IK closure {:e}",
            st.closure_residual
        );
        let rot = handle_rotation(&axis, 0.3 * i as f64).unwrap();
        assert!((st.handle_pose.rotation().matrix() - rot.matrix()).amax() < 1e-12);
        // Assembly from those actives (a compatible set) recovers the same configuration.
        let a = actives(&dev, &st.q);
        let back = dev
            .assemble(&a, Some(&home), &AssemblyOptions::default())
            .unwrap();
        assert!(back.closure_residual < 1e-12);
        assert!(
            back.floated[0].1.abs() < 1e-9,
            "compatible actives need no float: {:?}",
            back.floated
        );
        assert!((back.handle_pose.translation() - point).amax() < 1e-10);
    }
    // Incompatible actives: the floated active (largest |c_k|) moves, and the loop closes.
    let mut a = actives(&dev, &home);
    a[1] += 0.05;
    let st = dev.assemble(&a, None, &AssemblyOptions::default()).unwrap();
    assert!(st.closure_residual < 1e-12);
    assert!(st.floated[0].1.abs() > 1e-4);
    // Least squares instead: passives only, residual reported.
    let ls = dev
        .assemble(
            &a,
            None,
            &AssemblyOptions {
                float_active: false,
                ..Default::default()
            },
        )
        .unwrap();
    assert!(ls.closure_residual > 1e-4 && ls.floated.is_empty());
}

#[test]
fn position_errors_are_clear() {
    let dev = hd2();
    let far = Vector3::new(2.0, 0.0, 0.0);
    match dev.inverse(&far, &Vector3::y(), 0.0, None) {
        Err(Error::Unreachable { reason }) => assert!(reason.contains("arm 'A'"), "{reason}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        dev.inverse(&Vector3::zeros(), &Vector3::zeros(), 0.0, None),
        Err(Error::ZeroVector { .. })
    ));
    assert!(matches!(
        dev.assemble(&[0.0; 5], None, &AssemblyOptions::default()),
        Err(Error::WrongLength { .. })
    ));
    let err = dev
        .assemble(
            &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0],
            None,
            &AssemblyOptions::default(),
        )
        .unwrap_err();
    assert!(err.to_string().contains("A.q2"), "{err}");
    // Picking actives and passives out of a joint vector checks it like every other entry point.
    assert!(matches!(
        dev.active_values(&[0.0; 11]),
        Err(Error::WrongLength {
            expected: 12,
            got: 11,
            ..
        })
    ));
    let mut bad = dev.home().unwrap().to_vec();
    bad[7] = f64::NAN;
    assert!(dev.passive_values(&bad).is_err() && dev.active_values(&bad).is_err());
    // In the HD² the motors are joints 1–3 of each arm and the kept passives A.4–6, B.4–5.
    let q: Vec<f64> = (0..12).map(f64::from).collect();
    assert_eq!(
        dev.active_values(&q).unwrap(),
        [0.0, 1.0, 2.0, 6.0, 7.0, 8.0]
    );
    assert_eq!(dev.passive_values(&q).unwrap(), [3.0, 4.0, 5.0, 9.0, 10.0]);
    // Actives no configuration can close (the arms pulled apart): NotConverged.
    let mut a = actives(&dev, dev.home().unwrap());
    a[0] = 1.5;
    a[3] = -1.5;
    let opts = AssemblyOptions {
        max_iterations: 30,
        ..Default::default()
    };
    assert!(matches!(
        dev.assemble(&a, None, &opts),
        Err(Error::NotConverged { .. })
    ));
    // Joint limits are enforced by IK.
    let dims = Hd2Dimensions::default();
    let mut arm_a = dims.arm("A", -1.0).unwrap().joints().to_vec();
    arm_a[0].limits = Some([0.0, 0.1]);
    let limited = ArmModel::new("A", arm_a, *dims.arm("A", -1.0).unwrap().tip()).unwrap();
    let dev2 = DeviceModel::new(
        "limited",
        vec![
            DeviceArm {
                arm: limited,
                base: Se3::identity(),
                handle: Se3::identity(),
            },
            DeviceArm {
                arm: dims.arm("B", 1.0).unwrap(),
                base: Se3::from_translation(Vector3::new(0.0, -0.3, 0.0)),
                handle: Se3::identity(),
            },
        ],
        None,
    )
    .unwrap();
    match dev2.inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None) {
        Err(Error::LimitViolation { joint, .. }) => assert_eq!(joint, "A.q1"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_devices_are_rejected() {
    let dims = Hd2Dimensions::default();
    let arm = DeviceArm {
        arm: dims.arm("A", -1.0).unwrap(),
        base: Se3::identity(),
        handle: Se3::identity(),
    };
    assert!(
        DeviceModel::new("one", vec![arm.clone()], None)
            .unwrap_err()
            .to_string()
            .contains("at least 2 arms")
    );
    assert!(
        DeviceModel::new("dup", vec![arm.clone(), arm.clone()], None)
            .unwrap_err()
            .to_string()
            .contains("duplicate arm name")
    );
    let mut b = arm.clone();
    b.arm = dims.arm("B", 1.0).unwrap();
    assert!(
        DeviceModel::new("l", vec![arm, b], Some(-1.0))
            .unwrap_err()
            .to_string()
            .contains("length_scale")
    );
}

/// Virtual work: `τ · θ̇_a = w_c · (B_cᵀ J_T θ̇_a)` for admissible rates; the squeeze does no
/// work; `wrench(torques(w))` returns the renderable part; the moment about the handle axis is
/// dropped and reported.
#[test]
fn statics_by_virtual_work() {
    let dev = hd2();
    let mut data = DeviceData::new(&dev);
    for (i, q) in configurations(&dev).into_iter().enumerate() {
        update(&dev, &mut data, &q).unwrap();
        let an = dev.analyze(&q).unwrap();
        let wv = Vector6::from_column_slice(&noise(6, 300 + i as u64));
        let w = Wrench::from_vector(&wv);
        let mut tau = [0.0; 6];
        let report = torques(&mut data, &w, &[2.5], &mut tau).unwrap();
        let tau_v = DVector::from_column_slice(&tau);
        let bc = &an.controlled_basis;
        let w_kept = bc * (bc.transpose() * DVector::from_column_slice(wv.as_slice()));
        for k in 0..5 {
            let rate = an.admissible_basis.column(k);
            let twist = &an.system_jacobian * rate;
            let lhs = tau_v.dot(&rate);
            let rhs = w_kept.dot(&twist);
            assert!((lhs - rhs).abs() < 1e-12, "virtual work {lhs} vs {rhs}");
        }
        // The dropped part is the moment about the handle axis.
        let axis = an.tip_poses[0].rotation().rotate(&Vector3::z());
        assert!(report.dropped.force.amax() < 1e-14);
        assert!(report.dropped.moment.cross(&axis).norm() < 1e-14);
        assert!(
            (report.dropped.moment.dot(&axis) - wv.fixed_rows::<3>(0).dot(&axis)).abs() < 1e-14
        );
        // Round trip.
        let mut squeeze = [0.0];
        let back = wrench(&mut data, &tau, &mut squeeze).unwrap();
        assert!((DVector::from_column_slice(back.to_vector().as_slice()) - &w_kept).amax() < 1e-10);
        assert!((squeeze[0] - 2.5).abs() < 1e-10);
        // The squeeze alone: torques along cᵀ, no work on admissible motion.
        let mut t_sq = [0.0; 6];
        torques(&mut data, &Wrench::default(), &[1.0], &mut t_sq).unwrap();
        let c = an.compatibility.row(0).transpose();
        assert!((DVector::from_column_slice(&t_sq) - &c).amax() < 1e-14);
        assert!(
            (an.admissible_basis.transpose() * DVector::from_column_slice(&t_sq)).amax() < 1e-13
        );
    }
    // Bad input.
    let mut tau = [0.0; 5];
    assert!(torques(&mut data, &Wrench::default(), &[], &mut tau).is_err());
    let mut tau = [0.0; 6];
    assert!(torques(&mut data, &Wrench::default(), &[1.0, 2.0], &mut tau).is_err());
    let nan = Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    assert!(torques(&mut data, &nan, &[], &mut tau).is_err());
}

fn spin_of(h: &Se3) -> (Vector3<f64>, f64) {
    let axis = h.rotation().rotate(&Vector3::z());
    let r0 = handle_rotation(&axis, 0.0).unwrap();
    let m = (r0.inverse() * *h.rotation()).matrix().clone_owned();
    (axis, m[(1, 0)].atan2(m[(0, 0)]))
}

fn paper_minima(a: &hd2::device::Analysis) -> [f64; 3] {
    let sv = &a.singular_values;
    [
        *sv.active.last().unwrap(),
        *sv.passive.last().unwrap(),
        *sv.passive_rate_map.last().unwrap(),
    ]
}

/// Arm A stretched (forearm in line with the upper arm): a serial singularity at the workspace
/// boundary that none of the paper's three tests sees.
#[test]
fn stretched_arm_is_serial_and_the_paper_tests_miss_it() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let mut q = home.clone();
    q[2] = FRAC_PI_2; // A.q3: forearm along the upper arm
    let ha = dev.handle_pose(0, &q[dev.arm_range(0)]).unwrap();
    let (axis, spin) = spin_of(&ha);
    let st = dev
        .inverse(ha.translation(), &axis, spin, Some(&q))
        .unwrap();
    assert!(st.closure_residual < 1e-12);
    let a = dev.analyze(&st.q).unwrap();
    assert_eq!(a.classification, Classification::Serial);
    assert!(a.singular_values.device.last().unwrap() < &1e-8);
    assert!(a.serial_arms.contains(&0));
    for m in paper_minima(&a) {
        assert!(
            m > 1e-3,
            "the paper's tests stay regular: {:?}",
            paper_minima(&a)
        );
    }
    // Near it: regular but badly conditioned.
    q[2] = FRAC_PI_2 - 1e-3;
    let ha = dev.handle_pose(0, &q[dev.arm_range(0)]).unwrap();
    let (axis, spin) = spin_of(&ha);
    let near = dev
        .analyze(
            &dev.inverse(ha.translation(), &axis, spin, Some(&q))
                .unwrap()
                .q,
        )
        .unwrap();
    assert_eq!(near.classification, Classification::Regular);
    assert!(near.condition > 100.0, "condition {}", near.condition);
}

/// Forearm A along the handle axis (L6 = 0): J_p loses rank (the paper's second test fires)
/// and its null passive motion only spins passives (idle, not a parallel singularity) — but the
/// lost passive rank takes a compatibility row with it: four admissible rates for five
/// controlled directions, so the handle has lost one. Issue 14 found the old answer ("idle",
/// condition 6.4) silently wrong: the class is serial, σ_min 0, condition ∞, and an independent
/// count (the handle twists over the null space of [J_A, −J_B], less the spin) agrees.
#[test]
fn forearm_along_handle_loses_a_controlled_direction() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let frames = dev.arms()[0].arm.frames(&home[dev.arm_range(0)]).unwrap();
    let forearm = frames[4].rotation().rotate(&Vector3::z());
    let ua = frames[5].translation();
    let axis = -forearm;
    let mid = ua - axis * Hd2Dimensions::default().l7; // A's frame {6} = u_A + d6 z6, d6 = −L7
    let st = dev.inverse(&mid, &axis, 0.0, Some(&home)).unwrap();
    assert!(st.closure_residual < 1e-12);
    let a = dev.analyze(&st.q).unwrap();
    assert_eq!(a.classification, Classification::Serial);
    assert!(
        a.singular_values.passive.last().unwrap() < &1e-8,
        "paper's J_p test fires"
    );
    assert_eq!(a.mobility.idle, 2);
    assert_eq!(
        (a.mobility.controlled, dev.generic_controlled()),
        (4, Some(5))
    );
    assert_eq!(a.singular_values.device.len(), 5);
    assert_eq!(*a.singular_values.device.last().unwrap(), 0.0);
    assert!(a.condition.is_infinite());
    assert_eq!(independent_controlled(&a, &dev, &st.q), 4);
    // Both statics refuse here (a wrench along the lost direction cannot be rendered).
    let mut data = hd2::device::DeviceData::new(&dev);
    hd2::device::update(&dev, &mut data, &st.q).unwrap();
    let mut tau = [0.0; 6];
    let w = hd2::lie::Wrench::new(Vector3::zeros(), Vector3::z());
    assert!(matches!(
        hd2::device::torques(&mut data, &w, &[], &mut tau),
        Err(hd2::Error::Singular {
            rank: 4,
            expected: 5,
            ..
        })
    ));
    assert!(hd2::device::wrench(&mut data, &tau, &mut [0.0; 2]).is_err());
    // Home: five by both counts, regular.
    let h = dev.analyze(&home).unwrap();
    assert_eq!(h.classification, Classification::Regular);
    assert_eq!(
        (
            h.mobility.controlled,
            independent_controlled(&h, &dev, &home)
        ),
        (5, 5)
    );
}

/// Controlled handle directions by an independent count: the rank of arm 0's handle twists
/// over the null space of the loop Jacobian `[J_A, −J_B]` (full SVD), less the idle spin about
/// the handle axis, which lies in that range.
fn independent_controlled(a: &hd2::device::Analysis, dev: &DeviceModel, q: &[f64]) -> usize {
    let (ja, jb) = (&a.arm_jacobians[0], &a.arm_jacobians[1]);
    let (na, nb) = (ja.ncols(), jb.ncols());
    let mut lp = nalgebra::DMatrix::zeros(6, na + nb);
    lp.view_mut((0, 0), (6, na)).copy_from(ja);
    lp.view_mut((0, na), (6, nb)).copy_from(&(-jb));
    // Null space from the eigenvectors of LᵀL with (near-)zero eigenvalues.
    let eig = (lp.transpose() * &lp).symmetric_eigen();
    let top = eig.eigenvalues.amax();
    // Eigenvalues are σ², accurate to ε·top: the null ones come out near 1e-16·top.
    let null: Vec<usize> = (0..na + nb)
        .filter(|&i| eig.eigenvalues[i] <= 1e-10 * top)
        .collect();
    let h = dev.handle_pose(0, &q[dev.arm_range(0)]).unwrap();
    let axis = h.rotation().rotate(&Vector3::z());
    let mut t = nalgebra::DMatrix::zeros(6, null.len() + 1);
    for (c, &i) in null.iter().enumerate() {
        let v = eig.eigenvectors.column(i);
        t.set_column(c, &(ja * v.rows(0, na)));
    }
    t.view_mut((0, null.len()), (3, 1)).copy_from(&axis);
    let sv = t.singular_values();
    sv.iter().filter(|&&s| s > 1e-9 * sv.amax()).count() - 1
}

/// Both base yaws equal (the arms' planes parallel): J_a loses rank on this whole hypersurface
/// (the paper's first test fires) while the device is regular.
#[test]
fn equal_yaws_make_j_a_singular_but_the_device_regular() {
    let dev = hd2();
    let st = dev
        .inverse(
            &Vector3::new(0.0, -0.3, -0.15),
            &Vector3::y(),
            0.0,
            Some(dev.home().unwrap()),
        )
        .unwrap();
    let (qa1, qb1) = (st.q[0], st.q[6]);
    assert!(
        ((qa1 - qb1).abs() < 1e-9) || ((qa1 - qb1).abs() - PI).abs() < 1e-9,
        "yaws {qa1} {qb1}"
    );
    let a = dev.analyze(&st.q).unwrap();
    assert!(
        a.singular_values.active.last().unwrap() < &1e-8,
        "{:?}",
        a.singular_values.active
    );
    assert_eq!(a.classification, Classification::Regular);
    assert!(a.singular_values.device.last().unwrap() > &1e-3);
}

/// A planar five-bar as a 2-arm device (active + passive + passive coupler, active + passive):
/// with the distal links collinear, J_p's null motion moves the handle — parallel.
fn five_bar() -> DeviceModel {
    let r = |active: bool| DhRow {
        active,
        ..DhRow::revolute(0.0, 1.0, 0.0, 0.0)
    };
    let a = ArmModel::from_dh(
        "A",
        &[
            r(true),
            r(false),
            DhRow {
                active: false,
                ..DhRow::revolute(0.0, 0.0, 0.0, 0.0)
            },
        ],
        DhConvention::Standard,
        None,
    )
    .unwrap();
    let b = ArmModel::from_dh("B", &[r(true), r(false)], DhConvention::Standard, None).unwrap();
    DeviceModel::new(
        "five-bar",
        vec![
            DeviceArm {
                arm: a,
                base: Se3::identity(),
                handle: Se3::identity(),
            },
            DeviceArm {
                arm: b,
                base: Se3::from_translation(Vector3::new(2.0, 0.0, 0.0)),
                handle: Se3::identity(),
            },
        ],
        Some(1.0),
    )
    .unwrap()
}

#[test]
fn five_bar_parallel_singularity_and_generality() {
    let dev = five_bar();
    assert!(dev.dependent_twists().is_empty());
    // Collinear distal links: elbows (0,1), (2,1), handle (1,1).
    let q = [FRAC_PI_2, -FRAC_PI_2, PI, FRAC_PI_2, FRAC_PI_2];
    let a = dev.analyze(&q).unwrap();
    assert!(a.closure_residual < 1e-15);
    assert_eq!(a.classification, Classification::Parallel);
    // The loop Jacobian keeps its rank (the actives fill in), so the extra motion shows as idle.
    assert_eq!(
        (a.mobility.joints, a.mobility.mobility, a.mobility.idle),
        (5, 2, 1)
    );
    // A regular configuration: lift the handle to (1, 1.5) by assembly from nearby actives.
    let st = dev
        .assemble(
            &[FRAC_PI_2 - 0.3, FRAC_PI_2 + 0.3],
            Some(&[FRAC_PI_2 - 0.3, -0.5, PI, FRAC_PI_2 + 0.3, 0.5]),
            &AssemblyOptions::default(),
        )
        .unwrap();
    let r = dev.analyze(&st.q).unwrap();
    assert_eq!(
        r.classification,
        Classification::Regular,
        "{:?}",
        r.singular_values
    );
    assert_eq!(
        (
            r.mobility.mobility,
            r.mobility.controlled,
            r.mobility.redundancy
        ),
        (2, 2, 0)
    );
    assert_eq!(
        r.admissible_basis.ncols(),
        2,
        "no redundancy: every active rate is admissible"
    );
    assert!(((&r.system_jacobian - &r.system_jacobian_b) * &r.admissible_basis).amax() < 1e-12);
}

/// Three PHANToM arms on one handle: one line shared by three arms is one idle motion, so one
/// joint (C's) is eliminated, not two; four-fold redundancy; J_T the same through all three
/// arms on admissible rates.
#[test]
fn three_arms() {
    let dims = Hd2Dimensions::default();
    let c = dims.arm("C", 0.0).unwrap();
    let dev = DeviceModel::new(
        "three",
        vec![
            DeviceArm {
                arm: dims.arm("A", -1.0).unwrap(),
                base: Se3::identity(),
                handle: Se3::identity(),
            },
            DeviceArm {
                arm: dims.arm("B", 1.0).unwrap(),
                base: Se3::from_translation(Vector3::new(0.0, -0.3, 0.0)),
                handle: Se3::identity(),
            },
            DeviceArm {
                arm: c,
                base: Se3::new(So3::rz(PI), Vector3::new(0.45, -0.15, 0.0)),
                handle: Se3::identity(),
            },
        ],
        Some(dims.l2),
    )
    .unwrap();
    let d = dev.dependent_twists();
    assert_eq!(d.len(), 2);
    assert_eq!(
        d.iter()
            .filter(|t| t.eliminated)
            .map(|t| t.second_arm)
            .collect::<Vec<_>>(),
        vec![2]
    );
    assert_eq!(dev.passive_joints().len(), 8);
    let st = dev
        .inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None)
        .unwrap();
    assert!(st.closure_residual < 1e-12);
    let a = dev.analyze(&st.q).unwrap();
    let m = a.mobility;
    assert_eq!(
        (
            m.joints,
            m.loop_equations,
            m.rank,
            m.mobility,
            m.idle,
            m.controlled,
            m.active,
            m.redundancy
        ),
        (18, 12, 12, 6, 1, 5, 9, 4)
    );
    assert_eq!(a.admissible_basis.ncols(), 5);
    // The workspace evaluator's general path (twelve loop rows: more than its six-row batch
    // takes) gives the analysis' measures.
    let mut ev = hd2::workspace::Evaluator::new(&dev);
    let pm = ev
        .evaluate(&dims.nominal_point(), &dims.nominal_axis(), Some(&st.q))
        .unwrap();
    assert!(pm.reachable);
    let b = dev.analyze(ev.solution()).unwrap();
    let sv = &b.singular_values;
    for (x, y) in [
        (pm.sigma_min, *sv.device.last().unwrap()),
        (pm.sigma_max, sv.device[0]),
        (pm.manipulability, b.manipulability),
        (pm.paper_minima[0], *sv.active.last().unwrap()),
        (pm.paper_minima[1], *sv.passive.last().unwrap()),
        (pm.paper_minima[2], *sv.passive_rate_map.last().unwrap()),
    ] {
        assert!(
            x > 0.0 && (x - y).abs() <= 1e-10 * (1.0 + y.abs()),
            "{x} vs {y}"
        );
    }
    assert_eq!(pm.class, Some(b.classification));
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, &st.q).unwrap();
    let n = data.admissible_basis().into_owned();
    let jt0 = data.system_jacobian(0).clone();
    for k in 1..3 {
        let jtk = compute_system_jacobian(&dev, &mut data, k).unwrap();
        assert!(((&jt0 - jtk) * &n).amax() < 1e-12);
        assert!(
            (&jt0 - jtk).amax() > 1e-3,
            "they differ off the admissible set"
        );
    }
    assert_eq!(a.classification, Classification::Regular);
}

/// The arm Jacobians in `{W}` against central differences of each arm's handle frame, for
/// bases rotated off the world axes (the update skips the rotation only for world-aligned
/// bases): `[ω; v]` with `v` of the body point at `{W}`'s origin, the handle point of arm 0.
#[test]
fn arm_jacobians_in_w_match_differences_with_rotated_bases() {
    use hd2::device::{DeviceData, update};
    let dev = DeviceModel::hd2()
        .unwrap()
        .with_parameter("B.base.rz", 0.4)
        .unwrap()
        .with_parameter("B.base.rx", -0.2)
        .unwrap()
        .with_parameter("A.base.ry", 0.3)
        .unwrap();
    let q: Vec<f64> = dev
        .home()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, x)| x + 0.05 * (i as f64).sin())
        .collect();
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, &q).unwrap();
    let p_w = *data.handle_pose(0).translation();
    let h = 1e-6;
    for k in 0..2 {
        let range = dev.arm_range(k);
        for j in 0..range.len() {
            let pose = |d: f64| {
                let mut qk = q[range.clone()].to_vec();
                qk[j] += d;
                dev.handle_pose(k, &qk).unwrap()
            };
            let (p, m) = (pose(h), pose(-h));
            let w = (*p.rotation() * m.rotation().inverse()).log() / (2.0 * h);
            let pk = *data.handle_pose(k).translation();
            let v = (p.translation() - m.translation()) / (2.0 * h) + w.cross(&(p_w - pk));
            let col = data.arm_jacobian(k).column(j);
            for r in 0..3 {
                assert!((col[r] - w[r]).abs() < 1e-8, "arm {k} joint {j} ω{r}");
                assert!((col[r + 3] - v[r]).abs() < 1e-8, "arm {k} joint {j} v{r}");
            }
        }
    }
}

/// A device whose arm has a mimic joint (issue 11): arm A's first joint split into two
/// coaxial halves, the second mimicking the first (`q1b = q1`), so the new arm at `q1/2` is
/// the old one at `q1`. Handle poses agree, the active Jacobian's `q1` column doubles (the
/// chain rule of the substitution) and every other column, the passive rate map and the
/// mobility are unchanged.
#[test]
fn a_device_takes_an_arm_with_a_mimic_joint() {
    use hd2::arm::{Joint, Mimic};
    let dev = hd2();
    let a = &dev.arms()[0];
    let j1 = a.arm.joints()[0].clone();
    let mut joints = vec![Joint {
        offset: 0.5 * j1.offset,
        ..j1.clone()
    }];
    joints.push(Joint {
        name: "q1b".into(),
        offset: 0.5 * j1.offset,
        placement: Se3::identity(),
        limits: None,
        ..j1.clone()
    });
    joints.extend(a.arm.joints()[1..].iter().cloned());
    let mut mimic = vec![None; joints.len()];
    mimic[1] = Some(Mimic {
        master: j1.name.clone(),
        multiplier: 1.0,
        offset: 0.0,
    });
    let arm = ArmModel::with_mimic("A", joints, *a.arm.tip(), mimic).unwrap();
    assert_eq!(
        (arm.dof(), arm.joint_count()),
        (a.arm.dof(), a.arm.dof() + 1)
    );
    let arms = vec![
        DeviceArm {
            arm,
            base: a.base,
            handle: a.handle,
        },
        dev.arms()[1].clone(),
    ];
    let split = DeviceModel::new("split", arms, Some(dev.length_scale())).unwrap();
    let q = dev.home().unwrap().to_vec();
    let mut q2 = q.clone();
    q2[0] *= 0.5;
    for k in 0..2 {
        let (p, p2) = (
            dev.handle_pose(k, &q[dev.arm_range(k)]).unwrap(),
            split.handle_pose(k, &q2[split.arm_range(k)]).unwrap(),
        );
        assert!((p.to_matrix() - p2.to_matrix()).amax() < 1e-13);
    }
    let (x, y) = (dev.analyze(&q).unwrap(), split.analyze(&q2).unwrap());
    assert_eq!(x.active_names, y.active_names);
    assert_eq!(x.mobility, y.mobility);
    let (ja, jb) = (&x.active_jacobian, &y.active_jacobian);
    assert!((jb.column(0) - ja.column(0) * 2.0).amax() < 1e-12);
    assert!((jb.columns(1, ja.ncols() - 1) - ja.columns(1, ja.ncols() - 1)).amax() < 1e-12);
    assert!((&x.passive_jacobian - &y.passive_jacobian).amax() < 1e-12);
}

/// Issue 14: a finite but enormous wrench (1e308) gave inf/NaN torques; now both directions of
/// the statics refuse what overflows, and an ordinary wrench still works in the same data.
#[test]
fn statics_refuse_what_overflows() {
    let dev = hd2();
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, dev.home().unwrap()).unwrap();
    let mut tau = [0.0; 6];
    let huge = Wrench::from_vector(&Vector6::repeat(1e308));
    let e = torques(&mut data, &huge, &[], &mut tau).unwrap_err();
    assert!(matches!(e, Error::NotFinite { .. }), "{e}");
    assert!(tau.iter().all(|t| t.is_finite()));
    let mut squeeze = [0.0; 1];
    let e = wrench(&mut data, &[1e308; 6], &mut squeeze).unwrap_err();
    assert!(matches!(e, Error::NotFinite { .. }), "{e}");
    let w = Wrench::from_vector(&Vector6::new(0.0, 0.0, 0.0, 1.0, -2.0, 0.5));
    torques(&mut data, &w, &[], &mut tau).unwrap();
    assert!(tau.iter().all(|t| t.is_finite()) && tau.iter().any(|t| *t != 0.0));
}

/// Issue 14: `assemble` failed for motor angles 1 000 turns away (6.3e3 rad: one ulp is 9e-13,
/// above the 1e-13 closure tolerance). The angles are solved wrapped and returned as given.
#[test]
fn assembly_a_thousand_turns_away() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let mut a = actives(&dev, &home);
    a[0] += 0.05;
    let near = dev
        .assemble(&a, Some(&home), &AssemblyOptions::default())
        .unwrap();
    let turns = 1000.0 * 2.0 * PI;
    let far_a: Vec<f64> = a.iter().map(|x| x + turns).collect();
    let far = dev
        .assemble(&far_a, Some(&home), &AssemblyOptions::default())
        .unwrap();
    assert!(far.closure_residual < 1e-12, "{}", far.closure_residual);
    assert!((far.handle_pose.translation() - near.handle_pose.translation()).amax() < 1e-9);
    assert_eq!(passives(&dev, &far.q).len(), passives(&dev, &near.q).len());
    for (x, y) in passives(&dev, &far.q).iter().zip(passives(&dev, &near.q)) {
        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
    }
    // The actives come back as given (the floated one moved by what it had to, if at all).
    let floated: Vec<usize> = far.floated.iter().map(|(g, _)| *g).collect();
    for (g, (x, y)) in actives(&dev, &far.q).iter().zip(&far_a).enumerate() {
        if !floated.contains(&g) {
            assert_eq!(x, y);
        }
    }
}

/// Issue 25: `assemble(act + 2πk, guess = home + 2πk)` failed at k = 1000 (the guess's passives
/// 6.3e3 rad away, where one ulp is 9e-13). The guess's revolute joints are wrapped too.
#[test]
fn assembly_with_a_guess_a_thousand_turns_away() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let mut a = actives(&dev, &home);
    a[1] -= 0.04;
    let near = dev
        .assemble(&a, Some(&home), &AssemblyOptions::default())
        .unwrap();
    let turns = 1000.0 * 2.0 * PI;
    let far_a: Vec<f64> = a.iter().map(|x| x + turns).collect();
    let far_guess: Vec<f64> = home.iter().map(|x| x + turns).collect();
    let far = dev
        .assemble(&far_a, Some(&far_guess), &AssemblyOptions::default())
        .unwrap();
    assert!(far.closure_residual < 1e-12, "{}", far.closure_residual);
    assert!((far.handle_pose.translation() - near.handle_pose.translation()).amax() < 1e-12);
    for (x, y) in passives(&dev, &far.q).iter().zip(passives(&dev, &near.q)) {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }
}

/// Issue 25: beside the U-joint lock (L6 = 0, forearm A along the handle) there was a band,
/// 1e-9 < π/2 − q5 ≤ 3e-6, where `analyze` said "idle" with 4 controlled directions (condition
/// 7.04) while the statics worked with 5. One rule now decides the rank of J_p (the update's
/// pivoted QR): walking onto the lock, each configuration is either regular — statics work, 5
/// controlled directions by the mobility count, a finite condition — or serial — statics
/// refused, 4, condition ∞ — and the switch happens once, at the lock.
#[test]
fn no_band_beside_the_u_joint_lock() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let frames = dev.arms()[0].arm.frames(&home[dev.arm_range(0)]).unwrap();
    let forearm = frames[4].rotation().rotate(&Vector3::z());
    let ua = *frames[5].translation();
    let lock = -forearm;
    let perp = forearm.cross(&Vector3::x()).normalize();
    let l7 = Hd2Dimensions::default().l7;
    let mut guess = home.clone();
    let mut singular = Vec::new();
    let deltas = [
        1e-2, 1e-3, 1e-4, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 1e-11,
        1e-12, 1e-13, 0.0,
    ];
    for &delta in &deltas {
        let axis =
            nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(perp), delta)
                * lock;
        let st = dev
            .inverse(&(ua - axis * l7), &axis, 0.0, Some(&guess))
            .unwrap();
        guess = st.q.clone();
        assert!(st.closure_residual < 1e-12, "{delta}");
        let a = dev.analyze(&st.q).unwrap();
        let mut data = DeviceData::new(&dev);
        update(&dev, &mut data, &st.q).unwrap();
        let mut tau = [0.0; 6];
        let w = Wrench::new(Vector3::zeros(), Vector3::z());
        let statics = torques(&mut data, &w, &[], &mut tau);
        let q5 = st.q[4];
        let is_serial = a.classification == Classification::Serial;
        if is_serial {
            assert!(
                statics.is_err() && a.condition.is_infinite(),
                "δ {delta}, q5 {q5}"
            );
            assert_eq!(a.mobility.controlled, 4, "δ {delta}");
        } else {
            assert_eq!(a.classification, Classification::Regular, "δ {delta}");
            assert!(statics.is_ok(), "δ {delta}: {statics:?}");
            assert!(a.condition < 1e3, "δ {delta}: {}", a.condition);
            assert_eq!(a.mobility.controlled, 5, "δ {delta}");
            assert_eq!(data.passive_rank(), 5, "δ {delta}");
        }
        singular.push(is_serial);
    }
    let first = singular
        .iter()
        .position(|&s| s)
        .expect("the lock itself is serial");
    assert!(
        singular[first..].iter().all(|&s| s),
        "{deltas:?}: {singular:?}"
    );
    assert!(
        first > 0 && deltas[first] <= 1e-9,
        "switches at δ = {}",
        deltas[first]
    );
}

/// Issue 25: `Device.hd2(l7=1e-12)` (a handle of zero length: its axis is held by nothing) was
/// "parallel" at every pose yet had condition 1.8–2.8, `torques()` answered, and `hd2 design`
/// scored 0.032 m³ of well-conditioned volume. Now its condition is ∞, the statics refuse, and
/// the design scores no well-conditioned volume; the real design keeps its score.
#[test]
fn a_vanishing_handle_is_a_parallel_singularity_everywhere() {
    let dims = Hd2Dimensions {
        l7: 1e-12,
        ..Hd2Dimensions::default()
    };
    let dev = DeviceModel::hd2_with(&dims).unwrap();
    let home = dev.home().unwrap().to_vec();
    let a = dev.analyze(&home).unwrap();
    assert_eq!(a.classification, Classification::Parallel);
    assert!(a.condition.is_infinite() && a.manipulability == 0.0);
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, &home).unwrap();
    assert!(data.parallel_singular() && data.passive_handle_motion() > 0.1);
    let mut tau = [1.0; 6];
    let w = Wrench::new(Vector3::zeros(), Vector3::z());
    assert!(matches!(
        torques(&mut data, &w, &[], &mut tau),
        Err(Error::Singular { .. })
    ));
    assert_eq!(tau, [0.0; 6], "a refused statics call leaves no torques");
    assert!(wrench(&mut data, &[0.1; 6], &mut [0.0; 2]).is_err());
    // The regular preset at home: no passive motion at all.
    let real = hd2();
    let mut rd = DeviceData::new(&real);
    update(&real, &mut rd, real.home().unwrap()).unwrap();
    assert!(!rd.parallel_singular() && rd.passive_handle_motion() == 0.0);
    let options = hd2::design::ScoreOptions::default();
    let bad = hd2::design::score(dims, &options);
    let good = hd2::design::score(Hd2Dimensions::default(), &options);
    assert!(bad.feasible && bad.reachable_volume > 0.0);
    assert_eq!(bad.well_conditioned_volume, 0.0, "{bad:?}");
    assert!(good.well_conditioned_volume > 0.03, "{good:?}");
}

/// Issue 22 item 6: `assemble(motors)` with the default floated motor, started away from the
/// solution, returned closed configurations with the floated motor moved by 0.43–1.12 rad in
/// 39 of 100 cases (the handle up to 10 cm and 175° from the pose the motors define), with no
/// error. Now, from starts far away on every joint (±1.2 rad, so on other passive branches too),
/// every answer is the pose the motors define — the floated motor within its tolerance — or an
/// error that names the motor; and a start at the solution always succeeds.
#[test]
fn assembly_never_silently_moves_a_motor() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let limit = AssemblyOptions::default().max_floated_motion;
    let (mut solved, mut refused) = (0, 0);
    // Two families of starts: far on every joint (±1.2 rad: other passive branches) for poses
    // near home, and the default start (home) for poses across the workspace (±12 cm, axis
    // tilted up to 1 rad), where Newton used to close the loop on another branch.
    for case in 0..200u64 {
        let wide = case >= 100;
        let (reach, tilt) = if wide { (0.12, 1.0) } else { (0.04, 0.4) };
        let n = noise(6, 1000 + case % 100);
        let point = c + Vector3::new(n[0], n[1], n[2]) * reach;
        let axis = (Vector3::y() + Vector3::new(n[3], 0.0, n[4]) * tilt).normalize();
        let Ok(truth) = dev.inverse(&point, &axis, 0.0, Some(&home)) else {
            continue;
        };
        let motors = actives(&dev, &truth.q);
        // At the solution: always fine, floated motor unmoved.
        let st = dev
            .assemble(&motors, Some(&truth.q), &AssemblyOptions::default())
            .unwrap();
        assert!(
            st.floated.iter().all(|(_, m)| m.abs() < 1e-9),
            "{:?}",
            st.floated
        );
        let far: Vec<f64> = home
            .iter()
            .zip(noise(home.len(), 5000 + case))
            .map(|(h, e)| h + 1.2 * e)
            .collect();
        let guess = if wide { None } else { Some(far.as_slice()) };
        match dev.assemble(&motors, guess, &AssemblyOptions::default()) {
            Ok(st) => {
                solved += 1;
                assert!(st.closure_residual < 1e-12, "case {case}");
                let moved = st.floated.iter().map(|(_, m)| m.abs()).fold(0.0, f64::max);
                assert!(
                    moved <= limit,
                    "case {case}: a motor moved {moved} rad silently"
                );
                let h = st.handle_pose;
                assert!(
                    (h.translation() - point).norm() < 1e-9,
                    "case {case}: handle moved"
                );
                let a = h.rotation().rotate(&Vector3::z());
                assert!(
                    a.cross(&axis).norm() < 1e-9 && a.dot(&axis) > 0.0,
                    "case {case}"
                );
            }
            Err(Error::FloatedMotorMoved { joint, moved, .. }) => {
                refused += 1;
                assert!(dev.active_names().contains(&joint) && moved > limit);
            }
            Err(Error::NotConverged { .. }) => refused += 1,
            Err(e) => panic!("case {case}: {e}"),
        }
    }
    assert!(solved + refused >= 180, "{solved} + {refused}");
    assert!(
        solved >= 170,
        "the retry from the passives alone should rescue most: {solved}/{}",
        solved + refused
    );
    // Inconsistent readings beyond the tolerance: an error naming the motor; allowed, a result.
    let mut bad = actives(&dev, &home);
    bad[1] += 0.3;
    let e = dev
        .assemble(&bad, None, &AssemblyOptions::default())
        .unwrap_err();
    assert!(matches!(e, Error::FloatedMotorMoved { .. }), "{e}");
    assert!(
        e.to_string().contains("A.q") || e.to_string().contains("B.q"),
        "{e}"
    );
    let lenient = AssemblyOptions {
        max_floated_motion: f64::INFINITY,
        ..AssemblyOptions::default()
    };
    let st = dev.assemble(&bad, None, &lenient).unwrap();
    // The inconsistency is shared over the motors (issue 25): their correction as a whole (the
    // weighted 2-norm the limit bounds) exceeds the tolerance.
    let correction = st.floated.iter().map(|(_, m)| m * m).sum::<f64>().sqrt();
    assert!(correction > 0.05, "{:?}", st.floated);
}

/// Issue 22 item 4: inverse kinematics for a whole handle pose; the solution's handle frame is
/// that pose (axis and spin read off the rotation), for spins all round the axis.
#[test]
fn inverse_for_a_whole_pose() {
    let dev = hd2();
    let home = dev.home().unwrap().to_vec();
    let h = dev.home_handle().unwrap().unwrap();
    for (i, spin) in [-3.0, -1.2, 0.0, 0.4, 2.9].iter().enumerate() {
        let n = noise(6, 300 + i as u64);
        let tilt =
            So3::from_axis_angle(&Vector3::new(n[0], n[1], n[2]), 0.3 * n[3].abs() + 0.05).unwrap();
        let r = tilt * *h.rotation() * So3::rz(*spin);
        let p = h.translation() + Vector3::new(n[3], n[4], n[5]) * 0.03;
        let target = Se3::new(r, p);
        let st = dev.inverse_pose(&target, Some(&home)).unwrap();
        assert!(st.closure_residual < 1e-12);
        let got = st.handle_pose;
        assert!((got.translation() - p).amax() < 1e-12, "spin {spin}");
        assert!(
            (got.rotation().matrix() - r.matrix()).amax() < 1e-12,
            "spin {spin}"
        );
    }
}

/// Issue 25 (minor): with inconsistent encoders, which motor floated depended on the path — a
/// warm servo (floating the previous cycle's choice) and a fresh one gave poses 0.23 mm apart
/// where two motors tie for the largest coupling (near x = −9 cm, z = −2.2 cm from the nominal
/// point). Now every coupled motor shares the inconsistency by the smallest correction, which
/// is checked here against its own definition: the corrected readings `a*` are compatible
/// (they close the loop with the motors held), and the correction `a* − a` is orthogonal to
/// every compatible motion — the motor changes that handle moves make, by central differences
/// of inverse kinematics (no part of the closure solve) — so `a*` is the nearest compatible
/// reading set to first order. Assembly from different starts and a warm servo along a path
/// through the tie agree to 1e-10.
#[test]
fn inconsistent_readings_are_shared_by_the_smallest_correction() {
    use hd2::device::Servo;
    let dev = hd2();
    let dims = Hd2Dimensions::default();
    let home = dev.home().unwrap().to_vec();
    let axis0 = dims.nominal_axis();
    let mut servo = Servo::new(dev.clone(), None).unwrap();
    let mut checked = 0;
    for (step, s) in (0..=40).map(|i| (i, -0.11 + 0.001 * i as f64)) {
        let point = dims.nominal_point() + Vector3::new(s, 0.0, -0.022);
        let truth = dev.inverse(&point, &axis0, 0.0, Some(&home)).unwrap();
        let mut readings = actives(&dev, &truth.q);
        readings[2] += 5e-3; // one encoder 5 mrad off
        let st = dev
            .assemble(&readings, Some(&truth.q), &AssemblyOptions::default())
            .unwrap();
        assert!(st.closure_residual < 1e-12);
        let corrected = actives(&dev, &st.q);
        let delta: Vec<f64> = corrected
            .iter()
            .zip(&readings)
            .map(|(c, r)| c - r)
            .collect();
        let size = delta.iter().map(|d| d * d).sum::<f64>().sqrt();
        assert!(size > 1e-4 && size < 5e-3, "correction {size:e}");
        // The moves reported are the correction.
        for (g, m) in &st.floated {
            assert!((m - delta[*g]).abs() < 1e-15);
        }
        // Compatible: the corrected readings close the loop with every motor held.
        let held = dev
            .assemble(
                &corrected,
                Some(&st.q),
                &AssemblyOptions {
                    float_active: false,
                    ..AssemblyOptions::default()
                },
            )
            .unwrap();
        assert!(held.closure_residual < 1e-12, "{:e}", held.closure_residual);
        // Orthogonal to the compatible motions at a*: a(pose) by IK, moved along x, y, z and
        // two tilts of the axis (the spin moves no motor).
        let pose = st.handle_pose;
        let axis = pose.rotation().rotate(&Vector3::z());
        let (e1, e2) = (
            axis.cross(&Vector3::x()).normalize(),
            axis.cross(&Vector3::z()).normalize(),
        );
        let h = 1e-6;
        let motors = |p: Vector3<f64>, a: Vector3<f64>| {
            actives(
                &dev,
                &dev.inverse(&p, &a, spin_of(&pose).1, Some(&st.q))
                    .unwrap()
                    .q,
            )
        };
        let p0 = *pose.translation();
        let moves = [
            (Vector3::x() * h, Vector3::zeros()),
            (Vector3::y() * h, Vector3::zeros()),
            (Vector3::z() * h, Vector3::zeros()),
            (Vector3::zeros(), e1 * h),
            (Vector3::zeros(), e2 * h),
        ];
        for (dp, da) in moves {
            let (ap, am) = (motors(p0 + dp, axis + da), motors(p0 - dp, axis - da));
            let u: Vec<f64> = ap
                .iter()
                .zip(&am)
                .map(|(x, y)| (x - y) / (2.0 * h))
                .collect();
            let un = u.iter().map(|x| x * x).sum::<f64>().sqrt();
            let dot: f64 = u.iter().zip(&delta).map(|(x, y)| x * y).sum();
            assert!(
                dot.abs() < 1e-6 * un * size,
                "x = {s}: the correction is not orthogonal to a compatible motion ({:e})",
                dot / (un * size)
            );
        }
        // The same answer from another start, and from the warm servo walking the path.
        let cold = dev
            .assemble(&readings, Some(&home), &AssemblyOptions::default())
            .unwrap();
        assert!(
            (cold.handle_pose.translation() - p0).norm() < 1e-10,
            "x = {s}: {:e}",
            (cold.handle_pose.translation() - p0).norm()
        );
        let warm = servo.step(&readings, &Wrench::default()).unwrap();
        if step > 0 {
            assert!(
                (warm.handle_pose.translation() - p0).norm() < 1e-10,
                "x = {s}: warm servo {:e} from the assembly",
                (warm.handle_pose.translation() - p0).norm()
            );
            assert!((warm.floated_motion - size).abs() < 1e-10);
        }
        checked += 1;
    }
    assert_eq!(checked, 41);
}
