//! Workspace sweeps (issue 6, first part): grid validation, measures against the device
//! analysis, volume estimates converging with resolution, cone directions.

mod common;

use common::sweep;
use hd2::device::{Classification, DeviceModel};
use hd2::record::Record;
use hd2::workspace::{
    Directions, Grid, OrientationPlan, SweepPlan, cone_directions, evaluate_pose,
};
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
    assert_eq!(g.count(), 27.0);
    // Issue 24: a grid too large to count in a usize said "18446744073709551615 poses".
    let huge = Grid::new(lo, Vector3::repeat(0.32), 1e-9).unwrap();
    let dirs = Directions::Axes(vec![Vector3::y()]);
    let e = SweepPlan::new(&hd2(), huge, &dirs, 20.0, false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("has 3.277e25 poses (3.277e25 points × 1 axes)")
            && !e.contains("18446744073709551615"),
        "{e}"
    );
    let e = SweepPlan::new(&hd2(), Grid::new(lo, hi, 1e-4).unwrap(), &dirs, 20.0, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("has 1003003001 poses"), "{e}");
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
        let poses = sweep(&dev, &g, &[Vector3::y()]);
        let s = SweepPlan::new(&dev, g, &Directions::Axes(vec![Vector3::y()]), 100.0, true)
            .unwrap()
            .summarize(&poses, 0.0)
            .unwrap();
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
    let never = std::sync::atomic::AtomicBool::new(false);
    let at = |axis: Vector3<f64>, tilt: f64, count: usize| {
        let cone = Directions::Cone { axis, tilt, count };
        OrientationPlan::new(&dev, *home.translation(), &cone, false)
            .unwrap()
            .run(&never)
            .unwrap()
    };
    let (poses, summary) = at(axis, 0.5, 40);
    assert_eq!(poses.len(), 40);
    assert!(poses[0].reachable && poses.iter().filter(|p| p.reachable).count() >= 30);
    assert_eq!(
        summary.reachable,
        poses.iter().filter(|p| p.reachable).count()
    );
    let (flipped, _) = at(-axis, 0.0, 1);
    assert!(!flipped[0].reachable || flipped[0].condition > poses[0].condition);
    // Checked before it runs: a non-finite point, a size past the limit (not allocated), and
    // a stop.
    let cone = Directions::Cone {
        axis,
        tilt: 0.5,
        count: 100_000_000_000,
    };
    let e = OrientationPlan::new(&dev, *home.translation(), &cone, false).unwrap_err();
    assert!(
        matches!(
            e,
            hd2::Error::PlanArgument {
                argument: "size",
                ..
            }
        ),
        "{e}"
    );
    let nan = Vector3::new(f64::NAN, 0.0, 0.0);
    let one = Directions::Cone {
        axis,
        tilt: 0.0,
        count: 1,
    };
    let e = OrientationPlan::new(&dev, nan, &one, false).unwrap_err();
    assert!(
        matches!(
            e,
            hd2::Error::PlanArgument {
                argument: "point",
                ..
            }
        ),
        "{e}"
    );
    let stopped = std::sync::atomic::AtomicBool::new(true);
    let plan = OrientationPlan::new(&dev, *home.translation(), &one, false).unwrap();
    assert!(plan.run(&stopped).is_none());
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
    let swept = sweep(&dev, &g, &axes);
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
    use hd2::workspace::{Collect, PoseMeasures};
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    // Far enough out that some poses are unreachable.
    let d = Vector3::new(0.3, 0.2, 0.2);
    let grid = Grid::new(c - d, c + d, 0.05).unwrap();
    let dirs = [Vector3::y(), Vector3::new(0.0, 0.8, 0.6)];
    let plan = SweepPlan::new(&dev, grid, &Directions::Axes(dirs.to_vec()), 20.0, false).unwrap();
    let full = sweep(&dev, &grid, &dirs);
    let lines = plan.line_count();
    let [_, ny, nz] = grid.dims();
    assert_eq!(lines, ny * nz);
    for cuts in [
        vec![0, lines],
        vec![0, 1, 5, lines],
        vec![0, 3, 3, lines - 1, lines],
    ] {
        let mut joined = Vec::new();
        for w in cuts.windows(2) {
            let slab = plan.lines(w[0]..w[1]).unwrap();
            assert_eq!(slab.poses(), (w[1] - w[0]) * grid.dims()[0] * 2);
            let mut rows = Collect::default();
            slab.run(&mut rows).unwrap().unwrap();
            joined.extend(rows.poses);
        }
        assert_eq!(joined.len(), full.len());
        for (a, b) in joined.iter().zip(&full) {
            assert_eq!(a.row().map(f64::to_bits), b.row().map(f64::to_bits));
        }
        // The whole plan's summary of the joined slabs is the whole sweep's.
        let mut whole = Collect::default();
        let mut expect = plan.run(&mut whole).unwrap().unwrap().summary;
        let mut got = plan.summarize(&joined, 0.0).unwrap();
        (got.wall_time_s, got.poses_per_second) = (0.0, 0.0);
        (expect.wall_time_s, expect.poses_per_second) = (0.0, 0.0);
        assert_eq!(got, expect);
    }
    assert!(plan.lines(0..lines + 1).is_err());
    assert!(plan.summarize(&full[1..], 0.0).is_err());
    assert!(plan.summarize(&full, f64::NAN).is_err());
    for p in &full {
        let back = PoseMeasures::from_row(&p.row()).unwrap();
        assert_eq!(back.row().map(f64::to_bits), p.row().map(f64::to_bits));
        assert_eq!(back.class, p.class);
    }
    assert!(full.iter().any(|p| p.reachable) && full.iter().any(|p| !p.reachable));
    let mut bad = full[0].row();
    bad[6] = 0.5;
    assert!(PoseMeasures::from_row(&bad).is_err());
    bad[6] = 1.0;
    bad[15] = 7.0;
    assert!(PoseMeasures::from_row(&bad).is_err());
    assert!(PoseMeasures::from_row(&bad[..15]).is_err());
    // The schema: one name per row value, the point and the axis each one 3-column field.
    assert_eq!(PoseMeasures::names().len(), bad.len());
    let fields = PoseMeasures::fields();
    assert_eq!((fields[0].0, fields[0].2.clone()), ("point", 0..3));
    assert_eq!((fields[1].0, fields[1].2.clone()), ("axis", 3..6));
}

/// A test observer: counts slabs, keeps the rows, replays them or not, can stop or fail.
struct Rows {
    rows: Vec<hd2::workspace::PoseMeasures>,
    slabs: usize,
    replays: bool,
    replayed: usize,
    stop: bool,
    fail_at: Option<usize>,
}

impl Rows {
    fn new(replays: bool) -> Self {
        Self {
            rows: Vec::new(),
            slabs: 0,
            replays,
            replayed: 0,
            stop: false,
            fail_at: None,
        }
    }
}

impl hd2::workspace::SweepObserver for Rows {
    type Error = hd2::Error;
    fn stopped(&self) -> bool {
        self.stop
    }
    fn poses(&mut self, p: &[hd2::workspace::PoseMeasures]) -> hd2::Result<()> {
        self.slabs += 1;
        if Some(self.slabs) == self.fail_at {
            return Err(hd2::Error::InvalidArgument {
                reason: "disk full".into(),
            });
        }
        self.rows.extend_from_slice(p);
        Ok(())
    }
    fn replays(&self) -> bool {
        self.replays
    }
    fn replay(&mut self, visit: &mut dyn FnMut(&hd2::workspace::PoseMeasures)) -> hd2::Result<()> {
        self.replayed += 1;
        self.rows.iter().for_each(visit);
        Ok(())
    }
}

/// Issue 14: the plan hands out slabs that concatenate to exactly the whole sweep's table,
/// with the whole sweep's summary (but timing) — medians included, found by the core from the
/// observer's replay or from the values it kept — whatever the slab size; a stop gives `None`;
/// an observer error ends the sweep with that error.
#[test]
fn streamed_slabs_are_the_whole_sweep() {
    use hd2::workspace::Collect;
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let grid = Grid::new(c - Vector3::repeat(0.08), c + Vector3::repeat(0.08), 0.04).unwrap();
    let axis = dev.home_axis().unwrap().unwrap();
    let cone = Directions::Cone {
        axis,
        tilt: 0.3,
        count: 3,
    };
    let plan = SweepPlan::new(&dev, grid, &cone, 20.0, false).unwrap();
    assert_eq!(plan.directions(), cone_directions(&axis, 0.3, 3).unwrap());
    let mut table = Collect::default();
    let mut expect = plan.run(&mut table).unwrap().unwrap().summary;
    let whole = table.poses;
    assert_eq!(whole.len(), 125 * 3);
    // The medians against a sort of the reachable values (rank ⌊n / 2⌋).
    let mut cond: Vec<f64> = whole
        .iter()
        .filter(|p| p.reachable)
        .map(|p| p.condition)
        .collect();
    cond.sort_by(f64::total_cmp);
    assert_eq!(expect.median_condition, cond[cond.len() / 2]);
    assert!(expect.median_sigma_min.is_finite());
    for lines in [1, 2, 7, 25, 100] {
        for replays in [true, false] {
            let mut rows = Rows::new(replays);
            let mut got = plan
                .clone()
                .with_slab_poses(lines * 15)
                .run(&mut rows)
                .unwrap()
                .unwrap()
                .summary;
            assert_eq!(rows.slabs, 25usize.div_ceil(lines));
            assert_eq!(rows.rows, whole, "{lines} lines a slab");
            assert_eq!(rows.replayed, if replays { 4 } else { 0 });
            (got.wall_time_s, got.poses_per_second) = (0.0, 0.0);
            (expect.wall_time_s, expect.poses_per_second) = (0.0, 0.0);
            assert_eq!(got, expect);
        }
    }
    let mut stopped = Rows::new(true);
    stopped.stop = true;
    assert_eq!(plan.run(&mut stopped).unwrap(), None);
    let mut failing = Rows::new(true);
    failing.fail_at = Some(3);
    let r = plan.clone().with_slab_poses(15).run(&mut failing);
    assert!(r.unwrap_err().to_string().contains("disk full"));
    assert_eq!(failing.slabs, 3);
}

/// The plan checks everything before it runs: the threshold, the axes, the size (counted
/// before the axes are made), and it reports its size for a budget.
#[test]
fn plans_check_before_they_run() {
    use hd2::workspace::{Keeping, MAX_POSES};
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let grid = Grid::new(c - Vector3::repeat(0.08), c + Vector3::repeat(0.08), 0.04).unwrap();
    let y = Directions::Axes(vec![Vector3::y()]);
    for t in [0.5, 1.0, f64::NAN, f64::INFINITY] {
        let e = SweepPlan::new(&dev, grid, &y, t, false).unwrap_err();
        assert!(e.to_string().contains("threshold"), "{e}");
    }
    let e = SweepPlan::new(&dev, grid, &Directions::Axes(vec![]), 20.0, false).unwrap_err();
    assert!(e.to_string().contains("at least one handle axis"), "{e}");
    let e = SweepPlan::new(
        &dev,
        grid,
        &Directions::Axes(vec![Vector3::y(), Vector3::zeros()]),
        20.0,
        false,
    )
    .unwrap_err();
    assert!(e.to_string().contains("axis 1"), "{e}");
    // 1e11 axes: refused by count, never allocated; with force the cone itself refuses.
    let huge = Directions::Cone {
        axis: Vector3::z(),
        tilt: 0.5,
        count: 100_000_000_000,
    };
    let e = SweepPlan::new(&dev, grid, &huge, 20.0, false).unwrap_err();
    assert!(
        e.to_string().contains(&format!("limit of {MAX_POSES}")),
        "{e}"
    );
    assert!(SweepPlan::new(&dev, grid, &huge, 20.0, true).is_err());
    // A tilt of 0 is the axis alone, whatever the count.
    let flat = Directions::Cone {
        axis: Vector3::z(),
        tilt: 0.0,
        count: 9,
    };
    assert_eq!(flat.count(), 1);
    let plan = SweepPlan::new(&dev, grid, &flat, 20.0, false).unwrap();
    assert_eq!((plan.poses(), plan.directions().len()), (125, 1));
    // Sizes: a table held costs at least its rows; a streamed run holds less a pose than it
    // writes, and its maps are bounded.
    let table = plan.estimate(Keeping::Table);
    assert_eq!(table.memory.count, 125);
    assert!(table.memory.each >= 8 * 16 && table.files.each == 0);
    let streamed = plan.clone().with_maps().estimate(Keeping::Streamed);
    assert!(streamed.files.each >= 8 * 16 + 48);
    assert!(streamed.memory.each < table.memory.each + 8 * 16 + 48);
    assert_eq!(
        streamed.clone().times(2).memory.total(),
        2 * streamed.memory.total()
    );
}

/// The maps a plan collects: the cloud is every reachable pose (one stride, under the cloud's
/// bound), each slice cell the best condition over the axes at its point, computed here from
/// the table; the same over slabs of lines and whole.
#[test]
fn plan_maps_come_from_the_table() {
    use hd2::workspace::Collect;
    let dev = hd2();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let grid = Grid::new(c - Vector3::repeat(0.2), c + Vector3::repeat(0.2), 0.04).unwrap();
    let axis = dev.home_axis().unwrap().unwrap();
    let cone = Directions::Cone {
        axis,
        tilt: 0.3,
        count: 2,
    };
    let plan = SweepPlan::new(&dev, grid, &cone, 20.0, false)
        .unwrap()
        .with_maps();
    for slab in [7, 1 << 20] {
        let mut table = Collect::default();
        let r = plan
            .clone()
            .with_slab_poses(slab)
            .run(&mut table)
            .unwrap()
            .unwrap();
        let maps = r.maps.unwrap();
        let poses = table.poses;
        assert_eq!(maps.cloud_stride, 1);
        let reach: Vec<_> = poses.iter().filter(|p| p.reachable).collect();
        assert_eq!(maps.cloud.len(), reach.len());
        for (q, p) in maps.cloud.iter().zip(&reach) {
            assert_eq!(
                q[..5],
                [p.point.x, p.point.y, p.point.z, p.condition, p.sigma_min]
            );
        }
        let [nx, ny, nz] = grid.dims();
        let heights = grid.slice_heights();
        assert_eq!(heights, vec![0, (nz - 1) / 3, 2 * (nz - 1) / 3, nz - 1]);
        assert_eq!(maps.slices.len(), 4);
        for (s, &iz) in maps.slices.iter().zip(&heights) {
            assert_eq!((s.nx, s.ny), (nx, ny));
            assert!((s.z - (grid.min.z + iz as f64 * grid.resolution)).abs() < 1e-15);
            for iy in 0..ny {
                for ix in 0..nx {
                    let point = ix + nx * (iy + ny * iz);
                    let best = poses[2 * point..2 * point + 2]
                        .iter()
                        .filter(|p| p.reachable)
                        .map(|p| p.condition)
                        .fold(f64::NAN, f64::min);
                    let v = s.values[iy * nx + ix];
                    assert!(v == best || (v.is_nan() && best.is_nan()), "{v} vs {best}");
                }
            }
        }
        assert!(
            maps.slices
                .iter()
                .any(|s| s.values.iter().any(|v| v.is_nan()))
        );
        assert!(
            maps.slices
                .iter()
                .any(|s| s.values.iter().any(|v| v.is_finite()))
        );
    }
}
