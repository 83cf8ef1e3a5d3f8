//! Conversions between numpy arrays and nalgebra values, with the validation every wrapper
//! shares: float64 conversion, exact shape, finiteness. Errors are `ValueError`s that name
//! the argument.

use hd2_core::lie::{Se3, Twist};
use nalgebra::{SMatrix, Vector3, Vector6};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;

/// Reads `obj` as a float64 array of exactly `shape`, row-major, all finite.
pub(crate) fn read(obj: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    if obj.is_none() {
        return Err(crate::errors::invalid(format!(
            "{name}: expected a float64 array of shape {}, got None",
            fmt_shape(shape)
        )));
    }
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        crate::errors::invalid(format!("{name}: cannot be read as a float64 array ({e})"))
    })?;
    if arr.shape() != shape {
        return Err(crate::errors::invalid(format!(
            "{name}: expected shape {}, got {}",
            fmt_shape(shape),
            fmt_shape(arr.shape())
        )));
    }
    let values: Vec<f64> = arr.as_array().iter().copied().collect();
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        // Unravel the row-major index so the message points at the entry.
        let mut rest = i;
        let mut index = vec![0; shape.len()];
        for (k, d) in shape.iter().enumerate().rev() {
            index[k] = rest % d;
            rest /= d;
        }
        let index: Vec<String> = index.iter().map(|d| d.to_string()).collect();
        return Err(crate::errors::invalid(format!(
            "{name}: contains a non-finite value ({}) at index ({})",
            values[i],
            index.join(", ")
        )));
    }
    Ok(values)
}

pub(crate) fn fmt_shape(s: &[usize]) -> String {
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

pub(crate) fn read_vec3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    Ok(Vector3::from_column_slice(&read(obj, name, &[3])?))
}

pub(crate) fn read_vec6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector6<f64>> {
    Ok(Vector6::from_column_slice(&read(obj, name, &[6])?))
}

pub(crate) fn read_mat<const N: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<SMatrix<f64, N, N>> {
    Ok(SMatrix::<f64, N, N>::from_row_slice(&read(
        obj,
        name,
        &[N, N],
    )?))
}

pub(crate) fn core_err(name: &str) -> impl Fn(hd2_core::Error) -> PyErr + '_ {
    move |e| crate::errors::from_core(name, &e)
}

pub(crate) fn vec_out<'py, const N: usize>(
    py: Python<'py>,
    v: &SMatrix<f64, N, 1>,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

pub(crate) fn mat_out<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]).into_pyarray(py)
}

pub(crate) fn read_se3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Se3> {
    Se3::from_matrix(&read_mat::<4>(obj, name)?).map_err(core_err(name))
}

pub(crate) fn read_twist(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Twist> {
    Ok(Twist::from_vector(&read_vec6(obj, name)?))
}

/// Copies the 1-D float64 argument `obj` of length `out.len()` into `out`, all finite.
///
/// The hot path of per-call bindings (`Arm.kinematics`, `Servo.step`): a C-contiguous float64
/// numpy array is read straight from its buffer (no `asarray`, no intermediate `Vec`); anything
/// else (lists, other dtypes, strided views) goes through [`read`], which also words every error.
pub(crate) fn read_into(obj: &Bound<'_, PyAny>, name: &str, out: &mut [f64]) -> PyResult<()> {
    if let Ok(arr) = obj.cast::<PyArray1<f64>>()
        // SAFETY: the GIL is held from here to the copy and no Python code runs in between, so
        // nothing else can resize or free the buffer; the values are copied out at once (an
        // output array aliasing this input is only written after the copy). This skips
        // rust-numpy's dynamic borrow tracking, a third of the call's cost at servo rates.
        && let Ok(s) = unsafe { arr.as_slice() }
        && s.len() == out.len()
        && s.iter().all(|x| x.is_finite())
    {
        out.copy_from_slice(s);
        return Ok(());
    }
    let v = read(obj, name, &[out.len()])?;
    out.copy_from_slice(&v);
    Ok(())
}

/// Checks that `out` is a writeable, C-contiguous float64 array of exactly `shape` and returns
/// it, so a loop can reuse its output arrays (`out=` arguments).
pub(crate) fn check_out<'py, D: numpy::ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<Bound<'py, numpy::PyArray<f64, D>>> {
    let arr = obj.cast::<numpy::PyArray<f64, D>>().map_err(|_| {
        crate::errors::invalid(format!(
            "{name}: expected a float64 numpy array of shape {}",
            fmt_shape(shape)
        ))
    })?;
    if arr.shape() != shape {
        return Err(crate::errors::invalid(format!(
            "{name}: expected shape {}, got {}",
            fmt_shape(shape),
            fmt_shape(arr.shape())
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(crate::errors::invalid(format!(
            "{name}: must be a C-contiguous array"
        )));
    }
    Ok(arr.clone())
}

/// Writes `values` (row-major) into the C-contiguous float64 array `arr` of the same size.
pub(crate) fn write_into<D: numpy::ndarray::Dimension>(
    arr: &Bound<'_, numpy::PyArray<f64, D>>,
    values: impl Iterator<Item = f64>,
) -> PyResult<()> {
    // SAFETY: `arr` is a live array object (the GIL is held for the whole write and no Python
    // code runs during it); its flags and data pointer are read through numpy's C struct.
    let writeable =
        unsafe { (*arr.as_array_ptr()).fields.flags & numpy::npyffi::NPY_ARRAY_WRITEABLE != 0 };
    if !writeable {
        return Err(crate::errors::invalid(
            "out: cannot be written (a read-only array)",
        ));
    }
    // SAFETY: as above, and the array is C-contiguous (new, or checked by `check_out`); no
    // Rust borrow of it is alive (`check_out` returns the object, not a view).
    let dst = unsafe { arr.as_slice_mut() }
        .map_err(|e| crate::errors::invalid(format!("out: not contiguous ({e})")))?;
    for (d, v) in dst.iter_mut().zip(values) {
        *d = v;
    }
    Ok(())
}
