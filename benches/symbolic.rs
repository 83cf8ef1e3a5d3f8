//! Generated closed forms (issue 13) beside the numeric core, in one run: arm A's FK + aligned
//! Jacobian as `hd2.symbolic` writes it (`benches/generated/hd2_kernels.rs`, rewritten by
//! `benches/python/symbolic_kernels.py --write`) against `forward_kinematics` +
//! `compute_jacobian`, and the closed-form compatibility row `c` against the core's per-cycle
//! update (which gets `c` from the QR of `J_p`). Both pairs are checked to agree to 1e-12 first.
//! Numbers live in BENCHMARKS.md.

#[rustfmt::skip]
#[path = "generated/hd2_kernels.rs"]
mod generated;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hd2::arm::{ArmData, JacobianFrame, compute_jacobian, forward_kinematics};
use hd2::device::{DeviceData, DeviceModel, update};

fn bench_symbolic(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let arm = dev.arms()[0].arm.clone();
    let mut data = ArmData::new(&arm);
    let q6 = [0.1, 0.3, -0.2, 0.4, -0.3, 0.6];
    let mut out52 = [0.0; 52];

    // Agreement first: the generated pose and Jacobian are the core's.
    forward_kinematics(&arm, &mut data, &q6).unwrap();
    let j = compute_jacobian(&arm, &mut data, JacobianFrame::Aligned)
        .unwrap()
        .clone_owned();
    generated::arm_fk_jacobian(&q6, &[], &mut out52);
    let t = data.tip().to_matrix();
    for r in 0..4 {
        for k in 0..4 {
            assert!((out52[4 * r + k] - t[(r, k)]).abs() < 1e-12);
        }
    }
    for r in 0..6 {
        for k in 0..6 {
            assert!((out52[16 + 6 * r + k] - j[(r, k)]).abs() < 1e-12);
        }
    }

    c.bench_function("arm_fk_jacobian_core", |b| {
        b.iter(|| {
            forward_kinematics(&arm, &mut data, black_box(&q6)).unwrap();
            black_box(compute_jacobian(&arm, &mut data, JacobianFrame::Aligned).unwrap());
        })
    });
    c.bench_function("arm_fk_jacobian_generated", |b| {
        b.iter(|| {
            generated::arm_fk_jacobian(black_box(&q6), &[], &mut out52);
            black_box(&out52);
        })
    });

    let home: Vec<f64> = dev.home().unwrap().to_vec();
    let q12: [f64; 12] = home.clone().try_into().unwrap();
    let mut ddata = DeviceData::new(&dev);
    let mut out6 = [0.0; 6];
    update(&dev, &mut ddata, &home).unwrap();
    generated::hd2_compatibility(&q12, &[], &mut out6);
    let core = ddata.compatibilities().row(0).clone_owned();
    let sign = if core.iter().zip(&out6).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    for k in 0..6 {
        assert!((sign * out6[k] - core[k]).abs() < 1e-12, "c[{k}]");
    }
    c.bench_function("hd2_update_core", |b| {
        b.iter(|| {
            update(&dev, &mut ddata, black_box(&home)).unwrap();
            black_box(ddata.compatibilities().row(0)[0]);
        })
    });
    c.bench_function("hd2_compatibility_generated", |b| {
        b.iter(|| {
            generated::hd2_compatibility(black_box(&q12), &[], &mut out6);
            black_box(&out6);
        })
    });
}

criterion_group!(benches, bench_symbolic);
criterion_main!(benches);
