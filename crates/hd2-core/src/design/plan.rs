//! A design exploration checked and sized before it runs, and its complete report.

use rayon::prelude::*;

use super::{DesignScore, DesignSpace, DesignSummary, ScoreOptions, pareto, score};
use crate::device::Hd2Dimensions;
use crate::error::{Error, Result};
use crate::record::Record;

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
    /// [`MAX_DESIGNS`](super::MAX_DESIGNS) designs (counted before they are made).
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
