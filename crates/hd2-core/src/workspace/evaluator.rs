//! One pose's measures: the lean, allocation-free evaluator (IK, update, Jacobi SVDs) and its fallback to the full analysis.

use nalgebra::{DMatrix, Vector3};

use crate::arm::ArmIk;
use crate::device::classify::{PassiveMotion, classify};
use crate::device::{Classification, DeviceData, DeviceModel, fit_limits, handle_rotation, update};
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::record::{Column, Record, check_len, col, flag};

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

/// The class of a [`class_code`].
fn class_of(code: f64) -> Result<Option<Classification>> {
    Ok(match code {
        -1.0 => None,
        0.0 => Some(Classification::Regular),
        1.0 => Some(Classification::Serial),
        2.0 => Some(Classification::Parallel),
        3.0 => Some(Classification::IdlePassiveMotion),
        c => {
            return Err(Error::InvalidArgument {
                reason: format!("workspace row: class code {c} is not -1, 0, 1, 2 or 3"),
            });
        }
    })
}

/// The layout of `hd2 workspace`'s table and of Python's `dev.workspace(...).table`.
impl Record for PoseMeasures {
    const NAME: &'static str = "workspace row";
    const COLUMNS: &'static [Column] = &[
        col("x", "m", "point"),
        col("y", "m", "point"),
        col("z", "m", "point"),
        col("ax", "1", "axis"),
        col("ay", "1", "axis"),
        col("az", "1", "axis"),
        col("reachable", "", "reachable"),
        col("closure_residual", "m|rad", "closure_residual"),
        col("sigma_min", "1", "sigma_min"),
        col("sigma_max", "1", "sigma_max"),
        col("condition", "1", "condition"),
        col("manipulability", "1", "manipulability"),
        col("paper_min_active", "1", "paper_minima"),
        col("paper_min_passive", "1", "paper_minima"),
        col("paper_min_rate_map", "1", "paper_minima"),
        col("class", "", "class"),
    ];
    type Row = [f64; 16];

    fn row(&self) -> [f64; 16] {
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

    /// The measures from one table row (e.g. rows of slabs computed elsewhere). Errors: a
    /// class code other than −1, 0, 1, 2, 3, or a reachable flag other than 0 or 1.
    fn from_row(r: &[f64]) -> Result<Self> {
        check_len::<Self>(r)?;
        let class = class_of(r[15])?;
        let reachable = flag::<Self>(r, 6)?;
        Ok(Self {
            point: Vector3::new(r[0], r[1], r[2]),
            axis: Vector3::new(r[3], r[4], r[5]),
            reachable,
            closure_residual: r[7],
            sigma_min: r[8],
            sigma_max: r[9],
            condition: r[10],
            manipulability: r[11],
            paper_minima: [r[12], r[13], r[14]],
            class,
        })
    }
}

/// Newton steps without a 10 % gain after which the evaluator gives up on an arm (an
/// unreachable pose). [`DeviceModel::inverse`] never gives up early; on a ±0.22 m box around
/// the HD²'s nominal point with three handle axes, Newton from home with this rule reaches
/// 22 386 of the 22 398 poses that 100 full iterations reach, at a third of the cost per
/// unreachable pose.
pub(super) const IK_STALL: usize = 12;

/// Evaluates one pose: IK from the home configuration, then the measures (a fresh
/// [`Evaluator`]; a sweep keeps one per worker).
pub fn evaluate_pose(
    model: &DeviceModel,
    point: &Vector3<f64>,
    axis: &Vector3<f64>,
) -> PoseMeasures {
    Evaluator::new(model).measure(point, axis, None)
}

/// Visits the `rows × cols` matrix `entry(r, c)` as the tall `m × n` matrix (`n ≤ m`) that
/// one-sided Jacobi takes, transposed when it is wide: `set(r, c, value)` for every entry of the
/// tall one. Returns `(m, n)`, `n = 0` (nothing visited) when the matrix is empty.
fn tall_entries(
    rows: usize,
    cols: usize,
    entry: impl Fn(usize, usize) -> f64,
    mut set: impl FnMut(usize, usize, f64),
) -> (usize, usize) {
    if rows == 0 || cols == 0 {
        return (0, 0);
    }
    let tall = cols <= rows;
    let (m, n) = if tall { (rows, cols) } else { (cols, rows) };
    for c in 0..n {
        for r in 0..m {
            set(r, c, if tall { entry(r, c) } else { entry(c, r) });
        }
    }
    (m, n)
}

/// Singular values (descending, `min(rows, cols)` of them) of the `rows × cols` matrix
/// `entry(r, c)`, by one-sided Jacobi in `work`, into `sv`; returns how many.
pub(super) fn singular_values_of(
    work: &mut DMatrix<f64>,
    sv: &mut [f64],
    rows: usize,
    cols: usize,
    entry: impl Fn(usize, usize) -> f64,
) -> usize {
    let (m, n) = tall_entries(rows, cols, entry, |r, c, v| work[(r, c)] = v);
    if n > 0 {
        crate::linalg::singular_values_jacobi(work, m, n, sv);
    }
    n
}

/// `rows × cols` matrix `entry(r, c)` as at most six columns of six entries (tall, as
/// [`singular_values_of`]; unused entries zero) for
/// [`singular_values_jacobi6_batch`](crate::linalg::singular_values_jacobi6_batch); returns the
/// column count (`min(rows, cols)`, 0 when empty). Both dimensions must be at most six.
fn six_columns(
    dst: &mut [[f64; 6]; 6],
    rows: usize,
    cols: usize,
    entry: impl Fn(usize, usize) -> f64,
) -> usize {
    *dst = [[0.0; 6]; 6];
    tall_entries(rows, cols, entry, |r, c, v| dst[c][r] = v).1
}

/// The per-pose evaluation with preallocated memory: IK of every arm (the same Newton, seeds
/// and limit handling as [`DeviceModel::inverse`], optionally seeded first by a neighbour's
/// solution), the closure check, one allocation-free [`update`](crate::device::update) and
/// one-sided Jacobi singular values of the four small matrices the measures need (side by
/// side when each fits six rows and columns, as on the HD²). Equal to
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
    pub(super) reach: Vec<Option<f64>>,
}

/// `Σ_i ‖t_i‖` over the joint placements of an all-revolute arm: every joint origin is
/// `t_1 + R_1 (t_2 + R_2 (… + t_n))` with rotations `R_i`, so the last one lies within that
/// distance of the base origin (triangle inequality). `None` if a joint is prismatic.
pub(super) fn reach_bound(arm: &crate::arm::ArmModel) -> Option<f64> {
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
            sv: vec![0.0; 4 * side],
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
    pub(super) fn measure(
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
        let (b, jtn) = (self.data.controlled_basis(), self.data.device_jacobian());
        let (nc, nd) = (b.ncols(), jtn.ncols());
        let (jp, ja, s_map) = (
            self.data.passive_jacobian(),
            self.data.active_jacobian(),
            self.data.passive_rate_map(),
        );
        // The four matrices: paper test 2 (J_p, rows scaled), test 1 (J_a, rows scaled), test 3
        // (S, np × na, dimensionless already) and the controlled device Jacobian, v rows scaled
        // before projecting: B_cᵀ diag(1, 1/l) J_T N.
        let jp_entry = |r: usize, c: usize| jp[(r, c)] * scale(r);
        let ja_entry = |r: usize, c: usize| ja[(r, c)] * scale(r);
        let s_entry = |r: usize, c: usize| s_map[(r, c)];
        let dev_entry = |r: usize, c: usize| {
            (0..6)
                .map(|i| b[(i, r)] * jtn[(i, c)] * scale(i))
                .sum::<f64>()
        };
        let side = self.work.nrows();
        let (sv_p, rest) = self.sv.split_at_mut(side);
        let (sv_a, rest) = rest.split_at_mut(side);
        let (sv_s, sv_d) = rest.split_at_mut(side);
        let fits = [(m, np), (m, na), (np, na), (nc, nd)]
            .iter()
            .all(|&(r, c)| r.max(c) <= 6);
        let ks = if fits {
            // All four side by side (bit-identical to one at a time, faster).
            let mut cols = [[[0.0; 6]; 6]; 4];
            let ns = [
                six_columns(&mut cols[0], m, np, jp_entry),
                six_columns(&mut cols[1], m, na, ja_entry),
                six_columns(&mut cols[2], np, na, s_entry),
                six_columns(&mut cols[3], nc, nd, dev_entry),
            ];
            let mut out = [[0.0; 6]; 4];
            crate::linalg::singular_values_jacobi6_batch(&mut cols, ns, &mut out);
            for (dst, (o, &n)) in [&mut *sv_p, &mut *sv_a, &mut *sv_s, &mut *sv_d]
                .into_iter()
                .zip(out.iter().zip(&ns))
            {
                dst[..n].copy_from_slice(&o[..n]);
            }
            Some(ns)
        } else {
            None
        };
        // Paper test 2 first: at a rank loss of J_p the class needs its null space (fallback).
        let k = match ks {
            Some(ns) => ns[0],
            None => singular_values_of(&mut self.work, sv_p, m, np, jp_entry),
        };
        let passive_min = if k > 0 { sv_p[k - 1] } else { nan };
        // The update's rank of J_p and its parallel test decide (the one rule the statics and
        // `analyze` use); such rare poses get the full analysis.
        if self.data.passive_rank() < np || self.data.parallel_singular() {
            return match model.analyze(&self.q) {
                Ok(a) => measures_from_analysis(unreachable, reachable, closure_residual, &a),
                Err(_) => unreachable,
            };
        }
        let k = match ks {
            Some(ns) => ns[1],
            None => singular_values_of(&mut self.work, sv_a, m, na, ja_entry),
        };
        let active_min = if k > 0 { sv_a[k - 1] } else { nan };
        let k = match ks {
            Some(ns) => ns[2],
            None => singular_values_of(&mut self.work, sv_s, np, na, s_entry),
        };
        let rate_min = if k > 0 { sv_s[k - 1] } else { nan };
        let k = match ks {
            Some(ns) => ns[3],
            None => singular_values_of(&mut self.work, sv_d, nc, nd, dev_entry),
        };
        let dev = &sv_d[..k];
        // As in `analyze`: fewer admissible rates than the generic controlled count is a lost
        // direction.
        let short = k < model.controlled_expected(nc);
        let (dmax, dmin) = if k > 0 {
            (dev[0], if short { 0.0 } else { dev[k - 1] })
        } else {
            (0.0, 0.0)
        };
        let deficient = model.direction_lost(dev) || short;
        PoseMeasures {
            reachable,
            closure_residual,
            sigma_min: dmin,
            sigma_max: dmax,
            // As in `analyze`: a serial configuration's condition is infinite.
            condition: if dmin > 0.0 && !deficient {
                dmax / dmin
            } else {
                f64::INFINITY
            },
            manipulability: if k > 0 && !deficient {
                dev.iter().product()
            } else {
                0.0
            },
            paper_minima: [active_min, passive_min, rate_min],
            class: Some(classify(PassiveMotion::None, deficient)),
            ..unreachable
        }
    }
}

/// The measures of a full analysis (the evaluator's fallback).
pub(super) fn measures_from_analysis(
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
