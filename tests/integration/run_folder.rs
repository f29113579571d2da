//! Run folders are never clobbered or mixed: an existing, non-empty `--out` is refused unless
//! it is a detune run folder and `--force` is given, `--force` deletes only detune's own files,
//! and a folder another process holds is refused naming the holder.

use std::fs::File;
use std::path::Path;

use crate::common::{detune, temp_dir};

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn simulate_into(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "simulate",
        "--duration",
        "20",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend(extra);
    detune(&args)
}

/// A folder holding someone else's data is refused with exit 2 naming `--out`, how to continue
/// (`--resume`) and how to replace (`--force`); with `--force` it is still refused, because it
/// carries no detune marker; its file is untouched either way.
#[test]
fn a_foreign_folder_is_never_written() {
    let dir = temp_dir("foreign-out");
    let precious = dir.join("thesis.tex");
    std::fs::write(&precious, "do not touch").unwrap();
    for force in [false, true] {
        let extra: &[&str] = if force { &["--force"] } else { &[] };
        for cmd in [
            &["simulate"][..],
            &["tune", "--generations", "1", "--pop", "4"][..],
        ] {
            let mut args = cmd.to_vec();
            args.extend([
                "--duration",
                "20",
                "--no-plots",
                "--out",
                dir.to_str().unwrap(),
            ]);
            args.extend(extra);
            let out = detune(&args);
            let e = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {e}");
            assert!(e.contains("--out"), "{args:?}: {e}");
            if !force {
                assert!(e.contains("--force"), "{e}");
                // Only a tune can be continued.
                assert_eq!(e.contains("--resume"), cmd[0] == "tune", "{e}");
            }
        }
    }
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "do not touch");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "nothing was added"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--out` naming a file, a folder that cannot be made (inside a file), or the root folder, is
/// exit 2 naming `--out`, even with `--force`.
#[test]
fn a_file_or_the_root_is_refused() {
    let dir = temp_dir("file-out");
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let inside_file = file.join("run");
    for target in [file.as_path(), inside_file.as_path(), Path::new("/")] {
        for extra in [&[][..], &["--force"][..]] {
            let out = simulate_into(target, extra);
            assert_eq!(
                out.status.code(),
                Some(2),
                "{target:?} {extra:?}: {}",
                stderr(&out)
            );
            assert!(stderr(&out).contains("--out"), "{}", stderr(&out));
        }
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A second run into detune's own folder needs `--force`, which replaces detune's files and
/// keeps anything else the user put there.
#[test]
fn force_replaces_only_detunes_files() {
    let dir = temp_dir("force-out");
    let run = dir.join("run");
    let first = simulate_into(&run, &[]);
    assert_eq!(first.status.code(), Some(0), "{}", stderr(&first));
    assert!(run.join("summary.json").exists());
    let note = run.join("my-notes.txt");
    std::fs::write(&note, "mine").unwrap();
    let again = simulate_into(&run, &[]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    let forced = simulate_into(&run, &["--gains", "0.002,8,0.005,0.002,0.4,20", "--force"]);
    assert_eq!(forced.status.code(), Some(0), "{}", stderr(&forced));
    assert_eq!(std::fs::read_to_string(&note).unwrap(), "mine");
    let summary = std::fs::read_to_string(run.join("summary.json")).unwrap();
    assert!(
        summary.contains("0.002"),
        "the forced run's summary replaced the first"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// While another process holds a run folder's lock, a run into it is exit 2 naming `--out` and
/// the holder; the folder is left as it was.
#[test]
fn a_locked_folder_is_refused_naming_the_holder() {
    let dir = temp_dir("locked-out");
    let run = dir.join("run");
    let first = simulate_into(&run, &[]);
    assert_eq!(first.status.code(), Some(0), "{}", stderr(&first));
    let before = std::fs::read(run.join("summary.json")).unwrap();
    let lock = File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(run.join(".detune-lock"))
        .unwrap();
    lock.try_lock().expect("the test takes the lock first");
    std::fs::write(run.join(".detune-lock"), "4242\n").unwrap();
    let out = simulate_into(&run, &["--force"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("--out") && e.contains("4242"), "{e}");
    assert_eq!(std::fs::read(run.join("summary.json")).unwrap(), before);
    drop(lock);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `maneuver --out` follows the same rules: a folder with someone else's file is refused
/// naming `--out` and left as it was; a second run into its own folder needs `--force`.
/// Negative values of its numeric flags reach the range check instead of the flag parser.
#[test]
fn maneuver_folders_are_never_clobbered() {
    let dir = temp_dir("maneuver-folder");
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let zigzag = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "maneuver",
            "zigzag",
            "--angle",
            "10",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        detune(&args)
    };
    let out = zigzag(&foreign, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--out"), "{}", stderr(&out));
    assert!(
        !foreign.join("maneuver.json").exists(),
        "nothing written into a foreign folder"
    );
    let own = dir.join("own");
    crate::common::assert_exit(&zigzag(&own, &[]), 0);
    let again = zigzag(&own, &[]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    crate::common::assert_exit(&zigzag(&own, &["--force"]), 0);
    let out = detune(&["maneuver", "turning", "--rudder", "35", "--duration", "-5"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--duration = -5"), "{}", stderr(&out));
    let _ = std::fs::remove_dir_all(&dir);
}
