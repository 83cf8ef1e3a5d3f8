//! `hd2.track`: the tracking simulation from Python (GIL released while it runs).

use hd2_core::device::DeviceModel;
use hd2_core::record::Record;
use hd2_core::track::{
    Controller, Integrator, StepRecord, TrackOptions, TrackResult, Trajectory, TrajectoryKind,
};
use hd2_io::mcap_log::TrackLog;
use nalgebra::Vector3;
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use numpy::ndarray::s;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::read;
use crate::device::NativeDevice;

fn value_error(msg: String) -> PyErr {
    crate::errors::invalid(msg)
}

/// A finished tracking run (native). Use `hd2.track`.
#[pyclass(module = "hd2._hd2", name = "TrackRun", frozen)]
pub struct TrackRun {
    device: NativeDevice,
    model: DeviceModel,
    result: TrackResult,
    /// The trajectory when its samples carry handle axes (they orient `/handle/desired` in
    /// [`TrackRun::write_mcap`]); `None` otherwise.
    axes: Option<Trajectory>,
}

/// A sampled trajectory with axes as plain rows `(t, x, axis)`, for the pickle state.
type AxisRows = (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>);

/// `trajectory` when it has handle axes (only samples do).
fn with_axes(trajectory: &Trajectory) -> Option<Trajectory> {
    trajectory
        .start_axis()
        .is_some()
        .then(|| trajectory.clone())
}

/// The rows of a sampled trajectory with axes (the pickle state), `None` for any other.
fn axis_rows(trajectory: Option<&Trajectory>) -> Option<AxisRows> {
    match trajectory? {
        Trajectory::Samples {
            t,
            x,
            axis: Some(a),
        } => Some((
            t.clone(),
            x.iter().map(|v| [v.x, v.y, v.z]).collect(),
            a.iter().map(|v| [v.x, v.y, v.z]).collect(),
        )),
        _ => None,
    }
}

#[pymethods]
impl TrackRun {
    /// Pickle support: the device (which pickles itself) and the whole core result, as
    /// Python values (floats keep their infinities).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let state = pythonize::pythonize(py, &self.result)?;
        let device = Bound::new(py, self.device.clone())?;
        let axes = axis_rows(self.axes.as_ref());
        Ok((
            py.get_type::<Self>().getattr("_from_state")?,
            (device, state, axes).into_pyobject(py)?.into_any(),
        ))
    }

    /// Rebuilds a pickled run (`axes`: the trajectory's `(t, x, axis)` rows when it had axes;
    /// absent from pickles made before they were kept).
    #[staticmethod]
    #[pyo3(signature = (device, state, axes = None))]
    fn _from_state(
        device: &NativeDevice,
        state: &Bound<'_, PyAny>,
        axes: Option<AxisRows>,
    ) -> PyResult<Self> {
        let result: TrackResult = pythonize::depythonize(state)
            .map_err(|e| value_error(format!("not a pickled TrackRun: {e}")))?;
        let axes = axes
            .map(|(t, x, a)| {
                let v = |r: Vec<[f64; 3]>| r.into_iter().map(Vector3::from).collect();
                Trajectory::from_samples(t, v(x), Some(v(a))).map_err(|e| {
                    value_error(format!("not a pickled TrackRun: its trajectory: {e}"))
                })
            })
            .transpose()?;
        // A crafted state must not reach the arrays' shapes or the MCAP writer inconsistent.
        let nq = device.model().joint_count();
        let (n, rows) = (result.records.len(), result.q.len());
        if result.nq != nq {
            return Err(value_error(format!(
                "not a pickled TrackRun of this device: {} joints per record, the device has {nq}",
                result.nq
            )));
        }
        if n == 0 || n.checked_mul(nq) != Some(rows) {
            return Err(value_error(format!(
                "not a pickled TrackRun: {n} records but {rows} joint values (expected {n} × {nq}, at least one record)"
            )));
        }
        Ok(Self {
            device: device.clone(),
            model: device.model().clone(),
            result,
            axes,
        })
    }

    /// Per-record arrays and the summary, as a dict.
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.result.records;
        let n = r.len();
        let d = PyDict::new(py);
        // Every field of the step record by its schema: a scalar as (n,), a vector as (n, 3);
        // and the three closure errors side by side as "closure_error" (m, rad, m).
        let width = StepRecord::COLUMNS.len();
        let mut flat = Vec::with_capacity(n * width);
        for rec in r {
            flat.extend_from_slice(&rec.row());
        }
        let table = Array2::from_shape_vec((n, width), flat).expect("n × columns");
        let columns = |c: std::ops::Range<usize>| table.slice(s![.., c]).to_owned();
        for (field, _, c) in StepRecord::fields() {
            if c.len() == 1 {
                d.set_item(field, table.column(c.start).to_owned().into_pyarray(py))?;
            } else {
                d.set_item(field, columns(c).into_pyarray(py))?;
            }
        }
        let first = StepRecord::names()
            .iter()
            .position(|c| *c == "closure_error_midpoint")
            .expect("a closure error column");
        d.set_item("closure_error", columns(first..first + 3).into_pyarray(py))?;
        let nq = self.result.nq;
        d.set_item(
            "q",
            Array2::from_shape_vec((n, nq), self.result.q.clone())
                .expect("n × nq")
                .into_pyarray(py),
        )?;
        d.set_item(
            "summary",
            pythonize::pythonize(py, &self.result.summarize())?,
        )?;
        let warnings: Vec<(f64, String)> = self
            .result
            .warnings
            .iter()
            .map(|w| (w.t, w.message.clone()))
            .collect();
        d.set_item("warnings", warnings)?;
        d.set_item("joint_names", self.model.joint_labels().concat())?;
        Ok(d)
    }

    /// Writes the run as the same MCAP log `hd2 track` writes (`/handle/desired` oriented
    /// along the trajectory's axes when it has them).
    fn write_mcap(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        py.detach(|| -> Result<(), hd2_io::mcap_log::LogError> {
            let meta = self.result.options.metadata();
            let mut log = TrackLog::create(&path, &self.model, meta, 250)?;
            if let Some(t) = &self.axes {
                log.set_desired_axes(t);
            }
            let desired: Vec<_> = self.result.records.iter().map(|r| r.x_desired).collect();
            let t0 = self.result.records.first().map_or(0.0, |r| r.t);
            log.write_scene(&self.model, t0, &desired)?;
            for (i, rec) in self.result.records.iter().enumerate() {
                log.write_step(&self.model, rec, self.result.q_at(i))?;
            }
            for w in &self.result.warnings {
                log.write_log(w.t, hd2_io::mcap_log::Level::Warning, &w.message)?;
            }
            log.finish()
        })
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))
    }
}

/// Runs a tracking simulation. trajectory: None (the paper's path centred on the home handle
/// point), "hold", a CSV path, or an (m, 4) / (m, 7) array of t, x, y, z[, ax, ay, az].
#[pyfunction]
#[pyo3(signature = (device, trajectory = None, controller = "admissible", integrator = "rk4", dt = 1e-3, gain = 10.0, project = None, duration = None, scale = None, max_memory = None))]
#[allow(clippy::too_many_arguments)]
pub fn track_native(
    py: Python<'_>,
    device: &NativeDevice,
    trajectory: Option<&Bound<'_, PyAny>>,
    controller: &str,
    integrator: &str,
    dt: f64,
    gain: f64,
    project: Option<bool>,
    duration: Option<f64>,
    scale: Option<f64>,
    max_memory: Option<f64>,
) -> PyResult<TrackRun> {
    let model = device.model().clone();
    let controller: Controller = controller
        .parse()
        .map_err(|e| value_error(format!("{e}")))?;
    let integrator: Integrator = integrator
        .parse()
        .map_err(|e| value_error(format!("{e}")))?;
    let preset = |kind: Option<TrajectoryKind>| {
        Trajectory::preset(&model, kind, scale, duration).map_err(|e| {
            let name =
                kind.map_or_else(|| "the device's default".to_string(), |k| format!("'{k}'"));
            value_error(format!("trajectory {name}: {e}"))
        })
    };
    let traj = match trajectory {
        None => preset(None)?,
        Some(t) => {
            let kind = t
                .extract::<String>()
                .ok()
                .and_then(|s| s.parse::<TrajectoryKind>().ok());
            let path = if t.is_instance_of::<pyo3::types::PyString>() || t.hasattr("__fspath__")? {
                Some(t.extract::<std::path::PathBuf>()?)
            } else {
                None
            };
            if let Some(kind) = kind {
                preset(Some(kind))?
            } else if let Some(path) = path {
                let name = path.display().to_string();
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    crate::errors::from_io(&name, "cannot read trajectory file", &e)
                })?;
                hd2_io::trajectory::trajectory_from_csv_str(&text, &name)
                    .map_err(|e| value_error(format!("trajectory: {e}")))?
            } else {
                let rows = t.len().map_err(|_| value_error("trajectory: expected None, 'paper', 'hold', a CSV path or an (m, 4|7) array".into()))?;
                let cols = t.get_item(0).and_then(|r| r.len()).unwrap_or(0);
                if cols != 4 && cols != 7 {
                    return Err(value_error(format!(
                        "trajectory: expected shape (m, 4) or (m, 7), got ({rows}, {cols})"
                    )));
                }
                let v = read(t, "trajectory", &[rows, cols])?;
                let row = |i: usize| &v[i * cols..(i + 1) * cols];
                let ts = (0..rows).map(|i| row(i)[0]).collect();
                let xs = (0..rows)
                    .map(|i| Vector3::new(row(i)[1], row(i)[2], row(i)[3]))
                    .collect();
                let axes = (cols == 7).then(|| {
                    (0..rows)
                        .map(|i| Vector3::new(row(i)[4], row(i)[5], row(i)[6]))
                        .collect()
                });
                Trajectory::from_samples(ts, xs, axes)
                    .map_err(|e| value_error(format!("trajectory: {e}")))?
            }
        }
    };
    let options = TrackOptions {
        controller,
        integrator,
        dt,
        gain,
        project,
        ..TrackOptions::default()
    };
    // Every record is kept (the arrays), so the run's memory is estimated before it starts and
    // refused with MemoryError, not left to the OOM killer.
    let axes = with_axes(&traj);
    let plan = hd2_core::track::TrackPlan::new(&model, traj, options, hd2_core::track::Keep::All)
        .map_err(|e| crate::errors::from_core("", &e))?;
    crate::errors::budget(
        &plan.estimate(hd2_core::track::TrackHolding::Arrays),
        max_memory,
    )?;
    // The run releases the GIL and, every 256 records, takes it back for a moment to run
    // Python's signal handlers: Ctrl-C raises KeyboardInterrupt within ~10 ms instead of
    // after the whole run.
    let mut watcher = crate::interrupt::SignalWatcher::default();
    let run = py.detach(|| plan.run(&mut watcher));
    if let Some(e) = watcher.error {
        return Err(e);
    }
    let hd2_core::track::TrackRun { result, end } =
        run.map_err(|e| crate::errors::from_core("", &e))?;
    if let hd2_core::track::TrackEnd::Failed(e) = end {
        return Err(crate::errors::from_core("", &e));
    }
    Ok(TrackRun {
        device: device.clone(),
        model,
        result,
        axes,
    })
}
