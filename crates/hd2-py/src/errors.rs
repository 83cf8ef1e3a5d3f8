//! The exception hierarchy: every failure raised by hd2 is an `hd2.Error` (a `ValueError`, so
//! code written against the older bare `ValueError`s still catches it), with subclasses for
//! the failures a script wants to tell apart. File problems are the built-in `OSError`s
//! (`FileNotFoundError` for a missing file).

use pyo3::create_exception;
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::prelude::*;

create_exception!(
    hd2,
    Error,
    PyValueError,
    "Base class of every hd2 error: bad input (shape, NaN, unknown name), or a kinematic failure (subclasses)."
);
create_exception!(
    hd2,
    UnreachableError,
    Error,
    "A requested pose is outside the reach of an arm or of the device."
);
create_exception!(
    hd2,
    NotConvergedError,
    Error,
    "An iterative solve (inverse kinematics, assembly) stopped before meeting its tolerance."
);
create_exception!(
    hd2,
    SingularError,
    Error,
    "A matrix the computation must invert is singular: the configuration is singular."
);

/// An `hd2.Error` with `msg`.
pub(crate) fn invalid(msg: impl Into<String>) -> PyErr {
    Error::new_err(msg.into())
}

/// The exception for a core error: the subclass its variant names, the message prefixed with
/// the argument or stage `name`.
pub(crate) fn from_core(name: &str, e: &hd2_core::Error) -> PyErr {
    let msg = if name.is_empty() {
        e.to_string()
    } else {
        format!("{name}: {e}")
    };
    match e {
        hd2_core::Error::Unreachable { .. } => UnreachableError::new_err(msg),
        hd2_core::Error::NotConverged { .. } => NotConvergedError::new_err(msg),
        hd2_core::Error::Singular { .. } => SingularError::new_err(msg),
        _ => Error::new_err(msg),
    }
}

/// The `OSError` subclass for an I/O failure on `path`.
pub(crate) fn from_io(path: &str, what: &str, e: &std::io::Error) -> PyErr {
    let msg = format!("{what} '{path}': {e}");
    match e.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err((2, msg, path.to_string())),
        std::io::ErrorKind::PermissionDenied => {
            PyPermissionError::new_err((13, msg, path.to_string()))
        }
        std::io::ErrorKind::IsADirectory => {
            PyIsADirectoryError::new_err((21, msg, path.to_string()))
        }
        _ => PyOSError::new_err(msg),
    }
}

/// The memory budget of a plan ([`hd2_core::budget::Estimate`]): `max_memory` GiB when given
/// (else 80 % of the available memory), refused with `MemoryError` naming the estimate, the
/// limit and the `max_memory=GIB` escape; a bad `max_memory` is a `ValueError`.
pub(crate) fn budget(
    estimate: &hd2_core::budget::Estimate,
    max_memory: Option<f64>,
) -> PyResult<()> {
    let limit = hd2_io::memory::limit_from_gib_named(max_memory, "max_memory").map_err(invalid)?;
    hd2_io::memory::check_estimate(estimate, limit, "max_memory", None)
        .map_err(pyo3::exceptions::PyMemoryError::new_err)
}

/// Adds the exception classes to the native module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("UnreachableError", py.get_type::<UnreachableError>())?;
    m.add("NotConvergedError", py.get_type::<NotConvergedError>())?;
    m.add("SingularError", py.get_type::<SingularError>())?;
    Ok(())
}
