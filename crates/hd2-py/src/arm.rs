//! `hd2.Arm`: a serial arm (DH, modified DH or URDF) with FK and Jacobians, single and batched.

use hd2_core::arm::{
    ArmData, ArmModel, DhConvention, DhRow, JacobianFrame, JointKind, compute_jacobian,
    forward_kinematics,
};
use hd2_core::lie::Se3;
use hd2_io::urdf::{arm_from_urdf, arm_to_urdf};
use nalgebra::{Matrix4, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::convert::{core_err, mat_out, read, read_mat, read_vec3};

fn value_error(msg: String) -> PyErr {
    crate::errors::invalid(msg)
}

/// A serial arm. Build with `Arm.from_dh` or `Arm.from_urdf`.
#[pyclass(module = "hd2", frozen)]
pub struct Arm {
    pub(crate) model: ArmModel,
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

impl Arm {
    fn q(&self, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        read(obj, "q", &[self.model.dof()])
    }
}

#[pymethods]
impl Arm {
    /// Arm.from_dh(rows, convention="standard", kinds=None, active=None, tip=None, name="arm")
    ///
    /// rows: (n, 4) array of (alpha, a, d, theta); the joint variable adds to theta (revolute)
    /// or d (prismatic). kinds: n strings "revolute"/"prismatic" (default all revolute).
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
        let kinds: Vec<JointKind> = match kinds {
            None => vec![JointKind::Revolute; n],
            Some(k) if k.len() != n => {
                return Err(value_error(format!(
                    "kinds: expected {n} entries (one per row), got {}",
                    k.len()
                )));
            }
            Some(k) => k
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    s.parse::<JointKind>()
                        .map_err(|e| value_error(format!("kinds[{i}]: {e}")))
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
        let rows: Vec<DhRow> = (0..n)
            .map(|i| DhRow {
                alpha: values[4 * i],
                a: values[4 * i + 1],
                d: values[4 * i + 2],
                theta: values[4 * i + 3],
                kind: kinds[i],
                active: active[i],
                limits: None,
                name: None,
            })
            .collect();
        let model = ArmModel::from_dh(name, &rows, convention, tip).map_err(core_err("rows"))?;
        Ok(Self { model })
    }

    /// Arm.from_urdf(path_or_text, base_link, tip_link, active=None)
    ///
    /// Reads the chain base_link -> tip_link. path_or_text: URDF text (a str containing
    /// "<robot") or a file path (str or os.PathLike). active: names of the active joints
    /// (default: all). A missing file raises FileNotFoundError.
    #[staticmethod]
    #[pyo3(signature = (path_or_text, base_link, tip_link, active = None))]
    fn from_urdf(
        path_or_text: &Bound<'_, PyAny>,
        base_link: &str,
        tip_link: &str,
        active: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let text = match path_or_text.extract::<String>() {
            Ok(s) if s.contains("<robot") => s,
            _ => {
                let path: std::path::PathBuf = path_or_text.extract().map_err(|_| {
                    value_error(
                        "path_or_text: expected URDF text, a str path or an os.PathLike".into(),
                    )
                })?;
                std::fs::read_to_string(&path).map_err(|e| {
                    crate::errors::from_io(&path.display().to_string(), "cannot read URDF file", &e)
                })?
            }
        };
        let names: Option<Vec<&str>> = active
            .as_ref()
            .map(|v| v.iter().map(String::as_str).collect());
        let model =
            arm_from_urdf(&text, base_link, tip_link, names.as_deref()).map_err(|e| match &e {
                hd2_io::urdf::UrdfError::Model(core) => crate::errors::from_core("URDF", core),
                _ => value_error(e.to_string()),
            })?;
        Ok(Self { model })
    }

    /// Number of joints (the length of q).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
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

    /// forward(q) -> (4, 4): the tip pose in the arm's base frame.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = self.model.forward(&self.q(q)?).map_err(core_err("q"))?;
        Ok(mat_out(py, &t.to_matrix()))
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

    /// jacobian(q, frame="aligned", point=None) -> (6, n), rows [w; v].
    ///
    /// frame: "spatial" (v of the body point at the base origin), "aligned" (base axes, v of
    /// the tip origin, or of `point` given in base coordinates), "body" (tip axes and origin).
    #[pyo3(signature = (q, frame = "aligned", point = None))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
        point: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let point = point.map(|p| read_vec3(p, "point")).transpose()?;
        let frame = parse_frame(frame, point)?;
        let j = self
            .model
            .jacobian_at(&self.q(q)?, frame)
            .map_err(core_err("q"))?;
        let n = self.model.dof();
        Ok(Array2::from_shape_fn((6, n), |(r, c)| j[(r, c)]).into_pyarray(py))
    }

    /// to_urdf() -> str: the arm as URDF (links "base", "<joint>_link", "tip").
    fn to_urdf(&self) -> String {
        arm_to_urdf(&self.model)
    }

    /// Pickle support: the arm as its own URDF text (self-contained: no file is needed to
    /// unpickle; the forward kinematics and Jacobians are the same functions of `q`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let active: Vec<String> = (0..self.model.dof())
            .filter(|&c| self.model.coordinate_joint(c).active)
            .map(|c| self.model.coordinate_names()[c].clone())
            .collect();
        Ok((
            py.get_type::<Self>().getattr("from_urdf")?,
            (arm_to_urdf(&self.model), "base", "tip", active)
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
        let (m, values) = read_batch(q, n)?;
        let model = &self.model;
        let out = py.detach(|| -> Result<Vec<f64>, hd2_core::Error> {
            let mut data = ArmData::new(model);
            let mut out = Vec::with_capacity(m * 16);
            for row in values.chunks_exact(n) {
                forward_kinematics(model, &mut data, row)?;
                let t: Matrix4<f64> = data.tip().to_matrix();
                out.extend((0..16).map(|k| t[(k / 4, k % 4)]));
            }
            Ok(out)
        });
        let out = out.map_err(core_err("Q"))?;
        Ok(Array3::from_shape_vec((m, 4, 4), out)
            .expect("m * 16 values")
            .into_pyarray(py))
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
        let n = self.model.dof();
        let point = point.map(|p| read_vec3(p, "point")).transpose()?;
        let frame = parse_frame(frame, point)?;
        let (m, values) = read_batch(q, n)?;
        let model = &self.model;
        let out = py.detach(|| -> Result<Vec<f64>, hd2_core::Error> {
            let mut data = ArmData::new(model);
            let mut out = Vec::with_capacity(m * 6 * n);
            for row in values.chunks_exact(n) {
                forward_kinematics(model, &mut data, row)?;
                let j = compute_jacobian(model, &mut data, frame)?;
                out.extend((0..6 * n).map(|k| j[(k / n, k % n)]));
            }
            Ok(out)
        });
        let out = out.map_err(core_err("Q"))?;
        Ok(Array3::from_shape_vec((m, 6, n), out)
            .expect("m * 6n values")
            .into_pyarray(py))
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
