//! `adapt --resume DIR`: an `adapt --voyages` run stopped part-way continues from its folder
//! alone and ends with the report of a run never stopped, or extends to more voyages; every
//! flag that would change the run is refused, and so is a folder that is not such a run.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::common::{assert_exit, assert_refused_naming, detune, temp_dir};

/// Voyages of 600 s, a re-tune every 100 s of NP 8 x 3 generations over 100 s, fixed tunes of
/// 4 generations, each voyage on one thread: a few seconds each, so a signal can fall between
/// two of them.
const VOYAGES: [&str; 18] = [
    "adapt",
    "--scenario",
    "paper-circle",
    "--duration",
    "600",
    "--retune-every",
    "100",
    "--horizon",
    "100",
    "--pop",
    "8",
    "--generations",
    "3",
    "--offline-generations",
    "4",
    "--threads",
    "1",
    "--no-plots",
];

fn voyages(count: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = VOYAGES.to_vec();
    args.extend(["--voyages", count, "--out", out.to_str().unwrap()]);
    args.extend(extra);
    detune(&args)
}

fn resume(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["adapt", "--resume", dir.to_str().unwrap()];
    args.extend(extra);
    detune(&args)
}

fn text(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

/// Every file of `dir` (the lock aside, which each run makes afresh) with its bytes.
fn contents(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().is_some_and(|n| n != ".detune-lock"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

fn read(dir: &Path) -> Value {
    serde_json::from_str(&text(dir, "voyages.json")).unwrap()
}

/// The report less what differs between two runs of the same voyages: the wall times and the
/// thread count.
fn untimed(dir: &Path) -> Value {
    let mut v = read(dir);
    v["settings"]["threads"] = Value::Null;
    for o in v["outcomes"].as_array_mut().unwrap() {
        let o = o.as_object_mut().unwrap();
        for timing in ["mean_retune_s", "max_retune_s", "sail_s"] {
            o.remove(timing);
        }
    }
    v
}

/// A copy of the finished run `from` as a run stopped with only the voyages `kept` finished
/// would have left it.
fn stopped_copy(from: &Path, to: &Path, kept: &[u64]) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
    }
    let mut v = read(from);
    v["outcomes"]
        .as_array_mut()
        .unwrap()
        .retain(|o| kept.contains(&o["index"].as_u64().unwrap()));
    v["interrupted"] = Value::Bool(true);
    std::fs::write(to.join("voyages.json"), v.to_string()).unwrap();
}

/// A temporary folder holding `whole`, a finished run of two voyages, and `part`, its copy
/// as a run stopped with only voyage `kept` finished would have left it.
fn two_voyages_stopped(tag: &str, kept: u64) -> (PathBuf, PathBuf, PathBuf) {
    let dir = temp_dir(tag);
    let (whole, part) = (dir.join("whole"), dir.join("part"));
    assert_exit(&voyages("2", &whole, &[]), 0);
    stopped_copy(&whole, &part, &[kept]);
    (dir, whole, part)
}

fn indices(dir: &Path) -> Vec<u64> {
    read(dir)["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["index"].as_u64().unwrap())
        .collect()
}

/// Ctrl-C after the first voyage of three leaves a folder that says how to continue; `adapt
/// --resume DIR` with nothing else sails the other two (on all cores) and the report equals
/// that of the run never stopped; a resume of the finished folder prints its report and
/// changes no file.
#[test]
fn a_stopped_run_of_voyages_resumes_to_the_report_of_one_never_stopped() {
    use std::io::{BufRead, BufReader};
    let dir = temp_dir("voyages-resume");
    let (whole, part) = (dir.join("whole"), dir.join("part"));
    assert_exit(&voyages("3", &whole, &[]), 0);

    let mut args = VOYAGES.to_vec();
    args.extend(["--voyages", "3", "--out", part.to_str().unwrap()]);
    let mut child = crate::common::spawn_detune(&args);
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    while !seen.iter().any(|l: &String| l.contains("voyage 0: J")) {
        match lines.next() {
            Some(Ok(line)) => seen.push(line),
            _ => panic!("adapt ended before its first voyage: {seen:?}"),
        }
    }
    crate::common::send_signal(&child, "INT");
    let stderr: Vec<String> = lines.map_while(Result::ok).collect();
    let stderr = stderr.join("\n");
    assert_eq!(child.wait().unwrap().code(), Some(130), "{stderr}");
    let hint = format!("continue with `detune adapt --resume {}`", part.display());
    assert!(stderr.contains(&hint), "{stderr}");
    assert_eq!(read(&part)["interrupted"], Value::Bool(true));
    let finished = indices(&part);
    assert!(finished.contains(&0) && finished.len() < 3, "{finished:?}");

    let out = resume(&part, &["--no-plots"]);
    assert_exit(&out, 0);
    let said = String::from_utf8_lossy(&out.stderr);
    let line = format!("resume: {} of 3 voyages", finished.len());
    assert!(said.contains(&line), "{said}");
    assert!(
        !said.contains("voyage 0: J"),
        "voyage 0 sailed again: {said}"
    );
    assert_eq!(untimed(&part), untimed(&whole));
    assert_eq!(text(&part, "voyages.csv"), text(&whole, "voyages.csv"));

    // A finished folder is reported again: it gains the figure it was sailed without (the
    // runs here take --no-plots), and no file it holds changes, then or later.
    let before = contents(&part);
    assert!(!part.join("voyages.png").exists());
    let again = resume(&part, &["--json"]);
    assert_exit(&again, 0);
    assert!(String::from_utf8_lossy(&again.stderr).contains("all 3 voyages"));
    let printed: Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(printed, read(&part));
    let mut after = contents(&part);
    for figure in ["voyages.png", "voyages.svg"] {
        assert!(
            after.remove(figure).is_some_and(|bytes| !bytes.is_empty()),
            "{figure}"
        );
    }
    assert_eq!(after, before);
    let drawn = contents(&part);
    assert_exit(&resume(&part, &[]), 0);
    assert_eq!(contents(&part), drawn);
    // A folder that cannot take the figure (another process holds it) is reported all the same.
    for figure in ["voyages.png", "voyages.svg"] {
        std::fs::remove_file(part.join(figure)).unwrap();
    }
    let lock = std::fs::File::options()
        .read(true)
        .write(true)
        .open(part.join(".detune-lock"))
        .unwrap();
    lock.try_lock().expect("the test takes the lock first");
    let held = resume(&part, &["--json"]);
    assert_exit(&held, 0);
    let said = String::from_utf8_lossy(&held.stderr);
    assert!(said.contains("note: voyages.png was not drawn"), "{said}");
    let printed: Value = serde_json::from_slice(&held.stdout).unwrap();
    assert_eq!(printed, read(&part));
    assert!(!part.join("voyages.png").exists());
    drop(lock);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume DIR --voyages M` extends a run to the voyages a run of M would sail (voyage i
/// does not depend on the count): two voyages extended to three give the report and the
/// config.toml of a straight run of three; a smaller count is refused, naming the run's.
#[test]
fn a_run_of_voyages_extends_to_a_larger_count() {
    let dir = temp_dir("voyages-extend");
    let (three, two) = (dir.join("three"), dir.join("two"));
    assert_exit(&voyages("3", &three, &[]), 0);
    assert_exit(&voyages("2", &two, &[]), 0);
    let out = resume(&two, &["--voyages", "3"]);
    assert_exit(&out, 0);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("2 of 3 voyages (extended from 2)"), "{said}");
    assert_eq!(untimed(&two), untimed(&three));
    assert_eq!(text(&two, "config.toml"), text(&three, "config.toml"));
    assert_refused_naming(
        &resume(&two, &["--voyages", "2"]),
        "fewer voyages",
        &["--voyages", "at least the run's 3"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run given `--fixed-from` keeps the gains it took in `fixed-gains.json`, and its resume
/// sails the voyages left with them rather than tuning its own: here the file is edited to
/// the baseline gains, which the resumed voyage then reports, while the voyage kept is as it
/// was.
#[test]
fn a_resumed_run_sails_with_the_gains_fixed_from_another() {
    let dir = temp_dir("voyages-resume-fixed");
    let (tuned, fixed, part) = (dir.join("tuned"), dir.join("fixed"), dir.join("part"));
    assert_exit(&voyages("2", &tuned, &[]), 0);
    let from = tuned.to_str().unwrap();
    assert_exit(
        &voyages("2", &fixed, &["--fixed-from", from, "--no-bumpless"]),
        0,
    );
    let gains: Value =
        serde_json::from_str(&std::fs::read_to_string(fixed.join("fixed-gains.json")).unwrap())
            .unwrap();
    assert_eq!(
        gains[1]["departure"],
        read(&tuned)["outcomes"][1]["departure_gains"]
    );

    stopped_copy(&fixed, &part, &[0]);
    let baseline = detune::scenario::ControllerSpec::default().baseline_gains;
    let edited = serde_json::json!([gains[0], { "departure": baseline, "oracle": baseline }]);
    std::fs::write(part.join("fixed-gains.json"), edited.to_string()).unwrap();
    assert_exit(&resume(&part, &[]), 0);
    let v = read(&part);
    assert_eq!(v["outcomes"][0], read(&fixed)["outcomes"][0]);
    let resumed = &v["outcomes"][1];
    assert_eq!(resumed["departure_gains"], serde_json::json!(baseline));
    assert_eq!(resumed["oracle_gains"], serde_json::json!(baseline));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A folder from before run folders held their `config.toml` resumes with `--scenario` naming
/// the scenario it sailed (here the run's own file, moved out of it), writes that
/// `config.toml`, and ends as the run never stopped; without `--scenario` it is refused, naming
/// the flag, and so is `--scenario` beside a folder's own `config.toml`.
#[test]
fn an_older_folder_resumes_with_its_scenario_named() {
    let (dir, whole, part) = two_voyages_stopped("voyages-resume-older", 0);
    let named = dir.join("sailed.toml");
    std::fs::rename(part.join("config.toml"), &named).unwrap();
    let named_text = named.to_str().unwrap();
    assert_refused_naming(
        &resume(&part, &[]),
        "no config",
        &["--resume", "--scenario"],
    );
    assert_exit(&resume(&part, &["--scenario", named_text]), 0);
    assert_eq!(untimed(&part), untimed(&whole));
    assert_eq!(text(&part, "config.toml"), text(&whole, "config.toml"));
    assert_refused_naming(
        &resume(&part, &["--scenario", named_text]),
        "config and --scenario",
        &["--scenario", "drop --scenario"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A report written before runs of voyages recorded their backend (before 2026-12-21: no
/// `backend`, no `sail_s`) resumes once `--backend` names what it sailed on, which the report
/// cannot check; without it the resume is refused, naming `--backend`.
#[test]
fn a_report_from_before_backends_were_recorded_resumes_on_the_backend_named() {
    let (dir, whole, part) = two_voyages_stopped("voyages-resume-unrecorded", 0);
    let mut v = read(&part);
    v.as_object_mut().unwrap().remove("backend");
    for o in v["outcomes"].as_array_mut().unwrap() {
        o.as_object_mut().unwrap().remove("sail_s");
    }
    std::fs::write(part.join("voyages.json"), v.to_string()).unwrap();
    assert_refused_naming(
        &resume(&part, &[]),
        "unrecorded backend",
        &["--backend", "not recorded"],
    );
    let out = resume(&part, &["--backend", "cpu"]);
    assert_exit(&out, 0);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("does not record"), "{stderr}");
    let (mut got, mut want) = (untimed(&part), untimed(&whole));
    let backend = got["backend"].as_str().unwrap_or_default().to_string();
    assert!(
        backend.contains("not recorded") && backend.ends_with(want["backend"].as_str().unwrap()),
        "{backend}"
    );
    got["backend"] = Value::Null;
    want["backend"] = Value::Null;
    assert_eq!(got, want);
    let _ = std::fs::remove_dir_all(&dir);
}

/// With `--resume`, a flag that defines the run, a backend of another precision, a folder
/// that is not an `adapt --voyages` run, one whose files disagree or whose report is damaged
/// are each refused with exit 2, naming the flag or the file, and change nothing.
#[test]
fn adapt_resume_refuses_what_would_change_the_run() {
    let (dir, whole, part) = two_voyages_stopped("voyages-resume-refused", 1);
    let before = std::fs::read(part.join("voyages.json")).unwrap();
    for (flags, needles) in [
        (vec!["--horizon", "80"], vec!["--resume", "--horizon"]),
        (
            vec!["--voyage-seed", "3"],
            vec!["--resume", "--voyage-seed"],
        ),
        (vec!["--duration", "300"], vec!["--resume", "--duration"]),
        (vec!["--out", "x"], vec!["--resume", "--out"]),
        (vec!["--backend", "cpu-f32"], vec!["--backend", "cpu-f64"]),
        (vec!["--threads", "0"], vec!["--threads", "1 to 1024"]),
    ] {
        assert_refused_naming(&resume(&part, &flags), &flags.join(" "), &needles);
    }
    assert_eq!(std::fs::read(part.join("voyages.json")).unwrap(), before);

    let one = dir.join("one");
    let baseline = crate::adapt::baseline_gains_flag();
    let mut single = VOYAGES.to_vec();
    single.extend(["--offline-gains", &baseline, "--departure-gains", &baseline]);
    single.extend(["--out", one.to_str().unwrap()]);
    assert_exit(&detune(&single), 0);
    assert_refused_naming(
        &resume(&one, &[]),
        "one voyage",
        &["--resume", "rerun-adapt.py"],
    );
    // The other way round: a tune's resume given a folder of voyages names the command that
    // continues it.
    assert_refused_naming(
        &detune(&["tune", "--resume", part.to_str().unwrap()]),
        "tune --resume of voyages",
        &["--resume", "detune adapt --resume DIR"],
    );
    let missing = dir.join("missing");
    assert_refused_naming(
        &resume(&missing, &[]),
        "missing",
        &["--resume", "an existing"],
    );

    let edit = |name: &str, from: &str, to: &str| {
        let bad = dir.join(name);
        stopped_copy(&whole, &bad, &[1]);
        let file = bad.join(if from.contains("seed") {
            "config.toml"
        } else {
            "voyages.json"
        });
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(
            text.contains(from),
            "{name}: no {from} in {}",
            file.display()
        );
        std::fs::write(&file, text.replacen(from, to, 1)).unwrap();
        bad
    };
    let other_seed = edit("other-seed", "seed = 0", "seed = 7");
    assert_refused_naming(
        &resume(&other_seed, &[]),
        "config",
        &["--resume", "[voyages]"],
    );
    let foreign = edit("foreign", "\"index\":1", "\"index\":5");
    assert_refused_naming(&resume(&foreign, &[]), "index", &["--resume", "voyage 5"]);
    let damaged = edit("damaged", "\"outcomes\"", "\"outcome\"");
    assert_refused_naming(
        &resume(&damaged, &[]),
        "damaged",
        &["--resume", "voyages.json"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
