//! The error vocabulary every layer reports with.
//!
//! It sits at the bottom so that no layer has to reach a higher one to say what went wrong;
//! a backend's own error type (the GPU's) enters it boxed as [`Error::Backend`]. Configuration
//! errors name the input (a flag or a file field) and the allowed range, so a
//! user can fix them without reading code; `main` maps them to exit code 2 and everything else
//! to exit code 1.

use std::fmt::Display;
use std::path::{Path, PathBuf};

/// Result with the library error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in detune.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value outside its allowed range (a flag or a config field).
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    Field {
        /// The flag (`--pop`) or dotted file field (`wind.speed_ms`).
        field: String,
        /// The offending value as the user wrote it.
        value: String,
        /// The allowed range or set.
        allowed: String,
    },
    /// A name that is not one of the known choices (preset, strategy, backend).
    #[error("unknown {kind} `{name}`: expected one of {expected}")]
    Unknown {
        /// What was being named.
        kind: String,
        /// The name given.
        name: String,
        /// The valid names.
        expected: String,
    },
    /// A malformed configuration file.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// An input file (scenario, ship, settings) that cannot be read.
    #[error("cannot read {path}: {source}")]
    InputFile {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An inconsistent combination of inputs.
    #[error("{0}")]
    Invalid(String),
    /// A file-system failure.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A failure while running (not caused by the inputs).
    #[error("{0}")]
    Runtime(String),
    /// The run was stopped by a signal at a safe point (its last checkpoint kept); the message
    /// says how to continue.
    #[error("{message}")]
    Interrupted {
        /// The process exit code for the signal: 128 + its number (130 SIGINT, 143 SIGTERM,
        /// 129 SIGHUP).
        code: u8,
        /// What was interrupted and how to continue.
        message: String,
    },
    /// Work in flight given up because a stop was requested (`numerics::cancel`); the command
    /// layer turns it into [`Error::Interrupted`] with the signal's exit code.
    #[error("abandoned on request (an interrupt)")]
    Cancelled,
    /// A failure inside an evaluation backend (for the GPU: no adapter, validation, device
    /// lost, read-back). Boxed, so this type names no backend and a build without one has
    /// nothing to leave out.
    #[error(transparent)]
    Backend(Box<dyn std::error::Error + Send + Sync>),
}

/// A number as a message shows it: Rust writes every digit of an `f64` (`1e308` is 309
/// characters, `1e-300` 302), so long numbers are given in exponent form; anything else is
/// left as it is.
pub fn short_form(text: String) -> String {
    const LONGEST_PLAIN: usize = 16;
    match text.parse::<f64>() {
        Ok(v) if text.len() > LONGEST_PLAIN && v.is_finite() => format!("{v:e}"),
        _ => text,
    }
}

impl Error {
    /// The error with advice on what to do added to a message the caller cannot word itself
    /// (how to give a value depends on the command); other errors are returned unchanged.
    pub fn advise(self, advice: &str) -> Self {
        match self {
            Error::Invalid(message) => Error::Invalid(format!("{message}: {advice}")),
            other => other,
        }
    }

    /// A value outside its allowed range.
    pub fn field(
        field: impl Into<String>,
        value: impl Display,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Field {
            field: field.into(),
            value: short_form(value.to_string()),
            allowed: allowed.into(),
        }
    }

    /// A name outside the known set.
    pub fn unknown(kind: &str, name: &str, expected: &[&str]) -> Self {
        Error::Unknown {
            kind: kind.to_string(),
            name: name.to_string(),
            expected: expected.join(", "),
        }
    }

    /// A file-system failure on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// An input file that cannot be read.
    pub fn input_file(path: &Path, source: std::io::Error) -> Self {
        Error::InputFile {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The backend error of type `E` inside an [`Error::Backend`], if that is what this is.
    pub fn backend<E: std::error::Error + 'static>(&self) -> Option<&E> {
        match self {
            Error::Backend(e) => e.downcast_ref::<E>(),
            _ => None,
        }
    }

    /// The process exit code: 2 for usage errors, 128 + the signal for an interrupted run, 1
    /// otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Interrupted { code, .. } => *code,
            e if e.is_usage() => 2,
            _ => 1,
        }
    }

    /// True for errors the user's input caused (exit code 2).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            Error::Field { .. }
                | Error::Unknown { .. }
                | Error::Parse { .. }
                | Error::InputFile { .. }
                | Error::Invalid(_)
        )
    }
}
