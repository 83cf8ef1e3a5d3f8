//! Design exploration of the HD² family: typed design parameters, the grid and the random
//! samples of a design space (one seeded generator, so the CLI and Python draw the same designs
//! from the same seed), the workspace score of a design, and the Pareto front. `hd2 design` and
//! Python's `hd2.design` are thin frontends over this module (Python adds only the Dask mapping).

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;

use crate::device::{DeviceModel, Hd2Dimensions};
use crate::error::{Error, Result};
use crate::record::{Column, Record, check_len, col, flag};
use crate::workspace::{Collect, Directions, Grid, SweepPlan};

/// A named dimension of the HD² family ([`Hd2Dimensions`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DesignParameter {
    /// `L1`: shoulder height (m, a signed offset).
    L1,
    /// `L2`: upper arm (m).
    L2,
    /// `L3`: forearm (m).
    L3,
    /// `L6`: handle-axis offset from the U-joint centre (m, a signed offset).
    L6,
    /// `L7`: half handle length (m).
    L7,
    /// Distance between the two bases (m).
    Spacing,
}

crate::names::named_enum!(DesignParameter, "design parameter", {
    L1 => "l1",
    L2 => "l2",
    L3 => "l3",
    L6 => "l6",
    L7 => "l7",
    Spacing => "spacing",
});

impl DesignParameter {
    /// The parameter's value in `d`.
    #[must_use]
    pub fn get(self, d: &Hd2Dimensions) -> f64 {
        match self {
            Self::L1 => d.l1,
            Self::L2 => d.l2,
            Self::L3 => d.l3,
            Self::L6 => d.l6,
            Self::L7 => d.l7,
            Self::Spacing => d.spacing,
        }
    }

    /// Sets the parameter's value in `d`.
    pub fn set(self, d: &mut Hd2Dimensions, value: f64) {
        *match self {
            Self::L1 => &mut d.l1,
            Self::L2 => &mut d.l2,
            Self::L3 => &mut d.l3,
            Self::L6 => &mut d.l6,
            Self::L7 => &mut d.l7,
            Self::Spacing => &mut d.spacing,
        } = value;
    }

    /// `true` for the signed offsets `l1`, `l6` (any finite value, 0 included); the lengths
    /// `l2`, `l3`, `l7` and the spacing must be positive.
    #[must_use]
    pub fn is_offset(self) -> bool {
        matches!(self, Self::L1 | Self::L6)
    }

    /// Checks one value: finite, and positive unless the parameter is an offset.
    pub fn check(self, value: f64) -> Result<f64> {
        let ok = value.is_finite() && (value > 0.0 || self.is_offset());
        if ok {
            Ok(value)
        } else {
            Err(Error::InvalidArgument {
                reason: format!("{self}: {value} is not a valid length"),
            })
        }
    }
}

/// How one parameter varies over a design space.
#[derive(Clone, Debug, PartialEq)]
pub enum ParameterSpec {
    /// These values (the grid takes every one; a sample draws one uniformly).
    Values(Vec<f64>),
    /// A uniform range `[lo, hi)` (random samples only).
    Range {
        /// Lower end (inclusive).
        lo: f64,
        /// Upper end (exclusive).
        hi: f64,
    },
}

/// A design space: the base dimensions and the varied parameters, in the order given (the grid's
/// first parameter varies slowest; a sample draws them in this order).
#[derive(Clone, Debug, PartialEq)]
pub struct DesignSpace {
    base: Hd2Dimensions,
    specs: Vec<(DesignParameter, ParameterSpec)>,
}

/// The most designs a grid or a sample set may have.
pub const MAX_DESIGNS: usize = 10_000;

impl DesignSpace {
    /// Validates the specs: at least one parameter, none twice, every value valid for its
    /// parameter, ranges increasing.
    pub fn new(base: Hd2Dimensions, specs: Vec<(DesignParameter, ParameterSpec)>) -> Result<Self> {
        let invalid = |reason: String| Err(Error::InvalidArgument { reason });
        if specs.is_empty() {
            return invalid("give at least one design parameter to vary".into());
        }
        for (i, (p, spec)) in specs.iter().enumerate() {
            if specs[..i].iter().any(|(q, _)| q == p) {
                return invalid(format!("{p}: given twice"));
            }
            match spec {
                ParameterSpec::Values(v) => {
                    if v.is_empty() {
                        return invalid(format!("{p}: give at least one value"));
                    }
                    for &x in v {
                        p.check(x)?;
                    }
                }
                ParameterSpec::Range { lo, hi } => {
                    p.check(*lo)?;
                    p.check(*hi)?;
                    if hi <= lo {
                        return invalid(format!(
                            "{p}: range ({lo}, {hi}) must be increasing (lo < hi)"
                        ));
                    }
                }
            }
        }
        Ok(Self { base, specs })
    }

    /// The base dimensions.
    #[must_use]
    pub fn base(&self) -> &Hd2Dimensions {
        &self.base
    }

    /// The varied parameters and their specs, in order.
    #[must_use]
    pub fn specs(&self) -> &[(DesignParameter, ParameterSpec)] {
        &self.specs
    }

    /// Every combination of the listed values (the first parameter varies slowest). Errors
    /// for a range (it needs [`DesignSpace::samples`]) and past [`MAX_DESIGNS`].
    pub fn grid(&self) -> Result<Vec<Hd2Dimensions>> {
        let mut lists = Vec::with_capacity(self.specs.len());
        let mut total: usize = 1;
        for (p, spec) in &self.specs {
            match spec {
                ParameterSpec::Values(v) => {
                    total = total.saturating_mul(v.len());
                    lists.push((*p, v.as_slice()));
                }
                ParameterSpec::Range { .. } => {
                    return Err(Error::InvalidArgument {
                        reason: format!("{p}: a range lo:hi needs random samples (--samples N)"),
                    });
                }
            }
        }
        check_count(total)?;
        let mut out = Vec::with_capacity(total);
        for index in 0..total {
            let mut d = self.base;
            let mut rest = index;
            for (p, v) in lists.iter().rev() {
                p.set(&mut d, v[rest % v.len()]);
                rest /= v.len();
            }
            out.push(d);
        }
        Ok(out)
    }

    /// `n` random designs from `seed`: for each design, each parameter in the canonical order
    /// of [`DesignParameter::ALL`] (whatever order the specs were given in), a uniform draw
    /// over its range or one of its values with equal chance. The generator is PCG-64
    /// (`rand_pcg::Pcg64Mcg`), portable and stable, so a seed gives the same designs on every
    /// machine and from every frontend.
    pub fn samples(&self, n: usize, seed: u64) -> Result<Vec<Hd2Dimensions>> {
        if n == 0 {
            return Err(Error::InvalidArgument {
                reason: "samples: need at least one".into(),
            });
        }
        check_count(n)?;
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut order: Vec<&(DesignParameter, ParameterSpec)> = self.specs.iter().collect();
        order.sort_by_key(|(p, _)| DesignParameter::ALL.iter().position(|q| q == p));
        Ok((0..n)
            .map(|_| {
                let mut d = self.base;
                for (p, spec) in &order {
                    let x = match spec {
                        ParameterSpec::Values(v) => v[rng.random_range(0..v.len())],
                        ParameterSpec::Range { lo, hi } => rng.random_range(*lo..*hi),
                    };
                    p.set(&mut d, x);
                }
                d
            })
            .collect())
    }
}

fn check_count(n: usize) -> Result<()> {
    if n > MAX_DESIGNS {
        return Err(Error::InvalidArgument {
            reason: format!("{n} designs: at most {MAX_DESIGNS}; narrow the parameter lists"),
        });
    }
    Ok(())
}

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
                    self.half_extent, self.resolution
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

/// Indices of the points that no other beats in both coordinates (larger is better), by
/// decreasing `x` (ties: larger `y` first). NaN coordinates are never on the front.
#[must_use]
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| !(points[i].0.is_nan() || points[i].1.is_nan()))
        .collect();
    order.sort_by(|&a, &b| {
        points[b]
            .0
            .total_cmp(&points[a].0)
            .then(points[b].1.total_cmp(&points[a].1))
    });
    let mut front: Vec<usize> = Vec::new();
    for i in order {
        if front.last().is_none_or(|&f| points[i].1 > points[f].1) {
            front.push(i);
        }
    }
    front
}

/// The Pareto front of the feasible scores by (reachable, well-conditioned) volume, as
/// indices into `scores`, by decreasing reachable volume.
#[must_use]
pub fn pareto(scores: &[DesignScore]) -> Vec<usize> {
    let points: Vec<(f64, f64)> = scores
        .iter()
        .map(|s| {
            if s.feasible {
                (s.reachable_volume, s.well_conditioned_volume)
            } else {
                (f64::NAN, f64::NAN)
            }
        })
        .collect();
    pareto_front(&points)
}

/// The feasible score with the largest well-conditioned volume (the first of equals), or
/// `None` when no design is feasible.
#[must_use]
pub fn best(scores: &[DesignScore]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, s) in scores.iter().enumerate() {
        if s.feasible
            && best.is_none_or(|b| s.well_conditioned_volume > scores[b].well_conditioned_volume)
        {
            best = Some(i);
        }
    }
    best
}

/// What a design exploration found: `hd2 design`'s `summary.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DesignSummary {
    /// Designs scored.
    pub designs: usize,
    /// Of which feasible.
    pub feasible: usize,
    /// Designs on the Pareto front.
    pub pareto_front: usize,
    /// `true` for random samples, `false` for a grid.
    pub sampled: bool,
    /// The samples' seed (`None` for a grid).
    pub seed: Option<u64>,
    /// The best design ([`best`]).
    pub best: DesignScore,
}

impl DesignSummary {
    /// Summarises `scores` (`seed`: `Some` for random samples); `None` when no design is
    /// feasible.
    #[must_use]
    pub fn new(scores: &[DesignScore], seed: Option<u64>) -> Option<Self> {
        Some(Self {
            designs: scores.len(),
            feasible: scores.iter().filter(|s| s.feasible).count(),
            pareto_front: pareto(scores).len(),
            sampled: seed.is_some(),
            seed,
            best: scores[best(scores)?].clone(),
        })
    }
}

/// How a [`DesignPlan`] picks its designs from a [`DesignSpace`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// Every combination of the listed values ([`DesignSpace::grid`]).
    Grid,
    /// `samples` random designs from `seed` ([`DesignSpace::samples`]).
    Random {
        /// Designs drawn (≥ 1).
        samples: usize,
        /// The generator's seed.
        seed: u64,
    },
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

/// A design exploration — a design space, how its designs are picked, how each is scored —
/// checked and sized, not yet run (`hd2 design`; Python's `hd2.design.explore` maps the same
/// designs and scores over Dask).
#[derive(Clone, Debug)]
pub struct DesignPlan {
    designs: Vec<Hd2Dimensions>,
    options: ScoreOptions,
    seed: Option<u64>,
}

/// A design exploration's complete result.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignReport {
    /// Every design's score, in design order (the rows of the designs table).
    pub scores: Vec<DesignScore>,
    /// The Pareto front ([`pareto`]), as indices into `scores`.
    pub front: Vec<usize>,
    /// The summary (`summary.json`); `None` when no design is feasible.
    pub summary: Option<DesignSummary>,
}

impl DesignPlan {
    /// Checks an exploration of `space` picked by `sampling`, each design scored with
    /// `options`: the options valid, a grid of listed values only, at least one sample, at most
    /// [`MAX_DESIGNS`] designs (counted before they are made).
    ///
    /// # Errors
    /// [`Error::PlanArgument`] naming `options`, `designs` or `samples`.
    pub fn new(space: &DesignSpace, sampling: Sampling, options: ScoreOptions) -> Result<Self> {
        let arg = |argument| {
            move |e: Error| Error::PlanArgument {
                argument,
                reason: crate::workspace::plain(e),
            }
        };
        options.validate().map_err(arg("options"))?;
        let (designs, seed) = match sampling {
            Sampling::Grid => (space.grid().map_err(arg("designs"))?, None),
            Sampling::Random { samples, seed } => (
                space.samples(samples, seed).map_err(arg("samples"))?,
                Some(seed),
            ),
        };
        Ok(Self {
            designs,
            options,
            seed,
        })
    }

    /// The designs, in order.
    #[must_use]
    pub fn designs(&self) -> &[Hd2Dimensions] {
        &self.designs
    }

    /// The scoring options.
    #[must_use]
    pub fn options(&self) -> &ScoreOptions {
        &self.options
    }

    /// The memory the run holds (one design's sweep table on each worker thread at a time,
    /// and every score) and the bytes its table takes.
    #[must_use]
    pub fn estimate(&self) -> crate::budget::Estimate {
        let per_axis =
            (2.0 * self.options.half_extent / self.options.resolution).floor() as u128 + 1;
        let poses = per_axis.saturating_pow(3);
        let pose = (std::mem::size_of::<crate::workspace::PoseMeasures>()
            + 8 * <crate::workspace::PoseMeasures as Record>::COLUMNS.len())
            as u128;
        let count = self.designs.len() as u128;
        let side_by_side = count.min(rayon::current_num_threads() as u128);
        let held = side_by_side.saturating_mul(poses).saturating_mul(pose);
        crate::budget::Estimate {
            memory: crate::budget::Need {
                what: "the designs' sweeps",
                count,
                each: std::mem::size_of::<DesignScore>() as u128 + 64 + held.div_ceil(count.max(1)),
            },
            files: crate::budget::Need {
                what: "the designs table",
                count,
                each: 25 * <DesignScore as Record>::COLUMNS.len() as u128,
            },
        }
    }

    /// Runs the plan: every design scored (in parallel), the front and the summary;
    /// `progress(done)` after each design (from worker threads); `None` when `stop` was set
    /// (checked before each design).
    #[must_use]
    pub fn run(
        &self,
        stop: &std::sync::atomic::AtomicBool,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Option<DesignReport> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let done = AtomicUsize::new(0);
        let scores: Vec<Option<DesignScore>> = self
            .designs
            .par_iter()
            .map(|d| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let s = score(*d, &self.options);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1);
                Some(s)
            })
            .collect();
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        let scores: Vec<DesignScore> = scores.into_iter().collect::<Option<_>>()?;
        let front = pareto(&scores);
        let summary = DesignSummary::new(&scores, self.seed);
        Some(DesignReport {
            scores,
            front,
            summary,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space(specs: Vec<(DesignParameter, ParameterSpec)>) -> Result<DesignSpace> {
        DesignSpace::new(Hd2Dimensions::default(), specs)
    }

    #[test]
    fn grid_is_the_product_in_order() {
        let s = space(vec![
            (DesignParameter::L2, ParameterSpec::Values(vec![0.2, 0.215])),
            (
                DesignParameter::L7,
                ParameterSpec::Values(vec![0.04, 0.05, 0.06]),
            ),
        ])
        .unwrap();
        let g = s.grid().unwrap();
        let pairs: Vec<(f64, f64)> = g.iter().map(|d| (d.l2, d.l7)).collect();
        assert_eq!(
            pairs,
            [
                (0.2, 0.04),
                (0.2, 0.05),
                (0.2, 0.06),
                (0.215, 0.04),
                (0.215, 0.05),
                (0.215, 0.06)
            ]
        );
        assert!(g.iter().all(|d| d.l3 == 0.170 && d.spacing == 0.30));
    }

    #[test]
    fn samples_are_seeded_in_range_and_distinct_per_seed() {
        let s = space(vec![
            (
                DesignParameter::L2,
                ParameterSpec::Range { lo: 0.19, hi: 0.24 },
            ),
            (DesignParameter::L7, ParameterSpec::Values(vec![0.04, 0.05])),
        ])
        .unwrap();
        let (a, b, c) = (
            s.samples(50, 3).unwrap(),
            s.samples(50, 3).unwrap(),
            s.samples(50, 4).unwrap(),
        );
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!(a.iter().all(|d| (0.19..0.24).contains(&d.l2)));
        // The order the parameters are given in does not change the draws.
        let swapped = space(vec![
            (DesignParameter::L7, ParameterSpec::Values(vec![0.04, 0.05])),
            (
                DesignParameter::L2,
                ParameterSpec::Range { lo: 0.19, hi: 0.24 },
            ),
        ])
        .unwrap();
        assert_eq!(swapped.samples(50, 3).unwrap(), a);
        assert!(a.iter().all(|d| d.l7 == 0.04 || d.l7 == 0.05));
        // Both listed values occur (a fair draw over 50 samples).
        assert!(a.iter().any(|d| d.l7 == 0.04) && a.iter().any(|d| d.l7 == 0.05));
    }

    #[test]
    fn bad_spaces_are_errors() {
        use DesignParameter::*;
        assert!(space(vec![]).is_err());
        assert!(space(vec![(L2, ParameterSpec::Values(vec![]))]).is_err());
        assert!(space(vec![(L2, ParameterSpec::Values(vec![-0.1]))]).is_err());
        assert!(space(vec![(L2, ParameterSpec::Range { lo: 0.3, hi: 0.2 })]).is_err());
        assert!(
            space(vec![
                (L2, ParameterSpec::Values(vec![0.2])),
                (L2, ParameterSpec::Values(vec![0.3]))
            ])
            .is_err()
        );
        assert!(space(vec![(L6, ParameterSpec::Values(vec![0.0]))]).is_ok());
        let ranged = space(vec![(L2, ParameterSpec::Range { lo: 0.2, hi: 0.3 })]).unwrap();
        assert!(ranged.grid().is_err() && ranged.samples(0, 1).is_err());
        assert!(ranged.samples(MAX_DESIGNS + 1, 1).is_err());
        assert!("l9".parse::<DesignParameter>().is_err());
        assert_eq!("spacing".parse::<DesignParameter>().unwrap(), Spacing);
    }

    #[test]
    fn design_plans_check_size_and_run_to_a_complete_report() {
        use DesignParameter::*;
        use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
        let refused = |space: &DesignSpace, sampling, options| match DesignPlan::new(
            space, sampling, options,
        ) {
            Err(Error::PlanArgument { argument, .. }) => argument,
            other => panic!("not refused as a plan argument: {other:?}"),
        };
        let listed = space(vec![(L2, ParameterSpec::Values(vec![0.2, 0.215]))]).unwrap();
        let ranged = space(vec![(L2, ParameterSpec::Range { lo: 0.2, hi: 0.3 })]).unwrap();
        let coarse = ScoreOptions {
            resolution: 0.08,
            ..ScoreOptions::default()
        };
        let bad = ScoreOptions {
            threshold: 0.5,
            ..coarse
        };
        assert_eq!(refused(&listed, Sampling::Grid, bad), "options");
        assert_eq!(refused(&ranged, Sampling::Grid, coarse), "designs");
        let none = Sampling::Random {
            samples: 0,
            seed: 1,
        };
        assert_eq!(refused(&ranged, none, coarse), "samples");
        let many = Sampling::Random {
            samples: MAX_DESIGNS + 1,
            seed: 1,
        };
        assert_eq!(refused(&ranged, many, coarse), "samples");
        // Sized before it runs: 2 designs, each a sweep of 5³ poses (±0.16 m at 0.08 m).
        let plan = DesignPlan::new(&listed, Sampling::Grid, coarse).unwrap();
        let e = plan.estimate();
        assert_eq!((e.memory.count, e.files.count), (2, 2));
        let pose = std::mem::size_of::<crate::workspace::PoseMeasures>() as u128;
        assert!(e.memory.total() >= 125 * pose, "{e:?}");
        // A stop before the first design gives nothing.
        let stopped = AtomicBool::new(true);
        assert!(plan.run(&stopped, &|_| {}).is_none());
        // The report is each design's own score, in order, with the front and the summary.
        let seen = AtomicUsize::new(0);
        let never = AtomicBool::new(false);
        let report = plan
            .run(&never, &|d| {
                seen.fetch_max(d, Ordering::Relaxed);
            })
            .unwrap();
        assert_eq!(seen.load(Ordering::Relaxed), 2);
        let each: Vec<DesignScore> = plan.designs().iter().map(|d| score(*d, &coarse)).collect();
        assert_eq!(report.scores, each);
        assert_eq!(report.front, pareto(&each));
        let summary = report.summary.unwrap();
        assert_eq!((summary.designs, summary.seed), (2, None));
        assert_eq!(summary.best, each[best(&each).unwrap()]);
        assert_eq!(report.scores[0].row()[0], 0.2);
        assert_eq!(report.scores[1].row().len(), DesignScore::COLUMNS.len());
        assert_eq!(
            DesignScore::from_row(&report.scores[0].row()).unwrap(),
            report.scores[0]
        );
    }

    #[test]
    fn pareto_front_by_hand() {
        // (1, 5) and (4, 4) and (5, 1) are each unbeaten; (3, 3) is beaten by (4, 4), (2, 5) ties
        // (1, 5) on y but has larger x, so it beats it.
        let p = [
            (1.0, 5.0),
            (4.0, 4.0),
            (3.0, 3.0),
            (5.0, 1.0),
            (2.0, 5.0),
            (f64::NAN, 9.0),
        ];
        assert_eq!(pareto_front(&p), vec![3, 1, 4]);
        assert!(pareto_front(&[]).is_empty());
    }
}
