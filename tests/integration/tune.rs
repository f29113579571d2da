//! `detune tune` end to end: outputs, config round trip, bad input, and a real kill -9 of a
//! child process followed by --resume, which must end exactly as an uninterrupted run.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use crate::common::{detune, temp_dir};
use crate::de::{bits, timeless};
use detune::model::cost::CostSummary;
use std::time::{Duration, Instant};

/// A small, fast tune: 150 s runs (t_D moved inside), NP 8.
const SMALL: &[&str] = &[
    "tune",
    "--backend",
    "cpu",
    "--duration",
    "150",
    "--pop",
    "8",
    "--seed",
    "11",
    "--no-plots",
];

fn small(extra: &[&str]) -> Vec<String> {
    SMALL.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn run(args: &[String]) -> Output {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    detune(&refs)
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn tune_writes_its_outputs_and_never_loses_to_the_baseline() {
    let dir = temp_dir("outputs");
    let out = run(&small(&[
        "--generations",
        "3",
        "--out",
        dir.to_str().unwrap(),
        "--threads",
        "2",
    ]));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "summary.json",
        "history.csv",
        "trajectory.csv",
        "baseline_trajectory.csv",
        "config.toml",
        "checkpoint.json",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let s = summary(&dir);
    for key in [
        "J",
        "gains",
        "terms",
        "feasible",
        "baseline",
        "de",
        "tuning_backend",
        "evaluations",
        "instance_steps_per_s",
        "wall_time_s",
        "seed",
    ] {
        if key == "seed" {
            assert!(s["de"].get("seed").is_some());
        } else {
            assert!(s.get(key).is_some(), "summary lacks {key}");
        }
    }
    assert!(s["J"].as_f64().unwrap() <= s["baseline"]["J"].as_f64().unwrap() + 1e-12);
    let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert_eq!(history.lines().count(), 1 + 4, "header + generations 0..=3");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn print_config_round_trips() {
    let dir = temp_dir("config");
    let out = run(&small(&[
        "--print-config",
        "--strategy",
        "jde",
        "--f",
        "0.5",
        "--cr",
        "0.9",
    ]));
    assert!(out.status.success());
    let file = dir.join("effective.toml");
    std::fs::write(&file, &out.stdout).unwrap();
    let again = detune(&[
        "tune",
        "--scenario",
        file.to_str().unwrap(),
        "--print-config",
    ]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&again.stdout)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("strategy = \"jde\""));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_tune_flags_are_usage_errors_and_write_nothing() {
    let dir = temp_dir("bad");
    let cases: &[(&[&str], &[&str])] = &[
        (&["--pop", "3"], &["--pop"]),
        (&["--generations", "0"], &["--generations"]),
        (&["--f", "0"], &["--f"]),
        (&["--cr", "1.5"], &["--cr"]),
        (&["--strategy", "best2exp"], &["best2exp", "rand1bin"]),
        (&["--init", "grid"], &["grid"]),
        (&["--threads", "0"], &["--threads"]),
        (&["--rudder-weight", "-1"], &["--rudder-weight"]),
        (&["--stagnation-tol", "-1"], &["--stagnation-tol = -1"]),
        (&["--stagnation", "0"], &["--stagnation = 0"]),
        (&["--target-j", "nan"], &["--target-j = NaN"]),
    ];
    for (i, (extra, needles)) in cases.iter().enumerate() {
        let out_dir = dir.join(format!("case{i}"));
        let mut args = small(extra);
        args.push("--out".into());
        args.push(out_dir.to_str().unwrap().into());
        let out = run(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {stderr}");
        for n in *needles {
            assert!(
                stderr.contains(n),
                "{extra:?}: stderr does not name {n:?}: {stderr}"
            );
        }
        assert!(!out_dir.exists(), "{extra:?} created the run folder");
    }
    let missing = run(&small(&[
        "--resume",
        dir.join("nothing-here").to_str().unwrap(),
    ]));
    assert_eq!(missing.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run killed with SIGKILL at an arbitrary moment and resumed ends with exactly the result of
/// an uninterrupted run with the same seed; resuming with other settings is refused.
#[test]
fn kill_9_and_resume_end_exactly_as_an_uninterrupted_run() {
    let dir = temp_dir("kill");
    let whole = dir.join("whole");
    let killed = dir.join("killed");
    let generations = ["--generations", "8"];
    let out = run(&small(
        &[&generations[..], &["--out", whole.to_str().unwrap()]].concat(),
    ));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let args = small(&[&generations[..], &["--out", killed.to_str().unwrap()]].concat());
    let mut child = Command::new(crate::common::detune_bin())
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a few generations are checkpointed (or after a timeout, wherever it is).
    let started = Instant::now();
    loop {
        let gen = std::fs::read_to_string(killed.join("checkpoint.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["generation"].as_u64());
        if gen.is_some_and(|g| g >= 3) || started.elapsed() > Duration::from_secs(120) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the child finished before it was killed; make the run longer"
    );
    // The kill must land mid-run: the checkpoint it left is before the last generation.
    let at_kill = std::fs::read_to_string(killed.join("checkpoint.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["generation"].as_u64())
        .expect("a checkpoint at the kill");
    assert!(
        at_kill < 8,
        "killed after the last generation ({at_kill}); make the run longer"
    );

    let mut refused = args.clone();
    refused.retain(|a| a != "--out" && a != killed.to_str().unwrap());
    refused.extend([
        "--resume".to_string(),
        killed.to_str().unwrap().to_string(),
        "--f".into(),
        "0.5".into(),
    ]);
    let out = run(&refused);
    crate::common::assert_exit(&out, 2);
    assert!(String::from_utf8_lossy(&out.stderr).contains("resume"));

    let mut resume = args.clone();
    resume.retain(|a| a != "--out" && a != killed.to_str().unwrap());
    resume.extend(["--resume".to_string(), killed.to_str().unwrap().to_string()]);
    let out = run(&resume);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let (a, b) = (summary(&whole), summary(&killed));
    assert_eq!(a["gains"], b["gains"]);
    assert_eq!(a["J"], b["J"]);
    assert_eq!(a["evaluations"], b["evaluations"]);
    let strip = |p: &Path| -> Vec<String> {
        // The history must agree on everything but the wall times (the last three columns).
        std::fs::read_to_string(p.join("history.csv"))
            .unwrap()
            .lines()
            .map(|l| l.rsplitn(4, ',').last().unwrap().to_string())
            .collect()
    };
    assert_eq!(strip(&whole), strip(&killed));
    let _ = std::fs::remove_dir_all(&dir);
}

/// DE settings in a scenario file's `[de]` table are checked like the flags, naming the field.
#[test]
fn bad_de_table_fields_are_usage_errors() {
    let dir = temp_dir("de-table");
    let base = "name = \"t\"\n[path]\nkind = \"circle\"\ncenter_m = [2000.0, 2000.0]\nradius_m = 2000.0\ndirection = \"clockwise\"\n";
    let cases = [
        ("[de]\npop = 2\n", "de.pop"),
        ("[de]\nstrategy = \"best9\"\n", "best9"),
        ("[de]\nmutation = 0.5\n", "mutation"),
        (
            "[de]\ninitial_population = [[1.0, 2.0]]\n",
            "initial_population",
        ),
        ("[de]\nstagnation_tol = -1.0\n", "stagnation_tol"),
    ];
    for (i, (table, needle)) in cases.iter().enumerate() {
        let file = dir.join(format!("s{i}.toml"));
        std::fs::write(&file, format!("{base}{table}")).unwrap();
        let out_dir = dir.join(format!("out{i}"));
        let out = detune(&[
            "tune",
            "--scenario",
            file.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{table}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{table}: stderr does not name {needle}: {stderr}"
        );
        assert!(!out_dir.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `tune --ensemble` tunes over drawn seas and reports robust, single-scenario and baseline
/// gains over a fresh out-of-sample ensemble.
#[test]
fn ensemble_tune_writes_the_out_of_sample_report() {
    let dir = temp_dir("ensemble");
    // With its figures, robust.png among them.
    let mut args = small(&[
        "--generations",
        "1",
        "--ensemble",
        "2",
        "--out-of-sample",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    args.retain(|a| a != "--no-plots");
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("robust.json")).unwrap()).unwrap();
    assert_eq!(report["out_of_sample_members"], 3);
    let labels: Vec<&str> = report["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        ["robust-tuned", "single-scenario-tuned", "baseline"]
    );
    // Each gain vector's J on each fresh sea, and the sea-by-sea differences from them.
    let member_j = |r: usize| -> Vec<f64> {
        report["results"][r]["member_j"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j.as_f64().unwrap())
            .collect()
    };
    let (robust, single) = (member_j(0), member_j(1));
    assert_eq!(robust.len(), 3);
    let mean = report["results"][0]["J"]["mean"].as_f64().unwrap();
    assert!((robust.iter().sum::<f64>() / 3.0 - mean).abs() <= 1e-9 * mean.abs());
    let paired = &report["paired"][0];
    assert_eq!(
        (paired["controller"].as_str(), paired["versus"].as_str()),
        (Some("robust-tuned"), Some("single-scenario-tuned"))
    );
    let d: f64 = robust.iter().zip(&single).map(|(a, b)| a - b).sum::<f64>() / 3.0;
    assert!((paired["mean"].as_f64().unwrap() - d).abs() <= 1e-9 * d.abs().max(1.0));
    assert_eq!(report["paired"].as_array().unwrap().len(), 3);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("out of sample"), "{stdout}");
    assert!(
        stdout.contains("robust-tuned - single-scenario-tuned: mean"),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(dir.join("robust.svg")).unwrap();
    assert!(
        svg.contains("Robust-tuned against other gains over 3 fresh seas"),
        "{svg}"
    );
    assert!(dir.join("robust.png").is_file());
    let bad = run(&small(&["--ensemble", "0"]));
    assert_eq!(bad.status.code(), Some(2));
    let bad = run(&small(&[
        "--ensemble",
        "2",
        "--ensemble-statistic",
        "median",
    ]));
    assert_eq!(bad.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run folder with a ship from a file, written before the checkpoint's digest left the
/// file's name out (`tests/data/run-v2-ship-file/`, by commit eb4ed70; its config.toml names
/// `my-ship.toml`, which is not there): it resumes from another directory, twice, keeping
/// the name its digest holds, and ends where an uninterrupted 4-generation run ends.
#[test]
fn a_ship_file_run_of_the_named_digest_resumes() {
    let root = crate::common::repo_root().join("tests/data/run-v2-ship-file");
    let dir = temp_dir("resume-v2-ship");
    let folder = dir.join("run");
    std::fs::create_dir_all(&folder).unwrap();
    for f in ["config.toml", "checkpoint.json", "ship.toml"] {
        std::fs::copy(root.join(f), folder.join(f)).unwrap();
    }
    let elsewhere = temp_dir("resume-v2-ship-elsewhere");
    let resume = |generations: &str| {
        std::process::Command::new(crate::common::detune_bin())
            .current_dir(&elsewhere)
            .args(["tune", "--resume", folder.to_str().unwrap()])
            .args(["--generations", generations, "--backend", "cpu"])
            .args(["--no-plots", "--json"])
            .output()
            .unwrap()
    };
    crate::common::assert_exit(&resume("3"), 0);
    let resumed = resume("4");
    crate::common::assert_exit(&resumed, 0);
    let config = std::fs::read_to_string(folder.join("config.toml")).unwrap();
    assert!(config.contains("ship = \"my-ship.toml\""), "{config}");
    let ship = root.join("ship.toml");
    let straight_dir = dir.join("straight");
    let mut straight = vec!["tune", "--ship", ship.to_str().unwrap(), "--duration", "60"];
    straight.extend(["--pop", "8", "--generations", "4", "--backend", "cpu"]);
    straight.extend([
        "--no-plots",
        "--json",
        "--out",
        straight_dir.to_str().unwrap(),
    ]);
    let straight = detune(&straight);
    crate::common::assert_exit(&straight, 0);
    assert_same_tune(&resumed, &straight, "tune");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&elsewhere);
}

/// Run folders written before the experiment layer existed (`tests/data/run-v1/`: a plain and
/// a robust tune of 2 generations, NP 8, 60 s, by commit a07f1a3) still resume: their
/// `config.toml` loads, their checkpoint's digest matches, and 2 more generations end exactly
/// where an uninterrupted 4-generation run of today's binary ends.
#[test]
fn run_folders_of_the_previous_format_resume() {
    let root = crate::common::repo_root().join("tests/data/run-v1");
    for (case, extra) in [
        ("plain", &[][..]),
        ("ensemble", &["--ensemble", "2", "--out-of-sample", "2"][..]),
    ] {
        let dir = temp_dir(&format!("resume-v1-{case}"));
        let folder = dir.join("run");
        std::fs::create_dir_all(&folder).unwrap();
        for f in ["config.toml", "checkpoint.json"] {
            std::fs::copy(root.join(case).join(f), folder.join(f)).unwrap();
        }
        let config = folder.join("config.toml");
        let mut resume = vec![
            "tune",
            "--scenario",
            config.to_str().unwrap(),
            "--resume",
            folder.to_str().unwrap(),
            "--generations",
            "4",
            "--backend",
            "cpu",
            "--no-plots",
            "--json",
        ];
        if case == "ensemble" {
            resume.extend(["--out-of-sample", "2"]);
        }
        let resumed = detune(&resume);
        assert_eq!(
            resumed.status.code(),
            Some(0),
            "{case}: {}",
            String::from_utf8_lossy(&resumed.stderr)
        );
        if case == "ensemble" {
            // Its digest said "ensemble" for any backend: it continues on the one asked for,
            // says so, and records it.
            let e = String::from_utf8_lossy(&resumed.stderr);
            assert!(e.contains("predates that record"), "{e}");
            let saved: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(folder.join("checkpoint.json")).unwrap(),
            )
            .unwrap();
            let digest = saved["digest"].as_str().unwrap();
            assert!(digest.ends_with(" backend cpu-f64"), "{digest}");
        }
        let straight_dir = dir.join("straight");
        let mut straight = vec![
            "tune",
            "--scenario",
            "paper-circle",
            "--duration",
            "60",
            "--pop",
            "8",
            "--generations",
            "4",
            "--backend",
            "cpu",
            "--no-plots",
            "--json",
            "--out",
            straight_dir.to_str().unwrap(),
        ];
        straight.extend(extra);
        let straight = detune(&straight);
        assert_eq!(straight.status.code(), Some(0), "{case}");
        assert_same_tune(&resumed, &straight, case);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// DE over the simulator: on 1 and 3 threads gives the same tiny tune bit for bit (NP 24, many
/// SIMD chunks, so three threads really split each batch; 2 generations, 60 s of the paper
/// circle), and the baseline gains are member 0.
#[test]
fn de_cpu_evaluator_thread_count_does_not_change_the_run() {
    let mut spec = detune::scenario::ScenarioSpec::builtin("paper-circle").unwrap();
    spec.simulation.duration_s = 60.0;
    spec.cost.track_bound_after_s = 30.0;
    let baseline = spec.controller.baseline_gains;
    let sc = detune::scenario::Scenario::resolve(spec, None, None).unwrap();
    let bounds = detune::experiment::ismc_bounds(&sc.spec.controller).unwrap();
    let tune = |threads| {
        let mut cpu = detune::eval::CpuEvaluator::<f64>::new(&sc, threads).unwrap();
        let mut eval = detune::eval::Counted::new(&mut cpu);
        let s = detune::de::DeSettings {
            pop: 24,
            generations: 2,
            seed: 5,
            ..detune::de::DeSettings::default()
        };
        let mut opt = detune::de::Optimizer::<CostSummary>::new(
            s,
            bounds.clone(),
            Some(baseline.as_genome()),
        )
        .unwrap();
        opt.initialize(&mut eval).unwrap();
        assert_eq!(bits(&opt.population()[..6]), bits(baseline.as_genome()));
        let baseline_cost = opt.costs()[0];
        let r = opt
            .run(&mut eval, &mut detune::de::NoObserver, None)
            .unwrap();
        assert!(!detune::de::deb_better(&baseline_cost, &r.best));
        (r, opt.state().unwrap())
    };
    let (one, s1) = tune(1);
    let (two, s2) = tune(3);
    assert_eq!(bits(&one.best_genome), bits(&two.best_genome));
    assert_eq!(timeless(&one.history), timeless(&two.history));
    assert_eq!(s1.costs, s2.costs);
    assert_eq!(s1.population, s2.population);
    assert_eq!(one.evaluations, 72);
}

/// One generation of a 60 s tune of NP 8 into `run`, with `extra` flags.
fn one_generation(run: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "tune",
        "--duration",
        "60",
        "--pop",
        "8",
        "--generations",
        "1",
        "--no-plots",
        "--out",
        run.to_str().unwrap(),
    ];
    args.extend(extra);
    detune(&args)
}

/// `run` resumed to generation 2, on `backend` when given.
fn resume_to_two(run: &Path, backend: Option<&str>) -> Output {
    let mut args = vec![
        "tune",
        "--resume",
        run.to_str().unwrap(),
        "--generations",
        "2",
        "--no-plots",
    ];
    if let Some(b) = backend {
        args.extend(["--backend", b]);
    }
    detune(&args)
}

/// The value of `key` in `run`'s checkpoint.
fn checkpoint_value(run: &Path, key: &str) -> serde_json::Value {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap())
            .unwrap();
    v[key].clone()
}

/// `tune --resume DIR` without `--backend` continues on the backend the run was tuned on, not on
/// the one `auto` would pick now: an f32 run resumes on cpu-f32 where auto means cpu-f64 (or a
/// GPU), and its checkpoint then holds the extended run.
#[test]
fn resume_without_a_backend_keeps_the_runs_backend() {
    let dir = temp_dir("resume-backend");
    let run = dir.join("run");
    crate::common::assert_exit(&one_generation(&run, &["--backend", "cpu-f32"]), 0);
    let resumed = resume_to_two(&run, None);
    crate::common::assert_exit(&resumed, 0);
    let e = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        e.contains("cpu-f32"),
        "the resumed run names its backend: {e}"
    );
    assert_eq!(checkpoint_value(&run, "generation").as_u64(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A robust run's checkpoint records the precision its members were scored in, as a plain
/// run's does: resuming it on another precision is refused naming both, and a resume without
/// `--backend` keeps the run's (an ensemble's checkpoint named only "ensemble" before, so any
/// backend continued it).
#[test]
fn a_robust_run_resumes_only_on_its_own_precision() {
    let dir = temp_dir("resume-robust-backend");
    let run = dir.join("run");
    let robust = ["--ensemble", "2", "--backend", "cpu"];
    crate::common::assert_exit(&one_generation(&run, &robust), 0);
    let digest = checkpoint_value(&run, "digest");
    assert!(
        digest.as_str().unwrap().ends_with(" cpu-f64"),
        "the digest names the members' backend: {digest}"
    );
    let refused = resume_to_two(&run, Some("cpu-f32"));
    crate::common::assert_exit(&refused, 2);
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(e.contains("cpu-f64") && e.contains("cpu-f32"), "{e}");
    assert_eq!(checkpoint_value(&run, "generation").as_u64(), Some(1));
    crate::common::assert_exit(&resume_to_two(&run, None), 0);
    assert_eq!(checkpoint_value(&run, "generation").as_u64(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `tune --resume DIR` alone continues the run from any directory, with a ship from a file
/// kept in the folder (and `--scenario DIR/config.toml` reads it back there); a flag that defines the run and contradicts the folder is exit 2 naming
/// the flag and both values; `--generations` extends the run and says so, ending where an
/// uninterrupted run of that length ends.
#[test]
fn resume_takes_every_setting_from_the_folder() {
    let dir = temp_dir("resume-alone");
    let ship = dir.join("my-ship.toml");
    let shown = detune(&["show", "ship", "kvlcc2"]);
    std::fs::write(&ship, &shown.stdout).unwrap();
    let run = dir.join("run");
    let common = [
        "--duration",
        "60",
        "--pop",
        "8",
        "--backend",
        "cpu",
        "--no-plots",
    ];
    let mut first = vec![
        "tune",
        "--generations",
        "2",
        "--ship",
        ship.to_str().unwrap(),
    ];
    first.extend(common);
    first.extend(["--out", run.to_str().unwrap()]);
    let out = detune(&first);
    crate::common::assert_exit(&out, 0);
    std::fs::remove_file(&ship).unwrap();
    // The folder's config.toml reads back by itself as well: it names the ship's copy beside it.
    let config = run.join("config.toml");
    let simulated = detune(&["simulate", "--scenario", config.to_str().unwrap()]);
    crate::common::assert_exit(&simulated, 0);

    for (flag, value) in [
        ("--pop", "9"),
        ("--seed", "3"),
        ("--duration", "61"),
        ("--dt", "0.05"),
        ("--rudder-weight", "2"),
        ("--backend", "cpu-f32"),
        ("--scenario", "paper-circle-calm"),
    ] {
        let out = detune(&["tune", "--resume", run.to_str().unwrap(), flag, value]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {e}");
        assert!(e.contains(flag) && e.contains(value), "{flag}: {e}");
    }

    let other_dir = temp_dir("resume-elsewhere");
    let resumed = std::process::Command::new(crate::common::detune_bin())
        .current_dir(&other_dir)
        .args([
            "tune",
            "--resume",
            run.to_str().unwrap(),
            "--generations",
            "4",
        ])
        .args(["--backend", "cpu", "--no-plots", "--json", "--threads", "1"])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(0), "{e}");
    assert!(e.contains("--generations 4 extends"), "{e}");
    std::fs::write(&ship, &shown.stdout).unwrap();
    let straight_dir = dir.join("straight");
    let mut straight = vec![
        "tune",
        "--generations",
        "4",
        "--ship",
        ship.to_str().unwrap(),
    ];
    straight.extend(common);
    straight.extend(["--json", "--out", straight_dir.to_str().unwrap()]);
    let straight = detune(&straight);
    assert_eq!(straight.status.code(), Some(0));
    assert_same_tune(&resumed, &straight, "tune");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other_dir);
}

/// SIGINT, SIGTERM and SIGHUP stop a tune at the next generation boundary with its checkpoint
/// kept, a line saying how to continue, and exit 130 / 143 / 129; `--resume DIR` then goes on.
#[test]
fn signals_stop_a_tune_at_a_checkpoint() {
    for (signal, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let dir = temp_dir(&format!("signal-{signal}"));
        let run = dir.join("run");
        let child = crate::common::spawn_detune(&[
            "tune",
            "--duration",
            "60",
            "--pop",
            "8",
            "--generations",
            "100000",
            "--backend",
            "cpu",
            "--threads",
            "1",
            "--no-plots",
            "--out",
            run.to_str().unwrap(),
        ]);
        crate::common::wait_for(&run.join("checkpoint.json"), Duration::from_secs(60));
        crate::common::send_signal(&child, signal);
        let out = child.wait_with_output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{signal}: {e}");
        assert!(
            e.contains("interrupted") && e.contains("detune tune --resume"),
            "{signal}: {e}"
        );
        let saved: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap())
                .unwrap();
        let generation = saved["generation"].as_u64().unwrap();
        assert!(
            e.contains(&format!("generation {generation}")),
            "the line names the checkpointed generation {generation}: {e}"
        );
        let next = (generation + 1).to_string();
        let resumed = detune(&[
            "tune",
            "--resume",
            run.to_str().unwrap(),
            "--generations",
            &next,
            "--backend",
            "cpu",
            "--no-plots",
        ]);
        crate::common::assert_exit(&resumed, 0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A signal during a generation that would run far longer than the grace period abandons the
/// batch in flight: the run ends within seconds with the signal's exit code, the line says the
/// generation was abandoned, and the checkpoint before it is kept (a kept checkpoint resumes:
/// `signals_stop_a_tune_at_a_checkpoint`).
#[test]
fn a_signal_abandons_a_long_generation() {
    let dir = temp_dir("abandon");
    let run = dir.join("run");
    // A robust generation of 8 candidates x 160 seas x 15 000 steps on one thread: about 15 s
    // on the CI's 2-core machines, far past the grace period.
    let child = crate::common::spawn_detune(&[
        "tune",
        "--ensemble",
        "160",
        "--pop",
        "8",
        "--generations",
        "3",
        "--backend",
        "cpu",
        "--threads",
        "1",
        "--no-plots",
        "--out",
        run.to_str().unwrap(),
    ]);
    let started = Instant::now();
    crate::common::wait_for(&run.join("checkpoint.json"), Duration::from_secs(300));
    let first_generation = started.elapsed();
    let signalled = Instant::now();
    crate::common::send_signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let stopped_after = signalled.elapsed();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{e}");
    assert!(
        e.contains("abandoned") && e.contains("generation 0") && e.contains("--resume"),
        "{e}"
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(
        saved["generation"], 0,
        "the checkpoint before the abandoned batch"
    );
    let grace = detune::numerics::cancel::GRACE;
    crate::common::note(&format!(
        "abandon: generation 0 took {first_generation:?}; the interrupted run stopped \
         {stopped_after:?} after SIGINT (grace {grace:?})"
    ));
    if first_generation > grace * 4 {
        assert!(
            stopped_after < grace + Duration::from_secs(3) && stopped_after < first_generation / 2,
            "stopped {stopped_after:?} after the signal; a generation takes {first_generation:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A checkpoint edited after detune wrote it (one gene, the generator's position, the
/// evaluation count) is refused with exit 2; an unedited one resumes.
#[test]
fn an_edited_checkpoint_is_refused() {
    let dir = temp_dir("edited-checkpoint");
    let run = dir.join("run");
    let first = detune(&[
        "tune",
        "--duration",
        "30",
        "--pop",
        "6",
        "--generations",
        "1",
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        run.to_str().unwrap(),
    ]);
    crate::common::assert_exit(&first, 0);
    let path = run.join("checkpoint.json");
    let original = std::fs::read_to_string(&path).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit); 3] = [
        ("a gene", |v| {
            v["population"][1][0] = serde_json::json!(0.001)
        }),
        ("the generator", |v| {
            let w = v["rng"]["word_pos"].as_u64().unwrap_or(0);
            v["rng"]["word_pos"] = serde_json::json!(w + 4);
        }),
        ("the evaluation count", |v| {
            v["evaluations"] = serde_json::json!(5)
        }),
    ];
    for (what, edit) in edits {
        let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
        edit(&mut v);
        std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
        let out = detune(&[
            "tune",
            "--resume",
            run.to_str().unwrap(),
            "--backend",
            "cpu",
            "--no-plots",
        ]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {e}");
        assert!(e.contains("checksum"), "{what}: {e}");
    }
    std::fs::write(&path, &original).unwrap();
    let out = detune(&[
        "tune",
        "--resume",
        run.to_str().unwrap(),
        "--backend",
        "cpu",
        "--no-plots",
    ]);
    crate::common::assert_exit(&out, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ensemble ranges that are each valid stay valid together: wind from anywhere with waves
/// offset by up to ±180° draws no sea outside the fields' ranges, so the out-of-sample
/// scoring after both tunes cannot fail and `robust.json` is written.
#[test]
fn wide_ensemble_ranges_draw_valid_seas() {
    let dir = temp_dir("wide-ensemble");
    let base = String::from_utf8(detune(&["show", "scenario", "paper-circle"]).stdout).unwrap();
    let file = dir.join("wide.toml");
    std::fs::write(
        &file,
        format!(
            "{base}\n[ensemble]\nmembers = 4\nwind_from_deg = [-360.0, 360.0]\n\
             wave_offset_deg = [-180.0, 180.0]\n"
        ),
    )
    .unwrap();
    let run = dir.join("run");
    let out = detune(&[
        "tune",
        "--scenario",
        file.to_str().unwrap(),
        "--duration",
        "20",
        "--pop",
        "4",
        "--generations",
        "1",
        "--out-of-sample",
        "16",
        "--backend",
        "cpu",
        "--no-plots",
        "--out",
        run.to_str().unwrap(),
    ]);
    crate::common::assert_exit(&out, 0);
    assert!(run.join("robust.json").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A resumed tune ended where the uninterrupted one did: the same J on the reference and on
/// the backend, gains, evaluations and generations.
#[track_caller]
fn assert_same_tune(resumed: &std::process::Output, straight: &std::process::Output, what: &str) {
    let (a, b) = (
        crate::common::json_stdout(resumed),
        crate::common::json_stdout(straight),
    );
    for key in ["J", "backend_J", "gains", "evaluations", "generations"] {
        assert_eq!(a[key], b[key], "{what}: {key}");
    }
}

/// When no member is feasible DE ranks by violation, so the best J may rise between
/// generations: each progress line gives the best member's violation beside its J.
#[test]
fn progress_names_the_violation_of_an_infeasible_best() {
    let dir = temp_dir("infeasible-progress");
    let shown = detune(&["show", "scenario", "paper-circle"]);
    let text = String::from_utf8(shown.stdout).unwrap();
    assert!(text.contains("track_bound_m = 100.0"));
    let file = dir.join("tight.toml");
    std::fs::write(
        &file,
        text.replace("track_bound_m = 100.0", "track_bound_m = 1.0"),
    )
    .unwrap();
    let out = run(&small(&[
        "--scenario",
        file.to_str().unwrap(),
        "--generations",
        "2",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("gen ")).collect();
    assert_eq!(lines.len(), 3, "{stderr}");
    for line in lines {
        assert!(
            line.contains("(infeasible, violation ") && line.contains(" m) | mean J n/a"),
            "{line}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
