//! The one run loop and its observer.

use std::ops::ControlFlow;
use std::time::Instant;

use super::trajectory::Trajectory;
use super::{Keep, Simulation, StepRecord, TrackOptions, TrackResult, TrackTotals, TrackWarning};
use crate::budget::{Estimate, Need};
use crate::device::DeviceModel;
use crate::error::{Error, Result};

/// What a tracking run shows its observer, and how the observer steers it: the CLI's progress
/// bar, Ctrl-C and MCAP writer, and Python's interrupt check, are each one observer of the one
/// run loop, [`TrackPlan::run`].
pub trait TrackObserver {
    /// Called with the start record (`index` 0) and after every step, with the live
    /// simulation: its [`Simulation::data`] holds this record's joint frames, Jacobians and
    /// handle poses, and [`Simulation::q`] its joint vector. Return `ControlFlow::Break(())` to
    /// stop the run here; it then ends as [`TrackEnd::Interrupted`].
    fn on_record(&mut self, sim: &Simulation<'_>, record: &StepRecord) -> ControlFlow<()>;

    /// Called once for each warning, right after the record of the step that raised it.
    fn on_warning(&mut self, _warning: &TrackWarning) {}
}

/// The observer that watches nothing and never stops the run.
impl TrackObserver for () {
    fn on_record(&mut self, _sim: &Simulation<'_>, _record: &StepRecord) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum TrackEnd {
    /// The trajectory was followed to its end.
    Finished,
    /// The observer stopped it (at [`TrackResult::records`]' last time).
    Interrupted,
    /// A step failed (a rate not finite, the projection did not converge); the result holds
    /// every record up to it.
    Failed(Error),
}

/// A run's records and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackRun {
    /// Every record up to the end.
    pub result: TrackResult,
    /// Why it ended.
    pub end: TrackEnd,
}

/// What the caller holds of a run's records, for [`TrackPlan::estimate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackHolding {
    /// The observer streams every record to a log (`hd2 track`'s MCAP, measured
    /// [`LOG_BYTES_PER_STEP`] a step); the kept records are held about 2.5 times over (the
    /// result and the figures' columns built from it).
    Log,
    /// Every kept record becomes arrays (Python's `TrackResult`): held three times over (the
    /// result, the arrays and the pickle built from them); nothing written.
    Arrays,
}

/// Bytes a step adds to `hd2 track`'s `track.mcap` (measured 940 B: zstd chunks of the joint
/// frames, handle poses and metrics; rounded up).
pub const LOG_BYTES_PER_STEP: u128 = 1000;

/// A tracking run, checked and sized, not yet run: the options and the trajectory are valid,
/// the start pose is assembled and everything the loop needs is preallocated, so a run that
/// cannot start fails here, before any file is touched.
pub struct TrackPlan<'m> {
    sim: Simulation<'m>,
    keep: Keep,
}

impl<'m> TrackPlan<'m> {
    /// Plans a run of `model` along `trajectory` with `options`, keeping the records `keep`
    /// asks for in its result (with [`Keep::AtMost`] the memory of a run is bounded whatever
    /// its length, while the observer still sees every record and [`TrackResult::totals`] still
    /// covers all of them).
    ///
    /// # Errors
    /// [`Error::PlanArgument`] for a bad option (`dt`, `gain`, `options`), a duration shorter
    /// than one step (`duration`) or more than [`MAX_STEPS`](super::MAX_STEPS) steps
    /// (`size`); the trajectory's own errors; an unreachable start pose.
    pub fn new(
        model: &'m DeviceModel,
        trajectory: Trajectory,
        options: TrackOptions,
        keep: Keep,
    ) -> Result<Self> {
        Ok(Self {
            sim: Simulation::new(model, trajectory, options)?,
            keep,
        })
    }

    /// Integration steps (records are one more).
    #[must_use]
    pub fn steps(&self) -> usize {
        self.sim.steps()
    }

    /// Every how many records one is kept.
    fn stride(&self) -> usize {
        let n = self.sim.steps() + 1;
        match self.keep {
            Keep::All => 1,
            Keep::AtMost(m) => n.div_ceil(m.max(2) - 1).max(1),
        }
    }

    /// Records the result keeps: 0, stride, 2·stride, … and the last one.
    #[must_use]
    pub fn kept(&self) -> usize {
        (self.sim.steps()) / self.stride() + 2
    }

    /// The memory the run holds (its kept records and their joint vectors, as `holding`
    /// holds them) and the bytes the log takes (with [`TrackHolding::Log`]).
    #[must_use]
    pub fn estimate(&self, holding: TrackHolding) -> Estimate {
        let per = (std::mem::size_of::<StepRecord>() + 8 * self.sim.q().len()) as u128;
        let records = self.sim.steps() as u128 + 1;
        let (each, written) = match holding {
            TrackHolding::Log => (per * 5 / 2, LOG_BYTES_PER_STEP),
            TrackHolding::Arrays => (3 * per, 0),
        };
        Estimate {
            memory: Need {
                what: "the run's kept records",
                count: self.kept() as u128,
                each,
            },
            files: Need {
                what: "the run's log",
                count: records,
                each: written,
            },
        }
    }

    /// The one run loop: shows the observer every record and warning, and collects the kept
    /// records (preallocated: the loop itself does not allocate). Errors only when the kept
    /// records cannot be allocated; a failure of a step is [`TrackEnd::Failed`] with the
    /// records up to it.
    ///
    /// # Errors
    /// The records do not fit in memory.
    pub fn run<O: TrackObserver + ?Sized>(self, observer: &mut O) -> Result<TrackRun> {
        let stride = self.stride();
        let kept = self.kept();
        let mut sim = self.sim;
        let options = *sim.options();
        let n = sim.steps() + 1;
        let nq = sim.q().len();
        // Reserved up front, fallibly: a run too large for the machine is an error, not an abort.
        let mut records: Vec<StepRecord> = Vec::new();
        let mut q: Vec<f64> = Vec::new();
        let too_large = |what: &str| Error::InvalidArgument {
            reason: format!(
                "cannot allocate the {what} of {n} steps ({:.2} GiB): shorten the run or increase dt",
                (kept as f64) * (std::mem::size_of::<StepRecord>() + 8 * nq) as f64
                    / f64::from(1u32 << 30)
            ),
        };
        records
            .try_reserve_exact(kept)
            .map_err(|_| too_large("records"))?;
        q.try_reserve_exact(kept.saturating_mul(nq))
            .map_err(|_| too_large("joint vectors"))?;
        let mut totals = TrackTotals::new(n / 2);
        // The latest record not kept, and its joint vector, so the last one can be kept at the end.
        let mut pending: Option<StepRecord>;
        let mut pending_q = vec![0.0; nq];
        let start = Instant::now();
        let mut record = sim.record();
        let mut warned = 0;
        let end = loop {
            totals.push(&record);
            if record.index.is_multiple_of(stride) {
                records.push(record);
                q.extend_from_slice(sim.q());
                pending = None;
            } else {
                pending = Some(record);
                pending_q.copy_from_slice(sim.q());
            }
            let flow = observer.on_record(&sim, &record);
            for w in &sim.warnings()[warned..] {
                observer.on_warning(w);
            }
            warned = sim.warnings().len();
            if flow.is_break() {
                break TrackEnd::Interrupted;
            }
            match sim.step() {
                Ok(Some(r)) => record = r,
                Ok(None) => break TrackEnd::Finished,
                Err(e) => break TrackEnd::Failed(e),
            }
        };
        let wall_time_s = start.elapsed().as_secs_f64();
        if let Some(last) = pending {
            records.push(last);
            q.extend_from_slice(&pending_q);
        }
        if totals.records < n {
            // Stopped early: the second half is that of the records the run made (exact when
            // every record was kept; from the kept ones otherwise).
            let from = totals.records / 2;
            totals.max_tracking_error_second_half = records
                .iter()
                .filter(|r| r.index >= from)
                .map(|r| r.tracking_error)
                .fold(0.0, f64::max);
        }
        Ok(TrackRun {
            result: TrackResult {
                records,
                q,
                nq,
                warnings: sim.warnings().to_vec(),
                options,
                handle_length: sim.handle_length(),
                interrupted: end == TrackEnd::Interrupted,
                wall_time_s,
                stride,
                totals,
            },
            end,
        })
    }
}

/// A whole run with no observer, every record kept (`TrackPlan::new(…, Keep::All)?.run(&mut
/// ())`): its records and the starting attachment distance (the handle length for the HD²,
/// also [`TrackResult::handle_length`]); a failed step is an error.
///
/// # Errors
/// [`TrackPlan::new`]'s, and a failed step's.
pub fn track(
    model: &DeviceModel,
    trajectory: Trajectory,
    options: TrackOptions,
) -> Result<(TrackResult, f64)> {
    let TrackRun { result, end } =
        TrackPlan::new(model, trajectory, options, Keep::All)?.run(&mut ())?;
    match end {
        TrackEnd::Failed(e) => Err(e),
        _ => {
            let h = result.handle_length;
            Ok((result, h))
        }
    }
}
