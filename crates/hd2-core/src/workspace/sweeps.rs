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

/// The part of [`sweep`] on grid lines `lines` (a line is the points along x at one `(y, z)`;
/// line `iy + ny·iz`, `0..ny·nz`): exactly those rows of [`sweep`]'s result, since every line
/// starts from home. Splitting a sweep into slabs of lines (one per worker process or
/// machine) and concatenating their results in order gives the single-process table.
/// Errors: a range past the grid's lines.
pub fn sweep_lines(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    lines: std::ops::Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
) -> crate::Result<Vec<PoseMeasures>> {
    let [_, ny, nz] = grid.dims();
    if lines.start > lines.end || lines.end > ny * nz {
        return Err(crate::Error::InvalidArgument {
            reason: format!(
                "grid lines {}..{}: the grid has {} lines (ny · nz)",
                lines.start,
                lines.end,
                ny * nz
            ),
        });
    }
    Ok(walk_line_range(
        model,
        grid,
        directions,
        lines,
        progress,
        None,
        |_, pm| pm,
    ))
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
    let [_, ny, nz] = grid.dims();
    walk_line_range(model, grid, directions, 0..ny * nz, progress, None, each)
}

/// [`walk_lines`] that skips the remaining grid lines once `stop` is set (the caller then
/// discards the rows).
pub(super) fn walk_lines_until<T: Send>(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    stop: &std::sync::atomic::AtomicBool,
    each: impl Fn(&Evaluator<'_>, PoseMeasures) -> T + Sync,
) -> Vec<T> {
    let [_, ny, nz] = grid.dims();
    walk_line_range(
        model,
        grid,
        directions,
        0..ny * nz,
        &|_| {},
        Some(stop),
        each,
    )
}

/// [`sweep`] that gives up when `stop` is set (checked before each grid line): `None` then,
/// the full result otherwise. For callers that must stay interruptible (Python's Ctrl-C).
pub fn sweep_until(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    progress: &(dyn Fn(usize) + Sync),
    stop: &std::sync::atomic::AtomicBool,
) -> Option<Vec<PoseMeasures>> {
    let [_, ny, nz] = grid.dims();
    let out = walk_line_range(
        model,
        grid,
        directions,
        0..ny * nz,
        progress,
        Some(stop),
        |_, pm| pm,
    );
    (!stop.load(std::sync::atomic::Ordering::Relaxed)).then_some(out)
}

/// [`sweep_lines`] that returns early (with fewer rows) when `stop` is set, checked before each
/// line; its caller must then discard the rows.
pub(super) fn sweep_line_range_until(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    lines: std::ops::Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    stop: &std::sync::atomic::AtomicBool,
) -> Vec<PoseMeasures> {
    walk_line_range(
        model,
        grid,
        directions,
        lines,
        progress,
        Some(stop),
        |_, pm| pm,
    )
}

/// [`walk_lines`] on the lines `lines` only.
fn walk_line_range<T: Send>(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    lines: std::ops::Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    stop: Option<&std::sync::atomic::AtomicBool>,
    each: impl Fn(&Evaluator<'_>, PoseMeasures) -> T + Sync,
) -> Vec<T> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    let [nx, _, _] = grid.dims();
    let nd = directions.len();
    lines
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
                if stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed)) {
                    return Vec::new();
                }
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
    let never = std::sync::atomic::AtomicBool::new(false);
    orientation_sweep_until(model, point, directions, &never).unwrap_or_default()
}

/// [`orientation_sweep`] that gives up when `stop` is set (checked before each axis): `None`
/// then. For callers that must stay interruptible (Python's Ctrl-C).
pub fn orientation_sweep_until(
    model: &DeviceModel,
    point: &Vector3<f64>,
    directions: &[Vector3<f64>],
    stop: &std::sync::atomic::AtomicBool,
) -> Option<Vec<PoseMeasures>> {
    let out: Vec<Option<PoseMeasures>> = directions
        .par_iter()
        .map_init(
            || Evaluator::new(model),
            |ev, d| {
                (!stop.load(std::sync::atomic::Ordering::Relaxed))
                    .then(|| ev.measure(point, d, None))
            },
        )
        .collect();
    out.into_iter().collect()
}

/// One handle axis of an orientation sweep: its tilt from the cone's axis, whether it is
/// reachable, and the condition there.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TiltResult {
    /// Angle from the cone's axis (degrees).
    pub tilt_deg: f64,
    /// The pose was reached.
    pub reachable: bool,
    /// Condition number there (`null` in JSON when unreachable or singular).
    pub condition: f64,
}

/// The aggregates of an orientation sweep at one point: `hd2 workspace --point`'s
/// `orientation.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct OrientationSummary {
    /// The handle point (m).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub point: Vector3<f64>,
    /// Axes tried.
    pub directions: usize,
    /// Of which reachable.
    pub reachable: usize,
    /// The largest tilt reached (degrees; 0 when none).
    pub max_reachable_tilt_deg: f64,
    /// The smallest tilt not reached (degrees; `null` in JSON when every axis is reached).
    pub min_unreachable_tilt_deg: f64,
    /// Per axis, in sweep order.
    pub tilts: Vec<TiltResult>,
}

impl OrientationSummary {
    /// Aggregates the poses of [`orientation_sweep`] at `point` around the cone axis `axis`.
    #[must_use]
    pub fn new(point: &Vector3<f64>, axis: &Vector3<f64>, poses: &[PoseMeasures]) -> Self {
        let a = crate::lie::unit_direction(axis).unwrap_or_else(Vector3::z);
        let tilts: Vec<TiltResult> = poses
            .iter()
            .map(|p| TiltResult {
                tilt_deg: p.axis.dot(&a).clamp(-1.0, 1.0).acos().to_degrees(),
                reachable: p.reachable,
                condition: p.condition,
            })
            .collect();
        Self {
            point: *point,
            directions: poses.len(),
            reachable: tilts.iter().filter(|t| t.reachable).count(),
            max_reachable_tilt_deg: tilts
                .iter()
                .filter(|t| t.reachable)
                .map(|t| t.tilt_deg)
                .fold(0.0, f64::max),
            min_unreachable_tilt_deg: tilts
                .iter()
                .filter(|t| !t.reachable)
                .map(|t| t.tilt_deg)
                .fold(f64::INFINITY, f64::min),
            tilts,
        }
    }
}
