//! The workspace sweep as a plan: every check made and every size known before any work or any
//! file, then one run that streams the poses to an observer and returns the complete report.
//!
//! `hd2 workspace`, Python's `Device.workspace` and its Dask slabs all go through
//! [`SweepPlan`]: parse → [`SweepPlan::new`] → check [`SweepPlan::estimate`] against the budget →
//! open the output → [`SweepPlan::run`] with their [`SweepObserver`] → print.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector3;

use super::summary::{SummaryAccumulator, set_timing, slab_lines};
use super::{Grid, MAX_POSES, PoseMeasures, WorkspaceSummary, class_code, select_ranks};
pub use crate::budget::{Estimate, Need};
use crate::device::DeviceModel;
use crate::error::{Error, Result};

/// Poses a sweep holds at a time (a slab of grid lines), handed to the observer before the
/// next slab is swept.
pub const SLAB_POSES: usize = 65_536;

/// The most cells a side of a heat-map slice ([`SweepMaps`]): a finer grid is drawn in blocks
/// of `⌈points / MAP_CELLS⌉²` points, each the block's best condition.
pub const MAP_CELLS: usize = 100;

/// The most points of the point cloud ([`SweepMaps::cloud`]): a larger sweep puts every
/// `⌈poses / CLOUD_POINTS⌉`-th reachable pose in it (the table keeps every pose).
pub const CLOUD_POINTS: usize = 250_000;

/// The handle axes of a sweep at every grid point.
#[derive(Clone, Debug, PartialEq)]
pub enum Directions {
    /// `count` axes spread over the cone of half-angle `tilt` (rad) around `axis`
    /// ([`cone_directions`](super::cone_directions); `tilt = 0` or `count = 1`: the axis alone).
    Cone {
        /// The cone's axis (any length but zero).
        axis: Vector3<f64>,
        /// Half-angle (rad, in `[0, π]`).
        tilt: f64,
        /// Axes in the cone (≥ 1).
        count: usize,
    },
    /// These axes (each any length but zero; normalised), in this order.
    Axes(Vec<Vector3<f64>>),
}

impl Directions {
    /// How many axes these are, without making them.
    #[must_use]
    pub fn count(&self) -> usize {
        match self {
            Self::Cone { tilt, count, .. } if *tilt == 0.0 => (*count).min(1),
            Self::Cone { count, .. } => *count,
            Self::Axes(a) => a.len(),
        }
    }

    pub(super) fn make(&self) -> Result<Vec<Vector3<f64>>> {
        match self {
            Self::Cone { axis, tilt, count } => super::cone_directions(axis, *tilt, *count),
            Self::Axes(a) => a
                .iter()
                .enumerate()
                .map(|(k, d)| {
                    crate::lie::unit_direction(d).ok_or_else(|| Error::InvalidArgument {
                        reason: format!(
                            "axis {k} ({}, {}, {}) has zero length or is not finite and defines no direction",
                            d.x, d.y, d.z
                        ),
                    })
                })
                .collect(),
        }
    }
}

/// What the caller keeps of the poses while a plan runs, for [`SweepPlan::estimate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keeping {
    /// Nothing but the slab in hand: the observer writes each slab out (to `hd2 workspace`'s
    /// CSV, NPY and point cloud) and can replay it ([`SweepObserver::replays`]).
    Streamed,
    /// Every pose, as its measures and a table row (Python's in-memory table).
    Table,
}

/// An error's message without the "invalid argument: " of its kind (it becomes a plan
/// argument's reason).
/// A count for a message: the whole number below 1e15, else three significant digits
/// (`3.200e22`), never a saturated `18446744073709551615`.
pub(crate) fn count_text(n: f64) -> String {
    if n < 1e15 {
        format!("{n:.0}")
    } else {
        format!("{n:.3e}")
    }
}

pub(crate) fn plain(e: Error) -> String {
    match e {
        Error::InvalidArgument { reason } | Error::InvalidModel { reason } => reason,
        e => e.to_string(),
    }
}

/// What a [`SweepPlan`] hands its results to while it runs. `Sync`: [`progress`] and
/// [`stopped`] are called from the sweep's worker threads; [`poses`] and [`replay`] from the
/// thread that called [`SweepPlan::run`].
///
/// [`progress`]: SweepObserver::progress
/// [`stopped`]: SweepObserver::stopped
/// [`poses`]: SweepObserver::poses
/// [`replay`]: SweepObserver::replay
pub trait SweepObserver: Sync {
    /// The observer's error (a core [`Error`] converts into it).
    type Error: From<Error>;

    /// `done` poses of the plan are evaluated (from worker threads, increasing).
    fn progress(&self, _done: usize) {}

    /// The run should stop (checked before each grid line): the run then returns `Ok(None)`.
    fn stopped(&self) -> bool {
        false
    }

    /// The next slab of poses, in sweep order (grid order, directions innermost); concatenated
    /// the slabs are the plan's whole table. An error ends the run with it.
    ///
    /// # Errors
    /// The observer's own (a full disk, …).
    fn poses(&mut self, poses: &[PoseMeasures]) -> std::result::Result<(), Self::Error>;

    /// The observer can hand every pose it was given back ([`replay`](Self::replay)), so the
    /// plan finds the exact medians from it in constant memory instead of keeping 16 bytes a
    /// reachable pose.
    fn replays(&self) -> bool {
        false
    }

    /// Hands every pose given to [`poses`](Self::poses) to `visit`, in the same order each
    /// call (called four times when [`replays`](Self::replays)). The default hands none.
    ///
    /// # Errors
    /// The observer's own (a table that cannot be re-read).
    fn replay(
        &mut self,
        _visit: &mut dyn FnMut(&PoseMeasures),
    ) -> std::result::Result<(), Self::Error> {
        Ok(())
    }
}

/// The observer that keeps every pose: `plan.run(&mut Collect::default())` then `.poses` is
/// the whole table (Python's in-memory sweep; the tests); [`Collect::until`] stops when a flag
/// is set (a Ctrl-C handler's).
#[derive(Debug, Default)]
pub struct Collect<'s> {
    /// The poses, in sweep order.
    pub poses: Vec<PoseMeasures>,
    /// When set, the run stops (checked before each grid line).
    pub stop: Option<&'s AtomicBool>,
}

impl<'s> Collect<'s> {
    /// Keeps every pose, and stops the run once `stop` is set.
    #[must_use]
    pub fn until(stop: &'s AtomicBool) -> Self {
        Self {
            poses: Vec::new(),
            stop: Some(stop),
        }
    }
}

impl SweepObserver for Collect<'_> {
    type Error = Error;

    fn stopped(&self) -> bool {
        self.stop.is_some_and(|s| s.load(Ordering::Relaxed))
    }

    fn poses(&mut self, poses: &[PoseMeasures]) -> Result<()> {
        self.poses
            .try_reserve(poses.len())
            .map_err(|_| Error::InvalidArgument {
                reason: format!(
                    "cannot allocate the table of {} poses",
                    self.poses.len() + poses.len()
                ),
            })?;
        self.poses.extend_from_slice(poses);
        Ok(())
    }

    fn replays(&self) -> bool {
        true
    }

    fn replay(&mut self, visit: &mut dyn FnMut(&PoseMeasures)) -> Result<()> {
        self.poses.iter().for_each(visit);
        Ok(())
    }
}

/// One x-y heat-map slice of [`SweepMaps`]: the best (smallest) condition number over the
/// handle axes at each cell (a block of grid points when the grid is finer than
/// [`MAP_CELLS`]); NaN where no axis is reachable.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditionSlice {
    /// The slice's height (m).
    pub z: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Centre of the first cell (m).
    pub x0: f64,
    /// See `x0`.
    pub y0: f64,
    /// Cell size (m).
    pub step: f64,
    /// `nx · ny` values, x fastest.
    pub values: Vec<f64>,
}

/// One point of the point cloud: the handle point (m), the condition, σ_min and the class code
/// ([`class_code`]).
pub type CloudPoint = [f64; 6];

/// The figures' data of a sweep ([`SweepPlan::with_maps`]): condition slices at up to four
/// heights and a point cloud of the reachable poses, bounded in size whatever the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepMaps {
    /// Slices at the grid heights [`Grid::slice_heights`], bottom to top.
    pub slices: Vec<ConditionSlice>,
    /// Every `cloud_stride`-th pose's point, when reachable.
    pub cloud: Vec<CloudPoint>,
    /// See `cloud`.
    pub cloud_stride: usize,
}

/// A sweep's complete result: the summary (medians included, timed) and, with
/// [`SweepPlan::with_maps`], the figures' data.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkspaceReport {
    /// `summary.json`.
    pub summary: WorkspaceSummary,
    /// The heat maps and point cloud, when asked for.
    pub maps: Option<SweepMaps>,
}

/// A workspace sweep — a grid × handle axes × a condition threshold — checked and sized, not
/// yet run.
#[derive(Clone, Debug)]
pub struct SweepPlan<'m> {
    model: &'m DeviceModel,
    grid: Grid,
    directions: Vec<Vector3<f64>>,
    threshold: f64,
    lines: Range<usize>,
    maps: bool,
    slab_poses: usize,
}

impl<'m> SweepPlan<'m> {
    /// Checks a sweep of `model` over `grid` × `directions`, counting as well conditioned the
    /// poses of condition below `threshold`: the threshold a finite number above 1, at least
    /// one axis, each axis a direction, and at most [`MAX_POSES`] poses unless `force` — the
    /// size counted before the axes are made (a huge count is refused, not allocated).
    ///
    /// # Errors
    /// [`Error::PlanArgument`] naming the bad argument (`threshold`, `axes`, `size`).
    pub fn new(
        model: &'m DeviceModel,
        grid: Grid,
        directions: &Directions,
        threshold: f64,
        force: bool,
    ) -> Result<Self> {
        let arg = |argument, reason| Error::PlanArgument { argument, reason };
        if !(threshold.is_finite() && threshold > 1.0) {
            return Err(arg(
                "threshold",
                format!(
                    "threshold must be a condition number above 1, got {}",
                    crate::Num(threshold)
                ),
            ));
        }
        let n = directions.count();
        if n == 0 {
            return Err(arg("axes", "a sweep needs at least one handle axis".into()));
        }
        let poses = grid.len().saturating_mul(n);
        if poses > MAX_POSES && !force {
            return Err(arg(
                "size",
                format!(
                    "the sweep has {} poses ({} points × {n} axes), more than the limit of {MAX_POSES}",
                    count_text(grid.count() * n as f64),
                    count_text(grid.count())
                ),
            ));
        }
        let directions = directions.make().map_err(|e| arg("axes", plain(e)))?;
        let [_, ny, nz] = grid.dims();
        Ok(Self {
            model,
            grid,
            directions,
            threshold,
            lines: 0..ny * nz,
            maps: false,
            slab_poses: SLAB_POSES,
        })
    }

    /// The plan that also collects [`SweepMaps`] (`hd2 workspace`'s heat maps and cloud).
    #[must_use]
    pub fn with_maps(mut self) -> Self {
        self.maps = true;
        self
    }

    /// The plan that hands its poses to the observer in slabs of about `poses` poses (whole
    /// grid lines, at least one; default [`SLAB_POSES`]): smaller slabs hold less memory and
    /// let the observer write sooner, larger ones synchronise the workers less often. The
    /// table and the report do not depend on it.
    #[must_use]
    pub fn with_slab_poses(mut self, poses: usize) -> Self {
        self.slab_poses = poses.max(1);
        self
    }

    /// The part of the plan on grid lines `lines` (a line: the points along x at one `(y, z)`;
    /// line `iy + ny·iz`, of [`line_count`](Self::line_count)): exactly those rows of the
    /// whole plan's table, since every line starts from home. Slabs of lines (one per worker
    /// process or machine) concatenated in order give the single-process table, and
    /// [`summarize`](Self::summarize) of the whole plan gives its summary.
    ///
    /// # Errors
    /// A range past the grid's lines.
    pub fn lines(&self, lines: Range<usize>) -> Result<Self> {
        let all = self.line_count();
        if lines.start > lines.end || lines.end > all {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "grid lines {}..{}: the grid has {all} lines (ny · nz)",
                    lines.start, lines.end
                ),
            });
        }
        Ok(Self {
            lines,
            ..self.clone()
        })
    }

    /// The grid's lines (`ny · nz`).
    #[must_use]
    pub fn line_count(&self) -> usize {
        let [_, ny, nz] = self.grid.dims();
        ny * nz
    }

    /// Poses the plan evaluates (its lines × `nx` × axes).
    #[must_use]
    pub fn poses(&self) -> usize {
        self.lines.len() * self.grid.dims()[0] * self.directions.len()
    }

    /// The grid.
    #[must_use]
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The handle axes (unit), in sweep order.
    #[must_use]
    pub fn directions(&self) -> &[Vector3<f64>] {
        &self.directions
    }

    /// The condition threshold.
    #[must_use]
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Grid points a heat-map cell spans a side, and the cells along x and y.
    fn map_cells(&self) -> (usize, usize, usize) {
        let [nx, ny, _] = self.grid.dims();
        let f = nx.max(ny).div_ceil(MAP_CELLS).max(1);
        (f, nx.div_ceil(f), ny.div_ceil(f))
    }

    fn cloud_stride(&self) -> usize {
        self.poses().div_ceil(CLOUD_POINTS).max(1)
    }

    /// The memory the run holds and the bytes `hd2 workspace` writes, per pose, when the
    /// caller keeps `keeping` of the poses: a slab of poses in hand, the medians' values unless
    /// the observer replays, the maps when asked for, and with [`Keeping::Table`] every pose's
    /// measures and row. Written (with [`Keeping::Streamed`]): the NPY row (8 B a column), the
    /// CSV row (measured 255 B) and the cloud's 48 B.
    #[must_use]
    pub fn estimate(&self, keeping: Keeping) -> Estimate {
        let poses = self.poses() as u128;
        let pm = std::mem::size_of::<PoseMeasures>() as u128;
        let row = 8 * <PoseMeasures as crate::record::Record>::COLUMNS.len() as u128;
        let slab = self.slab_poses.min(self.poses()) as u128 * pm;
        let mut fixed = slab;
        if self.maps {
            let (_, cx, cy) = self.map_cells();
            fixed += 8 * (self.grid.slice_heights().len() * cx * cy) as u128;
            fixed += 48 * self.poses().div_ceil(self.cloud_stride()) as u128;
        }
        let (each, written) = match keeping {
            Keeping::Streamed => (0, row + 260 + if self.maps { 48 } else { 0 }),
            // The kept table, and the medians' values (Collect replays, so none).
            Keeping::Table => (pm + row, 0),
        };
        Estimate {
            memory: Need {
                what: "the sweep's poses",
                count: poses,
                each: each + fixed.div_ceil(poses.max(1)),
            },
            files: Need {
                what: "the sweep's tables",
                count: poses,
                each: written,
            },
        }
    }

    /// Runs the plan: the slabs of poses ([`with_slab_poses`](Self::with_slab_poses)) go to `observer` in sweep order as they
    /// are done; the report is complete — volumes, counts, minima, the exact medians (rank
    /// `⌊reachable / 2⌋` in `f64::total_cmp` order, found by radix selection over the
    /// observer's replay when it [`replays`](SweepObserver::replays), else from the values the
    /// run kept), the wall time, and the maps when asked for. `Ok(None)` when the observer
    /// [`stopped`](SweepObserver::stopped) it; an observer error ends it with that error.
    ///
    /// Along a line each pose's IK is seeded by the previous points' solutions for the same
    /// axis, extrapolated linearly (continuation: the assembly mode is followed from point to
    /// point), then by home and zeros; the first point of every line starts from home, so the
    /// result does not depend on how the lines are shared among threads or slabs.
    ///
    /// # Errors
    /// The observer's.
    pub fn run<O: SweepObserver>(
        &self,
        observer: &mut O,
    ) -> std::result::Result<Option<WorkspaceReport>, O::Error> {
        let start = std::time::Instant::now();
        let nd = self.directions.len();
        let replays = observer.replays();
        let mut acc = if replays {
            SummaryAccumulator::without_medians(&self.grid, nd, self.threshold)
        } else {
            SummaryAccumulator::new(&self.grid, nd, self.threshold)
        };
        let mut maps = self.maps.then(|| self.empty_maps());
        let step = slab_lines(&self.grid, nd, self.slab_poses);
        let mut first = self.lines.start;
        while first < self.lines.end {
            let slab = first..(first + step).min(self.lines.end);
            let offset = acc.poses();
            let shared: &O = observer;
            let poses = super::sweeps::walk_line_range(
                self.model,
                &self.grid,
                &self.directions,
                slab.clone(),
                &|n| shared.progress(offset + n),
                &|| shared.stopped(),
                |_, pm| pm,
            );
            if observer.stopped() {
                return Ok(None);
            }
            if let Some(m) = maps.as_mut() {
                self.add_to_maps(m, offset, &poses);
            }
            acc.push(&poses);
            observer.poses(&poses)?;
            first = slab.end;
        }
        let wall = start.elapsed().as_secs_f64();
        let mut summary = acc.finish();
        if replays {
            let k = summary.reachable_poses / 2;
            let [s, c] = select_ranks([k, k], &mut |visit| {
                observer.replay(&mut |p| {
                    if p.reachable {
                        visit(0, p.sigma_min);
                        visit(1, p.condition);
                    }
                })
            })?;
            summary.median_sigma_min = s.unwrap_or(f64::NAN);
            summary.median_condition = c.unwrap_or(f64::NAN);
        }
        set_timing(&mut summary, wall);
        Ok(Some(WorkspaceReport { summary, maps }))
    }

    /// The summary [`run`](Self::run) reports, of a whole table in sweep order computed
    /// elsewhere (the slabs of [`lines`](Self::lines) concatenated), with the given wall time
    /// (s).
    ///
    /// # Errors
    /// A table of another length than the plan's poses, or a wall time that is negative or
    /// not finite.
    pub fn summarize(&self, poses: &[PoseMeasures], wall_time_s: f64) -> Result<WorkspaceSummary> {
        if poses.len() != self.poses() {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "table: {} rows, the sweep has {} poses",
                    poses.len(),
                    self.poses()
                ),
            });
        }
        if !(wall_time_s.is_finite() && wall_time_s >= 0.0) {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "wall time must be a finite number of seconds ≥ 0, got {}",
                    crate::Num(wall_time_s)
                ),
            });
        }
        let mut acc = SummaryAccumulator::new(&self.grid, self.directions.len(), self.threshold);
        acc.push(poses);
        let mut s = acc.finish();
        set_timing(&mut s, wall_time_s);
        Ok(s)
    }

    fn empty_maps(&self) -> SweepMaps {
        let (f, cx, cy) = self.map_cells();
        let g = &self.grid;
        SweepMaps {
            slices: self
                .grid
                .slice_heights()
                .iter()
                .map(|&iz| ConditionSlice {
                    z: g.min.z + iz as f64 * g.resolution,
                    nx: cx,
                    ny: cy,
                    // Centre of the first cell: the middle of its block of points.
                    x0: g.min.x + (f - 1) as f64 * g.resolution / 2.0,
                    y0: g.min.y + (f - 1) as f64 * g.resolution / 2.0,
                    step: f as f64 * g.resolution,
                    values: vec![f64::NAN; cx * cy],
                })
                .collect(),
            cloud: Vec::new(),
            cloud_stride: self.cloud_stride(),
        }
    }

    /// Adds the slab of poses starting at plan pose `offset` to the maps.
    fn add_to_maps(&self, maps: &mut SweepMaps, offset: usize, poses: &[PoseMeasures]) {
        let [nx, ny, _] = self.grid.dims();
        let layer = nx * ny;
        let nd = self.directions.len();
        let heights = self.grid.slice_heights();
        let (f, cx, _) = self.map_cells();
        // Grid point index of the plan's first pose.
        let base = self.lines.start * nx;
        for (k, p) in poses.iter().enumerate() {
            let index = offset + k;
            if !p.reachable {
                continue;
            }
            if index.is_multiple_of(maps.cloud_stride) {
                maps.cloud.push([
                    p.point.x,
                    p.point.y,
                    p.point.z,
                    p.condition,
                    p.sigma_min,
                    class_code(p.class),
                ]);
            }
            let point = base + index / nd;
            if let Some(s) = heights.iter().position(|&iz| iz == point / layer) {
                let (ix, iy) = ((point % layer) % nx / f, (point % layer) / nx / f);
                let b = &mut maps.slices[s].values[iy * cx + ix];
                *b = b.min(p.condition);
            }
        }
    }
}
