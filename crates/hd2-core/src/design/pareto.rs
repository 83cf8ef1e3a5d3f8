//! The Pareto front of the designs, the best design and the exploration's summary.

use super::DesignScore;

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
