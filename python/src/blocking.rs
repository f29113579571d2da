//! Running detune's long calls with the GIL released while the interpreter stays responsive.
//!
//! The work runs on a scoped thread of its own. The calling thread gives up the GIL and waits
//! for it in short slices; between slices it takes the GIL back to let Python see signals
//! (Ctrl-C reaches Python only through the main thread, and only while it runs Python code)
//! and to call the caller's per-generation callback. An interrupt asks detune's evaluators to
//! give up at once (`numerics::cancel::abandon`), the batch in flight ends with
//! `Error::Cancelled` within a block of steps, and `KeyboardInterrupt` is raised.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::Duration;

use detune::de::GenerationStats;
use detune::numerics::cancel;
use detune::numerics::error::Result;
use pyo3::prelude::*;

use crate::errors::to_py;

/// How long the waiting thread sleeps without the GIL between looks at signals.
const POLL: Duration = Duration::from_millis(20);

/// What the work thread tells the waiting thread after each generation, and hears back.
pub(crate) struct Reporter {
    stats: Sender<GenerationStats>,
    stop: Receiver<bool>,
}

impl Reporter {
    /// Hands `stats` to the caller and waits for its answer: `true` asks the run to stop.
    pub(crate) fn generation(&self, stats: &GenerationStats) -> bool {
        if self.stats.send(stats.clone()).is_err() {
            return true;
        }
        self.stop.recv().unwrap_or(true)
    }
}

/// Runs `work` without the GIL; `on_generation` is called, with the GIL, for every
/// generation `work` reports, and its `true` (or its exception) stops the run.
pub(crate) fn run_with_progress<T, W, P>(
    py: Python<'_>,
    work: W,
    mut on_generation: P,
) -> PyResult<T>
where
    T: Send,
    W: FnOnce(Reporter) -> Result<T> + Send,
    P: FnMut(Python<'_>, &GenerationStats) -> PyResult<bool>,
{
    let (stats_tx, stats_rx) = mpsc::channel();
    let (stop_tx, stop_rx) = mpsc::channel();
    let reporter = Reporter {
        stats: stats_tx,
        stop: stop_rx,
    };
    std::thread::scope(|scope| {
        let worker = scope.spawn(move || work(reporter));
        let mut interrupt: Option<PyErr> = None;
        let mut callback_error: Option<PyErr> = None;
        let mut stats_rx = stats_rx;
        loop {
            let (received, rx) = py.detach(move || (stats_rx.recv_timeout(POLL), stats_rx));
            stats_rx = rx;
            match received {
                Ok(stats) => {
                    let stop = if interrupt.is_some() || callback_error.is_some() {
                        true
                    } else {
                        on_generation(py, &stats).unwrap_or_else(|e| {
                            callback_error = Some(e);
                            true
                        })
                    };
                    // The worker may have ended already; then nobody listens.
                    let _ = stop_tx.send(stop);
                }
                Err(RecvTimeoutError::Timeout) => {
                    if interrupt.is_none() {
                        if let Err(e) = py.check_signals() {
                            cancel::abandon();
                            interrupt = Some(e);
                        }
                    }
                }
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        let outcome = py.detach(|| worker.join());
        if interrupt.is_some() {
            cancel::clear();
        }
        let outcome = match outcome {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        if let Some(e) = interrupt {
            return Err(e);
        }
        if let Some(e) = callback_error {
            return Err(e);
        }
        outcome.map_err(to_py)
    })
}

/// Runs `work` without the GIL, raising `KeyboardInterrupt` on Ctrl-C.
pub(crate) fn run_released<T, W>(py: Python<'_>, work: W) -> PyResult<T>
where
    T: Send,
    W: FnOnce() -> Result<T> + Send,
{
    run_with_progress(py, |_reporter| work(), |_, _| Ok(false))
}
