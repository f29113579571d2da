//! The one way detune writes a file: atomically, so that a crash or a full disk at any moment
//! leaves either the old file or the new one, and never a temporary behind.

use std::fs::{self, File};
use std::io::Write;
use std::path::Path;

use super::error::{Error, Result};

/// Writes `bytes` to `path`: a temporary file in the same folder (same file system, so the
/// rename is atomic; its name carries the process id, so two processes never share one),
/// flushed to disk, renamed over `path`, then the folder flushed. On any error the temporary
/// file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .ok_or_else(|| Error::Invalid(format!("`{}` does not name a file", path.display())))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let written = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written.and_then(|()| fs::rename(&tmp, path)) {
        // The temporary file is garbage either way; its removal error would hide the cause.
        let _ = fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    // The rename is durable only once the folder entry is; not every platform can open a
    // folder for syncing, and the data itself is already safe, so this is best effort.
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The largest input file (scenario, ship, run configuration) detune reads [bytes]: such files
/// are a few kB, so anything this large is a mistake (a device, a data file) and would
/// otherwise be read into memory whole, or forever.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Reads a text input file of at most [`MAX_INPUT_BYTES`].
pub fn read_input(path: &Path) -> Result<String> {
    use std::io::Read;
    let file = File::open(path).map_err(|e| Error::input_file(path, e))?;
    let mut text = String::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| Error::input_file(path, e))?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::Invalid(format!(
            "{}: larger than {} MiB; a scenario or ship file is a few kB",
            path.display(),
            MAX_INPUT_BYTES >> 20
        )));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that fails at the rename (the target is a folder) reports the target and leaves
    /// no temporary file behind; a write that succeeds replaces the old content.
    #[test]
    fn a_failed_write_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("detune-fs-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(dir.join("summary.json")).unwrap();
        let err = write_atomic(&dir.join("summary.json"), b"{}").unwrap_err();
        assert!(err.to_string().contains("summary.json"), "{err}");
        let names: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            ["summary.json"],
            "only the folder that blocked the write"
        );
        write_atomic(&dir.join("a.txt"), b"old").unwrap();
        write_atomic(&dir.join("a.txt"), b"new").unwrap();
        assert_eq!(fs::read(dir.join("a.txt")).unwrap(), b"new");
        fs::remove_dir_all(&dir).unwrap();
    }
}
