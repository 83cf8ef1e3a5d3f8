//! Workspace sweeps: a grid of handle points × a set of handle-axis directions; at each pose the
//! inverse kinematics of every arm, the closure check, the device measures (dimensionless with
//! the length scale), the paper's three measures and the singularity class. Parallel over all
//! cores with rayon, one device data per worker.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::device::{Classification, DeviceModel};
use crate::error::{Error, Result};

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

/// Evaluates one pose: IK from the home configuration, then the analysis.
pub fn evaluate_pose(
    model: &DeviceModel,
    point: &Vector3<f64>,
    axis: &Vector3<f64>,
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
    let Ok(state) = model.inverse(point, axis, 0.0, None) else {
        return unreachable;
    };
    let Ok(a) = model.analyze(&state.q) else {
        return unreachable;
    };
    let sv = &a.singular_values;
    let last = |v: &[f64]| v.last().copied().unwrap_or(nan);
    PoseMeasures {
        reachable: state.closure_residual < 1e-9,
        closure_residual: state.closure_residual,
        sigma_min: last(&sv.device),
        sigma_max: sv.device.first().copied().unwrap_or(nan),
        condition: a.condition,
        manipulability: a.manipulability,
        paper_minima: [
            last(&sv.active),
            last(&sv.passive),
            last(&sv.passive_rate_map),
        ],
        class: Some(a.classification),
        ..unreachable
    }
}

/// Sweeps every grid point × direction in parallel; `progress` is called with the number of
/// poses done so far (from worker threads). Poses are returned in grid order, directions
/// innermost.
pub fn sweep(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    progress: &(dyn Fn(usize) + Sync),
) -> Vec<PoseMeasures> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    (0..grid.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let p = grid.point(i);
            let out: Vec<PoseMeasures> = directions
                .iter()
                .map(|d| evaluate_pose(model, &p, d))
                .collect();
            let n = done.fetch_add(out.len(), std::sync::atomic::Ordering::Relaxed) + out.len();
            progress(n);
            out
        })
        .collect()
}

/// Orientation workspace at one point: every direction evaluated (in parallel), in order.
pub fn orientation_sweep(
    model: &DeviceModel,
    point: &Vector3<f64>,
    directions: &[Vector3<f64>],
) -> Vec<PoseMeasures> {
    directions
        .par_iter()
        .map(|d| evaluate_pose(model, point, d))
        .collect()
}

/// Aggregates of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkspaceSummary {
    /// Poses evaluated.
    pub poses: usize,
    /// Reachable poses.
    pub reachable_poses: usize,
    /// Volume of the points reachable with at least one direction (m³).
    pub reachable_volume: f64,
    /// Volume of the points reachable with every direction (dexterous, m³).
    pub dexterous_volume: f64,
    /// Volume of the points with a direction of condition number below `threshold` (m³).
    pub well_conditioned_volume: f64,
    /// The condition threshold used.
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
    pub class_counts: [usize; 4],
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

/// Tolerance analysis over the workspace: at every grid point × direction, IK, the handle
/// sensitivities ([`DeviceModel::sensitivity`]) and the first-order worst-case bounds for
/// parameter tolerances `±tolerances[j]` (one per [`DeviceModel::parameter_names`] entry).
/// Parallel over the poses; order as [`sweep`].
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
    if tolerances.iter().any(|t| !t.is_finite() || *t < 0.0) {
        return Err(Error::NotFinite {
            what: "tolerances (finite, non-negative)",
        });
    }
    let total = grid.len() * directions.len();
    Ok((0..total)
        .into_par_iter()
        .map(|i| {
            let (point, axis) = (
                grid.point(i / directions.len()),
                directions[i % directions.len()],
            );
            let unreachable = ToleranceAt {
                point,
                axis,
                reachable: false,
                position: f64::NAN,
                orientation: f64::NAN,
            };
            let Ok(state) = model.inverse(&point, &axis, 0.0, None) else {
                return unreachable;
            };
            if state.closure_residual >= 1e-9 {
                return unreachable;
            }
            match model
                .sensitivity(&state.q)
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
        })
        .collect())
}
