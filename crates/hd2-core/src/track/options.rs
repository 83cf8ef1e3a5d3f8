//! How a run is set up: the controller law, the integrator, the options and the warnings.

/// How active rates are resolved from the desired handle velocity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// `θ̇_a = N (J_v N)⁺ (ẋ_d + K (x_d − x))`: admissible rates only (the default).
    Admissible,
    /// Paper Eq. 23 literally: `θ̇_a = J_v⁺ (ẋ_d + K (x_d − x))` with the 3 × 6 `J_v`.
    Paper,
}

crate::names::named_enum!(Controller, "controller", {
    Admissible => "admissible",
    Paper => "paper",
});

/// Fixed-step integrator of the joint ODE `q̇ = [θ̇_a; S θ̇_a]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta (the default).
    Rk4,
    /// Forward Euler.
    Euler,
}

crate::names::named_enum!(Integrator, "integrator", {
    Rk4 => "rk4",
    Euler => "euler",
});

/// Settings of a tracking run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackOptions {
    /// The control law.
    pub controller: Controller,
    /// The integrator.
    pub integrator: Integrator,
    /// Step (s); default 1 ms, a haptic servo period.
    pub dt: f64,
    /// Position gain `K` (1/s); default 10.
    pub gain: f64,
    /// Newton projection back onto the closure manifold after each step; `None`: on for
    /// `Admissible`, off for `Paper` (projection on top of Eq. 23 fights the controller).
    pub project: Option<bool>,
    /// Start offset along world z, in paper units for the paper path and metres otherwise;
    /// `None`: 0.25 paper units for the paper path (as in the paper), 0 otherwise.
    pub start_offset: Option<f64>,
    /// Damped least squares starts when `σ_min(J_v N) / L` falls below this (default 1e-3).
    pub damping_threshold: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            controller: Controller::Admissible,
            integrator: Integrator::Rk4,
            dt: 1e-3,
            gain: 10.0,
            project: None,
            start_offset: None,
            damping_threshold: 1e-3,
        }
    }
}

impl TrackOptions {
    /// Whether projection is on, resolving the default.
    #[must_use]
    pub fn projects(&self) -> bool {
        self.project
            .unwrap_or(self.controller == Controller::Admissible)
    }

    /// The settings as text, the one key list a log's metadata records: `controller`,
    /// `integrator`, `dt`, `gain`, `project` (resolved).
    #[must_use]
    pub fn metadata(&self) -> std::collections::BTreeMap<String, String> {
        [
            ("controller", self.controller.to_string()),
            ("integrator", self.integrator.to_string()),
            ("dt", self.dt.to_string()),
            ("gain", self.gain.to_string()),
            ("project", self.projects().to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// "The loop opened": a closure error (midpoint or attachment distance) over this fraction of
/// the handle length, both for the run's warning and for [`TrackSummary::loop_opened`](super::TrackSummary::loop_opened).
pub const LOOP_OPEN_FRACTION: f64 = 0.01;

/// A warning raised during the run, with the time it happened.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackWarning {
    /// Simulation time (s).
    pub t: f64,
    /// What happened.
    pub message: String,
}
