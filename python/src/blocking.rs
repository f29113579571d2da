//! Running detune's long calls with the GIL released while the interpreter stays responsive.
//!
//! The work runs on a scoped thread of its own. The calling thread gives up the GIL and waits
//! for it in short slices; between slices it takes the GIL back to let Python see signals
//! (Ctrl-C reaches Python only through the main thread, and only while it runs Python code)
//! and to call the caller's callback with what the work reports (a generation, a re-tune, a
//! finished voyage). An interrupt asks detune's evaluators to
//! give up at once (`numerics::cancel::abandon`), the batch in flight ends with
//! `Error::Cancelled` within a block of steps, and `KeyboardInterrupt` is raised.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::Duration;

use detune::numerics::cancel;
use detune::numerics::error::Result;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;

use crate::errors::to_py;

/// How long the waiting thread sleeps without the GIL between looks at signals.
const POLL: Duration = Duration::from_millis(20);

/// What the work thread tells the waiting thread as it goes, and hears back.
pub(crate) struct Reporter<M> {
    news: Sender<M>,
    stop: Receiver<bool>,
}

impl<M> Reporter<M> {
    /// Hands `news` to the caller and waits for its answer: `true` asks the run to stop. One
    /// caller at a time: work on several threads shares the reporter behind a lock, so that
    /// each hears its own answer.
    pub(crate) fn report(&self, news: M) -> bool {
        if self.news.send(news).is_err() {
            return true;
        }
        self.stop.recv().unwrap_or(true)
    }
}

/// Runs `work` without the GIL; `on_news` is called, with the GIL, for everything `work`
/// reports, and its `true` (or its exception) stops the run.
pub(crate) fn run_with_progress<T, M, W, P>(py: Python<'_>, work: W, on_news: P) -> PyResult<T>
where
    T: Send,
    M: Send,
    W: FnOnce(Reporter<M>) -> Result<T> + Send,
    P: FnMut(Python<'_>, &M) -> PyResult<bool>,
{
    run_keeping_partial(py, work, on_news).map_err(|(e, _)| e)
}

/// [`run_with_progress`], where an interrupt's `KeyboardInterrupt` comes with what the work
/// returned after giving up, when it returned a result (a run of voyages keeps those that had
/// finished).
pub(crate) fn run_keeping_partial<T, M, W, P>(
    py: Python<'_>,
    work: W,
    mut on_news: P,
) -> std::result::Result<T, (PyErr, Option<T>)>
where
    T: Send,
    M: Send,
    W: FnOnce(Reporter<M>) -> Result<T> + Send,
    P: FnMut(Python<'_>, &M) -> PyResult<bool>,
{
    let (news_tx, news_rx) = mpsc::channel();
    let (stop_tx, stop_rx) = mpsc::channel();
    let reporter = Reporter {
        news: news_tx,
        stop: stop_rx,
    };
    std::thread::scope(|scope| {
        let worker = scope.spawn(move || work(reporter));
        let mut interrupt: Option<PyErr> = None;
        let mut callback_error: Option<PyErr> = None;
        let mut news_rx = news_rx;
        loop {
            let (received, rx) = py.detach(move || (news_rx.recv_timeout(POLL), news_rx));
            news_rx = rx;
            match received {
                Ok(news) => {
                    let stop = if interrupt.is_some() || callback_error.is_some() {
                        true
                    } else {
                        on_news(py, &news).unwrap_or_else(|e| {
                            // Ctrl-C while the callback ran is Ctrl-C all the same.
                            if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                                cancel::abandon();
                                interrupt = Some(e);
                            } else {
                                callback_error = Some(e);
                            }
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
            return Err((e, outcome.ok()));
        }
        if let Some(e) = callback_error {
            return Err((e, None));
        }
        outcome.map_err(|e| (to_py(e), None))
    })
}

/// A `callback` keyword, refused unless it is `None` or callable.
pub(crate) fn callback_argument<'py>(
    callback: Option<Bound<'py, PyAny>>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    match callback {
        Some(cb) if !cb.is_callable() => {
            Err(crate::errors::value_error("callback", "is not callable"))
        }
        other => Ok(other),
    }
}

/// Calls `callback` (where given) with `news` as the JSON object it is in detune's reports;
/// `true` when it answers truthy, asking the run to stop.
pub(crate) fn tell(
    py: Python<'_>,
    callback: Option<&Bound<'_, PyAny>>,
    news: &impl serde::Serialize,
) -> PyResult<bool> {
    let Some(callback) = callback else {
        return Ok(false);
    };
    let text = serde_json::to_string(news)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let object = py.import("json")?.call_method1("loads", (text,))?;
    callback.call1((object,))?.is_truthy()
}

/// Runs `work` without the GIL, raising `KeyboardInterrupt` on Ctrl-C.
pub(crate) fn run_released<T, W>(py: Python<'_>, work: W) -> PyResult<T>
where
    T: Send,
    W: FnOnce() -> Result<T> + Send,
{
    run_with_progress(py, |_reporter: Reporter<()>| work(), |_, _| Ok(false))
}
