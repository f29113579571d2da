//! A process-wide request to stop long work, and the rule for when work in flight gives up.
//!
//! The command layer's signal handlers set [`flag`]. An optimiser stops at its next generation
//! boundary when it sees the request; a batch still running [`GRACE`] after the request was
//! first noticed is abandoned instead ([`abandon_now`], polled by the evaluators between blocks
//! of steps), so a robust generation of minutes does not hold an interrupt for minutes. The
//! batch then fails with [`Error::Cancelled`] and its results are discarded whole: what was
//! saved before it (the last checkpoint) is what a resume continues.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock, Mutex};
use std::time::{Duration, Instant};

use super::error::{Error, Result};

/// How long a batch in flight may run on after a stop was requested.
pub const GRACE: Duration = Duration::from_secs(2);

static REQUESTED: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static NOTICED: Mutex<Option<Instant>> = Mutex::new(None);

/// The flag a signal handler sets (shared, so `signal-hook` can hold it).
pub fn flag() -> Arc<AtomicBool> {
    Arc::clone(&REQUESTED)
}

/// Asks long work to stop (what a signal handler does, for callers that are not one).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// True once a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// True when work in flight should give up: a stop was requested and [`GRACE`] has passed
/// since this process first noticed it.
pub fn abandon_now() -> bool {
    if !requested() {
        return false;
    }
    let mut noticed = NOTICED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    noticed.get_or_insert_with(Instant::now).elapsed() >= GRACE
}

/// Asks long work to stop and work in flight to give up at once, without [`GRACE`]: for a
/// caller that waits on the work itself (an interactive session's Ctrl-C), not a process that
/// is about to exit and wants its generation finished.
pub fn abandon() {
    let mut noticed = NOTICED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    *noticed = Some(
        Instant::now()
            .checked_sub(GRACE)
            .unwrap_or_else(Instant::now),
    );
    request();
}

/// Withdraws the request, so later work runs: for a process that lives on after an interrupt
/// (a Python session); the command line never calls it.
pub fn clear() {
    let mut noticed = NOTICED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    REQUESTED.store(false, Ordering::SeqCst);
    *noticed = None;
}

/// `Err(Error::Cancelled)` when work in flight should give up.
pub fn check() -> Result<()> {
    if abandon_now() {
        Err(Error::Cancelled)
    } else {
        Ok(())
    }
}
