//! The first-order tolerance bound over a grid, walked as the workspace sweep walks it.

use nalgebra::Vector3;

use super::{Grid, walk_lines_until};
use crate::device::DeviceModel;
use crate::error::{Error, Result};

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
/// [`SweepPlan::run`](super::SweepPlan::run) finds there (the same traversal and IK), the handle sensitivities
/// ([`DeviceModel::sensitivity`]) and the first-order worst-case bounds for parameter
/// tolerances `±tolerances[j]` (one per [`DeviceModel::parameter_names`] entry). Order as
/// [`SweepPlan::run`](super::SweepPlan::run).
pub fn tolerance_sweep(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    tolerances: &[f64],
) -> Result<Vec<ToleranceAt>> {
    let never = std::sync::atomic::AtomicBool::new(false);
    Ok(tolerance_sweep_until(model, grid, directions, tolerances, &never)?.unwrap_or_default())
}

/// [`tolerance_sweep`] that gives up when `stop` is set (checked before each grid line):
/// `Ok(None)` then. For callers that must stay interruptible (Python's Ctrl-C).
pub fn tolerance_sweep_until(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    tolerances: &[f64],
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Option<Vec<ToleranceAt>>> {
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
    let rows = walk_lines_until(model, grid, directions, stop, |ev, pm| {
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
    Ok((!stop.load(std::sync::atomic::Ordering::Relaxed)).then_some(rows))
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
    fn of(mut v: Vec<f64>) -> Self {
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
