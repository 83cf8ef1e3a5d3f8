//! Serial inverse kinematics: a preallocated damped Newton solver for one arm's tip pose.

use std::f64::consts::PI;

use nalgebra::DMatrix;

use super::{ArmData, ArmModel, JacobianFrame, compute_jacobian, forward_kinematics, jacobian};
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::linalg::{RANK_TOL, apply_qt, qr_col_piv, solve_r};

/// The rank tolerance of a Newton step that stalled near a rank-deficient Jacobian: only
/// directions at round-off level (relative to the largest) stay out of the step.
const NEAR_SINGULAR_TOL: f64 = 1e-14;

/// Wraps an angle into (−π, π].
pub(crate) fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI { y + 2.0 * PI } else { y }
}

/// `max(|rotation|∞, |translation|∞ / l)` of a closure difference.
pub(crate) fn scaled_norm(e: &nalgebra::Vector6<f64>, l: f64) -> f64 {
    e.fixed_rows::<3>(0)
        .amax()
        .max(e.fixed_rows::<3>(3).amax() / l)
}

/// Shortens a joint step so that no entry exceeds `max_step`.
pub(crate) fn limit_step(delta: &mut [f64], max_step: f64) {
    let big = delta.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    if big > max_step {
        delta.iter_mut().for_each(|x| *x *= max_step / big);
    }
}

/// Preallocated Newton solver for one arm's tip pose (aligned Jacobian, least squares by
/// pivoted QR, step limit): the serial inverse kinematics that
/// [`DeviceModel::inverse`](crate::device::DeviceModel::inverse) and the workspace evaluator
/// share. `l` (m) scales the translation error against the rotation error.
#[derive(Clone, Debug)]
pub struct ArmIk {
    data: ArmData,
    j: DMatrix<f64>,
    e: DMatrix<f64>,
    x: DMatrix<f64>,
    beta: Vec<f64>,
    perm: Vec<usize>,
    trial: Vec<f64>,
}

/// Iteration cap of one arm's Newton solve.
const IK_MAX_ITERATIONS: usize = 100;

impl ArmIk {
    /// Preallocates the solver for `arm`.
    #[must_use]
    pub fn new(arm: &ArmModel) -> Self {
        let n = arm.dof();
        Self {
            data: ArmData::new(arm),
            j: DMatrix::zeros(6, n),
            e: DMatrix::zeros(6, 1),
            x: DMatrix::zeros(n.max(6), 1),
            beta: vec![0.0; n.clamp(1, 6)],
            perm: vec![0; n.max(1)],
            trial: vec![0.0; n],
        }
    }

    /// Newton from `q` (in place) towards `target` (`base_from_tip`); returns the final scaled
    /// residual `max(|δθ|∞, |δp|∞ / l)` and the iterations. Revolute joints are wrapped into
    /// (−π, π] at the end. Errors when `q` is not one finite value per joint of `arm` or `l`
    /// is not a positive length; an unreachable target is a large residual, not an error.
    /// `stall`: give up after that many iterations without a 10 % gain on the best residual
    /// (Newton cycling around a least-squares minimum: an unreachable target); `usize::MAX`
    /// never does. `chord`: once a step has cut the residual tenfold, keep its factorisation
    /// (simplified Newton: one FK per step, no Jacobian or QR) while each step still cuts it
    /// tenfold, refactorising otherwise. Allocation-free.
    pub fn solve(
        &mut self,
        arm: &ArmModel,
        target: &Se3,
        q: &mut [f64],
        l: f64,
        stall: usize,
        chord: bool,
    ) -> Result<(f64, usize)> {
        arm.check_q(q)?;
        if !(l.is_finite() && l > 0.0) {
            return Err(Error::InvalidArgument {
                reason: format!("IK length scale must be positive, got {}", crate::Num(l)),
            });
        }
        let n = arm.dof();
        let mut residual = f64::INFINITY;
        let mut it = 0;
        let mut converged = false;
        let (mut best, mut since_best) = (f64::INFINITY, 0);
        // The residual at the last factorisation's step and whether the factor may be reused.
        let (mut previous, mut factored, mut rank) = (f64::INFINITY, false, 0);
        // Near a rank-deficient Jacobian (a wrist 1e-10 rad from gimbal lock) the truncated
        // step cannot remove the residual's component along the near-null direction, and Newton
        // stalls just short of the target. Stalled three times close to it (scaled residual below
        // 1e-6, far below any unreachable target's), the rank test drops to `NEAR_SINGULAR_TOL`
        // and the ill-conditioned but full step finishes (limited to 0.3 rad like every step).
        let (mut stalled, mut full_rank) = (0, false);
        while it < IK_MAX_ITERATIONS {
            let reuse = chord && factored;
            if reuse {
                if forward_kinematics(arm, &mut self.data, q).is_err() {
                    break;
                }
            } else if jacobian(arm, &mut self.data, q, JacobianFrame::Aligned).is_err() {
                break;
            }
            let err = self.data.tip().difference(target);
            residual = scaled_norm(&err, l);
            if residual < 1e-14 {
                converged = true;
                break;
            }
            if residual < 0.9 * best {
                (best, since_best, stalled) = (residual, 0, 0);
            } else {
                since_best += 1;
                stalled += 1;
                if since_best >= stall {
                    break;
                }
            }
            if !full_rank && stalled >= 3 && rank < n && residual < 1e-6 {
                (full_rank, factored, stalled) = (true, false, 0);
            }
            if !(reuse && residual < 0.1 * previous) {
                if reuse && compute_jacobian(arm, &mut self.data, JacobianFrame::Aligned).is_err() {
                    break;
                }
                self.j.copy_from(self.data.jacobian());
                let tol = if full_rank {
                    NEAR_SINGULAR_TOL
                } else {
                    RANK_TOL
                };
                rank = qr_col_piv(&mut self.j, 6, n, &mut self.beta, &mut self.perm, tol);
                factored = false;
            }
            for r in 0..6 {
                self.e[(r, 0)] = err[r];
            }
            apply_qt(&self.j, 6, n, &self.beta, &mut self.e, 1);
            solve_r(&self.j, n, &self.perm, rank, &self.e, &mut self.x, 1);
            limit_step(&mut self.x.as_mut_slice()[..n], 0.3);
            arm.integrate(q, &self.x.as_slice()[..n]);
            // Reuse from the next step on only after a tenfold cut (checked there).
            factored = factored || residual < 0.1 * previous;
            previous = residual;
            it += 1;
        }
        if !converged && forward_kinematics(arm, &mut self.data, q).is_ok() {
            residual = scaled_norm(&self.data.tip().difference(target), l);
        }
        arm.normalize(q);
        Ok((residual, it))
    }

    /// The one seed loop of the serial IK: Newton from each seed in turn (`None` entries
    /// skipped), then from zeros, keeping the best solution in `best` and stopping at the first
    /// that converges (scaled residual below 1e-13). Returns the best residual and its
    /// iterations. Allocation-free; errors as [`ArmIk::solve`] (a seed or `best` of the wrong
    /// length included).
    #[allow(clippy::too_many_arguments)]
    pub fn solve_seeded(
        &mut self,
        arm: &ArmModel,
        target: &Se3,
        seeds: &[Option<&[f64]>],
        best: &mut [f64],
        l: f64,
        stall: usize,
        chord: bool,
    ) -> Result<(f64, usize)> {
        arm.check_q(best).or_else(|e| match e {
            Error::NotFiniteJoint { .. } => Ok(()),
            e => Err(e),
        })?;
        let mut trial = std::mem::take(&mut self.trial);
        let mut out = (f64::INFINITY, 0);
        let zeros: Option<&[f64]> = None;
        for (i, seed) in seeds.iter().chain([&zeros]).enumerate() {
            match seed {
                Some(s) => {
                    arm.check_q(s)?;
                    trial.copy_from_slice(s);
                }
                None if i == seeds.len() => trial.fill(0.0),
                None => continue,
            }
            let solved = self.solve(arm, target, &mut trial, l, stall, chord);
            let (res, it) = match solved {
                Ok(r) => r,
                Err(e) => {
                    self.trial = trial;
                    return Err(e);
                }
            };
            if res < out.0 {
                out = (res, it);
                best.copy_from_slice(&trial);
            }
            if res < 1e-13 {
                break;
            }
        }
        self.trial = trial;
        Ok(out)
    }
}
