//! The first-order tolerance bound over a grid, walked as the workspace sweep walks it.

use nalgebra::Vector3;

use super::{Grid, walk_lines_until};
use crate::device::DeviceModel;
use crate::error::{Error, Result};
use crate::record::{Column, Record, check_len, col, flag};

/// First-order tolerance bounds at one pose (see [`TolerancePlan`]).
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

/// The layout of the tolerance table (`hd2 sensitivity --workspace`, Python's
/// `dev.tolerance_workspace(...).table`).
impl Record for ToleranceAt {
    const NAME: &'static str = "tolerance row";
    const COLUMNS: &'static [Column] = &[
        col("x", "m", "point"),
        col("y", "m", "point"),
        col("z", "m", "point"),
        col("ax", "1", "axis"),
        col("ay", "1", "axis"),
        col("az", "1", "axis"),
        col("reachable", "", "reachable"),
        col("position_bound", "m", "position"),
        col("orientation_bound", "rad", "orientation"),
    ];
    type Row = [f64; 9];

    fn row(&self) -> [f64; 9] {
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

    fn from_row(r: &[f64]) -> Result<Self> {
        check_len::<Self>(r)?;
        Ok(Self {
            point: Vector3::new(r[0], r[1], r[2]),
            axis: Vector3::new(r[3], r[4], r[5]),
            reachable: flag::<Self>(r, 6)?,
            position: r[7],
            orientation: r[8],
        })
    }
}

/// The first-order tolerance bound over a workspace, as a plan: at every grid point ×
/// handle axis, the configuration [`SweepPlan::run`](super::SweepPlan::run) finds there (the
/// same traversal and IK, in the same order), the handle sensitivities
/// ([`DeviceModel::sensitivity`]) and the worst-case bounds for parameter tolerances
/// `±tolerances[j]` (one per [`DeviceModel::parameter_names`] entry). Checked and sized
/// before it runs, like [`SweepPlan`](super::SweepPlan).
#[derive(Clone, Debug)]
pub struct TolerancePlan<'m> {
    model: &'m DeviceModel,
    grid: Grid,
    directions: Vec<Vector3<f64>>,
    tolerances: Vec<f64>,
}

/// What a [`TolerancePlan`] gives: the bounds at every pose and their aggregates.
#[derive(Clone, Debug, PartialEq)]
pub struct ToleranceReport {
    /// The bounds, one per pose in sweep order (the rows of the tolerance table).
    pub bounds: Vec<ToleranceAt>,
    /// Their aggregates (`summary.json`), timed.
    pub summary: ToleranceSummary,
}

impl<'m> TolerancePlan<'m> {
    /// Checks a tolerance sweep of `model` over `grid` × `directions`: one finite,
    /// non-negative tolerance per parameter, at least one axis, each a direction, and at most
    /// [`MAX_TOLERANCE_POSES`](super::MAX_TOLERANCE_POSES) poses (counted before the axes are
    /// made).
    ///
    /// # Errors
    /// [`Error::PlanArgument`] naming `tolerances`, `axes` or `size`.
    pub fn new(
        model: &'m DeviceModel,
        grid: Grid,
        directions: &super::Directions,
        tolerances: &[f64],
    ) -> Result<Self> {
        let arg = |argument, reason| Error::PlanArgument { argument, reason };
        let n = model.parameter_names().len();
        if tolerances.len() != n {
            return Err(arg(
                "tolerances",
                format!(
                    "expected one tolerance per parameter ({n}), got {}",
                    tolerances.len()
                ),
            ));
        }
        if let Some(j) = tolerances.iter().position(|t| !t.is_finite() || *t < 0.0) {
            return Err(arg(
                "tolerances",
                format!(
                    "tolerance {j} ({}) must be finite and non-negative, got {}",
                    model.parameter_names()[j],
                    crate::Num(tolerances[j])
                ),
            ));
        }
        let count = directions.count();
        if count == 0 {
            return Err(arg("axes", "a sweep needs at least one handle axis".into()));
        }
        let poses = grid.len().saturating_mul(count);
        if poses > super::MAX_TOLERANCE_POSES {
            return Err(arg(
                "size",
                format!(
                    "the tolerance sweep has {} poses ({} points × {count} axes), more than the limit of {}",
                    super::plan::count_text(grid.count() * count as f64),
                    super::plan::count_text(grid.count()),
                    super::MAX_TOLERANCE_POSES
                ),
            ));
        }
        let directions = directions
            .make()
            .map_err(|e| arg("axes", super::plan::plain(e)))?;
        Ok(Self {
            model,
            grid,
            directions,
            tolerances: tolerances.to_vec(),
        })
    }

    fn columns() -> usize {
        <ToleranceAt as Record>::COLUMNS.len()
    }

    /// Poses the plan evaluates (grid points × axes).
    #[must_use]
    pub fn poses(&self) -> usize {
        self.grid.len() * self.directions.len()
    }

    /// The grid.
    #[must_use]
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The memory the run holds (each pose's bounds and its table row) and the bytes its
    /// tables take (NPY and CSV rows).
    #[must_use]
    pub fn estimate(&self) -> crate::budget::Estimate {
        let count = self.poses() as u128;
        let row = 8 * Self::columns() as u128;
        crate::budget::Estimate {
            memory: crate::budget::Need {
                what: "the tolerance sweep's poses",
                count,
                each: std::mem::size_of::<ToleranceAt>() as u128 + row,
            },
            files: crate::budget::Need {
                what: "the tolerance sweep's tables",
                // NPY: 8 bytes a value; CSV: at most 25 characters a value (`{:?}` of an f64).
                count,
                each: row + 25 * Self::columns() as u128,
            },
        }
    }

    /// Runs the plan: the bounds at every pose, in order, and their summary (its `axis` the
    /// first handle axis); `None` when `stop` was set (checked before each grid line).
    #[must_use]
    pub fn run(&self, stop: &std::sync::atomic::AtomicBool) -> Option<ToleranceReport> {
        let start = std::time::Instant::now();
        let model = self.model;
        let tolerances = &self.tolerances;
        let bounds = walk_lines_until(model, &self.grid, &self.directions, stop, |ev, pm| {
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
        });
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return None;
        }
        let mut summary = ToleranceSummary::new(model, &self.grid, &self.directions[0], &bounds);
        summary.wall_time_s = start.elapsed().as_secs_f64();
        Some(ToleranceReport { bounds, summary })
    }
}

/// Smallest, median and largest of a measure over the reachable poses (`None` when none is).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Spread {
    /// Smallest.
    pub min: Option<f64>,
    /// Median (the upper one of an even count).
    pub median: Option<f64>,
    /// Largest.
    pub max: Option<f64>,
}

impl Spread {
    pub(super) fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        Self {
            min: v.first().copied(),
            median: v.get(v.len() / 2).copied(),
            max: v.last().copied(),
        }
    }
}

/// The aggregates of a tolerance sweep: `hd2 sensitivity --workspace`'s `summary.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ToleranceSummary {
    /// The device's name.
    pub device: String,
    /// Grid points evaluated.
    pub points: usize,
    /// Of which reachable.
    pub reachable: usize,
    /// Grid points along x, y, z.
    #[serde(serialize_with = "crate::serialize::array_seq")]
    pub grid: [usize; 3],
    /// Grid spacing (m).
    pub resolution: f64,
    /// The handle axis.
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub axis: Vector3<f64>,
    /// The position bound (m) over the reachable points.
    pub position_bound_m: Spread,
    /// The orientation bound (rad) over the reachable points.
    pub orientation_bound_rad: Spread,
    /// Where the position bound is largest.
    pub worst_point: Option<[f64; 3]>,
    /// Wall-clock time of the sweep (s; 0 when not timed).
    pub wall_time_s: f64,
}

impl ToleranceSummary {
    /// Aggregates the bounds `out` of a tolerance sweep of `grid` along `axis`.
    #[must_use]
    pub fn new(model: &DeviceModel, grid: &Grid, axis: &Vector3<f64>, out: &[ToleranceAt]) -> Self {
        let reach: Vec<&ToleranceAt> = out.iter().filter(|t| t.reachable).collect();
        let worst = reach
            .iter()
            .max_by(|a, b| a.position.total_cmp(&b.position))
            .map(|t| [t.point.x, t.point.y, t.point.z]);
        Self {
            device: model.name().to_string(),
            points: out.len(),
            reachable: reach.len(),
            grid: grid.dims(),
            resolution: grid.resolution,
            axis: *axis,
            position_bound_m: Spread::of(reach.iter().map(|t| t.position).collect()),
            orientation_bound_rad: Spread::of(reach.iter().map(|t| t.orientation).collect()),
            worst_point: worst,
            wall_time_s: 0.0,
        }
    }
}
