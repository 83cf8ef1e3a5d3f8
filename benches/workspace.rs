//! Workspace sweep throughput (issue 6): the full per-pose evaluation (IK of both arms seeded
//! by continuation along grid lines, closure check, every device measure and the class) on all
//! cores, over a box inside the workspace and over the default-sized box that reaches past it.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hd2::device::DeviceModel;
use hd2::workspace::{Collect, Directions, Evaluator, Grid, SweepPlan};
use nalgebra::Vector3;

fn bench_workspace(c: &mut Criterion) {
    let dev = DeviceModel::hd2().unwrap();
    let centre = *dev.home_handle().unwrap().unwrap().translation();
    let inside = Grid::new(
        centre - Vector3::repeat(0.06),
        centre + Vector3::repeat(0.06),
        0.005,
    )
    .unwrap();
    let past = Grid::new(
        centre - Vector3::repeat(0.16),
        centre + Vector3::repeat(0.16),
        0.01,
    )
    .unwrap();
    let mut g = c.benchmark_group("workspace");
    g.sample_size(10);
    for (name, grid) in [
        ("sweep_inside_15625_poses", &inside),
        ("sweep_past_35937_poses", &past),
    ] {
        g.throughput(Throughput::Elements(grid.len() as u64));
        let plan = SweepPlan::new(
            &dev,
            *grid,
            &Directions::Axes(vec![Vector3::y()]),
            20.0,
            false,
        )
        .unwrap();
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut table = Collect::default();
                plan.run(&mut table).unwrap();
                table.poses
            })
        });
    }
    g.finish();
    // One pose on one core: 9 cm from home seeded by home, and seeded by the solution at a
    // point 5 mm away (the sweep's case).
    let mut ev = Evaluator::new(&dev);
    let (p, axis) = (centre + Vector3::new(0.06, 0.03, -0.06), Vector3::y());
    ev.evaluate(&(p - Vector3::new(0.005, 0.0, 0.0)), &axis, None)
        .unwrap();
    let seed = ev.solution().to_vec();
    let mut g = c.benchmark_group("pose");
    g.bench_function("evaluate_from_home", |b| {
        b.iter(|| ev.evaluate(&p, &axis, None).unwrap())
    });
    g.bench_function("evaluate_from_neighbour", |b| {
        b.iter(|| ev.evaluate(&p, &axis, Some(&seed)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench_workspace);
criterion_main!(benches);
