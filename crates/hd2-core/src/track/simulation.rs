//! The tracking simulation: controller, integrator, projection and per-step measures.

use std::ops::ControlFlow;
use std::time::Instant;

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::trajectory::Trajectory;
use crate::device::{AssemblyOptions, DeviceData, DeviceModel, update, update_for_rates};
use crate::error::{Error, Result};
use crate::linalg::singular_values_jacobi;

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
/// the handle length, both for the run's warning and for [`TrackSummary::loop_opened`].
pub const LOOP_OPEN_FRACTION: f64 = 0.01;

/// A warning raised during the run, with the time it happened.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackWarning {
    /// Simulation time (s).
    pub t: f64,
    /// What happened.
    pub message: String,
}

/// The measures of one step. Serialises with vectors as `[x, y, z]` (the `/metrics` topic's
/// fields).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// Step index (0: the start pose).
    pub index: usize,
    /// Time (s).
    pub t: f64,
    /// Handle point of arm 0 (m).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub x: Vector3<f64>,
    /// Desired point (m).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub x_desired: Vector3<f64>,
    /// Handle axis (arm 0's handle z axis).
    #[serde(
        serialize_with = "crate::serialize::vector3",
        deserialize_with = "crate::serialize::vector3_from"
    )]
    pub axis: Vector3<f64>,
    /// `|x_d − x|` (m).
    pub tracking_error: f64,
    /// Closure error: distance between the arms' handle points (m).
    pub closure_error_midpoint: f64,
    /// Closure error: angle between the arms' handle axes, `atan2(|a×b|, a·b)` (rad).
    pub closure_error_axis_angle: f64,
    /// Closure error: change of the distance between the arms' attachments (last joint
    /// origins) from its starting value (m).
    pub closure_error_attachment: f64,
    /// Smallest singular value of the controlled device Jacobian (dimensionless).
    pub sigma_min: f64,
    /// Largest singular value of the controlled device Jacobian (dimensionless).
    pub sigma_max: f64,
    /// `σ_max / σ_min` (∞ at a singularity).
    pub condition: f64,
}

/// A running simulation: set up once, then [`Simulation::step`] until it returns `None`.
/// The step loop does not allocate.
pub struct Simulation<'m> {
    /// The projector onto the translations the device cannot make (`None` for 3).
    uncontrolled: Option<Matrix3<f64>>,
    model: &'m DeviceModel,
    trajectory: Trajectory,
    options: TrackOptions,
    data: DeviceData,
    q: Vec<f64>,
    q_tmp: Vec<f64>,
    k: [Vec<f64>; 4],
    qdot_a: Vec<f64>,
    t0: f64,
    index: usize,
    steps: usize,
    attachment_ref: Vec<f64>,
    svd: DMatrix<f64>,
    sv: Vec<f64>,
    a_buf: DMatrix<f64>,
    /// The last [`Trajectory::desired`] call: `(t, x_d, v_d)`.
    desired_at: Option<(f64, Vector3<f64>, Vector3<f64>)>,
    damping: bool,
    loop_warned: bool,
    warnings: Vec<TrackWarning>,
    assembly: AssemblyOptions,
}

/// Attachment point of arm `k`: the origin of its last joint frame, in the world.
fn attachment(model: &DeviceModel, data: &DeviceData, k: usize) -> Vector3<f64> {
    model.attachment(k, data.arm_data(k).frames())
}

impl<'m> Simulation<'m> {
    /// Validates the options, assembles the start pose (the trajectory's first point plus the
    /// start offset along z, the device's home handle axis unless the trajectory gives one)
    /// by inverse kinematics from home, and preallocates everything.
    pub fn new(
        model: &'m DeviceModel,
        trajectory: Trajectory,
        options: TrackOptions,
    ) -> Result<Self> {
        let bad = |reason: String| Err(Error::InvalidModel { reason });
        trajectory.validate()?;
        if !(options.dt.is_finite() && options.dt > 0.0) {
            return bad(format!(
                "dt must be positive and finite, got {}",
                options.dt
            ));
        }
        if !(options.gain.is_finite() && options.gain >= 0.0) {
            return bad(format!(
                "gain must be non-negative and finite, got {}",
                options.gain
            ));
        }
        if !(options.start_offset.is_none_or(f64::is_finite)
            && options.damping_threshold.is_finite()
            && options.damping_threshold >= 0.0)
        {
            return bad("start_offset and damping_threshold must be finite".into());
        }
        let duration = trajectory.duration();
        if !(duration.is_finite() && duration > 0.0) {
            return bad(format!(
                "trajectory duration must be positive, got {duration}"
            ));
        }
        let steps = (duration / options.dt).round() as usize;
        if steps == 0 || steps > 100_000_000 {
            return bad(format!(
                "{steps} steps (duration {duration} s, dt {} s) is out of range 1..=1e8",
                options.dt
            ));
        }
        let t0 = trajectory.start();
        let (xd, _) = trajectory.desired(t0);
        let offset = match (options.start_offset, &trajectory) {
            (Some(o), _) => o * trajectory.unit(),
            (None, Trajectory::Paper { .. }) => 0.25 * trajectory.unit(),
            (None, _) => 0.0,
        };
        let start = xd + Vector3::z() * offset;
        let home = model.home();
        let (axis, spin) = match (trajectory.start_axis(), home) {
            (Some(a), _) => (a, 0.0),
            (None, Some(h)) => {
                let pose = model.handle_pose(0, &h[model.arm_range(0)])?;
                let a = crate::device::handle_axis(&pose);
                let r0 = crate::device::handle_rotation(&a, 0.0)?;
                let m = (r0.inverse() * *pose.rotation()).matrix().clone_owned();
                (a, m[(1, 0)].atan2(m[(0, 0)]))
            }
            (None, None) => (Vector3::z(), 0.0),
        };
        let state = model
            .inverse_task_with(&mut DeviceData::new(model), &start, &axis, spin, home)
            .map_err(|e| Error::Unreachable {
                reason: format!(
                    "the start pose (point {:?}) cannot be assembled: {e}",
                    start.as_slice()
                ),
            })?;
        let mut data = DeviceData::new(model);
        update(model, &mut data, &state.q)?;
        let nq = model.joint_count();
        let na = model.active_joints().len();
        let attachment_ref = (0..model.arms().len())
            .map(|k| (attachment(model, &data, k) - attachment(model, &data, 0)).norm())
            .collect();
        Ok(Self {
            model,
            trajectory,
            options,
            data,
            q: state.q,
            q_tmp: vec![0.0; nq],
            k: [vec![0.0; nq], vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]],
            qdot_a: vec![0.0; na],
            t0,
            index: 0,
            steps,
            attachment_ref,
            svd: DMatrix::zeros(6, na.max(6)),
            sv: vec![0.0; na.max(6)],
            a_buf: DMatrix::zeros(3, na),
            desired_at: None,
            damping: false,
            loop_warned: false,
            warnings: Vec::new(),
            assembly: AssemblyOptions {
                max_iterations: 20,
                ..AssemblyOptions::default()
            },
            uncontrolled: model
                .task()
                .filter(|t| t.translations < 3)
                .map(|t| t.uncontrolled_projector()),
        })
    }

    /// Number of integration steps (records are one more: the start pose comes first).
    #[must_use]
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Current concatenated joint vector.
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Current time (s).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.t0 + self.index as f64 * self.options.dt
    }

    /// The device data at the current state (joint frames of every arm, handle poses).
    #[must_use]
    pub fn data(&self) -> &DeviceData {
        &self.data
    }

    /// Warnings so far.
    #[must_use]
    pub fn warnings(&self) -> &[TrackWarning] {
        &self.warnings
    }

    /// The options in force.
    #[must_use]
    pub fn options(&self) -> &TrackOptions {
        &self.options
    }

    /// The starting distance between the first two arms' attachments (the handle length, m).
    #[must_use]
    pub fn handle_length(&self) -> f64 {
        self.attachment_ref.get(1).copied().unwrap_or(0.0)
    }

    /// Joint rates at time `t` from `self.data` (updated at the state), into `k[slot]`.
    fn rates(&mut self, t: f64, slot: usize) -> Result<()> {
        let model = self.model;
        let (xd, vd) = self.desired(t);
        let data = &self.data;
        let x = *data.handle_pose(0).translation();
        let mut u = vd + (xd - x) * self.options.gain;
        let na = model.active_joints().len();
        let l = model.length_scale();
        // A = J_v N (3 × nd) or J_v (3 × na): rows 3..6 of the device or system Jacobian.
        // The v rows of each column, as slices (3 × cols, column-major).
        let (src, cols) = match self.options.controller {
            Controller::Admissible => (data.device_jacobian_slice(), data.admissible_dim()),
            Controller::Paper => (data.system_jacobian(0).as_slice(), na),
        };
        let a = &mut self.a_buf.as_mut_slice()[..3 * cols];
        for (dst, col) in a.chunks_exact_mut(3).zip(src.chunks_exact(6)) {
            dst.copy_from_slice(&col[3..6]);
        }
        let a = &self.a_buf.as_slice()[..3 * cols];
        let mut m = Matrix3::zeros();
        for col in a.chunks_exact(3) {
            for j in 0..3 {
                for i in 0..3 {
                    m[(i, j)] += col[i] * col[j];
                }
            }
        }
        // A device that translates in fewer than 3 directions (a planar five-bar) tracks the
        // path's component in them: the uncontrolled ones fill M's null space and leave u.
        if let Some(p) = &self.uncontrolled {
            m += p * (l * l);
            u -= p * u;
        }
        let eps = self.options.damping_threshold * l;
        // σ_min(J_v)² = λ_min(M) is needed only near the damping threshold; away from it a
        // cheap bound proves σ_min ≥ ε_d, the branch that leaves λ² = 0 (same result, bit for bit).
        let lambda2 = if crate::linalg::min_eigenvalue_clearly_above(&m, eps * eps) {
            0.0
        } else {
            let sigma_min = crate::linalg::symmetric3_min_eigenvalue(&m).max(0.0).sqrt();
            let lambda2 = if sigma_min < eps {
                eps * eps - sigma_min * sigma_min
            } else {
                0.0
            };
            if lambda2 > 0.0 && !self.damping {
                self.warnings.push(TrackWarning {
                    t,
                    message: format!("near a singular configuration (σ_min(J_v) = {:.2e} m/rad): damped least squares on", sigma_min),
                });
            }
            lambda2
        };
        self.damping = lambda2 > 0.0;
        let y = (m + Matrix3::identity() * lambda2)
            .cholesky()
            .map(|ch| ch.solve(&u))
            .ok_or(Error::Singular {
                what: "J_v J_vᵀ (the handle point cannot move)",
                rank: 0,
                expected: 3,
            })?;
        // θ̇_a.
        self.qdot_a.fill(0.0);
        match self.options.controller {
            Controller::Admissible => {
                let n = data.admissible_basis_slice();
                for (ac, nc) in a.chunks_exact(3).zip(n.chunks_exact(na)) {
                    let wc = ac[0] * y[0] + ac[1] * y[1] + ac[2] * y[2];
                    for (qd, ng) in self.qdot_a.iter_mut().zip(nc) {
                        *qd += ng * wc;
                    }
                }
            }
            Controller::Paper => {
                for (qd, ac) in self.qdot_a.iter_mut().zip(a.chunks_exact(3)) {
                    *qd = ac[0] * y[0] + ac[1] * y[1] + ac[2] * y[2];
                }
            }
        }
        // Scatter: actives, passives from S, eliminated joints frozen.
        let out = &mut self.k[slot];
        out.fill(0.0);
        let offsets = &model.q_offsets;
        for (g, &(k, j)) in model.active_joints().iter().enumerate() {
            out[offsets[k] + j] = self.qdot_a[g];
        }
        let s = data.passive_rate_map();
        let (ls, s) = (s.nrows(), s.as_slice());
        for (row, &(k, j)) in model.passive_joints().iter().enumerate() {
            // Summed in active order from −0.0, as `Iterator::sum`.
            let mut acc = -0.0;
            for (g, qd) in self.qdot_a.iter().enumerate() {
                acc += s[g * ls + row] * qd;
            }
            out[offsets[k] + j] = acc;
        }
        if model.has_spherical {
            // Rates are a spherical joint's angular velocity; the state is its rotation vector.
            let q = if slot == 0 { &self.q } else { &self.q_tmp };
            for (k, a) in model.arms().iter().enumerate() {
                let range = model.arm_range(k);
                a.arm.coordinate_rates(&q[range.clone()], &mut out[range]);
            }
        }
        if let Some(i) = out.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotConverged {
                what: format!("joint rate {i} at t = {t:.4} s"),
                iterations: self.index,
                residual: f64::NAN,
            });
        }
        Ok(())
    }

    /// The measures at the current state (requires `self.data` updated there).
    #[must_use]
    pub fn record(&mut self) -> StepRecord {
        let model = self.model;
        let t = self.time();
        let (xd, _) = self.desired(t);
        let data = &self.data;
        let h0 = data.handle_pose(0);
        let x = *h0.translation();
        let a0 = crate::device::handle_axis(h0);
        let (mut mid, mut ang, mut att) = (0.0f64, 0.0f64, 0.0f64);
        let att0 = attachment(model, data, 0);
        for k in 1..model.arms().len() {
            let hk = data.handle_pose(k);
            mid = mid.max((hk.translation() - x).norm());
            let ak = crate::device::handle_axis(hk);
            ang = ang.max(a0.cross(&ak).norm().atan2(a0.dot(&ak)));
            att = att
                .max(((attachment(model, data, k) - att0).norm() - self.attachment_ref[k]).abs());
        }
        let open = mid.max(att);
        let length = self.handle_length();
        if !self.loop_warned && open > LOOP_OPEN_FRACTION * length {
            self.loop_warned = true;
            self.warnings.push(TrackWarning {
                t,
                message: format!(
                    "the loop opened: the arms' handle points are {:.1} mm apart (over {:.0} % of the {:.0} mm handle); the rates are not admissible",
                    open * 1e3,
                    LOOP_OPEN_FRACTION * 100.0,
                    length * 1e3
                ),
            });
        }
        // Controlled device Jacobian, v rows scaled by 1/L: D_s = B_cᵀ W J_T N.
        let (b, dj) = (data.controlled_basis_slice(), data.device_jacobian_slice());
        let (nc, nd) = (b.len() / 6, dj.len() / 6);
        let l = model.length_scale();
        let scale = [1.0, 1.0, 1.0, 1.0 / l, 1.0 / l, 1.0 / l];
        let (rows, cols) = if nc >= nd { (nc, nd) } else { (nd, nc) };
        let lds = self.svd.nrows();
        let svd = self.svd.as_mut_slice();
        for (r, br) in b.chunks_exact(6).enumerate() {
            for (c, jc) in dj.chunks_exact(6).enumerate() {
                // Summed in row order from −0.0, as `Iterator::sum`.
                let mut v = -0.0;
                for i in 0..6 {
                    v += br[i] * jc[i] * scale[i];
                }
                if nc >= nd {
                    svd[c * lds + r] = v;
                } else {
                    svd[r * lds + c] = v;
                }
            }
        }
        singular_values_jacobi(&mut self.svd, rows, cols, &mut self.sv);
        let smax = if cols > 0 { self.sv[0] } else { 0.0 };
        let smin = if cols > 0 { self.sv[cols - 1] } else { 0.0 };
        StepRecord {
            index: self.index,
            t,
            x,
            x_desired: xd,
            axis: a0,
            tracking_error: (xd - x).norm(),
            closure_error_midpoint: mid,
            closure_error_axis_angle: ang,
            closure_error_attachment: att,
            sigma_min: smin,
            sigma_max: smax,
            condition: if smin > 0.0 {
                smax / smin
            } else {
                f64::INFINITY
            },
        }
    }

    /// The trajectory's desired point and velocity at `t`, remembered for the next call: a
    /// step asks for the same times more than once (the two RK4 mid-points; the record and the
    /// next step's first stage at the new time).
    fn desired(&mut self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        if let Some((tc, x, v)) = self.desired_at
            && tc.to_bits() == t.to_bits()
        {
            return (x, v);
        }
        let (x, v) = self.trajectory.desired(t);
        self.desired_at = Some((t, x, v));
        (x, v)
    }

    fn set_tmp(&mut self, h: f64, slot: usize) {
        for ((t, q), k) in self.q_tmp.iter_mut().zip(&self.q).zip(&self.k[slot]) {
            *t = q + h * k;
        }
    }

    /// Advances one step and returns its measures, or `None` when the trajectory is done.
    /// Errors (with the time) when a rate is not finite or the projection does not converge.
    pub fn step(&mut self) -> Result<Option<StepRecord>> {
        if self.index >= self.steps {
            return Ok(None);
        }
        let (dt, t) = (self.options.dt, self.time());
        // self.data is current at (q, t).
        self.rates(t, 0)?;
        match self.options.integrator {
            Integrator::Euler => {
                for (q, k) in self.q.iter_mut().zip(&self.k[0]) {
                    *q += dt * k;
                }
            }
            Integrator::Rk4 => {
                for (slot, h, tt) in [
                    (1, 0.5 * dt, t + 0.5 * dt),
                    (2, 0.5 * dt, t + 0.5 * dt),
                    (3, dt, t + dt),
                ] {
                    self.set_tmp(h, slot - 1);
                    // A stage needs the rates' quantities only (not B_c or D).
                    update_for_rates(self.model, &mut self.data, &self.q_tmp)?;
                    self.rates(tt, slot)?;
                }
                for (i, q) in self.q.iter_mut().enumerate() {
                    *q += dt / 6.0
                        * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
                }
            }
        }
        self.index += 1;
        if self.model.has_spherical {
            // Re-chart the rotation vectors to |φ| ≤ π (the same rotations).
            for &(k, j) in self.model.passive_joints() {
                self.model.normalize_at(&mut self.q, k, j);
            }
        }
        let t_new = self.time();
        // Projection (when on) starts with a full update at q; with no Newton step needed
        // (the usual case after an admissible RK4 step) that update is the current one.
        let mut fresh = false;
        if self.options.projects() {
            let iterations = self
                .model
                .close_loop(&mut self.data, &mut self.q, &self.assembly)
                .map_err(|e| Error::NotConverged {
                    what: format!("projection onto the closure manifold at t = {t_new:.4} s ({e})"),
                    iterations: self.index,
                    residual: f64::NAN,
                })?;
            fresh = iterations == 0;
        }
        if !fresh {
            update(self.model, &mut self.data, &self.q)?;
        }
        Ok(Some(self.record()))
    }
}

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
        for w in &sim.warnings[warned..] {
            observer.on_warning(w);
        }
        warned = sim.warnings.len();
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
            warnings: sim.warnings.clone(),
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
