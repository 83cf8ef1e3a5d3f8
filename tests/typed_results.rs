//! Issue 10: the typed result model and the workflows in the core. Every public entry that
//! used to panic on caller input now returns an error; the one run loop feeds observers; the
//! enum names parse back; the analysis serialises to its documented key list.

use std::ops::ControlFlow;

use hd2::device::{Classification, DeviceData, DeviceModel, update};
use hd2::track::{
    Controller, Integrator, Keep, Simulation, StepRecord, TrackEnd, TrackObserver, TrackOptions,
    TrackPlan, TrackRun, TrackTotals, Trajectory, TrajectoryKind, track,
};
use hd2::workspace::Evaluator;
use nalgebra::Vector3;

/// A run of every record with `observer` (the plan's one run loop).
fn run<O: TrackObserver>(
    dev: &DeviceModel,
    traj: Trajectory,
    options: TrackOptions,
    observer: &mut O,
) -> hd2::Result<TrackRun> {
    TrackPlan::new(dev, traj, options, Keep::All)?.run(observer)
}

fn hd2() -> DeviceModel {
    DeviceModel::hd2().unwrap()
}

#[test]
fn malformed_samples_are_errors_not_panics() {
    let dev = hd2();
    let empty = Trajectory::Samples {
        t: vec![],
        x: vec![],
        axis: None,
    };
    assert!(track(&dev, empty, TrackOptions::default()).is_err());
    let mismatched = Trajectory::Samples {
        t: vec![0.0, 0.5, 1.0],
        x: vec![Vector3::zeros()],
        axis: None,
    };
    let e = track(&dev, mismatched, TrackOptions::default()).unwrap_err();
    assert!(e.to_string().contains("same number of rows"), "{e}");
    let short_axes = Trajectory::Samples {
        t: vec![0.0, 1.0],
        x: vec![Vector3::zeros(); 2],
        axis: Some(vec![]),
    };
    assert!(track(&dev, short_axes, TrackOptions::default()).is_err());
}

#[test]
fn out_of_range_indices_are_errors() {
    let dev = hd2();
    let e = dev.handle_pose(5, &[0.0; 6]).unwrap_err();
    assert!(e.to_string().contains("arm index 5"), "{e}");
    assert!(dev.arm(2).is_err() && dev.arm(1).is_ok());
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, dev.home().unwrap()).unwrap();
    assert_eq!(data.internal_wrench_count(), 1);
    assert!(data.internal_wrench(0).is_ok() && data.compatibility(0).is_ok());
    let e = data.internal_wrench(3).unwrap_err();
    assert!(e.to_string().contains("there are 1"), "{e}");
    assert!(data.compatibility(1).is_err());
    // The views of all of them agree with the indexed ones.
    assert_eq!(
        data.internal_wrenches().column(0),
        data.internal_wrench(0).unwrap()
    );
    assert_eq!(
        data.compatibilities().row(0),
        data.compatibility(0).unwrap()
    );
}

#[test]
fn evaluator_rejects_a_short_or_nan_seed() {
    let dev = hd2();
    let home = dev.home_handle().unwrap().unwrap();
    let (p, axis) = (*home.translation(), home.rotation().rotate(&Vector3::z()));
    let mut ev = Evaluator::new(&dev);
    let e = ev.evaluate(&p, &axis, Some(&[0.0; 3])).unwrap_err();
    assert!(e.to_string().contains("evaluator seed"), "{e}");
    let mut nan = dev.home().unwrap().to_vec();
    nan[4] = f64::NAN;
    assert!(ev.evaluate(&p, &axis, Some(&nan)).is_err());
    assert!(
        ev.evaluate(&p, &axis, Some(dev.home().unwrap()))
            .unwrap()
            .reachable
    );
}

#[test]
fn track_log_rejects_a_short_joint_vector() {
    let dev = hd2();
    let dir = std::env::temp_dir().join(format!("hd2-typed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("short.mcap");
    let mut log =
        hd2_io::mcap_log::TrackLog::create(&path, &dev, TrackOptions::default().metadata(), 10)
            .unwrap();
    let mut sim = Simulation::new(
        &dev,
        Trajectory::preset(&dev, Some(TrajectoryKind::Hold), Some(0.05), Some(0.01)).unwrap(),
        TrackOptions::default(),
    )
    .unwrap();
    let rec = sim.record();
    let e = log.write_step(&dev, &rec, &[0.0; 5]).unwrap_err();
    assert!(e.to_string().contains("12 joint values, got 5"), "{e}");
    log.write_step(&dev, &rec, sim.q()).unwrap();
    log.finish().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Counts records, checks each against the live data, and stops after `stop_after`.
struct Counter {
    seen: Vec<StepRecord>,
    stop_after: usize,
    frames_match: bool,
}

impl TrackObserver for Counter {
    fn on_record(&mut self, sim: &Simulation<'_>, rec: &StepRecord) -> ControlFlow<()> {
        // The live data is this record's state: arm 0's handle point is the record's x.
        let x = *sim.data().handle_pose(0).translation();
        self.frames_match &= (x - rec.x).amax() == 0.0 && rec.index == self.seen.len();
        self.seen.push(*rec);
        if self.seen.len() >= self.stop_after {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

#[test]
fn one_run_loop_feeds_observers_and_stops_on_request() {
    let dev = hd2();
    let traj =
        Trajectory::preset(&dev, Some(TrajectoryKind::Paper), Some(0.05), Some(0.2)).unwrap();
    let (plain, h) = track(&dev, traj.clone(), TrackOptions::default()).unwrap();
    let mut all = Counter {
        seen: vec![],
        stop_after: usize::MAX,
        frames_match: true,
    };
    let r = run(&dev, traj.clone(), TrackOptions::default(), &mut all).unwrap();
    assert_eq!(r.end, TrackEnd::Finished);
    assert!(all.frames_match);
    assert_eq!(all.seen, plain.records);
    assert_eq!(r.result.records, plain.records);
    assert_eq!(r.result.handle_length, h);
    // The handle length is the distance between the attachments: 2 L7 for the preset.
    assert!((h - 0.1).abs() < 1e-12, "{h}");
    let mut few = Counter {
        seen: vec![],
        stop_after: 7,
        frames_match: true,
    };
    let r = run(&dev, traj, TrackOptions::default(), &mut few).unwrap();
    assert_eq!(r.end, TrackEnd::Interrupted);
    assert!(r.result.interrupted && r.result.summarize().interrupted);
    assert_eq!(r.result.records.len(), 7);
    assert_eq!(r.result.q.len(), 7 * dev.joint_count());
    assert_eq!(r.result.records[..], plain.records[..7]);
}

/// Issue 14: a run that keeps at most a few records (the CLI's long runs, so memory stays
/// flat) shows the observer every record, keeps every stride-th and the last, and summarises
/// exactly what the full run summarises, its second half and the interrupted case included.
#[test]
fn a_decimated_run_keeps_a_stride_and_summarises_every_record() {
    let dev = hd2();
    let traj =
        Trajectory::preset(&dev, Some(TrajectoryKind::Paper), Some(0.05), Some(0.5)).unwrap();
    let full = run(&dev, traj.clone(), TrackOptions::default(), &mut ())
        .unwrap()
        .result;
    let n = full.records.len();
    assert_eq!(n, 501);
    assert_eq!(full.stride, 1);
    let mut seen = Counter {
        seen: vec![],
        stop_after: usize::MAX,
        frames_match: true,
    };
    let plan = TrackPlan::new(
        &dev,
        traj.clone(),
        TrackOptions::default(),
        Keep::AtMost(40),
    )
    .unwrap();
    assert_eq!(plan.steps(), 500);
    assert_eq!(plan.kept(), 500 / 13 + 2);
    let few = plan.run(&mut seen).unwrap().result;
    assert_eq!(seen.seen, full.records, "the observer sees every record");
    assert_eq!(few.stride, 13); // ⌈501 / 39⌉
    let expect: Vec<usize> = (0..n).filter(|i| i % 13 == 0 || *i == n - 1).collect();
    assert!(expect.len() <= 41);
    assert_eq!(
        few.records.iter().map(|r| r.index).collect::<Vec<_>>(),
        expect
    );
    for (k, &i) in expect.iter().enumerate() {
        assert_eq!(few.records[k], full.records[i]);
        assert_eq!(few.q_at(k), full.q_at(i));
    }
    // The totals cover every record: equal to the totals of the full list, computed apart.
    assert_eq!(few.totals, TrackTotals::of(&full.records));
    let (mut a, mut b) = (full.summarize(), few.summarize());
    (
        a.wall_time_s,
        a.steps_per_second,
        b.wall_time_s,
        b.steps_per_second,
    ) = (0.0, 0.0, 0.0, 0.0);
    assert_eq!(a, b);
    assert_eq!(b.steps, 500);
    // The second half is from record 250 on; the worst error there, found independently.
    let second = full.records[250..]
        .iter()
        .map(|r| r.tracking_error)
        .fold(0.0, f64::max);
    assert_eq!(b.max_tracking_error_second_half, second);
    assert!(
        second < b.max_tracking_error,
        "{second} vs {}",
        b.max_tracking_error
    );
    // Stopped after 100 records: the second half is that of those 100 (records 50–99).
    let mut stop = Counter {
        seen: vec![],
        stop_after: 100,
        frames_match: true,
    };
    let cut = run(&dev, traj, TrackOptions::default(), &mut stop)
        .unwrap()
        .result;
    let s = cut.summarize();
    assert_eq!(s.steps, 99);
    let second = full.records[50..100]
        .iter()
        .map(|r| r.tracking_error)
        .fold(0.0, f64::max);
    assert_eq!(s.max_tracking_error_second_half, second);
    assert!(second > 0.0);
}

#[test]
fn enum_names_round_trip_and_unknown_names_list_the_choices() {
    for c in Classification::ALL {
        assert_eq!(c.to_string().parse::<Classification>().unwrap(), *c);
    }
    for c in Controller::ALL {
        assert_eq!(c.as_str().parse::<Controller>().unwrap(), *c);
    }
    for c in Integrator::ALL {
        assert_eq!(c.as_str().parse::<Integrator>().unwrap(), *c);
    }
    assert_eq!(Classification::IdlePassiveMotion.as_str(), "idle");
    let e = "pid".parse::<Controller>().unwrap_err();
    assert_eq!(
        e.to_string(),
        "unknown controller 'pid': expected one of admissible, paper"
    );
    let e: hd2::Error = "midpoint".parse::<Integrator>().unwrap_err().into();
    assert!(matches!(e, hd2::Error::UnknownName { .. }), "{e}");
}

#[test]
fn trajectory_presets_validate_their_arguments() {
    let dev = hd2();
    assert!(Trajectory::preset(&dev, Some(TrajectoryKind::Paper), Some(-1.0), None).is_err());
    assert!(Trajectory::preset(&dev, Some(TrajectoryKind::Hold), Some(0.05), Some(-1.0)).is_err());
    assert!(
        Trajectory::preset(&dev, Some(TrajectoryKind::Hold), Some(0.05), Some(f64::NAN)).is_err()
    );
    let home = *dev.home_handle().unwrap().unwrap().translation();
    match Trajectory::preset(&dev, Some(TrajectoryKind::Hold), Some(0.05), None).unwrap() {
        Trajectory::Hold { point, duration } => {
            assert_eq!(point, home);
            assert_eq!(duration, 1.0);
        }
        other => panic!("{other:?}"),
    }
}

/// Four PHANToM arms on one handle: 9 internal wrenches, so assembly floats 9 actives (the old
/// choice stopped silently at four and could not close such a loop).
fn four_arms() -> DeviceModel {
    use hd2::device::{DeviceArm, Hd2Dimensions};
    use hd2::lie::{Se3, So3};
    let dims = Hd2Dimensions::default();
    let arm = |name: &str, sign: f64, base: Se3| DeviceArm {
        arm: dims.arm(name, sign).unwrap(),
        base,
        handle: Se3::identity(),
    };
    let pi = std::f64::consts::PI;
    DeviceModel::new(
        "four",
        vec![
            arm("A", -1.0, Se3::identity()),
            arm(
                "B",
                1.0,
                Se3::from_translation(Vector3::new(0.0, -0.3, 0.0)),
            ),
            arm(
                "C",
                0.0,
                Se3::new(So3::rz(pi), Vector3::new(0.45, -0.15, 0.0)),
            ),
            arm(
                "D",
                0.0,
                Se3::new(So3::rz(pi), Vector3::new(0.45, -0.2, 0.05)),
            ),
        ],
        Some(dims.l2),
    )
    .unwrap()
}

#[test]
fn assembly_floats_at_least_as_many_actives_as_there_are_internal_wrenches() {
    use hd2::device::{AssemblyOptions, Hd2Dimensions};
    let dev = four_arms();
    let dims = Hd2Dimensions::default();
    let Ok(st) = dev.inverse(&dims.nominal_point(), &dims.nominal_axis(), 0.0, None) else {
        // The fourth arm's base must reach the nominal pose for this test to mean anything.
        panic!("the four-arm device cannot reach its nominal pose");
    };
    let mut data = DeviceData::new(&dev);
    update(&dev, &mut data, &st.q).unwrap();
    let n = data.internal_wrench_count();
    assert!(n > 4, "{n} internal wrenches");
    assert_eq!(data.choose_floated().len(), n);
    // Incompatible actives (each moved a little): assembly floats n of them and closes the loop.
    let mut a = dev.active_values(&st.q).unwrap();
    for (i, x) in a.iter_mut().enumerate() {
        *x += 1e-3 * (i as f64 + 1.0).sin();
    }
    let closed = dev
        .assemble(&a, Some(&st.q), &AssemblyOptions::default())
        .unwrap();
    assert!(
        closed.closure_residual < 1e-12,
        "{}",
        closed.closure_residual
    );
    // Every coupled active shares the inconsistency (issue 25), so at least one per internal
    // wrench floats, the most coupled first.
    assert!(closed.floated.len() >= n, "{} < {n}", closed.floated.len());
    assert_eq!(closed.floated[0].0, data.choose_floated()[0]);
}

#[test]
fn caller_data_is_checked_and_gives_the_allocating_results() {
    let dev = hd2();
    let other = four_arms();
    let q = dev.home().unwrap().to_vec();
    let mut wrong = DeviceData::new(&other);
    let e = update(&dev, &mut wrong, &q).unwrap_err();
    assert!(e.to_string().contains("another model"), "{e}");
    assert!(dev.analyze_with(&mut wrong, &q).is_err());
    assert!(dev.sensitivity_with(&mut wrong, &q).is_err());
    let home = dev.home_handle().unwrap().unwrap();
    let axis = hd2::device::handle_axis(&home);
    assert!(
        dev.inverse_with(&mut wrong, home.translation(), &axis, 0.0, None)
            .is_err()
    );
    let mut data = DeviceData::new(&dev);
    data.check(&dev).unwrap();
    let a = dev.analyze_with(&mut data, &q).unwrap();
    let b = dev.analyze(&q).unwrap();
    assert_eq!(a.device_jacobian, b.device_jacobian);
    assert_eq!(a.classification, b.classification);
    assert_eq!(
        dev.sensitivity_with(&mut data, &q).unwrap(),
        dev.sensitivity(&q).unwrap()
    );
    let s1 = dev
        .inverse_with(&mut data, home.translation(), &axis, 0.0, None)
        .unwrap();
    let s2 = dev.inverse(home.translation(), &axis, 0.0, None).unwrap();
    assert_eq!(s1, s2);
    // Afterwards the data holds the solution's update.
    assert!(data.closure_residual() < 1e-12);
    assert_eq!(data.handle_pose(0), &s1.handle_pose);
}

/// Issue 14: a resolution of 1e-20 overflowed the point count, wrapped to an empty grid, and
/// the sweep "succeeded" with no pose (and `hd2 design` picked that design as best).
#[test]
fn a_resolution_far_below_the_box_is_an_error_not_an_empty_grid() {
    use hd2::workspace::Grid;
    let (lo, hi) = (Vector3::repeat(-0.16), Vector3::repeat(0.16));
    let e = Grid::new(lo, hi, 1e-20).unwrap_err();
    assert!(e.to_string().contains("coarsen"), "{e}");
    assert!(Grid::new(lo, hi, 1e-10).is_err());
    // 3.2e8 points per axis is a valid grid (the sweeps then refuse its size, see MAX_POSES).
    assert!(Grid::new(lo, hi, 1e-9).is_ok());
    let g = Grid::new(lo, hi, 0.04).unwrap();
    assert_eq!(g.dims(), [9, 9, 9]);
    assert!(!g.is_empty());
}

/// Issue 23: a tracking run is a plan checked before it runs — each bad option named by the
/// plan's own argument name (the frontends put their flag beside it), a duration below one
/// step, more than `MAX_STEPS` steps — and it knows its size before it runs.
#[test]
fn track_plans_check_and_size_before_they_run() {
    use hd2::track::{MAX_STEPS, TrackHolding};
    let dev = hd2();
    let traj = Trajectory::preset(&dev, Some(TrajectoryKind::Hold), None, Some(0.2)).unwrap();
    let arg = |options: TrackOptions| match TrackPlan::new(&dev, traj.clone(), options, Keep::All) {
        Err(hd2::Error::PlanArgument { argument, reason }) => (argument, reason),
        other => panic!(
            "expected a plan argument error, got {:?}",
            other.map(|_| ())
        ),
    };
    let base = TrackOptions::default();
    assert_eq!(arg(TrackOptions { dt: -1.0, ..base }).0, "dt");
    assert_eq!(
        arg(TrackOptions {
            dt: f64::NAN,
            ..base
        })
        .0,
        "dt"
    );
    assert_eq!(arg(TrackOptions { gain: -1.0, ..base }).0, "gain");
    let (a, r) = arg(TrackOptions { dt: 1.0, ..base });
    assert!(a == "duration" && r.contains("at least one dt"), "{a}: {r}");
    let (a, r) = arg(TrackOptions { dt: 1e-12, ..base });
    assert!(a == "size" && r.contains("2.000e11 steps"), "{a}: {r}");
    assert_eq!(MAX_STEPS, 100_000_000);
    // Sizes: every record kept, or at most a bounded number; the log grows with the steps.
    let all = TrackPlan::new(&dev, traj.clone(), base, Keep::All).unwrap();
    assert_eq!((all.steps(), all.kept()), (200, 202));
    let few = TrackPlan::new(&dev, traj.clone(), base, Keep::AtMost(11)).unwrap();
    assert_eq!(few.kept(), 200 / 21 + 2);
    let arrays = all.estimate(TrackHolding::Arrays);
    assert_eq!(arrays.memory.count, 202);
    assert!(arrays.memory.each >= 3 * 8 * dev.joint_count() as u128);
    assert_eq!(arrays.files.total(), 0);
    let log = few.estimate(TrackHolding::Log);
    assert_eq!(
        (log.memory.count, log.files.count),
        (few.kept() as u128, 201)
    );
    assert!(log.files.each > 0);
    // A planned run is the run.
    let (plain, _) = track(&dev, traj.clone(), base).unwrap();
    assert_eq!(all.run(&mut ()).unwrap().result.records, plain.records);
}
