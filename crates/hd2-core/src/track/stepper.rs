//! The tracking simulation: controller, integrator, projection and the per-step measures.

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::StepRecord;
use super::trajectory::Trajectory;
use super::{Controller, Integrator, LOOP_OPEN_FRACTION, TrackOptions, TrackWarning};
use crate::device::{AssemblyOptions, DeviceData, DeviceModel, update, update_for_rates};
use crate::error::{Error, Result};
use crate::linalg::singular_values_jacobi;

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

/// The most integration steps of a run.
pub const MAX_STEPS: usize = 100_000_000;

impl<'m> Simulation<'m> {
    /// Validates the options, assembles the start pose (the trajectory's first point plus the
    /// start offset along z, the device's home handle axis unless the trajectory gives one)
    /// by inverse kinematics from home, and preallocates everything.
    pub fn new(
        model: &'m DeviceModel,
        trajectory: Trajectory,
        options: TrackOptions,
    ) -> Result<Self> {
        let bad = |argument, reason: String| Err(Error::PlanArgument { argument, reason });
        trajectory.validate()?;
        if !(options.dt.is_finite() && options.dt > 0.0) {
            return bad(
                "dt",
                format!(
                    "dt must be positive and finite, got {}",
                    crate::Num(options.dt)
                ),
            );
        }
        if !(options.gain.is_finite() && options.gain >= 0.0) {
            return bad(
                "gain",
                format!(
                    "gain must be non-negative and finite, got {}",
                    crate::Num(options.gain)
                ),
            );
        }
        if !(options.start_offset.is_none_or(f64::is_finite)
            && options.damping_threshold.is_finite()
            && options.damping_threshold >= 0.0)
        {
            return bad(
                "options",
                "start_offset and damping_threshold must be finite".into(),
            );
        }
        let duration = trajectory.duration();
        if !(duration.is_finite() && duration > 0.0) {
            return bad(
                "duration",
                format!("trajectory duration must be positive, got {duration:?}"),
            );
        }
        // Decided on the float (a count past usize saturates, 1e300 s / 1e-3 s included).
        let exact = (duration / options.dt).round();
        if exact < 1.0 {
            return bad(
                "duration",
                format!(
                    "{exact:.3e} steps: the duration ({duration:?} s) must be at least one dt ({:?} s)",
                    options.dt
                ),
            );
        }
        if exact > MAX_STEPS as f64 {
            return bad(
                "size",
                format!(
                    "{exact:.3e} steps (duration {duration:?} s, dt {:?} s), more than the limit of {:.0e}",
                    options.dt, MAX_STEPS as f64
                ),
            );
        }
        let steps = exact as usize;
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
