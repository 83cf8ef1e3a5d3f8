//! Workspace sweeps (issue 6, first part): grid validation, measures against the device
//! analysis, volume estimates converging with resolution, cone directions.

use hd2::device::{Classification, DeviceModel};
use hd2::workspace::{Grid, cone_directions, evaluate_pose, orientation_sweep, summarize, sweep};
use nalgebra::Vector3;

fn hd2() -> DeviceModel {
    DeviceModel::hd2().unwrap()
}

#[test]
fn bad_grids_are_errors() {
    let (lo, hi) = (Vector3::zeros(), Vector3::repeat(0.1));
    assert!(
        Grid::new(hi, lo, 0.01)
            .unwrap_err()
            .to_string()
            .contains("x max")
    );
    assert!(
        Grid::new(lo, Vector3::new(0.1, 0.0, 0.1), 0.01)
            .unwrap_err()
            .to_string()
            .contains("y max")
    );
    assert!(
        Grid::new(lo, hi, 0.0)
            .unwrap_err()
            .to_string()
            .contains("resolution")
    );
    assert!(Grid::new(lo, hi, f64::NAN).is_err());
    assert!(Grid::new(Vector3::new(f64::INFINITY, 0.0, 0.0), hi, 0.01).is_err());
    let g = Grid::new(lo, hi, 0.05).unwrap();
    assert_eq!(g.dims(), [3, 3, 3]);
    assert_eq!(g.point(26), hi);
    assert!(cone_directions(&Vector3::zeros(), 0.1, 3).is_err());
    // Issue 14: 1e11 axes aborted on allocation; above a sweep's limit it is an error.
    let e = cone_directions(&Vector3::z(), 0.5, 100_000_000_000).unwrap_err();
    assert!(e.to_string().contains("100000000000 handle axes"), "{e}");
}

#[test]
fn cone_directions_stay_inside_the_cone() {
    let axis = Vector3::y();
    let dirs = cone_directions(&axis, 0.3, 20).unwrap();
    assert_eq!(dirs.len(), 20);
    assert!((dirs[0] - axis).norm() < 1e-12);
    for d in &dirs {
        assert!((d.norm() - 1.0).abs() < 1e-12);
        assert!(d.dot(&axis).acos() <= 0.3 + 1e-12);
    }
    assert!(
        (dirs[19].dot(&axis).acos() - 0.3).abs() < 1e-12,
        "the last one on the rim"
    );
}

#[test]
fn pose_measures_match_the_device_analysis() {
    let dev = hd2();
    let home = dev.home_handle().unwrap().unwrap();
    let p = *home.translation();
    let m = evaluate_pose(&dev, &p, &Vector3::y());
    assert!(m.reachable && m.closure_residual < 1e-12);
    let a = dev.analyze(dev.home().unwrap()).unwrap();
    assert!((m.condition - a.condition).abs() < 1e-9 * a.condition);
    assert!((m.sigma_min - a.singular_values.device[4]).abs() < 1e-12);
    assert_eq!(m.class, Some(Classification::Regular));
    let far = evaluate_pose(&dev, &Vector3::new(1.0, 0.0, 0.0), &Vector3::y());
    assert!(!far.reachable && far.class.is_none() && far.condition.is_nan());
}

/// Reachable volume of a box around the nominal point: refining the grid changes the estimate
/// by little (the boundary cells shrink).
#[test]
fn volume_estimates_converge() {
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let half = Vector3::new(0.16, 0.16, 0.16);
    let volume = |res: f64| {
        let g = Grid::new(c - half, c + half, res).unwrap();
        let poses = sweep(&dev, &g, &[Vector3::y()], &|_| {});
        let s = summarize(&g, 1, &poses, 100.0);
        (s.reachable_volume, s)
    };
    let (coarse, _) = volume(0.04);
    let (fine, s) = volume(0.02);
    eprintln!("reachable volume: 4 cm grid {coarse:.5} m³, 2 cm grid {fine:.5} m³; {s:?}");
    assert!(fine > 0.0 && coarse > 0.0);
    assert!(((coarse - fine) / fine).abs() < 0.25, "{coarse} vs {fine}");
    assert!(
        s.reachable_poses < s.poses,
        "the box reaches past the workspace"
    );
    assert!(s.well_conditioned_volume <= s.reachable_volume);
    assert_eq!(s.class_counts.iter().sum::<usize>(), s.reachable_poses);
}

/// At the nominal point small tilts are reachable and well conditioned; tilting the handle all
/// the way (a half turn) is not.
#[test]
fn orientation_workspace_at_the_nominal_point() {
    let dev = hd2();
    let home = dev.home_handle().unwrap().unwrap();
    let axis = home.rotation().rotate(&Vector3::z());
    let dirs = cone_directions(&axis, 0.5, 40).unwrap();
    let poses = orientation_sweep(&dev, home.translation(), &dirs);
    assert_eq!(poses.len(), 40);
    assert!(poses[0].reachable && poses.iter().filter(|p| p.reachable).count() >= 30);
    let flipped = orientation_sweep(&dev, home.translation(), &[-axis]);
    assert!(!flipped[0].reachable || flipped[0].condition > poses[0].condition);
}

/// The lean evaluator (Jacobi singular values of the four small matrices after one
/// allocation-free update) against the full analysis at the same joint vector, on every point
/// of a grid that reaches past the workspace, for two handle axes; and the continuation sweep
/// against independent per-pose evaluation from home.
#[test]
fn lean_evaluator_equals_the_full_analysis() {
    use hd2::workspace::Evaluator;
    let dev = hd2();
    let home = dev.home_handle().unwrap().unwrap();
    let c = *home.translation();
    let g = Grid::new(c - Vector3::repeat(0.2), c + Vector3::repeat(0.2), 0.05).unwrap();
    let axes = [
        home.rotation().rotate(&Vector3::z()),
        Vector3::new(0.3, 1.0, 0.2).normalize(),
    ];
    let mut ev = Evaluator::new(&dev);
    let (mut checked, mut classes) = (0, std::collections::HashSet::new());
    for i in 0..g.len() {
        for axis in &axes {
            let m = ev.evaluate(&g.point(i), axis, None).unwrap();
            if !m.reachable {
                assert!(m.class.is_none() || m.closure_residual >= 1e-9);
                continue;
            }
            let a = dev.analyze(ev.solution()).unwrap();
            let sv = &a.singular_values;
            let close = |x: f64, y: f64, what: &str| {
                assert!(
                    (x - y).abs() <= 1e-10 * (1.0 + y.abs())
                        || (x.is_infinite() && y.is_infinite()),
                    "{what} at {:?}: {x} vs {y}",
                    g.point(i)
                )
            };
            close(m.sigma_min, *sv.device.last().unwrap(), "σ_min");
            close(m.sigma_max, sv.device[0], "σ_max");
            // Near a singularity κ is noise over noise: compare its inverse σ_min/σ_max.
            close(1.0 / m.condition, 1.0 / a.condition, "1/condition");
            close(m.manipulability, a.manipulability, "manipulability");
            close(m.paper_minima[0], *sv.active.last().unwrap(), "J_a");
            close(m.paper_minima[1], *sv.passive.last().unwrap(), "J_p");
            close(m.paper_minima[2], *sv.passive_rate_map.last().unwrap(), "S");
            assert_eq!(m.class, Some(a.classification));
            classes.insert(format!("{:?}", a.classification));
            checked += 1;
        }
    }
    assert!(checked > 300, "{checked} reachable poses checked");
    // Continuation along the lines against per-pose evaluation from home: the same reach and,
    // where both reach, mostly the same measures. Where they differ, Newton from home has
    // landed on the arms' other wrist branch (the same handle pose, other joint angles: on
    // this grid only for the tilted axis, with condition numbers a few per cent apart), while
    // the sweep follows the branch of the line's first point.
    let swept = sweep(&dev, &g, &axes, &|_| {});
    let (mut same, mut both, mut fresh_reach) = (0, 0, 0);
    for (k, s) in swept.iter().enumerate() {
        let fresh = evaluate_pose(&dev, &g.point(k / 2), &axes[k % 2]);
        assert_eq!(s.point, fresh.point);
        fresh_reach += usize::from(fresh.reachable);
        if s.reachable && fresh.reachable {
            both += 1;
            same += usize::from((s.condition - fresh.condition).abs() < 1e-8 * fresh.condition);
        }
    }
    let reach = |v: &[hd2::workspace::PoseMeasures]| v.iter().filter(|p| p.reachable).count();
    eprintln!(
        "classes {classes:?}; continuation reaches {} poses, from home {fresh_reach}; equal measures at {same} of {both}",
        reach(&swept)
    );
    assert!(same as f64 >= 0.9 * both as f64, "{same} of {both}");
    assert!((reach(&swept) as f64 - fresh_reach as f64).abs() <= 0.02 * fresh_reach as f64);
}

/// Slabs of grid lines (issue 12's distributed sweep) concatenate to exactly the full sweep,
/// and every row survives the table round trip `row` → `from_row`.
#[test]
fn slabs_of_lines_concatenate_to_the_sweep() {
    use hd2::workspace::{PoseMeasures, sweep_lines};
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    // Far enough out that some poses are unreachable.
    let d = Vector3::new(0.3, 0.2, 0.2);
    let grid = Grid::new(c - d, c + d, 0.05).unwrap();
    let dirs = [Vector3::y(), Vector3::new(0.0, 0.8, 0.6)];
    let full = sweep(&dev, &grid, &dirs, &|_| {});
    let [_, ny, nz] = grid.dims();
    let lines = ny * nz;
    for cuts in [
        vec![0, lines],
        vec![0, 1, 5, lines],
        vec![0, 3, 3, lines - 1, lines],
    ] {
        let mut joined = Vec::new();
        for w in cuts.windows(2) {
            joined.extend(sweep_lines(&dev, &grid, &dirs, w[0]..w[1], &|_| {}).unwrap());
        }
        assert_eq!(joined.len(), full.len());
        for (a, b) in joined.iter().zip(&full) {
            assert_eq!(a.row().map(f64::to_bits), b.row().map(f64::to_bits));
        }
    }
    assert!(sweep_lines(&dev, &grid, &dirs, 0..lines + 1, &|_| {}).is_err());
    for p in &full {
        let back = PoseMeasures::from_row(&p.row()).unwrap();
        assert_eq!(back.row().map(f64::to_bits), p.row().map(f64::to_bits));
        assert_eq!(back.class, p.class);
    }
    assert!(full.iter().any(|p| p.reachable) && full.iter().any(|p| !p.reachable));
    let mut bad = full[0].row();
    bad[6] = 0.5;
    assert!(PoseMeasures::from_row(&bad).is_err());
}

/// Issue 14: the streaming sweep `hd2 workspace` runs hands out slabs that concatenate to
/// exactly the whole sweep's table, with the whole sweep's summary (but timing), whatever the
/// slab size; a stop gives `None`; a sink error ends the sweep with that error.
#[test]
fn streamed_slabs_are_the_whole_sweep() {
    use hd2::workspace::{PoseMeasures, run_sweep, run_sweep_streaming, select_ranks, slab_lines};
    use std::sync::atomic::AtomicBool;
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let grid = Grid::new(c - Vector3::repeat(0.08), c + Vector3::repeat(0.08), 0.04).unwrap();
    let axis = dev.home_axis().unwrap().unwrap();
    let dirs = cone_directions(&axis, 0.3, 3).unwrap();
    let (whole, mut expect) = run_sweep(&dev, &grid, &dirs, 20.0, false, &|_| {}).unwrap();
    assert_eq!(whole.len(), 125 * 3);
    let go = AtomicBool::new(false);
    for lines in [1, 2, 7, 25, 100] {
        let mut rows: Vec<PoseMeasures> = Vec::new();
        let mut slabs = 0;
        let mut got = run_sweep_streaming::<hd2::Error>(
            &dev,
            &grid,
            &dirs,
            20.0,
            false,
            lines,
            &|_| {},
            &go,
            &mut |p| {
                slabs += 1;
                rows.extend_from_slice(p);
                Ok(())
            },
        )
        .unwrap()
        .unwrap();
        assert_eq!(slabs, 25usize.div_ceil(lines));
        assert_eq!(rows, whole, "{lines} lines a slab");
        // The medians are left to the caller (NaN), which finds them from its rows by radix
        // selection: then the summary is the whole sweep's.
        assert!(got.median_condition.is_nan() && got.median_sigma_min.is_nan());
        let k = got.reachable_poses / 2;
        let [s, c] = select_ranks::<(), 2>([k, k], &mut |visit| {
            for p in rows.iter().filter(|p| p.reachable) {
                visit(0, p.sigma_min);
                visit(1, p.condition);
            }
            Ok(())
        })
        .unwrap();
        (got.median_sigma_min, got.median_condition) = (s.unwrap(), c.unwrap());
        (got.wall_time_s, got.poses_per_second) = (0.0, 0.0);
        (expect.wall_time_s, expect.poses_per_second) = (0.0, 0.0);
        assert_eq!(got, expect);
    }
    assert_eq!(slab_lines(&grid, 3, 15), 1);
    assert_eq!(slab_lines(&grid, 3, 100), 6);
    let stopped = AtomicBool::new(true);
    let r = run_sweep_streaming::<hd2::Error>(
        &dev,
        &grid,
        &dirs,
        20.0,
        false,
        1,
        &|_| {},
        &stopped,
        &mut |_| Ok(()),
    );
    assert_eq!(r.unwrap(), None);
    let mut n = 0;
    let r = run_sweep_streaming::<hd2::Error>(
        &dev,
        &grid,
        &dirs,
        20.0,
        false,
        1,
        &|_| {},
        &go,
        &mut |_| {
            n += 1;
            if n == 3 {
                Err(hd2::Error::InvalidArgument {
                    reason: "disk full".into(),
                })
            } else {
                Ok(())
            }
        },
    );
    assert!(r.unwrap_err().to_string().contains("disk full"));
    assert_eq!(n, 3);
}
