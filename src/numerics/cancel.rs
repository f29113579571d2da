//! A process-wide request to stop long work, and the rule for when work in flight gives up.
//!
//! The command layer's signal handlers set [`flag`]. An optimiser stops at its next generation
//! boundary when it sees the request; a batch still running [`GRACE`] after the request was
//! first noticed is abandoned instead ([`abandon_now`], polled by the evaluators between blocks
//! of steps), so a robust generation of minutes does not hold an interrupt for minutes. The
//! batch then fails with [`Error::Cancelled`] and its results are discarded whole: what was
//! saved before it (the last checkpoint) is what a resume continues.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock, OnceLock};
use std::time::{Duration, Instant};

use super::error::{Error, Result};

/// How long a batch in flight may run on after a stop was requested.
pub const GRACE: Duration = Duration::from_secs(2);

static REQUESTED: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));
static NOTICED: OnceLock<Instant> = OnceLock::new();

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
    NOTICED.get_or_init(Instant::now).elapsed() >= GRACE
}

/// `Err(Error::Cancelled)` when work in flight should give up.
pub fn check() -> Result<()> {
    if abandon_now() {
        Err(Error::Cancelled)
    } else {
        Ok(())
    }
}
