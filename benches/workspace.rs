//! Workspace sweep throughput (issue 6): the full per-pose evaluation (IK of both arms from
//! home, closure check, every device measure and the class) over a 9 × 9 × 9 grid on all cores.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hd2::device::DeviceModel;
use hd2::workspace::{Grid, sweep};
use nalgebra::Vector3;

fn bench_workspace(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let centre = *dev.home_handle().unwrap().unwrap().translation();
    let grid = Grid::new(
        centre - Vector3::repeat(0.16),
        centre + Vector3::repeat(0.16),
        0.04,
    )
    .unwrap();
    let mut g = c.benchmark_group("workspace");
    g.sample_size(10);
    g.throughput(Throughput::Elements(grid.len() as u64));
    g.bench_function("sweep_729_poses", |b| {
        b.iter(|| sweep(&dev, &grid, &[Vector3::y()], &|_| {}))
    });
    g.finish();
}

criterion_group!(benches, bench_workspace);
criterion_main!(benches);
