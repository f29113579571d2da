//! detune's errors as Python exceptions, worded with the Python argument names.
//!
//! The checks themselves are the command line's (`detune::app::config`, the scenario and DE
//! validation): their messages name flags (`--duration`), which a Python caller never typed, so
//! the flags among them are renamed to the keyword arguments that carry the same value.

use detune::numerics::error::Error;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// The flags whose values the Python API takes, and the argument that carries each.
const FLAG_ARGUMENTS: &[(&str, &str)] = &[
    ("--scenario", "name_or_path"),
    ("--ship", "ship"),
    ("--duration", "duration"),
    ("--dt", "dt"),
    ("--rudder-weight", "rudder_weight"),
    ("--gains", "gains"),
    ("--backend", "backend"),
    ("--threads", "threads"),
    ("--pop", "pop"),
    ("--generations", "generations"),
    ("--f", "f"),
    ("--cr", "cr"),
    ("--strategy", "strategy"),
    ("--seed", "seed"),
    ("--init", "init"),
    ("--no-baseline", "baseline=False"),
    ("--stagnation", "stagnation"),
    ("--stagnation-tol", "stagnation_tol"),
    ("--target-j", "target_j"),
    ("--ensemble", "ensemble"),
    ("--ensemble-seed", "ensemble_seed"),
    ("--ensemble-statistic", "ensemble_statistic"),
    ("--out-of-sample", "out_of_sample"),
    ("--retune-every", "retune_every"),
    ("--horizon", "horizon"),
    ("--model-mismatch", "model_mismatch"),
    ("--no-bumpless", "bumpless=False"),
    ("--no-anchor-departure", "anchor_departure=False"),
    ("--departure-gains", "departure_gains"),
    ("--offline-gains", "offline_gains"),
    ("--offline-generations", "offline_generations"),
    ("--voyages", "count"),
    ("--voyage-seed", "voyage_seed"),
    ("--fixed-from", "fixed_from"),
];

/// `message` with every flag of [`FLAG_ARGUMENTS`] replaced by its argument; other text (a
/// shell command such as `cargo build --release`) is left alone.
pub(crate) fn with_argument_names(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("--") {
        out.push_str(&rest[..at]);
        let tail = &rest[at..];
        let end = tail[2..]
            .find(|c: char| !(c.is_ascii_lowercase() || c == '-'))
            .map_or(tail.len(), |i| i + 2);
        let flag = &tail[..end];
        match FLAG_ARGUMENTS.iter().find(|(f, _)| *f == flag) {
            Some((_, argument)) => out.push_str(argument),
            None => out.push_str(flag),
        }
        rest = &tail[end..];
    }
    out.push_str(rest);
    out
}

/// The Python exception for a detune error: bad input is `ValueError`, a file that cannot be
/// read or written `OSError`, an interrupt `KeyboardInterrupt`, anything else `RuntimeError`.
pub(crate) fn to_py(e: Error) -> PyErr {
    let message = with_argument_names(&e.to_string());
    match e {
        Error::Cancelled | Error::Interrupted { .. } => PyKeyboardInterrupt::new_err(message),
        Error::Io { .. } => PyOSError::new_err(message),
        e if e.is_usage() => PyValueError::new_err(message),
        _ => PyRuntimeError::new_err(message),
    }
}

/// A `ValueError` naming `argument`.
pub(crate) fn value_error(argument: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{argument}: {message}"))
}
