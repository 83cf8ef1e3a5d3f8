//! Trajectory tracking (issue 5): the expected results, asserted.

use hd2::device::DeviceModel;
use hd2::track::{Controller, Integrator, TrackOptions, Trajectory, track};

fn hd2() -> DeviceModel {
    DeviceModel::hd2().unwrap()
}

fn paper_path(dev: &DeviceModel) -> Trajectory {
    let home = dev.home().unwrap();
    let centre = *dev
        .handle_pose(0, &home[dev.arm_range(0)])
        .unwrap()
        .translation();
    Trajectory::paper(centre)
}

#[test]
fn admissible_rk4_with_projection_keeps_the_loop_closed_and_tracks() {
    let dev = hd2();
    let (r, handle) = track(&dev, paper_path(&dev), TrackOptions::default()).unwrap();
    let s = r.summary(handle);
    eprintln!("{s:?}");
    assert_eq!(s.steps, 6283);
    assert!(
        s.max_closure_error_midpoint <= 1e-12,
        "{:e}",
        s.max_closure_error_midpoint
    );
    assert!(
        s.max_closure_error_axis_angle <= 1e-12,
        "{:e}",
        s.max_closure_error_axis_angle
    );
    assert!(
        s.max_closure_error_attachment <= 1e-12,
        "{:e}",
        s.max_closure_error_attachment
    );
    // Starts 0.25 paper units (12.5 mm) off and converges.
    assert!((r.records[0].tracking_error - 0.0125).abs() < 1e-9);
    assert!(
        s.max_tracking_error_second_half < 1e-6,
        "{:e}",
        s.max_tracking_error_second_half
    );
    assert!(!s.loop_opened && s.verdict.contains("stayed closed"));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

/// Without projection, Euler's loop error is integration error: first order in dt.
#[test]
fn euler_without_projection_closure_error_is_first_order_in_dt() {
    let dev = hd2();
    let run = |dt: f64| {
        let opts = TrackOptions {
            integrator: Integrator::Euler,
            dt,
            project: Some(false),
            ..Default::default()
        };
        let (r, h) = track(&dev, paper_path(&dev), opts).unwrap();
        r.summary(h).max_closure_error_midpoint
    };
    let (coarse, fine) = (run(2e-3), run(1e-3));
    let ratio = coarse / fine;
    eprintln!("Euler closure error: dt=2ms {coarse:e}, dt=1ms {fine:e}, ratio {ratio}");
    assert!(fine > 1e-9, "Euler does drift: {fine:e}");
    assert!(
        (1.7..2.3).contains(&ratio),
        "halving dt about halves the error: ratio {ratio}"
    );
    // RK4 without projection: far smaller, the loop stays closed to ~1e-12 by itself.
    let opts = TrackOptions {
        project: Some(false),
        ..Default::default()
    };
    let (r, h) = track(&dev, paper_path(&dev), opts).unwrap();
    assert!(r.summary(h).max_closure_error_midpoint < 1e-10);
}

/// Eq. 23 taken literally: arm A's point tracks, but the loop opens by a large fraction of the
/// handle length, and the summary says so.
#[test]
fn paper_controller_opens_the_loop_while_arm_a_tracks() {
    let dev = hd2();
    let opts = TrackOptions {
        controller: Controller::Paper,
        ..Default::default()
    };
    assert!(!opts.projects());
    let (r, h) = track(&dev, paper_path(&dev), opts).unwrap();
    let s = r.summary(h);
    eprintln!("{s:?}");
    assert!((h - 0.1).abs() < 1e-12, "handle length 2·L7");
    assert!(
        s.max_closure_error_midpoint > 0.1 * h,
        "the loop opens: {:e}",
        s.max_closure_error_midpoint
    );
    assert!(
        s.max_tracking_error_second_half < 1e-6,
        "arm A's point still tracks: {:e}",
        s.max_tracking_error_second_half
    );
    assert!(
        s.loop_opened && s.verdict.contains("loop opened") && s.verdict.contains("not admissible")
    );
}

#[test]
fn hold_and_samples_trajectories() {
    let dev = hd2();
    let home = dev.home().unwrap();
    let p = *dev
        .handle_pose(0, &home[dev.arm_range(0)])
        .unwrap()
        .translation();
    let hold = Trajectory::Hold {
        point: p,
        duration: 0.5,
    };
    let (r, h) = track(&dev, hold, TrackOptions::default()).unwrap();
    let s = r.summary(h);
    assert_eq!(s.steps, 500);
    assert!(
        s.max_tracking_error < 1e-12,
        "no default start offset for non-paper paths: {}",
        s.max_tracking_error
    );
    let opts = TrackOptions {
        start_offset: Some(0.01),
        ..Default::default()
    };
    let (r, h) = track(
        &dev,
        Trajectory::Hold {
            point: p,
            duration: 1.0,
        },
        opts,
    )
    .unwrap();
    let s = r.summary(h);
    assert!(
        s.final_tracking_error < 0.01 * (-9.0f64).exp(),
        "exponential convergence at K = 10: {:e}",
        s.final_tracking_error
    );
    // Samples: a straight 2 cm segment in one second, with an axis.
    let t = vec![0.0, 1.0];
    let x = vec![p, p + nalgebra::Vector3::new(0.0, 0.02, 0.0)];
    let axis = Some(vec![nalgebra::Vector3::y(); 2]);
    let seg = Trajectory::from_samples(t, x, axis).unwrap();
    let (r, h) = track(
        &dev,
        seg,
        TrackOptions {
            start_offset: Some(0.0),
            ..Default::default()
        },
    )
    .unwrap();
    let s = r.summary(h);
    assert!(s.max_closure_error_midpoint < 1e-12);
    assert!(
        s.max_tracking_error < 2e-3,
        "feed-forward from the slope: {:e}",
        s.max_tracking_error
    );
}

#[test]
fn bad_settings_and_unreachable_paths_are_errors() {
    let dev = hd2();
    for opts in [
        TrackOptions {
            dt: 0.0,
            ..Default::default()
        },
        TrackOptions {
            dt: f64::NAN,
            ..Default::default()
        },
        TrackOptions {
            gain: -1.0,
            ..Default::default()
        },
    ] {
        assert!(track(&dev, paper_path(&dev), opts).is_err());
    }
    let far = Trajectory::Hold {
        point: nalgebra::Vector3::new(1.0, 0.0, 0.0),
        duration: 0.1,
    };
    let err = track(&dev, far, TrackOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("start pose") && err.contains("cannot be assembled"),
        "{err}"
    );
    // A path that leaves the workspace: a clear error or warning with its time, never NaN.
    let home = dev.home().unwrap();
    let p = *dev
        .handle_pose(0, &home[dev.arm_range(0)])
        .unwrap()
        .translation();
    let out = Trajectory::from_samples(
        vec![0.0, 1.0],
        vec![p, p + nalgebra::Vector3::new(0.6, 0.0, 0.0)],
        None,
    )
    .unwrap();
    match track(
        &dev,
        out,
        TrackOptions {
            start_offset: Some(0.0),
            ..Default::default()
        },
    ) {
        Ok((r, _)) => {
            assert!(!r.warnings.is_empty(), "leaving the workspace must warn");
            assert!(r.warnings[0].t > 0.0 && r.warnings[0].message.contains("singular"));
            assert!(r.records.iter().all(|s| s.x.iter().all(|v| v.is_finite())));
        }
        Err(e) => assert!(e.to_string().contains("t = "), "{e}"),
    }
}

/// Damped least squares: with the threshold above every σ_min(J_v N) / L of the path, damping
/// is on from the first step (one warning, at t = 0), the loop stays closed and the run slows
/// down against the undamped one; with the default threshold it never turns on.
#[test]
fn damping_turns_on_below_its_threshold_and_slows_tracking() {
    let dev = hd2();
    let short = match paper_path(&dev) {
        Trajectory::Paper {
            scale,
            radius,
            centre,
            ..
        } => Trajectory::Paper {
            scale,
            radius,
            centre,
            duration: 0.3,
        },
        other => other,
    };
    let run = |threshold: f64| {
        let opts = TrackOptions {
            damping_threshold: threshold,
            ..TrackOptions::default()
        };
        track(&dev, short.clone(), opts).unwrap()
    };
    let (plain, handle) = run(1e-3);
    let (damped, _) = run(100.0);
    assert!(plain.warnings.is_empty(), "{:?}", plain.warnings);
    assert_eq!(damped.warnings.len(), 1, "{:?}", damped.warnings);
    assert_eq!(damped.warnings[0].t, 0.0);
    assert!(
        damped.warnings[0]
            .message
            .contains("damped least squares on")
    );
    let s = damped.summary(handle);
    assert!(
        s.max_closure_error_midpoint <= 1e-12,
        "{:e}",
        s.max_closure_error_midpoint
    );
    let last = |r: &hd2::track::TrackResult| r.records.last().unwrap().tracking_error;
    assert!(
        last(&damped) > 2.0 * last(&plain),
        "damped {:e} vs plain {:e}",
        last(&damped),
        last(&plain)
    );
}
