//! `hd2.Arm`: a serial arm (DH, modified DH or URDF) with FK and Jacobians, single and batched.

use hd2_core::arm::{
    ArmData, ArmModel, DhConvention, DhRow, JacobianFrame, JointKind, compute_jacobian,
    forward_kinematics,
};
use hd2_core::lie::Se3;
use hd2_io::urdf::{arm_from_urdf, arm_to_urdf};
use nalgebra::{Matrix4, Vector3};
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;

use std::sync::Mutex;

use crate::convert::{check_out, core_err, read, read_into, read_mat, read_vec3, write_into};
use nalgebra::Matrix6xX;
use numpy::Ix2;
use numpy::PyArrayMethods;
use numpy::PyUntypedArrayMethods;

fn value_error(msg: String) -> PyErr {
    crate::errors::invalid(msg)
}

/// A serial arm. Build with `Arm.from_dh` or `Arm.from_urdf`.
#[pyclass(module = "hd2", frozen)]
pub struct Arm {
    pub(crate) model: ArmModel,
    /// Working memory reused by the per-call methods (a fresh one when another thread holds it).
    data: Mutex<ArmData>,
}

impl Arm {
    pub(crate) fn new(model: ArmModel) -> Self {
        let data = Mutex::new(ArmData::new(&model));
        Self { model, data }
    }

    /// Runs `f` on this arm's reused data, or on fresh data when it is in use elsewhere.
    fn with_data<R>(&self, f: impl FnOnce(&mut ArmData) -> R) -> R {
        match self.data.try_lock() {
            Ok(mut d) => f(&mut d),
            Err(_) => f(&mut ArmData::new(&self.model)),
        }
    }

    /// Reads `q` (length dof) into a stack buffer and runs FK on the reused data.
    fn fk_then<R>(
        &self,
        q: &Bound<'_, PyAny>,
        f: impl FnOnce(&mut ArmData) -> PyResult<R>,
    ) -> PyResult<R> {
        let n = self.model.dof();
        let mut buf = [0.0; 16];
        let mut heap = Vec::new();
        let q_slice: &mut [f64] = if n <= buf.len() {
            &mut buf[..n]
        } else {
            heap.resize(n, 0.0);
            &mut heap
        };
        read_into(q, "q", q_slice)?;
        let model = &self.model;
        self.with_data(|data| {
            forward_kinematics(model, data, q_slice).map_err(core_err("q"))?;
            f(data)
        })
    }
}

/// `(T, J)` as numpy arrays (single, or batched).
type PoseJacobian<'py, A> = (Bound<'py, A>, Bound<'py, A>);

/// A tip pose as a new (4, 4) array, or written into `out`.
fn pose_out<'py>(
    py: Python<'py>,
    t: &Se3,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let arr = match out {
        Some(o) => check_out::<Ix2>(o, "out[0]", &[4, 4])?,
        None => PyArray2::zeros(py, [4, 4], false),
    };
    let m: Matrix4<f64> = t.to_matrix();
    write_into(&arr, (0..16).map(|k| m[(k / 4, k % 4)]))?;
    Ok(arr)
}

/// A 6×n Jacobian as a new (6, n) array, or written into `out`.
fn jacobian_out<'py>(
    py: Python<'py>,
    j: &Matrix6xX<f64>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = j.ncols();
    let arr = match out {
        Some(o) => check_out::<Ix2>(o, "out[1]", &[6, n])?,
        None => PyArray2::zeros(py, [6, n], false),
    };
    write_into(&arr, (0..6 * n).map(|k| j[(k / n, k % n)]))?;
    Ok(arr)
}

/// Writes the Jacobian (column-major 6×n) into the row-major block `dst` (length 6n).
#[inline]
fn jacobian_rows(j: &Matrix6xX<f64>, dst: &mut [f64]) {
    let n = j.ncols();
    for (c, col) in j.as_slice().chunks_exact(6).enumerate() {
        for (r, &x) in col.iter().enumerate() {
            dst[r * n + c] = x;
        }
    }
}

/// Writes a pose row-major into `dst` (length 16).
#[inline]
fn pose_rows(t: &Se3, dst: &mut [f64]) {
    let m: Matrix4<f64> = t.to_matrix();
    for (c, col) in m.as_slice().chunks_exact(4).enumerate() {
        for (r, &x) in col.iter().enumerate() {
            dst[r * 4 + c] = x;
        }
    }
}

/// Borrows an (m, n) float64 C-contiguous batch without copying, or reads any other array-like
/// (Fortran-ordered, strided, transposed views, lists) in logical order.
fn with_batch<R>(
    obj: &Bound<'_, PyAny>,
    n: usize,
    f: impl FnOnce(usize, &[f64]) -> PyResult<R>,
) -> PyResult<R> {
    if let Ok(arr) = obj.cast::<PyArray2<f64>>()
        && arr.shape()[1] == n
        // Row-major only: rust-numpy's `as_slice` also accepts a Fortran-ordered array, whose
        // memory order is column by column (issue 25: the batch then read wrong joint vectors).
        && arr.is_c_contiguous()
        && let Ok(ro) = arr.try_readonly()
        && let Ok(s) = ro.as_slice()
        && s.iter().all(|x| x.is_finite())
    {
        return f(arr.shape()[0], s);
    }
    let (m, values) = read_batch(obj, n)?;
    f(m, &values)
}

fn parse_frame(frame: &str, point: Option<Vector3<f64>>) -> PyResult<JacobianFrame> {
    match (frame, point) {
        ("aligned", None) => Ok(JacobianFrame::Aligned),
        ("aligned", Some(p)) => Ok(JacobianFrame::AlignedAt(p)),
        ("spatial", None) => Ok(JacobianFrame::Spatial),
        ("body", None) => Ok(JacobianFrame::Body),
        ("spatial" | "body", Some(_)) => Err(value_error(format!(
            "point: only frame='aligned' takes a point, got frame='{frame}'"
        ))),
        _ => Err(value_error(format!(
            "frame: expected 'spatial', 'aligned' or 'body', got '{frame}'"
        ))),
    }
}

/// Reads an (m, n) batch of joint vectors.
fn read_batch(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<(usize, Vec<f64>)> {
    let shape: Vec<usize> = obj
        .getattr("shape")
        .and_then(|s| s.extract())
        .or_else(|_| {
            let np = obj.py().import("numpy")?;
            np.call_method1("shape", (obj,))?.extract()
        })
        .map_err(|e| value_error(format!("Q: cannot be read as a float64 array ({e})")))?;
    if shape.len() != 2 || shape[1] != n {
        return Err(value_error(format!(
            "Q: expected shape (m, {n}), got {}",
            crate::convert::fmt_shape(&shape)
        )));
    }
    Ok((shape[0], read(obj, "Q", &shape)?))
}

/// A joint vector read without allocating for arms of up to 16 coordinates (the dynamics'
/// per-call arguments, as `fk_then` reads `q`).
struct Rates {
    stack: [f64; 16],
    heap: Vec<f64>,
    n: usize,
}

impl Rates {
    fn read(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Self> {
        let mut r = Self {
            stack: [0.0; 16],
            heap: Vec::new(),
            n,
        };
        if n > r.stack.len() {
            r.heap.resize(n, 0.0);
            read_into(obj, name, &mut r.heap)?;
        } else {
            read_into(obj, name, &mut r.stack[..n])?;
        }
        Ok(r)
    }

    fn slice(&self) -> &[f64] {
        if self.n > self.stack.len() {
            &self.heap
        } else {
            &self.stack[..self.n]
        }
    }
}

/// One body's `(mass, com, inertia)` as `Arm.inertias` gives it.
type BodyInertia<'py> = (
    f64,
    Bound<'py, numpy::PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// A gravity vector argument (default: standard gravity along −z).
pub(crate) fn gravity_arg(g: Option<&Bound<'_, PyAny>>) -> PyResult<Vector3<f64>> {
    match g {
        None => Ok(Vector3::new(0.0, 0.0, -hd2_core::arm::STANDARD_GRAVITY)),
        Some(g) => read_vec3(g, "gravity"),
    }
}

impl Arm {
    fn q(&self, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        read(obj, "q", &[self.model.dof()])
    }
}

impl Arm {
    /// The batched FK + Jacobian behind `jacobian_batch` and `kinematics_batch`.
    #[allow(clippy::type_complexity)]
    fn kinematics_batch_impl<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
        poses: bool,
    ) -> PyResult<(Option<Bound<'py, PyArray3<f64>>>, Bound<'py, PyArray3<f64>>)> {
        let n = self.model.dof();
        let point = point.map(|p| read_vec3(p, "point")).transpose()?;
        let frame = parse_frame(frame, point)?;
        let model = &self.model;
        with_batch(q, n, |m, values| {
            let jout = PyArray3::<f64>::zeros(py, [m, 6, n], false);
            let tout = poses.then(|| PyArray3::<f64>::zeros(py, [m, 4, 4], false));
            {
                let mut jrw = jout.readwrite();
                let jdst = jrw.as_slice_mut().expect("a new array is contiguous");
                let mut trw = tout.as_ref().map(|t| t.readwrite());
                let mut tdst = trw
                    .as_mut()
                    .map(|t| t.as_slice_mut().expect("a new array is contiguous"));
                py.detach(|| -> Result<(), hd2_core::Error> {
                    let mut data = ArmData::new(model);
                    for (i, row) in values.chunks_exact(n.max(1)).take(m).enumerate() {
                        forward_kinematics(model, &mut data, row)?;
                        if let Some(t) = tdst.as_mut() {
                            pose_rows(data.tip(), &mut t[16 * i..16 * i + 16]);
                        }
                        let j = compute_jacobian(model, &mut data, frame)?;
                        jacobian_rows(j, &mut jdst[6 * n * i..6 * n * (i + 1)]);
                    }
                    Ok(())
                })
                .map_err(core_err("Q"))?;
            }
            Ok((tout, jout))
        })
    }
}

#[pymethods]
impl Arm {
    /// Arm.from_dh(rows, convention="standard", kinds=None, active=None, tip=None, name="arm")
    ///
    /// rows: (n, 4) array of (alpha, a, d, theta); the joint variable adds to theta (revolute)
    /// or d (prismatic). kinds: n strings "revolute"/"prismatic"/"spherical"/"cylindrical"
    /// (default all revolute); a spherical row is the ball `exp(φ)` at the row's joint (three
    /// entries of q, `<name>.x/.y/.z`, passive: give `active` False for it), θ and d constant;
    /// a cylindrical row is its two exact DH rows (revolute `<name>.r`, then prismatic
    /// `<name>.p`: θ and d both vary).
    /// active: n bools (default all True). tip: optional 4x4 transform after the last row.
    #[staticmethod]
    #[pyo3(signature = (rows, convention = "standard", kinds = None, active = None, tip = None, name = "arm"))]
    fn from_dh(
        rows: &Bound<'_, PyAny>,
        convention: &str,
        kinds: Option<Vec<String>>,
        active: Option<Vec<bool>>,
        tip: Option<&Bound<'_, PyAny>>,
        name: &str,
    ) -> PyResult<Self> {
        let convention: DhConvention = convention
            .parse()
            .map_err(|e| value_error(format!("convention: {e}")))?;
        let n = rows.len().map_err(|_| {
            value_error("rows: expected an (n, 4) array of (alpha, a, d, theta)".into())
        })?;
        let values = read(rows, "rows", &[n, 4])?;
        // "cylindrical" rows are their two DH rows (DhRow::cylindrical); "universal" is two rows
        // the caller writes.
        let kinds: Vec<Option<JointKind>> = match kinds {
            None => vec![Some(JointKind::Revolute); n],
            Some(k) if k.len() != n => {
                return Err(value_error(format!(
                    "kinds: expected {n} entries (one per row), got {}",
                    k.len()
                )));
            }
            Some(k) => k
                .iter()
                .enumerate()
                .map(|(i, s)| match s.as_str() {
                    "cylindrical" => Ok(None),
                    "universal" => Err(value_error(format!(
                        "kinds[{i}]: a universal joint is two DH rows (two revolutes, the first with α = ±π/2 and a = 0), or use Arm.from_chain"
                    ))),
                    _ => s
                        .parse::<JointKind>()
                        .map(Some)
                        .map_err(|e| value_error(format!("kinds[{i}]: {e} (or cylindrical)"))),
                })
                .collect::<PyResult<_>>()?,
        };
        let active = match active {
            None => vec![true; n],
            Some(a) if a.len() != n => {
                return Err(value_error(format!(
                    "active: expected {n} entries (one per row), got {}",
                    a.len()
                )));
            }
            Some(a) => a,
        };
        let tip = match tip {
            None => None,
            Some(t) => Some(Se3::from_matrix(&read_mat::<4>(t, "tip")?).map_err(core_err("tip"))?),
        };
        let mut rows: Vec<DhRow> = Vec::with_capacity(n);
        for i in 0..n {
            let v = (
                values[4 * i],
                values[4 * i + 1],
                values[4 * i + 2],
                values[4 * i + 3],
            );
            match kinds[i] {
                Some(kind) => rows.push(DhRow {
                    alpha: v.0,
                    a: v.1,
                    d: v.2,
                    theta: v.3,
                    kind,
                    active: active[i],
                    limits: None,
                    name: None,
                }),
                None => rows.extend(DhRow::cylindrical(
                    v,
                    convention,
                    active[i],
                    &format!("joint{}", rows.len() + 1),
                )),
            }
        }
        let model = ArmModel::from_dh(name, &rows, convention, tip).map_err(core_err("rows"))?;
        Ok(Self::new(model))
    }

    /// Arm.from_chain(joints, tip=None, name="arm")
    ///
    /// An arm from generic joints, the device file's `chain`: per joint a dict with `name`
    /// (required), `kind` ("revolute" default, "prismatic", "spherical", "universal",
    /// "cylindrical"), `active` (default True), `offset`, `limits`, `placement` (a 4 × 4 pose of
    /// the joint frame in the previous one at zero motion, or `{"xyz", "rpy" | "rotation"}`),
    /// `axis` (default z), `axes` (a universal joint's two) and `mimic` (`{"joint",
    /// "multiplier", "offset"}`). tip: optional 4 × 4 `joint[n]_from_tip`. Errors name the
    /// joint and the key.
    #[staticmethod]
    #[pyo3(signature = (joints, tip = None, name = "arm"))]
    fn from_chain(
        joints: Vec<Bound<'_, pyo3::types::PyDict>>,
        tip: Option<&Bound<'_, PyAny>>,
        name: &str,
    ) -> PyResult<Self> {
        use pyo3::types::PyDictMethods;
        let mut chain = Vec::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            let d = j.copy()?;
            if let Some(p) = d.get_item("placement")?
                && !p.is_instance_of::<pyo3::types::PyDict>()
            {
                let what = format!("joints[{i}].placement");
                let t =
                    Se3::from_matrix(&read_mat::<4>(&p, &what)?).map_err(core_err("placement"))?;
                let pose = pyo3::types::PyDict::new(d.py());
                pose.set_item("xyz", t.translation().as_slice().to_vec())?;
                let r = t.rotation().matrix();
                let rows: Vec<Vec<f64>> = (0..3)
                    .map(|a| (0..3).map(|b| r[(a, b)]).collect())
                    .collect();
                pose.set_item("rotation", rows)?;
                d.set_item("placement", pose)?;
            }
            let v: toml::Value = pythonize::depythonize(d.as_any()).map_err(|e| {
                value_error(format!(
                    "joints[{i}]: not a joint of numbers, strings, lists and dicts ({e})"
                ))
            })?;
            chain.push(v);
        }
        let tip = match tip {
            None => Se3::identity(),
            Some(t) => Se3::from_matrix(&read_mat::<4>(t, "tip")?).map_err(core_err("tip"))?,
        };
        let model = hd2_io::device::arm_from_chain(name, toml::Value::Array(chain), tip)
            .map_err(|e| value_error(format!("arm '{name}': {e}")))?;
        Ok(Self::new(model))
    }

    /// Arm.from_urdf(path, base_link, tip_link, active=None)
    ///
    /// Reads the chain base_link -> tip_link of a URDF file. path: a str or os.PathLike, always
    /// a path (URDF text goes to `Arm.from_urdf_text`: nothing is decided by sniffing the
    /// string). active: names of the active joints (default: all). A missing file raises
    /// FileNotFoundError.
    #[staticmethod]
    #[pyo3(signature = (path, base_link, tip_link, active = None))]
    fn from_urdf(
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        base_link: &str,
        tip_link: &str,
        active: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let path: std::path::PathBuf = path.extract().map_err(|_| {
            value_error(
                "path: expected a str path or an os.PathLike (URDF text: Arm.from_urdf_text)"
                    .into(),
            )
        })?;
        let read_path = path.clone();
        let text = crate::interrupt::run_abandonable(py, move || {
            Ok(hd2_io::device::read_urdf_file(&read_path))
        })?
        .map_err(|e| {
            let looks_like_text = path.to_string_lossy().trim_start().starts_with('<');
            if looks_like_text && e.kind() == std::io::ErrorKind::NotFound {
                value_error(
                    "path: this is URDF text, not a path; read it with Arm.from_urdf_text(text, base_link, tip_link)".into(),
                )
            } else {
                crate::errors::from_io(&path.display().to_string(), "cannot read URDF file", &e)
            }
        })?;
        Self::from_urdf_text(py, &text, base_link, tip_link, active)
    }

    /// Arm.from_urdf_text(text, base_link, tip_link, active=None)
    ///
    /// Reads the chain base_link -> tip_link of URDF text (see `from_urdf`).
    #[staticmethod]
    #[pyo3(signature = (text, base_link, tip_link, active = None))]
    fn from_urdf_text(
        py: Python<'_>,
        text: &str,
        base_link: &str,
        tip_link: &str,
        active: Option<Vec<String>>,
    ) -> PyResult<Self> {
        // Parsed on a thread of its own so that Ctrl-C is answered at once (a URDF at the size
        // limit takes seconds).
        let (text, base, tip) = (
            text.to_string(),
            base_link.to_string(),
            tip_link.to_string(),
        );
        let model = crate::interrupt::run_abandonable(py, move || {
            let names: Option<Vec<&str>> = active
                .as_ref()
                .map(|v| v.iter().map(String::as_str).collect());
            arm_from_urdf(&text, &base, &tip, names.as_deref()).map_err(|e| match &e {
                hd2_io::urdf::UrdfError::Model(core) => crate::errors::from_core("URDF", core),
                _ => value_error(e.to_string()),
            })
        })?;
        Ok(Self::new(model))
    }

    /// Number of joints (the length of q).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// integrate(q, v) -> (n,): `q` moved by the rates `v` (the Jacobian's columns): `q + v`
    /// for revolute and prismatic entries, and on the group for a spherical joint's three,
    /// `φ ← log(exp(φ) exp(ω))` (Pinocchio's `integrate`). The step a Newton loop takes.
    fn integrate<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let mut q = self.q(q)?;
        let v = read(v, "v", &[self.model.dof()])?;
        self.model.check_q(&q).map_err(core_err("q"))?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(value_error(format!(
                "v[{i}] is {}, not a finite rate",
                v[i]
            )));
        }
        self.model.integrate(&mut q, &v);
        Ok(numpy::PyArray1::from_vec(py, q))
    }

    /// normalize(q) -> (n,): the same configuration in its canonical chart: revolute angles in
    /// (−π, π], a spherical joint's rotation vector with |φ| ≤ π.
    fn normalize<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let mut q = self.q(q)?;
        self.model.check_q(&q).map_err(core_err("q"))?;
        self.model.normalize(&mut q);
        Ok(numpy::PyArray1::from_vec(py, q))
    }

    /// The arm's name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }

    /// The names of the entries of q, in chain order (the joints, less the mimic joints).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.coordinate_names().to_vec()
    }

    /// Per entry of q: True when motor-driven.
    #[getter]
    fn active(&self) -> Vec<bool> {
        (0..self.model.dof())
            .map(|c| self.model.coordinate_joint(c).active)
            .collect()
    }

    /// The mimic joints: (name, master, multiplier, offset) for each joint whose variable is
    /// multiplier · q[master] + offset.
    #[getter]
    fn mimic_joints(&self) -> Vec<(String, String, f64, f64)> {
        (0..self.model.joint_count())
            .filter_map(|i| {
                self.model.mimic(i).map(|m| {
                    (
                        self.model.joints()[i].name.clone(),
                        m.master.clone(),
                        m.multiplier,
                        m.offset,
                    )
                })
            })
            .collect()
    }

    /// forward(q, out=None) -> (4, 4): the tip pose in the arm's base frame.
    ///
    /// out: an optional (4, 4) float64 C-contiguous array to write into (returned).
    #[pyo3(signature = (q, out = None))]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.fk_then(q, |data| pose_out(py, data.tip(), out))
    }

    /// kinematics(q, frame="aligned", point=None, out=None) -> (T, J): the tip pose (4, 4) and
    /// the Jacobian (6, n) in `frame` (as `jacobian`), from one FK pass.
    ///
    /// The per-cycle call of a control loop: `T == forward(q)` and `J == jacobian(q, frame,
    /// point)`. out: an optional pair (T_out, J_out) of float64 C-contiguous arrays of those
    /// shapes to write into (returned), so a loop allocates nothing.
    #[pyo3(signature = (q, frame = "aligned", point = None, out = None))]
    fn kinematics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
        out: Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    ) -> PyResult<PoseJacobian<'py, PyArray2<f64>>> {
        let point = point.map(|p| read_vec3(p, "point")).transpose()?;
        let frame = parse_frame(frame, point)?;
        let model = &self.model;
        self.fk_then(q, |data| {
            let t = pose_out(py, data.tip(), out.as_ref().map(|o| &o.0))?;
            let j = compute_jacobian(model, data, frame).map_err(core_err("q"))?;
            let j = jacobian_out(py, j, out.as_ref().map(|o| &o.1))?;
            Ok((t, j))
        })
    }

    /// frames(q) -> (n + 1, 4, 4): the base, then each joint's frame after its motion.
    fn frames<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let frames = self.model.frames(&self.q(q)?).map_err(core_err("q"))?;
        let out = Array3::from_shape_fn((frames.len(), 4, 4), |(k, i, j)| {
            frames[k].to_matrix()[(i, j)]
        });
        Ok(out.into_pyarray(py))
    }

    /// jacobian(q, frame="aligned", point=None, out=None) -> (6, n), rows [w; v].
    ///
    /// frame: "spatial" (v of the body point at the base origin), "aligned" (base axes, v of
    /// the tip origin, or of `point` given in base coordinates), "body" (tip axes and origin).
    /// out: an optional (6, n) float64 C-contiguous array to write into (returned).
    #[pyo3(signature = (q, frame = "aligned", point = None, out = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let point = point.map(|p| read_vec3(p, "point")).transpose()?;
        let frame = parse_frame(frame, point)?;
        let model = &self.model;
        self.fk_then(q, |data| {
            let j = compute_jacobian(model, data, frame).map_err(core_err("q"))?;
            jacobian_out(py, j, out)
        })
    }

    /// structure() -> dict: the arm's model as plain values, for tools that rebuild it (e.g.
    /// `hd2.symbolic`). Keys: `name`; `joints` (per joint, chain order: `name`, `kind`
    /// "revolute"/"prismatic"/"spherical", `active`, `offset`, `limits` or None, `placement` — the 4 × 4
    /// `joint[i−1]_from_joint[i]` at zero motion — and the unit `axis` in the joint's frame);
    /// `tip` (4 × 4 `joint[n]_from_tip`); `coupling` (per joint `(coordinate, multiplier,
    /// offset)`: its variable is `multiplier · q[coordinate] + offset`); `coordinates` (the
    /// names of the entries of q); `dh` (None, or `convention`, `rows` — per row `alpha`, `a`,
    /// `d`, `theta`, `kind`, `active`, `name` — and `extra_tip`, when the arm was built from a
    /// DH table). The generic joint's transform is `placement · motion(axis, offset + variable)`,
    /// and the tip pose the product of those times `tip`.
    fn structure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        use pyo3::types::PyDict;
        let m = &self.model;
        let out = PyDict::new(py);
        out.set_item("name", m.name())?;
        let mut joints = Vec::new();
        for j in m.joints() {
            let d = PyDict::new(py);
            d.set_item("name", &j.name)?;
            d.set_item("kind", j.kind.as_str())?;
            d.set_item("active", j.active)?;
            d.set_item("offset", j.offset)?;
            d.set_item("limits", j.limits.map(|l| l.to_vec()))?;
            d.set_item(
                "placement",
                crate::convert::mat_out(py, &j.placement.to_matrix()),
            )?;
            d.set_item("axis", j.axis.as_slice().to_vec())?;
            joints.push(d);
        }
        out.set_item("joints", joints)?;
        out.set_item("tip", crate::convert::mat_out(py, &m.tip().to_matrix()))?;
        let coupling: Vec<(usize, f64, f64)> =
            (0..m.joint_count()).map(|i| m.coupling(i)).collect();
        out.set_item("coupling", coupling)?;
        out.set_item("coordinates", m.coordinate_names().to_vec())?;
        match m.dh() {
            None => out.set_item("dh", py.None())?,
            Some(dh) => {
                let d = PyDict::new(py);
                d.set_item("convention", dh.convention.as_str())?;
                let mut rows = Vec::new();
                for (i, r) in dh.rows.iter().enumerate() {
                    let row = PyDict::new(py);
                    row.set_item("alpha", r.alpha)?;
                    row.set_item("a", r.a)?;
                    row.set_item("d", r.d)?;
                    row.set_item("theta", r.theta)?;
                    row.set_item("kind", r.kind.as_str())?;
                    row.set_item("active", r.active)?;
                    row.set_item("name", &m.joints()[i].name)?;
                    rows.push(row);
                }
                d.set_item("rows", rows)?;
                d.set_item(
                    "extra_tip",
                    crate::convert::mat_out(py, &dh.extra_tip.to_matrix()),
                )?;
                out.set_item("dh", d)?;
            }
        }
        Ok(out)
    }

    /// rnea(q, v, a, gravity=(0, 0, -9.80665)) -> (n,): inverse dynamics (recursive
    /// Newton–Euler), the joint torques (forces on prismatic joints) `τ = M(q) a + C(q, v) v +
    /// g(q)` that move the arm with rates `v` and accelerations `a` at `q`, under `gravity`
    /// (m/s², base coordinates; Pinocchio's `rnea`). Mimic joints fold onto their master; a
    /// spherical joint's rates are its local angular velocity.
    #[pyo3(signature = (q, v, a, gravity = None))]
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        v: &Bound<'py, PyAny>,
        a: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let n = self.model.dof();
        let (q, v, a) = (
            Rates::read(q, "q", n)?,
            Rates::read(v, "v", n)?,
            Rates::read(a, "a", n)?,
        );
        let g = gravity_arg(gravity)?;
        self.with_data(|d| {
            hd2_core::arm::rnea(&self.model, d, q.slice(), v.slice(), a.slice(), &g)
                .map(|t| numpy::PyArray1::from_slice(py, t.as_slice()))
                .map_err(core_err("q"))
        })
    }

    /// mass_matrix(q) -> (n, n): the joint-space mass matrix `M(q)` (composite-rigid-body
    /// algorithm; symmetric; rotor inertias on the diagonal; Pinocchio's `crba`).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.model.dof();
        let q = Rates::read(q, "q", n)?;
        let m = self.with_data(|d| {
            hd2_core::arm::mass_matrix(&self.model, d, q.slice())
                .map(|m| numpy::ndarray::Array2::from_shape_fn((n, n), |(i, j)| m[(i, j)]))
                .map_err(core_err("q"))
        })?;
        Ok(m.into_pyarray(py))
    }

    /// gravity(q, gravity=(0, 0, -9.80665)) -> (n,): the torques that hold the arm still at
    /// `q` against `gravity` (`g(q) = ∂V/∂q`; Pinocchio's `computeGeneralizedGravity`).
    #[pyo3(signature = (q, gravity = None))]
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let q = Rates::read(q, "q", self.model.dof())?;
        let g = gravity_arg(gravity)?;
        self.with_data(|d| {
            hd2_core::arm::gravity_torques(&self.model, d, q.slice(), &g)
                .map(|t| numpy::PyArray1::from_slice(py, t.as_slice()))
                .map_err(core_err("q"))
        })
    }

    /// inertias -> list of (mass, com (3,), inertia (3, 3)): per joint, the body it moves in
    /// its joint frame (URDF's child link frame); the inertia is about the centre of mass.
    #[getter]
    fn inertias<'py>(&self, py: Python<'py>) -> Vec<BodyInertia<'py>> {
        self.model
            .inertias()
            .iter()
            .map(|b| {
                let r = b.rotational();
                (
                    b.mass(),
                    b.com().as_slice().to_vec().into_pyarray(py),
                    numpy::ndarray::Array2::from_shape_fn((3, 3), |(i, j)| r[(i, j)])
                        .into_pyarray(py),
                )
            })
            .collect()
    }

    /// armature -> list[float]: per joint, the reflected rotor inertia `J_rotor · G²`.
    #[getter]
    fn armature(&self) -> Vec<f64> {
        self.model.armature().to_vec()
    }

    /// with_inertias(inertias, armature=None) -> Arm: the same arm with, per joint, the body it
    /// moves as `(mass, com, inertia)` in its joint frame (inertia (3, 3) about the centre of
    /// mass), and optionally per joint the reflected rotor inertia. Errors name the joint: a
    /// negative mass, an unsymmetric or unphysical inertia (triangle inequality), a wrong count.
    #[pyo3(signature = (inertias, armature = None))]
    fn with_inertias(
        &self,
        inertias: Vec<(f64, Bound<'_, PyAny>, Bound<'_, PyAny>)>,
        armature: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let mut bodies = Vec::with_capacity(inertias.len());
        for (i, (m, c, r)) in inertias.iter().enumerate() {
            let what = match self.model.joints().get(i) {
                Some(j) => format!("inertias[{i}] (joint '{}')", j.name),
                None => format!("inertias[{i}]"),
            };
            let com = read_vec3(c, &format!("{what} com"))?;
            let rot = read_mat::<3>(r, &format!("{what} inertia"))?;
            bodies.push(
                hd2_core::lie::Inertia::new(*m, com, rot, &what).map_err(core_err("inertias"))?,
            );
        }
        let mut model = self
            .model
            .clone()
            .with_inertias(bodies)
            .map_err(core_err("inertias"))?;
        if let Some(a) = armature {
            model = model.with_armature(a).map_err(core_err("armature"))?;
        }
        Ok(Self::new(model))
    }

    /// to_urdf() -> str: the arm as URDF (links "base", "<joint>_link", "tip").
    fn to_urdf(&self) -> String {
        arm_to_urdf(&self.model)
    }

    /// to_toml() -> str: the arm as TOML (a device file's arm keys without base and handle:
    /// its DH table, or its generic joint chain) that `Arm.from_toml_text` reads back to the
    /// same model, bit for bit.
    fn to_toml(&self) -> String {
        hd2_io::device::arm_to_toml(&self.model)
    }

    /// Arm.from_toml_text(text): an arm from the TOML `to_toml` writes (or any device file
    /// arm table with `joints` or `chain`). Errors name the line and key.
    #[staticmethod]
    fn from_toml_text(text: &str) -> PyResult<Self> {
        let model = hd2_io::device::arm_from_toml(text).map_err(|e| value_error(e.to_string()))?;
        Ok(Self::new(model))
    }

    /// Pickle support: the arm as its own TOML (`to_toml`: self-contained, exact — a DH arm
    /// keeps its table, a spherical joint its kind; no file is needed to unpickle).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        Ok((
            py.get_type::<Self>().getattr("from_toml_text")?,
            (hd2_io::device::arm_to_toml(&self.model),)
                .into_pyobject(py)?
                .into_any(),
        ))
    }

    /// forward_batch(Q) -> (m, 4, 4) for an (m, n) batch; releases the GIL.
    fn forward_batch<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.model.dof();
        let model = &self.model;
        with_batch(q, n, |m, values| {
            let out = PyArray3::<f64>::zeros(py, [m, 4, 4], false);
            {
                let mut rw = out.readwrite();
                let dst = rw.as_slice_mut().expect("a new array is contiguous");
                py.detach(|| -> Result<(), hd2_core::Error> {
                    let mut data = ArmData::new(model);
                    for (row, t) in values.chunks_exact(n.max(1)).zip(dst.chunks_exact_mut(16)) {
                        forward_kinematics(model, &mut data, row)?;
                        pose_rows(data.tip(), t);
                    }
                    Ok(())
                })
                .map_err(core_err("Q"))?;
            }
            Ok(out)
        })
    }

    /// jacobian_batch(Q, frame="aligned", point=None) -> (m, 6, n); releases the GIL.
    #[pyo3(signature = (q, frame = "aligned", point = None))]
    fn jacobian_batch<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        Ok(self.kinematics_batch_impl(py, q, frame, point, false)?.1)
    }

    /// kinematics_batch(Q, frame="aligned", point=None) -> (T (m, 4, 4), J (m, 6, n)): the
    /// poses and Jacobians of an (m, n) batch from one FK pass per row; releases the GIL.
    #[pyo3(signature = (q, frame = "aligned", point = None))]
    fn kinematics_batch<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<PoseJacobian<'py, PyArray3<f64>>> {
        let (t, j) = self.kinematics_batch_impl(py, q, frame, point, true)?;
        Ok((t.expect("poses were asked for"), j))
    }

    /// Arms are equal when their models are: the same `to_toml()` text, which reads back to the
    /// same model bit for bit (name, joints, kinds, DH table or chain, limits).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| {
            hd2_io::device::arm_to_toml(&o.get().model) == hd2_io::device::arm_to_toml(&self.model)
        })
    }

    /// Consistent with `__eq__` (an arm is immutable): the hash of its `to_toml()` text.
    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        hd2_io::device::arm_to_toml(&self.model).hash(&mut h);
        h.finish()
    }

    fn __repr__(&self) -> String {
        format!(
            "Arm(name={:?}, dof={}, joints={:?})",
            self.model.name(),
            self.model.dof(),
            self.joint_names()
        )
    }
}
