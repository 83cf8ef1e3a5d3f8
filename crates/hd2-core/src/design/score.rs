//! How a design is scored: a workspace sweep around its home handle point, and its row of the
//! designs table.

use nalgebra::Vector3;

use crate::device::{DeviceModel, Hd2Dimensions};
use crate::error::{Error, Result};
use crate::record::{Column, Record, check_len, col, flag};
use crate::workspace::{Collect, Directions, Grid, SweepPlan};

/// How a design is scored: a workspace sweep of the box `±half_extent` around its home handle
/// point at `resolution`, along its home handle axis.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ScoreOptions {
    /// Half extent of the box (m); default 0.16.
    pub half_extent: f64,
    /// Grid spacing (m); default 0.04.
    pub resolution: f64,
    /// Condition number below which a pose counts as well conditioned; default 20.
    pub threshold: f64,
}

impl Default for ScoreOptions {
    fn default() -> Self {
        Self {
            half_extent: 0.16,
            resolution: 0.04,
            threshold: 20.0,
        }
    }
}

impl ScoreOptions {
    /// Checks every option: positive finite extent and resolution, threshold above 1.
    pub fn validate(&self) -> Result<()> {
        if !(self.half_extent.is_finite()
            && self.half_extent > 0.0
            && self.resolution.is_finite()
            && self.resolution > 0.0)
        {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "half extent and resolution must be positive, got {} and {}",
                    crate::Num(self.half_extent),
                    crate::Num(self.resolution)
                ),
            });
        }
        let count = (2.0 * self.half_extent / self.resolution).floor() + 1.0;
        if count > crate::workspace::MAX_POINTS_PER_AXIS {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "resolution {:e} m gives {count:.3e} points along each axis of the ±{} m box: coarsen it",
                    self.resolution, self.half_extent
                ),
            });
        }
        crate::workspace::check_threshold(self.threshold)
    }
}

/// A design's score. Serialises flat: the six dimensions, then the fields below — one row of
/// `designs.csv`, one dict of Python's `hd2.design.explore`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DesignScore {
    /// The design.
    #[serde(flatten)]
    pub dimensions: Hd2Dimensions,
    /// `false` when the design cannot be built or its home pose not reached (volumes 0).
    pub feasible: bool,
    /// Why it is not feasible (empty when it is).
    pub error: String,
    /// Reachable volume of the box (m³).
    pub reachable_volume: f64,
    /// Volume with condition below the threshold (m³).
    pub well_conditioned_volume: f64,
    /// Smallest condition number met (NaN when infeasible or nothing reachable).
    pub min_condition: f64,
    /// Median condition number (NaN when infeasible or nothing reachable).
    pub median_condition: f64,
}

/// Scores one design (see [`ScoreOptions`]). A design that cannot be built or whose home pose
/// cannot be reached is a result (`feasible = false`, the reason in `error`), not an error.
#[must_use]
pub fn score(dimensions: Hd2Dimensions, options: &ScoreOptions) -> DesignScore {
    let fail = |e: Error| DesignScore {
        dimensions,
        feasible: false,
        error: e.to_string(),
        reachable_volume: 0.0,
        well_conditioned_volume: 0.0,
        min_condition: f64::NAN,
        median_condition: f64::NAN,
    };
    if let Err(e) = options.validate() {
        return fail(e);
    }
    let dev = match DeviceModel::hd2_with(&dimensions) {
        Ok(d) => d,
        Err(e) => return fail(e),
    };
    let home = match dev.home_handle() {
        Ok(Some(h)) => h,
        Ok(None) => {
            return fail(Error::InvalidModel {
                reason: "the design has no home configuration".into(),
            });
        }
        Err(e) => return fail(e),
    };
    let c = *home.translation();
    let half = Vector3::repeat(options.half_extent);
    let grid = match Grid::new(c - half, c + half, options.resolution) {
        Ok(g) => g,
        Err(e) => return fail(e),
    };
    let axis = crate::device::handle_axis(&home);
    let plan = match SweepPlan::new(
        &dev,
        grid,
        &Directions::Axes(vec![axis]),
        options.threshold,
        true,
    ) {
        Ok(p) => p,
        Err(e) => return fail(e),
    };
    let mut table = Collect::default();
    let s = match plan.run(&mut table) {
        Ok(Some(r)) => r.summary,
        Ok(None) => {
            return fail(Error::InvalidArgument {
                reason: "the design's sweep was stopped".into(),
            });
        }
        Err(e) => return fail(e),
    };
    DesignScore {
        dimensions,
        feasible: true,
        error: String::new(),
        reachable_volume: s.reachable_volume,
        well_conditioned_volume: s.well_conditioned_volume,
        min_condition: s.min_condition,
        median_condition: s.median_condition,
    }
}

/// The layout of the designs table (`hd2 design`'s `designs.csv`): the varied dimensions
/// and the score. The table does not hold `l1`, `l6` or the reason a design is infeasible:
/// [`Record::from_row`] gives them the preset's values and an empty reason.
impl Record for DesignScore {
    const NAME: &'static str = "design row";
    const COLUMNS: &'static [Column] = &[
        col("l2", "m", "l2"),
        col("l3", "m", "l3"),
        col("l7", "m", "l7"),
        col("spacing", "m", "spacing"),
        col("feasible", "", "feasible"),
        col("reachable_volume", "m³", "reachable_volume"),
        col("well_conditioned_volume", "m³", "well_conditioned_volume"),
        col("min_condition", "1", "min_condition"),
        col("median_condition", "1", "median_condition"),
    ];
    type Row = [f64; 9];

    fn row(&self) -> [f64; 9] {
        let d = &self.dimensions;
        [
            d.l2,
            d.l3,
            d.l7,
            d.spacing,
            f64::from(u8::from(self.feasible)),
            self.reachable_volume,
            self.well_conditioned_volume,
            self.min_condition,
            self.median_condition,
        ]
    }

    fn from_row(r: &[f64]) -> Result<Self> {
        check_len::<Self>(r)?;
        let dimensions = Hd2Dimensions {
            l2: r[0],
            l3: r[1],
            l7: r[2],
            spacing: r[3],
            ..Hd2Dimensions::default()
        };
        Ok(Self {
            dimensions,
            feasible: flag::<Self>(r, 4)?,
            error: String::new(),
            reachable_volume: r[5],
            well_conditioned_volume: r[6],
            min_condition: r[7],
            median_condition: r[8],
        })
    }
}
