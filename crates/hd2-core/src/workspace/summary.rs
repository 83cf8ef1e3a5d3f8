//! The aggregates of a sweep, the sizes and thresholds it checks, and the timed workflow `run_sweep`.

use nalgebra::Vector3;

use super::{Grid, PoseMeasures};
use crate::device::{Classification, DeviceModel};
use crate::error::{Error, Result};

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

pub(super) fn class_counts<S: serde::Serializer>(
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

/// [`sweep`](super::sweep) then [`summarize`], timed: the workflow `hd2 workspace` and Python's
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
    let never = std::sync::atomic::AtomicBool::new(false);
    run_sweep_until(model, grid, directions, threshold, force, progress, &never)?.ok_or_else(|| {
        Error::InvalidArgument {
            reason: "the sweep was stopped".into(),
        }
    })
}

/// [`run_sweep`] that gives up (`Ok(None)`) when `stop` is set, checked before each grid line.
pub fn run_sweep_until(
    model: &DeviceModel,
    grid: &Grid,
    directions: &[Vector3<f64>],
    threshold: f64,
    force: bool,
    progress: &(dyn Fn(usize) + Sync),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Option<(Vec<PoseMeasures>, WorkspaceSummary)>> {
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
    let Some(poses) = super::sweep_until(model, grid, directions, progress, stop) else {
        return Ok(None);
    };
    let wall = start.elapsed().as_secs_f64();
    let mut summary = summarize(grid, directions.len(), &poses, threshold);
    summary.wall_time_s = wall;
    summary.poses_per_second = if wall > 0.0 {
        poses.len() as f64 / wall
    } else {
        0.0
    };
    Ok(Some((poses, summary)))
}

pub(super) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Summarises poses in the order [`sweep`](super::sweep) returns them.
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
