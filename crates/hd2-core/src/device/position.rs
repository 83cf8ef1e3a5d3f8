//! Position level: closed-chain forward kinematics (assembly from active angles) and inverse
//! kinematics (from a handle pose to every joint), by damped Newton with step limits.

use std::f64::consts::PI;

use nalgebra::{DMatrix, Vector3};

use super::analysis::closure_error;
use super::model::DeviceModel;
use super::update::{
    DeviceData, RANK_TOL, loop_sign, update, update_head, update_kinematics, update_tail,
};
use crate::arm::{
    ArmData, ArmModel, JacobianFrame, JointKind, compute_jacobian, forward_kinematics, jacobian,
};
use crate::error::{Error, Result};
use crate::lie::{Se3, So3};
use crate::linalg::{apply_qt, qr_col_piv, solve_r};

/// Settings of the Newton solves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssemblyOptions {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Convergence threshold on the closure error (rad, and m divided by the length scale).
    pub tolerance: f64,
    /// Largest joint step per iteration (rad or length-scaled m); longer steps are shortened.
    pub max_step: f64,
    /// `true`: float the active joints most coupled to the loop (largest `|c_k|`) so the given
    /// actives become compatible, and report how far they moved. `false`: least squares over
    /// the passives only, reporting the closure residual left by incompatible actives.
    pub float_active: bool,
}

impl Default for AssemblyOptions {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            tolerance: 1e-13,
            max_step: 0.3,
            float_active: true,
        }
    }
}

/// A configuration of the device.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceState {
    /// Concatenated joint vector, arm by arm.
    pub q: Vec<f64>,
    /// Arm 0's handle frame in the world.
    pub handle_pose: Se3,
    /// Max over arms of the closure error (rad, m).
    pub closure_residual: f64,
    /// For assembly with `float_active`: `(active index, how far it moved)` for each floated one.
    pub floated: Vec<(usize, f64)>,
    /// Newton iterations used.
    pub iterations: usize,
}

/// The handle frame's rotation for a handle axis (its z axis, sign included) and a spin about
/// it: `R = R₀(axis) Rz(spin)`, with `R₀` the smallest rotation taking the world z axis to
/// `axis` (a half turn about x when `axis = −z`).
pub fn handle_rotation(axis: &Vector3<f64>, spin: f64) -> Result<So3> {
    if !axis.iter().all(|x| x.is_finite()) || !spin.is_finite() {
        return Err(Error::NotFinite {
            what: "handle axis or spin",
        });
    }
    let n = axis.norm();
    if n < 1e-12 {
        return Err(Error::ZeroVector {
            what: "handle axis",
        });
    }
    let a = axis / n;
    let z = Vector3::z();
    let cross = z.cross(&a);
    let s = cross.norm();
    let c = z.dot(&a);
    let r0 = if s < 1e-15 {
        if c > 0.0 {
            So3::identity()
        } else {
            So3::rx(PI)
        }
    } else {
        So3::exp(&(cross / s * s.atan2(c)))
    };
    Ok(r0 * So3::rz(spin))
}

fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI { y + 2.0 * PI } else { y }
}

fn scaled_norm(e: &nalgebra::Vector6<f64>, l: f64) -> f64 {
    e.fixed_rows::<3>(0)
        .amax()
        .max(e.fixed_rows::<3>(3).amax() / l)
}

/// The active most coupled to compatibility row `row` (largest `|c_g|`), skipping `taken`.
/// Near-ties (within 1e-4 relative, common on symmetric devices, where `|c|` of the two base
/// yaws is equal whenever the handle axis has no component along the line of the bases'
/// normal) go to the lower index, so the choice is stable under small perturbations.
pub(crate) fn most_coupled(
    data: &DeviceData,
    row: usize,
    taken: impl Fn(usize) -> bool,
) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for g in 0..data.ja.ncols() {
        if taken(g) {
            continue;
        }
        let v = data.qt_ja[(row, g)].abs();
        if best.is_none_or(|(_, b)| v > b * (1.0 + 1e-4)) {
            best = Some((g, v));
        }
    }
    best.map(|(g, _)| g)
}

fn limit_step(delta: &mut [f64], max_step: f64) {
    let big = delta.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if big > max_step {
        delta.iter_mut().for_each(|x| *x *= max_step / big);
    }
}

impl DeviceModel {
    /// Closed-chain forward kinematics: from the active angles (active order) find every
    /// passive angle and the handle pose, by Newton on the loop closure from `guess`
    /// (concatenated joint vector; default: the home configuration, else zeros).
    ///
    /// Six arbitrary actives of a redundantly actuated device do not close the loop; see
    /// [`AssemblyOptions::float_active`]. Errors: wrong lengths or NaN, and
    /// [`Error::NotConverged`]. Allocates a [`DeviceData`]; a control loop keeps one and calls
    /// [`DeviceModel::assemble_with`].
    pub fn assemble(
        &self,
        active: &[f64],
        guess: Option<&[f64]>,
        options: &AssemblyOptions,
    ) -> Result<DeviceState> {
        let mut data = DeviceData::new(self);
        self.assemble_with(&mut data, active, guess, options)
    }

    /// [`DeviceModel::assemble`] in preallocated `data`: afterwards `data` holds the forward
    /// kinematics and arm Jacobians at the solution (run [`update`](super::update) before the
    /// statics). It allocates only the returned state's vectors.
    pub fn assemble_with(
        &self,
        data: &mut DeviceData,
        active: &[f64],
        guess: Option<&[f64]>,
        options: &AssemblyOptions,
    ) -> Result<DeviceState> {
        let na = self.active.len();
        if active.len() != na {
            return Err(Error::WrongLength {
                what: "active joint vector",
                expected: na,
                got: active.len(),
            });
        }
        if let Some(i) = active.iter().position(|x| !x.is_finite()) {
            let (k, j) = self.active[i];
            return Err(Error::NotFiniteJoint {
                what: "active joint vector",
                index: i,
                joint: self.joint_label(k, j),
                value: active[i],
            });
        }
        let mut q = match guess.or(self.home.as_deref()) {
            Some(g) => {
                self.check_q(g)?;
                g.to_vec()
            }
            None => vec![0.0; self.joint_count()],
        };
        for (g, &(k, j)) in self.active.iter().enumerate() {
            q[self.q_offsets[k] + j] = active[g];
        }
        let (iterations, floated_idx) = self.close_loop(data, &mut q, options)?;
        // Wrap the solved revolute joints (passives and floated actives) into (−π, π].
        for &(k, j) in self
            .passive
            .iter()
            .chain(floated_idx.iter().flatten().map(|&g| &self.active[g]))
        {
            if self.arms[k].arm.joints()[j].kind == JointKind::Revolute {
                let i = self.q_offsets[k] + j;
                q[i] = wrap(q[i]);
            }
        }
        let floated: Vec<(usize, f64)> = floated_idx
            .iter()
            .flatten()
            .map(|&g| {
                let (k, j) = self.active[g];
                (g, wrap(q[self.q_offsets[k] + j] - active[g]))
            })
            .collect();
        let closure = data.closure_residual();
        Ok(DeviceState {
            handle_pose: data.handles[0],
            closure_residual: closure,
            floated,
            iterations,
            q,
        })
    }

    /// Closes the loop in place: Newton on the passives (and, with
    /// [`AssemblyOptions::float_active`], on the actives most coupled to the loop) starting
    /// from `q`, whose actives are the targets. No angle wrapping, no allocation. Returns the
    /// iterations and the floated active indices; afterwards `data` holds the kinematics (FK and
    /// arm Jacobians) at `q`, and the whole [`update`] there when no step was needed.
    ///
    /// It starts with only the first part of the update (kinematics and the QR of `J_p`, which
    /// choose the floated actives) and completes it only when no step is needed. (Chord steps,
    /// keeping the factorisation, were tried: five iterations instead of three, slower.)
    pub fn close_loop(
        &self,
        data: &mut DeviceData,
        q: &mut [f64],
        options: &AssemblyOptions,
    ) -> Result<(usize, [Option<usize>; 4])> {
        update_head(self, data, q)?;
        // Which actives float: the largest |c_g| of each compatibility row (at most one each).
        let mut floated = [None; 4];
        let mut n_float = 0;
        if options.float_active {
            let ja_scale = data.ja.amax();
            for i in 0..data.internal_wrench_count().min(floated.len()) {
                let row = data.rank_p + i;
                let best = most_coupled(data, row, |g| floated[..n_float].contains(&Some(g)));
                if let Some(b) = best
                    && data.qt_ja[(row, b)].abs() > RANK_TOL * ja_scale
                {
                    floated[n_float] = Some(b);
                    n_float += 1;
                }
            }
        }
        let np = self.passive.len();
        let nu = np + n_float;
        let unknown = |c: usize| {
            if c < np {
                self.passive[c]
            } else {
                self.active[floated[c - np].expect("floated")]
            }
        };
        let (m, l) = (self.loop_equations(), self.length_scale);
        let mut iterations = 0;
        let mut residual;
        loop {
            // Residual (−e) and its Jacobian in the unknowns.
            let mut worst: f64 = 0.0;
            for b in 0..m / 6 {
                let ek = closure_error(&data.handles[0], &data.handles[b + 1]);
                worst = worst.max(scaled_norm(&ek, l));
                for r in 0..6 {
                    data.newton_e[(6 * b + r, 0)] = -ek[r];
                }
            }
            residual = worst;
            if residual < options.tolerance || iterations >= options.max_iterations {
                break;
            }
            for c in 0..nu {
                let (k, j) = unknown(c);
                let col = data.jw[k].column(j);
                let w = Vector3::new(col[0], col[1], col[2]);
                // v of the arm's own handle point: v(p_W) + ω × (p_k − p_W).
                let lever = data.handles[k].translation() - data.handles[0].translation();
                let v = Vector3::new(col[3], col[4], col[5]) + w.cross(&lever);
                for b in 0..m / 6 {
                    let sign = loop_sign(k, b);
                    for r in 0..3 {
                        data.newton_a[(6 * b + r, c)] = sign * w[r];
                        data.newton_a[(6 * b + 3 + r, c)] = sign * v[r];
                    }
                }
            }
            let rank = qr_col_piv(
                &mut data.newton_a,
                m,
                nu,
                &mut data.newton_beta,
                &mut data.newton_perm,
                RANK_TOL,
            );
            apply_qt(
                &data.newton_a,
                m,
                nu,
                &data.newton_beta,
                &mut data.newton_e,
                1,
            );
            solve_r(
                &data.newton_a,
                nu,
                &data.newton_perm,
                rank,
                &data.newton_e,
                &mut data.newton_x,
                1,
            );
            let delta = &mut data.newton_x.as_mut_slice()[..nu];
            limit_step(delta, options.max_step);
            let step = delta.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for (c, d) in delta.iter().enumerate() {
                let (k, j) = unknown(c);
                q[self.q_offsets[k] + j] += d;
            }
            update_kinematics(self, data, q)?;
            iterations += 1;
            if !options.float_active && step < 1e-15 {
                break; // least squares: stationary
            }
        }
        if iterations == 0 {
            // No step was needed: finish the update begun at q, so `data` holds all of it.
            update_tail(self, data);
        }
        if options.float_active && residual >= options.tolerance {
            return Err(Error::NotConverged {
                what: "assembly".into(),
                iterations,
                residual,
            });
        }
        Ok((iterations, floated))
    }

    /// Inverse kinematics: every joint of every arm for the handle frame at `point` with z
    /// axis `axis` and `spin` about it (see [`handle_rotation`]). Each arm is solved by Newton
    /// on its full tip pose from `guess` (default: home, then zeros); joint limits are
    /// enforced. Errors: [`Error::Unreachable`] naming the arm, [`Error::LimitViolation`].
    pub fn inverse(
        &self,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        spin: f64,
        guess: Option<&[f64]>,
    ) -> Result<DeviceState> {
        if !point.iter().all(|x| x.is_finite()) {
            return Err(Error::NotFinite {
                what: "handle point",
            });
        }
        if let Some(g) = guess {
            self.check_q(g)?;
        }
        let h = Se3::new(handle_rotation(axis, spin)?, *point);
        let mut q = vec![0.0; self.joint_count()];
        let mut iterations = 0;
        for (k, a) in self.arms.iter().enumerate() {
            let target = a.base.inverse() * h * a.handle.inverse();
            let range = self.arm_range(k);
            let mut ik = ArmIk::new(&a.arm);
            let seeds: Vec<Vec<f64>> = [guess, self.home.as_deref()]
                .into_iter()
                .flatten()
                .map(|g| g[range.clone()].to_vec())
                .chain([vec![0.0; a.arm.dof()]])
                .collect();
            let mut best: Option<(Vec<f64>, f64, usize)> = None;
            for mut qk in seeds {
                let (res, it) = ik.solve(
                    &a.arm,
                    &target,
                    &mut qk,
                    self.length_scale,
                    usize::MAX,
                    false,
                );
                if best.as_ref().is_none_or(|b| res < b.1) {
                    best = Some((qk, res, it));
                }
                if res < 1e-13 {
                    break;
                }
            }
            let (mut qk, res, it) = best.expect("at least the zero seed");
            if res >= 1e-12 {
                return Err(Error::Unreachable {
                    reason: format!(
                        "arm '{}' cannot reach the handle pose (point {:?}, axis {:?}): IK residual {res:.3e} after {it} iterations",
                        a.arm.name(),
                        point.as_slice(),
                        axis.as_slice()
                    ),
                });
            }
            iterations += it;
            fit_limits(self, k, &mut qk)?;
            q[range].copy_from_slice(&qk);
        }
        let mut data = DeviceData::new(self);
        update(self, &mut data, &q)?;
        let closure = data.closure_residual();
        Ok(DeviceState {
            handle_pose: data.handles[0],
            closure_residual: closure,
            floated: Vec::new(),
            iterations,
            q,
        })
    }
}

/// Preallocated Newton solver for one arm's tip pose (aligned Jacobian, least squares by
/// pivoted QR, step limit); [`DeviceModel::inverse`] and the workspace evaluator share it.
#[derive(Clone, Debug)]
pub(crate) struct ArmIk {
    data: ArmData,
    j: DMatrix<f64>,
    e: DMatrix<f64>,
    x: DMatrix<f64>,
    beta: Vec<f64>,
    perm: Vec<usize>,
}

/// Iteration cap of one arm's Newton solve.
const IK_MAX_ITERATIONS: usize = 100;

impl ArmIk {
    pub(crate) fn new(arm: &ArmModel) -> Self {
        let n = arm.dof();
        Self {
            data: ArmData::new(arm),
            j: DMatrix::zeros(6, n),
            e: DMatrix::zeros(6, 1),
            x: DMatrix::zeros(n.max(6), 1),
            beta: vec![0.0; n.clamp(1, 6)],
            perm: vec![0; n.max(1)],
        }
    }

    /// Newton from `q` (in place) towards `target` (`base_from_tip`); returns the final scaled
    /// residual and the iterations. Revolute joints are wrapped into (−π, π] at the end.
    /// `stall`: give up after that many iterations without a 10 % gain on the best residual
    /// (Newton cycling around a least-squares minimum: an unreachable target); `usize::MAX`
    /// never does. `chord`: once a step has cut the residual tenfold, keep its factorisation
    /// (simplified Newton: one FK per step, no Jacobian or QR) while each step still cuts it
    /// tenfold, refactorising otherwise. Allocation-free.
    pub(crate) fn solve(
        &mut self,
        arm: &ArmModel,
        target: &Se3,
        q: &mut [f64],
        l: f64,
        stall: usize,
        chord: bool,
    ) -> (f64, usize) {
        let n = arm.dof();
        let mut residual = f64::INFINITY;
        let mut it = 0;
        let mut converged = false;
        let (mut best, mut since_best) = (f64::INFINITY, 0);
        // The residual at the last factorisation's step and whether the factor may be reused.
        let (mut previous, mut factored, mut rank) = (f64::INFINITY, false, 0);
        while it < IK_MAX_ITERATIONS {
            let reuse = chord && factored;
            if reuse {
                if forward_kinematics(arm, &mut self.data, q).is_err() {
                    break;
                }
            } else if jacobian(arm, &mut self.data, q, JacobianFrame::Aligned).is_err() {
                break;
            }
            let err = closure_error(self.data.tip(), target);
            residual = scaled_norm(&err, l);
            if residual < 1e-14 {
                converged = true;
                break;
            }
            if residual < 0.9 * best {
                (best, since_best) = (residual, 0);
            } else {
                since_best += 1;
                if since_best >= stall {
                    break;
                }
            }
            if !(reuse && residual < 0.1 * previous) {
                if reuse && compute_jacobian(arm, &mut self.data, JacobianFrame::Aligned).is_err() {
                    break;
                }
                self.j.copy_from(self.data.jacobian());
                rank = qr_col_piv(&mut self.j, 6, n, &mut self.beta, &mut self.perm, RANK_TOL);
                factored = false;
            }
            for r in 0..6 {
                self.e[(r, 0)] = err[r];
            }
            apply_qt(&self.j, 6, n, &self.beta, &mut self.e, 1);
            solve_r(&self.j, n, &self.perm, rank, &self.e, &mut self.x, 1);
            limit_step(&mut self.x.as_mut_slice()[..n], 0.3);
            for (qi, dx) in q.iter_mut().zip(self.x.iter()) {
                *qi += dx;
            }
            // Reuse from the next step on only after a tenfold cut (checked there).
            factored = factored || residual < 0.1 * previous;
            previous = residual;
            it += 1;
        }
        if !converged && forward_kinematics(arm, &mut self.data, q).is_ok() {
            residual = scaled_norm(&closure_error(self.data.tip(), target), l);
        }
        for (i, joint) in arm.joints().iter().enumerate() {
            if joint.kind == JointKind::Revolute {
                q[i] = wrap(q[i]);
            }
        }
        (residual, it)
    }
}

/// Moves each revolute joint of arm `k` by ±2π into its limits where that helps, then checks
/// every limit. `qk` is the arm's slice.
pub(crate) fn fit_limits(model: &DeviceModel, k: usize, qk: &mut [f64]) -> Result<()> {
    for (j, joint) in model.arms[k].arm.joints().iter().enumerate() {
        let mut x = qk[j];
        if let Some([lo, hi]) = joint.limits {
            if joint.kind == JointKind::Revolute {
                // Try the 2π-equivalent value inside the limits.
                for shift in [0.0, 2.0 * PI, -2.0 * PI] {
                    if (lo..=hi).contains(&(x + shift)) {
                        x += shift;
                        break;
                    }
                }
            }
            if !(lo..=hi).contains(&x) {
                return Err(Error::LimitViolation {
                    joint: model.joint_label(k, j),
                    value: x,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        qk[j] = x;
    }
    Ok(())
}
