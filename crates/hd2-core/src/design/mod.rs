//! Design exploration of the HD² family: typed design parameters, the grid and the random
//! samples of a design space (one seeded generator, so the CLI and Python draw the same designs
//! from the same seed), the workspace score of a design, and the Pareto front. `hd2 design` and
//! Python's `hd2.design` are thin frontends over this module (Python adds only the Dask mapping).
//!
//! One concept per file: this file the design space (parameters, grid, samples); `score.rs`
//! how a design is scored ([`score`], [`ScoreOptions`], [`DesignScore`] and its table row);
//! `pareto.rs` the front, the best design and the summary ([`pareto`], [`best`],
//! [`DesignSummary`]); `plan.rs` the checked, sized exploration ([`DesignPlan`]).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::device::Hd2Dimensions;
use crate::error::{Error, Result};

mod pareto;
mod plan;
mod score;
#[cfg(test)]
mod tests;

pub use pareto::{DesignSummary, best, pareto, pareto_front};
pub use plan::{DesignPlan, DesignReport, Sampling};
pub use score::{DesignScore, ScoreOptions, score};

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
