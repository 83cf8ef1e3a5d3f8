//! The sweeps: grid lines in parallel with continuation seeds, and the orientation sweep at a point.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::{Evaluator, Grid, PoseMeasures};
use crate::device::DeviceModel;

/// The traversal of a sweep ([`SweepPlan::run`](super::SweepPlan::run)): lines along x in
/// parallel, continuation seeds along each line; `each` maps the evaluator (holding the pose's
/// joint vector in [`Evaluator::solution`] when reachable) and the pose's measures to the
/// output. Skips the remaining grid lines once `stop` is set (the caller then discards the
/// rows).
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
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
        each,
    )
}

/// The sweep's traversal on the grid lines `lines`: lines in parallel (one evaluator a
/// worker), each from home, continuation seeds along it; `progress` gets the poses done so far
/// (from worker threads), `stop` is asked before each line (a stopped walk returns fewer rows,
/// for its caller to discard).
pub(super) fn walk_line_range<T: Send>(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    lines: std::ops::Range<usize>,
    progress: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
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
                if stop() {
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

/// The orientation workspace at one point as a plan: which handle axes of a cone are
/// reachable there, each evaluated from home (in parallel). Checked and sized before it runs,
/// like [`SweepPlan`](super::SweepPlan).
#[derive(Clone, Debug)]
pub struct OrientationPlan<'m> {
    model: &'m DeviceModel,
    point: Vector3<f64>,
    axis: Vector3<f64>,
    directions: Vec<Vector3<f64>>,
}

impl<'m> OrientationPlan<'m> {
    /// Checks an orientation sweep of `model` at `point` over the axes of `cone` (a
    /// [`Directions::Cone`](super::Directions::Cone)): the point finite, at most
    /// [`MAX_TOLERANCE_POSES`](super::MAX_TOLERANCE_POSES) axes unless `force` (counted before
    /// they are made).
    ///
    /// # Errors
    /// [`Error::PlanArgument`](crate::Error::PlanArgument) naming `point`, `axes` or `size`.
    pub fn new(
        model: &'m DeviceModel,
        point: Vector3<f64>,
        cone: &super::Directions,
        force: bool,
    ) -> crate::Result<Self> {
        let arg = |argument, reason| crate::Error::PlanArgument { argument, reason };
        if !point.iter().all(|v| v.is_finite()) {
            return Err(arg(
                "point",
                format!(
                    "({}, {}, {}) is not a finite point",
                    point.x, point.y, point.z
                ),
            ));
        }
        let super::Directions::Cone { axis, .. } = cone else {
            return Err(arg(
                "axes",
                "an orientation sweep takes a cone of axes".into(),
            ));
        };
        let n = cone.count();
        if n > super::MAX_TOLERANCE_POSES && !force {
            return Err(arg(
                "size",
                format!(
                    "the orientation sweep has {n} axes, more than the limit of {}",
                    super::MAX_TOLERANCE_POSES
                ),
            ));
        }
        let directions = cone
            .make()
            .map_err(|e| arg("axes", super::plan::plain(e)))?;
        Ok(Self {
            model,
            point,
            axis: *axis,
            directions,
        })
    }

    /// The handle axes (unit), in sweep order.
    #[must_use]
    pub fn directions(&self) -> &[Vector3<f64>] {
        &self.directions
    }

    /// The memory the run holds (each axis's measures and its table row) and the bytes its
    /// tables take (NPY and CSV rows).
    #[must_use]
    pub fn estimate(&self) -> crate::budget::Estimate {
        let count = self.directions.len() as u128;
        crate::budget::Estimate {
            memory: crate::budget::Need {
                what: "the orientation sweep's axes",
                count,
                each: (std::mem::size_of::<PoseMeasures>()
                    + 8 * <PoseMeasures as crate::record::Record>::COLUMNS.len())
                    as u128,
            },
            files: crate::budget::Need {
                what: "the orientation sweep's tables",
                count,
                each: (8 * <PoseMeasures as crate::record::Record>::COLUMNS.len() + 260) as u128,
            },
        }
    }

    /// Runs the plan: every axis's measures, in order, and their summary; `None` when `stop`
    /// was set (checked before each axis).
    #[must_use]
    pub fn run(
        &self,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Option<(Vec<PoseMeasures>, OrientationSummary)> {
        let out: Vec<Option<PoseMeasures>> = self
            .directions
            .par_iter()
            .map_init(
                || Evaluator::new(self.model),
                |ev, d| {
                    (!stop.load(std::sync::atomic::Ordering::Relaxed))
                        .then(|| ev.measure(&self.point, d, None))
                },
            )
            .collect();
        let poses: Vec<PoseMeasures> = out.into_iter().collect::<Option<_>>()?;
        let summary = OrientationSummary::new(&self.point, &self.axis, &poses);
        Some((poses, summary))
    }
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
    /// Aggregates the poses of an [`OrientationPlan`] at `point` around the cone axis `axis`.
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
