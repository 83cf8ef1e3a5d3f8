//! `hd2.lie`: the Lie-group functions.

use hd2_core::lie::{self, Se3, So3, Twist};
use nalgebra::{Matrix3, Matrix4};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{core_err, mat_out, read_mat, read_se3, read_twist, read_vec3, vec_out};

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

/// left_jacobian_inverse(xi) -> (6, 6): the inverse of left_jacobian(xi); SingularError at
/// |ω| = 2πk (k ≥ 1), where it has none.
#[pyfunction]
fn left_jacobian_inverse<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let j = Se3::try_left_jacobian_inverse(&read_twist(xi, "xi")?).map_err(core_err("xi"))?;
    Ok(mat_out(py, &j))
}

/// right_jacobian_inverse(xi) -> (6, 6): the inverse of right_jacobian(xi); SingularError at
/// |ω| = 2πk (k ≥ 1).
#[pyfunction]
fn right_jacobian_inverse<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let j = Se3::try_right_jacobian_inverse(&read_twist(xi, "xi")?).map_err(core_err("xi"))?;
    Ok(mat_out(py, &j))
}

/// Registers the functions on the submodule `lie`.
pub(crate) fn register(l: &Bound<'_, PyModule>) -> PyResult<()> {
    l.add_function(wrap_pyfunction!(skew, l)?)?;
    l.add_function(wrap_pyfunction!(unskew, l)?)?;
    l.add_function(wrap_pyfunction!(hat, l)?)?;
    l.add_function(wrap_pyfunction!(vee, l)?)?;
    l.add_function(wrap_pyfunction!(exp, l)?)?;
    l.add_function(wrap_pyfunction!(log, l)?)?;
    l.add_function(wrap_pyfunction!(exp_so3, l)?)?;
    l.add_function(wrap_pyfunction!(log_so3, l)?)?;
    l.add_function(wrap_pyfunction!(inverse, l)?)?;
    l.add_function(wrap_pyfunction!(adjoint, l)?)?;
    l.add_function(wrap_pyfunction!(coadjoint, l)?)?;
    l.add_function(wrap_pyfunction!(left_jacobian, l)?)?;
    l.add_function(wrap_pyfunction!(right_jacobian, l)?)?;
    l.add_function(wrap_pyfunction!(left_jacobian_inverse, l)?)?;
    l.add_function(wrap_pyfunction!(right_jacobian_inverse, l)?)?;
    Ok(())
}
