//! The dynamics measures over a grid (issue 26 item 4): the handle's apparent mass and the
//! force capability at every reachable point, walked as the workspace sweep walks it.

use nalgebra::Vector3;

use super::tolerance::Spread;
use super::{Grid, walk_lines_until};
use crate::device::{DeviceData, DeviceModel, apparent_inertia, force_capability};
use crate::error::{Error, Result};
use crate::record::{Column, Record, check_len, col, flag};

/// The dynamics measures at one pose (see [`DynamicsPlan`]); NaN where not reached, not
/// asked for, or not defined there (a singular mass matrix or Jacobian).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicsAt {
    /// Handle point (m).
    pub point: Vector3<f64>,
    /// Handle axis.
    pub axis: Vector3<f64>,
    /// The pose was reached.
    pub reachable: bool,
    /// The smallest and largest translational apparent mass at the handle (kg;
    /// [`ApparentInertia`](crate::device::ApparentInertia)).
    pub mass_min: f64,
    /// See `mass_min`.
    pub mass_max: f64,
    /// The largest force the motors' torque limits render in every direction (N;
    /// [`ForceCapability::isotropic`](crate::device::ForceCapability::isotropic)).
    pub isotropic_force: f64,
    /// The force polytope's farthest vertex (N).
    pub max_force: f64,
}

/// The layout of the dynamics table (`hd2 workspace --measures`, Python's
/// `dev.dynamics_workspace(...).table`).
impl Record for DynamicsAt {
    const NAME: &'static str = "dynamics row";
    const COLUMNS: &'static [Column] = &[
        col("x", "m", "point"),
        col("y", "m", "point"),
        col("z", "m", "point"),
        col("ax", "1", "axis"),
        col("ay", "1", "axis"),
        col("az", "1", "axis"),
        col("reachable", "", "reachable"),
        col("apparent_mass_min", "kg", "mass_min"),
        col("apparent_mass_max", "kg", "mass_max"),
        col("isotropic_force", "N", "isotropic_force"),
        col("max_force", "N", "max_force"),
    ];
    type Row = [f64; 11];

    fn row(&self) -> [f64; 11] {
        [
            self.point.x,
            self.point.y,
            self.point.z,
            self.axis.x,
            self.axis.y,
            self.axis.z,
            f64::from(u8::from(self.reachable)),
            self.mass_min,
            self.mass_max,
            self.isotropic_force,
            self.max_force,
        ]
    }

    fn from_row(r: &[f64]) -> Result<Self> {
        check_len::<Self>(r)?;
        Ok(Self {
            point: Vector3::new(r[0], r[1], r[2]),
            axis: Vector3::new(r[3], r[4], r[5]),
            reachable: flag::<Self>(r, 6)?,
            mass_min: r[7],
            mass_max: r[8],
            isotropic_force: r[9],
            max_force: r[10],
        })
    }
}

/// Which dynamics measures a [`DynamicsPlan`] computes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DynamicsMeasures {
    /// The apparent mass (needs the arms' bodies).
    pub apparent_mass: bool,
    /// The force capability (needs a torque limit per motor).
    pub force: bool,
}

/// The dynamics measures over a workspace, as a plan: at every grid point along one handle
/// axis, the configuration [`SweepPlan::run`](super::SweepPlan::run) finds there (the same
/// traversal and IK), then [`apparent_inertia`] and [`force_capability`]. Checked and sized
/// before it runs, like [`SweepPlan`](super::SweepPlan).
#[derive(Clone, Debug)]
pub struct DynamicsPlan<'m> {
    model: &'m DeviceModel,
    grid: Grid,
    axis: Vector3<f64>,
    measures: DynamicsMeasures,
    limits: Option<Vec<f64>>,
}

/// What a [`DynamicsPlan`] gives: the measures at every grid point and their aggregates.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicsReport {
    /// One per grid point in sweep order (the rows of the dynamics table).
    pub rows: Vec<DynamicsAt>,
    /// Their aggregates, timed.
    pub summary: DynamicsSummary,
}

impl<'m> DynamicsPlan<'m> {
    /// Checks a dynamics sweep of `model` over `grid` along the handle `axis`: at least one
    /// measure; for the apparent mass, bodies on the arms; for the force, `limits` (one finite,
    /// positive torque per motor) or every motor's effort limit from the device file; at most
    /// [`MAX_TOLERANCE_POSES`](super::MAX_TOLERANCE_POSES) points.
    ///
    /// # Errors
    /// [`Error::PlanArgument`] naming `measures`, `limits`, `axes` or `size`.
    pub fn new(
        model: &'m DeviceModel,
        grid: Grid,
        axis: &Vector3<f64>,
        measures: DynamicsMeasures,
        limits: Option<&[f64]>,
    ) -> Result<Self> {
        let arg = |argument, reason: String| Error::PlanArgument { argument, reason };
        if !(measures.apparent_mass || measures.force) {
            return Err(arg("measures", "ask for at least one measure".into()));
        }
        if measures.apparent_mass && !model.arms().iter().any(|a| a.arm.has_inertia()) {
            return Err(arg(
                "measures",
                format!(
                    "the apparent mass needs the arms' bodies, and device '{}' gives none (add [[arms.links]] masses or URDF <inertial>s)",
                    model.name()
                ),
            ));
        }
        let na = model.active_joints().len();
        if let Some(l) = limits {
            if l.len() != na {
                return Err(arg(
                    "limits",
                    format!(
                        "expected one torque limit per motor ({na}), got {}",
                        l.len()
                    ),
                ));
            }
            if let Some(j) = l.iter().position(|t| !(t.is_finite() && *t > 0.0)) {
                return Err(arg(
                    "limits",
                    format!(
                        "torque limit {j} ({}) must be finite and positive, got {}",
                        model.active_names()[j],
                        crate::Num(l[j])
                    ),
                ));
            }
        } else if measures.force {
            for (g, &(k, c)) in model.active_joints().iter().enumerate() {
                let arm = &model.arms()[k].arm;
                let name = &arm.coordinate_joint(c).name;
                let i = arm.joints().iter().position(|j| &j.name == name);
                if i.and_then(|i| arm.actuator_limits(i).effort).is_none() {
                    return Err(arg(
                        "limits",
                        format!(
                            "the force capability needs a torque limit per motor: motor '{}' has no effort limit in the device file; give the limits",
                            model.active_names()[g]
                        ),
                    ));
                }
            }
        }
        if !(axis.iter().all(|x| x.is_finite()) && axis.norm() > 1e-12) {
            return Err(arg(
                "axes",
                "the handle axis must be a finite, nonzero direction".into(),
            ));
        }
        if grid.len() > super::MAX_TOLERANCE_POSES {
            return Err(arg(
                "size",
                format!(
                    "the dynamics sweep has {} points, more than the limit of {}",
                    super::plan::count_text(grid.count()),
                    super::MAX_TOLERANCE_POSES
                ),
            ));
        }
        Ok(Self {
            model,
            grid,
            axis: axis.normalize(),
            measures,
            limits: limits.map(<[f64]>::to_vec),
        })
    }

    /// Points the plan evaluates.
    #[must_use]
    pub fn poses(&self) -> usize {
        self.grid.len()
    }

    /// The grid.
    #[must_use]
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The memory the run holds and the bytes its tables take.
    #[must_use]
    pub fn estimate(&self) -> crate::budget::Estimate {
        let count = self.poses() as u128;
        let cols = <DynamicsAt as Record>::COLUMNS.len() as u128;
        crate::budget::Estimate {
            memory: crate::budget::Need {
                what: "the dynamics sweep's points",
                count,
                each: std::mem::size_of::<DynamicsAt>() as u128 + 8 * cols,
            },
            files: crate::budget::Need {
                what: "the dynamics sweep's tables",
                count,
                each: 8 * cols + 25 * cols,
            },
        }
    }

    /// Runs the plan; `None` when `stop` was set (checked before each grid line).
    #[must_use]
    pub fn run(&self, stop: &std::sync::atomic::AtomicBool) -> Option<DynamicsReport> {
        let start = std::time::Instant::now();
        let model = self.model;
        let (measures, limits) = (self.measures, self.limits.as_deref());
        let rows = walk_lines_until(model, &self.grid, &[self.axis], stop, |ev, pm| {
            let mut at = DynamicsAt {
                point: pm.point,
                axis: pm.axis,
                reachable: pm.reachable,
                mass_min: f64::NAN,
                mass_max: f64::NAN,
                isotropic_force: f64::NAN,
                max_force: f64::NAN,
            };
            if !pm.reachable {
                return at;
            }
            let mut data = DeviceData::new(model);
            let q = ev.solution();
            if measures.apparent_mass
                && let Ok(ai) = apparent_inertia(model, &mut data, q)
            {
                at.mass_min = ai.mass_min;
                at.mass_max = ai.mass_max;
            }
            if measures.force
                && let Ok(fc) = force_capability(model, &mut data, q, limits)
            {
                at.isotropic_force = fc.isotropic;
                at.max_force = fc.max;
            }
            at
        });
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return None;
        }
        let mut summary = DynamicsSummary::new(model, &self.grid, &self.axis, &rows);
        summary.wall_time_s = start.elapsed().as_secs_f64();
        Some(DynamicsReport { rows, summary })
    }
}

/// The aggregates of a dynamics sweep (`hd2 workspace --measures`'s `dynamics.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DynamicsSummary {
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
    /// The smallest and the largest apparent mass (kg) over the points where they are defined.
    pub apparent_mass_min_kg: Spread,
    /// See `apparent_mass_min_kg`.
    pub apparent_mass_max_kg: Spread,
    /// The isotropic force (N) over the points where it is defined.
    pub isotropic_force_n: Spread,
    /// The farthest vertex of the force polytope (N).
    pub max_force_n: Spread,
    /// Where the isotropic force is smallest (the weakest reachable point).
    pub weakest_point: Option<[f64; 3]>,
    /// Wall-clock time of the sweep (s; 0 when not timed).
    pub wall_time_s: f64,
}

impl DynamicsSummary {
    /// Aggregates the rows of a dynamics sweep of `grid` along `axis`.
    #[must_use]
    pub fn new(model: &DeviceModel, grid: &Grid, axis: &Vector3<f64>, rows: &[DynamicsAt]) -> Self {
        let spread = |f: fn(&DynamicsAt) -> f64| {
            Spread::of(rows.iter().map(f).filter(|x| x.is_finite()).collect())
        };
        let weakest = rows
            .iter()
            .filter(|r| r.isotropic_force.is_finite())
            .min_by(|a, b| a.isotropic_force.total_cmp(&b.isotropic_force))
            .map(|r| [r.point.x, r.point.y, r.point.z]);
        Self {
            device: model.name().to_string(),
            points: rows.len(),
            reachable: rows.iter().filter(|r| r.reachable).count(),
            grid: grid.dims(),
            resolution: grid.resolution,
            axis: *axis,
            apparent_mass_min_kg: spread(|r| r.mass_min),
            apparent_mass_max_kg: spread(|r| r.mass_max),
            isotropic_force_n: spread(|r| r.isotropic_force),
            max_force_n: spread(|r| r.max_force),
            weakest_point: weakest,
            wall_time_s: 0.0,
        }
    }
}
