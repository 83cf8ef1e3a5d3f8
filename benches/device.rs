//! The HD² per-cycle update (FK of both arms, Jacobians in {W}, elimination, N, J_T, J_T N),
//! statics, and a warm-started assembly (issue 4). Numbers live in BENCHMARKS.md.

#[path = "../tests/common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOC: alloc_count::Counting = alloc_count::Counting;

#[path = "../tests/common/bodies.rs"]
mod bodies;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hd2::device::{AssemblyOptions, DeviceData, DeviceModel, torques, update};
use hd2::lie::Wrench;
use nalgebra::Vector3;

fn bench_device(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let mut data = DeviceData::new(&dev);
    let home = dev.home().unwrap().to_vec();
    alloc_count::report("hd2_update", || {
        update(&dev, &mut data, black_box(&home)).unwrap();
    });
    c.bench_function("hd2_update", |b| {
        b.iter(|| update(&dev, &mut data, black_box(&home)).unwrap())
    });
    let w = Wrench::new(Vector3::new(0.01, 0.0, 0.02), Vector3::new(1.0, -0.5, 2.0));
    let mut tau = [0.0; 6];
    alloc_count::report("hd2_update_and_torques", || {
        update(&dev, &mut data, black_box(&home)).unwrap();
        torques(&mut data, black_box(&w), &[0.5], &mut tau).unwrap();
    });
    c.bench_function("hd2_update_and_torques", |b| {
        b.iter(|| {
            update(&dev, &mut data, black_box(&home)).unwrap();
            torques(&mut data, black_box(&w), &[0.5], &mut tau).unwrap();
        })
    });
    // Warm start: the previous cycle's state, actives moved by a servo tick's worth.
    let actives: Vec<f64> = dev
        .active_values(&home)
        .unwrap()
        .iter()
        .map(|a| a + 1e-3)
        .collect();
    let opts = AssemblyOptions::default();
    alloc_count::report("hd2_assemble_warm", || {
        black_box(
            dev.assemble_with(&mut data, black_box(&actives), Some(&home), &opts)
                .unwrap(),
        );
    });
    c.bench_function("hd2_assemble_warm", |b| {
        b.iter(|| {
            dev.assemble_with(&mut data, black_box(&actives), Some(&home), &opts)
                .unwrap()
        })
    });
    alloc_count::report("hd2_assemble_allocating", || {
        black_box(
            dev.assemble(black_box(&actives), Some(&home), &opts)
                .unwrap(),
        );
    });
    c.bench_function("hd2_assemble_allocating", |b| {
        b.iter(|| {
            dev.assemble(black_box(&actives), Some(&home), &opts)
                .unwrap()
        })
    });
    // The haptic servo cycle on consistent encoder readings: the device's IK around a 3 cm
    // circle, 942 cycles a lap (0.2 mm per cycle: 0.2 m/s at 1 kHz); warm closed-chain FK,
    // the update and the torques.
    let c0 = *dev.home_handle().unwrap().unwrap().translation();
    let axis = dev.home_axis().unwrap().unwrap();
    let mut g = home.clone();
    let lap: Vec<Vec<f64>> = (0..942)
        .map(|i| {
            let t = f64::from(i) * std::f64::consts::TAU / 942.0;
            let p = c0 + 0.03 * Vector3::new(t.cos() - 1.0, t.sin(), 0.0);
            let st = dev.inverse(&p, &axis, 0.0, Some(&g)).unwrap();
            g = st.q.clone();
            dev.active_values(&st.q).unwrap()
        })
        .collect();
    let mut servo = hd2::device::Servo::new(dev.clone(), None).unwrap();
    let mut k = 0usize;
    alloc_count::report("hd2_servo_step", || {
        k = (k + 1) % lap.len();
        servo.step(black_box(&lap[k]), black_box(&w)).unwrap();
        black_box(servo.torques());
    });
    c.bench_function("hd2_servo_step", |b| {
        b.iter(|| {
            k = (k + 1) % lap.len();
            servo.step(black_box(&lap[k]), black_box(&w)).unwrap();
            black_box(servo.torques());
        })
    });
    // The same lap with gravity compensation (issue 26 item 4), on the HD² with a 0.1 kg body
    // on every joint (the preset has none: with no bodies the compensation skips its arithmetic).
    let body = hd2::lie::Inertia::new(
        0.1,
        Vector3::new(0.01, 0.02, 0.03),
        nalgebra::Matrix3::from_diagonal(&Vector3::new(2e-4, 3e-4, 4e-4)),
        "bench body",
    )
    .unwrap();
    let arms: Vec<_> = dev
        .arms()
        .iter()
        .map(|da| {
            let mut da = da.clone();
            da.arm = da
                .arm
                .clone()
                .with_inertias(vec![body; da.arm.joint_count()])
                .unwrap();
            da
        })
        .collect();
    let heavy = DeviceModel::new(dev.name(), arms, Some(dev.length_scale()))
        .unwrap()
        .with_home(home.clone())
        .unwrap();
    let mut servo_g = hd2::device::Servo::new(heavy, None).unwrap();
    servo_g
        .set_gravity(Some(Vector3::new(0.0, 0.0, -9.80665)))
        .unwrap();
    alloc_count::report("hd2_servo_step_gravity", || {
        k = (k + 1) % lap.len();
        servo_g.step(black_box(&lap[k]), black_box(&w)).unwrap();
        black_box(servo_g.torques());
    });
    c.bench_function("hd2_servo_step_gravity", |b| {
        b.iter(|| {
            k = (k + 1) % lap.len();
            servo_g.step(black_box(&lap[k]), black_box(&w)).unwrap();
            black_box(servo_g.torques());
        })
    });
    alloc_count::report("hd2_analyze", || {
        let _ = dev.analyze(black_box(&home)).unwrap();
    });
    c.bench_function("hd2_analyze", |b| {
        b.iter(|| dev.analyze(black_box(&home)).unwrap())
    });
}

/// Design sensitivities at a configuration away from home: the handle twist per parameter
/// (exact, one QR solve for all 60 columns) and the σ_min/κ derivatives (120 rebuilt and
/// re-assembled devices).
fn bench_sensitivity(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let mut a = dev.active_values(&home).unwrap();
    a[0] += 0.1;
    // A configuration off home: the offset motor floats back (any move allowed).
    let floating = hd2::device::AssemblyOptions {
        max_floated_motion: f64::INFINITY,
        ..hd2::device::AssemblyOptions::default()
    };
    let q = dev.assemble(&a, Some(&home), &floating).unwrap().q;
    alloc_count::report("hd2_sensitivity_60_parameters", || {
        let _ = dev.sensitivity(&q).unwrap();
    });
    c.bench_function("hd2_sensitivity_60_parameters", |b| {
        b.iter(|| dev.sensitivity(&q).unwrap())
    });
    let mut g = c.benchmark_group("slow");
    g.sample_size(10);
    g.bench_function("hd2_measure_sensitivity_60_parameters", |b| {
        b.iter(|| dev.measure_sensitivity(&q, 1e-5).unwrap())
    });
    g.finish();
}

/// The closed chain's forward dynamics and one RK4 step of the simulator (issue 26 item 3) on
/// the HD² with bodies, beside one arm's FK + aligned Jacobian (the baseline) in the same run.
fn bench_simulate(c: &mut Criterion) {
    use hd2::arm::{ArmData, JacobianFrame, compute_jacobian, forward_kinematics};
    use hd2::device::{SimulationOptions, Simulator, forward_dynamics};
    let dev = bodies::hd2_with_bodies(3, true);
    let home = dev.home().unwrap().to_vec();
    let arm = &dev.arms()[0].arm;
    let mut ad = ArmData::new(arm);
    let qa = &home[dev.arm_range(0)];
    c.bench_function("baseline_arm_fk_aligned_jacobian", |b| {
        b.iter(|| {
            forward_kinematics(arm, &mut ad, black_box(qa)).unwrap();
            black_box(compute_jacobian(arm, &mut ad, JacobianFrame::Aligned).unwrap()[0]);
        })
    });
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut data = DeviceData::new(&dev);
    let v = vec![0.0; home.len()];
    let tau = [0.01; 6];
    alloc_count::report("hd2_forward_dynamics", || {
        black_box(forward_dynamics(&dev, &mut data, &home, &v, &tau, &g).unwrap());
    });
    c.bench_function("hd2_forward_dynamics", |b| {
        b.iter(|| forward_dynamics(&dev, &mut data, black_box(&home), &v, &tau, &g).unwrap())
    });
    let options = SimulationOptions {
        dt: 1e-3,
        gravity: g,
        compensate_gravity: true,
    };
    let mut sim = Simulator::new(&dev, &home, &v, options).unwrap();
    alloc_count::report("hd2_simulate_rk4_step", || {
        sim.step(black_box(&[0.0; 6])).unwrap();
    });
    c.bench_function("hd2_simulate_rk4_step", |b| {
        b.iter(|| sim.step(black_box(&[0.0; 6])).unwrap())
    });
}

criterion_group!(benches, bench_device, bench_sensitivity, bench_simulate);
criterion_main!(benches);
