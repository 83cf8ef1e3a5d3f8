//! Python bindings of hd2: conversion only. Each wrapper borrows its arrays, validates shape
//! and finiteness, calls `hd2-core`, and maps errors to `ValueError` naming the argument.
//! The Lie functions are ~100 ns, far below the cost of releasing the GIL, so they keep it;
//! batched calls of later issues release it with `py.detach`.

use hd2_core::lie::{self, Se3, So3, Twist};
use nalgebra::{Matrix3, Matrix4, SMatrix, Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Reads `obj` as a float64 array of exactly `shape`, row-major, all finite.
fn read(obj: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    if obj.is_none() {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a float64 array of shape {}, got None",
            fmt_shape(shape)
        )));
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        PyValueError::new_err(format!("{name}: cannot be read as a float64 array ({e})"))
    })?;
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape {}, got {}",
            fmt_shape(shape),
            fmt_shape(arr.shape())
        )));
    }
    let values: Vec<f64> = arr.as_array().iter().copied().collect();
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: contains a non-finite value ({}) at flat index {i}",
            values[i]
        )));
    }
    Ok(values)
}

fn fmt_shape(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn read_vec3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    Ok(Vector3::from_column_slice(&read(obj, name, &[3])?))
}

fn read_vec6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector6<f64>> {
    Ok(Vector6::from_column_slice(&read(obj, name, &[6])?))
}

fn read_mat<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<SMatrix<f64, N, N>> {
    Ok(SMatrix::<f64, N, N>::from_row_slice(&read(
        obj,
        name,
        &[N, N],
    )?))
}

fn core_err(name: &str) -> impl Fn(hd2_core::Error) -> PyErr + '_ {
    move |e| PyValueError::new_err(format!("{name}: {e}"))
}

fn vec_out<'py, const N: usize>(
    py: Python<'py>,
    v: &SMatrix<f64, N, 1>,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

fn mat_out<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn read_se3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Se3> {
    Se3::from_matrix(&read_mat::<4>(obj, name)?).map_err(core_err(name))
}

fn read_twist(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Twist> {
    Ok(Twist::from_vector(&read_vec6(obj, name)?))
}

/// skew(w) -> (3, 3): the matrix [w]x with skew(w) @ x == cross(w, x).
#[pyfunction]
fn skew<'py>(py: Python<'py>, w: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &lie::skew(&read_vec3(w, "w")?)))
}

/// unskew(W) -> (3,): the vector of a skew-symmetric matrix; ValueError if W is not one.
#[pyfunction]
fn unskew<'py>(py: Python<'py>, m: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let w =
        lie::try_unskew(&read_mat::<3>(m, "W")?, lie::DEFAULT_TOLERANCE).map_err(core_err("W"))?;
    Ok(vec_out(py, &w))
}

/// hat(xi) -> (4, 4): the se(3) matrix of a twist [w; v].
#[pyfunction]
fn hat<'py>(py: Python<'py>, xi: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &read_twist(xi, "xi")?.hat()))
}

/// vee(X) -> (6,): the twist [w; v] of an se(3) matrix; ValueError if X is not one.
#[pyfunction]
fn vee<'py>(py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m: Matrix4<f64> = read_mat::<4>(x, "X")?;
    Ok(vec_out(
        py,
        &Twist::vee(&m).map_err(core_err("X"))?.to_vector(),
    ))
}

/// exp(xi) -> (4, 4): the SE(3) exponential of a twist [w; v].
#[pyfunction]
fn exp<'py>(py: Python<'py>, xi: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &Se3::exp(&read_twist(xi, "xi")?).to_matrix()))
}

/// log(T) -> (6,): the twist [w; v] with |w| in [0, pi] and exp(log(T)) == T.
#[pyfunction]
fn log<'py>(py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(vec_out(py, &read_se3(t, "T")?.log().to_vector()))
}

/// exp_so3(w) -> (3, 3): the rotation exp(skew(w)).
#[pyfunction]
fn exp_so3<'py>(py: Python<'py>, w: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, So3::exp(&read_vec3(w, "w")?).matrix()))
}

/// log_so3(R) -> (3,): the rotation vector with norm in [0, pi].
#[pyfunction]
fn log_so3<'py>(py: Python<'py>, r: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m: Matrix3<f64> = read_mat::<3>(r, "R")?;
    Ok(vec_out(
        py,
        &So3::from_matrix(m).map_err(core_err("R"))?.log(),
    ))
}

/// inverse(T) -> (4, 4): the inverse rigid transform.
#[pyfunction]
fn inverse<'py>(py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &read_se3(t, "T")?.inverse().to_matrix()))
}

/// adjoint(T) -> (6, 6): Ad(T) acting on twists [w; v].
#[pyfunction]
fn adjoint<'py>(py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &read_se3(t, "T")?.adjoint()))
}

/// coadjoint(T) -> (6, 6): Ad(T)^-T acting on wrenches [m; f].
#[pyfunction]
fn coadjoint<'py>(py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &read_se3(t, "T")?.coadjoint()))
}

/// left_jacobian(xi) -> (6, 6): exp(xi + d) ~ exp(J_l d) exp(xi).
#[pyfunction]
fn left_jacobian<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &Se3::left_jacobian(&read_twist(xi, "xi")?)))
}

/// right_jacobian(xi) -> (6, 6): exp(xi + d) ~ exp(xi) exp(J_r d).
#[pyfunction]
fn right_jacobian<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(py, &Se3::right_jacobian(&read_twist(xi, "xi")?)))
}

/// left_jacobian_inverse(xi) -> (6, 6): the inverse of left_jacobian(xi).
#[pyfunction]
fn left_jacobian_inverse<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(
        py,
        &Se3::left_jacobian_inverse(&read_twist(xi, "xi")?),
    ))
}

/// right_jacobian_inverse(xi) -> (6, 6): the inverse of right_jacobian(xi).
#[pyfunction]
fn right_jacobian_inverse<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(mat_out(
        py,
        &Se3::right_jacobian_inverse(&read_twist(xi, "xi")?),
    ))
}

/// The native module `hd2._hd2`; the public Python API is the `hd2` package around it.
#[pymodule]
fn _hd2(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let l = PyModule::new(m.py(), "lie")?;
    l.add_function(wrap_pyfunction!(skew, &l)?)?;
    l.add_function(wrap_pyfunction!(unskew, &l)?)?;
    l.add_function(wrap_pyfunction!(hat, &l)?)?;
    l.add_function(wrap_pyfunction!(vee, &l)?)?;
    l.add_function(wrap_pyfunction!(exp, &l)?)?;
    l.add_function(wrap_pyfunction!(log, &l)?)?;
    l.add_function(wrap_pyfunction!(exp_so3, &l)?)?;
    l.add_function(wrap_pyfunction!(log_so3, &l)?)?;
    l.add_function(wrap_pyfunction!(inverse, &l)?)?;
    l.add_function(wrap_pyfunction!(adjoint, &l)?)?;
    l.add_function(wrap_pyfunction!(coadjoint, &l)?)?;
    l.add_function(wrap_pyfunction!(left_jacobian, &l)?)?;
    l.add_function(wrap_pyfunction!(right_jacobian, &l)?)?;
    l.add_function(wrap_pyfunction!(left_jacobian_inverse, &l)?)?;
    l.add_function(wrap_pyfunction!(right_jacobian_inverse, &l)?)?;
    m.add_submodule(&l)?;
    Ok(())
}
