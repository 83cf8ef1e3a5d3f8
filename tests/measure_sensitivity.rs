//! Design sensitivities of the device measures and the tolerance analysis (issue 6): the
//! derivatives of σ_min and κ against independent routes (moving a motor instead of its θ
//! offset, translation invariance, second-order Taylor remainders), parameter naming and
//! errors, tolerance specs, and the first-order tolerance bound against re-assembled devices
//! with every parameter perturbed at once.

mod common;

use hd2::device::{AssemblyOptions, DeviceModel, ToleranceSpec};
use hd2::workspace::{Directions, Grid, ToleranceAt, TolerancePlan};
use nalgebra::Vector3;

fn moved(dev: &DeviceModel, which: usize, by: f64) -> Vec<f64> {
    let home = dev.home().unwrap().to_vec();
    let mut a = actives(dev, &home);
    a[which] += by;
    // The offset is deliberately inconsistent: the floated motor takes it back (any move).
    let floating = AssemblyOptions {
        max_floated_motion: f64::INFINITY,
        ..AssemblyOptions::default()
    };
    dev.assemble(&a, Some(&home), &floating).unwrap().q
}

fn actives(dev: &DeviceModel, q: &[f64]) -> Vec<f64> {
    dev.active_values(q).unwrap()
}

/// (σ_min, κ) of the device assembled from `a` near `q`.
fn measures(dev: &DeviceModel, a: &[f64], q: &[f64]) -> (f64, f64) {
    let s = dev
        .assemble(a, Some(q), &AssemblyOptions::default())
        .unwrap();
    let an = dev.analyze(&s.q).unwrap();
    (*an.singular_values.device.last().unwrap(), an.condition)
}

#[test]
fn parameter_names_are_the_sensitivity_columns_and_bad_names_are_errors() {
    let dev = DeviceModel::hd2().unwrap();
    let q = moved(&dev, 0, 0.1);
    assert_eq!(dev.parameter_names(), dev.sensitivity(&q).unwrap().names);
    for bad in [
        "C.base.x",
        "A.base.q",
        "A.row9.a",
        "A.row1.beta",
        "A.rowx.a",
        "A",
        "",
    ] {
        let e = dev.with_parameter(bad, 1e-3).unwrap_err().to_string();
        assert!(
            e.contains("unknown design parameter") && e.contains(&format!("'{bad}'")),
            "{bad}: {e}"
        );
    }
    assert!(dev.with_parameter("A.row1.a", f64::NAN).is_err());
    // A change of L2 is a change of the row-1 `a` of arm A only.
    let m = dev.with_parameter("A.row1.a", 0.01).unwrap();
    let (a0, a1) = (
        dev.arms()[0].arm.dh().unwrap().rows[1].a,
        m.arms()[0].arm.dh().unwrap().rows[1].a,
    );
    assert!((a1 - a0 - 0.01).abs() < 1e-15);
    assert_eq!(m.arms()[1], dev.arms()[1]);
    assert!(dev.measure_sensitivity(&q, 0.0).is_err());
    // Steps that measure round-off (or nothing: 1e-300 changes no parameter) are refused.
    for tiny in [1e-300, 1e-12, 9.9e-9] {
        match dev.measure_sensitivity(&q, tiny) {
            Err(hd2::Error::InvalidArgument { reason }) => assert!(reason.contains("[1e-8, 0.1)")),
            other => panic!("step {tiny}: expected an error, got {other:?}"),
        }
    }
}

#[test]
fn measure_derivatives_agree_with_independent_routes() {
    let dev = DeviceModel::hd2().unwrap();
    for q in [moved(&dev, 0, 0.1), moved(&dev, 4, -0.08)] {
        let ms = dev.measure_sensitivity(&q, 1e-5).unwrap();
        let col = |n: &str| ms.names.iter().position(|x| x == n).unwrap();
        let an = dev.analyze(&q).unwrap();
        assert!((ms.sigma_min - an.singular_values.device.last().unwrap()).abs() < 1e-15);
        // The last rows' a and α break the shared handle axis: no derivative, named as such.
        assert_eq!(
            ms.structural(),
            vec!["A.row5.alpha", "A.row5.a", "B.row5.alpha", "B.row5.a"]
        );
        let a = actives(&dev, &q);
        let floated = dev.sensitivity(&q).unwrap().floated;
        // θ offset of motor g ≡ moving motor g (the model is not rebuilt on this route).
        for (g, name) in [
            (1usize, "A.row1.theta"),
            (2, "A.row2.theta"),
            (4, "B.row1.theta"),
        ] {
            if floated == Some(g) {
                continue;
            }
            let h = 1e-5;
            let (mut ap, mut am) = (a.clone(), a.clone());
            ap[g] += h;
            am[g] -= h;
            let (p, m) = (measures(&dev, &ap, &q), measures(&dev, &am, &q));
            let (ds, dk) = ((p.0 - m.0) / (2.0 * h), (p.1 - m.1) / (2.0 * h));
            let (gs, gk) = (
                ms.d_sigma_min[col(name)].unwrap(),
                ms.d_condition[col(name)].unwrap(),
            );
            assert!(
                (gs - ds).abs() < 1e-6 * (1.0 + ds.abs()),
                "{name}: {gs} vs {ds}"
            );
            assert!(
                (gk - dk).abs() < 1e-6 * (1.0 + dk.abs()),
                "{name}: {gk} vs {dk}"
            );
            assert!(ds.abs() > 1e-3, "{name}: a derivative that can fail ({ds})");
        }
        // Moving every base together moves the whole device: nothing changes.
        for axis in ["x", "y", "z"] {
            let s = ms.d_sigma_min[col(&format!("A.base.{axis}"))].unwrap()
                + ms.d_sigma_min[col(&format!("B.base.{axis}"))].unwrap();
            let k = ms.d_condition[col(&format!("A.base.{axis}"))].unwrap()
                + ms.d_condition[col(&format!("B.base.{axis}"))].unwrap();
            assert!(s.abs() < 1e-7 && k.abs() < 1e-6, "{axis}: {s} {k}");
        }
        // Taylor: the remainder of the first-order prediction shrinks as Δ² (a wrong
        // derivative leaves a remainder ∝ Δ).
        for name in ["A.row1.a", "B.row3.d", "A.base.ry", "B.row3.alpha"] {
            let g = ms.d_sigma_min[col(name)].unwrap();
            let rem = |d: f64| {
                let m = dev.with_parameter(name, d).unwrap();
                let (s, _) = measures(&m, &a, &q);
                (s - ms.sigma_min - g * d).abs()
            };
            let (r1, r2) = (rem(2e-3), rem(1e-3));
            assert!(
                r2 < 0.3 * r1 + 1e-12 && r2 < 1e-4,
                "{name}: remainders {r1:.3e} → {r2:.3e}"
            );
        }
    }
}

#[test]
fn tolerance_specs_resolve_by_kind_and_pattern() {
    let dev = DeviceModel::hd2().unwrap();
    let names = dev.parameter_names();
    let spec = ToleranceSpec {
        length: 2e-4,
        angle: 3e-3,
        overrides: vec![("A.row1.*".into(), 0.0), ("*.base.r*".into(), 1e-2)],
    };
    let t = spec.resolve(&names).unwrap();
    for (n, t) in names.iter().zip(&t) {
        let expected = if n.starts_with("A.row1.") {
            0.0
        } else if n.contains(".base.r") {
            1e-2
        } else if n.ends_with(".a") || n.ends_with(".d") || n.contains(".base.") {
            2e-4
        } else {
            3e-3
        };
        assert_eq!(*t, expected, "{n}");
    }
    let bad = ToleranceSpec {
        overrides: vec![("A.row7.*".into(), 1.0)],
        ..ToleranceSpec::default()
    };
    assert!(
        bad.resolve(&names)
            .unwrap_err()
            .to_string()
            .contains("'A.row7.*'")
    );
    let neg = ToleranceSpec {
        length: -1.0,
        ..ToleranceSpec::default()
    };
    assert!(neg.resolve(&names).is_err());
}

/// The bound is an upper bound of the real error of a device with every parameter off by its
/// tolerance at once (sign patterns, re-assembled with the motors held), and it is not loose by
/// orders of magnitude: the worst of the patterns reaches a fair fraction of it.
#[test]
fn tolerance_bound_bounds_reassembled_devices() {
    let dev = DeviceModel::hd2().unwrap();
    let q = moved(&dev, 0, 0.1);
    let names = dev.parameter_names();
    // The last rows' a, α jam the handle spin: a tolerance there is not a small error.
    let spec = ToleranceSpec {
        length: 2e-5,
        angle: 2e-4,
        overrides: vec![("*.row5.a".into(), 0.0), ("*.row5.alpha".into(), 0.0)],
    };
    let tol = spec.resolve(&names).unwrap();
    let s = dev.sensitivity(&q).unwrap();
    let (pos, _rot) = s.tolerance_bound(&tol).unwrap();
    let a = actives(&dev, &q);
    let nominal = dev
        .assemble(&a, Some(&q), &AssemblyOptions::default())
        .unwrap();
    let mut worst: f64 = 0.0;
    // Signs: all +, all −, the sign of each column's x, y, z velocity (the bound's vertices
    // for each axis), and a few pseudo-random patterns.
    let mut patterns: Vec<Vec<f64>> = vec![vec![1.0; names.len()], vec![-1.0; names.len()]];
    for r in 3..6 {
        patterns.push(
            (0..names.len())
                .map(|c| s.matrix[(r, c)].signum())
                .collect(),
        );
    }
    let mut seed = 12345u64;
    for _ in 0..4 {
        patterns.push(
            (0..names.len())
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                    if seed >> 63 == 0 { 1.0 } else { -1.0 }
                })
                .collect(),
        );
    }
    for signs in &patterns {
        let mut m = dev.clone();
        for (j, n) in names.iter().enumerate() {
            if tol[j] > 0.0 {
                m = m.with_parameter(n, signs[j] * tol[j]).unwrap();
            }
        }
        let st = m
            .assemble(&a, Some(&q), &AssemblyOptions::default())
            .unwrap();
        let err = (st.handle_pose.translation() - nominal.handle_pose.translation()).norm();
        assert!(err <= pos * 1.01, "error {err:.3e} m > bound {pos:.3e} m");
        worst = worst.max(err);
    }
    assert!(worst > 0.3 * pos, "worst {worst:.3e} of bound {pos:.3e}");
}

/// The bounds of a tolerance plan over `grid` × `axes`, run to the end.
fn tolerance_sweep(
    dev: &DeviceModel,
    grid: &Grid,
    axes: &[Vector3<f64>],
    tol: &[f64],
) -> hd2::Result<Vec<ToleranceAt>> {
    let never = std::sync::atomic::AtomicBool::new(false);
    let plan = TolerancePlan::new(dev, *grid, &Directions::Axes(axes.to_vec()), tol)?;
    Ok(plan.run(&never).expect("not stopped").bounds)
}

#[test]
fn tolerance_sweep_covers_the_grid_and_checks_lengths() {
    let dev = DeviceModel::hd2().unwrap();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let axis = dev
        .home_handle()
        .unwrap()
        .unwrap()
        .rotation()
        .rotate(&Vector3::z());
    let grid = Grid::new(c - Vector3::repeat(0.02), c + Vector3::repeat(0.02), 0.02).unwrap();
    let tol = ToleranceSpec::default()
        .resolve(&dev.parameter_names())
        .unwrap();
    let out = tolerance_sweep(&dev, &grid, &[axis], &tol).unwrap();
    assert_eq!(out.len(), 27);
    assert!(out.iter().all(|t| t.reachable));
    // Each pose's bound is the one of the sensitivities at that pose's IK solution.
    let p = &out[13];
    assert!((p.point - c).norm() < 1e-12);
    let st = dev.inverse(&p.point, &axis, 0.0, None).unwrap();
    let (pos, rot) = dev
        .sensitivity(&st.q)
        .unwrap()
        .tolerance_bound(&tol)
        .unwrap();
    assert!((p.position - pos).abs() < 1e-15 && (p.orientation - rot).abs() < 1e-15);
    // The bound varies over the workspace (the lever arms change).
    let (lo, hi) = out.iter().fold((f64::INFINITY, 0.0f64), |(l, h), t| {
        (l.min(t.position), h.max(t.position))
    });
    assert!(hi > 1.05 * lo, "{lo} {hi}");
    // Checked before it runs, each refusal naming its argument: the tolerance count, a negative
    // or NaN tolerance, no axis, a zero axis, a size past the limit (not allocated), and a stop.
    let refused = |grid: &Grid, axes: Vec<Vector3<f64>>, tol: &[f64]| match TolerancePlan::new(
        &dev,
        *grid,
        &Directions::Axes(axes),
        tol,
    ) {
        Err(hd2::Error::PlanArgument { argument, .. }) => argument,
        other => panic!("not refused as a plan argument: {other:?}"),
    };
    assert_eq!(refused(&grid, vec![axis], &tol[1..]), "tolerances");
    let mut bad = tol.clone();
    bad[3] = -1e-4;
    assert_eq!(refused(&grid, vec![axis], &bad), "tolerances");
    bad[3] = f64::NAN;
    assert_eq!(refused(&grid, vec![axis], &bad), "tolerances");
    assert_eq!(refused(&grid, vec![], &tol), "axes");
    assert_eq!(refused(&grid, vec![Vector3::zeros()], &tol), "axes");
    let huge = Grid::new(c - Vector3::repeat(1.0), c + Vector3::repeat(1.0), 1e-3).unwrap();
    assert_eq!(refused(&huge, vec![axis], &tol), "size");
    let plan = TolerancePlan::new(&dev, grid, &Directions::Axes(vec![axis]), &tol).unwrap();
    assert_eq!(plan.poses(), 27);
    let e = plan.estimate();
    assert_eq!((e.memory.count, e.files.count), (27, 27));
    assert!(e.memory.each >= 9 * 8 && e.files.each >= 9 * 8);
    let stopped = std::sync::atomic::AtomicBool::new(true);
    assert!(plan.run(&stopped).is_none());
    // The summary aggregates the reachable bounds: its median is the 14th smallest of 27.
    let never = std::sync::atomic::AtomicBool::new(false);
    let report = plan.run(&never).unwrap();
    let mut sorted: Vec<f64> = out.iter().map(|t| t.position).collect();
    sorted.sort_by(f64::total_cmp);
    let s = &report.summary;
    assert_eq!((s.points, s.reachable), (27, 27));
    assert_eq!(s.position_bound_m.median, Some(sorted[13]));
    assert_eq!(
        (s.position_bound_m.min, s.position_bound_m.max),
        (Some(sorted[0]), Some(sorted[26]))
    );
    assert!(s.wall_time_s > 0.0);
    // The same traversal as the workspace sweep: the same poses are reachable, on a grid that
    // reaches past the workspace.
    let wide = Grid::new(c - Vector3::repeat(0.2), c + Vector3::repeat(0.2), 0.05).unwrap();
    let t = tolerance_sweep(&dev, &wide, &[axis], &tol).unwrap();
    let w = common::sweep(&dev, &wide, &[axis]);
    assert!(
        t.iter()
            .zip(&w)
            .all(|(a, b)| a.reachable == b.reachable && a.point == b.point)
    );
    assert!(t.iter().any(|a| !a.reachable) && t.iter().any(|a| a.reachable));
}
