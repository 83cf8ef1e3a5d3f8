//! The servo loop's report accumulated as it runs, in memory that does not grow with the run:
//! latency histograms ([`LatencyHistogram`]), a decimated timeline ([`TimeEnvelope`]) and the
//! counts and extremes of [`ServoStats`].

use super::ServoCycle;

/// Distribution of a per-cycle time (µs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LatencyStats {
    /// Mean (µs), exact.
    pub mean: f64,
    /// Median (µs): the nearest-rank 50th percentile ([`LatencyHistogram::quantile_ns`]).
    pub p50: f64,
    /// 99th percentile (µs), nearest rank.
    pub p99: f64,
    /// Largest (µs), exact.
    pub max: f64,
}

impl LatencyStats {
    /// The statistics of `ns` (nanoseconds); zeros for no samples. The same rule as a
    /// [`LatencyHistogram`] of these samples.
    #[must_use]
    pub fn of(ns: &[u64]) -> Self {
        let mut h = LatencyHistogram::new();
        for &x in ns {
            h.record(x);
        }
        h.stats()
    }
}

/// A distribution of nanosecond times in fixed memory (an HdrHistogram, the `hdrhistogram`
/// crate, 4 significant digits: ~1.8 MB whatever the count): every value below 32 768 ns is
/// kept exactly, larger ones to a relative resolution of 1/16 384 (6.1e-5), up to
/// [`LatencyHistogram::MAX_NS`]
/// (larger values are counted there); the mean and the largest value are exact. Recording does
/// not allocate.
#[derive(Clone, Debug)]
pub struct LatencyHistogram {
    hist: hdrhistogram::Histogram<u32>,
    sum: u128,
    max: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// The largest value told apart (ns): 1000 s, the longest servo period.
    pub const MAX_NS: u64 = 1_000_000_000_000;

    /// An empty histogram.
    ///
    /// # Panics
    /// Never: the bounds are constants the crate accepts.
    #[must_use]
    pub fn new() -> Self {
        Self {
            hist: hdrhistogram::Histogram::new_with_bounds(1, Self::MAX_NS, 4)
                .expect("constant bounds"),
            sum: 0,
            max: 0,
        }
    }

    /// Counts one value (ns). Allocation-free. At most `u32::MAX` values per histogram (the
    /// servo runs at most 1e7 cycles); beyond that a bin saturates.
    pub fn record(&mut self, ns: u64) {
        self.hist.saturating_record(ns.min(Self::MAX_NS));
        self.sum += u128::from(ns);
        self.max = self.max.max(ns);
    }

    /// Values counted.
    #[must_use]
    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    /// No values counted.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// The nearest-rank `q` quantile (ns): the smallest counted value `v` with at least
    /// `⌈q·n⌉` values `≤ v` (at least one), at the histogram's resolution; 0 when empty.
    #[must_use]
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.is_empty() {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.len() as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for v in self.hist.iter_recorded() {
            seen += u64::from(v.count_at_value());
            if seen >= rank {
                return self
                    .hist
                    .lowest_equivalent(v.value_iterated_to())
                    .min(self.max);
            }
        }
        self.max
    }

    /// The largest value (ns), exact; 0 when empty.
    #[must_use]
    pub fn max_ns(&self) -> u64 {
        self.max
    }

    /// Counts per equal bin of `[0, hi_ns)` (`bins` of them; a value lands in the bin of its
    /// histogram bucket's lower edge) and the count of values at or above `hi_ns`.
    #[must_use]
    pub fn binned(&self, hi_ns: f64, bins: usize) -> (Vec<u64>, u64) {
        let mut counts = vec![0u64; bins];
        let mut beyond = 0u64;
        let width = hi_ns / bins.max(1) as f64;
        for v in self.hist.iter_recorded() {
            let x = self.hist.lowest_equivalent(v.value_iterated_to()) as f64;
            if x >= hi_ns || bins == 0 {
                beyond += u64::from(v.count_at_value());
            } else {
                counts[((x / width) as usize).min(bins - 1)] += u64::from(v.count_at_value());
            }
        }
        (counts, beyond)
    }

    /// Mean, median, 99th percentile and largest value, in µs.
    #[must_use]
    pub fn stats(&self) -> LatencyStats {
        let us = |x: u64| x as f64 / 1e3;
        if self.is_empty() {
            return LatencyStats {
                mean: 0.0,
                p50: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        LatencyStats {
            mean: self.sum as f64 / self.len() as f64 / 1e3,
            p50: us(self.quantile_ns(0.5)),
            p99: us(self.quantile_ns(0.99)),
            max: us(self.max),
        }
    }
}

/// One bin of a [`TimeEnvelope`]: a run of consecutive cycles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeEnvelopeBin {
    /// Scheduled start of the bin's first cycle (s).
    pub t: f64,
    /// The largest compute of the bin's cycles (ns).
    pub compute_max_ns: u64,
    /// The largest start lateness of the bin's cycles (ns).
    pub lateness_max_ns: u64,
}

/// The per-cycle times over the run in at most [`TimeEnvelope::MAX_BINS`] bins of equal length:
/// each bin the largest compute and lateness of its cycles (every cycle itself when the run has
/// no more cycles than bins), for the latency figure's timeline. Storage reserved up front.
#[derive(Clone, Debug)]
pub struct TimeEnvelope {
    per_bin: usize,
    bins: Vec<TimeEnvelopeBin>,
}

impl TimeEnvelope {
    /// The most bins kept.
    pub const MAX_BINS: usize = 4000;

    /// An envelope for a run of `cycles` cycles.
    #[must_use]
    pub fn new(cycles: usize) -> Self {
        let per_bin = cycles.div_ceil(Self::MAX_BINS).max(1);
        Self {
            per_bin,
            bins: Vec::with_capacity(cycles.div_ceil(per_bin).min(Self::MAX_BINS)),
        }
    }

    /// Cycles a bin holds (1: every cycle).
    #[must_use]
    pub fn per_bin(&self) -> usize {
        self.per_bin
    }

    /// The bins, in time order.
    #[must_use]
    pub fn bins(&self) -> &[TimeEnvelopeBin] {
        &self.bins
    }

    /// Adds cycle `index` (counted from 0, in order). Allocation-free within the run's length.
    pub fn record(&mut self, index: usize, t: f64, compute_ns: u64, lateness_ns: u64) {
        if index.is_multiple_of(self.per_bin) && self.bins.len() < self.bins.capacity() {
            self.bins.push(TimeEnvelopeBin {
                t,
                compute_max_ns: compute_ns,
                lateness_max_ns: lateness_ns,
            });
        } else if let Some(b) = self.bins.last_mut() {
            b.compute_max_ns = b.compute_max_ns.max(compute_ns);
            b.lateness_max_ns = b.lateness_max_ns.max(lateness_ns);
        }
    }
}

/// The servo report's per-cycle quantities accumulated as the loop runs, in memory fixed before
/// it starts (two [`LatencyHistogram`]s and a [`TimeEnvelope`]): what `summary.json` and the
/// latency figure need, so no cycle has to be kept.
#[derive(Clone, Debug)]
pub struct ServoStats {
    /// Cycles counted.
    pub cycles: usize,
    /// Compute per cycle.
    pub compute: LatencyHistogram,
    /// Start lateness per cycle.
    pub lateness: LatencyHistogram,
    /// The timeline of both.
    pub envelope: TimeEnvelope,
    /// Cycles that finished after their deadline.
    pub deadline_misses: usize,
    /// Most Newton iterations in a cycle.
    pub max_iterations: usize,
    /// Largest closure error left.
    pub max_closure_residual: f64,
    /// Largest distance between the servo's handle point and the simulated device's (m).
    pub max_pose_error: f64,
    /// Cycles in contact with the wall.
    pub contact_cycles: usize,
    /// Largest rendered force (N).
    pub max_force: f64,
}

impl ServoStats {
    /// Empty statistics for a run of at most `cycles` cycles.
    #[must_use]
    pub fn new(cycles: usize) -> Self {
        Self {
            cycles: 0,
            compute: LatencyHistogram::new(),
            lateness: LatencyHistogram::new(),
            envelope: TimeEnvelope::new(cycles),
            deadline_misses: 0,
            max_iterations: 0,
            max_closure_residual: 0.0,
            max_pose_error: 0.0,
            contact_cycles: 0,
            max_force: 0.0,
        }
    }

    /// Counts one cycle (the next in order). Allocation-free.
    pub fn record(&mut self, c: &ServoCycle) {
        self.envelope
            .record(self.cycles, c.t, c.compute_ns, c.lateness_ns);
        self.cycles += 1;
        self.compute.record(c.compute_ns);
        self.lateness.record(c.lateness_ns);
        self.deadline_misses += usize::from(c.missed);
        self.max_iterations = self.max_iterations.max(c.iterations);
        self.max_closure_residual = self.max_closure_residual.max(c.closure_residual);
        self.max_pose_error = self.max_pose_error.max((c.x - c.x_device).norm());
        self.contact_cycles += usize::from(c.in_contact);
        self.max_force = self.max_force.max(c.force.norm());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The nearest-rank quantile of sorted samples, written from its definition.
    fn nearest_rank(sorted: &[u64], q: f64) -> u64 {
        let rank = ((q * sorted.len() as f64).ceil() as usize).max(1);
        sorted[rank - 1]
    }

    #[test]
    fn histogram_quantiles_are_exact_below_32_us_and_within_resolution_above() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        for (lo, hi, exact) in [
            (0u64, 32_767u64, true),
            (1_000, 5_000_000, false),
            (0, 200, true),
        ] {
            for n in [1usize, 2, 7, 800, 10_001] {
                let v: Vec<u64> = (0..n).map(|_| rng.random_range(lo..=hi)).collect();
                let mut h = LatencyHistogram::new();
                for &x in &v {
                    h.record(x);
                }
                let mut s = v.clone();
                s.sort_unstable();
                assert_eq!(h.len(), n as u64);
                assert_eq!(h.max_ns(), s[n - 1]);
                for q in [0.0, 0.01, 0.5, 0.9, 0.99, 1.0] {
                    let (got, want) = (h.quantile_ns(q), nearest_rank(&s, q));
                    if exact {
                        assert_eq!(got, want, "q = {q}, n = {n}");
                    } else {
                        let rel = (got as f64 - want as f64).abs() / want as f64;
                        assert!(
                            got <= want && rel <= 1.0 / 16_384.0,
                            "q {q}: {got} vs {want}"
                        );
                    }
                }
                let st = h.stats();
                let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n as f64 / 1e3;
                assert!((st.mean - mean).abs() <= 1e-12 * mean.max(1.0));
                assert_eq!(st.max, s[n - 1] as f64 / 1e3);
                assert_eq!(LatencyStats::of(&v), st);
            }
        }
        // Values past the bound are counted at it; the maximum stays exact.
        let mut h = LatencyHistogram::new();
        h.record(u64::MAX);
        assert_eq!(h.max_ns(), u64::MAX);
        let q = h.quantile_ns(0.5) as f64;
        let bound = LatencyHistogram::MAX_NS as f64;
        assert!(q <= bound && q >= bound * (1.0 - 1.0 / 16_384.0), "{q}");
        assert_eq!(LatencyStats::of(&[]).max, 0.0);
    }

    #[test]
    fn binned_counts_every_value_once() {
        let mut h = LatencyHistogram::new();
        let v: Vec<u64> = (0..1000).map(|i| i * 37 % 9001).collect();
        for &x in &v {
            h.record(x);
        }
        let (counts, beyond) = h.binned(6000.0, 60);
        assert_eq!(counts.iter().sum::<u64>() + beyond, 1000);
        assert_eq!(beyond, v.iter().filter(|&&x| x >= 6000).count() as u64);
        // Exact below 32 768 ns: each bin holds the values in its interval.
        for (b, &c) in counts.iter().enumerate() {
            let (lo, hi) = (b as u64 * 100, (b as u64 + 1) * 100);
            assert_eq!(c, v.iter().filter(|&&x| x >= lo && x < hi).count() as u64);
        }
    }

    #[test]
    fn envelope_keeps_the_largest_of_each_bin_in_bounded_storage() {
        for n in [1usize, 10, 4000, 4001, 1_000_003] {
            let mut e = TimeEnvelope::new(n);
            let cap = e.bins.capacity();
            let value = |i: usize| ((i * 7919) % 10_007) as u64;
            for i in 0..n {
                e.record(i, i as f64, value(i), value(i) / 2);
            }
            assert_eq!(e.bins.capacity(), cap, "no growth");
            assert!(e.bins().len() <= TimeEnvelope::MAX_BINS);
            assert_eq!(e.bins().len(), n.div_ceil(e.per_bin()));
            for (b, bin) in e.bins().iter().enumerate() {
                let range = b * e.per_bin()..((b + 1) * e.per_bin()).min(n);
                assert_eq!(bin.t, range.start as f64);
                assert_eq!(bin.compute_max_ns, range.clone().map(value).max().unwrap());
                assert_eq!(
                    bin.lateness_max_ns,
                    range.map(|i| value(i) / 2).max().unwrap()
                );
            }
        }
    }
}
