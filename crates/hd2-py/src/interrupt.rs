//! Ctrl-C during long native calls: the loops release the GIL and check Python's signals
//! every so often (taking the GIL for a moment), so `KeyboardInterrupt` is raised promptly
//! instead of after the call returns.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hd2_core::track::{Simulation, StepRecord, TrackObserver};
use pyo3::prelude::*;

/// A tracking observer that runs Python's signal handlers every 256 records and stops the run
/// when one raises (the exception is kept in `error`).
#[derive(Default)]
pub(crate) struct SignalWatcher {
    pub(crate) error: Option<PyErr>,
}

impl TrackObserver for SignalWatcher {
    fn on_record(&mut self, _sim: &Simulation<'_>, record: &StepRecord) -> ControlFlow<()> {
        if !record.index.is_multiple_of(256) {
            return ControlFlow::Continue(());
        }
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }
}

/// Runs `work(stop)` on a helper thread while this (the calling) thread, with the GIL
/// released, checks Python's signals every 20 ms; a raised signal sets `stop` (the work is
/// expected to return soon after) and is returned as the error.
pub(crate) fn run_interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let mut raised = None;
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let handle = s.spawn(|| work(&stop));
            while !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    raised = Some(e);
                    stop.store(true, Ordering::Relaxed);
                }
            }
            handle.join()
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    out.map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("the native worker panicked"))
}

/// Runs `work` (a reader with no stop flag: parsing a URDF or a device file) on a thread of its
/// own while the calling thread, with the GIL released, checks Python's signals every 20 ms. A
/// raised signal (Ctrl-C) is returned at once; the work runs on to its end in the background
/// and its result is dropped — bounded, since every reader has its input limits (a 16 MiB URDF
/// parses in seconds).
pub(crate) fn run_abandonable<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> PyResult<T> + Send + 'static,
) -> PyResult<T> {
    use std::sync::mpsc::RecvTimeoutError;
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("hd2-reader".into())
        .spawn(move || {
            let _ = tx.send(work());
        })
        .map_err(|e| {
            pyo3::exceptions::PyRuntimeError::new_err(format!("cannot start a reader thread: {e}"))
        })?;
    let mut rx = rx;
    loop {
        // The receiver travels into the GIL-free closure and back (it is not `Sync`).
        let (got, back) = py.detach(move || (rx.recv_timeout(Duration::from_millis(20)), rx));
        rx = back;
        match got {
            Ok(out) => return out,
            Err(RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(RecvTimeoutError::Disconnected) => {
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "the native reader panicked",
                ));
            }
        }
    }
}
