//! Task-space trajectory tracking (paper Section 5.1): a desired handle path, a resolved-rate
//! controller on the active joints, fixed-step integration of every joint, and the loop-closure
//! errors measured from both arms' forward kinematics.
//!
//! # Why the paper's Eq. 23 fails, and the admissible law
//!
//! Eq. 23 resolves the handle velocity with the minimum-norm pseudo-inverse of the 3 × 6
//! `J_v` (rows 4–6 of `J_T`, Eq. 22). Those rates are not *admissible* (`c θ̇_a ≠ 0`): no
//! passive motion closes the loop for them, so the loop opens at first order whatever the
//! step, while arm A's point still tracks. The [`Controller::Admissible`] law restricts the
//! rates to the admissible basis `N`: `θ̇_a = N (J_v N)⁺ (ẋ_d + K (x_d − x))`; then the loop
//! error is pure integration error, and an optional Newton projection back onto the closure
//! manifold holds it at round-off. Passive rates are `S θ̇_a` in both cases; the eliminated
//! gauge joints stay frozen.
//!
//! Near singular configurations both laws switch to a damped least-squares inverse (with a
//! warning that records the time), so no rate is ever NaN.

mod options;
mod record;
mod run;
mod stepper;
mod summary;
mod trajectory;

pub use options::{Controller, Integrator, LOOP_OPEN_FRACTION, TrackOptions, TrackWarning};
pub use record::StepRecord;
pub use run::{
    LOG_BYTES_PER_STEP, TrackEnd, TrackHolding, TrackObserver, TrackPlan, TrackRun, track,
};
pub use stepper::{MAX_STEPS, Simulation};
pub use summary::{Keep, TrackResult, TrackSummary, TrackTotals};
pub use trajectory::{Trajectory, TrajectoryKind};
