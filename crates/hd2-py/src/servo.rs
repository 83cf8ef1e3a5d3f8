//! `hd2.Servo`: the haptic servo cycle (`hd2_core::device::Servo`) with per-call overhead kept
//! to reading two small arrays and writing two.

use hd2_core::device::{Servo as CoreServo, ServoStep};
use hd2_core::lie::Wrench;
use nalgebra::Vector6;
use numpy::{Ix1, Ix2, PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;

use pyo3::types::PyList;

use crate::convert::{check_out, core_err, read_into, write_into};
use crate::device::NativeDevice;

/// Servo(device, start=None, squeeze=0.0, max_floated_motion=0.05, gravity=None): a haptic
/// servo loop's state for `device`. With `gravity` (world axes, m/s², e.g. (0, 0, -9.80665))
/// each cycle adds the motor torques that hold the device against it (from the arms' bodies
/// and rotors), and `gravity_idle` reports what no motor holds.
///
/// (In Rust: `hd2::device::Servo`.)
///
/// `step(active, wrench)` does one controller cycle with no allocation in the core: the
/// closed-chain FK from the motor angles (Newton warm-started from the previous cycle; the
/// motors coupled to the loop share the encoders' inconsistency by the smallest correction), the admissible device Jacobian, and the motor torques for the
/// handle wrench `[m; f]` (at the handle point, world axes) plus `squeeze` along the internal
/// wrench. start: per-arm joint vectors near the first cycle (default: the device's home).
/// After a failed step (NaN angles, no convergence, floated motors that would move more than
/// `max_floated_motion` in all — the 2-norm of the moves, rad or m over the length scale:
/// inconsistent readings or a jump onto another assembly branch) the servo keeps its last good configuration and the torques are
/// zero.
#[pyclass(module = "hd2")]
pub struct Servo {
    servo: CoreServo,
    /// The device, for per-arm views of `q`.
    device: NativeDevice,
    last: Option<ServoStep>,
    active: Vec<f64>,
}

/// A handle pose (4, 4) and motor torques (n_active,).
type PoseTorques<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

fn native_of<'py>(device: &Bound<'py, PyAny>) -> PyResult<Bound<'py, NativeDevice>> {
    let obj = match device.getattr("_native") {
        Ok(n) => n,
        Err(_) => device.clone(),
    };
    Ok(obj
        .cast::<NativeDevice>()
        .map_err(|_| crate::errors::invalid("device: expected an hd2.Device"))?
        .clone())
}

impl Servo {
    /// Reads the inputs, steps, and writes the pose and torques; any error leaves the torques
    /// for [`Servo::step`] to zero.
    fn step_into(
        &mut self,
        active: &Bound<'_, PyAny>,
        wrench: &Bound<'_, PyAny>,
        pose: &Bound<'_, PyArray2<f64>>,
        tau: &Bound<'_, PyArray1<f64>>,
    ) -> PyResult<()> {
        read_into(active, "active", &mut self.active)?;
        let mut w = [0.0; 6];
        read_into(wrench, "wrench", &mut w)?;
        let w = Wrench::from_vector(&Vector6::from_column_slice(&w));
        let step = self
            .servo
            .step(&self.active, &w)
            .map_err(core_err("active"))?;
        let m = step.handle_pose.to_matrix();
        write_into(pose, (0..16).map(|k| m[(k / 4, k % 4)]))?;
        write_into(tau, self.servo.torques().iter().copied())?;
        self.last = Some(step);
        Ok(())
    }

    fn last(&self) -> PyResult<&ServoStep> {
        self.last.as_ref().ok_or_else(|| {
            crate::errors::invalid("the servo has not completed a step yet: call step() first")
        })
    }
}

#[pymethods]
impl Servo {
    #[new]
    #[pyo3(signature = (device, start = None, squeeze = 0.0, max_floated_motion = 0.05, gravity = None))]
    fn new(
        device: &Bound<'_, PyAny>,
        start: Option<&Bound<'_, PyAny>>,
        squeeze: f64,
        max_floated_motion: f64,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        if max_floated_motion.is_nan() || max_floated_motion < 0.0 {
            return Err(crate::errors::invalid(format!(
                "max_floated_motion: must be a non-negative number, got {max_floated_motion}"
            )));
        }
        let native = native_of(device)?;
        let native = native.get();
        let model = native.model().clone();
        let start = start.map(|s| native.read_q(s, "start")).transpose()?;
        let na = model.active_joints().len();
        let mut servo = CoreServo::new(model, start.as_deref()).map_err(core_err("start"))?;
        servo
            .set_squeeze(std::slice::from_ref(&squeeze))
            .map_err(core_err("squeeze"))?;
        servo.set_options(hd2_core::device::AssemblyOptions {
            max_floated_motion,
            ..*servo.options()
        });
        if let Some(g) = gravity {
            servo
                .set_gravity(Some(crate::convert::read_vec3(g, "gravity")?))
                .map_err(core_err("gravity"))?;
        }
        Ok(Self {
            device: native.clone(),
            servo,
            last: None,
            active: vec![0.0; na],
        })
    }

    /// step(active, wrench, out=None) -> (handle_pose (4, 4), torques (n_active,)).
    ///
    /// active: the measured motor angles (active order); wrench: (6,) `[m; f]`. out: an
    /// optional pair (pose_out (4, 4), torques_out (n_active,)) to write into (returned); the
    /// two must not overlap. Fails safe: when the step fails for any reason after `out` was
    /// accepted (bad `active` or `wrench`, NaN angles, no convergence), `torques_out` is set to
    /// zero before the error is raised, so a loop that catches the error and sends the torques
    /// sends none; `pose_out` keeps the last good pose.
    #[pyo3(signature = (active, wrench, out = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        active: &Bound<'py, PyAny>,
        wrench: &Bound<'py, PyAny>,
        out: Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    ) -> PyResult<PoseTorques<'py>> {
        let na = self.active.len();
        let (pose, tau) = match &out {
            Some((p, t)) => {
                let (p, t) = (
                    check_out::<Ix2>(p, "out[0]", &[4, 4])?,
                    check_out::<Ix1>(t, "out[1]", &[na])?,
                );
                // Both C-contiguous (checked): their element ranges must not meet.
                let (pp, tp) = (p.data() as usize, t.data() as usize);
                let size = std::mem::size_of::<f64>();
                if pp < tp + na * size && tp < pp + 16 * size {
                    return Err(crate::errors::invalid(
                        "out: the pose and torque arrays overlap (aliased memory); pass two \
                         separate arrays",
                    ));
                }
                (p, t)
            }
            None => (
                PyArray2::zeros(py, [4, 4], false),
                PyArray1::zeros(py, [na], false),
            ),
        };
        self.last = None;
        let r = self.step_into(active, wrench, &pose, &tau);
        if r.is_err() {
            // The core zeroes its torques on a failed step; the caller's array too.
            write_into(&tau, std::iter::repeat(0.0))?;
        }
        r?;
        Ok((pose, tau))
    }

    /// render(wrench, out=None) -> torques (n_active,): the torques for `wrench` (6,) `[m; f]`
    /// at the last step's configuration, without another FK — the `setForce` half of a cycle
    /// whose `getPosition` half was `step(active, zeros)`; equal to `step` with this wrench
    /// at the same angles. `out`: an array (n_active,) to write into (returned). Fails safe:
    /// on an error (no good step yet, a non-finite wrench, singular statics) `out` is zeroed
    /// before the error is raised.
    #[pyo3(signature = (wrench, out = None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        wrench: &Bound<'py, PyAny>,
        out: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let na = self.active.len();
        let tau = match &out {
            Some(t) => check_out::<Ix1>(t, "out", &[na])?,
            None => PyArray1::zeros(py, [na], false),
        };
        let r = (|| -> PyResult<()> {
            let mut w = [0.0; 6];
            read_into(wrench, "wrench", &mut w)?;
            let w = Wrench::from_vector(&Vector6::from_column_slice(&w));
            if self.last.is_none() {
                self.last()?;
            }
            self.servo.render(&w).map_err(core_err("wrench"))?;
            write_into(&tau, self.servo.torques().iter().copied())
        })();
        if r.is_err() {
            write_into(&tau, std::iter::repeat(0.0))?;
        }
        r?;
        Ok(tau)
    }

    /// The conditioning of the last step's configuration, as `Device.analyze` reports it:
    /// `{"sigma_min", "sigma_max", "condition", "manipulability", "classification"}`, computed
    /// without allocation in the core.
    #[getter]
    fn conditioning<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        self.last()?;
        let c = self.servo.conditioning().map_err(core_err("servo"))?;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("sigma_min", c.sigma_min)?;
        d.set_item("sigma_max", c.sigma_max)?;
        d.set_item("condition", c.condition)?;
        d.set_item("manipulability", c.manipulability)?;
        d.set_item("classification", c.classification.as_str())?;
        Ok(d)
    }

    /// The internal squeeze (N) added to every step's torques.
    #[getter]
    fn squeeze(&self) -> f64 {
        self.servo.squeeze().first().copied().unwrap_or(0.0)
    }

    #[setter]
    fn set_squeeze(&mut self, value: f64) -> PyResult<()> {
        self.servo
            .set_squeeze(std::slice::from_ref(&value))
            .map_err(core_err("squeeze"))
    }

    /// The per-arm joint vectors of the last good step (as `Device.assemble`'s `q`).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        self.device.per_arm(py, self.servo.q())
    }

    /// The admissible device Jacobian `J_T N` (6, admissible_dim) of the last step.
    #[getter]
    fn device_jacobian<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.last()?;
        let j = self.servo.device_jacobian();
        let (r, c) = j.shape();
        let out = PyArray2::zeros(py, [r, c], false);
        write_into(&out, (0..r * c).map(|k| j[(k / c, k % c)]))?;
        Ok(out)
    }

    /// Newton iterations of the last step's closed-chain FK.
    #[getter]
    fn iterations(&self) -> PyResult<usize> {
        Ok(self.last()?.iterations)
    }

    /// Closure error left by the last step (rad, m).
    #[getter]
    fn closure_residual(&self) -> PyResult<f64> {
        Ok(self.last()?.closure_residual)
    }

    /// Gravity's torque on the idle motion in the last step (N·m; the HD²'s handle spin), which
    /// no motor holds; 0 without gravity compensation.
    #[getter]
    fn gravity_idle(&self) -> PyResult<f64> {
        Ok(self.last()?.gravity_idle)
    }

    /// The gravity compensated each cycle (world axes, m/s²), or None.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.servo
            .gravity()
            .map(|g| numpy::PyArray1::from_slice(py, g.as_slice()))
    }

    /// How far the floated motors moved from their measured angles in the last step, the 2-norm
    /// of the moves (rad): the encoders' inconsistency, shared by the smallest correction.
    #[getter]
    fn floated_motion(&self) -> PyResult<f64> {
        Ok(self.last()?.floated_motion)
    }

    /// The part of the last wrench the device cannot render, (6,) `[m; f]`.
    #[getter]
    fn dropped<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(
            py,
            self.last()?.dropped.to_vector().as_slice(),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Servo(device={:?}, squeeze={})",
            self.servo.model().name(),
            self.squeeze()
        )
    }
}
