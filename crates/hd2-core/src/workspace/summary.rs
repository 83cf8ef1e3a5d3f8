//! The aggregates of a sweep, the sizes and thresholds it checks, and the exact medians in constant memory.

use super::{Grid, PoseMeasures};
use crate::device::Classification;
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
    /// Wall-clock time of the sweep (s).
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
            reason: format!(
                "threshold must be a condition number above 1, got {}",
                crate::Num(threshold)
            ),
        })
    }
}

pub(super) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A [`WorkspaceSummary`] built a slab at a time, so a sweep can stream its poses to files
/// instead of holding them. The volumes, counts and minima are running totals. For the exact
/// medians, [`SummaryAccumulator::new`] keeps σ_min and the condition of every reachable pose
/// (16 B each); [`SummaryAccumulator::without_medians`] keeps nothing and leaves them NaN, for
/// the plan to find from its observer's replay ([`select_ranks`]): then memory does not grow
/// with the sweep at all.
#[derive(Clone, Debug)]
pub(super) struct SummaryAccumulator {
    dims: [usize; 3],
    resolution: f64,
    cell: f64,
    directions: usize,
    threshold: f64,
    poses: usize,
    any: usize,
    all: usize,
    good: usize,
    classes: [usize; 4],
    min_sigma_min: f64,
    min_condition: f64,
    reachable: usize,
    medians: bool,
    sigma_min: Vec<f64>,
    condition: Vec<f64>,
}

impl SummaryAccumulator {
    /// Nothing counted yet, for a sweep of `grid` with `directions` axes a point.
    #[must_use]
    pub(super) fn new(grid: &Grid, directions: usize, threshold: f64) -> Self {
        Self {
            dims: grid.dims(),
            resolution: grid.resolution,
            cell: grid.cell_volume(),
            directions,
            threshold,
            poses: 0,
            any: 0,
            all: 0,
            good: 0,
            classes: [0; 4],
            min_sigma_min: f64::INFINITY,
            min_condition: f64::INFINITY,
            reachable: 0,
            medians: true,
            sigma_min: Vec::new(),
            condition: Vec::new(),
        }
    }

    /// [`SummaryAccumulator::new`] that keeps no per-pose values: the summary's medians are
    /// NaN, for the caller to fill.
    #[must_use]
    pub(super) fn without_medians(grid: &Grid, directions: usize, threshold: f64) -> Self {
        Self {
            medians: false,
            ..Self::new(grid, directions, threshold)
        }
    }

    /// Poses counted so far.
    pub(super) fn poses(&self) -> usize {
        self.poses
    }

    /// Counts the poses of whole grid points, in sweep order (`poses.len()` a multiple of the
    /// directions; a slab of lines always is).
    pub(super) fn push(&mut self, poses: &[PoseMeasures]) {
        self.poses += poses.len();
        for chunk in poses.chunks(self.directions.max(1)) {
            let r = chunk.iter().filter(|p| p.reachable).count();
            self.any += usize::from(r > 0);
            self.all += usize::from(r == chunk.len());
            self.good += usize::from(
                chunk
                    .iter()
                    .any(|p| p.reachable && p.condition < self.threshold),
            );
        }
        for p in poses.iter().filter(|p| p.reachable) {
            self.min_sigma_min = self.min_sigma_min.min(p.sigma_min);
            self.min_condition = self.min_condition.min(p.condition);
            self.reachable += 1;
            if self.medians {
                self.sigma_min.push(p.sigma_min);
                self.condition.push(p.condition);
            }
            let i = match p.class {
                Some(Classification::Regular) => 0,
                Some(Classification::Serial) => 1,
                Some(Classification::Parallel) => 2,
                Some(Classification::IdlePassiveMotion) => 3,
                None => continue,
            };
            self.classes[i] += 1;
        }
    }

    /// The summary of everything pushed (not timed: `wall_time_s` and `poses_per_second` 0).
    #[must_use]
    pub(super) fn finish(self) -> WorkspaceSummary {
        WorkspaceSummary {
            poses: self.poses,
            directions: self.directions,
            grid: self.dims,
            resolution: self.resolution,
            reachable_poses: self.reachable,
            reachable_volume: self.any as f64 * self.cell,
            dexterous_volume: self.all as f64 * self.cell,
            well_conditioned_volume: self.good as f64 * self.cell,
            threshold: self.threshold,
            min_sigma_min: self.min_sigma_min,
            median_sigma_min: if self.medians {
                median(self.sigma_min)
            } else {
                f64::NAN
            },
            min_condition: self.min_condition,
            median_condition: if self.medians {
                median(self.condition)
            } else {
                f64::NAN
            },
            class_counts: self.classes,
            wall_time_s: 0.0,
            poses_per_second: 0.0,
        }
    }
}

/// `v`'s bits mapped so that unsigned order is `f64::total_cmp` order (negative values have
/// every bit flipped, the others their sign bit set).
fn order_key(v: f64) -> u64 {
    let b = v.to_bits();
    if b >> 63 == 1 { !b } else { b | (1 << 63) }
}

/// The inverse of [`order_key`].
fn from_order_key(k: u64) -> f64 {
    f64::from_bits(if k >> 63 == 1 { k & !(1 << 63) } else { !k })
}

/// What [`select_ranks`] calls for each pass: it hands every `(stream, value)` pair, in any
/// order but the same each time, to the visitor it is given.
pub type Replay<'a, E> = dyn FnMut(&mut dyn FnMut(usize, f64)) -> std::result::Result<(), E> + 'a;

/// The values of rank `ks[j]` (0-based, in `f64::total_cmp` order, the order the summary's
/// medians sort by) among the values of stream `j`, in constant memory: radix selection on
/// each value's order-preserving 64-bit key, 16 bits a pass, so `replay` is called four times
/// and must yield the same `(stream, value)` pairs each time. This is how a sweep streamed to
/// disk finds its exact medians: each pass re-reads the table. `None` for a stream with no
/// more than `ks[j]` values; a `replay` error is returned as it is.
pub fn select_ranks<E, const N: usize>(
    ks: [usize; N],
    replay: &mut Replay<'_, E>,
) -> std::result::Result<[Option<f64>; N], E> {
    const B: usize = 1 << 16;
    let mut hist = vec![0u64; N * B];
    let mut prefix = [0u64; N];
    let mut rank = ks.map(|k| k as u64);
    let mut found = [true; N];
    for pass in 0..4u32 {
        hist.iter_mut().for_each(|h| *h = 0);
        // Bits already fixed above this pass's 16 (none in the first pass).
        let fixed = 16 * pass;
        replay(&mut |j, v| {
            if j >= N {
                return;
            }
            let key = order_key(v);
            if fixed == 0 || key >> (64 - fixed) == prefix[j] {
                hist[j * B + ((key >> (48 - fixed)) & 0xffff) as usize] += 1;
            }
        })?;
        for j in 0..N {
            if !found[j] {
                continue;
            }
            let mut below = 0u64;
            let bucket = hist[j * B..(j + 1) * B].iter().position(|&h| {
                if below + h > rank[j] {
                    true
                } else {
                    below += h;
                    false
                }
            });
            match bucket {
                Some(b) => {
                    rank[j] -= below;
                    prefix[j] = (prefix[j] << 16) | b as u64;
                }
                None => found[j] = false,
            }
        }
    }
    let mut out = [None; N];
    for j in 0..N {
        if found[j] {
            out[j] = Some(from_order_key(prefix[j]));
        }
    }
    Ok(out)
}

/// Grid lines per slab of a sweep for about `target` poses a slab (at least one line).
pub(super) fn slab_lines(grid: &Grid, directions: usize, target: usize) -> usize {
    let per_line = grid.dims()[0].saturating_mul(directions).max(1);
    (target / per_line).max(1)
}

pub(super) fn set_timing(summary: &mut WorkspaceSummary, wall: f64) {
    summary.wall_time_s = wall;
    summary.poses_per_second = if wall > 0.0 {
        summary.poses as f64 / wall
    } else {
        0.0
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Radix selection finds exactly what a sort finds, for every rank, on values with
    /// duplicates, signed zeros, infinities, subnormals and NaN, two streams at once.
    #[test]
    fn select_ranks_matches_a_sort() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut a: Vec<f64> = (0..3000)
            .map(|_| {
                let r = next();
                match r % 9 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => f64::INFINITY,
                    3 => 1.5,
                    4 => f64::MIN_POSITIVE / 3.0,
                    5 => -((r >> 8) as f64) * 1e-3,
                    _ => ((r >> 11) as f64 / (1u64 << 53) as f64) * 40.0 + 1.0,
                }
            })
            .collect();
        a.push(f64::NAN);
        a.push(f64::NEG_INFINITY);
        let b: Vec<f64> = a.iter().map(|v| v * 1e-7 + 2.0).collect();
        let (mut sa, mut sb) = (a.clone(), b.clone());
        sa.sort_by(f64::total_cmp);
        sb.sort_by(f64::total_cmp);
        let mut calls = 0;
        for k in [0, 1, 2, a.len() / 2, a.len() - 2, a.len() - 1, a.len()] {
            let got = select_ranks::<(), 2>([k, k], &mut |visit| {
                calls += 1;
                for (x, y) in a.iter().zip(&b) {
                    visit(0, *x);
                    visit(1, *y);
                }
                Ok(())
            })
            .unwrap();
            let want = [sa.get(k).copied(), sb.get(k).copied()];
            for j in 0..2 {
                assert_eq!(
                    got[j].map(f64::to_bits),
                    want[j].map(f64::to_bits),
                    "rank {k}"
                );
            }
        }
        assert_eq!(calls, 4 * 7, "four passes a selection");
        // Through the same order as summarize's median.
        assert_eq!(
            select_ranks::<(), 1>([sa.len() / 2], &mut |v| {
                a.iter().for_each(|x| v(0, *x));
                Ok(())
            })
            .unwrap()[0]
                .unwrap()
                .to_bits(),
            median(a.clone()).to_bits()
        );
        assert_eq!(select_ranks::<(), 1>([0], &mut |_| Ok(())).unwrap(), [None]);
        assert_eq!(
            select_ranks::<&str, 1>([0], &mut |_| Err("disk")),
            Err("disk")
        );
    }
}
