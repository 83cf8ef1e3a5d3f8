//! The one run loop and its observer.

use std::ops::ControlFlow;
use std::time::Instant;

use super::trajectory::Trajectory;
use super::{Keep, Simulation, StepRecord, TrackOptions, TrackResult, TrackTotals, TrackWarning};
use crate::device::DeviceModel;
use crate::error::{Error, Result};

/// What a tracking run shows its observer, and how the observer steers it: the CLI's progress
/// bar, Ctrl-C and MCAP writer, and Python's interrupt check, are each one observer of the one
/// run loop, [`run`].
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

/// The one run loop: sets the simulation up, shows the observer every record and warning, and
/// collects every record (preallocated: the loop itself does not allocate). Errors only when
/// the run cannot start (bad options, an unreachable start pose); a failure later is
/// [`TrackEnd::Failed`] with the records up to it. [`run_keeping`] keeps fewer records.
pub fn run<O: TrackObserver + ?Sized>(
    model: &DeviceModel,
    trajectory: Trajectory,
    options: TrackOptions,
    observer: &mut O,
) -> Result<TrackRun> {
    run_keeping(model, trajectory, options, observer, Keep::All)
}

/// [`run`], keeping only the records `keep` asks for in the result: with [`Keep::AtMost`]
/// the memory of a run is bounded whatever its length, while the observer still sees every
/// record and [`TrackResult::totals`] (the summary) still covers all of them.
pub fn run_keeping<O: TrackObserver + ?Sized>(
    model: &DeviceModel,
    trajectory: Trajectory,
    options: TrackOptions,
    observer: &mut O,
    keep: Keep,
) -> Result<TrackRun> {
    let mut sim = Simulation::new(model, trajectory, options)?;
    let n = sim.steps() + 1;
    let nq = model.joint_count();
    let stride = match keep {
        Keep::All => 1,
        Keep::AtMost(m) => n.div_ceil(m.max(2) - 1).max(1),
    };
    // Kept: records 0, stride, 2·stride, … and the last one.
    let kept = (n - 1) / stride + 2;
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

/// Runs a whole simulation with no observer ([`run`]) and returns its records and the
/// starting attachment distance (the handle length for the HD², also
/// [`TrackResult::handle_length`]); a failed step is an error.
pub fn track(
    model: &DeviceModel,
    trajectory: Trajectory,
    options: TrackOptions,
) -> Result<(TrackResult, f64)> {
    let TrackRun { result, end } = run(model, trajectory, options, &mut ())?;
    match end {
        TrackEnd::Failed(e) => Err(e),
        _ => {
            let h = result.handle_length;
            Ok((result, h))
        }
    }
}
