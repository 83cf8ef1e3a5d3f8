//! Forward dynamics of the closed chain and a free-motion simulator (issue 26 item 3).
//!
//! The device's coordinates `q` (every joint of every arm, concatenated) move under the arms'
//! tree dynamics `M q̈ + h(q, q̇) = τ` (`M` the arms' mass matrices side by side, `h = C q̇ + g`
//! from each arm's Newton–Euler pass, `τ` the motor torques on the active coordinates and zero
//! on the passive ones) with the loop held: every arm's handle frame moves as arm 0's,
//! `G_0 q̇_0 = G_k q̇_k` (`G_k` arm `k`'s spatial Jacobian turned into the world, twists at the
//! world origin). Differentiated, the constraint is `J_c q̈ = γ` with `J_c = [G_0, −G_k]` and
//! `γ = −(β_0 − β_k)`, `β_k = Ad(world_from_base_k) J̇_k q̇_k`
//! ([`bias_acceleration`](crate::arm::bias_acceleration)).
//!
//! [`forward_dynamics`] solves the constrained equations by projection on the null space of
//! `J_c` (its SVD: no Lagrange multiplier is needed, and redundant loop equations — the HD²'s
//! shared handle axis — are harmless): with `Z` an orthonormal basis of `null(J_c)` and
//! `q̈_p = J_c⁺ γ`, `q̈ = q̈_p + Z y` where `(Zᵀ M Z) y = Zᵀ (τ − h − M q̈_p)`. Unlike the
//! kinematics, this keeps every free motion of the mechanism, the idle ones included (the HD²'s
//! handle spin is a real degree of freedom of the simulated device): it needs every free motion
//! to move some mass or rotor.
//!
//! [`Simulator`] integrates the state `(q, q̇)` by the classical fourth-order Runge–Kutta method
//! at a fixed step (`q̇` are the rates of the dynamics: a spherical joint's local angular
//! velocity, mapped to coordinate rates by
//! [`ArmModel::coordinate_rates`](crate::arm::ArmModel::coordinate_rates)), then projects the
//! state back onto the constraint manifold: a minimum-norm Newton correction of `q` until the
//! loop closes to rounding, and the minimum-norm correction `q̇ ← Z Zᵀ q̇` of the rates. The
//! motor torques are held over a step (zero-order hold, as a servo cycle holds them).

use nalgebra::{DMatrix, DVector, Vector3, Vector6};

use super::dynamics::gravity_at_update;
use super::model::DeviceModel;
use super::update::{DeviceData, update};
use crate::arm::{JacobianFrame, bias_acceleration, compute_jacobian, mass_matrix, rnea};
use crate::error::{Error, Result};
use crate::lie::Se3;

/// Singular values of `J_c` below this fraction of the largest (and of 1) count as zero.
const CONSTRAINT_RANK_TOLERANCE: f64 = 1e-10;

/// What [`forward_dynamics`] reports besides the accelerations.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// `q̈` (the device's coordinates, concatenated; rates of the dynamics).
    pub accelerations: Vec<f64>,
    /// The number of free motions (`joint_count − rank(J_c)`), idle ones included.
    pub mobility: usize,
    /// The numerical rank of the loop's constraint Jacobian `J_c`.
    pub constraint_rank: usize,
}

/// Everything one evaluation of the constrained dynamics builds (allocated once per
/// [`Simulator`], reused by every stage).
#[derive(Clone, Debug)]
struct Work {
    mass: DMatrix<f64>,
    bias: DVector<f64>,
    jc: DMatrix<f64>,
    gamma: DVector<f64>,
    /// `null(J_c)`, columns (n × mobility), and `J_c`'s pseudo-inverse pieces.
    null: DMatrix<f64>,
    pinv: DMatrix<f64>,
    rank: usize,
    /// The last accelerations.
    qdd: DVector<f64>,
}

impl Work {
    fn new(model: &DeviceModel) -> Self {
        let n = model.joint_count();
        let m = model.loop_equations();
        Self {
            mass: DMatrix::zeros(n, n),
            bias: DVector::zeros(n),
            jc: DMatrix::zeros(m, n),
            gamma: DVector::zeros(m),
            null: DMatrix::zeros(n, 0),
            pinv: DMatrix::zeros(n, m),
            rank: 0,
            qdd: DVector::zeros(n),
        }
    }
}

fn check_vector(x: &[f64], n: usize, what: &'static str) -> Result<()> {
    if x.len() != n {
        return Err(Error::WrongLength {
            what,
            expected: n,
            got: x.len(),
        });
    }
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument {
            reason: format!(
                "{what}: entry {k} is {}, not a finite number",
                crate::Num(x[k])
            ),
        });
    }
    Ok(())
}

fn check_gravity(g: &Vector3<f64>) -> Result<()> {
    if g.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::NotFinite { what: "gravity" })
    }
}

/// Refuses what the simulator cannot integrate faithfully.
fn check_model(model: &DeviceModel) -> Result<()> {
    if model.arms.len() < 2 {
        return Err(Error::InvalidArgument {
            reason: "closed-chain dynamics needs at least two arms (one arm is a serial chain: use hd2::arm::rnea and mass_matrix)".into(),
        });
    }
    Ok(())
}

/// The constraint Jacobian `J_c` (`with_bias`: and `γ`) at `q` with rates `v`; the handle
/// frames of every arm in `handles`.
fn constraint(
    model: &DeviceModel,
    data: &mut DeviceData,
    work: &mut Work,
    q: &[f64],
    v: Option<&[f64]>,
) -> Result<()> {
    let na = model.arms.len();
    let mut beta0 = Vector6::zeros();
    for k in 0..na {
        let da = &model.arms[k];
        let range = model.arm_range(k);
        let ad = da.base.adjoint();
        let beta = match v {
            Some(v) => {
                ad * bias_acceleration(
                    &da.arm,
                    &mut data.arms[k],
                    &q[range.clone()],
                    &v[range.clone()],
                )?
            }
            None => {
                crate::arm::forward_kinematics(&da.arm, &mut data.arms[k], &q[range.clone()])?;
                Vector6::zeros()
            }
        };
        data.handles[k] = da.base * *data.arms[k].tip() * da.handle;
        let jac = compute_jacobian(&da.arm, &mut data.arms[k], JacobianFrame::Spatial)?;
        let g = ad * jac;
        if k == 0 {
            beta0 = beta;
            for b in 1..na {
                work.jc
                    .view_mut((6 * (b - 1), range.start), (6, range.len()))
                    .copy_from(&g);
            }
        } else {
            let r = 6 * (k - 1);
            work.jc
                .view_mut((r, range.start), (6, range.len()))
                .copy_from(&(-g));
            let gamma = beta - beta0;
            work.gamma.rows_mut(r, 6).copy_from(&gamma);
        }
    }
    factor(work);
    Ok(())
}

/// `null(J_c)` and `J_c⁺` from the SVD of `J_c` padded to a square (so that `V` is complete).
fn factor(work: &mut Work) {
    let (m, n) = work.jc.shape();
    let rows = m.max(n);
    let mut padded = DMatrix::zeros(rows, n);
    padded.view_mut((0, 0), (m, n)).copy_from(&work.jc);
    let svd = padded.svd(true, true);
    let (u, vt) = (
        svd.u.expect("SVD with U requested"),
        svd.v_t.expect("SVD with V requested"),
    );
    // nalgebra's SVD sorts the singular values in decreasing order.
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let top = svd.singular_values.iter().fold(1.0f64, |a, &s| a.max(s));
    let rank = order
        .iter()
        .filter(|&&i| svd.singular_values[i] > CONSTRAINT_RANK_TOLERANCE * top)
        .count();
    work.rank = rank;
    work.pinv = DMatrix::zeros(n, m);
    for &i in &order[..rank] {
        let s = svd.singular_values[i];
        let vi = vt.row(i).transpose();
        let ui = u.column(i).rows(0, m).into_owned();
        work.pinv += vi * (ui.transpose() / s);
    }
    work.null = DMatrix::zeros(n, n - rank);
    for (c, &i) in order[rank..].iter().enumerate() {
        work.null.set_column(c, &vt.row(i).transpose());
    }
}

/// The closure residual of the handle frames in `data` (max over arms `k ≥ 1` of
/// `‖[log(R_k R_0ᵀ); p_k − p_0]‖_∞`, rad and m).
fn residual(data: &DeviceData) -> f64 {
    data.closure_residual()
}

/// The constrained accelerations at `(q, v)` under `tau_full` (every coordinate).
fn accelerations(
    model: &DeviceModel,
    data: &mut DeviceData,
    work: &mut Work,
    q: &[f64],
    v: &[f64],
    tau_full: &[f64],
    gravity: &Vector3<f64>,
) -> Result<()> {
    work.mass.fill(0.0);
    for (k, da) in model.arms.iter().enumerate() {
        let range = model.arm_range(k);
        let (qk, vk) = (&q[range.clone()], &v[range.clone()]);
        let mk = mass_matrix(&da.arm, &mut data.arms[k], qk)?;
        work.mass
            .view_mut((range.start, range.start), (range.len(), range.len()))
            .copy_from(mk);
        let zero = vec![0.0; range.len()];
        let g_base = da.base.rotation().inverse().rotate(gravity);
        let h = rnea(&da.arm, &mut data.arms[k], qk, vk, &zero, &g_base)?;
        work.bias.rows_mut(range.start, range.len()).copy_from(h);
    }
    constraint(model, data, work, q, Some(v))?;
    let qdd_p = &work.pinv * &work.gamma;
    let tau = DVector::from_column_slice(tau_full);
    let rhs = work.null.transpose() * (tau - &work.bias - &work.mass * &qdd_p);
    let reduced = work.null.transpose() * &work.mass * &work.null;
    let reduced = (&reduced + reduced.transpose()) * 0.5;
    let mobility = reduced.nrows();
    let Some(chol) = reduced.clone().cholesky() else {
        let e = nalgebra::SymmetricEigen::new(reduced).eigenvalues;
        let top = e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        return Err(Error::Singular {
            what: "closed-chain mass matrix on the free motions (a free motion of the closed chain, perhaps the idle spin, moves no mass or rotor: give its bodies inertias)",
            rank: e.iter().filter(|x| **x > 1e-12 * top && top > 0.0).count(),
            expected: mobility,
        });
    };
    let y = chol.solve(&rhs);
    let qdd = qdd_p + &work.null * y;
    if !qdd.iter().all(|x| x.is_finite()) {
        return Err(Error::NotFinite {
            what: "closed-chain accelerations (the masses, torques or rates overflow f64)",
        });
    }
    work.qdd = qdd;
    Ok(())
}

/// The accelerations of the closed chain (module docs) at the configuration `q` with rates `v`
/// (both concatenated; `q` closed), under the motor torques `tau` (active order, N·m or N)
/// and `gravity` (world axes, m/s²). Allocates.
///
/// Identities (tested): `J_c q̈ = γ` (the loop stays closed to second order: the closure along
/// `q + v t + ½ q̈ t²` is `O(t³)`); along every free motion `z`, `zᵀ (M q̈ + h − τ) = 0`
/// (d'Alembert: the constraint forces do no work, checked on motions assembly produces); and
/// MuJoCo's RK4 on the MJCF export follows the motion this integrates.
///
/// Errors: wrong lengths or non-finite values; one arm; [`Error::Singular`] when a free motion
/// moves no mass (the reduced mass matrix is not positive definite).
pub fn forward_dynamics(
    model: &DeviceModel,
    data: &mut DeviceData,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    gravity: &Vector3<f64>,
) -> Result<Motion> {
    check_model(model)?;
    model.check_q(q)?;
    let n = model.joint_count();
    check_vector(v, n, "device joint rates")?;
    check_vector(tau, model.active.len(), "motor torques")?;
    check_gravity(gravity)?;
    let mut work = Work::new(model);
    let mut full = vec![0.0; n];
    for (g, &(k, c)) in model.active.iter().enumerate() {
        full[model.q_offsets[k] + c] += tau[g];
    }
    accelerations(model, data, &mut work, q, v, &full, gravity)?;
    Ok(Motion {
        accelerations: work.qdd.as_slice().to_vec(),
        mobility: work.null.ncols(),
        constraint_rank: work.rank,
    })
}

/// How a [`Simulator`] integrates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimulationOptions {
    /// The step (s), fixed.
    pub dt: f64,
    /// Gravity (world axes, m/s²; zero for none).
    pub gravity: Vector3<f64>,
    /// Add the gravity compensation of [`gravity_torques`](super::gravity_torques) (computed at
    /// the start of every step and held over it, as the compensated [`Servo`](super::Servo)
    /// does) to the given motor torques.
    pub compensate_gravity: bool,
}

impl Default for SimulationOptions {
    /// 1 ms, standard gravity along −z (`[0, 0, −9.80665]`, as the Python and CLI defaults and
    /// Pinocchio's `model.gravity`), no compensation.
    fn default() -> Self {
        Self {
            dt: 1e-3,
            gravity: Vector3::new(0.0, 0.0, -crate::arm::STANDARD_GRAVITY),
            compensate_gravity: false,
        }
    }
}

/// A fixed-step RK4 simulation of the closed chain (module docs): the state, the buffers and
/// the model it moves.
#[derive(Clone, Debug)]
pub struct Simulator<'m> {
    model: &'m DeviceModel,
    data: DeviceData,
    work: Work,
    options: SimulationOptions,
    q: Vec<f64>,
    v: Vec<f64>,
    /// Steps taken (the time is `steps · dt`, free of summed rounding).
    steps: u64,
    /// The motor torques applied over the last step (given + compensation; active order).
    applied: Vec<f64>,
    /// Stage scratch: coordinates, rates, their derivatives and the torques on every coordinate.
    stage_q: Vec<f64>,
    stage_v: Vec<f64>,
    dq: [Vec<f64>; 4],
    dv: [Vec<f64>; 4],
    full: Vec<f64>,
    closure: f64,
}

/// The Newton correction's budget (iterations) when putting `q` back on the loop.
const PROJECTION_ITERATIONS: usize = 20;

impl<'m> Simulator<'m> {
    /// A simulation from the closed configuration `q0` with rates `v0` (concatenated; `v0` must
    /// keep the loop closed: `‖J_c v0‖` within 1e-9 of `‖v0‖` and 1).
    ///
    /// Errors: wrong lengths or non-finite values; a step that is not finite and positive;
    /// `q0` not closed within [`CLOSURE_TOLERANCE`](super::CLOSURE_TOLERANCE) (assemble it
    /// first: [`DeviceModel::assemble`]); `v0` opening the loop.
    pub fn new(
        model: &'m DeviceModel,
        q0: &[f64],
        v0: &[f64],
        options: SimulationOptions,
    ) -> Result<Self> {
        check_model(model)?;
        model.check_q(q0)?;
        let n = model.joint_count();
        check_vector(v0, n, "device joint rates")?;
        check_gravity(&options.gravity)?;
        if !(options.dt.is_finite() && options.dt > 0.0) {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "simulation step dt = {} s: must be finite and positive",
                    crate::Num(options.dt)
                ),
            });
        }
        let na = model.active.len();
        let mut sim = Self {
            model,
            data: DeviceData::new(model),
            work: Work::new(model),
            options,
            q: q0.to_vec(),
            v: v0.to_vec(),
            steps: 0,
            applied: vec![0.0; na],
            stage_q: vec![0.0; n],
            stage_v: vec![0.0; n],
            dq: std::array::from_fn(|_| vec![0.0; n]),
            dv: std::array::from_fn(|_| vec![0.0; n]),
            full: vec![0.0; n],
            closure: 0.0,
        };
        constraint(model, &mut sim.data, &mut sim.work, q0, None)?;
        let r = residual(&sim.data);
        if r > super::CLOSURE_TOLERANCE {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "the start is not closed: loop residual {r:.3e} (rad, m) > {:e}; assemble it first (DeviceModel::assemble)",
                    super::CLOSURE_TOLERANCE
                ),
            });
        }
        let jv = &sim.work.jc * DVector::from_column_slice(v0);
        let scale = v0.iter().fold(1.0f64, |a, x| a.max(x.abs()));
        if jv.amax() > 1e-9 * scale {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "the start rates open the loop: ‖J_c v0‖∞ = {:.3e}; give rates along the free motions (Simulator::closing_rates projects them)",
                    jv.amax()
                ),
            });
        }
        sim.project()?;
        Ok(sim)
    }

    /// The minimum-norm correction of rates `v` at the current configuration that keeps the
    /// loop closed (`Z Zᵀ v`): what [`new`](Self::new) accepts.
    ///
    /// Errors: wrong length or non-finite values.
    pub fn closing_rates(&mut self, v: &[f64]) -> Result<Vec<f64>> {
        check_vector(v, self.model.joint_count(), "device joint rates")?;
        constraint(self.model, &mut self.data, &mut self.work, &self.q, None)?;
        let x = &self.work.null * (self.work.null.transpose() * DVector::from_column_slice(v));
        Ok(x.as_slice().to_vec())
    }

    /// One step of `dt` under the motor torques `tau` (active order), held over the step, plus
    /// the compensation when the options ask for it. On error the state is unchanged.
    ///
    /// Errors: `tau` of the wrong length or not finite; those of [`forward_dynamics`] at any
    /// stage; the compensation's ([`gravity_torques`](super::gravity_torques): a parallel
    /// singularity); the projection not closing the loop (the step is too large for the
    /// motion: [`Error::NotConverged`]).
    pub fn step(&mut self, tau: &[f64]) -> Result<()> {
        let model = self.model;
        check_vector(tau, model.active.len(), "motor torques")?;
        self.applied.copy_from_slice(tau);
        if self.options.compensate_gravity {
            let mut comp = vec![0.0; tau.len()];
            update(model, &mut self.data, &self.q)?;
            gravity_at_update(
                model,
                &mut self.data,
                &self.q,
                &self.options.gravity,
                &mut comp,
            )?;
            for (a, c) in self.applied.iter_mut().zip(&comp) {
                *a += c;
            }
        }
        self.full.fill(0.0);
        for (g, &(k, c)) in model.active.iter().enumerate() {
            self.full[model.q_offsets[k] + c] += self.applied[g];
        }
        let (saved_q, saved_v) = (self.q.clone(), self.v.clone());
        let result = self.rk4();
        if result.is_err() {
            self.q = saved_q;
            self.v = saved_v;
        }
        result
    }

    fn rk4(&mut self) -> Result<()> {
        let model = self.model;
        let dt = self.options.dt;
        let n = model.joint_count();
        let weights = [0.0, 0.5, 0.5, 1.0];
        for (s, w) in weights.iter().enumerate() {
            for i in 0..n {
                let (dq, dv) = if s == 0 {
                    (0.0, 0.0)
                } else {
                    (self.dq[s - 1][i], self.dv[s - 1][i])
                };
                self.stage_q[i] = self.q[i] + w * dt * dq;
                self.stage_v[i] = self.v[i] + w * dt * dv;
            }
            // q̇ (coordinate rates) and q̈ at the stage.
            self.dq[s].copy_from_slice(&self.stage_v);
            for (k, da) in model.arms.iter().enumerate() {
                let range = model.arm_range(k);
                da.arm
                    .coordinate_rates(&self.stage_q[range.clone()], &mut self.dq[s][range]);
            }
            accelerations(
                model,
                &mut self.data,
                &mut self.work,
                &self.stage_q,
                &self.stage_v,
                &self.full,
                &self.options.gravity,
            )?;
            self.dv[s].copy_from_slice(self.work.qdd.as_slice());
        }
        for i in 0..n {
            self.q[i] += dt / 6.0
                * (self.dq[0][i] + 2.0 * self.dq[1][i] + 2.0 * self.dq[2][i] + self.dq[3][i]);
            self.v[i] += dt / 6.0
                * (self.dv[0][i] + 2.0 * self.dv[1][i] + 2.0 * self.dv[2][i] + self.dv[3][i]);
        }
        self.project()?;
        self.steps += 1;
        Ok(())
    }

    /// Puts `q` back on the loop (minimum-norm Newton) and the rates on its free motions.
    fn project(&mut self) -> Result<()> {
        let model = self.model;
        let na = model.arms.len();
        let mut last = f64::INFINITY;
        for it in 0..=PROJECTION_ITERATIONS {
            constraint(model, &mut self.data, &mut self.work, &self.q, None)?;
            let r = residual(&self.data);
            // Stop at rounding: when a step no longer shrinks the residual, or it is tiny.
            if r <= 1e-15 || (r >= 0.5 * last && r <= 1e-13) {
                self.closure = r;
                break;
            }
            if it == PROJECTION_ITERATIONS {
                return Err(Error::NotConverged {
                    what: "the simulation's loop-closure projection (reduce dt)".into(),
                    iterations: it,
                    residual: r,
                });
            }
            last = r;
            // e = log(H_k H_0⁻¹) stacked: to first order the step δ = J_c⁺ e closes it, as
            // H_k H_0⁻¹ → exp(G_k δ_k + e − G_0 δ_0).
            let mut e = DVector::zeros(self.work.jc.nrows());
            for k in 1..na {
                let d = (self.data.handles[k] * self.data.handles[0].inverse()).log();
                let r0 = 6 * (k - 1);
                for i in 0..3 {
                    e[r0 + i] = d.angular[i];
                    e[r0 + 3 + i] = d.linear[i];
                }
            }
            let delta = &self.work.pinv * e;
            for (k, da) in model.arms.iter().enumerate() {
                let range = model.arm_range(k);
                da.arm
                    .integrate(&mut self.q[range.clone()], &delta.as_slice()[range]);
            }
        }
        let v = DVector::from_column_slice(&self.v);
        let x = &self.work.null * (self.work.null.transpose() * v);
        self.v.copy_from_slice(x.as_slice());
        for (k, da) in model.arms.iter().enumerate() {
            let range = model.arm_range(k);
            da.arm.normalize(&mut self.q[range]);
        }
        Ok(())
    }

    /// The configuration (concatenated).
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// The rates (concatenated; a spherical joint's local angular velocity).
    #[must_use]
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// The simulated time (s).
    #[must_use]
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.options.dt
    }

    /// The motor torques of the last step (given plus compensation; active order).
    #[must_use]
    pub fn applied_torques(&self) -> &[f64] {
        &self.applied
    }

    /// The loop's closure residual after the last projection (rad, m; ≤ 1e-12 in practice).
    #[must_use]
    pub fn closure(&self) -> f64 {
        self.closure
    }

    /// The handle frame (arm 0's view) at the current configuration.
    #[must_use]
    pub fn handle(&self) -> Se3 {
        self.data.handles[0]
    }

    /// Every arm's view of the handle frame (they agree to [`closure`](Self::closure)).
    #[must_use]
    pub fn handles(&self) -> &[Se3] {
        &self.data.handles
    }

    /// The device data of the last projection (each arm's joint frames at [`q`](Self::q)).
    #[must_use]
    pub fn data(&self) -> &DeviceData {
        &self.data
    }

    /// `(kinetic, potential)` energy (J) of every body and rotor at the current state, the
    /// potential `−Σ m gᵀ c` under the options' gravity (zero at the world origin).
    ///
    /// Errors: those of the arms' mass matrices (never for a model this simulator accepted).
    pub fn energy(&mut self) -> Result<(f64, f64)> {
        let model = self.model;
        let (mut kinetic, mut potential) = (0.0, 0.0);
        for (k, da) in model.arms.iter().enumerate() {
            let range = model.arm_range(k);
            let m = mass_matrix(&da.arm, &mut self.data.arms[k], &self.q[range.clone()])?;
            let v = DVector::from_column_slice(&self.v[range]);
            kinetic += 0.5 * v.dot(&(m * &v));
            let frames = self.data.arms[k].frames();
            for i in 0..da.arm.joint_count() {
                let b = da.arm.inertia(i);
                let c = da
                    .base
                    .transform_point(&frames[i + 1].transform_point(b.com()));
                potential -= b.mass() * self.options.gravity.dot(&c);
            }
        }
        Ok((kinetic, potential))
    }
}
