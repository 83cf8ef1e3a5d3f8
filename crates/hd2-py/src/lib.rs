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

use hd2_core::record::Record;
use hd2_core::workspace::PoseMeasures;
use pyo3::prelude::*;

/// Runs the `hd2` command line (the cargo binary's, `hd2_cli::main_embedded`) on `argv` (program
/// name first) and returns its exit status; the GIL is released while it runs.
///
/// Python keeps its own signal handlers: the CLI installs none. While the command runs, this
/// thread checks Python's signals every 20 ms; when a handler raises (Ctrl-C's
/// `KeyboardInterrupt`), the run is asked to stop, finishes its files, and the exception is
/// raised here once it has.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<std::ffi::OsString>) -> PyResult<u8> {
    let mut raised = None;
    let code = py.detach(|| {
        std::thread::scope(|s| {
            let run = s.spawn(|| hd2_cli::main_embedded(argv));
            while !run.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(20));
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    raised = Some(e);
                    hd2_cli::request_stop();
                }
            }
            run.join()
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    code.map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("the hd2 command panicked"))
}

/// `{record name: [(column, unit, field)]}` for every record with a table.
fn record_schemas(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    fn schema<R: Record>() -> (
        &'static str,
        Vec<(&'static str, &'static str, &'static str)>,
    ) {
        let cols = R::COLUMNS
            .iter()
            .map(|c| (c.name, c.unit, c.field))
            .collect();
        (R::NAME, cols)
    }
    let d = pyo3::types::PyDict::new(py);
    for (name, cols) in [
        schema::<PoseMeasures>(),
        schema::<hd2_core::workspace::ToleranceAt>(),
        schema::<hd2_core::design::DesignScore>(),
        schema::<hd2_core::track::StepRecord>(),
    ] {
        d.set_item(name, cols)?;
    }
    Ok(d)
}

/// The native module `hd2._hd2`; the public Python API is the `hd2` package around it.
#[pymodule]
fn _hd2(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The column names of every workspace table (the `PoseMeasures` record's schema).
    m.add("WORKSPACE_COLUMNS", PoseMeasures::names())?;
    // Every record's column schema: record name → [(column, unit, field)], the one source of
    // the tables' columns, the column arrays and the `/metrics` fields.
    m.add("SCHEMAS", record_schemas(m.py())?)?;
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
