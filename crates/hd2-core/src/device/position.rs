//! Position level: closed-chain forward kinematics (assembly from active angles) and inverse
//! kinematics (from a handle pose to every joint), by damped Newton with step limits.

use std::f64::consts::PI;

use nalgebra::Vector3;

use super::model::DeviceModel;
use super::update::{
    DeviceData, RANK_TOL, loop_sign, update, update_elimination_head, update_head,
    update_kinematics, update_tail,
};
use crate::arm::ik::{limit_step, scaled_norm, wrap};
use crate::arm::{ArmIk, JointKind};
use crate::error::{Error, Result};
use crate::lie::{Se3, So3};
use crate::linalg::{apply_q, apply_qt, solve_r};

/// Settings of the Newton solves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssemblyOptions {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Convergence threshold on the closure error (rad, and m divided by the length scale).
    pub tolerance: f64,
    /// Largest joint step per iteration (rad or length-scaled m); longer steps are shortened.
    pub max_step: f64,
    /// `true`: float the actives coupled to the loop's compatibility rows so the given actives
    /// become compatible, by the smallest weighted correction of the readings (every coupled
    /// motor takes its least-squares share, which is what independent encoder errors make most
    /// likely, and which depends on the readings only, never on the path), and report how far
    /// each moved. `false`: least squares over the passives only, reporting the closure
    /// residual left by incompatible actives.
    pub float_active: bool,
    /// The encoder-consistency tolerance: [`DeviceModel::assemble`] and the
    /// [`Servo`](super::Servo) never return a configuration whose floated motors moved further
    /// than this from their readings, measured as the 2-norm of the moves (rad for a revolute
    /// motor, m divided by the device's length scale for a prismatic one: the size of the
    /// readings' correction); assembly retries from the passives alone first, then fails with
    /// [`Error::FloatedMotorMoved`] naming the motor that moved most and the moves. Default 0.05 (about 3°:
    /// readings of a real device agree to 1e-3, and a Newton run that lands on another assembly
    /// branch moves a motor by tenths of a radian). `f64::INFINITY` accepts any move (then read
    /// [`DeviceState::floated`]).
    pub max_floated_motion: f64,
}

impl Default for AssemblyOptions {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            tolerance: 1e-13,
            max_step: 0.3,
            float_active: true,
            max_floated_motion: 0.05,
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
    /// For assembly with `float_active`: `(active index, how far it moved)` for each floated
    /// one — every active coupled to the compatibility rows, the most coupled first; the moves
    /// are the smallest weighted correction that makes the readings compatible.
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
    let Some(a) = crate::lie::unit_direction(axis) else {
        return Err(Error::ZeroVector {
            what: "handle axis",
        });
    };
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

impl DeviceModel {
    /// Puts coordinate `j` of arm `k` of the concatenated `q` in its canonical chart
    /// ([`ArmModel::normalize_coordinate`](crate::arm::ArmModel::normalize_coordinate)).
    pub(crate) fn normalize_at(&self, q: &mut [f64], k: usize, j: usize) {
        let range = self.arm_range(k);
        self.arms[k].arm.normalize_coordinate(&mut q[range], j);
    }

    /// Checks a motor vector (active order): its length, and every value finite (naming the
    /// joint that is not).
    pub(crate) fn check_active(&self, active: &[f64]) -> Result<()> {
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
        Ok(())
    }

    /// How far the floated actives of `data` moved from their readings in `active` at `q`:
    /// the one that moved furthest, its move, and the weighted 2-norm of all the moves (rad, or m
    /// over the length scale; the size of the readings' correction, which
    /// [`AssemblyOptions::max_floated_motion`] bounds). `(0, 0.0, 0.0)` when none floats.
    pub(crate) fn worst_floated(
        &self,
        data: &DeviceData,
        q: &[f64],
        active: &[f64],
    ) -> (usize, f64, f64) {
        let (mut worst, mut sq) = ((0, 0.0), 0.0);
        for &g in data.floated_actives() {
            let (k, j) = self.active[g];
            let d = q[self.q_offsets[k] + j] - active[g];
            let moved = if self.arms[k].arm.coordinate_joint(j).kind == JointKind::Revolute {
                wrap(d).abs()
            } else {
                d.abs() / self.length_scale
            };
            sq += moved * moved;
            if moved.is_nan() || moved > worst.1 {
                worst = (g, moved);
            }
        }
        (worst.0, worst.1, sq.sqrt())
    }

    /// Closed-chain forward kinematics: from the active angles (active order) find every
    /// passive angle and the handle pose, by Newton on the loop closure from `guess`
    /// (concatenated joint vector; default: the home configuration, else zeros).
    ///
    /// Six arbitrary actives of a redundantly actuated device do not close the loop; see
    /// [`AssemblyOptions::float_active`]; a floated motor never moves further than
    /// [`AssemblyOptions::max_floated_motion`] without an error. Errors: wrong lengths or NaN,
    /// [`Error::NotConverged`] and [`Error::FloatedMotorMoved`]. Allocates a [`DeviceData`]; a control loop keeps one and calls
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
        self.check_active(active)?;
        let mut q = match guess.or(self.home.as_deref()) {
            Some(g) => {
                self.check_q(g)?;
                g.to_vec()
            }
            None => vec![0.0; self.joint_count()],
        };
        // Revolute actives beyond (−π, π] (a motor 1 000 turns on: 6.3e3 rad) are solved at
        // their wrapped angle, where sin/cos keep full precision (at 6.3e3 rad one ulp is
        // 9e-13, above the closure tolerance); the result carries the given angles again.
        let revolute =
            |k: usize, j: usize| self.arms[k].arm.coordinate_joint(j).kind == JointKind::Revolute;
        // The guess's revolute passives likewise: a guess turned by 2πk (k = 1000) starts where
        // the unwrapped one does, not 9e-13 rad per ulp away from it.
        for &(k, j) in &self.passive {
            let i = self.q_offsets[k] + j;
            if revolute(k, j) && q[i].abs() > PI {
                q[i] = wrap(q[i]);
            } else if self.arms[k].arm.is_spherical_start(j) {
                self.normalize_at(&mut q, k, j);
            }
        }
        for (g, &(k, j)) in self.active.iter().enumerate() {
            let a = active[g];
            q[self.q_offsets[k] + j] = if revolute(k, j) && a.abs() > PI {
                wrap(a)
            } else {
                a
            };
        }
        let limit = options.max_floated_motion;
        if limit.is_nan() || limit < 0.0 {
            return Err(Error::InvalidArgument {
                reason: format!(
                    "max_floated_motion must be a non-negative number, got {}",
                    crate::Num(limit)
                ),
            });
        }
        data.check(self)?;
        let retry = options.float_active && limit.is_finite();
        if retry {
            data.retry_q.copy_from_slice(&q);
        }
        let mut iterations = self.close_loop(data, &mut q, options)?;
        if retry && self.worst_floated(data, &q, active).2 > limit {
            // Newton from far away can close the loop on another branch by moving the floated
            // motor: fit the passives to the readings alone first (least squares, motors held),
            // then float from there, where the floated motor needs only the readings' own
            // inconsistency. (`q` is reused: no allocation.)
            q.copy_from_slice(&data.retry_q);
            let held = AssemblyOptions {
                float_active: false,
                ..*options
            };
            iterations += self.close_loop(data, &mut q, &held)?;
            iterations += self.close_loop(data, &mut q, options)?;
            let (g, largest, moved) = self.worst_floated(data, &q, active);
            if moved > limit {
                let (k, j) = self.active[g];
                return Err(Error::FloatedMotorMoved {
                    joint: self.joint_label(k, j),
                    largest,
                    moved,
                    limit,
                });
            }
        }
        let floated_idx = data.floated_actives();
        for (g, &(k, j)) in self.active.iter().enumerate() {
            if !floated_idx.contains(&g) {
                q[self.q_offsets[k] + j] = active[g];
            }
        }
        // Wrap the solved revolute joints (passives and floated actives) into (−π, π].
        for &(k, j) in self
            .passive
            .iter()
            .chain(floated_idx.iter().map(|&g| &self.active[g]))
        {
            self.normalize_at(&mut q, k, j);
        }
        let floated: Vec<(usize, f64)> = floated_idx
            .iter()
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
    /// iterations; the floated actives are [`DeviceData::floated_actives`] (the elimination's
    /// [`DeviceData::choose_floated`]). Afterwards `data` holds the kinematics (FK and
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
    ) -> Result<usize> {
        data.check(self)?;
        update_head(self, data, q)?;
        // Which actives float: the elimination's choice (one per compatibility row).
        if options.float_active {
            data.choose_coupled();
        } else {
            data.n_floated = 0;
        }
        self.newton_closure(data, q, options, true)
    }

    /// [`DeviceModel::close_loop`] for a servo cycle: the floated actives are chosen from the
    /// elimination `data` holds from the previous cycle (a neighbouring configuration), so the
    /// cycle starts with the kinematics only, not the first part of the update. Precondition:
    /// `data` holds a valid [`update`] (callers check `data.valid`).
    pub(crate) fn close_loop_warm(
        &self,
        data: &mut DeviceData,
        q: &mut [f64],
        options: &AssemblyOptions,
    ) -> Result<usize> {
        data.check(self)?;
        if options.float_active {
            data.choose_coupled();
        } else {
            data.n_floated = 0;
        }
        update_kinematics(self, data, q)?;
        self.newton_closure(data, q, options, false)
    }

    /// The Newton iterations of [`DeviceModel::close_loop`] from the kinematics in `data`
    /// (`head_done`: the first part of the update is there too).
    ///
    /// With floated actives each step solves `J_p Δp + J_a,f Δa = −e` for the passives and the
    /// smallest weighted move of the floated actives from their readings: with `Qᵀ J_p = [R; 0]`,
    /// the compatibility rows `C Δa = r` (`C`, `r`: the bottom rows of `Qᵀ J_a,f` and `−Qᵀ e`)
    /// are met by `W(δa + Δa) = (C W⁻¹)⁺ (r + C δa)`, `δa` the move so far and `W` the weights
    /// (1 for a revolute motor, 1 / length scale for a prismatic one), and the passives take the
    /// top rows (basic solution). At convergence `W² δa` lies in the row space of `C`: the
    /// first-order condition of the nearest (weighted) compatible readings, which depends on
    /// the readings and the branch only, not on the start.
    fn newton_closure(
        &self,
        data: &mut DeviceData,
        q: &mut [f64],
        options: &AssemblyOptions,
        head_done: bool,
    ) -> Result<usize> {
        let np = self.passive.len();
        let nf = data.n_floated;
        let nu = np + nf;
        let (m, l) = (self.loop_equations(), self.length_scale);
        // The floated actives' readings (their values at the start) and weights.
        for i in 0..nf {
            let (k, j) = self.active[data.floated[i]];
            data.newton_t[i] = q[self.q_offsets[k] + j];
        }
        self.floated_weights(data);
        let mut iterations = 0;
        let mut residual;
        // The last weighted step of the floated actives times the size of their move: how far
        // the move can be from its first-order condition (the start, at the readings, meets it).
        let mut stationarity = 0.0;
        loop {
            // Residual (−e) and its Jacobian in the unknowns.
            let mut worst: f64 = 0.0;
            for b in 0..m / 6 {
                let ek = data.handles[0].difference(&data.handles[b + 1]);
                worst = worst.max(scaled_norm(&ek, l));
                for r in 0..6 {
                    data.newton_e[(6 * b + r, 0)] = -ek[r];
                }
            }
            residual = worst;
            let converged = residual < options.tolerance && stationarity < STATIONARY;
            if converged || iterations >= options.max_iterations {
                break;
            }
            let lda = data.newton.a.nrows();
            for c in 0..np {
                let (k, j) = self.passive[c];
                let dst = &mut data.newton.a.as_mut_slice()[c * lda..c * lda + m];
                closure_column(&data.jw, &data.handles, k, j, dst);
            }
            if nf == 0 {
                let rank = data.newton.factor(m, np, RANK_TOL);
                apply_qt(
                    &data.newton.a,
                    m,
                    np,
                    &data.newton.beta,
                    &mut data.newton_e,
                    1,
                );
                solve_r(
                    &data.newton.a,
                    np,
                    &data.newton.perm,
                    rank,
                    &data.newton_e,
                    &mut data.newton_x,
                    1,
                );
            } else {
                self.floated_step(data, q);
            }
            let delta = &mut data.newton_x.as_mut_slice()[..nu];
            limit_step(delta, options.max_step);
            let step = delta.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let active_step = (0..nf).fold(0.0f64, |a, i| {
                a.max((delta[np + i] * data.newton_t[nf + i]).abs())
            });
            if self.has_spherical {
                // Steps in a spherical joint's rates go on the group (all three together).
                data.newton_dv.fill(0.0);
                for (c, d) in delta.iter().enumerate() {
                    let (k, j) = self.unknown_joint(&data.floated[..data.n_floated], c);
                    data.newton_dv[self.q_offsets[k] + j] = *d;
                }
                for k in 0..self.arms.len() {
                    let range = self.arm_range(k);
                    self.arms[k]
                        .arm
                        .integrate(&mut q[range.clone()], &data.newton_dv[range]);
                }
            } else {
                for (c, d) in delta.iter().enumerate() {
                    let (k, j) = self.unknown_joint(&data.floated[..data.n_floated], c);
                    q[self.q_offsets[k] + j] += d;
                }
            }
            let correction = (0..nf).fold(0.0f64, |a, i| {
                let (k, j) = self.active[data.floated[i]];
                let d = q[self.q_offsets[k] + j] - data.newton_t[i];
                a.max((d * data.newton_t[nf + i]).abs())
            });
            stationarity = active_step * correction;
            update_kinematics(self, data, q)?;
            iterations += 1;
            if !options.float_active && step < 1e-15 {
                break; // least squares: stationary
            }
        }
        if iterations == 0 {
            // No step was needed: finish the update begun at q, so `data` holds all of it.
            if !head_done {
                update_elimination_head(self, data);
            }
            update_tail(self, data);
        }
        if options.float_active && residual >= options.tolerance {
            return Err(Error::NotConverged {
                what: "assembly".into(),
                iterations,
                residual,
            });
        }
        Ok(iterations)
    }

    /// One step of [`DeviceModel::newton_closure`] with floated actives, into `newton_x`
    /// (passives, then floated actives): `newton.a` holds `J_p`'s columns and `newton_e` the
    /// residual `−e`. Allocation-free.
    fn floated_step(&self, data: &mut DeviceData, q: &[f64]) {
        let nf = data.n_floated;
        let m = self.loop_equations();
        let ldb = data.newton_b.nrows();
        for i in 0..nf {
            let (k, j) = self.active[data.floated[i]];
            let dst = &mut data.newton_b.as_mut_slice()[i * ldb..i * ldb + m];
            closure_column(&data.jw, &data.handles, k, j, dst);
            data.newton_t[2 * nf + i] = q[self.q_offsets[k] + j] - data.newton_t[i];
        }
        for r in 0..m {
            data.newton_b[(r, nf)] = data.newton_e[(r, 0)];
        }
        floated_solve(data, m, self.passive.len());
    }

    /// The weights of the floated actives of `data` (1 for a revolute motor, 1 / length scale
    /// for a prismatic one: the units of [`AssemblyOptions::max_floated_motion`]) into
    /// `newton_t[nf..2nf]`.
    pub(super) fn floated_weights(&self, data: &mut DeviceData) {
        let nf = data.n_floated;
        for i in 0..nf {
            let (k, j) = self.active[data.floated[i]];
            data.newton_t[nf + i] =
                if self.arms[k].arm.coordinate_joint(j).kind == JointKind::Revolute {
                    1.0
                } else {
                    1.0 / self.length_scale
                };
        }
    }

    /// `(arm, joint)` of unknown `c` of the closure Newton: the passives, then the floated actives.
    fn unknown_joint(&self, floated: &[usize], c: usize) -> (usize, usize) {
        let np = self.passive.len();
        if c < np {
            self.passive[c]
        } else {
            self.active[floated[c - np]]
        }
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
        self.inverse_with(&mut DeviceData::new(self), point, axis, spin, guess)
    }

    /// [`DeviceModel::inverse`] for a whole handle pose (the handle frame in the world, as a
    /// rotation and a point): its z axis is the handle axis and its spin about it is read off
    /// `handle_rotation(axis, 0)ᵀ R = Rz(spin)`, so the solution's handle frame is `pose`.
    pub fn inverse_pose(&self, pose: &Se3, guess: Option<&[f64]>) -> Result<DeviceState> {
        let r = pose.rotation();
        let axis = r.rotate(&Vector3::z());
        let m = (handle_rotation(&axis, 0.0)?.inverse() * *r)
            .matrix()
            .to_owned();
        let spin = m[(1, 0)].atan2(m[(0, 0)]);
        self.inverse(pose.translation(), &axis, spin, guess)
    }

    /// [`DeviceModel::inverse`] in a caller's preallocated data (checked against the model),
    /// which holds the solution's update afterwards.
    pub fn inverse_with(
        &self,
        data: &mut DeviceData,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        spin: f64,
        guess: Option<&[f64]>,
    ) -> Result<DeviceState> {
        data.check(self)?;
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
            let seeds = [
                guess.map(|g| &g[range.clone()]),
                self.home.as_deref().map(|h| &h[range.clone()]),
            ];
            let mut qk = vec![0.0; a.arm.dof()];
            let (res, it) = ik.solve_seeded(
                &a.arm,
                &target,
                &seeds,
                &mut qk,
                self.length_scale,
                usize::MAX,
                false,
            )?;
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
        update(self, data, &q)?;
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

impl DeviceModel {
    /// Inverse kinematics of the handle **point** alone, for a device whose task is a point
    /// ([`Task::point_only`](super::Task::point_only): a translational delta, a planar
    /// five-bar), where the handle's orientation is not a choice but follows the mechanism:
    /// Gauss–Newton on every joint at once (loop closure, and arm 0's handle point at `point`),
    /// minimum-norm steps from `guess` (default: home, then zeros). A point off the device's
    /// plane or out of its reach is [`Error::Unreachable`]; limits are enforced.
    ///
    /// On any device it returns *a* closed configuration with the handle at `point` (for the
    /// HD² the axis is then whatever is nearest the guess).
    pub fn inverse_point(
        &self,
        point: &Vector3<f64>,
        guess: Option<&[f64]>,
    ) -> Result<DeviceState> {
        let mut data = DeviceData::new(self);
        self.inverse_point_with(&mut data, point, guess)
    }

    /// [`DeviceModel::inverse_point`] in a caller's preallocated data (it still allocates its
    /// Newton matrices), which holds the solution's update afterwards.
    pub fn inverse_point_with(
        &self,
        data: &mut DeviceData,
        point: &Vector3<f64>,
        guess: Option<&[f64]>,
    ) -> Result<DeviceState> {
        data.check(self)?;
        if !point.iter().all(|x| x.is_finite()) {
            return Err(Error::NotFinite {
                what: "handle point",
            });
        }
        let mut q = match guess.or(self.home.as_deref()) {
            Some(g) => {
                self.check_q(g)?;
                g.to_vec()
            }
            None => vec![0.0; self.joint_count()],
        };
        let (m, l, nq) = (self.loop_equations(), self.length_scale, self.joint_count());
        let rows = m + 3;
        let mut a = nalgebra::DMatrix::<f64>::zeros(rows, nq);
        let mut e = nalgebra::DVector::<f64>::zeros(rows);
        let mut residual;
        let mut iterations = 0;
        let max_iterations = 100;
        loop {
            update_kinematics(self, data, &q)?;
            let mut worst: f64 = 0.0;
            for b in 0..m / 6 {
                let ek = data.handles[0].difference(&data.handles[b + 1]);
                worst = worst.max(scaled_norm(&ek, l));
                for r in 0..6 {
                    // Rows in the length-scaled units of the closure (v rows over l).
                    e[6 * b + r] = if r < 3 { -ek[r] } else { -ek[r] / l };
                }
            }
            let dp = point - data.handles[0].translation();
            worst = worst.max(dp.amax() / l);
            for r in 0..3 {
                e[m + r] = dp[r] / l;
            }
            residual = worst;
            if residual < 1e-13 || iterations >= max_iterations {
                break;
            }
            a.fill(0.0);
            for (k, arm) in self.arms.iter().enumerate() {
                let lever = data.handles[k].translation() - data.handles[0].translation();
                for j in 0..arm.arm.dof() {
                    let col = &data.jw[k].as_slice()[6 * j..6 * j + 6];
                    let w = Vector3::new(col[0], col[1], col[2]);
                    let v0 = Vector3::new(col[3], col[4], col[5]);
                    let v = v0 + w.cross(&lever);
                    let c = self.q_offsets[k] + j;
                    for b in 0..m / 6 {
                        let sign = loop_sign(k, b);
                        for r in 0..3 {
                            a[(6 * b + r, c)] = sign * w[r];
                            a[(6 * b + 3 + r, c)] = sign * v[r] / l;
                        }
                    }
                    if k == 0 {
                        for r in 0..3 {
                            a[(m + r, c)] = v0[r] / l;
                        }
                    }
                }
            }
            let svd = a.clone().svd(true, true);
            let mut delta = svd
                .solve(&e, 1e-10 * svd.singular_values.max())
                .map_err(|reason| Error::InvalidArgument {
                    reason: reason.to_string(),
                })?;
            limit_step(delta.as_mut_slice(), 0.3);
            for k in 0..self.arms.len() {
                let range = self.arm_range(k);
                self.arms[k]
                    .arm
                    .integrate(&mut q[range.clone()], &delta.as_slice()[range]);
            }
            iterations += 1;
        }
        if residual.is_nan() || residual >= 1e-11 {
            return Err(Error::Unreachable {
                reason: format!(
                    "the handle point {:?} is out of reach (or off the plane the handle moves in): residual {residual:.3e} after {iterations} iterations",
                    point.as_slice()
                ),
            });
        }
        for k in 0..self.arms.len() {
            let range = self.arm_range(k);
            let arm = &self.arms[k].arm;
            arm.normalize(&mut q[range.clone()]);
            let mut qk = q[range.clone()].to_vec();
            fit_limits(self, k, &mut qk)?;
            q[range].copy_from_slice(&qk);
        }
        update(self, data, &q)?;
        Ok(DeviceState {
            handle_pose: data.handles[0],
            closure_residual: data.closure_residual(),
            floated: Vec::new(),
            iterations,
            q,
        })
    }

    /// Inverse kinematics of the device's own task: [`DeviceModel::inverse_point`] when the
    /// task is a point ([`Task::point_only`](super::Task::point_only)), else
    /// [`DeviceModel::inverse_with`] with the handle axis and spin. Tracking and the servo's
    /// simulated device start from it.
    pub fn inverse_task_with(
        &self,
        data: &mut DeviceData,
        point: &Vector3<f64>,
        axis: &Vector3<f64>,
        spin: f64,
        guess: Option<&[f64]>,
    ) -> Result<DeviceState> {
        if self.task.is_some_and(|t| t.point_only()) {
            self.inverse_point_with(data, point, guess)
        } else {
            self.inverse_with(data, point, axis, spin, guess)
        }
    }
}

/// Moves each revolute joint of arm `k` by ±2π into its limits where that helps, then checks
/// every limit. `qk` is the arm's slice.
pub(crate) fn fit_limits(model: &DeviceModel, k: usize, qk: &mut [f64]) -> Result<()> {
    let arm = &model.arms[k].arm;
    for (j, joint) in (0..arm.dof()).map(|c| (c, arm.coordinate_joint(c))) {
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

/// A closure with floated actives is stationary once its last weighted active step times the
/// size of the move so far (rad², or with m over the length scale) is below this: the step
/// rotates the move into the row space of the compatibility rows at `C(q)` while `C` turns by
/// about the step, so what is left of the move's first-order condition is of that product
/// (≤ 1e-13 rad: far below any encoder, and the answers from different starts agree to it).
const STATIONARY: f64 = 1e-13;

/// Column of unknown joint `(k, j)` in the closure Newton's matrix (`dst`: 6(N−1) entries): per
/// loop block `b` (arms 0 and b + 1), `±[ω; v]` of the joint's twist with `v` taken at arm `k`'s
/// own handle point (`v(p_W) + ω × (p_k − p_W)`).
fn closure_column(
    jw: &[nalgebra::Matrix6xX<f64>],
    handles: &[Se3],
    k: usize,
    j: usize,
    dst: &mut [f64],
) {
    let col = &jw[k].as_slice()[6 * j..6 * j + 6];
    let w = Vector3::new(col[0], col[1], col[2]);
    let lever = handles[k].translation() - handles[0].translation();
    let v = Vector3::new(col[3], col[4], col[5]) + w.cross(&lever);
    for (b, blk) in dst.chunks_exact_mut(6).enumerate() {
        let sign = loop_sign(k, b);
        for r in 0..3 {
            blk[r] = sign * w[r];
            blk[3 + r] = sign * v[r];
        }
    }
}

/// The linear solve of a closure step with floated actives: `J_p Δp + A_f Δa = b` for the
/// passives and the floated actives' smallest weighted total move. On entry `newton.a` holds
/// `J_p` (m × np), `newton_b` the floated columns `A_f` and then `b` (m × (nf + 1)), and
/// `newton_t` the floated actives' weights `W` (`[nf..2nf]`) and moves so far `δa`
/// (`[2nf..3nf]`); on return `newton_x` holds `[Δp; Δa]`.
///
/// With `Qᵀ J_p = [R; 0]` (pivoted QR), the compatibility rows `C Δa = r` (the bottom rows of
/// `Qᵀ A_f` and `Qᵀ b`) are met by the minimum-norm `y = W(δa + Δa)` of `C W⁻¹ y = r + C δa`,
/// from the QR of its transpose (`Bᵀ P = Q₂ R₂`, so `R₂ᵀ Q₂ᵀ y = Pᵀ(r + C δa)`); the passives
/// then take the top rows, `R Δp = (Qᵀ b)₁ − (Qᵀ A_f)₁ Δa` (basic solution, `J_p`'s null motion
/// left at zero). Allocation-free.
pub(super) fn floated_solve(data: &mut DeviceData, m: usize, np: usize) {
    let nf = data.n_floated;
    let rank = data.newton.factor(m, np, RANK_TOL);
    apply_qt(
        &data.newton.a,
        m,
        np,
        &data.newton.beta,
        &mut data.newton_b,
        nf + 1,
    );
    let rc = m - rank;
    let (head, work) = data.newton_t.split_at_mut(3 * nf);
    let (weight, moved) = head[nf..].split_at(nf);
    let (y, z) = work.split_at_mut(nf);
    for (r, zr) in z.iter_mut().enumerate().take(rc) {
        let mut b = data.newton_b[(rank + r, nf)];
        for i in 0..nf {
            let c = data.newton_b[(rank + r, i)];
            b += c * moved[i];
            data.newton_c.a[(i, r)] = c / weight[i];
        }
        *zr = b;
    }
    y.fill(0.0);
    if rc > 0 {
        let rank2 = data.newton_c.factor(nf, rc, RANK_TOL);
        let (r2, perm) = (&data.newton_c.a, &data.newton_c.perm);
        for jc in 0..rank2 {
            let mut s = z[perm[jc]];
            for i in 0..jc {
                s -= r2[(i, jc)] * y[i];
            }
            y[jc] = s / r2[(jc, jc)];
        }
        apply_q(&data.newton_c.a, nf, rc, &data.newton_c.beta, y);
    }
    for i in 0..nf {
        y[i] = y[i] / weight[i] - moved[i];
    }
    for r in 0..rank {
        let mut s = data.newton_b[(r, nf)];
        for (i, da) in y.iter().enumerate() {
            s -= data.newton_b[(r, i)] * da;
        }
        data.newton_e[(r, 0)] = s;
    }
    solve_r(
        &data.newton.a,
        np,
        &data.newton.perm,
        rank,
        &data.newton_e,
        &mut data.newton_x,
        1,
    );
    for (i, da) in y.iter().enumerate() {
        data.newton_x[(np + i, 0)] = *da;
    }
}
