//! The servo loop ([`run_servo_logged`]): its simulated device on a thread of its own, a block
//! of cycles ahead, and the hand-off of its cycles to a logging thread, both through pools of
//! buffers reserved before the loop starts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use super::{
    HapticScene, MAX_RATE_HZ, MIN_RATE_HZ, ServoCycle, ServoLoopOptions, ServoReport, ServoStats,
    Wait,
};
use crate::device::{DeviceData, DeviceModel, Servo};
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::track::Trajectory;

/// The longest wall time a cycle waits in the loop's hands before it is handed to the log (s),
/// even when its chunk is not full: with the log's own checkpoints, what a kill can lose.
pub const HANDOFF_SECONDS: f64 = 0.25;

/// Chunks of [`CHUNK_CYCLES`] cycles shared by the loop and its logging thread: how far the log
/// may fall behind before a throttled loop drops a chunk rather than wait.
pub const LOG_CHUNKS: usize = 64;

/// Cycles in one chunk handed to the log.
pub const CHUNK_CYCLES: usize = 256;

/// Cycles the simulated device computes at a time.
const READING_BLOCK: usize = 1024;

/// Blocks of readings in rotation between the simulator and the loop.
const READING_BLOCKS: usize = 3;

/// The most cycles a run may have (1e7: a memory-flat run, but a log of a few GB).
pub const MAX_CYCLES: f64 = 1e7;

/// Consecutive cycles handed from the loop to its [`ServoLog`].
#[derive(Clone, Debug, Default)]
pub struct ServoChunk {
    /// Index of the first cycle (from 0).
    pub first: usize,
    /// The cycles, in order.
    pub cycles: Vec<ServoCycle>,
    /// The servo's joint vector after each cycle (`cycles.len() × joint_count`, row-major).
    pub q: Vec<f64>,
    /// The motor torques of each cycle (`cycles.len() × n_active`, row-major).
    pub torques: Vec<f64>,
}

impl ServoChunk {
    fn reserved(nq: usize, na: usize) -> Self {
        Self {
            first: 0,
            cycles: Vec::with_capacity(CHUNK_CYCLES),
            q: Vec::with_capacity(CHUNK_CYCLES * nq),
            torques: Vec::with_capacity(CHUNK_CYCLES * na),
        }
    }

    fn restart(&mut self, first: usize) {
        self.first = first;
        self.cycles.clear();
        self.q.clear();
        self.torques.clear();
    }

    /// Cycles held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cycles.len()
    }

    /// No cycles held.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.cycles.is_empty()
    }
}

/// Where a servo run's cycles go. [`ServoLog::write`] runs on a logging thread of its own and
/// is offered every chunk in order, except a chunk dropped because the log fell
/// [`LOG_CHUNKS`] chunks behind a throttled loop (counted in
/// [`ServoReport::unlogged_cycles`]); an unthrottled loop waits for room instead, the wait left
/// out of its rate.
pub trait ServoLog: Send {
    /// Takes one chunk. An error ends the run at the loop's next hand-off; it comes back in
    /// [`ServoOutcome::log_error`].
    ///
    /// # Errors
    /// What the log's writer reports (a full disk, say), as a message.
    fn write(&mut self, chunk: &ServoChunk) -> std::result::Result<(), String>;
}

/// A finished (or failed) streamed run: the report and the statistics it was made from.
#[derive(Clone, Debug)]
pub struct ServoOutcome {
    /// The summary.
    pub report: ServoReport,
    /// The histograms, timeline, counts and extremes, for figures.
    pub stats: ServoStats,
    /// The log's first error, when it failed (the run then stopped early).
    pub log_error: Option<String>,
    /// The error that ended the run early (a failed cycle, a path the simulated device cannot
    /// follow); the report and the log then hold the cycles before it.
    pub failure: Option<Error>,
}

/// A finished servo run with every cycle kept ([`run_servo`]): the report, every cycle, and the
/// per-cycle joint vectors and torques (row-major, `cycles × joint_count` and
/// `cycles × n_active`). Memory grows with the run: [`run_servo_logged`] streams instead.
#[derive(Clone, Debug)]
pub struct ServoRun {
    /// The summary.
    pub report: ServoReport,
    /// Every cycle, in order.
    pub cycles: Vec<ServoCycle>,
    /// The servo's joint vector after each cycle.
    pub q: Vec<f64>,
    /// The motor torques of each cycle.
    pub torques: Vec<f64>,
}

/// Readings of the simulated device for consecutive cycles.
struct Readings {
    first: usize,
    /// Encoder readings (`len × n_active`).
    actives: Vec<f64>,
    /// Where its handle was.
    points: Vec<Vector3<f64>>,
}

impl Readings {
    fn reserved(na: usize) -> Self {
        Self {
            first: 0,
            actives: Vec::with_capacity(READING_BLOCK * na),
            points: Vec::with_capacity(READING_BLOCK),
        }
    }
}

/// The simulated device: moves its handle along the trajectory (repeated over the run) with
/// the home handle axis (or the trajectory's), its encoder readings by warm-started inverse
/// kinematics.
struct Simulator<'a> {
    model: &'a DeviceModel,
    trajectory: &'a Trajectory,
    axis: Vector3<f64>,
    data: DeviceData,
    guess: Vec<f64>,
    rate_hz: f64,
    /// The joint vector at cycle 0 (the servo's start), once filled.
    start: Option<Vec<f64>>,
}

impl<'a> Simulator<'a> {
    fn new(model: &'a DeviceModel, trajectory: &'a Trajectory, rate_hz: f64) -> Result<Self> {
        let axis = match trajectory.start_axis() {
            Some(a) => a,
            None => model.home_axis()?.ok_or_else(|| Error::InvalidModel {
                reason: "the device has no home configuration to take the handle axis from".into(),
            })?,
        };
        Ok(Self {
            model,
            trajectory,
            axis,
            data: DeviceData::new(model),
            guess: model
                .home()
                .map_or_else(|| vec![0.0; model.joint_count()], <[f64]>::to_vec),
            rate_hz,
            start: None,
        })
    }

    /// Fills `block` with cycles `first .. first + count`. Errors: a point the device cannot
    /// reach, named with its time (the block then holds the cycles before it).
    fn fill(&mut self, block: &mut Readings, first: usize, count: usize) -> Result<()> {
        block.first = first;
        block.actives.clear();
        block.points.clear();
        let span = self.trajectory.duration();
        for i in first..first + count {
            let mut t = i as f64 / self.rate_hz;
            if span > 0.0 {
                t = self.trajectory.start() + t % span;
            }
            let (p, _) = self.trajectory.desired(t);
            let st = self
                .model
                .inverse_task_with(&mut self.data, &p, &self.axis, 0.0, Some(&self.guess))
                .map_err(|e| Error::InvalidArgument {
                    reason: format!(
                        "the simulated device cannot follow the path at t = {t:.4} s ({e})"
                    ),
                })?;
            block.actives.extend(self.model.active_values(&st.q)?);
            block.points.push(p);
            if i == 0 {
                self.start = Some(st.q.clone());
            }
            self.guess = st.q;
        }
        Ok(())
    }
}

/// Waits until `deadline` as `wait` says.
fn wait_until(deadline: Instant, wait: Wait) {
    const SPIN: Duration = Duration::from_micros(200);
    let now = Instant::now();
    if now >= deadline {
        return;
    }
    match wait {
        Wait::Sleep => std::thread::sleep(deadline - now),
        Wait::Spin => {}
        Wait::Hybrid => {
            if deadline - now > SPIN {
                std::thread::sleep(deadline - now - SPIN);
            }
        }
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// What a running servo loop shows to other threads ([`run_servo_with`]): the cycles done and
/// the latest configuration. The loop only ever *tries* the lock (and skips the copy when a
/// reader holds it), so watching never delays a cycle; the copy reuses the slot's memory.
#[derive(Debug, Default)]
pub struct ServoMonitor {
    /// Cycles done so far.
    pub cycles: std::sync::atomic::AtomicUsize,
    latest: std::sync::Mutex<Vec<f64>>,
}

impl ServoMonitor {
    /// A monitor for a device of `joints` joints (the slot's memory reserved up front, so the
    /// loop's copies never allocate).
    #[must_use]
    pub fn new(joints: usize) -> Self {
        Self {
            cycles: std::sync::atomic::AtomicUsize::new(0),
            latest: std::sync::Mutex::new(Vec::with_capacity(joints)),
        }
    }

    /// The latest configuration (concatenated joints; empty before the first cycle).
    #[must_use]
    pub fn latest(&self) -> Vec<f64> {
        self.latest.lock().map(|q| q.clone()).unwrap_or_default()
    }

    fn offer(&self, q: &[f64]) {
        if let Ok(mut slot) = self.latest.try_lock() {
            slot.clear();
            slot.extend_from_slice(q);
        }
    }
}

/// Runs the servo loop (see the [module docs](super)) keeping every cycle; `stop` ends it early
/// (Ctrl-C). Errors: bad options or scene, a path the simulated device cannot follow, a failed
/// cycle.
pub fn run_servo(
    model: &DeviceModel,
    trajectory: &Trajectory,
    scene: HapticScene,
    options: ServoLoopOptions,
    stop: &AtomicBool,
) -> Result<ServoRun> {
    run_servo_with(model, trajectory, scene, options, stop, None)
}

/// Every chunk kept, for [`run_servo_with`].
struct Keep {
    cycles: Vec<ServoCycle>,
    q: Vec<f64>,
    torques: Vec<f64>,
}

impl ServoLog for Keep {
    fn write(&mut self, chunk: &ServoChunk) -> std::result::Result<(), String> {
        self.cycles.extend_from_slice(&chunk.cycles);
        self.q.extend_from_slice(&chunk.q);
        self.torques.extend_from_slice(&chunk.torques);
        Ok(())
    }
}

/// [`run_servo`] reporting to `monitor` each cycle (a relaxed store and a lock *tried*, nothing
/// that could delay a cycle): a progress bar or a live view reads it from another thread.
/// Errors: as [`run_servo`]; a failed cycle ends the run with its error.
pub fn run_servo_with(
    model: &DeviceModel,
    trajectory: &Trajectory,
    scene: HapticScene,
    options: ServoLoopOptions,
    stop: &AtomicBool,
    monitor: Option<&ServoMonitor>,
) -> Result<ServoRun> {
    let mut keep = Keep {
        cycles: Vec::new(),
        q: Vec::new(),
        torques: Vec::new(),
    };
    let out = run_servo_logged(model, trajectory, scene, options, stop, monitor, &mut keep)?;
    if let Some(e) = out.failure {
        return Err(e);
    }
    Ok(ServoRun {
        report: out.report,
        cycles: keep.cycles,
        q: keep.q,
        torques: keep.torques,
    })
}

/// Checks a run's options; the number of cycles.
fn cycles_of(options: &ServoLoopOptions) -> Result<usize> {
    if !(options.rate_hz.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&options.rate_hz)) {
        return Err(Error::InvalidArgument {
            reason: format!(
                "rate must be in [{MIN_RATE_HZ:e}, {MAX_RATE_HZ:e}] Hz, got {:e}",
                options.rate_hz
            ),
        });
    }
    if !(options.duration.is_finite() && options.duration > 0.0) {
        return Err(Error::InvalidArgument {
            reason: format!(
                "duration must be positive, got {} s",
                crate::Num(options.duration)
            ),
        });
    }
    let cycles_f = (options.duration * options.rate_hz).round();
    if cycles_f > MAX_CYCLES {
        return Err(Error::InvalidArgument {
            reason: format!("{cycles_f:.0} cycles: at most 1e7 (shorten the duration)"),
        });
    }
    Ok((cycles_f as usize).max(1))
}

/// The loop's ends of its two pools: readings from the simulator, chunks to and from the log.
struct Pipes {
    ready: Receiver<Result<Readings>>,
    spent: SyncSender<Readings>,
    full: SyncSender<ServoChunk>,
    free: Receiver<ServoChunk>,
}

/// How the loop ended.
struct LoopEnd {
    interrupted: bool,
    failure: Option<Error>,
    wall: Duration,
    waited: Duration,
    unlogged: usize,
}

impl Pipes {
    /// Hands `chunk` to the log and gives the loop an empty one starting at cycle `next`. With
    /// no empty chunk free, `wait` waits for one (the time added to `waited`); otherwise the
    /// chunk's cycles are dropped and counted in `unlogged`. `false`: the log has closed.
    fn hand_off(
        &self,
        chunk: &mut ServoChunk,
        next: usize,
        wait: bool,
        waited: &mut Duration,
        unlogged: &mut usize,
    ) -> bool {
        let fresh = match self.free.try_recv() {
            Ok(c) => c,
            Err(TryRecvError::Disconnected) => return false,
            Err(TryRecvError::Empty) if wait => {
                let w0 = Instant::now();
                let c = self.free.recv();
                *waited += w0.elapsed();
                match c {
                    Ok(c) => c,
                    Err(_) => return false,
                }
            }
            Err(TryRecvError::Empty) => {
                *unlogged += chunk.len();
                chunk.restart(next);
                return true;
            }
        };
        let mut fresh = fresh;
        fresh.restart(next);
        let full = std::mem::replace(chunk, fresh);
        self.full.send(full).is_ok()
    }

    /// The next block of readings (waiting for the simulator if it is behind; the time added to
    /// `waited`), the spent one given back.
    fn next_block(&self, block: &mut Readings, waited: &mut Duration) -> Result<()> {
        let next = match self.ready.try_recv() {
            Ok(b) => b,
            Err(_) => {
                let w0 = Instant::now();
                let b = self.ready.recv();
                *waited += w0.elapsed();
                b.map_err(|_| Error::InvalidArgument {
                    reason: "the simulated device stopped".into(),
                })?
            }
        }?;
        let spent = std::mem::replace(block, next);
        let _ = self.spent.try_send(spent);
        Ok(())
    }
}

/// The loop over `n` cycles from the first block of readings.
#[allow(clippy::too_many_arguments)]
fn servo_loop(
    servo: &mut Servo,
    scene: &HapticScene,
    options: &ServoLoopOptions,
    n: usize,
    mut block: Readings,
    pipes: &Pipes,
    stats: &mut ServoStats,
    stop: &AtomicBool,
    monitor: Option<&ServoMonitor>,
) -> LoopEnd {
    let na = servo.model().active_joints().len();
    let nq = servo.model().joint_count();
    let mut chunk = ServoChunk::reserved(nq, na);
    // In range by the checks (a period of at most 1000 s), so neither this nor the deadlines
    // below can overflow.
    let period = Duration::from_secs_f64(1.0 / options.rate_hz);
    let handoff = Duration::from_secs_f64(HANDOFF_SECONDS);
    let mut end = LoopEnd {
        interrupted: false,
        failure: None,
        wall: Duration::ZERO,
        waited: Duration::ZERO,
        unlogged: 0,
    };
    let mut log_open = true;
    let t0 = Instant::now();
    let mut chunk_start = t0;
    for i in 0..n {
        if stop.load(Ordering::Relaxed) {
            end.interrupted = true;
            break;
        }
        if i == block.first + block.points.len()
            && let Err(e) = pipes.next_block(&mut block, &mut end.waited)
        {
            end.failure = Some(e);
            break;
        }
        let j = i - block.first;
        let deadline = t0.checked_add(period.mul_f64(i as f64)).unwrap_or(t0);
        if !options.unthrottled {
            wait_until(deadline, options.wait);
        }
        let begin = Instant::now();
        let mut force = Vector3::zeros();
        let step = servo.step_with(&block.actives[j * na..(j + 1) * na], |h: &Se3| {
            let w = scene.wrench(h.translation());
            force = w.force;
            w
        });
        let step = match step {
            Ok(s) => s,
            Err(e) => {
                end.failure = Some(e);
                break;
            }
        };
        let stamp = Instant::now();
        let x = *step.handle_pose.translation();
        let cycle = ServoCycle {
            t: i as f64 / options.rate_hz,
            compute_ns: u64::try_from((stamp - begin).as_nanos()).unwrap_or(u64::MAX),
            lateness_ns: if options.unthrottled {
                0
            } else {
                u64::try_from(begin.saturating_duration_since(deadline).as_nanos())
                    .unwrap_or(u64::MAX)
            },
            missed: !options.unthrottled && deadline.checked_add(period).is_none_or(|d| stamp > d),
            iterations: step.iterations,
            x,
            x_device: block.points[j],
            force,
            in_contact: scene.penetration(&x) > 0.0,
            closure_residual: step.closure_residual,
        };
        stats.record(&cycle);
        chunk.cycles.push(cycle);
        chunk.q.extend_from_slice(servo.q());
        chunk.torques.extend_from_slice(servo.torques());
        if let Some(m) = monitor {
            m.offer(servo.q());
            m.cycles.store(i + 1, Ordering::Relaxed);
        }
        if chunk.len() == CHUNK_CYCLES || stamp - chunk_start >= handoff {
            chunk_start = stamp;
            if !pipes.hand_off(
                &mut chunk,
                i + 1,
                options.unthrottled,
                &mut end.waited,
                &mut end.unlogged,
            ) {
                log_open = false;
                break;
            }
        }
    }
    end.wall = t0.elapsed();
    if log_open && !chunk.is_empty() {
        // The loop is over: waiting for room costs no cycle now.
        let next = chunk.first + chunk.len();
        let mut after = Duration::ZERO;
        pipes.hand_off(&mut chunk, next, true, &mut after, &mut end.unlogged);
    }
    end
}

/// Runs the servo loop (see the [module docs](super)) with its cycles streamed to `log` from
/// a thread of its own and the report accumulated as it goes, in memory that does not grow
/// with the run; `stop` ends it early (Ctrl-C), `monitor` shows it to other threads.
///
/// A failed cycle or a path the simulated device cannot follow part-way ends the run with the
/// cycles before it logged and reported, and the error in [`ServoOutcome::failure`]; a failing
/// log ends it with [`ServoOutcome::log_error`].
///
/// # Errors
/// Bad options or scene, a device without a home, a start the simulated device cannot reach
/// (all before the loop starts).
pub fn run_servo_logged(
    model: &DeviceModel,
    trajectory: &Trajectory,
    scene: HapticScene,
    options: ServoLoopOptions,
    stop: &AtomicBool,
    monitor: Option<&ServoMonitor>,
    log: &mut dyn ServoLog,
) -> Result<ServoOutcome> {
    let scene = scene.validated()?;
    let mut n = cycles_of(&options)?;
    trajectory.validate()?;
    let (na, nq) = (model.active_joints().len(), model.joint_count());
    let mut sim = Simulator::new(model, trajectory, options.rate_hz)?;
    let mut first = Readings::reserved(na);
    // A failure within the first block: an error when not even the first cycle is reachable,
    // else the cycles before it run and the run ends with it.
    let mut early = None;
    if let Err(e) = sim.fill(&mut first, 0, READING_BLOCK.min(n)) {
        if first.points.is_empty() {
            return Err(e);
        }
        n = first.points.len();
        early = Some(e);
    }
    let start = sim.start.take().ok_or_else(|| Error::InvalidArgument {
        reason: "the simulated device gave no first reading".into(),
    })?;
    let mut servo = Servo::new(model.clone(), Some(&start))?;
    servo.set_squeeze(std::slice::from_ref(&options.squeeze))?;
    let mut stats = ServoStats::new(n);

    let (ready_tx, ready) = sync_channel::<Result<Readings>>(READING_BLOCKS);
    let (spent, spent_rx) = sync_channel::<Readings>(READING_BLOCKS);
    for _ in 1..READING_BLOCKS {
        let _ = spent.try_send(Readings::reserved(na));
    }
    let (full, full_rx) = sync_channel::<ServoChunk>(LOG_CHUNKS);
    let (free_tx, free) = sync_channel::<ServoChunk>(LOG_CHUNKS);
    for _ in 1..LOG_CHUNKS {
        let _ = free_tx.try_send(ServoChunk::reserved(nq, na));
    }
    let pipes = Pipes {
        ready,
        spent,
        full,
        free,
    };
    let first_len = first.points.len();
    let (end, log_error) = std::thread::scope(|scope| {
        scope.spawn(move || {
            let mut next = first_len;
            while next < n {
                let Ok(mut block) = spent_rx.recv() else {
                    return;
                };
                let count = READING_BLOCK.min(n - next);
                if let Err(e) = sim.fill(&mut block, next, count) {
                    // The readings before the failure still run, then the error ends the loop.
                    if !block.points.is_empty() {
                        let _ = ready_tx.send(Ok(block));
                    }
                    let _ = ready_tx.send(Err(e));
                    return;
                }
                if ready_tx.send(Ok(block)).is_err() {
                    return;
                }
                next += count;
            }
        });
        let logger = scope.spawn(move || {
            for chunk in full_rx {
                if let Err(e) = log.write(&chunk) {
                    return Some(e);
                }
                let _ = free_tx.try_send(chunk);
            }
            None
        });
        let mut end = servo_loop(
            &mut servo, &scene, &options, n, first, &pipes, &mut stats, stop, monitor,
        );
        if end.failure.is_none() && !end.interrupted && stats.cycles == n {
            end.failure = early;
        }
        // Closing the pipes ends both threads: the logger once it has written what it holds.
        drop(pipes);
        let log_error = logger
            .join()
            .unwrap_or_else(|_| Some("the logging thread panicked".into()));
        (end, log_error)
    });
    let ran = stats.cycles;
    let own = end.wall.saturating_sub(end.waited).as_secs_f64();
    let wall = end.wall.as_secs_f64();
    let achieved = match (options.unthrottled, own > 0.0, wall > 0.0) {
        (true, true, _) => ran as f64 / own,
        (false, _, true) => ran as f64 / wall,
        _ => 0.0,
    };
    let compute_us = stats.compute.stats();
    let report = ServoReport {
        device: model.name().to_string(),
        options,
        scene,
        cycles: ran,
        compute_us,
        lateness_us: stats.lateness.stats(),
        deadline_misses: stats.deadline_misses,
        achieved_rate_hz: achieved,
        sustainable_rate_hz: if options.unthrottled {
            achieved
        } else if compute_us.p99 > 0.0 {
            1e6 / compute_us.p99
        } else {
            0.0
        },
        max_iterations: stats.max_iterations,
        max_closure_residual: stats.max_closure_residual,
        max_pose_error: stats.max_pose_error,
        contact_cycles: stats.contact_cycles,
        max_force: stats.max_force,
        interrupted: end.interrupted,
        wall_time_s: wall,
        rig_wait_s: end.waited.as_secs_f64(),
        unlogged_cycles: end.unlogged,
    };
    Ok(ServoOutcome {
        report,
        stats,
        log_error,
        failure: end.failure,
    })
}
