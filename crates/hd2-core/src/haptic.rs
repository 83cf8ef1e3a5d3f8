//! A fixed-rate haptic servo loop against a simulated device: the workflow behind `hd2 servo`.
//!
//! The simulated device moves its handle along a [`Trajectory`] (the paper's path by default):
//! before the loop, the device's inverse kinematics gives the motor angles its encoders would
//! read at every cycle (the simulator's work, not timed). The loop then runs
//! [`Servo::step_with`] once per period — closed-chain FK from those motor angles, the
//! rendered wrench at the pose just found ([`HapticScene`]: a virtual wall and a spring), the
//! device Jacobian and the motor torques — and times each cycle's compute, how late each cycle
//! started (jitter) and whether it finished past its deadline (a miss). Waiting for a deadline
//! sleeps, spins, or sleeps then spins ([`Wait`]). Unthrottled, cycles run back to back and the
//! report gives the highest sustainable rate.
//!
//! The loop itself does not allocate: every record goes into storage reserved before it starts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nalgebra::Vector3;

use crate::device::{DeviceData, DeviceModel, Servo};
use crate::error::{Error, Result};
use crate::lie::{Se3, Wrench};
use crate::track::Trajectory;

/// The virtual environment rendered at the handle point: a one-sided wall (a plane the handle
/// may not enter, pushing back along its normal with `wall_stiffness` per metre of
/// penetration) and a spring to an anchor point.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HapticScene {
    /// A point of the wall plane (m, world).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub wall_point: Vector3<f64>,
    /// The wall's unit normal, pointing to the free side.
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub wall_normal: Vector3<f64>,
    /// Wall stiffness (N/m).
    pub wall_stiffness: f64,
    /// The spring's anchor (m, world).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub spring_anchor: Vector3<f64>,
    /// Spring stiffness (N/m).
    pub spring_stiffness: f64,
}

impl HapticScene {
    /// Checks the scene: finite values, a non-zero normal (normalised here), non-negative
    /// stiffnesses.
    ///
    /// Errors: a non-finite entry, a zero wall normal, a stiffness outside
    /// `[0, MAX_STIFFNESS]`.
    pub fn validated(mut self) -> Result<Self> {
        let finite = self
            .wall_point
            .iter()
            .chain(self.wall_normal.iter())
            .chain(self.spring_anchor.iter())
            .chain([self.wall_stiffness, self.spring_stiffness].iter())
            .all(|x| x.is_finite());
        if !finite {
            return Err(Error::NotFinite {
                what: "haptic scene",
            });
        }
        self.wall_normal =
            crate::lie::unit_direction(&self.wall_normal).ok_or(Error::ZeroVector {
                what: "wall normal",
            })?;
        let stiff = 0.0..=MAX_STIFFNESS;
        if !(stiff.contains(&self.wall_stiffness) && stiff.contains(&self.spring_stiffness)) {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "stiffnesses must be in [0, {MAX_STIFFNESS:e}] N/m, got wall {:e} and spring {:e} N/m",
                    self.wall_stiffness, self.spring_stiffness
                ),
            });
        }
        Ok(self)
    }

    /// How far `p` is inside the wall (m; 0 on the free side).
    #[must_use]
    pub fn penetration(&self, p: &Vector3<f64>) -> f64 {
        (-(p - self.wall_point).dot(&self.wall_normal)).max(0.0)
    }

    /// The force on the handle at `p`: `k_w · depth · n + k_s (anchor − p)`, as a wrench at the
    /// handle point (no moment).
    #[must_use]
    pub fn wrench(&self, p: &Vector3<f64>) -> Wrench {
        let f = self.wall_normal * (self.wall_stiffness * self.penetration(p))
            + (self.spring_anchor - p) * self.spring_stiffness;
        Wrench::new(Vector3::zeros(), f)
    }
}

/// How the loop waits for each cycle's start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wait {
    /// `thread::sleep` to the deadline (the scheduler's wake-up latency is the jitter).
    Sleep,
    /// Busy-wait to the deadline (the default: least jitter and warm caches, as a haptic
    /// servo thread given its own core runs; one core fully used).
    Spin,
    /// Sleep to 200 µs before the deadline, then spin (frees the core between cycles; on a
    /// virtual machine a sleeping thread wakes with cold caches and is descheduled more).
    Hybrid,
}

crate::names::named_enum!(Wait, "wait", {
    Sleep => "sleep",
    Spin => "spin",
    Hybrid => "hybrid",
});

/// The stiffest wall or spring a scene may render (N/m): 1e7, a thousand times what haptic
/// devices render (a few kN/m); beyond it the torques are no longer a device's.
pub const MAX_STIFFNESS: f64 = 1e7;

/// The slowest servo rate accepted (Hz): a period of at most 1000 s, so that no deadline
/// arithmetic can overflow (`--rate 1e-19` once panicked adding the period to an instant).
pub const MIN_RATE_HZ: f64 = 1e-3;

/// The fastest servo rate accepted (Hz).
pub const MAX_RATE_HZ: f64 = 1e6;

/// Settings of a servo run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ServoLoopOptions {
    /// Cycle rate (Hz).
    pub rate_hz: f64,
    /// Run length (s); the trajectory repeats or holds its end past its own duration.
    pub duration: f64,
    /// How to wait for each deadline.
    pub wait: Wait,
    /// Cycles back to back, no waiting: measures the highest sustainable rate.
    pub unthrottled: bool,
    /// The internal squeeze added to every cycle's torques (N).
    pub squeeze: f64,
}

impl Default for ServoLoopOptions {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            duration: 10.0,
            wait: Wait::Spin,
            unthrottled: false,
            squeeze: 0.0,
        }
    }
}

/// One cycle's record.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ServoCycle {
    /// Scheduled start (s from the loop's start).
    pub t: f64,
    /// The cycle's compute: FK, wrench, Jacobian, torques (ns).
    pub compute_ns: u64,
    /// How late the cycle started after its deadline (ns; the jitter).
    pub lateness_ns: u64,
    /// The cycle finished after the next cycle's deadline.
    pub missed: bool,
    /// Newton iterations of the closed-chain FK.
    pub iterations: usize,
    /// Handle point from the closed-chain FK (m).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub x: Vector3<f64>,
    /// Where the simulated device's handle was (m).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub x_device: Vector3<f64>,
    /// The rendered force (N).
    #[serde(serialize_with = "crate::serialize::vector3")]
    pub force: Vector3<f64>,
    /// The handle is inside the wall.
    pub in_contact: bool,
    /// Closure error left (rad, m).
    pub closure_residual: f64,
}

/// Distribution of a per-cycle time (µs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LatencyStats {
    /// Mean (µs).
    pub mean: f64,
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// Largest (µs).
    pub max: f64,
}

impl LatencyStats {
    /// The statistics of `ns` (nanoseconds); zeros for no samples.
    #[must_use]
    pub fn of(ns: &[u64]) -> Self {
        if ns.is_empty() {
            return Self {
                mean: 0.0,
                p50: 0.0,
                p99: 0.0,
                max: 0.0,
            };
        }
        let mut v = ns.to_vec();
        v.sort_unstable();
        let us = |x: u64| x as f64 / 1e3;
        let at = |q: f64| us(v[((v.len() - 1) as f64 * q).round() as usize]);
        Self {
            mean: v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64 / 1e3,
            p50: at(0.5),
            p99: at(0.99),
            max: us(v[v.len() - 1]),
        }
    }
}

/// What a servo run reports (`summary.json` of `hd2 servo`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ServoReport {
    /// Device name.
    pub device: String,
    /// The run's settings.
    pub options: ServoLoopOptions,
    /// The rendered scene.
    pub scene: HapticScene,
    /// Cycles run.
    pub cycles: usize,
    /// Compute per cycle (µs).
    pub compute_us: LatencyStats,
    /// Start lateness per cycle (µs): the jitter. Zero when unthrottled.
    pub lateness_us: LatencyStats,
    /// Cycles that finished after their deadline (throttled runs).
    pub deadline_misses: usize,
    /// Cycles actually run per second of wall time.
    pub achieved_rate_hz: f64,
    /// Unthrottled: the rate the loop sustains (cycles per second back to back); throttled:
    /// `1 / p99 compute`, the rate the compute alone would allow.
    pub sustainable_rate_hz: f64,
    /// Most Newton iterations in a cycle.
    pub max_iterations: usize,
    /// Largest closure error left (rad, m).
    pub max_closure_residual: f64,
    /// Largest distance between the servo's handle point and the simulated device's (m): the
    /// FK is right.
    pub max_pose_error: f64,
    /// Cycles with the handle inside the wall.
    pub contact_cycles: usize,
    /// Largest rendered force (N).
    pub max_force: f64,
    /// The run was stopped early (Ctrl-C).
    pub interrupted: bool,
    /// Wall time of the loop (s).
    pub wall_time_s: f64,
}

/// A finished servo run: the report, every cycle, and the per-cycle joint vectors and torques
/// (row-major, `cycles × joint_count` and `cycles × n_active`).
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

/// What [`simulate_device`] returns: encoder readings, handle points, start configuration.
type SimulatedDevice = (Vec<f64>, Vec<Vector3<f64>>, Vec<f64>);

/// The encoder readings of the simulated device along `trajectory` at `rate_hz` for
/// `duration` s (`cycles × n_active`, row-major), its handle points, and the joint vector to
/// start from, by warm-started inverse kinematics with the home handle axis (or the
/// trajectory's). Errors: a point the device cannot reach.
fn simulate_device(
    model: &DeviceModel,
    trajectory: &Trajectory,
    cycles: usize,
    rate_hz: f64,
) -> Result<SimulatedDevice> {
    let axis = match trajectory.start_axis() {
        Some(a) => a,
        None => model.home_axis()?.ok_or_else(|| Error::InvalidModel {
            reason: "the device has no home configuration to take the handle axis from".into(),
        })?,
    };
    let na = model.active_joints().len();
    let mut data = DeviceData::new(model);
    let mut guess = model
        .home()
        .map_or_else(|| vec![0.0; model.joint_count()], <[f64]>::to_vec);
    let mut actives = Vec::with_capacity(cycles * na);
    let mut points = Vec::with_capacity(cycles);
    let mut start = None;
    let span = trajectory.duration();
    for i in 0..cycles {
        let mut t = i as f64 / rate_hz;
        if span > 0.0 {
            t = trajectory.start() + t % span;
        }
        let (p, _) = trajectory.desired(t);
        let st = model
            .inverse_task_with(&mut data, &p, &axis, 0.0, Some(&guess))
            .map_err(|e| Error::InvalidArgument {
                reason: format!(
                    "the simulated device cannot follow the path at t = {t:.4} s ({e})"
                ),
            })?;
        actives.extend(model.active_values(&st.q)?);
        points.push(p);
        if start.is_none() {
            start = Some(st.q.clone());
        }
        guess = st.q;
    }
    Ok((actives, points, start.unwrap_or(guess)))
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

/// Runs the servo loop (see the [module docs](self)); `stop` ends it early (Ctrl-C).
/// Errors: bad options or scene, a path the simulated device cannot follow, a failed cycle.
pub fn run_servo(
    model: &DeviceModel,
    trajectory: &Trajectory,
    scene: HapticScene,
    options: ServoLoopOptions,
    stop: &AtomicBool,
) -> Result<ServoRun> {
    run_servo_with(model, trajectory, scene, options, stop, None)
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

/// [`run_servo`] reporting to `monitor` each cycle (a relaxed store and a lock *tried*, nothing
/// that could delay a cycle): a progress bar or a live view reads it from another thread.
pub fn run_servo_with(
    model: &DeviceModel,
    trajectory: &Trajectory,
    scene: HapticScene,
    options: ServoLoopOptions,
    stop: &AtomicBool,
    monitor: Option<&ServoMonitor>,
) -> Result<ServoRun> {
    let scene = scene.validated()?;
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
            reason: format!("duration must be positive, got {} s", options.duration),
        });
    }
    let cycles_f = (options.duration * options.rate_hz).round();
    if cycles_f > 1e7 {
        return Err(Error::InvalidArgument {
            reason: format!("{cycles_f:.0} cycles: at most 1e7 (shorten the duration)"),
        });
    }
    let n = (cycles_f as usize).max(1);
    trajectory.validate()?;
    let (actives, points, start) = simulate_device(model, trajectory, n, options.rate_hz)?;
    let mut servo = Servo::new(model.clone(), Some(&start))?;
    servo.set_squeeze(std::slice::from_ref(&options.squeeze))?;
    let (na, nq) = (model.active_joints().len(), model.joint_count());
    let mut cycles = Vec::with_capacity(n);
    let mut q_log = Vec::with_capacity(n * nq);
    let mut tau_log = Vec::with_capacity(n * na);
    // In range by the check above (a period of at most 1000 s), so neither this nor the
    // deadlines below can overflow.
    let period = Duration::from_secs_f64(1.0 / options.rate_hz);
    let mut interrupted = false;
    let t0 = Instant::now();
    for i in 0..n {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let deadline = t0.checked_add(period.mul_f64(i as f64)).unwrap_or(t0);
        if !options.unthrottled {
            wait_until(deadline, options.wait);
        }
        let begin = Instant::now();
        let mut force = Vector3::zeros();
        let step = servo.step_with(&actives[i * na..(i + 1) * na], |h: &Se3| {
            let w = scene.wrench(h.translation());
            force = w.force;
            w
        })?;
        let end = Instant::now();
        let x = *step.handle_pose.translation();
        cycles.push(ServoCycle {
            t: i as f64 / options.rate_hz,
            compute_ns: u64::try_from((end - begin).as_nanos()).unwrap_or(u64::MAX),
            lateness_ns: if options.unthrottled {
                0
            } else {
                u64::try_from(begin.saturating_duration_since(deadline).as_nanos())
                    .unwrap_or(u64::MAX)
            },
            missed: !options.unthrottled && deadline.checked_add(period).is_none_or(|d| end > d),
            iterations: step.iterations,
            x,
            x_device: points[i],
            force,
            in_contact: scene.penetration(&x) > 0.0,
            closure_residual: step.closure_residual,
        });
        q_log.extend_from_slice(servo.q());
        tau_log.extend_from_slice(servo.torques());
        if let Some(m) = monitor {
            m.offer(servo.q());
            m.cycles.store(i + 1, Ordering::Relaxed);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let compute: Vec<u64> = cycles.iter().map(|c| c.compute_ns).collect();
    let lateness: Vec<u64> = cycles.iter().map(|c| c.lateness_ns).collect();
    let compute_us = LatencyStats::of(&compute);
    let ran = cycles.len();
    let achieved = if wall > 0.0 { ran as f64 / wall } else { 0.0 };
    let report = ServoReport {
        device: model.name().to_string(),
        options,
        scene,
        cycles: ran,
        compute_us,
        lateness_us: LatencyStats::of(&lateness),
        deadline_misses: cycles.iter().filter(|c| c.missed).count(),
        achieved_rate_hz: achieved,
        sustainable_rate_hz: if options.unthrottled {
            achieved
        } else if compute_us.p99 > 0.0 {
            1e6 / compute_us.p99
        } else {
            0.0
        },
        max_iterations: cycles.iter().map(|c| c.iterations).max().unwrap_or(0),
        max_closure_residual: cycles
            .iter()
            .map(|c| c.closure_residual)
            .fold(0.0, f64::max),
        max_pose_error: cycles
            .iter()
            .map(|c| (c.x - c.x_device).norm())
            .fold(0.0, f64::max),
        contact_cycles: cycles.iter().filter(|c| c.in_contact).count(),
        max_force: cycles.iter().map(|c| c.force.norm()).fold(0.0, f64::max),
        interrupted,
        wall_time_s: wall,
    };
    Ok(ServoRun {
        report,
        cycles,
        q: q_log,
        torques: tau_log,
    })
}
