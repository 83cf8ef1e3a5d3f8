//! FK + aligned Jacobian of a 6-joint DH arm with reused data (issue 3), and the same arm in
//! the `k` crate for comparison. Numbers live in BENCHMARKS.md.

#[path = "../tests/common/k_chain.rs"]
mod k_chain;

#[path = "../tests/common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOC: alloc_count::Counting = alloc_count::Counting;

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hd2::arm::{
    ArmData, ArmModel, DhConvention, DhRow, JacobianFrame, compute_jacobian, forward_kinematics,
};

/// The paper's Table 1 (standard-DH reading) with PHANToM 1.5-like lengths.
fn phantom() -> ArmModel {
    let alpha = [FRAC_PI_2, 0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0];
    let a = [0.0, 0.2096, 0.0, 0.0, 0.0, 0.0];
    let d = [0.1, 0.0, 0.0, 0.1695, 0.0, -0.05];
    let theta = [0.0, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
    let rows: Vec<DhRow> = (0..6)
        .map(|i| DhRow::revolute(alpha[i], a[i], d[i], theta[i]))
        .collect();
    ArmModel::from_dh("phantom", &rows, DhConvention::Standard, None).unwrap()
}

fn bench_arm(c: &mut Criterion) {
    let arm = phantom();
    let mut data = ArmData::new(&arm);
    let q = [0.1, 0.3, -0.2, 0.4, -0.3, 0.6];
    alloc_count::report("arm6_fk", || {
        forward_kinematics(&arm, &mut data, black_box(&q)).unwrap();
    });
    c.bench_function("arm6_fk", |b| {
        b.iter(|| forward_kinematics(&arm, &mut data, black_box(&q)).unwrap())
    });
    alloc_count::report("arm6_fk_aligned_jacobian", || {
        forward_kinematics(&arm, &mut data, black_box(&q)).unwrap();
        black_box(compute_jacobian(&arm, &mut data, JacobianFrame::Aligned).unwrap());
    });
    c.bench_function("arm6_fk_aligned_jacobian", |b| {
        b.iter(|| {
            forward_kinematics(&arm, &mut data, black_box(&q)).unwrap();
            black_box(compute_jacobian(&arm, &mut data, JacobianFrame::Aligned).unwrap());
        })
    });
    let chain = k_chain::to_k(&arm);
    let qk = k_chain::k_positions(&arm, &q);
    alloc_count::report("k_arm6_fk_jacobian", || {
        chain.set_joint_positions_unchecked(black_box(&qk));
        chain.update_transforms();
        black_box(k::jacobian(&chain));
    });
    c.bench_function("k_arm6_fk_jacobian", |b| {
        b.iter(|| {
            chain.set_joint_positions_unchecked(black_box(&qk));
            chain.update_transforms();
            black_box(k::jacobian(&chain));
        })
    });
}

/// The same arm with a body on every joint (issue 26): RNEA, CRBA and gravity torques.
fn bench_dynamics(c: &mut Criterion) {
    use hd2::arm::{gravity_torques, mass_matrix, rnea};
    use hd2::lie::Inertia;
    use nalgebra::{Matrix3, Vector3};
    let bodies = (0..6)
        .map(|i| {
            let k = i as f64;
            Inertia::new(
                0.1 + 0.02 * k,
                Vector3::new(0.01 * k, -0.02, 0.03),
                Matrix3::from_diagonal(&Vector3::new(2e-4, 3e-4, 4e-4)),
                "bench body",
            )
            .unwrap()
        })
        .collect();
    let arm = phantom().with_inertias(bodies).unwrap();
    let mut data = ArmData::new(&arm);
    let (q, v, a) = (
        [0.1, 0.3, -0.2, 0.4, -0.3, 0.6],
        [0.5, -0.2, 0.3, 0.1, 0.4, -0.6],
        [1.0, 0.2, -0.4, 0.3, 0.0, 0.5],
    );
    let g = Vector3::new(0.0, 0.0, -9.81);
    alloc_count::report("arm6_rnea", || {
        black_box(rnea(&arm, &mut data, black_box(&q), &v, &a, &g).unwrap());
    });
    c.bench_function("arm6_rnea", |b| {
        b.iter(|| black_box(rnea(&arm, &mut data, black_box(&q), &v, &a, &g).unwrap()[0]))
    });
    alloc_count::report("arm6_crba", || {
        black_box(mass_matrix(&arm, &mut data, black_box(&q)).unwrap());
    });
    c.bench_function("arm6_crba", |b| {
        b.iter(|| black_box(mass_matrix(&arm, &mut data, black_box(&q)).unwrap()[(0, 0)]))
    });
    alloc_count::report("arm6_gravity", || {
        black_box(gravity_torques(&arm, &mut data, black_box(&q), &g).unwrap());
    });
    c.bench_function("arm6_gravity", |b| {
        b.iter(|| black_box(gravity_torques(&arm, &mut data, black_box(&q), &g).unwrap()[0]))
    });
}

criterion_group!(benches, bench_arm, bench_dynamics);
criterion_main!(benches);
