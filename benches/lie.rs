//! criterion benches of the Lie core: exp, log, adjoint, compose (issue 2).
//! Run with `cargo bench --bench lie`; numbers live in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hd2::lie::{Se3, So3, Twist};
use nalgebra::Vector3;

fn bench_lie(c: &mut Criterion) {
    let xi = Twist::new(Vector3::new(0.3, -1.1, 0.7), Vector3::new(0.2, 0.5, -0.4));
    let near_pi = Twist::new(
        Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-9),
        Vector3::x(),
    );
    let small = Twist::new(Vector3::new(1e-9, 0.0, 0.0), Vector3::y());
    let t = Se3::exp(&xi);
    let u = Se3::exp(&near_pi);
    let w = xi.angular;

    c.bench_function("so3_exp", |b| b.iter(|| So3::exp(black_box(&w))));
    c.bench_function("so3_log", |b| {
        let r = So3::exp(&w);
        b.iter(|| black_box(&r).log())
    });
    c.bench_function("se3_exp", |b| b.iter(|| Se3::exp(black_box(&xi))));
    c.bench_function("se3_exp_small_angle", |b| {
        b.iter(|| Se3::exp(black_box(&small)))
    });
    c.bench_function("se3_log", |b| b.iter(|| black_box(&t).log()));
    c.bench_function("se3_log_near_pi", |b| b.iter(|| black_box(&u).log()));
    c.bench_function("se3_adjoint", |b| b.iter(|| black_box(&t).adjoint()));
    c.bench_function("se3_act_twist", |b| {
        b.iter(|| black_box(&t).act_twist(black_box(&xi)))
    });
    c.bench_function("se3_compose", |b| b.iter(|| black_box(t) * black_box(u)));
    c.bench_function("se3_inverse", |b| b.iter(|| black_box(&t).inverse()));
    c.bench_function("se3_left_jacobian", |b| {
        b.iter(|| Se3::left_jacobian(black_box(&xi)))
    });
}

criterion_group!(benches, bench_lie);
criterion_main!(benches);
