//! Workspace sweeps: a grid of handle points × a set of handle-axis directions; at each pose the
//! inverse kinematics of every arm, the closure check, the device measures (dimensionless with
//! the length scale), the paper's three measures and the singularity class. Parallel over all
//! cores with rayon, one device data per worker.

use nalgebra::{DMatrix, Vector3};
use rayon::prelude::*;

use crate::arm::ArmIk;
use crate::device::classify::{PassiveMotion, classify, columns_deficient, direction_lost};
use crate::device::{Classification, DeviceData, DeviceModel, fit_limits, handle_rotation, update};
use crate::error::{Error, Result};
use crate::lie::Se3;

/// A regular grid of points, inclusive of both bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Lower corner (m).
    pub min: Vector3<f64>,
    /// Upper corner (m).
    pub max: Vector3<f64>,
    /// Spacing (m).
    pub resolution: f64,
}

impl Grid {
    /// Validates the bounds (finite, `max > min` on every axis) and the resolution (> 0).
    pub fn new(min: Vector3<f64>, max: Vector3<f64>, resolution: f64) -> Result<Self> {
        let bad = |reason: String| Err(Error::InvalidModel { reason });
        if !(min.iter().chain(max.iter()).all(|v| v.is_finite())) {
            return bad("workspace bounds must be finite".into());
        }
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            if max[i] <= min[i] {
                return bad(format!(
                    "workspace bounds: {axis} max ({}) must exceed min ({})",
                    max[i], min[i]
                ));
            }
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return bad(format!(
                "workspace resolution must be positive, got {resolution}"
            ));
        }
        Ok(Self {
            min,
            max,
            resolution,
        })
    }

    /// Points per axis.
    #[must_use]
    pub fn dims(&self) -> [usize; 3] {
        let n =
            |i: usize| ((self.max[i] - self.min[i]) / self.resolution + 1e-9).floor() as usize + 1;
        [n(0), n(1), n(2)]
    }

    /// Total points.
    #[must_use]
    pub fn len(&self) -> usize {
        let [a, b, c] = self.dims();
        a.saturating_mul(b).saturating_mul(c)
    }

    /// Never empty once validated.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` (x fastest, then y, then z).
    #[must_use]
    pub fn point(&self, i: usize) -> Vector3<f64> {
        let [nx, ny, _] = self.dims();
        let (ix, iy, iz) = (i % nx, (i / nx) % ny, i / (nx * ny));
        self.min + Vector3::new(ix as f64, iy as f64, iz as f64) * self.resolution
    }

    /// Volume of one cell (m³).
    #[must_use]
    pub fn cell_volume(&self) -> f64 {
        self.resolution.powi(3)
    }
}

/// Handle-axis directions: `count` directions spread (Fibonacci lattice) over the cone of
/// half-angle `tilt` around `axis` (`tilt = 0` or `count = 1`: the axis alone).
pub fn cone_directions(axis: &Vector3<f64>, tilt: f64, count: usize) -> Result<Vec<Vector3<f64>>> {
    let n = axis.norm();
    if !(n.is_finite() && n > 1e-12) {
        return Err(Error::ZeroVector {
            what: "workspace handle axis",
        });
    }
    if !(tilt.is_finite() && (0.0..=std::f64::consts::PI).contains(&tilt)) || count == 0 {
        return Err(Error::InvalidModel {
            reason: format!("cone: tilt must be in [0, π] and count ≥ 1, got {tilt}, {count}"),
        });
    }
    let a = axis / n;
    if count == 1 || tilt == 0.0 {
        return Ok(vec![a]);
    }
    let r = crate::device::handle_rotation(&a, 0.0)?;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let cos_t = tilt.cos();
    Ok((0..count)
        .map(|k| {
            // Uniform in solid angle over the cap: cos θ from 1 down to cos(tilt).
            let z = 1.0 - (1.0 - cos_t) * k as f64 / (count - 1) as f64;
            let s = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * k as f64;
            r.rotate(&Vector3::new(s * phi.cos(), s * phi.sin(), z))
        })
        .collect())
}

/// The measures at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseMeasures {
    /// Handle point (m).
    pub point: Vector3<f64>,
    /// Handle axis.
    pub axis: Vector3<f64>,
    /// Every arm reached the pose (IK converged, limits respected, loop closed).
    pub reachable: bool,
    /// Closure residual after IK (rad, m).
    pub closure_residual: f64,
    /// Device σ_min, σ_max (dimensionless), condition and manipulability (NaN if unreachable).
    pub sigma_min: f64,
    /// See `sigma_min`.
    pub sigma_max: f64,
    /// `σ_max / σ_min`.
    pub condition: f64,
    /// Product of the device singular values.
    pub manipulability: f64,
    /// The paper's three measures: smallest singular values of `J_a`, `J_p`, `S`.
    pub paper_minima: [f64; 3],
    /// The class (`None` if unreachable).
    pub class: Option<Classification>,
}

/// Columns of [`PoseMeasures::row`]: the layout of `hd2 workspace`'s table and of
/// Python's `dev.workspace(...).table`.
pub const COLUMNS: [&str; 16] = [
    "x",
    "y",
    "z",
    "ax",
    "ay",
    "az",
    "reachable",
    "closure_residual",
    "sigma_min",
    "sigma_max",
    "condition",
    "manipulability",
    "paper_min_active",
    "paper_min_passive",
    "paper_min_rate_map",
    "class",
];

/// Numeric class code of the table: 0 regular, 1 serial, 2 parallel, 3 idle, −1 unreachable.
#[must_use]
pub fn class_code(c: Option<Classification>) -> f64 {
    match c {
        Some(Classification::Regular) => 0.0,
        Some(Classification::Serial) => 1.0,
        Some(Classification::Parallel) => 2.0,
        Some(Classification::IdlePassiveMotion) => 3.0,
        None => -1.0,
    }
}

impl PoseMeasures {
    /// The measures as one table row, in [`COLUMNS`] order.
    #[must_use]
    pub fn row(&self) -> [f64; 16] {
        [
            self.point.x,
            self.point.y,
            self.point.z,
            self.axis.x,
            self.axis.y,
            self.axis.z,
            f64::from(u8::from(self.reachable)),
            self.closure_residual,
            self.sigma_min,
            self.sigma_max,
            self.condition,
            self.manipulability,
            self.paper_minima[0],
            self.paper_minima[1],
            self.paper_minima[2],
            class_code(self.class),
        ]
    }
}

/// Newton steps without a 10 % gain after which the evaluator gives up on an arm (an
/// unreachable pose). [`DeviceModel::inverse`] never gives up early; on a ±0.22 m box around
/// the HD²'s nominal point with three handle axes, Newton from home with this rule reaches
/// 22 386 of the 22 398 poses that 100 full iterations reach, at a third of the cost per
/// unreachable pose.
const IK_STALL: usize = 12;

/// Evaluates one pose: IK from the home configuration, then the measures (a fresh
/// [`Evaluator`]; a sweep keeps one per worker).
pub fn evaluate_pose(
    model: &DeviceModel,
    point: &Vector3<f64>,
    axis: &Vector3<f64>,
) -> PoseMeasures {
    Evaluator::new(model).measure(point, axis, None)
}

/// Singular values (descending, `min(rows, cols)` of them) of the `rows × cols` matrix
/// `entry(r, c)`, by one-sided Jacobi in `work`, into `sv`; returns how many.
fn singular_values_of(
    work: &mut DMatrix<f64>,
    sv: &mut [f64],
    rows: usize,
    cols: usize,
    entry: impl Fn(usize, usize) -> f64,
) -> usize {
    if rows == 0 || cols == 0 {
        return 0;
    }
    let tall = cols <= rows;
    let (m, n) = if tall { (rows, cols) } else { (cols, rows) };
    for c in 0..n {
        for r in 0..m {
            work[(r, c)] = if tall { entry(r, c) } else { entry(c, r) };
        }
    }
    crate::linalg::singular_values_jacobi(work, m, n, sv);
    n
}

/// The per-pose evaluation with preallocated memory: IK of every arm (the same Newton, seeds
/// and limit handling as [`DeviceModel::inverse`], optionally seeded first by a neighbour's
/// solution), the closure check, one allocation-free [`update`](crate::device::update) and
/// one-sided Jacobi singular values of the four small matrices the measures need. Equal to
/// [`DeviceModel::analyze`]'s values at the same joint vector (the tests check it); where the
/// passive Jacobian loses rank (the classification then needs its null space) it falls back to
/// `analyze` itself. Allocation-free except in that fallback.
#[derive(Clone, Debug)]
pub struct Evaluator<'m> {
    model: &'m DeviceModel,
    data: DeviceData,
    ik: Vec<ArmIk>,
    q: Vec<f64>,
    best: Vec<f64>,
    work: DMatrix<f64>,
    sv: Vec<f64>,
    /// Per arm: the largest distance from its base origin of its last joint's origin
    /// (`Σ ‖placement translation‖`, revolute arms only; `None` with a prismatic joint).
    reach: Vec<Option<f64>>,
}

/// `Σ_i ‖t_i‖` over the joint placements of an all-revolute arm: every joint origin is
/// `t_1 + R_1 (t_2 + R_2 (… + t_n))` with rotations `R_i`, so the last one lies within that
/// distance of the base origin (triangle inequality). `None` if a joint is prismatic.
fn reach_bound(arm: &crate::arm::ArmModel) -> Option<f64> {
    arm.joints()
        .iter()
        .map(|j| {
            (j.kind == crate::arm::JointKind::Revolute).then(|| j.placement.translation().norm())
        })
        .sum()
}

impl<'m> Evaluator<'m> {
    /// Allocates everything one evaluation needs.
    #[must_use]
    pub fn new(model: &'m DeviceModel) -> Self {
        let dof = model.arms.iter().map(|a| a.arm.dof()).max().unwrap_or(0);
        let m = model.loop_equations();
        let side = m.max(6).max(model.active.len()).max(model.passive.len());
        Self {
            model,
            data: DeviceData::new(model),
            ik: model.arms.iter().map(|a| ArmIk::new(&a.arm)).collect(),
            q: vec![0.0; model.joint_count()],
            best: vec![0.0; dof],
            work: DMatrix::zeros(side, side),
            sv: vec![0.0; side],
            reach: model.arms.iter().map(|a| reach_bound(&a.arm)).collect(),
        }
    }

    /// The joint vector of the last reachable pose (concatenated, arm by arm).
    #[must_use]
    pub fn solution(&self) -> &[f64] {
        &self.q
    }

    /// IK of every arm into `self.q`; `false` if an arm cannot reach or violates a limit.
    fn inverse(&mut self, point: &Vector3<f64>, axis: &Vector3<f64>, seed: Option<&[f64]>) -> bool {
        let model = self.model;
        let Ok(r) = handle_rotation(axis, 0.0) else {
            return false;
        };
        if !point.iter().all(|x| x.is_finite()) {
            return false;
        }
        let h = Se3::new(r, *point);
        for (k, a) in model.arms.iter().enumerate() {
            let target = a.base.inverse() * h * a.handle.inverse();
            // A necessary condition, ~50 ns: the last joint's origin (fixed by the target, as
            // the last motion turns about it) within the arm's reach.
            if let Some(r) = self.reach[k] {
                let origin = (target * a.arm.tip().inverse()).translation().norm();
                if origin > r * (1.0 + 1e-9) + 1e-12 {
                    return false;
                }
            }
            let range = model.arm_range(k);
            let n = a.arm.dof();
            let seeds = [
                seed.map(|s| &s[range.clone()]),
                model.home.as_deref().map(|s| &s[range.clone()]),
            ];
            let Ok((best_res, _)) = self.ik[k].solve_seeded(
                &a.arm,
                &target,
                &seeds,
                &mut self.best[..n],
                model.length_scale,
                IK_STALL,
                true,
            ) else {
                return false;
            };
            if best_res >= 1e-12 || fit_limits(model, k, &mut self.best[..n]).is_err() {
                return false;
            }
            self.q[range].copy_from_slice(&self.best[..n]);
        }
        true
    }

    /// The measures at the handle pose `(point, axis)`; `seed` (a concatenated joint vector,
    /// e.g. a neighbouring pose's [`Evaluator::solution`]) is tried before home and zeros.
    /// Errors when the seed is not one value per joint or not finite; an unreachable pose is a
    /// result (`reachable = false`), not an error.
    pub fn evaluate(
        &mut self,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        seed: Option<&[f64]>,
    ) -> Result<PoseMeasures> {
        if let Some(s) = seed {
            self.model.check_q(s).map_err(|e| match e {
                Error::WrongLength { expected, got, .. } => Error::WrongLength {
                    what: "evaluator seed",
                    expected,
                    got,
                },
                other => other,
            })?;
        }
        Ok(self.measure(point, axis, seed))
    }

    /// [`Evaluator::evaluate`] with a seed known to fit (the sweep's own).
    fn measure(
        &mut self,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        seed: Option<&[f64]>,
    ) -> PoseMeasures {
        let nan = f64::NAN;
        let unreachable = PoseMeasures {
            point: *point,
            axis: *axis,
            reachable: false,
            closure_residual: nan,
            sigma_min: nan,
            sigma_max: nan,
            condition: nan,
            manipulability: nan,
            paper_minima: [nan; 3],
            class: None,
        };
        if !self.inverse(point, axis, seed) {
            return unreachable;
        }
        let model = self.model;
        if update(model, &mut self.data, &self.q).is_err() {
            return unreachable;
        }
        let closure_residual = self.data.closure_residual();
        let reachable = closure_residual < 1e-9;
        let l = model.length_scale;
        let scale = |r: usize| if r % 6 >= 3 { 1.0 / l } else { 1.0 };
        let (m, na, np) = (
            self.data.active_jacobian().nrows(),
            self.data.active_jacobian().ncols(),
            self.data.passive_jacobian().ncols(),
        );
        // Paper test 2 first: at a rank loss of J_p the class needs its null space (fallback).
        let jp = self.data.passive_jacobian();
        let k = singular_values_of(&mut self.work, &mut self.sv, m, np, |r, c| {
            jp[(r, c)] * scale(r)
        });
        let passive_min = if k > 0 { self.sv[k - 1] } else { nan };
        let passive_deficient = columns_deficient(&self.sv[..k], np);
        if passive_deficient {
            return match model.analyze(&self.q) {
                Ok(a) => measures_from_analysis(unreachable, reachable, closure_residual, &a),
                Err(_) => unreachable,
            };
        }
        // Paper test 1: J_a, rows scaled.
        let ja = self.data.active_jacobian();
        let k = singular_values_of(&mut self.work, &mut self.sv, m, na, |r, c| {
            ja[(r, c)] * scale(r)
        });
        let active_min = if k > 0 { self.sv[k - 1] } else { nan };
        // Paper test 3: S (np × na), dimensionless already.
        let s_map = self.data.passive_rate_map();
        let k = singular_values_of(&mut self.work, &mut self.sv, np, na, |r, c| s_map[(r, c)]);
        let rate_min = if k > 0 { self.sv[k - 1] } else { nan };
        // The controlled device Jacobian, v rows scaled before projecting: B_cᵀ diag(1, 1/l) J_T N.
        let (b, jtn) = (self.data.controlled_basis(), self.data.device_jacobian());
        let (nc, nd) = (b.ncols(), jtn.ncols());
        let k = singular_values_of(&mut self.work, &mut self.sv, nc, nd, |r, c| {
            (0..6).map(|i| b[(i, r)] * jtn[(i, c)] * scale(i)).sum()
        });
        let dev = &self.sv[..k];
        let (dmax, dmin) = if k > 0 {
            (dev[0], dev[k - 1])
        } else {
            (0.0, 0.0)
        };
        let deficient = direction_lost(dev);
        PoseMeasures {
            reachable,
            closure_residual,
            sigma_min: dmin,
            sigma_max: dmax,
            condition: if dmin > 0.0 {
                dmax / dmin
            } else {
                f64::INFINITY
            },
            manipulability: if k > 0 { dev.iter().product() } else { 0.0 },
            paper_minima: [active_min, passive_min, rate_min],
            class: Some(classify(PassiveMotion::None, deficient)),
            ..unreachable
        }
    }
}

/// The measures of a full analysis (the evaluator's fallback).
fn measures_from_analysis(
    base: PoseMeasures,
    reachable: bool,
    closure_residual: f64,
    a: &crate::device::Analysis,
) -> PoseMeasures {
    let sv = &a.singular_values;
    let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    PoseMeasures {
        reachable,
        closure_residual,
        sigma_min: last(&sv.device),
        sigma_max: sv.device.first().copied().unwrap_or(f64::NAN),
        condition: a.condition,
        manipulability: a.manipulability,
        paper_minima: [
            last(&sv.active),
            last(&sv.passive),
            last(&sv.passive_rate_map),
        ],
        class: Some(a.classification),
        ..base
    }
}

/// Sweeps every grid point × direction in parallel; `progress` is called with the number of
/// poses done so far (from worker threads). Poses are returned in grid order, directions
/// innermost.
///
/// Work is split by grid lines along x; along a line each pose's IK is seeded first by the
/// previous points' solutions for the same direction, extrapolated linearly (continuation: the
/// assembly mode is followed from point to point, and Newton needs two or three steps instead
/// of a dozen from home),
/// then by home and zeros as in [`evaluate_pose`]. The first point of every line starts from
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
fn walk_lines<T: Send>(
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

/// The most poses a workspace sweep takes unless the caller forces it (`hd2 workspace
/// --force`); the one limit of the CLI and Python.
pub const MAX_POSES: usize = 100_000_000;

/// The most points of a tolerance sweep, and the most axes of an orientation sweep.
pub const MAX_TOLERANCE_POSES: usize = 10_000_000;

/// Checks a sweep's pose count against `limit`, naming both.
pub fn check_size(poses: usize, limit: usize) -> Result<()> {
    if poses > limit {
        return Err(Error::InvalidArgument {
            reason: format!(
                "the sweep has {poses} poses, more than the limit {limit}: coarsen the resolution"
            ),
        });
    }
    Ok(())
}

/// Aggregates of a sweep. Serialised, it is `hd2 workspace`'s `summary.json` and Python's
/// `ws.summary` (`threshold` is written `condition_threshold`, `class_counts` as a dict
/// `regular`, `serial`, `parallel`, `idle`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WorkspaceSummary {
    /// Poses evaluated.
    pub poses: usize,
    /// Handle axes per grid point.
    pub directions: usize,
    /// Grid points along x, y, z.
    #[serde(serialize_with = "crate::serialize::array_seq")]
    pub grid: [usize; 3],
    /// Grid spacing (m).
    pub resolution: f64,
    /// Reachable poses.
    pub reachable_poses: usize,
    /// Volume of the points reachable with at least one direction (m³).
    pub reachable_volume: f64,
    /// Volume of the points reachable with every direction (dexterous, m³).
    pub dexterous_volume: f64,
    /// Volume of the points with a direction of condition number below `threshold` (m³).
    pub well_conditioned_volume: f64,
    /// The condition threshold used.
    #[serde(rename = "condition_threshold")]
    pub threshold: f64,
    /// Smallest and median device σ_min over reachable poses.
    pub min_sigma_min: f64,
    /// See `min_sigma_min`.
    pub median_sigma_min: f64,
    /// Smallest and median condition over reachable poses.
    pub min_condition: f64,
    /// See `min_condition`.
    pub median_condition: f64,
    /// Counts per class: regular, serial, parallel, idle.
    #[serde(serialize_with = "class_counts")]
    pub class_counts: [usize; 4],
    /// Wall-clock time of the sweep (s; 0 from [`summarize`] alone, set by [`run_sweep`]).
    pub wall_time_s: f64,
    /// Poses per wall-clock second (0 when not timed).
    pub poses_per_second: f64,
}

fn class_counts<S: serde::Serializer>(
    c: &[usize; 4],
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(4))?;
    for (name, n) in ["regular", "serial", "parallel", "idle"].iter().zip(c) {
        m.serialize_entry(name, n)?;
    }
    m.end()
}

/// Checks a well-conditioned threshold: a finite condition number above 1.
pub fn check_threshold(threshold: f64) -> Result<()> {
    if threshold.is_finite() && threshold > 1.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            reason: format!("threshold must be a condition number above 1, got {threshold}"),
        })
    }
}

/// [`sweep`] then [`summarize`], timed: the workflow `hd2 workspace` and Python's
/// `dev.workspace` both run. Checks the threshold (a condition number above 1) and the size
/// ([`MAX_POSES`] unless `force`) before any work.
pub fn run_sweep(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    threshold: f64,
    force: bool,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<(Vec<PoseMeasures>, WorkspaceSummary)> {
    check_threshold(threshold)?;
    if directions.is_empty() {
        return Err(Error::InvalidArgument {
            reason: "a sweep needs at least one handle axis".into(),
        });
    }
    if !force {
        check_size(grid.len().saturating_mul(directions.len()), MAX_POSES)?;
    }
    let start = std::time::Instant::now();
    let poses = sweep(model, grid, directions, progress);
    let wall = start.elapsed().as_secs_f64();
    let mut summary = summarize(grid, directions.len(), &poses, threshold);
    summary.wall_time_s = wall;
    summary.poses_per_second = if wall > 0.0 {
        poses.len() as f64 / wall
    } else {
        0.0
    };
    Ok((poses, summary))
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Summarises poses in the order [`sweep`] returns them.
#[must_use]
pub fn summarize(
    grid: &Grid,
    directions: usize,
    poses: &[PoseMeasures],
    threshold: f64,
) -> WorkspaceSummary {
    let cell = grid.cell_volume();
    let mut any = 0usize;
    let mut all = 0usize;
    let mut good = 0usize;
    for chunk in poses.chunks(directions.max(1)) {
        let r = chunk.iter().filter(|p| p.reachable).count();
        any += usize::from(r > 0);
        all += usize::from(r == chunk.len());
        good += usize::from(chunk.iter().any(|p| p.reachable && p.condition < threshold));
    }
    let reach: Vec<&PoseMeasures> = poses.iter().filter(|p| p.reachable).collect();
    let mut classes = [0usize; 4];
    for p in &reach {
        let i = match p.class {
            Some(Classification::Regular) => 0,
            Some(Classification::Serial) => 1,
            Some(Classification::Parallel) => 2,
            Some(Classification::IdlePassiveMotion) => 3,
            None => continue,
        };
        classes[i] += 1;
    }
    WorkspaceSummary {
        poses: poses.len(),
        directions,
        grid: grid.dims(),
        resolution: grid.resolution,
        reachable_poses: reach.len(),
        reachable_volume: any as f64 * cell,
        dexterous_volume: all as f64 * cell,
        well_conditioned_volume: good as f64 * cell,
        threshold,
        min_sigma_min: reach
            .iter()
            .map(|p| p.sigma_min)
            .fold(f64::INFINITY, f64::min),
        median_sigma_min: median(reach.iter().map(|p| p.sigma_min).collect()),
        min_condition: reach
            .iter()
            .map(|p| p.condition)
            .fold(f64::INFINITY, f64::min),
        median_condition: median(reach.iter().map(|p| p.condition).collect()),
        class_counts: classes,
        wall_time_s: 0.0,
        poses_per_second: 0.0,
    }
}

/// First-order tolerance bounds at one pose (see [`tolerance_sweep`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToleranceAt {
    /// Handle point (m).
    pub point: Vector3<f64>,
    /// Handle axis.
    pub axis: Vector3<f64>,
    /// The pose was reached (else the bounds are NaN).
    pub reachable: bool,
    /// Worst-case handle point error (m): `Σ_j |v_j| t_j`.
    pub position: f64,
    /// Worst-case handle orientation error (rad): `Σ_j |ω_j| t_j`.
    pub orientation: f64,
}

/// Columns of the tolerance table (`hd2 sensitivity --workspace`).
pub const TOLERANCE_COLUMNS: [&str; 9] = [
    "x",
    "y",
    "z",
    "ax",
    "ay",
    "az",
    "reachable",
    "position_bound",
    "orientation_bound",
];

impl ToleranceAt {
    /// The bounds as one row, in [`TOLERANCE_COLUMNS`] order.
    #[must_use]
    pub fn row(&self) -> [f64; 9] {
        [
            self.point.x,
            self.point.y,
            self.point.z,
            self.axis.x,
            self.axis.y,
            self.axis.z,
            f64::from(u8::from(self.reachable)),
            self.position,
            self.orientation,
        ]
    }
}

/// Tolerance analysis over the workspace: at every grid point × direction, the configuration
/// [`sweep`] finds there (the same traversal and IK), the handle sensitivities
/// ([`DeviceModel::sensitivity`]) and the first-order worst-case bounds for parameter
/// tolerances `±tolerances[j]` (one per [`DeviceModel::parameter_names`] entry). Order as
/// [`sweep`].
pub fn tolerance_sweep(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    tolerances: &[f64],
) -> Result<Vec<ToleranceAt>> {
    let n = model.parameter_names().len();
    if tolerances.len() != n {
        return Err(Error::WrongLength {
            what: "tolerances (one per parameter)",
            expected: n,
            got: tolerances.len(),
        });
    }
    if let Some(j) = tolerances.iter().position(|t| !t.is_finite() || *t < 0.0) {
        return Err(Error::InvalidArgument {
            reason: format!(
                "tolerance {j} must be finite and non-negative, got {}",
                tolerances[j]
            ),
        });
    }
    Ok(walk_lines(model, grid, directions, &|_| {}, |ev, pm| {
        let unreachable = ToleranceAt {
            point: pm.point,
            axis: pm.axis,
            reachable: false,
            position: f64::NAN,
            orientation: f64::NAN,
        };
        if !pm.reachable {
            return unreachable;
        }
        match model
            .sensitivity(ev.solution())
            .and_then(|s| s.tolerance_bound(tolerances))
        {
            Ok((position, orientation)) => ToleranceAt {
                reachable: true,
                position,
                orientation,
                ..unreachable
            },
            Err(_) => unreachable,
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{ArmModel, DhConvention, DhRow};

    fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// The reach bound holds at random configurations of random revolute arms, and is attained
    /// by a stretched planar arm (it is not vacuous).
    #[test]
    fn reach_bound_bounds_the_last_joint_origin() {
        let mut s = 7u64;
        for conv in [DhConvention::Standard, DhConvention::Modified] {
            for _ in 0..20 {
                let rows: Vec<DhRow> = (0..5)
                    .map(|_| {
                        DhRow::revolute(
                            3.0 * lcg(&mut s),
                            lcg(&mut s),
                            lcg(&mut s),
                            3.0 * lcg(&mut s),
                        )
                    })
                    .collect();
                let arm = ArmModel::from_dh("r", &rows, conv, None).unwrap();
                let r = reach_bound(&arm).unwrap();
                for _ in 0..200 {
                    let q: Vec<f64> = (0..5).map(|_| 3.2 * lcg(&mut s)).collect();
                    let o = (arm.forward(&q).unwrap() * arm.tip().inverse())
                        .translation()
                        .norm();
                    assert!(o <= r * (1.0 + 1e-12), "{o} > {r}");
                }
            }
        }
        let planar = [
            DhRow::revolute(0.0, 1.0, 0.0, 0.0),
            DhRow::revolute(0.0, 0.5, 0.0, 0.0),
        ];
        let arm = ArmModel::from_dh("2R", &planar, DhConvention::Modified, None).unwrap();
        // Modified DH: joint origins at x = 1 and 1 + 0.5 along the stretched arm: attained.
        assert!((reach_bound(&arm).unwrap() - 1.5).abs() < 1e-15);
        let o = (arm.forward(&[0.0, 0.0]).unwrap() * arm.tip().inverse())
            .translation()
            .norm();
        assert!((o - 1.5).abs() < 1e-15);
    }

    /// Every pose the reach test rejects is one that full inverse kinematics cannot reach.
    #[test]
    fn reach_rejections_are_unreachable() {
        let dev = DeviceModel::hd2().unwrap();
        let c = *dev.home_handle().unwrap().unwrap().translation();
        let g = Grid::new(c - Vector3::repeat(0.5), c + Vector3::repeat(0.5), 0.1).unwrap();
        let mut ev = Evaluator::new(&dev);
        let mut rejected = 0;
        for i in 0..g.len() {
            let p = g.point(i);
            let h = Se3::new(handle_rotation(&Vector3::y(), 0.0).unwrap(), p);
            let out = dev.arms.iter().enumerate().any(|(k, a)| {
                let t = a.base.inverse() * h * a.handle.inverse();
                (t * a.arm.tip().inverse()).translation().norm()
                    > ev.reach[k].unwrap() * (1.0 + 1e-9)
            });
            if out {
                rejected += 1;
                assert!(!ev.evaluate(&p, &Vector3::y(), None).unwrap().reachable);
                assert!(dev.inverse(&p, &Vector3::y(), 0.0, None).is_err(), "{p:?}");
            }
        }
        assert!(rejected > 100, "{rejected}");
    }
}
