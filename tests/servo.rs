//! The haptic servo cycle (issue 12): closed-chain FK from the motor angles along a path,
//! torques by virtual work against the independent SVD analysis, recovery after bad input.

use hd2::Error;
use hd2::device::{DeviceModel, Hd2Dimensions, Servo, torques, update};
use hd2::lie::Wrench;
use nalgebra::{DVector, Vector3, Vector6};

/// Handle points on a 2 cm circle about the nominal point, 1 mm apart, with the nominal axis;
/// every joint from the device's IK (warm-started), so the motor angles are consistent.
fn path(dev: &DeviceModel) -> Vec<(Vector3<f64>, Vec<f64>)> {
    let dims = Hd2Dimensions::default();
    let (c, axis) = (dims.nominal_point(), dims.nominal_axis());
    let mut guess = dev.home().unwrap().to_vec();
    (0..126)
        .map(|i| {
            let t = i as f64 * 0.05;
            let p = c + 0.02 * Vector3::new(t.cos() - 1.0, t.sin(), 0.3 * t.sin());
            let s = dev.inverse(&p, &axis, 0.0, Some(&guess)).unwrap();
            guess = s.q.clone();
            (p, s.q)
        })
        .collect()
}

#[test]
fn servo_follows_the_motor_angles_and_renders_the_wrench() {
    let dev = DeviceModel::hd2().unwrap();
    let dims = Hd2Dimensions::default();
    let mut servo = Servo::new(dev.clone(), None).unwrap();
    servo.set_squeeze(&[1.5]).unwrap();
    for (i, (p, q)) in path(&dev).into_iter().enumerate() {
        let active = dev.active_values(&q).unwrap();
        // A spring to the circle's centre, and a moment with a component about the handle.
        let f = 200.0 * (dims.nominal_point() - p);
        let w = Wrench::new(Vector3::new(0.01, -0.02, 0.03), f);
        let step = servo.step(&active, &w).unwrap();
        // The handle where the IK put it (point and axis; the spin about it is idle).
        assert!(
            (step.handle_pose.translation() - p).norm() < 1e-10,
            "step {i}"
        );
        let axis = step.handle_pose.rotation().rotate(&Vector3::z());
        assert!(
            (axis - dims.nominal_axis().normalize()).norm() < 1e-10,
            "step {i}"
        );
        assert!(step.closure_residual < 1e-12);
        assert!(
            step.floated_motion < 1e-9,
            "consistent encoders float nothing"
        );
        if i > 0 {
            // Newton from the last cycle, 1 mm away: quadratic convergence to 1e-12.
            assert!(
                step.iterations <= 3,
                "warm start: {} iterations",
                step.iterations
            );
        }
        // Torques by virtual work on every admissible rate, against the SVD analysis.
        let an = dev.analyze(servo.q()).unwrap();
        let wv = w.to_vector();
        let bc = &an.controlled_basis;
        let w_kept = bc * (bc.transpose() * DVector::from_column_slice(wv.as_slice()));
        let tau = DVector::from_column_slice(servo.torques());
        for k in 0..an.admissible_basis.ncols() {
            let rate = an.admissible_basis.column(k);
            let twist = &an.system_jacobian * rate;
            assert!(
                (tau.dot(&rate) - w_kept.dot(&twist)).abs() < 1e-10,
                "step {i}"
            );
        }
        // The squeeze: the torques' part along the compatibility row is 1.5.
        let c = an.compatibility.row(0).transpose();
        assert!((tau.dot(&c) / c.norm_squared() - 1.5).abs() < 1e-9);
        // The dropped part is the moment about the handle axis.
        assert!(step.dropped.force.amax() < 1e-12);
        assert!(step.dropped.moment.cross(&axis).norm() < 1e-12);
        // The device Jacobian has the admissible dimension and equals update()'s.
        let mut data = hd2::device::DeviceData::new(&dev);
        update(&dev, &mut data, servo.q()).unwrap();
        assert_eq!(servo.device_jacobian().shape(), (6, 5));
        assert!((servo.device_jacobian() - data.device_jacobian()).amax() < 1e-12);
        let mut tau2 = [0.0; 6];
        torques(&mut data, &w, &[1.5], &mut tau2).unwrap();
        assert!((tau - DVector::from_column_slice(&tau2)).amax() < 1e-10);
    }
}

#[test]
fn inconsistent_encoders_float_the_redundant_motor() {
    let dev = DeviceModel::hd2().unwrap();
    let q = dev.home().unwrap().to_vec();
    let mut active = dev.active_values(&q).unwrap();
    active[1] += 1e-4;
    let mut servo = Servo::new(dev, None).unwrap();
    let step = servo.step(&active, &Wrench::default()).unwrap();
    assert!(step.closure_residual < 1e-12);
    assert!(step.floated_motion > 1e-6 && step.floated_motion < 1e-3);
}

#[test]
fn bad_input_is_an_error_and_the_servo_recovers() {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let active = dev.active_values(&home).unwrap();
    let mut servo = Servo::new(dev.clone(), None).unwrap();
    let w = Wrench::new(Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0));
    servo.step(&active, &w).unwrap();
    let good_q = servo.q().to_vec();
    let mut bad = active.clone();
    bad[2] = f64::NAN;
    match servo.step(&bad, &w) {
        Err(Error::NotFiniteJoint { index: 2, .. }) => {}
        other => panic!("expected NotFiniteJoint, got {other:?}"),
    }
    assert_eq!(servo.q(), &good_q[..]);
    assert!(
        servo.torques().iter().all(|&t| t == 0.0),
        "no torque from a failed cycle"
    );
    assert!(matches!(
        servo.step(&active[..5], &w),
        Err(Error::WrongLength { .. })
    ));
    // Far off any reachable configuration: no convergence, then recovery.
    let mut wild = active.clone();
    wild[0] += 3.0;
    wild[3] -= 3.0;
    if servo.step(&wild, &w).is_err() {
        assert_eq!(servo.q(), &good_q[..]);
    }
    let again = servo.step(&active, &w).unwrap();
    assert!(again.closure_residual < 1e-12);
    let nan_w = Wrench::from_vector(&Vector6::new(0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0));
    assert!(servo.step(&active, &nan_w).is_err());
    assert!(
        servo
            .set_squeeze(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
            .is_err()
    );
    assert!(servo.set_squeeze(&[f64::INFINITY]).is_err());
    assert!(Servo::new(dev, Some(&[0.0; 3])).is_err());
}

/// The `hd2 servo` workflow on a short run: the servo's FK tracks the simulated device, the
/// rendered force is the scene's at that point, the wall is touched, the records add up.
/// (No timing is asserted: speed lives in the benchmarks.)
#[test]
fn servo_loop_renders_the_scene_along_the_paper_path() {
    use hd2::haptic::{HapticScene, ServoLoopOptions, Wait, run_servo};
    use hd2::track::Trajectory;
    use std::sync::atomic::AtomicBool;
    let dev = DeviceModel::hd2().unwrap();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let scene = HapticScene {
        wall_point: c - Vector3::new(0.0, 0.0, 0.025),
        wall_normal: Vector3::new(0.0, 0.0, 2.0),
        wall_stiffness: 2000.0,
        spring_anchor: c,
        spring_stiffness: 50.0,
    };
    let trajectory = Trajectory::paper(c);
    for (unthrottled, wait) in [(true, Wait::Hybrid), (false, Wait::Spin)] {
        let options = ServoLoopOptions {
            rate_hz: 500.0,
            duration: 1.6,
            wait,
            unthrottled,
            squeeze: 0.5,
        };
        let run = run_servo(&dev, &trajectory, scene, options, &AtomicBool::new(false)).unwrap();
        let r = &run.report;
        assert_eq!(r.cycles, 800);
        assert_eq!(run.cycles.len(), 800);
        assert_eq!(run.q.len(), 800 * dev.joint_count());
        assert_eq!(run.torques.len(), 800 * 6);
        assert!(r.max_pose_error < 1e-9, "{}", r.max_pose_error);
        assert!(r.max_closure_residual < 1e-12);
        assert!(
            r.contact_cycles > 0 && r.contact_cycles < 800,
            "{}",
            r.contact_cycles
        );
        assert!(!r.interrupted);
        assert!(r.compute_us.p50 > 0.0 && r.compute_us.p50 <= r.compute_us.p99);
        assert!(r.compute_us.p99 <= r.compute_us.max);
        assert_eq!(
            r.scene.wall_normal,
            Vector3::z(),
            "the normal is normalised"
        );
        for (i, cyc) in run.cycles.iter().enumerate().step_by(37) {
            // The force, recomputed by hand from the scene's definition.
            let depth = (scene.wall_point.z - cyc.x.z).max(0.0);
            let f = Vector3::new(0.0, 0.0, 2000.0 * depth) + 50.0 * (c - cyc.x);
            assert!((cyc.force - f).norm() < 1e-9, "cycle {i}");
            assert_eq!(cyc.in_contact, depth > 0.0);
            // The torques are the statics of that wrench at the recorded configuration.
            let q = &run.q[i * 12..(i + 1) * 12];
            let mut data = hd2::device::DeviceData::new(&dev);
            update(&dev, &mut data, q).unwrap();
            let mut tau = [0.0; 6];
            torques(
                &mut data,
                &Wrench::new(Vector3::zeros(), f),
                &[0.5],
                &mut tau,
            )
            .unwrap();
            for (a, b) in tau.iter().zip(&run.torques[i * 6..(i + 1) * 6]) {
                assert!((a - b).abs() < 1e-9, "cycle {i}: {a} vs {b}");
            }
        }
        if unthrottled {
            assert_eq!(r.deadline_misses, 0);
            assert!(run.cycles.iter().all(|c| c.lateness_ns == 0));
        }
    }
    // Bad settings are errors naming them.
    let stop = AtomicBool::new(false);
    let bad = |o: ServoLoopOptions, s: HapticScene| run_servo(&dev, &trajectory, s, o, &stop);
    let ok = ServoLoopOptions::default();
    assert!(bad(ServoLoopOptions { rate_hz: 0.0, ..ok }, scene).is_err());
    assert!(
        bad(
            ServoLoopOptions {
                duration: f64::NAN,
                ..ok
            },
            scene
        )
        .is_err()
    );
    assert!(
        bad(
            ServoLoopOptions {
                duration: 1e5,
                ..ok
            },
            scene
        )
        .is_err()
    );
    let zero = HapticScene {
        wall_normal: Vector3::zeros(),
        ..scene
    };
    assert!(bad(ok, zero).is_err());
    let neg = HapticScene {
        spring_stiffness: -1.0,
        ..scene
    };
    assert!(bad(ok, neg).is_err());
    // A stop request ends the run at once, marked interrupted.
    let stopped = run_servo(&dev, &trajectory, scene, ok, &AtomicBool::new(true)).unwrap();
    assert!(stopped.report.interrupted && stopped.cycles.is_empty());
}

/// Multi-turn encoder readings (issue 14's precision floor, as `assemble` had): the servo
/// gives the same handle pose and torques 1 000 turns on, and follows a path across ±π of a
/// motor's wrapped angle.
#[test]
fn multi_turn_readings_give_the_same_cycle() {
    let dev = DeviceModel::hd2().unwrap();
    let w = Wrench::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 1.0));
    let mut near = Servo::new(dev.clone(), None).unwrap();
    let mut far = Servo::new(dev.clone(), None).unwrap();
    let turns = 1000.0 * std::f64::consts::TAU;
    for (_, q) in path(&dev).into_iter().take(40) {
        let a = dev.active_values(&q).unwrap();
        let a_far: Vec<f64> = a.iter().map(|x| x + turns).collect();
        let s1 = near.step(&a, &w).unwrap();
        let s2 = far.step(&a_far, &w).unwrap();
        assert!(s2.closure_residual < 1e-12);
        assert!((s1.handle_pose.translation() - s2.handle_pose.translation()).amax() < 1e-9);
        for (x, y) in near.torques().iter().zip(far.torques()) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
    }
}

/// The servo's allocation-free conditioning (one-sided Jacobi on the scaled `D`) equals the
/// full analysis (nalgebra's SVD of the same `D`) at every cycle: on the HD² along the path and
/// on the gallery devices about their homes. Before any step, and after a failed one, it is
/// an error, not a stale value.
#[test]
fn servo_conditioning_equals_the_analysis() {
    let dev = DeviceModel::hd2().unwrap();
    let mut servo = Servo::new(dev.clone(), None).unwrap();
    assert!(servo.conditioning().is_err(), "no step yet");
    let w = Wrench::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 1.0));
    let check = |servo: &mut Servo, dev: &DeviceModel, what: &str| {
        let c = servo.conditioning().unwrap();
        let a = dev.analyze(servo.q()).unwrap();
        assert_eq!(c.classification, a.classification, "{what}");
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
        assert!(
            rel(c.condition, a.condition) < 1e-11,
            "{what}: {} vs {}",
            c.condition,
            a.condition
        );
        assert!(rel(c.manipulability, a.manipulability) < 1e-11, "{what}");
        let sv = &a.singular_values.device;
        assert!(
            rel(c.sigma_max, sv[0]) < 1e-12 && rel(c.sigma_min, sv[sv.len() - 1]) < 1e-11,
            "{what}"
        );
        assert!(
            c.condition.is_finite() && c.condition >= 1.0,
            "{what}: regular here"
        );
    };
    for (i, (_, q)) in path(&dev).iter().enumerate().step_by(5) {
        servo.step(&dev.active_values(q).unwrap(), &w).unwrap();
        check(&mut servo, &dev, &format!("HD² path point {i}"));
    }
    let mut bad = dev.active_values(dev.home().unwrap()).unwrap();
    bad[0] = f64::NAN;
    assert!(servo.step(&bad, &w).is_err());
    assert!(servo.conditioning().is_err(), "after a failed step");
    for name in ["gough_stewart.toml", "delta.toml", "five_bar.toml"] {
        let path = format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR"));
        let dev = hd2_io::device::device_from_toml_file(std::path::Path::new(&path)).unwrap();
        let base = dev.active_values(dev.home().unwrap()).unwrap();
        let mut servo = Servo::new(dev.clone(), None).unwrap();
        for k in 0..5 {
            let mut a = base.clone();
            a[0] += 1e-4 * k as f64;
            servo
                .step(&a, &Wrench::new(Vector3::zeros(), Vector3::zeros()))
                .unwrap();
            check(&mut servo, &dev, &format!("{name} step {k}"));
        }
    }
}

/// `render` (the statics alone, at the last step's configuration) gives what `step` gives
/// with the same wrench at the same angles, bit for bit; it refuses before a good step and
/// zeroes the torques on a bad wrench.
#[test]
fn render_equals_a_step_with_that_wrench() {
    let dev = DeviceModel::hd2().unwrap();
    let mut split = Servo::new(dev.clone(), None).unwrap();
    let mut whole = Servo::new(dev.clone(), None).unwrap();
    let w0 = Wrench::new(Vector3::zeros(), Vector3::zeros());
    assert!(split.render(&w0).is_err(), "no step yet");
    for (i, (_, q)) in path(&dev).iter().enumerate().step_by(7) {
        let a = dev.active_values(q).unwrap();
        let w = Wrench::new(
            Vector3::new(0.01 * i as f64, 0.0, -0.02),
            Vector3::new(1.0, -0.5 * i as f64, 2.0),
        );
        split.step(&a, &w0).unwrap();
        let dropped = split.render(&w).unwrap();
        let s = whole.step(&a, &w).unwrap();
        assert_eq!(split.torques(), whole.torques(), "point {i}");
        assert_eq!(dropped, s.dropped, "point {i}");
        assert!(split.torques().iter().any(|&t| t != 0.0));
    }
    let nan = Wrench::from_vector(&Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0));
    assert!(split.render(&nan).is_err());
    assert!(split.torques().iter().all(|&t| t == 0.0));
}

/// The scene and options the streamed-log tests share.
fn stream_setup(
    rate_hz: f64,
    duration: f64,
    unthrottled: bool,
) -> (
    DeviceModel,
    hd2::track::Trajectory,
    hd2::haptic::HapticScene,
    hd2::haptic::ServoLoopOptions,
) {
    use hd2::haptic::{HapticScene, ServoLoopOptions, Wait};
    let dev = DeviceModel::hd2().unwrap();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let scene = HapticScene {
        wall_point: c - Vector3::new(0.0, 0.0, 0.025),
        wall_normal: Vector3::z(),
        wall_stiffness: 2000.0,
        spring_anchor: c,
        spring_stiffness: 50.0,
    };
    let options = ServoLoopOptions {
        rate_hz,
        duration,
        wait: Wait::Spin,
        unthrottled,
        squeeze: 0.0,
    };
    (dev, hd2::track::Trajectory::paper(c), scene, options)
}

/// A log that takes `delay` per chunk and keeps what it is offered.
struct SlowLog {
    delay: std::time::Duration,
    chunks: Vec<(usize, usize)>,
    fail_at: Option<usize>,
}

impl hd2::haptic::ServoLog for SlowLog {
    fn write(&mut self, chunk: &hd2::haptic::ServoChunk) -> Result<(), String> {
        std::thread::sleep(self.delay);
        assert_eq!(chunk.q.len(), chunk.len() * 12);
        assert_eq!(chunk.torques.len(), chunk.len() * 6);
        for (k, c) in chunk.cycles.iter().enumerate() {
            // Each cycle's scheduled time says which cycle it is.
            assert_eq!(c.t, (chunk.first + k) as f64 / 1e5);
        }
        self.chunks.push((chunk.first, chunk.len()));
        if self.fail_at == Some(self.chunks.len()) {
            return Err("disk full (test)".into());
        }
        Ok(())
    }
}

/// Issue 25 (a servo that fails safe: `hd2 servo` kept every cycle in memory and wrote its log
/// after the loop). The streamed loop hands its cycles to a logging thread in chunks; a log
/// that cannot keep up makes a throttled loop drop whole chunks (counted, never waited for),
/// and an unthrottled one wait (the wait left out of its rate); the report counts every cycle
/// either way, and a failing log stops the run with its error.
#[test]
fn the_streamed_loop_never_waits_for_a_slow_log_when_throttled() {
    use hd2::haptic::{LOG_CHUNKS, run_servo_logged};
    use std::sync::atomic::AtomicBool;
    let stop = AtomicBool::new(false);
    for unthrottled in [false, true] {
        let (dev, traj, scene, options) = stream_setup(1e5, 0.6, unthrottled);
        // Slow enough that the loop outruns the log by more than the pool even on a loaded
        // machine (234 chunks; a throttled run takes ~0.6 s, the log 234 × 50 ms), yet short
        // for the unthrottled run that waits for every chunk (234 × 10 ms).
        let delay = std::time::Duration::from_millis(if unthrottled { 10 } else { 50 });
        let mut log = SlowLog {
            delay,
            chunks: Vec::new(),
            fail_at: None,
        };
        let out = run_servo_logged(&dev, &traj, scene, options, &stop, None, &mut log).unwrap();
        let r = &out.report;
        assert!(out.failure.is_none() && out.log_error.is_none());
        assert_eq!(r.cycles, 60_000);
        assert_eq!(out.stats.compute.len(), 60_000);
        let logged: usize = log.chunks.iter().map(|c| c.1).sum();
        assert_eq!(
            logged + r.unlogged_cycles,
            60_000,
            "unthrottled {unthrottled}"
        );
        // Chunks arrive in order and never overlap.
        for w in log.chunks.windows(2) {
            assert!(w[1].0 >= w[0].0 + w[0].1);
        }
        if unthrottled {
            assert_eq!(
                r.unlogged_cycles, 0,
                "an unthrottled loop waits for its log"
            );
            assert!(r.rig_wait_s > 0.0);
            assert!(
                r.achieved_rate_hz * r.wall_time_s > 60_000.0,
                "the waits are left out"
            );
        } else {
            // 234 chunks in ~0.6 s against a log taking 50 ms each: it falls more than the pool
            // behind, so whole chunks are dropped rather than waited for.
            assert!(r.unlogged_cycles > 0, "{}", r.unlogged_cycles);
            assert!(log.chunks.len() >= LOG_CHUNKS, "{}", log.chunks.len());
        }
    }
    // A log that fails stops the run, its error reported.
    let (dev, traj, scene, options) = stream_setup(1e5, 0.6, true);
    let mut log = SlowLog {
        delay: std::time::Duration::ZERO,
        chunks: Vec::new(),
        fail_at: Some(3),
    };
    let out = run_servo_logged(&dev, &traj, scene, options, &stop, None, &mut log).unwrap();
    assert_eq!(out.log_error.as_deref(), Some("disk full (test)"));
    assert!(out.report.cycles < 60_000);
    assert_eq!(log.chunks.len(), 3);
}

/// Issue 25: the simulated device's readings are computed a block ahead on a thread of their
/// own (they used to be held for the whole run: 72 B a cycle). A path it cannot follow
/// part-way ends the run after the last cycle it could, with the cycles before it reported and
/// the error naming the time; `run_servo` (every cycle kept) returns that error.
#[test]
fn a_path_the_simulator_cannot_follow_part_way_ends_the_run_with_the_cycles_before_it() {
    use hd2::haptic::{run_servo, run_servo_logged};
    use std::sync::atomic::AtomicBool;
    let (dev, _, scene, mut options) = stream_setup(1000.0, 3.0, true);
    options.rate_hz = 1000.0;
    let p = *dev.home_handle().unwrap().unwrap().translation();
    let stop = AtomicBool::new(false);
    /// Counts the cycles logged, checking the chunks are contiguous.
    struct Count(usize);
    impl hd2::haptic::ServoLog for Count {
        fn write(&mut self, chunk: &hd2::haptic::ServoChunk) -> Result<(), String> {
            assert_eq!(chunk.first, self.0, "contiguous");
            self.0 += chunk.len();
            Ok(())
        }
    }
    // Leaving the workspace after the first block of readings, and within it.
    for leave in [1.5, 0.3] {
        let traj = hd2::track::Trajectory::from_samples(
            vec![0.0, leave, 3.0],
            vec![p, p, p + Vector3::new(10.0, 0.0, 0.0)],
            None,
        )
        .unwrap();
        let mut count = Count(0);
        let out = run_servo_logged(&dev, &traj, scene, options, &stop, None, &mut count).unwrap();
        let e = out.failure.expect("the path leaves the workspace");
        assert!(
            e.to_string().contains("cannot follow the path at t = "),
            "{e}"
        );
        let r = &out.report;
        // Every cycle up to the first unreachable point ran (the point moves ~3.7 mm per ms
        // after `leave`, so it leaves the workspace within a few tenths of a second), and was
        // logged.
        let first = (leave * 1000.0) as usize;
        assert!(r.cycles >= first && r.cycles < first + 500, "{}", r.cycles);
        assert_eq!(count.0, r.cycles);
        assert!(r.max_pose_error < 1e-9);
        assert!(run_servo(&dev, &traj, scene, options, &stop).is_err());
    }
}
