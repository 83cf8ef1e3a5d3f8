//! The sweeps: grid lines in parallel with continuation seeds, and the orientation sweep at a point.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::{Evaluator, Grid, PoseMeasures};
use crate::device::DeviceModel;

/// Sweeps every grid point × direction in parallel; `progress` is called with the number of
/// poses done so far (from worker threads). Poses are returned in grid order, directions
/// innermost.
///
/// Work is split by grid lines along x; along a line each pose's IK is seeded first by the
/// previous points' solutions for the same direction, extrapolated linearly (continuation: the
/// assembly mode is followed from point to point, and Newton needs two or three steps instead
/// of a dozen from home),
/// then by home and zeros as in [`evaluate_pose`](super::evaluate_pose). The first point of every line starts from
/// home, so the result does not depend on how the lines are shared among threads.
pub fn sweep(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<PoseMeasures> {
    walk_lines(model, grid, directions, progress, |_, pm| pm)
}

/// The traversal of [`sweep`]: lines along x in parallel, continuation seeds along each line;
/// `each` maps the evaluator (holding the pose's joint vector in
/// [`Evaluator::solution`] when reachable) and the pose's measures to the output.
pub(super) fn walk_lines<T: Send>(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    progress: &(dyn Fn(usize) + Sync),
    each: impl Fn(&Evaluator<'_>, PoseMeasures) -> T + Sync,
) -> Vec<T> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    let [nx, ny, nz] = grid.dims();
    let nd = directions.len();
    (0..ny * nz)
        .into_par_iter()
        .map_init(
            || {
                let nq = model.joint_count();
                (
                    Evaluator::new(model),
                    // Per direction: the last two solutions along the line, how many of the
                    // last points in a row were reachable, and the seed buffer.
                    vec![[vec![0.0; nq], vec![0.0; nq]]; nd],
                    vec![0usize; nd],
                    vec![0.0; nq],
                )
            },
            |(ev, last, run, seed), line| {
                run.iter_mut().for_each(|r| *r = 0);
                let mut out = Vec::with_capacity(nx * nd);
                for ix in 0..nx {
                    let p = grid.point(line * nx + ix);
                    for (k, d) in directions.iter().enumerate() {
                        // Seed: linear extrapolation of the last two solutions (equal steps
                        // along the line), else the last one.
                        let [prev, prev2] = &last[k];
                        let s = match run[k] {
                            0 => None,
                            1 => Some(prev.as_slice()),
                            _ => {
                                for ((s, a), b) in seed.iter_mut().zip(prev).zip(prev2) {
                                    *s = 2.0 * a - b;
                                }
                                Some(seed.as_slice())
                            }
                        };
                        let pm = ev.measure(&p, d, s);
                        if pm.reachable {
                            let [prev, prev2] = &mut last[k];
                            std::mem::swap(prev, prev2);
                            prev.copy_from_slice(ev.solution());
                            run[k] += 1;
                        } else {
                            run[k] = 0;
                        }
                        out.push(each(ev, pm));
                    }
                }
                let n = done.fetch_add(out.len(), std::sync::atomic::Ordering::Relaxed) + out.len();
                progress(n);
                out
            },
        )
        .flatten_iter()
        .collect()
}

/// Orientation workspace at one point: every direction evaluated from home (in parallel), in
/// order.
pub fn orientation_sweep(
    model: &DeviceModel,
    point: &Vector3<f64>,
    directions: &[Vector3<f64>],
) -> Vec<PoseMeasures> {
    directions
        .par_iter()
        .map_init(|| Evaluator::new(model), |ev, d| ev.measure(point, d, None))
        .collect()
}
