//! Forward kinematics and Jacobians with reused data do not allocate (issue 3). A counting
//! global allocator, per thread so that the harness's other threads do not interfere.

use hd2::arm::{
    ArmData, ArmModel, DhConvention, DhRow, JacobianFrame, JointKind, compute_jacobian,
    forward_kinematics,
};
use hd2::device::{DeviceData, DeviceModel, torques, update, wrench};
use hd2::lie::Wrench;
use hd2::track::{Simulation, TrackOptions, Trajectory};
use nalgebra::Vector3;

#[path = "common/alloc_count.rs"]
mod alloc_count;

use alloc_count::allocations_during;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[test]
fn fk_and_jacobians_do_not_allocate() {
    let mut rows: Vec<DhRow> = (0..6)
        .map(|i| DhRow::revolute(0.3 * i as f64, 0.1, 0.2, 0.0))
        .collect();
    rows[2].kind = JointKind::Prismatic;
    let arm = ArmModel::from_dh("six", &rows, DhConvention::Standard, None).unwrap();
    // A URDF-like arm with a general (non-z) axis takes the other FK branch.
    let mut joints = arm.joints().to_vec();
    joints[1].axis = Vector3::new(1.0, 2.0, 3.0);
    let general = ArmModel::new("general", joints, *arm.tip()).unwrap();
    for model in [&arm, &general] {
        let mut data = ArmData::new(model);
        let q = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6];
        forward_kinematics(model, &mut data, &q).unwrap(); // warm-up
        let n = allocations_during(|| {
            for k in 0..100 {
                let qk = [q[0] + k as f64 * 1e-3, q[1], q[2], q[3], q[4], q[5]];
                forward_kinematics(model, &mut data, &qk).unwrap();
                for frame in [
                    JacobianFrame::Spatial,
                    JacobianFrame::Aligned,
                    JacobianFrame::AlignedAt(Vector3::new(0.1, 0.2, 0.3)),
                    JacobianFrame::Body,
                ] {
                    let j = compute_jacobian(model, &mut data, frame).unwrap();
                    std::hint::black_box(j);
                }
            }
        });
        assert_eq!(
            n,
            0,
            "{}: {n} allocations in 100 FK + 4 Jacobians",
            model.name()
        );
    }
    // The counter works: an allocating call is seen.
    assert!(
        allocations_during(|| {
            std::hint::black_box(arm.forward(&[0.0; 6]).unwrap());
        }) > 0
    );
}

/// The per-cycle device update a haptic loop runs (FK of both arms, Jacobians in {W},
/// elimination, admissible basis, J_T, J_T N) and the statics both ways: no allocation.
#[test]
fn device_update_and_statics_do_not_allocate() {
    let dev = DeviceModel::hd2().unwrap();
    let mut data = DeviceData::new(&dev);
    let mut q = dev.home().unwrap().to_vec();
    update(&dev, &mut data, &q).unwrap(); // warm-up
    let w = Wrench::new(Vector3::new(0.01, 0.02, 0.0), Vector3::new(1.0, -2.0, 0.5));
    let mut tau = [0.0; 6];
    let mut squeeze = [0.0; 1];
    let n = allocations_during(|| {
        for k in 0..100 {
            q[0] += 1e-5 * k as f64;
            update(&dev, &mut data, &q).unwrap();
            torques(&mut data, &w, &[0.5], &mut tau).unwrap();
            let back = wrench(&mut data, &tau, &mut squeeze).unwrap();
            std::hint::black_box(back);
        }
    });
    assert_eq!(n, 0, "{n} allocations in 100 device updates with statics");
}

/// The tracking step loop (RK4: four device updates, the controller, projection, the
/// measures with their SVD) does not allocate after set-up.
#[test]
fn tracking_steps_do_not_allocate() {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let centre = *dev
        .handle_pose(0, &home[dev.arm_range(0)])
        .unwrap()
        .translation();
    let mut sim =
        Simulation::new(&dev, Trajectory::paper(centre), TrackOptions::default()).unwrap();
    sim.step().unwrap(); // warm-up
    let n = allocations_during(|| {
        for _ in 0..200 {
            std::hint::black_box(sim.step().unwrap());
        }
    });
    assert_eq!(n, 0, "{n} allocations in 200 tracking steps");
    assert!(sim.warnings().is_empty());
}

/// The workspace evaluator (IK of both arms from a seed or home, the update, four Jacobi
/// SVDs, the class) does not allocate after construction, for reachable and unreachable poses.
#[test]
fn workspace_evaluation_does_not_allocate() {
    use hd2::workspace::Evaluator;
    let dev = DeviceModel::hd2().unwrap();
    let c = *dev.home_handle().unwrap().unwrap().translation();
    let mut ev = Evaluator::new(&dev);
    let axis = Vector3::y();
    ev.evaluate(&c, &axis, None).unwrap();
    let seed = ev.solution().to_vec();
    let mut reached = 0;
    let n = allocations_during(|| {
        for k in 0..50 {
            let p = c + Vector3::new(0.002 * k as f64, 0.0, -0.001 * k as f64);
            reached += usize::from(ev.evaluate(&p, &axis, Some(&seed)).unwrap().reachable);
            reached += usize::from(ev.evaluate(&p, &axis, None).unwrap().reachable);
        }
        // Far poses: one beyond every arm's reach bound, one 25 cm above the nominal point.
        std::hint::black_box(
            ev.evaluate(&(c + Vector3::repeat(1.0)), &axis, None)
                .unwrap(),
        );
        std::hint::black_box(
            ev.evaluate(&(c + Vector3::new(0.0, 0.0, 0.25)), &axis, None)
                .unwrap(),
        );
    });
    assert_eq!(n, 0, "{n} allocations in 102 workspace evaluations");
    assert_eq!(reached, 100);
}

/// The haptic servo cycle (warm closed-chain FK from the motor angles, the update, the
/// torques), along a moving path and through a failed cycle: no allocation on the good path.
#[test]
fn servo_steps_do_not_allocate() {
    use hd2::device::Servo;
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let base = dev.active_values(&home).unwrap();
    let mut servo = Servo::new(dev, None).unwrap();
    let w = Wrench::new(Vector3::new(0.0, 0.01, 0.0), Vector3::new(0.5, -1.0, 2.0));
    servo.step(&base, &w).unwrap(); // warm-up
    let mut active = base.clone();
    let n = allocations_during(|| {
        for k in 0..200 {
            let s = (k as f64 * 0.05).sin() * 2e-3;
            active[0] = base[0] + s;
            active[2] = base[2] - s;
            active[4] = base[4] + 0.5 * s;
            std::hint::black_box(servo.step(&active, &w).unwrap());
            std::hint::black_box(servo.torques());
            std::hint::black_box(servo.conditioning().unwrap());
        }
    });
    assert_eq!(n, 0, "{n} allocations in 200 servo steps");
}

/// Gallery devices whose joint kinds take the other paths: the Gough–Stewart platform (a
/// spherical joint per leg: the group step in Newton, the re-chart, the coordinate rates) and
/// the delta (a point task). Their servo steps and tracking steps do not allocate either.
#[test]
fn spherical_and_point_task_devices_do_not_allocate() {
    use hd2::device::Servo;
    for name in ["gough_stewart.toml", "delta.toml"] {
        let path = format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR"));
        let dev = hd2_io::device::device_from_toml_file(std::path::Path::new(&path)).unwrap();
        let home = dev.home().unwrap().to_vec();
        let base = dev.active_values(&home).unwrap();
        let mut servo = Servo::new(dev.clone(), None).unwrap();
        let w = Wrench::new(Vector3::zeros(), Vector3::new(0.5, -1.0, 2.0));
        servo.step(&base, &w).unwrap(); // warm-up
        let mut active = base.clone();
        let n = allocations_during(|| {
            for k in 0..100 {
                // 0.2 mm: Dietmaier's home posture is close to where it merges with another
                // (2 mm on two legs leaves the real postures near it: no assembly at all).
                let s = (k as f64 * 0.05).sin() * 2e-4;
                active[0] = base[0] + s;
                active[1] = base[1] - s;
                std::hint::black_box(servo.step(&active, &w).unwrap());
                std::hint::black_box(servo.conditioning().unwrap());
            }
        });
        assert_eq!(n, 0, "{n} allocations in 100 servo steps of {name}");
        let trajectory = Trajectory::preset(&dev, None, None, Some(1.0)).unwrap();
        let mut sim = Simulation::new(&dev, trajectory, TrackOptions::default()).unwrap();
        sim.step().unwrap(); // warm-up
        let n = allocations_during(|| {
            for _ in 0..50 {
                std::hint::black_box(sim.step().unwrap());
            }
        });
        assert_eq!(n, 0, "{n} allocations in 50 tracking steps of {name}");
    }
}
