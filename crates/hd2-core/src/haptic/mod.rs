//! A fixed-rate haptic servo loop against a simulated device: the workflow behind `hd2 servo`.
//!
//! The simulated device moves its handle along a [`Trajectory`] (the paper's path by default):
//! a thread of its own (the simulator, not timed) runs the device's inverse kinematics a block
//! of cycles ahead and hands the loop the motor angles its encoders would read. The loop runs
//! [`Servo::step_with`] once per period — closed-chain FK from those motor angles, the
//! rendered wrench at the pose just found ([`HapticScene`]: a virtual wall and a spring), the
//! device Jacobian and the motor torques — and times each cycle's compute, how late each cycle
//! started (jitter) and whether it finished past its deadline (a miss). Waiting for a deadline
//! sleeps, spins, or sleeps then spins ([`Wait`]). Unthrottled, cycles run back to back and the
//! report gives the highest sustainable rate.
//!
//! **Bounded memory, streamed log** ([`run_servo_logged`]): the loop accumulates the report as
//! it goes ([`ServoStats`]: latency histograms, counts and extremes in fixed memory) and hands
//! its cycles in chunks to a logging thread ([`ServoLog`]), at the latest every
//! [`HANDOFF_SECONDS`] of wall time. A throttled loop never waits for its log: a chunk the logger
//! has no room for is counted in [`ServoReport::unlogged_cycles`], not held. The run's memory is
//! the same for ten cycles and for ten million. [`run_servo`] keeps every cycle (tests, small
//! runs).
//!
//! The loop itself does not allocate: every record goes into storage reserved before it starts.

use nalgebra::Vector3;

#[cfg(doc)]
use crate::device::Servo;
use crate::error::{Error, Result};
use crate::lie::Wrench;
#[cfg(doc)]
use crate::track::Trajectory;

mod run;
mod timing;

pub use run::{
    CHUNK_CYCLES, HANDOFF_SECONDS, LOG_CHUNKS, MAX_CYCLES, ServoChunk, ServoLog, ServoMonitor,
    ServoOutcome, ServoRun, run_servo, run_servo_logged, run_servo_with,
};
pub use timing::{LatencyHistogram, LatencyStats, ServoStats, TimeEnvelope, TimeEnvelopeBin};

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
    /// Cycles actually run per second of wall time (unthrottled: of the loop's own time, the
    /// waits for the simulator or the log left out).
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
    /// Time the loop waited for the simulated device's readings, or (unthrottled) for room in
    /// its log (s): 0 unless the rig, not the servo, was the bottleneck.
    pub rig_wait_s: f64,
    /// Cycles run but not logged: a throttled loop never waits for its log, and a chunk the
    /// logging thread had no room for is dropped and counted here (0 unless the disk fell
    /// behind by [`LOG_CHUNKS`] chunks).
    pub unlogged_cycles: usize,
}
