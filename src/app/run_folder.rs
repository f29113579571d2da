//! Run folders: what a command writes into, never clobbered and never shared.
//!
//! A run folder carries a marker file (`.detune-run`), so detune can tell its own folders from
//! anything else. An existing, non-empty `--out` is refused unless it has the marker and
//! `--force` is given; `--force` deletes only the files detune writes, never anything else. A
//! lock (`.detune-lock`, held through the operating system's file lock for the run's life and
//! holding the owner's process id) keeps a second process out of a folder in use.

use std::fs::{File, TryLockError};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::report::plot::{ERRORS, FITNESS, GAINS, ROBUST, RUDDER, TRAJECTORY, VOYAGES};

/// The marker of a detune run folder.
pub const MARKER: &str = ".detune-run";

/// The lock file of a run folder.
pub const LOCK: &str = ".detune-lock";

/// The data files detune writes into a run folder (the figures come on top, as PNG and SVG).
const DATA_FILES: &[&str] = &[
    crate::app::resume::CONFIG,
    crate::app::resume::SHIP_COPY,
    "checkpoint.json",
    "summary.json",
    "history.csv",
    "trajectory.csv",
    "baseline_trajectory.csv",
    "offline_trajectory.csv",
    "departure_trajectory.csv",
    "oracle_trajectory.csv",
    "gains.csv",
    "voyages.json",
    "voyages.csv",
    crate::app::voyages_folder::FIXED_GAINS,
    "robust.json",
    "cluster.json",
    "maneuver.json",
    "maneuver.csv",
];

/// A run folder held by this process: created or checked, marked, and locked until dropped.
#[derive(Debug)]
pub struct RunFolder {
    path: PathBuf,
    _lock: File,
}

impl RunFolder {
    /// The folder a new run writes into (`--out`, or a fresh default). A missing or empty
    /// folder is used as it is; a detune run folder is replaced (its own files deleted) only
    /// with `force`; anything else is refused. `resumable` commands name `--resume` as the
    /// way to continue a run in an occupied folder.
    pub fn create(path: &Path, force: bool, resumable: bool) -> Result<Self> {
        let shown = path.display();
        if path.exists() && !path.is_dir() {
            return Err(Error::field("--out", shown, "a folder (this is a file)"));
        }
        let occupied = path.is_dir()
            && std::fs::read_dir(path)
                .map_err(|e| Error::io(path, e))?
                .next()
                .is_some();
        if occupied && !force {
            let resume = if resumable {
                format!("continue the run in it with `--resume {shown}`, ")
            } else {
                String::new()
            };
            return Err(Error::Invalid(format!(
                "--out {shown} exists and is not empty: {resume}choose another folder, or \
                 replace detune's files in it with `--force`"
            )));
        }
        if occupied && !path.join(MARKER).is_file() {
            return Err(Error::Invalid(format!(
                "--out {shown} --force: {shown} is not a detune run folder (it has no {MARKER} \
                 marker), so --force will not delete anything in it; choose another folder"
            )));
        }
        // A folder that cannot be made (a parent that is a file, no permission, a read-only
        // or virtual file system) is a bad --out, whether typed or the default under runs/.
        std::fs::create_dir_all(path).map_err(|e| {
            Error::Invalid(format!(
                "--out {shown}: the run folder cannot be created ({e}); choose a folder that \
                 can be written with --out"
            ))
        })?;
        let folder = Self::lock(path, "--out")?;
        if occupied {
            folder.delete_own_files()?;
        }
        folder.mark()?;
        Ok(folder)
    }

    /// An existing run folder a resumed run continues in (`--resume`). A folder written before
    /// run folders carried a marker gets one.
    pub fn resume(path: &Path) -> Result<Self> {
        if !path.is_dir() {
            return Err(Error::field(
                "--resume",
                path.display(),
                "an existing run folder",
            ));
        }
        let folder = Self::lock(path, "--resume")?;
        folder.mark()?;
        Ok(folder)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Gives up a folder nothing was written into: its marker and lock go, and the folder too
    /// when that leaves it empty (whether it went is the answer), so a run stopped before its
    /// first result leaves no clutter behind.
    pub fn discard(self) -> Result<bool> {
        for name in [MARKER, LOCK] {
            let p = self.path.join(name);
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        let path = self.path.clone();
        drop(self);
        Ok(std::fs::remove_dir(&path).is_ok())
    }

    /// Gives up a run that failed, or was stopped, before it wrote anything: the folder is
    /// discarded as [`Self::discard`] does, and a stop request becomes [`Error::Interrupted`]
    /// saying that nothing was written `before` and whether the folder went.
    pub fn give_up(self, e: Error, before: &str) -> Error {
        let shown = self.path.display().to_string();
        let left = match self.discard() {
            Ok(true) => "removed",
            Ok(false) => "kept: it holds files detune did not write",
            Err(_) => "left as it is",
        };
        match e {
            Error::Cancelled => {
                let (name, code) =
                    crate::app::signals::received().unwrap_or(("a stop request", 130));
                Error::Interrupted {
                    code,
                    message: format!(
                        "interrupted ({name}) {before}: nothing to write, {shown} {left}"
                    ),
                }
            }
            other => other,
        }
    }

    fn lock(path: &Path, flag: &str) -> Result<Self> {
        let lock_path = path.join(LOCK);
        let mut file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| Error::io(&lock_path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
                let holder = match holder.trim() {
                    "" => "another detune process".to_string(),
                    pid => format!("detune process {pid}"),
                };
                return Err(Error::Invalid(format!(
                    "{flag} {}: the folder is in use by {holder}; wait for it to finish or \
                     choose another folder",
                    path.display()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(Error::io(&lock_path, e)),
        }
        file.set_len(0).map_err(|e| Error::io(&lock_path, e))?;
        writeln!(file, "{}", std::process::id()).map_err(|e| Error::io(&lock_path, e))?;
        Ok(RunFolder {
            path: path.to_path_buf(),
            _lock: file,
        })
    }

    fn mark(&self) -> Result<()> {
        let marker = self.path.join(MARKER);
        if marker.is_file() {
            return Ok(());
        }
        write_atomic(
            &marker,
            b"A detune run folder: `detune ... --force` may replace the files detune wrote here.\n",
        )
    }

    fn delete_own_files(&self) -> Result<()> {
        let figures = [FITNESS, TRAJECTORY, ERRORS, RUDDER, GAINS, VOYAGES, ROBUST]
            .into_iter()
            .flat_map(|f| [format!("{f}.png"), format!("{f}.svg")]);
        for name in DATA_FILES.iter().map(|s| s.to_string()).chain(figures) {
            let p = self.path.join(&name);
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(&p, e)),
            }
        }
        Ok(())
    }
}
