//! Graceful interrupts. SIGINT, SIGTERM and SIGHUP during a tune are noted, and the run stops at
//! the next generation boundary with its checkpoint intact (the progress observer asks DE to
//! stop); a CPU batch still running a few seconds after the signal is abandoned instead
//! (`numerics::cancel`), keeping the checkpoint before it; a second SIGINT exits at once, as a
//! user pressing Ctrl-C twice expects.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

use crate::de::StopReason;
use crate::numerics::error::{Error, Result};

/// The signals handled, with their names and exit codes (128 + the signal number).
const HANDLED: [(i32, &str); 3] = [(SIGINT, "SIGINT"), (SIGTERM, "SIGTERM"), (SIGHUP, "SIGHUP")];

struct Flags {
    /// The last signal received (0: none).
    last: Arc<AtomicUsize>,
    /// Set by the first SIGINT: a second one exits at once.
    interrupted: Arc<AtomicBool>,
}

static FLAGS: OnceLock<Flags> = OnceLock::new();

/// Installs the handlers (once per process; later calls do nothing).
pub fn install() -> Result<()> {
    if FLAGS.get().is_some() {
        return Ok(());
    }
    let flags = Flags {
        last: Arc::new(AtomicUsize::new(0)),
        interrupted: Arc::new(AtomicBool::new(false)),
    };
    let fail = |e: std::io::Error| Error::Runtime(format!("cannot install signal handlers: {e}"));
    // The shutdown check runs before the flag is set, so only a second SIGINT exits.
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, Arc::clone(&flags.interrupted))
        .map_err(fail)?;
    signal_hook::flag::register(SIGINT, Arc::clone(&flags.interrupted)).map_err(fail)?;
    for (sig, _) in HANDLED {
        let value = usize::try_from(sig).unwrap_or(0);
        signal_hook::flag::register_usize(sig, Arc::clone(&flags.last), value).map_err(fail)?;
        signal_hook::flag::register(sig, crate::numerics::cancel::flag()).map_err(fail)?;
    }
    let _ = FLAGS.set(flags);
    Ok(())
}

/// The signal received so far, as (name, exit code); `None` when none was.
pub fn received() -> Option<(&'static str, u8)> {
    let last = FLAGS.get()?.last.load(Ordering::SeqCst);
    HANDLED
        .iter()
        .find(|(sig, _)| usize::try_from(*sig).ok() == Some(last))
        .map(|(sig, name)| (*name, u8::try_from(128 + sig).unwrap_or(1)))
}

/// The error of a run whose batch in flight a signal abandoned ([`Error::Cancelled`]): the
/// signal's exit code, the generation of the checkpoint kept in `dir` (none when the first
/// generation was abandoned) and how to continue. Other errors pass unchanged.
pub fn abandoned(e: Error, command: &str, dir: &std::path::Path) -> Error {
    if !matches!(e, Error::Cancelled) {
        return e;
    }
    let (name, code) = received().unwrap_or(("a stop request", 130));
    let checkpoint = std::fs::read_to_string(dir.join(crate::experiment::tune::CHECKPOINT))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|v| v["generation"].as_u64());
    let message = match checkpoint {
        Some(generation) => format!(
            "interrupted ({name}) at generation {generation}: the generation in flight was \
             abandoned and the checkpoint of generation {generation} is kept: continue with \
             `detune {command} --resume {}`",
            dir.display()
        ),
        None => format!(
            "interrupted ({name}) during the first generation, before any checkpoint: nothing \
             to resume in {}; start the run again",
            dir.display()
        ),
    };
    Error::Interrupted { code, message }
}

/// After a DE run: when a signal stopped it (`stop` is a requested stop), the error that ends
/// the command with the signal's exit code and says how to continue (`detune COMMAND --resume
/// DIR`). A signal that came after the last generation stops nothing and is not reported.
pub fn check_interrupted(
    stop: StopReason,
    generation: usize,
    command: &str,
    dir: &std::path::Path,
) -> Result<()> {
    match received().filter(|_| stop == StopReason::Requested) {
        None => Ok(()),
        Some((name, code)) => Err(Error::Interrupted {
            code,
            message: format!(
                "interrupted ({name}) at generation {generation}; its checkpoint is kept: \
                 continue with `detune {command} --resume {}`",
                dir.display()
            ),
        }),
    }
}
