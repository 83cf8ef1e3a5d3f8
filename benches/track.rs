//! The full default tracking run (6283 steps at 1 ms, RK4, projection, every measure), compute
//! only — no file writing (issue 5). Numbers live in BENCHMARKS.md.

use criterion::{Criterion, criterion_group, criterion_main};
use hd2::device::DeviceModel;
use hd2::track::{Controller, TrackOptions, Trajectory, track};

fn bench_track(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let home = dev.home().unwrap().to_vec();
    let centre = *dev
        .handle_pose(0, &home[dev.arm_range(0)])
        .unwrap()
        .translation();
    let mut g = c.benchmark_group("track");
    g.sample_size(10);
    g.bench_function("default_run_6283_steps", |b| {
        b.iter(|| track(&dev, Trajectory::paper(centre), TrackOptions::default()).unwrap())
    });
    g.bench_function("paper_eq23_run_6283_steps", |b| {
        let opts = TrackOptions {
            controller: Controller::Paper,
            ..TrackOptions::default()
        };
        b.iter(|| track(&dev, Trajectory::paper(centre), opts).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench_track);
criterion_main!(benches);
