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
