//! A finished run and its summary: the records, the totals, the verdict.

use super::{Controller, LOOP_OPEN_FRACTION, StepRecord, TrackOptions, TrackWarning};

/// A finished run: one row per record (the start pose, then every step). Serialises whole
/// (Python pickles a run through it; a non-finite condition needs a format with infinities).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackResult {
    /// Per-record measures.
    pub records: Vec<StepRecord>,
    /// Joint vectors, one row of `nq` per record, flattened.
    pub q: Vec<f64>,
    /// Joints per row.
    pub nq: usize,
    /// Warnings with their times.
    pub warnings: Vec<TrackWarning>,
    /// The options used.
    pub options: TrackOptions,
    /// The starting distance between the first two arms' attachments (the handle length, m).
    pub handle_length: f64,
    /// `true` when the observer stopped the run before the trajectory's end.
    pub interrupted: bool,
    /// Wall-clock time of the step loop (s).
    pub wall_time_s: f64,
    /// Every `stride`-th record is kept in [`TrackResult::records`] (1: all of them), and the
    /// last one always ([`Keep`]).
    pub stride: usize,
    /// The extremes over *every* record of the run, kept or not: what
    /// [`TrackResult::summary`] reports.
    pub totals: TrackTotals,
}

/// Which records a run keeps in its [`TrackResult`]. Every record is still shown to the
/// observer (the CLI's MCAP log streams them all) and counted in [`TrackResult::totals`], so
/// with [`Keep::AtMost`] a run's memory stays flat however long it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Keep {
    /// Every record (the default; Python's arrays).
    #[default]
    All,
    /// At most about this many (at least 2): every `⌈records / n⌉`-th one, and the last.
    AtMost(usize),
}

/// Running extremes of a run's records, accumulated record by record (so they cover records
/// that were not kept). The "second half" starts at record `⌊records / 2⌋`, the run's
/// planned length (a run stopped early has a shorter second half, or none).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackTotals {
    /// Records seen (the start pose included).
    pub records: usize,
    /// Largest tracking error (m).
    pub max_tracking_error: f64,
    /// Tracking error of the last record (m).
    pub final_tracking_error: f64,
    /// Largest tracking error from the planned half-way record on (m).
    pub max_tracking_error_second_half: f64,
    /// Largest mid-point closure error (m).
    pub max_closure_error_midpoint: f64,
    /// Largest axis-angle closure error (rad).
    pub max_closure_error_axis_angle: f64,
    /// Largest attachment closure error (m).
    pub max_closure_error_attachment: f64,
    /// Smallest condition number (∞ before any record).
    pub min_condition: f64,
    /// Largest condition number.
    pub max_condition: f64,
    /// Index of the planned half-way record.
    pub half: usize,
}

impl TrackTotals {
    /// Nothing seen yet; the second half starts at record `half`.
    #[must_use]
    pub fn new(half: usize) -> Self {
        Self {
            records: 0,
            max_tracking_error: 0.0,
            final_tracking_error: 0.0,
            max_tracking_error_second_half: 0.0,
            max_closure_error_midpoint: 0.0,
            max_closure_error_axis_angle: 0.0,
            max_closure_error_attachment: 0.0,
            min_condition: f64::INFINITY,
            max_condition: 0.0,
            half,
        }
    }

    /// Counts record `r` (records arrive in index order). `f64::max` ignores NaN, as the
    /// summary always has.
    pub fn push(&mut self, r: &StepRecord) {
        self.max_tracking_error = self.max_tracking_error.max(r.tracking_error);
        self.final_tracking_error = r.tracking_error;
        if self.records >= self.half {
            self.max_tracking_error_second_half =
                self.max_tracking_error_second_half.max(r.tracking_error);
        }
        self.max_closure_error_midpoint = self
            .max_closure_error_midpoint
            .max(r.closure_error_midpoint);
        self.max_closure_error_axis_angle = self
            .max_closure_error_axis_angle
            .max(r.closure_error_axis_angle);
        self.max_closure_error_attachment = self
            .max_closure_error_attachment
            .max(r.closure_error_attachment);
        self.min_condition = self.min_condition.min(r.condition);
        self.max_condition = self.max_condition.max(r.condition);
        self.records += 1;
    }

    /// The totals of a complete list of records, second half from `⌊len / 2⌋`.
    #[must_use]
    pub fn of(records: &[StepRecord]) -> Self {
        let mut t = Self::new(records.len() / 2);
        for r in records {
            t.push(r);
        }
        t
    }
}

/// The numbers a user reads first; serialised, it is one run's entry of `hd2 track`'s
/// `summary.json` and Python's `TrackResult.summary`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrackSummary {
    /// The control law.
    pub controller: Controller,
    /// Steps integrated.
    pub steps: usize,
    /// `true` when the run was stopped before the trajectory's end.
    pub interrupted: bool,
    /// Largest tracking error (m), the start offset included.
    pub max_tracking_error: f64,
    /// Tracking error at the end (m).
    pub final_tracking_error: f64,
    /// Largest tracking error over the second half of the run (m): after convergence.
    pub max_tracking_error_second_half: f64,
    /// Largest mid-point mismatch between the arms (m).
    pub max_closure_error_midpoint: f64,
    /// Largest angle between the arms' handle axes (rad).
    pub max_closure_error_axis_angle: f64,
    /// Largest change of the attachment distance (m).
    pub max_closure_error_attachment: f64,
    /// Smallest condition number of the controlled device Jacobian met.
    pub min_condition: f64,
    /// Largest condition number met (`null` in JSON when infinite).
    pub max_condition: f64,
    /// Handle length (the starting attachment distance, m).
    pub handle_length: f64,
    /// `true` when the loop opened by more than 1 % of the handle length.
    pub loop_opened: bool,
    /// One sentence on what happened.
    pub verdict: String,
    /// The warnings raised, with their times.
    pub warnings: Vec<TrackWarning>,
    /// Wall-clock time of the step loop (s).
    pub wall_time_s: f64,
    /// Steps per wall-clock second (0 when the loop took no measurable time).
    pub steps_per_second: f64,
}

impl TrackResult {
    /// Aggregates the records. `handle_length` is the reference for "the loop opened"
    /// (normally [`TrackResult::handle_length`]; see [`TrackResult::summarize`]).
    #[must_use]
    pub fn summary(&self, handle_length: f64) -> TrackSummary {
        let t = &self.totals;
        let max_mid = t.max_closure_error_midpoint;
        let worst_open = max_mid.max(t.max_closure_error_attachment);
        let loop_opened = worst_open > LOOP_OPEN_FRACTION * handle_length;
        let second = t.max_tracking_error_second_half;
        let verdict = if loop_opened {
            format!(
                "The loop opened: the arms' handle points drifted apart by up to {:.1} mm ({:.0} % of the {:.0} mm handle) \
                 although arm A's point tracked to {:.1e} m; the rates were not admissible (c·θ̇_a ≠ 0).",
                max_mid * 1e3,
                100.0 * worst_open / handle_length,
                handle_length * 1e3,
                second
            )
        } else {
            format!(
                "The loop stayed closed (mid-point mismatch ≤ {max_mid:.1e} m, axis angle ≤ {:.1e} rad) and tracking \
                 converged to {second:.2e} m.",
                t.max_closure_error_axis_angle
            )
        };
        let steps = t.records.saturating_sub(1);
        TrackSummary {
            controller: self.options.controller,
            steps,
            interrupted: self.interrupted,
            max_tracking_error: t.max_tracking_error,
            final_tracking_error: t.final_tracking_error,
            max_tracking_error_second_half: second,
            max_closure_error_midpoint: max_mid,
            max_closure_error_axis_angle: t.max_closure_error_axis_angle,
            max_closure_error_attachment: t.max_closure_error_attachment,
            min_condition: t.min_condition,
            max_condition: t.max_condition,
            handle_length,
            loop_opened,
            verdict,
            warnings: self.warnings.clone(),
            wall_time_s: self.wall_time_s,
            steps_per_second: if self.wall_time_s > 0.0 {
                steps as f64 / self.wall_time_s
            } else {
                0.0
            },
        }
    }

    /// [`TrackResult::summary`] against the run's own handle length.
    #[must_use]
    pub fn summarize(&self) -> TrackSummary {
        self.summary(self.handle_length)
    }

    /// The joint vector of record `i`.
    ///
    /// # Panics
    /// When `i` is not below `records.len()` (an index, like a slice's).
    #[must_use]
    pub fn q_at(&self, i: usize) -> &[f64] {
        &self.q[i * self.nq..(i + 1) * self.nq]
    }
}
