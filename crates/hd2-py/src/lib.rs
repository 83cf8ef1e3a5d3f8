//! Python bindings of hd2: conversion only. Each wrapper borrows its arrays, validates shape
//! and finiteness, calls `hd2-core`, and maps errors to the `hd2.Error` hierarchy (`errors`) naming the argument.
//! The Lie functions are ~100 ns, far below the cost of releasing the GIL, so they keep it;
//! batched calls release it with `py.detach`.

mod arm;
mod convert;
mod design;
mod device;
mod errors;
mod interrupt;
mod lie;
mod servo;
mod track;

use pyo3::prelude::*;

/// Runs the `hd2` command line (the cargo binary's, `hd2_cli::main_from`) on `argv` (program
/// name first) and returns its exit status; the GIL is released while it runs.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<std::ffi::OsString>) -> u8 {
    py.detach(|| hd2_cli::main_from(argv))
}

/// The native module `hd2._hd2`; the public Python API is the `hd2` package around it.
#[pymodule]
fn _hd2(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The column names of every workspace table (`hd2_core::workspace::COLUMNS`).
    m.add("WORKSPACE_COLUMNS", hd2_core::workspace::COLUMNS.to_vec())?;
    // The one closure rule (`hd2_core::device::CLOSURE_TOLERANCE`, rad and m).
    m.add("CLOSURE_TOLERANCE", hd2_core::device::CLOSURE_TOLERANCE)?;
    errors::register(m)?;
    let l = PyModule::new(m.py(), "lie")?;
    lie::register(&l)?;
    m.add_submodule(&l)?;
    m.add_class::<arm::Arm>()?;
    m.add_class::<device::NativeDevice>()?;
    m.add_class::<track::TrackRun>()?;
    m.add_class::<servo::Servo>()?;
    m.add_function(wrap_pyfunction!(track::track_native, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_grid, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_samples, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_score, m)?)?;
    m.add_function(wrap_pyfunction!(design::pareto_front, m)?)?;
    m.add_function(wrap_pyfunction!(device::tolerance_bound, m)?)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    Ok(())
}
