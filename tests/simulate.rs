//! Closed-chain forward dynamics and the RK4 simulator (issue 26 item 3) against what holds
//! independently of how hd2 solves the constrained equations: the loop stays closed along
//! `q + v t + ½ q̈ t²` to third order (the frames, not the constraint Jacobian, measure it);
//! the generalized force `M q̈ + h − τ` does no work along any assembled motion (d'Alembert; the
//! motions come from assembly of moved motor readings); energy is conserved to RK4's order
//! (halving dt divides the drift by ~16); gravity compensation holds the HD² still to 1e-9 m
//! for 10 s, and without it the handle falls, trading potential for kinetic energy. The
//! comparison with MuJoCo is in `tests/python/test_simulate.py`.

use hd2::device::{
    AssemblyOptions, DeviceData, DeviceModel, SimulationOptions, Simulator, forward_dynamics,
};
use hd2::lie::Se3;
use nalgebra::Vector3;

#[path = "common/bodies.rs"]
mod bodies;
use bodies::{Stream, hd2_with_bodies};

const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// The handle frames of every arm at `q` (from the arms' own forward kinematics).
fn handles(dev: &DeviceModel, q: &[f64]) -> Vec<Se3> {
    (0..dev.arms().len())
        .map(|k| dev.handle_pose(k, &q[dev.arm_range(k)]).unwrap())
        .collect()
}

fn closure(dev: &DeviceModel, q: &[f64]) -> f64 {
    let h = handles(dev, q);
    (1..h.len())
        .map(|k| h[0].difference(&h[k]).amax())
        .fold(0.0, f64::max)
}

/// A random rate vector on the free motions at the start of `sim`.
fn free_rates(sim: &mut Simulator, r: &mut Stream, size: f64) -> Vec<f64> {
    let n = sim.q().len();
    let raw: Vec<f64> = (0..n).map(|_| size * r.next()).collect();
    sim.closing_rates(&raw).unwrap()
}

fn options(dt: f64, gravity: Vector3<f64>, compensate: bool) -> SimulationOptions {
    SimulationOptions {
        dt,
        gravity,
        compensate_gravity: compensate,
    }
}

#[test]
fn accelerations_keep_the_loop_closed_to_second_order_and_constraint_forces_do_no_work() {
    let dev = hd2_with_bodies(5, false);
    let home = dev.home().unwrap().to_vec();
    let mut r = Stream(12);
    let mut sim =
        Simulator::new(&dev, &home, &vec![0.0; home.len()], options(1e-3, G, false)).unwrap();
    let v = free_rates(&mut sim, &mut r, 1.0);
    let tau: Vec<f64> = (0..dev.active_joints().len())
        .map(|_| 0.3 * r.next())
        .collect();
    let mut data = DeviceData::new(&dev);
    let motion = forward_dynamics(&dev, &mut data, &home, &v, &tau, &G).unwrap();
    // The HD²'s loop: 12 joints, rank-6 constraint, 6 free motions (5 + the handle spin).
    assert_eq!((motion.constraint_rank, motion.mobility), (6, 6));
    let a = &motion.accelerations;
    // Closure along the second-order path is O(t³); along the first-order one O(t²).
    let path = |t: f64, acc: f64| -> Vec<f64> {
        (0..home.len())
            .map(|i| home[i] + v[i] * t + 0.5 * acc * a[i] * t * t)
            .collect()
    };
    let (t1, t2) = (2e-3, 1e-3);
    let (c1, c2) = (closure(&dev, &path(t1, 1.0)), closure(&dev, &path(t2, 1.0)));
    let ratio = c1 / c2;
    assert!(
        (6.0..10.0).contains(&ratio),
        "closure along q + vt + ½q̈t² must be third order: {c1:e} / {c2:e} = {ratio}"
    );
    let wrong = closure(&dev, &path(t1, 0.0));
    assert!(
        wrong > 5.0 * c1,
        "without q̈ the closure is second order: {wrong:e} vs {c1:e}"
    );

    // d'Alembert: along every assembled motion δq, (M q̈ + h − τ)·δq = 0, with M and h each
    // arm's own (per-arm Newton–Euler, checked against Pinocchio elsewhere).
    let mut force = vec![0.0; home.len()];
    for (k, da) in dev.arms().iter().enumerate() {
        let range = dev.arm_range(k);
        let mut ad = hd2::arm::ArmData::new(&da.arm);
        let g_base = da.base.rotation().inverse().rotate(&G);
        let f = hd2::arm::rnea(
            &da.arm,
            &mut ad,
            &home[range.clone()],
            &v[range.clone()],
            &a[range.clone()],
            &g_base,
        )
        .unwrap();
        force[range].copy_from_slice(f.as_slice());
    }
    for (g, &(k, c)) in dev.active_joints().iter().enumerate() {
        force[dev.arm_range(k).start + c] -= tau[g];
    }
    let motors = dev.active_values(&home).unwrap();
    let mut checked = 0;
    for j in 0..motors.len() {
        let h = 1e-6;
        let moved = |s: f64| {
            let mut m = motors.clone();
            m[j] += s * h;
            let lenient = AssemblyOptions {
                max_floated_motion: f64::INFINITY,
                ..AssemblyOptions::default()
            };
            dev.assemble(&m, Some(&home), &lenient).unwrap().q
        };
        let (p, m) = (moved(1.0), moved(-1.0));
        let dq: Vec<f64> = (0..home.len()).map(|i| (p[i] - m[i]) / (2.0 * h)).collect();
        let work: f64 = dq.iter().zip(&force).map(|(x, f)| x * f).sum();
        let scale: f64 = dq.iter().zip(&force).map(|(x, f)| (x * f).abs()).sum();
        assert!(
            work.abs() <= 1e-6 * scale.max(1e-3),
            "motor {j}: the constraint forces do work {work:e} (scale {scale:e})"
        );
        checked += 1;
    }
    assert_eq!(checked, 6);
}

/// Energy drift over `t_end` of a free motion from home (no torques), and the worst closure.
fn drift(dev: &DeviceModel, gravity: Vector3<f64>, dt: f64, t_end: f64) -> (f64, f64) {
    let home = dev.home().unwrap().to_vec();
    let mut sim = Simulator::new(
        dev,
        &home,
        &vec![0.0; home.len()],
        options(dt, gravity, false),
    )
    .unwrap();
    let v = free_rates(&mut sim, &mut Stream(77), 2.0);
    let mut sim = Simulator::new(dev, &home, &v, options(dt, gravity, false)).unwrap();
    let (k0, p0) = sim.energy().unwrap();
    let tau = vec![0.0; dev.active_joints().len()];
    let steps = (t_end / dt).round() as usize;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sim.step(&tau).unwrap();
        worst = worst.max(sim.closure());
    }
    let (k1, p1) = sim.energy().unwrap();
    assert!(k0 > 0.01, "the motion must carry energy: {k0}");
    // The state the simulator reports really is closed (the arms' own FK).
    assert!(closure(dev, sim.q()) <= 1e-12);
    ((k1 + p1 - k0 - p0).abs(), worst)
}

#[test]
fn rk4_conserves_energy_to_fourth_order_and_keeps_the_loop_closed() {
    let dev = hd2_with_bodies(6, false);
    for gravity in [Vector3::zeros(), G] {
        let (e1, c1) = drift(&dev, gravity, 4e-3, 0.4);
        let (e2, c2) = drift(&dev, gravity, 2e-3, 0.4);
        let ratio = e1 / e2;
        assert!(
            (10.0..24.0).contains(&ratio),
            "halving dt must divide the energy drift by ~16: {e1:e} / {e2:e} = {ratio}"
        );
        assert!(c1.max(c2) <= 1e-12, "closure {:e}", c1.max(c2));
    }
}

#[test]
fn gravity_compensation_holds_the_hd2_still_and_without_it_the_handle_falls() {
    // Bodies the handle spin turns have their centres on its axis (no idle torque).
    let dev = hd2_with_bodies(7, true);
    let home = dev.home().unwrap().to_vec();
    let zero = vec![0.0; home.len()];
    let tau = vec![0.0; dev.active_joints().len()];
    let mut held = Simulator::new(&dev, &home, &zero, options(1e-2, G, true)).unwrap();
    let start = held.handle();
    for _ in 0..1000 {
        held.step(&tau).unwrap();
    }
    assert!((held.time() - 10.0).abs() < 1e-9);
    let moved = (held.handle().translation() - start.translation()).norm();
    assert!(
        moved <= 1e-9,
        "the compensated HD² drifted {moved:e} m in 10 s"
    );
    assert!(held.applied_torques().iter().any(|t| t.abs() > 1e-3));

    let mut free = Simulator::new(&dev, &home, &zero, options(1e-3, G, false)).unwrap();
    let (_, p0) = free.energy().unwrap();
    for _ in 0..200 {
        free.step(&tau).unwrap();
    }
    let (k1, p1) = free.energy().unwrap();
    let fall = start.translation().z - free.handle().translation().z;
    assert!(
        fall > 1e-3,
        "without compensation the handle must fall: {fall:e} m in 0.2 s"
    );
    assert!(
        k1 > 1e-3 && (p0 - p1 - k1).abs() <= 1e-6 * k1,
        "energy: ΔV = {}, K = {k1}",
        p0 - p1
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    let dev = hd2_with_bodies(8, false);
    let home = dev.home().unwrap().to_vec();
    let n = home.len();
    let zero = vec![0.0; n];
    let o = options(1e-3, G, false);
    let msg = |r: hd2::Result<Simulator>| r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(msg(Simulator::new(&dev, &home[1..], &zero, o)).contains("expected 12 values"));
    let mut open = home.clone();
    open[0] += 0.1;
    assert!(msg(Simulator::new(&dev, &open, &zero, o)).contains("not closed"));
    let mut v = zero.clone();
    v[0] = 1.0;
    assert!(msg(Simulator::new(&dev, &home, &v, o)).contains("open the loop"));
    v[0] = f64::NAN;
    assert!(msg(Simulator::new(&dev, &home, &v, o)).contains("finite"));
    for dt in [0.0, -1.0, f64::INFINITY, f64::NAN] {
        assert!(msg(Simulator::new(&dev, &home, &zero, options(dt, G, false))).contains("dt"));
    }
    let mut sim = Simulator::new(&dev, &home, &zero, o).unwrap();
    assert!(sim.step(&[0.0]).is_err());
    assert!(sim.step(&[f64::NAN; 6]).is_err());
    assert_eq!(
        sim.q(),
        home.as_slice(),
        "a failed step leaves the state as it was"
    );
    // Massless bodies: the free motions move no mass.
    let bare = DeviceModel::hd2().unwrap();
    let mut data = DeviceData::new(&bare);
    let e = forward_dynamics(&bare, &mut data, &home, &zero, &[0.0; 6], &G).unwrap_err();
    assert!(e.to_string().contains("moves no mass"), "{e}");
}
