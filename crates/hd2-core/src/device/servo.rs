//! The per-cycle computation of a haptic controller, allocation-free: from the measured motor
//! angles to the handle pose and the motor torques that render a wanted handle wrench.

use super::analysis::{Conditioning, ConditioningWork};
use super::model::DeviceModel;
use super::position::AssemblyOptions;
use super::statics::torques;
use super::update::{DeviceData, update_elimination_head, update_tail};
use crate::arm::JointKind;
use crate::arm::ik::wrap;
use crate::error::{Error, Result};
use crate::lie::{Se3, Wrench};
use nalgebra::Vector3;

use super::dynamics::gravity_at_update;

/// What one [`Servo::step`] reports besides the torques ([`Servo::torques`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoStep {
    /// The handle frame in the world (arm 0's view; the loop is closed to the tolerance).
    pub handle_pose: Se3,
    /// Newton iterations of the warm-started closed-chain FK (2–3 for 1 mm between cycles).
    pub iterations: usize,
    /// Max over arms of the closure error left (rad, m).
    pub closure_residual: f64,
    /// How far the floated actives had to move from their measured angles for the loop to
    /// close, as the 2-norm of the moves (rad; m over the length scale for a prismatic motor):
    /// the encoders' inconsistency, shared over every coupled motor by the smallest correction,
    /// at most `AssemblyOptions::max_floated_motion` (a larger one fails the step). `0` when no
    /// active floats.
    pub floated_motion: f64,
    /// The part of the wrench the device cannot render (for the HD²: the moment about the
    /// handle axis).
    pub dropped: Wrench,
    /// With gravity compensation ([`Servo::set_gravity`]): gravity's torque on the idle motion
    /// ([`GravityHold::idle`](super::GravityHold::idle), N·m; the HD²'s handle spin), which no
    /// motor holds. `0` without compensation.
    pub gravity_idle: f64,
}

/// A haptic servo loop's state for one device: the model, preallocated [`DeviceData`], the
/// last configuration (the next cycle's warm start), the squeeze choice and the torque output.
///
/// Each [`Servo::step`] does what a haptic controller does each cycle, with no allocation:
/// 1. closed-chain FK from the measured motor angles, by Newton from the previous cycle's
///    configuration ([`DeviceModel::close_loop`]; with a redundant motor, the motors coupled to
///    the loop share the readings' inconsistency by the smallest correction, as in
///    [`AssemblyOptions::float_active`]);
/// 2. the per-cycle update at the closed configuration: the admissible device Jacobian `J_T N`
///    ([`Servo::device_jacobian`]);
/// 3. the motor torques `τ = N Dᵀ B_cᵀ w + Σ s_i c_iᵀ` for the handle wrench `w` plus the chosen
///    internal squeezes `s` ([`torques`]).
///
/// On an error (a NaN angle, a non-converging or unreachable configuration) the servo keeps the
/// last good configuration, so the next good cycle starts from it.
#[derive(Clone, Debug)]
pub struct Servo {
    model: DeviceModel,
    data: DeviceData,
    /// The configuration being solved this cycle.
    trial: Vec<f64>,
    /// The last good configuration.
    q: Vec<f64>,
    squeeze: Vec<f64>,
    /// This cycle's motor angles, revolute ones beyond (−π, π] wrapped (multi-turn encoders).
    measured: Vec<f64>,
    tau: Vec<f64>,
    /// Gravity (world axes, m/s²) to compensate each cycle, and its torques' buffer.
    gravity: Option<Vector3<f64>>,
    gravity_tau: Vec<f64>,
    /// Whether `gravity_tau` holds the compensation at the last good step's configuration.
    gravity_fresh: bool,
    options: AssemblyOptions,
    /// Whether the last step succeeded (its data then describe a configuration).
    last_ok: bool,
    conditioning: ConditioningWork,
}

impl Servo {
    /// A servo for `model` starting from `start` (a concatenated joint vector near the first
    /// cycle's configuration; default: the model's home, else zeros). Allocates everything.
    pub fn new(model: DeviceModel, start: Option<&[f64]>) -> Result<Self> {
        let q = match start.or(model.home()) {
            Some(q) => {
                model.check_q(q)?;
                q.to_vec()
            }
            None => vec![0.0; model.joint_count()],
        };
        let data = DeviceData::new(&model);
        let conditioning = ConditioningWork::new(&model);
        let na = model.active_joints().len();
        let ni = model.loop_equations();
        Ok(Self {
            trial: q.clone(),
            q,
            data,
            squeeze: vec![0.0; ni],
            measured: vec![0.0; na],
            tau: vec![0.0; na],
            gravity: None,
            gravity_tau: vec![0.0; na],
            gravity_fresh: false,
            options: AssemblyOptions {
                max_iterations: 20,
                tolerance: 1e-12,
                ..AssemblyOptions::default()
            },
            last_ok: false,
            conditioning,
            model,
        })
    }

    /// The device model.
    #[must_use]
    pub fn model(&self) -> &DeviceModel {
        &self.model
    }

    /// The Newton settings of the closed-chain FK (default: 20 iterations, tolerance 1e-12,
    /// floating the redundant actives).
    #[must_use]
    pub fn options(&self) -> &AssemblyOptions {
        &self.options
    }

    /// Replaces the Newton settings.
    pub fn set_options(&mut self, options: AssemblyOptions) {
        self.options = options;
    }

    /// Turns gravity compensation on (`Some(g)`, world axes, m/s²: e.g. `[0, 0, −9.80665]`) or
    /// off (`None`, the default): each cycle then adds the motor torques that hold the device
    /// against `g` ([`gravity_torques`](super::gravity_torques), from the arms' bodies and
    /// rotors) to the rendered wrench's, and reports the gravity torque on the idle motion
    /// that no motor can hold ([`ServoStep::gravity_idle`]). A cycle at a parallel singularity
    /// fails (zero torques) as the statics do. Errors for a non-finite `g`.
    pub fn set_gravity(&mut self, gravity: Option<Vector3<f64>>) -> Result<()> {
        if let Some(g) = gravity
            && !g.iter().all(|x| x.is_finite())
        {
            return Err(Error::NotFinite { what: "gravity" });
        }
        self.gravity = gravity;
        self.gravity_fresh = false;
        Ok(())
    }

    /// The gravity being compensated ([`Servo::set_gravity`]).
    #[must_use]
    pub fn gravity(&self) -> Option<Vector3<f64>> {
        self.gravity
    }

    /// Sets the internal squeezes (one value per internal wrench, N; fewer entries leave the
    /// rest at zero; entries past a configuration's internal-wrench count are not used there). Errors: more values than loop equations, or a non-finite value.
    pub fn set_squeeze(&mut self, squeeze: &[f64]) -> Result<()> {
        if squeeze.len() > self.squeeze.len() {
            return Err(Error::WrongLength {
                what: "squeeze (one per internal wrench)",
                expected: self.squeeze.len(),
                got: squeeze.len(),
            });
        }
        if !squeeze.iter().all(|x| x.is_finite()) {
            return Err(Error::NotFinite { what: "squeeze" });
        }
        self.squeeze.fill(0.0);
        self.squeeze[..squeeze.len()].copy_from_slice(squeeze);
        Ok(())
    }

    /// The internal squeezes in use (one slot per loop equation; see [`Servo::set_squeeze`]).
    #[must_use]
    pub fn squeeze(&self) -> &[f64] {
        &self.squeeze
    }

    /// One servo cycle at the measured motor angles `active` (active order) for the handle
    /// wrench `w` (`[m; f]` at the handle origin, world axes). Allocation-free (an error
    /// allocates its message). Afterwards [`Servo::torques`], [`Servo::q`],
    /// [`Servo::device_jacobian`] and [`Servo::data`] hold this cycle's values.
    pub fn step(&mut self, active: &[f64], w: &Wrench) -> Result<ServoStep> {
        self.step_with(active, |_| *w)
    }

    /// [`Servo::step`] with the wrench computed from this cycle's handle pose, as a haptic
    /// renderer does (a virtual wall needs the pose the FK just found): `wrench_at(handle_pose)`
    /// runs between the closed-chain FK and the statics. Allocation-free.
    pub fn step_with(
        &mut self,
        active: &[f64],
        wrench_at: impl FnOnce(&Se3) -> Wrench,
    ) -> Result<ServoStep> {
        let r = self.step_inner(active, wrench_at);
        self.last_ok = r.is_ok();
        match r {
            Ok(_) => self.q.copy_from_slice(&self.trial),
            Err(_) => {
                self.trial.copy_from_slice(&self.q);
                self.tau.fill(0.0);
            }
        }
        r
    }

    fn step_inner(
        &mut self,
        active: &[f64],
        wrench_at: impl FnOnce(&Se3) -> Wrench,
    ) -> Result<ServoStep> {
        let model = &self.model;
        let actives = model.active_joints();
        if active.len() != actives.len() {
            return Err(Error::WrongLength {
                what: "active joint vector",
                expected: actives.len(),
                got: active.len(),
            });
        }
        if let Some(i) = active.iter().position(|x| !x.is_finite()) {
            let (k, j) = actives[i];
            return Err(Error::NotFiniteJoint {
                what: "active joint vector",
                index: i,
                joint: model.joint_label(k, j),
                value: active[i],
            });
        }
        // Multi-turn readings (1 000 turns: 6.3e3 rad, where one ulp exceeds the closure
        // tolerance) are solved at their wrapped angle; readings in (−π, π] are used as given.
        for (g, &(k, j)) in actives.iter().enumerate() {
            let a = active[g];
            let revolute = model.arms()[k].arm.coordinate_joint(j).kind == JointKind::Revolute;
            self.measured[g] = if revolute && a.abs() > std::f64::consts::PI {
                wrap(a)
            } else {
                a
            };
        }
        // First-order predictor: the passives move by S Δθ_a (S = J_p⁺ J_a of the last cycle,
        // Eq. 18), so Newton starts with an error of second order in the step and needs one
        // iteration where it needed two.
        if self.data.valid {
            let passives = model.passive_joints();
            for (r, &(pk, pj)) in passives.iter().enumerate() {
                let mut d = 0.0;
                for (g, &(k, j)) in actives.iter().enumerate() {
                    let mut delta = self.measured[g] - self.trial[model.arm_range(k).start + j];
                    if delta.abs() > std::f64::consts::PI {
                        delta = wrap(delta); // a wrapped reading crossed ±π
                    }
                    d += self.data.s[(r, g)] * delta;
                }
                self.trial[model.arm_range(pk).start + pj] += d;
            }
        }
        for (g, &(k, j)) in actives.iter().enumerate() {
            self.trial[model.arm_range(k).start + j] = self.measured[g];
        }
        let iterations = if self.data.valid {
            match model.close_loop_warm(&mut self.data, &mut self.trial, &self.options) {
                // The warm start floats the motors coupled at the last cycle and starts from the
                // predictor: across a singular set (or after held cycles) both can be wrong.
                // Retry once cold: from the last good configuration at the measured angles,
                // the coupled motors chosen afresh there.
                Err(Error::NotConverged { .. }) => {
                    self.trial.copy_from_slice(&self.q);
                    for (g, &(k, j)) in actives.iter().enumerate() {
                        self.trial[model.arm_range(k).start + j] = self.measured[g];
                    }
                    // Beside a singular configuration Newton converges only linearly (the
                    // Jacobian at the solution is nearly rank-deficient): the cold retry gets
                    // three times the iterations (a rare cycle; ~0.2 ms on the HD² at worst).
                    let patient = AssemblyOptions {
                        max_iterations: self.options.max_iterations.saturating_mul(3),
                        ..self.options
                    };
                    model.close_loop(&mut self.data, &mut self.trial, &patient)?
                }
                r => r?,
            }
        } else {
            model.close_loop(&mut self.data, &mut self.trial, &self.options)?
        };
        // Keep the solved revolute angles in (−π, π] so a long run cannot drift in turns.
        // (A spherical joint's rotation vector is re-charted to |φ| ≤ π likewise.)
        for &(k, j) in model.passive_joints() {
            model.normalize_at(&mut self.trial, k, j);
        }
        let (worst, largest, floated_motion) =
            model.worst_floated(&self.data, &self.trial, &self.measured);
        // A jump onto another assembly branch (or inconsistent readings) is reported, never
        // followed: the servo keeps its last good configuration and outputs zero torques.
        if floated_motion > self.options.max_floated_motion {
            let (k, j) = actives[worst];
            return Err(Error::FloatedMotorMoved {
                joint: model.joint_label(k, j),
                largest,
                moved: floated_motion,
                limit: self.options.max_floated_motion,
            });
        }
        if iterations > 0 || !self.data.valid {
            // The last Newton step left FK and arm Jacobians at q (wrapping moved no joint):
            // finish the elimination there without a second FK pass.
            update_elimination_head(model, &mut self.data);
            update_tail(model, &mut self.data);
        }
        let w = wrench_at(self.data.handle_pose(0));
        let ni = self.data.internal_wrench_count();
        let statics = torques(
            &mut self.data,
            &w,
            &self.squeeze[..ni.min(self.squeeze.len())],
            &mut self.tau,
        )?;
        let mut gravity_idle = 0.0;
        self.gravity_fresh = false;
        if let Some(g) = self.gravity {
            let hold = gravity_at_update(
                model,
                &mut self.data,
                &self.trial,
                &g,
                &mut self.gravity_tau,
            )?;
            for (t, gt) in self.tau.iter_mut().zip(&self.gravity_tau) {
                *t += gt;
            }
            gravity_idle = hold.idle;
            self.gravity_fresh = true;
        }
        Ok(ServoStep {
            gravity_idle,
            handle_pose: *self.data.handle_pose(0),
            iterations,
            closure_residual: self.data.closure_residual(),
            floated_motion,
            dropped: statics.dropped,
        })
    }

    /// The motor torques of the last [`Servo::step`] (active order; zeros after an error).
    #[must_use]
    pub fn torques(&self) -> &[f64] {
        &self.tau
    }

    /// The configuration of the last good step (concatenated, arm by arm).
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// The admissible device Jacobian `J_T N` of the last step: 6 × admissible_dim, mapping
    /// admissible-rate coordinates to the handle twist in `{W}` ([`DeviceData::device_jacobian`]).
    #[must_use]
    pub fn device_jacobian(&self) -> nalgebra::DMatrixView<'_, f64> {
        self.data.device_jacobian()
    }

    /// The torques for the handle wrench `w` at the last good step's configuration, without
    /// another FK: a cycle split as CHAI3D splits it (`getPosition` = [`Servo::step`] with no
    /// wrench, then `setForce` = this). The result equals what `step` gives with `w` at the
    /// same angles, bit for bit; [`Servo::torques`] holds the new torques. Returns the part of
    /// `w` the device cannot render. Allocation-free. Errors (torques zeroed): no good step
    /// (none has run or the last failed), a non-finite wrench, singular statics.
    pub fn render(&mut self, w: &Wrench) -> Result<Wrench> {
        if !self.last_ok {
            self.tau.fill(0.0);
            return Err(Error::InvalidArgument {
                reason: "no configuration to render at: the last servo step failed or none has run"
                    .into(),
            });
        }
        let ni = self.data.internal_wrench_count();
        match torques(
            &mut self.data,
            w,
            &self.squeeze[..ni.min(self.squeeze.len())],
            &mut self.tau,
        ) {
            Ok(statics) => {
                if let Some(g) = self.gravity {
                    if !self.gravity_fresh {
                        let done = gravity_at_update(
                            &self.model,
                            &mut self.data,
                            &self.q,
                            &g,
                            &mut self.gravity_tau,
                        );
                        if let Err(e) = done {
                            self.tau.fill(0.0);
                            return Err(e);
                        }
                        self.gravity_fresh = true;
                    }
                    for (t, gt) in self.tau.iter_mut().zip(&self.gravity_tau) {
                        *t += gt;
                    }
                }
                Ok(statics.dropped)
            }
            Err(e) => {
                self.tau.fill(0.0);
                Err(e)
            }
        }
    }

    /// The conditioning of the last good step's configuration — `condition`,
    /// `manipulability`, the device σ's and the class, equal to [`DeviceModel::analyze`]'s — with
    /// no allocation, for a controller that scales its gains near a singularity. Errors when
    /// the last step failed or no step has run.
    pub fn conditioning(&mut self) -> Result<Conditioning> {
        if !self.last_ok {
            return Err(Error::InvalidArgument {
                reason: "no conditioning: the last servo step failed or none has run".into(),
            });
        }
        Ok(self
            .model
            .conditioning_with(&self.data, &mut self.conditioning))
    }

    /// The device data of the last step (every quantity of the [update](super::update)).
    #[must_use]
    pub fn data(&self) -> &DeviceData {
        &self.data
    }
}
