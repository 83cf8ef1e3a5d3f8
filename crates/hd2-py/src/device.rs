//! The native device (`hd2._hd2.Device`); the `hd2.Device` Python class wraps its dict results
//! into objects with attributes.

use hd2_core::device::{AssemblyOptions, DeviceData, DeviceModel, torques, update, wrench};
use hd2_core::lie::{Se3, Wrench};
use hd2_core::record::Record;
use nalgebra::{DMatrix, Vector6};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arm::Arm;
use crate::convert::{core_err, mat_out, read, read_vec3};

/// Two float64 vectors (e.g. torques and the dropped wrench).
type VectorPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn value_error(msg: String) -> PyErr {
    crate::errors::invalid(msg)
}

fn vec1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// Handle axes from a list of (3,) (each checked by the plan).
fn read_axes(axes: &Bound<'_, PyAny>) -> PyResult<Vec<nalgebra::Vector3<f64>>> {
    let n = axes
        .len()
        .map_err(|_| value_error("axes: expected a list of (3,) handle axes".into()))?;
    let axes = read(axes, "axes", &[n, 3])?;
    Ok(axes
        .chunks_exact(3)
        .map(|a| nalgebra::Vector3::new(a[0], a[1], a[2]))
        .collect())
}

/// The table of `records` (records × columns, in the record's [`Record::COLUMNS`] order).
pub(crate) fn records_table<'py, R: Record>(
    py: Python<'py>,
    records: &[R],
) -> Bound<'py, PyArray2<f64>> {
    let mut flat: Vec<f64> = Vec::with_capacity(records.len() * R::COLUMNS.len());
    for r in records {
        flat.extend_from_slice(r.row().as_ref());
    }
    Array2::from_shape_vec((records.len(), R::COLUMNS.len()), flat)
        .expect("records × columns")
        .into_pyarray(py)
}

/// Where a device came from, so that it can be rebuilt (pickling, Dask workers).
#[derive(Clone)]
enum Origin {
    Preset,
    Dims(hd2_core::device::Hd2Dimensions),
    Toml {
        text: String,
        file: String,
        dir: String,
        /// Every URDF the file named, `(resolved path, text)`: a pickle carries them.
        urdfs: Vec<(String, String)>,
    },
}

/// The native in-parallel device. Use `hd2.Device`.
#[pyclass(module = "hd2._hd2", name = "Device", frozen)]
#[derive(Clone)]
pub struct NativeDevice {
    model: DeviceModel,
    origin: Origin,
}

impl NativeDevice {
    /// A device built in memory (from arms): it pickles as the TOML text that rebuilds it.
    fn from_model(model: DeviceModel) -> Self {
        let text = hd2_io::device::device_to_toml(&model);
        Self {
            model,
            origin: Origin::Toml {
                text,
                file: "<arms>".into(),
                dir: ".".into(),
                urdfs: Vec::new(),
            },
        }
    }

    /// [`NativeDevice::read_toml_parts`] on a reader thread, Ctrl-C answered at once (a device
    /// file naming URDFs at the size limit takes seconds).
    fn from_toml_parts(
        py: Python<'_>,
        text: &str,
        file: &str,
        dir: &str,
        urdfs: Option<Vec<(String, String)>>,
    ) -> PyResult<Self> {
        let (text, file, dir) = (text.to_string(), file.to_string(), dir.to_string());
        crate::interrupt::run_abandonable(py, move || {
            Self::read_toml_parts(&text, &file, &dir, urdfs)
        })
    }

    /// A TOML device; `urdfs`: the URDF texts by resolved path (a pickle's), else from disk.
    fn read_toml_parts(
        text: &str,
        file: &str,
        dir: &str,
        urdfs: Option<Vec<(String, String)>>,
    ) -> PyResult<Self> {
        let mut read: Vec<(String, String)> = Vec::new();
        let model = hd2_io::device::device_from_toml_with(
            text,
            file,
            std::path::Path::new(dir),
            &mut |p| {
                let key = p.display().to_string();
                let got = match &urdfs {
                    Some(u) => u
                        .iter()
                        .find(|(k, _)| *k == key)
                        .map(|(_, t)| t.clone())
                        .ok_or_else(|| {
                            std::io::Error::new(std::io::ErrorKind::NotFound, "not in the pickle")
                        }),
                    None => hd2_io::device::read_urdf_file(p),
                }?;
                read.push((key, got.clone()));
                Ok(got)
            },
        )
        .map_err(|e| value_error(e.to_string()))?;
        Ok(Self {
            model,
            origin: Origin::Toml {
                text: text.to_string(),
                file: file.to_string(),
                dir: dir.to_string(),
                urdfs: read,
            },
        })
    }

    /// The core model.
    pub(crate) fn model(&self) -> &DeviceModel {
        &self.model
    }

    /// Reads a list of per-arm joint vectors into the concatenated vector.
    pub(crate) fn read_q(&self, obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
        let arms = self.model.arms();
        let list: Vec<Bound<'_, PyAny>> = obj
            .try_iter()
            .map_err(|_| {
                value_error(format!(
                    "{name}: expected a list of {} per-arm joint vectors",
                    arms.len()
                ))
            })?
            .collect::<PyResult<_>>()?;
        if list.len() != arms.len() {
            return Err(value_error(format!(
                "{name}: expected {} per-arm joint vectors, got {}",
                arms.len(),
                list.len()
            )));
        }
        let mut q = Vec::with_capacity(self.model.joint_count());
        for (k, item) in list.iter().enumerate() {
            let label = format!("{name}[{k}] (arm '{}')", arms[k].arm.name());
            q.extend(read(item, &label, &[arms[k].arm.dof()])?);
        }
        Ok(q)
    }

    /// The concatenated `q` as a list of per-arm arrays.
    pub(crate) fn per_arm<'py>(&self, py: Python<'py>, q: &[f64]) -> PyResult<Bound<'py, PyList>> {
        let items: Vec<Bound<'py, PyArray1<f64>>> = (0..self.model.arms().len())
            .map(|k| vec1(py, &q[self.model.arm_range(k)]))
            .collect();
        PyList::new(py, items)
    }

    fn state<'py>(
        &self,
        py: Python<'py>,
        st: &hd2_core::device::DeviceState,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("q", self.per_arm(py, &st.q)?)?;
        d.set_item("handle_pose", mat_out(py, &st.handle_pose.to_matrix()))?;
        d.set_item("closure_residual", st.closure_residual)?;
        let floated: Vec<(String, f64)> = st
            .floated
            .iter()
            .map(|&(g, m)| (self.model.active_names()[g].clone(), m))
            .collect();
        d.set_item("floated", floated)?;
        d.set_item("iterations", st.iterations)?;
        Ok(d)
    }

    /// The workspace plan of a grid `lo`..`hi` at `resolution` × `axes` (a list of (3,)).
    fn sweep_plan(
        &self,
        lo: &Bound<'_, PyAny>,
        hi: &Bound<'_, PyAny>,
        resolution: f64,
        axes: &Bound<'_, PyAny>,
        threshold: f64,
    ) -> PyResult<hd2_core::workspace::SweepPlan<'_>> {
        use hd2_core::workspace::{Directions, Grid, SweepPlan};
        let (lo, hi) = (read_vec3(lo, "lo")?, read_vec3(hi, "hi")?);
        let grid = Grid::new(lo, hi, resolution).map_err(core_err("grid"))?;
        let dirs = read_axes(axes)?;
        SweepPlan::new(&self.model, grid, &Directions::Axes(dirs), threshold, false)
            .map_err(core_err("workspace"))
    }

    fn updated(&self, q: &[f64]) -> PyResult<DeviceData> {
        let mut data = DeviceData::new(&self.model);
        update(&self.model, &mut data, q).map_err(core_err("q"))?;
        Ok(data)
    }
}

#[pymethods]
impl NativeDevice {
    /// The built-in Quanser HD² preset.
    #[staticmethod]
    fn hd2() -> PyResult<Self> {
        Ok(Self {
            model: DeviceModel::hd2().map_err(core_err("hd2 preset"))?,
            origin: Origin::Preset,
        })
    }

    /// The HD² preset with other dimensions (m): any of l1, l2, l3, l6, l7, spacing; the rest
    /// keep the preset's values.
    #[staticmethod]
    #[pyo3(signature = (l1 = None, l2 = None, l3 = None, l6 = None, l7 = None, spacing = None))]
    fn hd2_with(
        l1: Option<f64>,
        l2: Option<f64>,
        l3: Option<f64>,
        l6: Option<f64>,
        l7: Option<f64>,
        spacing: Option<f64>,
    ) -> PyResult<Self> {
        use hd2_core::design::DesignParameter::{L1, L2, L3, L6, L7, Spacing};
        let mut d = hd2_core::device::Hd2Dimensions::default();
        for (p, value) in [
            (L1, l1),
            (L2, l2),
            (L3, l3),
            (L6, l6),
            (L7, l7),
            (Spacing, spacing),
        ] {
            if let Some(v) = value {
                p.set(&mut d, p.check(v).map_err(|e| value_error(e.to_string()))?);
            }
        }
        let model = DeviceModel::hd2_with(&d).map_err(core_err("dimensions"))?;
        Ok(Self {
            model,
            origin: Origin::Dims(d),
        })
    }

    /// Reads a device file (TOML).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let p = path.as_path();
        let path = p.display().to_string();
        let path = path.as_str();
        let text = hd2_io::files::read_regular_text(
            p,
            hd2_io::device::DEVICE_FILE_LIMIT,
            true,
            "device file",
        )
        .map_err(|e| crate::errors::from_io(path, "cannot read device file", &e))?;
        let dir = p
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .display()
            .to_string();
        Self::from_toml_text(py, &text, path, &dir)
    }

    /// Builds a device from TOML text (`file` names it in messages, `dir` resolves `urdf` paths).
    #[staticmethod]
    fn from_toml_text(py: Python<'_>, text: &str, file: &str, dir: &str) -> PyResult<Self> {
        Self::from_toml_parts(py, text, file, dir, None)
    }

    /// A device from a dict of the device file's structure (the keys of `examples/hd2.toml`;
    /// numbers, strings, lists, dicts): written as TOML and read as a device file is, so every
    /// message names the key. `dir` resolves `urdf` paths.
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyAny>, dir: &str) -> PyResult<Self> {
        let py = d.py();
        let value: toml::Value = pythonize::depythonize(d).map_err(|e| {
            value_error(format!(
                "d: not a device description of numbers, strings, lists and dicts ({e})"
            ))
        })?;
        if !value.is_table() {
            return Err(value_error(
                "d: expected a dict (the device file's top level)".into(),
            ));
        }
        let text = toml::to_string(&value)
            .map_err(|e| value_error(format!("d: cannot be written as TOML ({e})")))?;
        Self::from_toml_parts(py, &text, "<dict>", dir, None)
    }

    /// A device from `Arm`s: `bases` and `handles` are 4×4 poses (world_from_base, tip_from_handle;
    /// default identity), `home` per-arm joint vectors that close the loop (default: none).
    /// Pickles as the TOML text `to_toml` writes.
    #[staticmethod]
    #[pyo3(signature = (arms, bases = None, handles = None, home = None, name = "device", length_scale = None))]
    fn from_arms(
        arms: Vec<PyRef<'_, Arm>>,
        bases: Option<Vec<Bound<'_, PyAny>>>,
        handles: Option<Vec<Bound<'_, PyAny>>>,
        home: Option<&Bound<'_, PyAny>>,
        name: &str,
        length_scale: Option<f64>,
    ) -> PyResult<Self> {
        let poses = |v: Option<Vec<Bound<'_, PyAny>>>, what: &str| -> PyResult<Vec<Se3>> {
            match v {
                None => Ok(vec![Se3::identity(); arms.len()]),
                Some(v) if v.len() != arms.len() => Err(value_error(format!(
                    "{what}: one 4×4 pose per arm: {} arms, got {}",
                    arms.len(),
                    v.len()
                ))),
                Some(v) => v
                    .iter()
                    .enumerate()
                    .map(|(k, p)| crate::convert::read_se3(p, &format!("{what}[{k}]")))
                    .collect(),
            }
        };
        let (bases, handles) = (poses(bases, "bases")?, poses(handles, "handles")?);
        let device_arms = arms
            .iter()
            .zip(bases.into_iter().zip(handles))
            .map(|(a, (base, handle))| hd2_core::device::DeviceArm {
                arm: a.model.clone(),
                base,
                handle,
            })
            .collect();
        let mut model =
            DeviceModel::new(name, device_arms, length_scale).map_err(core_err("arms"))?;
        if let Some(h) = home {
            let shell = Self {
                model: model.clone(),
                origin: Origin::Preset,
            };
            let q = shell.read_q(h, "home")?;
            let mut data = DeviceData::new(&model);
            update(&model, &mut data, &q).map_err(core_err("home"))?;
            let residual = data.closure_residual();
            if residual.is_nan() || residual > hd2_core::device::CLOSURE_TOLERANCE {
                return Err(value_error(format!(
                    "home: the loop is not closed there (the arms' handle frames differ by \
                     {residual:.3e}); give a closed configuration (e.g. from Device.inverse)"
                )));
            }
            model = model.with_home(q).map_err(core_err("home"))?;
        }
        Ok(Self::from_model(model))
    }

    /// The device as a device file (TOML) that reads back to the same model, bit for bit.
    fn to_toml(&self) -> String {
        hd2_io::device::device_to_toml(&self.model)
    }

    /// The whole device as one URDF document (every arm at its base, the handle, the closure
    /// as `<hd2_closure>` welds, a `<transmission>` per motor; `hd2 export --format urdf`).
    fn to_urdf(&self) -> String {
        hd2_io::export::device_to_urdf(&self.model)
    }

    /// The whole device as a MuJoCo MJCF document (the closure as `weld` equalities, a motor
    /// per active joint, the home as keyframe `home`; `hd2 export --format mjcf`).
    fn to_mjcf(&self) -> PyResult<String> {
        hd2_io::export::device_to_mjcf(&self.model)
            .map_err(|e| crate::errors::invalid(e.to_string()))
    }

    /// MuJoCo's `qpos` on `to_mjcf()`'s model for the per-arm joint vectors `q`.
    fn mjcf_qpos<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.read_q(q, "q")?;
        let v = hd2_io::export::mjcf_qpos(&self.model, &q)
            .map_err(|e| crate::errors::invalid(e.to_string()))?;
        Ok(PyArray1::from_vec(py, v))
    }

    /// Rebuilds a pickled TOML device from its text and the URDF texts it read (no disk).
    #[staticmethod]
    fn _from_toml_parts(
        py: Python<'_>,
        text: &str,
        file: &str,
        dir: &str,
        urdfs: Vec<(String, String)>,
    ) -> PyResult<Self> {
        Self::from_toml_parts(py, text, file, dir, Some(urdfs))
    }

    /// Pickle support: the constructor and arguments that rebuild this device.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let cls = py.get_type::<Self>();
        match &self.origin {
            Origin::Preset => Ok((
                cls.getattr("hd2")?,
                pyo3::types::PyTuple::empty(py).into_any(),
            )),
            Origin::Dims(d) => Ok((
                cls.getattr("hd2_with")?,
                pyo3::types::PyTuple::new(py, [d.l1, d.l2, d.l3, d.l6, d.l7, d.spacing])?
                    .into_any(),
            )),
            Origin::Toml {
                text,
                file,
                dir,
                urdfs,
            } => Ok((
                cls.getattr("_from_toml_parts")?,
                (text.as_str(), file.as_str(), dir.as_str(), urdfs.clone())
                    .into_pyobject(py)?
                    .into_any(),
            )),
        }
    }

    /// The HD² family dimensions this device was built from (`{"l1": …, …, "spacing": …}`,
    /// metres), or None for a device read from a file (which has no named dimensions).
    fn dimensions(&self) -> Option<Vec<(String, f64)>> {
        let d = match &self.origin {
            Origin::Preset => hd2_core::device::Hd2Dimensions::default(),
            Origin::Dims(d) => *d,
            Origin::Toml { .. } => return None,
        };
        Some(
            hd2_core::design::DesignParameter::ALL
                .iter()
                .map(|p| (p.as_str().to_string(), p.get(&d)))
                .collect(),
        )
    }

    /// The loop-closure residual at `q` (per-arm vectors): max over arms of the difference
    /// between arm k's and arm 0's handle frames (rad, m). Forward kinematics only.
    fn closure_residual(&self, q: &Bound<'_, PyAny>) -> PyResult<f64> {
        let q = self.read_q(q, "q")?;
        let h0 = self
            .model
            .handle_pose(0, &q[self.model.arm_range(0)])
            .map_err(core_err("q"))?;
        let mut worst: f64 = 0.0;
        for k in 1..self.model.arms().len() {
            let hk = self
                .model
                .handle_pose(k, &q[self.model.arm_range(k)])
                .map_err(core_err("q"))?;
            worst = worst.max(h0.difference(&hk).amax());
        }
        Ok(worst)
    }

    /// The arms, as `hd2.Arm` objects (their own base frames).
    fn arms(&self) -> Vec<Arm> {
        self.model
            .arms()
            .iter()
            .map(|a| Arm::new(a.arm.clone()))
            .collect()
    }

    /// Per arm `world_from_base` (4, 4).
    fn base_poses<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.model
            .arms()
            .iter()
            .map(|a| mat_out(py, &a.base.to_matrix()))
            .collect()
    }

    /// Per arm `tip_from_handle` (4, 4): the handle frame seen from the arm's tip frame
    /// (identity when the tip frame is the handle frame, as for the HD² preset).
    fn handle_poses<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.model
            .arms()
            .iter()
            .map(|a| mat_out(py, &a.handle.to_matrix()))
            .collect()
    }

    /// Name, arms, orders, dependent twists, notes, home and the mobility report at home: the
    /// core's `DeviceInfo` (the keys of `hd2 info --json`).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let info = self.model.info().map_err(core_err("home"))?;
        Ok(pythonize::pythonize(py, &info)?)
    }

    /// The analysis at q (list of per-arm joint vectors): the core's `Analysis` serialised, so
    /// its keys are exactly `hd2 analyze --json`'s (matrices as lists of rows).
    fn analyze<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let q = self.read_q(q, "q")?;
        let a = py
            .detach(|| self.model.analyze(&q))
            .map_err(core_err("q"))?;
        Ok(pythonize::pythonize(py, &a)?)
    }

    /// Closed-chain FK from active angles (active order); guess: per-arm joint vectors.
    #[pyo3(signature = (active, guess = None, float_active = true, max_floated_motion = 0.05))]
    fn assemble<'py>(
        &self,
        py: Python<'py>,
        active: &Bound<'py, PyAny>,
        guess: Option<&Bound<'py, PyAny>>,
        float_active: bool,
        max_floated_motion: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let active = read(active, "active", &[self.model.active_joints().len()])?;
        let guess = guess.map(|g| self.read_q(g, "guess")).transpose()?;
        let opts = AssemblyOptions {
            float_active,
            max_floated_motion,
            ..AssemblyOptions::default()
        };
        let st = py
            .detach(|| self.model.assemble(&active, guess.as_deref(), &opts))
            .map_err(core_err("active"))?;
        self.state(py, &st)
    }

    /// IK from a handle pose: point (3,), axis (3,) = handle z axis, spin about it.
    #[pyo3(signature = (point, axis, spin = 0.0, guess = None))]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
        axis: &Bound<'py, PyAny>,
        spin: f64,
        guess: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (p, a) = (read_vec3(point, "point")?, read_vec3(axis, "axis")?);
        if !spin.is_finite() {
            return Err(value_error(format!("spin: {spin} is not finite")));
        }
        let guess = guess.map(|g| self.read_q(g, "guess")).transpose()?;
        let st = py
            .detach(|| self.model.inverse(&p, &a, spin, guess.as_deref()))
            .map_err(core_err("pose"))?;
        self.state(py, &st)
    }

    /// IK of the handle point alone (a device whose task is a point: a delta, a five-bar).
    #[pyo3(signature = (point, guess = None))]
    fn inverse_point<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
        guess: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = read_vec3(point, "point")?;
        let guess = guess.map(|g| self.read_q(g, "guess")).transpose()?;
        let st = py
            .detach(|| self.model.inverse_point(&p, guess.as_deref()))
            .map_err(core_err("point"))?;
        self.state(py, &st)
    }

    /// Every assembly mode for the motors `active`: a list of states, each with its
    /// `classification` and `hits`, and the search's `starts` and `converged`.
    #[pyo3(signature = (active, starts = 3000, seed = 0))]
    fn assemble_all<'py>(
        &self,
        py: Python<'py>,
        active: &Bound<'py, PyAny>,
        starts: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let active = read(active, "active", &[self.model.active_joints().len()])?;
        let search = hd2_core::device::ModeSearch {
            starts,
            seed,
            ..hd2_core::device::ModeSearch::default()
        };
        let found = py
            .detach(|| self.model.assemble_all(&active, &search))
            .map_err(core_err("active"))?;
        let modes = PyList::empty(py);
        for m in &found.modes {
            let d = self.state(py, &m.state)?;
            d.set_item("classification", m.classification.as_str())?;
            d.set_item("hits", m.hits)?;
            modes.append(d)?;
        }
        let out = PyDict::new(py);
        out.set_item("modes", modes)?;
        out.set_item("starts", found.starts)?;
        out.set_item("converged", found.converged)?;
        Ok(out)
    }

    /// The handle directions the device controls at home, or None without a home.
    fn task<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(t) = self.model.task() else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("controlled", t.controlled)?;
        d.set_item("translations", t.translations)?;
        d.set_item("normal", t.normal.as_slice().to_vec())?;
        d.set_item("point_only", t.point_only())?;
        d.set_item("description", t.describe())?;
        Ok(Some(d))
    }

    /// IK for a whole handle pose: a 4×4 matrix, or (with `quaternion`, scalar last
    /// `[x, y, z, w]`, unit to 1e-9) the point `pose` (3,).
    #[pyo3(signature = (pose, guess = None, quaternion = None))]
    fn inverse_pose<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        guess: Option<&Bound<'py, PyAny>>,
        quaternion: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = match quaternion {
            None => crate::convert::read_se3(pose, "pose")?,
            Some(q) => {
                let p = read_vec3(pose, "point")?;
                let q = read(q, "quaternion", &[4])?;
                let raw = nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]);
                if (raw.norm() - 1.0).abs() > 1e-9 {
                    return Err(value_error(format!(
                        "quaternion: not a unit quaternion (norm {}); give [x, y, z, w] of norm 1",
                        raw.norm()
                    )));
                }
                let r = nalgebra::UnitQuaternion::from_quaternion(raw).to_rotation_matrix();
                let rot =
                    hd2_core::lie::So3::from_matrix(*r.matrix()).map_err(core_err("quaternion"))?;
                Se3::new(rot, p)
            }
        };
        let guess = guess.map(|g| self.read_q(g, "guess")).transpose()?;
        let st = py
            .detach(|| self.model.inverse_pose(&t, guess.as_deref()))
            .map_err(core_err("pose"))?;
        self.state(py, &st)
    }

    /// Motor torques for a handle wrench [m; f] at the handle point (world axes) plus a squeeze
    /// along the internal wrench; returns (torques, dropped wrench).
    #[pyo3(signature = (q, wrench, squeeze = 0.0))]
    fn torques<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        wrench: &Bound<'py, PyAny>,
        squeeze: f64,
    ) -> PyResult<VectorPair<'py>> {
        let q = self.read_q(q, "q")?;
        let w = Wrench::from_vector(&Vector6::from_column_slice(&read(wrench, "wrench", &[6])?));
        if !squeeze.is_finite() {
            return Err(value_error(format!("squeeze: {squeeze} is not finite")));
        }
        let mut data = self.updated(&q)?;
        let mut tau = vec![0.0; self.model.active_joints().len()];
        let sq: &[f64] = if squeeze == 0.0 {
            &[]
        } else {
            std::slice::from_ref(&squeeze)
        };
        let report = torques(&mut data, &w, sq, &mut tau).map_err(core_err("wrench"))?;
        Ok((
            vec1(py, &tau),
            vec1(py, report.dropped.to_vector().as_slice()),
        ))
    }

    /// gravity(q, gravity=None) -> (torques (n_active,), idle): the motor torques that hold the
    /// device still at `q` against `gravity` (world axes; default (0, 0, -9.80665)), the
    /// minimum-norm solution of the virtual work on every admissible motion, and gravity's
    /// torque on the idle motion that no motor holds (N·m per rad of the eliminated joint: the
    /// HD²'s handle spin).
    #[pyo3(signature = (q, gravity = None))]
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
        let q = self.read_q(q, "q")?;
        let g = crate::arm::gravity_arg(gravity)?;
        let mut data = DeviceData::new(&self.model);
        let mut tau = vec![0.0; self.model.active_joints().len()];
        let hold = hd2_core::device::gravity_torques(&self.model, &mut data, &q, &g, &mut tau)
            .map_err(core_err("q"))?;
        Ok((vec1(py, &tau), hold.idle))
    }

    /// mass_matrix(q) -> (admissible_dim, admissible_dim): the closed chain's mass matrix on
    /// the admissible coordinates `u` (motor rates `N u`, `N` = `analyze(q).admissible_basis`):
    /// `W^T M W`, every arm's joint-space mass matrix projected on the admissible motions.
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.read_q(q, "q")?;
        let mut data = DeviceData::new(&self.model);
        let m = hd2_core::device::mass_matrix(&self.model, &mut data, &q).map_err(core_err("q"))?;
        Ok(Array2::from_shape_fn(m.shape(), |(i, j)| m[(i, j)]).into_pyarray(py))
    }

    /// forward_dynamics(q, v, torques, gravity=None) -> (n,): the closed chain's accelerations
    /// (concatenated) at `q` with rates `v` (per arm) under the motor torques (active order)
    /// and gravity (default (0, 0, -9.80665)); the loop held, every free motion kept.
    #[pyo3(signature = (q, v, torques, gravity = None))]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        torques: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.read_q(q, "q")?;
        let v = self.read_q(v, "v")?;
        let na = self.model.active_joints().len();
        let tau = read(torques, "torques", &[na])?;
        let g = crate::arm::gravity_arg(gravity)?;
        let mut data = DeviceData::new(&self.model);
        let m = hd2_core::device::forward_dynamics(&self.model, &mut data, &q, &v, &tau, &g)
            .map_err(core_err("q"))?;
        Ok(vec1(py, &m.accelerations))
    }

    /// closing_rates(q, v) -> (n,): the rates nearest `v` (per arm) that keep the loop closed
    /// at `q` (the minimum-norm correction; concatenated).
    fn closing_rates<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        use hd2_core::device::{SimulationOptions, Simulator};
        let q = self.read_q(q, "q")?;
        let v = self.read_q(v, "v")?;
        let zero = vec![0.0; v.len()];
        let mut sim = Simulator::new(&self.model, &q, &zero, SimulationOptions::default())
            .map_err(core_err("q"))?;
        let out = sim.closing_rates(&v).map_err(core_err("v"))?;
        Ok(vec1(py, &out))
    }

    /// simulate(q, v=None, torques=None, duration=1.0, dt=1e-3, gravity=None,
    /// compensate_gravity=False) -> dict of arrays over the steps (row 0 the start): "t",
    /// "q" and "v" (steps + 1, n: concatenated), "handle" (steps + 1, 4, 4), "kinetic",
    /// "potential", "closure"; "torques" (steps, n_active: applied, compensation included).
    /// torques: None (zero), one row (n_active,) held throughout, or one row per step.
    #[pyo3(signature = (q, v = None, torques = None, duration = 1.0, dt = 1e-3, gravity = None, compensate_gravity = false))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: Option<&Bound<'py, PyAny>>,
        torques: Option<&Bound<'py, PyAny>>,
        duration: f64,
        dt: f64,
        gravity: Option<&Bound<'py, PyAny>>,
        compensate_gravity: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hd2_core::device::{SimulationOptions, Simulator};
        const MAX_STEPS: f64 = 1e6;
        let q = self.read_q(q, "q")?;
        let n = q.len();
        let v = match v {
            Some(v) => self.read_q(v, "v")?,
            None => vec![0.0; n],
        };
        if !(dt.is_finite() && dt > 0.0) {
            return Err(value_error(format!(
                "dt: {dt} s must be finite and positive"
            )));
        }
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(value_error(format!(
                "duration: {duration} s must be finite and not negative"
            )));
        }
        let steps_f = (duration / dt).round();
        if steps_f > MAX_STEPS {
            return Err(value_error(format!(
                "duration / dt = {steps_f:.0} steps, more than {MAX_STEPS:.0} (the returned arrays hold every step): shorten the run or use `hd2 simulate`, which streams to a log"
            )));
        }
        let steps = steps_f as usize;
        let na = self.model.active_joints().len();
        // One row held throughout, or one row per step (told apart by the array's rank).
        let tau = match torques {
            None => vec![0.0; na],
            Some(t) => {
                let ndim = t
                    .getattr("ndim")
                    .and_then(|d| d.extract::<usize>())
                    .unwrap_or(1);
                if ndim == 2 {
                    read(t, "torques (one row per step)", &[steps, na])?
                } else {
                    read(t, "torques (held)", &[na])?
                }
            }
        };
        let per_step = tau.len() != na;
        let options = SimulationOptions {
            dt,
            gravity: crate::arm::gravity_arg(gravity)?,
            compensate_gravity,
        };
        let model = &self.model;
        let run = py.detach(|| -> hd2_core::Result<_> {
            let mut sim = Simulator::new(model, &q, &v, options)?;
            let rows = steps + 1;
            let mut out = SimRecord {
                t: Vec::with_capacity(rows),
                q: Vec::with_capacity(rows * n),
                v: Vec::with_capacity(rows * n),
                handle: Vec::with_capacity(rows * 16),
                kinetic: Vec::with_capacity(rows),
                potential: Vec::with_capacity(rows),
                closure: Vec::with_capacity(rows),
                torques: Vec::with_capacity(steps * na),
            };
            out.push(&mut sim)?;
            for s in 0..steps {
                let row = if per_step {
                    &tau[s * na..(s + 1) * na]
                } else {
                    &tau[..]
                };
                sim.step(row)
                    .map_err(|e| hd2_core::Error::InvalidArgument {
                        reason: format!("simulation step {} (t = {:.6} s): {e}", s + 1, sim.time()),
                    })?;
                out.torques.extend_from_slice(sim.applied_torques());
                out.push(&mut sim)?;
            }
            Ok(out)
        });
        let r = run.map_err(core_err("simulate"))?;
        let rows = steps + 1;
        let d = PyDict::new(py);
        d.set_item("t", vec1(py, &r.t))?;
        let m2 = |x: Vec<f64>, c: usize| -> PyResult<Bound<'py, PyArray2<f64>>> {
            let a = Array2::from_shape_vec((x.len() / c.max(1), c), x)
                .map_err(|e| value_error(e.to_string()))?;
            Ok(a.into_pyarray(py))
        };
        d.set_item("q", m2(r.q, n)?)?;
        d.set_item("v", m2(r.v, n)?)?;
        let h = numpy::ndarray::Array3::from_shape_vec((rows, 4, 4), r.handle)
            .map_err(|e| value_error(e.to_string()))?;
        d.set_item("handle", h.into_pyarray(py))?;
        d.set_item("kinetic", vec1(py, &r.kinetic))?;
        d.set_item("potential", vec1(py, &r.potential))?;
        d.set_item("closure", vec1(py, &r.closure))?;
        let tq = Array2::from_shape_vec((steps, na), r.torques)
            .map_err(|e| value_error(e.to_string()))?;
        d.set_item("torques", tq.into_pyarray(py))?;
        Ok(d)
    }

    /// apparent_inertia(q) -> dict: "matrix" (Λ = (D M_a⁻¹ Dᵀ)⁻¹ on the controlled directions),
    /// "basis" (B_c, 6 × n_controlled), "mobility" (6 × 6 twist acceleration per wrench [m; f]),
    /// "mass_min" and "mass_max" (kg: the translational apparent mass's extremes).
    fn apparent_inertia<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let q = self.read_q(q, "q")?;
        let mut data = DeviceData::new(&self.model);
        let ai = hd2_core::device::apparent_inertia(&self.model, &mut data, &q)
            .map_err(core_err("q"))?;
        let arr = |m: &DMatrix<f64>| {
            Array2::from_shape_fn(m.shape(), |(i, j)| m[(i, j)]).into_pyarray(py)
        };
        let d = PyDict::new(py);
        d.set_item("matrix", arr(&ai.matrix))?;
        d.set_item("basis", arr(&ai.basis))?;
        d.set_item("mobility", arr(&ai.mobility))?;
        d.set_item("mass_min", ai.mass_min)?;
        d.set_item("mass_max", ai.mass_max)?;
        Ok(d)
    }

    /// force_capability(q, torque_limits=None) -> dict: "isotropic" (N, the largest force in
    /// every direction), "isotropic_direction", "limiting_motor" (name), "max" (N, the force
    /// polytope's farthest vertex), "max_direction", "squeeze" (whether the internal squeeze was
    /// used). torque_limits: one per motor (default: the motors' effort limits).
    #[pyo3(signature = (q, torque_limits = None))]
    fn force_capability<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        torque_limits: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let q = self.read_q(q, "q")?;
        let na = self.model.active_joints().len();
        let limits = torque_limits
            .map(|l| read(l, "torque_limits", &[na]))
            .transpose()?;
        let mut data = DeviceData::new(&self.model);
        let fc = hd2_core::device::force_capability(&self.model, &mut data, &q, limits.as_deref())
            .map_err(core_err("q"))?;
        let d = PyDict::new(py);
        d.set_item("isotropic", fc.isotropic)?;
        d.set_item(
            "isotropic_direction",
            vec1(py, fc.isotropic_direction.as_slice()),
        )?;
        d.set_item(
            "limiting_motor",
            self.model.active_names()[fc.limiting_motor].clone(),
        )?;
        d.set_item("max", fc.max)?;
        d.set_item("max_direction", vec1(py, fc.max_direction.as_slice()))?;
        d.set_item("squeeze", fc.squeeze)?;
        Ok(d)
    }

    /// The handle wrench [m; f] (controlled part) and the squeeze produced by motor torques.
    fn wrench<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        torques: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
        let q = self.read_q(q, "q")?;
        let tau = read(torques, "torques", &[self.model.active_joints().len()])?;
        let mut data = self.updated(&q)?;
        let mut squeeze = vec![0.0; data.internal_wrench_count().max(1)];
        let w = wrench(&mut data, &tau, &mut squeeze).map_err(core_err("torques"))?;
        Ok((vec1(py, w.to_vector().as_slice()), squeeze[0]))
    }

    /// Workspace sweep over a grid (lo, hi: (3,), resolution m) × handle axes (list of (3,)).
    /// Returns a dict: "table" (poses × 16, the columns of `hd2 workspace`), "columns",
    /// "summary". Runs on all cores with the GIL released. The poses are held (the table), so
    /// the plan's memory is estimated first and refused with MemoryError above `max_memory` GiB
    /// (default: 80 % of the available memory).
    #[pyo3(signature = (lo, hi, resolution, axes, threshold = 20.0, max_memory = None))]
    #[allow(clippy::too_many_arguments)]
    fn workspace<'py>(
        &self,
        py: Python<'py>,
        lo: &Bound<'py, PyAny>,
        hi: &Bound<'py, PyAny>,
        resolution: f64,
        axes: &Bound<'py, PyAny>,
        threshold: f64,
        max_memory: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hd2_core::workspace::{Collect, Keeping, PoseMeasures};
        let plan = self.sweep_plan(lo, hi, resolution, axes, threshold)?;
        crate::errors::budget(&plan.estimate(Keeping::Table), max_memory)?;
        // On a helper thread, with this one watching for Ctrl-C (KeyboardInterrupt within
        // ~20 ms plus one grid line).
        let swept = crate::interrupt::run_interruptible(py, |stop| {
            let mut table = Collect::until(stop);
            let report = plan.run(&mut table);
            report.map(|r| r.map(|r| (table.poses, r.summary)))
        })?;
        let (poses, summary) = swept.map_err(core_err("workspace"))?.ok_or_else(|| {
            pyo3::exceptions::PyKeyboardInterrupt::new_err("workspace sweep stopped")
        })?;
        let d = PyDict::new(py);
        d.set_item("table", records_table(py, &poses))?;
        d.set_item("columns", PoseMeasures::names())?;
        d.set_item("summary", pythonize::pythonize(py, &summary)?)?;
        Ok(d)
    }

    /// The rows of `workspace(lo, hi, resolution, axes)` on grid lines `start..stop` (a line:
    /// the points along x at one (y, z); `ny · nz` lines), computed on all cores with the GIL
    /// released: one slab of a sweep split over processes (`Device.workspace(client=...)`).
    #[allow(clippy::too_many_arguments)]
    fn workspace_slab<'py>(
        &self,
        py: Python<'py>,
        lo: &Bound<'py, PyAny>,
        hi: &Bound<'py, PyAny>,
        resolution: f64,
        axes: &Bound<'py, PyAny>,
        start: usize,
        stop: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        use hd2_core::workspace::Collect;
        let plan = self
            .sweep_plan(lo, hi, resolution, axes, 20.0)?
            .lines(start..stop)
            .map_err(core_err("lines"))?;
        let mut table = Collect::default();
        py.detach(|| plan.run(&mut table))
            .map_err(core_err("workspace"))?;
        Ok(records_table(py, &table.poses))
    }

    /// The number of grid lines (`ny · nz`) of the sweep grid `lo`..`hi` at `resolution`.
    fn workspace_lines(
        &self,
        lo: &Bound<'_, PyAny>,
        hi: &Bound<'_, PyAny>,
        resolution: f64,
        axes: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        Ok(self
            .sweep_plan(lo, hi, resolution, axes, 20.0)?
            .line_count())
    }

    /// The summary `workspace` reports, of a full table (rows in sweep order, e.g. the slabs
    /// of `workspace_slab` concatenated), with the given wall time (s).
    #[allow(clippy::too_many_arguments)]
    fn workspace_summary<'py>(
        &self,
        py: Python<'py>,
        lo: &Bound<'py, PyAny>,
        hi: &Bound<'py, PyAny>,
        resolution: f64,
        axes: &Bound<'py, PyAny>,
        threshold: f64,
        table: &Bound<'py, PyAny>,
        wall_time: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        use hd2_core::workspace::PoseMeasures;
        let width = PoseMeasures::COLUMNS.len();
        let plan = self.sweep_plan(lo, hi, resolution, axes, threshold)?;
        let n = plan.poses();
        let values = {
            // NaN measures (unreachable poses) are valid table entries: read without the
            // finiteness check.
            let arr: numpy::PyReadonlyArray2<'_, f64> = table.extract().map_err(|e| {
                value_error(format!("table: expected a float64 (poses, 16) array ({e})"))
            })?;
            if arr.as_array().shape() != [n, width] {
                return Err(value_error(format!(
                    "table: expected shape ({n}, {width}) for this grid, got {:?}",
                    arr.as_array().shape()
                )));
            }
            arr.as_array().iter().copied().collect::<Vec<f64>>()
        };
        let poses: Vec<PoseMeasures> = values
            .chunks_exact(width)
            .map(PoseMeasures::from_row)
            .collect::<Result<_, _>>()
            .map_err(core_err("table"))?;
        let summary = plan
            .summarize(&poses, wall_time)
            .map_err(core_err("wall_time"))?;
        Ok(pythonize::pythonize(py, &summary)?)
    }

    /// Orientation workspace at `point` ((3,), m): `count` handle axes spread over the cone of
    /// half-angle `tilt` (rad) around `axis`, each evaluated from home. Dict "axes" (count × 3),
    /// "table" (count × 16, the workspace columns), "columns". GIL released; Ctrl-C stops it.
    fn orientation_workspace<'py>(
        &self,
        py: Python<'py>,
        point: &Bound<'py, PyAny>,
        axis: &Bound<'py, PyAny>,
        tilt: f64,
        count: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hd2_core::workspace::{Directions, OrientationPlan, PoseMeasures};
        let (point, axis) = (read_vec3(point, "point")?, read_vec3(axis, "axis")?);
        let cone = Directions::Cone { axis, tilt, count };
        let plan = OrientationPlan::new(&self.model, point, &cone, false)
            .map_err(core_err("orientation_workspace"))?;
        crate::errors::budget(&plan.estimate(), None)?;
        // On a helper thread, with this one watching for Ctrl-C.
        let (poses, summary) = crate::interrupt::run_interruptible(py, |stop| plan.run(stop))?
            .ok_or_else(|| {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("orientation sweep stopped")
            })?;
        let dirs = plan.directions();
        let table = records_table(py, &poses);
        let axes = Array2::from_shape_fn((dirs.len(), 3), |(i, j)| dirs[i][j]);
        let d = PyDict::new(py);
        d.set_item("axes", axes.into_pyarray(py))?;
        d.set_item("table", table)?;
        d.set_item("columns", PoseMeasures::names())?;
        d.set_item("summary", pythonize::pythonize(py, &summary)?)?;
        Ok(d)
    }

    /// Every geometric parameter name (the columns of `sensitivity`).
    fn parameter_names(&self) -> Vec<String> {
        self.model.parameter_names()
    }

    /// Design sensitivities at `q` (per-arm vectors): "names", "matrix" (6 × P handle twists
    /// `[ω; v]` per unit parameter change), "floated" (the most coupled active, or None;
    /// every coupled active takes its share of the smallest correction that keeps the loop
    /// closed, as in assembly); with `measures`, "sigma_min", "condition", "d_sigma_min" and "d_condition"
    /// (dicts name → derivative, structural parameters left out) and "structural".
    #[pyo3(signature = (q, measures = true, step = 1e-5))]
    fn sensitivity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        measures: bool,
        step: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = self.read_q(q, "q")?;
        let (s, ms) = py.detach(|| {
            let s = self.model.sensitivity(&q);
            let ms = measures.then(|| self.model.measure_sensitivity(&q, step));
            (s, ms)
        });
        let s = s.map_err(core_err("sensitivity"))?;
        let ms = ms.transpose().map_err(core_err("measure sensitivity"))?;
        let record = hd2_core::device::SensitivityRecord::new(&self.model, &s, ms.as_ref());
        Ok(pythonize::pythonize(py, &record)?)
    }

    /// One tolerance per parameter from defaults and `overrides` (list of (name or `*`
    /// pattern, tolerance)).
    fn resolve_tolerances(
        &self,
        length: f64,
        angle: f64,
        overrides: Vec<(String, f64)>,
    ) -> PyResult<Vec<f64>> {
        hd2_core::device::ToleranceSpec {
            length,
            angle,
            overrides,
        }
        .resolve(&self.model.parameter_names())
        .map_err(core_err("tolerances"))
    }

    /// Tolerance bound over a grid × axes: dict "table" (poses × 9), "columns". Checked and
    /// sized by the core's plan (`max_memory` GiB, default 80 % of the available memory);
    /// GIL released; Ctrl-C stops it.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (lo, hi, resolution, axes, tolerances, max_memory=None))]
    fn tolerance_workspace<'py>(
        &self,
        py: Python<'py>,
        lo: &Bound<'py, PyAny>,
        hi: &Bound<'py, PyAny>,
        resolution: f64,
        axes: &Bound<'py, PyAny>,
        tolerances: &Bound<'py, PyAny>,
        max_memory: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hd2_core::workspace::{Directions, Grid, ToleranceAt, TolerancePlan};
        let (lo, hi) = (read_vec3(lo, "lo")?, read_vec3(hi, "hi")?);
        let grid = Grid::new(lo, hi, resolution).map_err(core_err("grid"))?;
        let dirs = read_axes(axes)?;
        let np = self.model.parameter_names().len();
        let tol = read(tolerances, "tolerances", &[np])?;
        let plan = TolerancePlan::new(&self.model, grid, &Directions::Axes(dirs), &tol)
            .map_err(core_err("tolerance sweep"))?;
        crate::errors::budget(&plan.estimate(), max_memory)?;
        let report =
            crate::interrupt::run_interruptible(py, |stop| plan.run(stop))?.ok_or_else(|| {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("tolerance sweep stopped")
            })?;
        let d = PyDict::new(py);
        d.set_item("table", records_table(py, &report.bounds))?;
        d.set_item("columns", ToleranceAt::names())?;
        Ok(d)
    }

    /// dynamics_workspace(lo, hi, resolution, axis, apparent_mass, force, torque_limits,
    /// max_memory) -> dict: "table" (points × 11), "columns", "summary" (as `hd2 workspace
    /// --measures`'s dynamics.json).
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (lo, hi, resolution, axis, apparent_mass = true, force = true, torque_limits = None, max_memory = None))]
    fn dynamics_workspace<'py>(
        &self,
        py: Python<'py>,
        lo: &Bound<'py, PyAny>,
        hi: &Bound<'py, PyAny>,
        resolution: f64,
        axis: &Bound<'py, PyAny>,
        apparent_mass: bool,
        force: bool,
        torque_limits: Option<&Bound<'py, PyAny>>,
        max_memory: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        use hd2_core::workspace::{DynamicsAt, DynamicsMeasures, DynamicsPlan, Grid};
        let (lo, hi) = (read_vec3(lo, "lo")?, read_vec3(hi, "hi")?);
        let grid = Grid::new(lo, hi, resolution).map_err(core_err("grid"))?;
        let axis = read_vec3(axis, "axis")?;
        let na = self.model.active_joints().len();
        let limits = torque_limits
            .map(|l| read(l, "torque_limits", &[na]))
            .transpose()?;
        let measures = DynamicsMeasures {
            apparent_mass,
            force,
        };
        let plan = DynamicsPlan::new(&self.model, grid, &axis, measures, limits.as_deref())
            .map_err(core_err("dynamics sweep"))?;
        crate::errors::budget(&plan.estimate(), max_memory)?;
        let report =
            crate::interrupt::run_interruptible(py, |stop| plan.run(stop))?.ok_or_else(|| {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("dynamics sweep stopped")
            })?;
        let d = PyDict::new(py);
        d.set_item("table", records_table(py, &report.rows))?;
        d.set_item("columns", DynamicsAt::names())?;
        d.set_item("summary", pythonize::pythonize(py, &report.summary)?)?;
        Ok(d)
    }

    /// The device's name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }

    /// Active joint names `arm.joint`, in active order.
    #[getter]
    fn active_names(&self) -> Vec<String> {
        self.model.active_names()
    }

    /// Kept passive joint names, in passive order.
    #[getter]
    fn passive_names(&self) -> Vec<String> {
        self.model.passive_names()
    }

    /// Length scale (m) of the dimensionless singular values.
    #[getter]
    fn length_scale(&self) -> f64 {
        self.model.length_scale()
    }

    /// Per-arm home configuration, or None.
    fn home<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyList>>> {
        self.model.home().map(|h| self.per_arm(py, h)).transpose()
    }

    /// Arm k's view of the handle frame (4, 4) at its joint vector.
    fn handle_pose<'py>(
        &self,
        py: Python<'py>,
        k: i64,
        qk: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let arms = self.model.arms();
        // Any integer is read (a negative one too: no OverflowError); only 0..arms is an arm.
        let Some(k) = usize::try_from(k).ok().filter(|&k| k < arms.len()) else {
            return Err(value_error(format!(
                "k: arm index {k} out of range (the device has {} arms: 0 to {})",
                arms.len(),
                arms.len() - 1
            )));
        };
        let q = read(qk, "qk", &[arms[k].arm.dof()])?;
        Ok(mat_out(
            py,
            &self
                .model
                .handle_pose(k, &q)
                .map_err(core_err("qk"))?
                .to_matrix(),
        ))
    }
}

/// The first-order tolerance bound `(position m, orientation rad)` of a sensitivity matrix
/// (6 × P, columns named by `names`) for one tolerance per parameter: the core's
/// `Sensitivity::tolerance_bound`.
#[pyfunction]
pub fn tolerance_bound(
    names: Vec<String>,
    matrix: &Bound<'_, PyAny>,
    tolerances: &Bound<'_, PyAny>,
) -> PyResult<(f64, f64)> {
    let p = names.len();
    let m = read(matrix, "matrix", &[6, p])?;
    let t = read(tolerances, "tolerances", &[p])?;
    let s = hd2_core::device::Sensitivity {
        names,
        matrix: DMatrix::from_row_slice(6, p, &m),
        floated: None,
    };
    s.tolerance_bound(&t).map_err(core_err("tolerances"))
}

/// What `Device.simulate` collects, row by row.
struct SimRecord {
    t: Vec<f64>,
    q: Vec<f64>,
    v: Vec<f64>,
    handle: Vec<f64>,
    kinetic: Vec<f64>,
    potential: Vec<f64>,
    closure: Vec<f64>,
    torques: Vec<f64>,
}

impl SimRecord {
    fn push(&mut self, sim: &mut hd2_core::device::Simulator<'_>) -> hd2_core::Result<()> {
        self.t.push(sim.time());
        self.q.extend_from_slice(sim.q());
        self.v.extend_from_slice(sim.v());
        let m = sim.handle().to_matrix();
        for i in 0..4 {
            for j in 0..4 {
                self.handle.push(m[(i, j)]);
            }
        }
        let (k, p) = sim.energy()?;
        self.kinetic.push(k);
        self.potential.push(p);
        self.closure.push(sim.closure());
        Ok(())
    }
}
