//! `tune --mpi` on one machine (feature `mpi`; `.ci/run` installs Open MPI): the same tune over
//! 1, 2 and 3 ranks equals the tune in one process, byte for byte less timings and backend
//! names; a resume with another number of ranks continues it; a rank that fails ends the job
//! with its message; bad input is refused by rank 0 alone. `adapt --voyages --mpi` in
//! [`voyages`].

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use serde_json::Value;

#[path = "../shared/signal_at_line.rs"]
mod signal_at_line;
mod voyages;

const DETUNE: &str = env!("CARGO_BIN_EXE_detune");

/// Summary keys that differ between identical runs (timings, the run folder) or name the
/// backend with its thread and rank counts.
const VARYING: &[&str] = &[
    "wall_time_s",
    "evaluation_time_s",
    "instance_steps_per_s",
    "de_overhead_us_per_candidate",
    "run_dir",
    "tuning_backend",
];

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("detune-mpi-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn mpirun(ranks: &[(usize, &[(&str, &str)])], args: &[String]) -> Output {
    let mut cmd = Command::new("mpirun");
    cmd.args(["--oversubscribe", "--bind-to", "none"]);
    for (i, (n, env)) in ranks.iter().enumerate() {
        if i > 0 {
            cmd.arg(":");
        }
        cmd.args(["-n", &n.to_string()]);
        if !env.is_empty() {
            cmd.arg("env");
            cmd.args(env.iter().map(|(k, v)| format!("{k}={v}")));
        }
        cmd.arg(DETUNE).args(args);
    }
    cmd.output()
        .expect("mpirun (Open MPI) is installed: .ci/run installs openmpi-bin")
}

fn detune(args: &[String]) -> Output {
    Command::new(DETUNE)
        .args(args)
        .output()
        .expect("run detune")
}

fn small_tune(extra: &[&str], out: &Path) -> Vec<String> {
    let mut args: Vec<String> = [
        "tune",
        "--backend",
        "cpu",
        "--threads",
        "1",
        "--duration",
        "200",
        "--pop",
        "10",
        "--generations",
        "3",
        "--no-plots",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.push(out.to_str().unwrap().into());
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn with_mpi(args: &[String]) -> Vec<String> {
    let mut a = args.to_vec();
    a.insert(1, "--mpi".into());
    a
}

fn ok(out: &Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "failed: {stderr}");
    stderr
}

/// The summary without the keys that may differ.
fn summary(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in VARYING {
        v.as_object_mut().unwrap().remove(*k);
    }
    v
}

/// The checkpoint without its wall times and the checksum over them.
fn checkpoint(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint.json")).unwrap())
            .unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("checksum");
    for h in o["history"].as_array_mut().unwrap() {
        h.as_object_mut().unwrap().remove("timing");
    }
    v
}

/// history.csv without its timing columns.
fn history(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].ends_with("_s"))
        .collect();
    std::iter::once(header.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        .map(|h| keep.iter().map(|&i| h[i].clone()).collect())
        .chain(text.lines().skip(1).map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| cells[i].to_string()).collect()
        }))
        .collect()
}

fn assert_same_run(one: &Path, many: &Path, what: &str) {
    assert_eq!(summary(one), summary(many), "{what}: summary.json");
    assert_eq!(checkpoint(one), checkpoint(many), "{what}: checkpoint.json");
    assert_eq!(history(one), history(many), "{what}: history.csv");
    assert_eq!(
        std::fs::read(one.join("trajectory.csv")).unwrap(),
        std::fs::read(many.join("trajectory.csv")).unwrap(),
        "{what}: trajectory.csv"
    );
}

/// `cluster.json`'s jobs: the tune's first, then any that followed it.
fn cluster_jobs(dir: &Path) -> Vec<Value> {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cluster.json")).unwrap()).unwrap();
    v["jobs"]
        .as_array()
        .expect("cluster.json lists its jobs")
        .clone()
}

/// `cluster.json`'s per-rank counts: each rank scored its share of every batch.
fn rank_evaluations(dir: &Path) -> Vec<u64> {
    cluster_jobs(dir)[0]["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_u64().unwrap())
        .collect()
}

/// Waits up to two minutes for `done`, failing with `otherwise`.
fn wait_until(otherwise: &str, done: impl Fn() -> bool) {
    let started = Instant::now();
    while !done() {
        assert!(started.elapsed() < Duration::from_secs(120), "{otherwise}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Sends SIGTERM to the `ranks` processes whose command line matches `pattern`, other than
/// `mpirun` itself, as Slurm signals every task (`--signal=TERM@120`, `scancel`); mpirun,
/// when it is signalled, tears the job down on its own terms.
fn terminate_ranks(pattern: &str, mpirun: &std::process::Child, ranks: usize) {
    let found = Command::new("pgrep")
        .args(["-f", pattern])
        .output()
        .expect("pgrep");
    let pids: Vec<String> = String::from_utf8_lossy(&found.stdout)
        .split_whitespace()
        .filter(|pid| *pid != mpirun.id().to_string())
        .map(str::to_string)
        .collect();
    assert_eq!(pids.len(), ranks, "the ranks: {pids:?}");
    Command::new("kill")
        .arg("-TERM")
        .args(&pids)
        .status()
        .expect("kill");
}

#[test]
fn a_tune_over_one_two_and_three_ranks_equals_one_process() {
    let dir = temp_dir("plain");
    let single = dir.join("single");
    ok(&detune(&small_tune(&[], &single)));
    for ranks in [1, 2, 3] {
        let out = dir.join(format!("ranks{ranks}"));
        let stderr = ok(&mpirun(&[(ranks, &[])], &with_mpi(&small_tune(&[], &out))));
        assert_same_run(&single, &out, &format!("{ranks} ranks"));
        // NP 10 over 4 batches (generation 0 and 3 generations): each rank's share of 10 rows.
        let per_rank = rank_evaluations(&out);
        let share: Vec<u64> = (0..ranks)
            .map(|r| 4 * (10 / ranks + usize::from(r < 10 % ranks)) as u64)
            .collect();
        assert_eq!(per_rank, share, "{ranks} ranks");
        assert_eq!(per_rank.iter().sum::<u64>(), 40);
        for (rank, n) in per_rank.iter().enumerate() {
            let line = format!("rank {rank}: scored {n} runs");
            assert!(
                stderr.contains(&line),
                "{ranks} ranks: no `{line}` in {stderr}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_robust_tune_over_three_ranks_equals_one_process_and_splits_member_row_pairs() {
    let dir = temp_dir("robust");
    let extra = ["--ensemble", "3", "--out-of-sample", "4"];
    let single = dir.join("single");
    ok(&detune(&small_tune(&extra, &single)));
    let many = dir.join("many");
    ok(&mpirun(&[(3, &[])], &with_mpi(&small_tune(&extra, &many))));
    assert_same_run(&single, &many, "robust");
    assert_eq!(
        std::fs::read(single.join("robust.json")).unwrap(),
        std::fs::read(many.join("robust.json")).unwrap(),
        "robust.json"
    );
    // NP 10 x 3 members is 30 runs a batch, 10 per rank: a split by rows alone would give
    // 4, 3 and 3 candidates (12, 9 and 9 runs).
    assert_eq!(rank_evaluations(&many), vec![40, 40, 40]);
    // The out-of-sample step ran over the ranks too: the single-scenario tune (NP 10 over
    // 4 batches, by rows) and the three gain vectors over 4 fresh seas (12 runs).
    let jobs = cluster_jobs(&many);
    let labels: Vec<&str> = jobs.iter().map(|j| j["job"].as_str().unwrap()).collect();
    assert_eq!(
        labels,
        ["tune", "single-scenario tune", "out-of-sample scoring"]
    );
    let shares = |j: &Value| -> Vec<u64> {
        j["evaluations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_u64().unwrap())
            .collect()
    };
    assert_eq!(shares(&jobs[1]), vec![16, 12, 12]);
    assert_eq!(shares(&jobs[2]), vec![4, 4, 4]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn blocks_that_follow_measured_speed_change_nothing_but_the_shares() {
    let dir = temp_dir("weights");
    let single = dir.join("single");
    ok(&detune(&small_tune(&[], &single)));
    let many = dir.join("many");
    ok(&mpirun(
        &[(3, &[])],
        &with_mpi(&small_tune(&["--mpi-weights", "measured"], &many)),
    ));
    assert_same_run(&single, &many, "--mpi-weights measured");
    let per_rank = rank_evaluations(&many);
    assert_eq!(per_rank.iter().sum::<u64>(), 40);
    let jobs = cluster_jobs(&many);
    assert_eq!(jobs[0]["weights"].as_str(), Some("measured"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_of_two_ranks_resumes_on_three_as_one_process_runs_it() {
    let dir = temp_dir("resume");
    let whole = dir.join("whole");
    let mut four = small_tune(&[], &whole);
    let at = four.iter().position(|a| a == "--generations").unwrap();
    four[at + 1] = "4".into();
    ok(&detune(&four));
    let split = dir.join("split");
    let mut two = small_tune(&[], &split);
    two[at + 1] = "2".into();
    ok(&mpirun(&[(2, &[])], &with_mpi(&two)));
    let resume: Vec<String> = [
        "tune",
        "--mpi",
        "--resume",
        split.to_str().unwrap(),
        "--generations",
        "4",
        "--no-plots",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let first_job = std::fs::read_to_string(split.join("cluster.json")).unwrap();
    ok(&mpirun(&[(3, &[])], &resume));
    // cluster.json describes the resumed job's three ranks and keeps the first job's two.
    assert_eq!(
        cluster_jobs(&split)[0]["backends"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let record: Value =
        serde_json::from_str(&std::fs::read_to_string(split.join("cluster.json")).unwrap())
            .unwrap();
    let first: Value = serde_json::from_str(&first_job).unwrap();
    assert_eq!(
        record["earlier"],
        Value::Array(vec![first]),
        "cluster.json's earlier jobs"
    );
    assert_eq!(checkpoint(&whole), checkpoint(&split), "checkpoint.json");
    assert_eq!(history(&whole), history(&split), "history.csv");
    let (mut a, mut b) = (summary(&whole), summary(&split));
    // The resumed run's own wall time covers generations 3 and 4 only; the results are equal.
    for v in [&mut a, &mut b] {
        v.as_object_mut().unwrap().remove("de");
    }
    assert_eq!(a, b, "summary.json");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rank_that_fails_ends_the_job_with_its_message() {
    let dir = temp_dir("fail");
    let out = dir.join("run");
    let mut args = with_mpi(&small_tune(&[], &out));
    let at = args.iter().position(|a| a == "cpu").unwrap();
    args[at] = "gpu".into();
    let started = Instant::now();
    let run = mpirun(&[(1, &[]), (1, &[("DETUNE_GPU_ADAPTER", "99")])], &args);
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(took < Duration::from_secs(60), "took {took:?}");
    assert!(
        stderr.contains("rank 1: ") && stderr.contains("DETUNE_GPU_ADAPTER = 99 is out of range"),
        "{stderr}"
    );
    assert!(!out.join("checkpoint.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_refused_by_rank_zero_before_any_exchange() {
    let dir = temp_dir("bad");
    let out = dir.join("run");
    let mut args = with_mpi(&small_tune(&[], &out));
    let at = args.iter().position(|a| a == "--pop").unwrap();
    args[at + 1] = "1".into();
    let run = mpirun(&[(3, &[])], &args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert_eq!(
        stderr.matches("--pop = 1 is out of range").count(),
        1,
        "{stderr}"
    );
    assert!(!out.exists(), "the refused run left {}", out.display());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_signal_to_the_job_stops_it_at_a_checkpoint_that_resumes() {
    let dir = temp_dir("signal");
    let out = dir.join("run");
    let mut args = with_mpi(&small_tune(&[], &out));
    for (flag, value) in [
        ("--duration", "1500"),
        ("--pop", "256"),
        ("--generations", "500"),
    ] {
        let at = args.iter().position(|a| a == flag).unwrap();
        args[at + 1] = value.into();
    }
    let mut cmd = Command::new("mpirun");
    cmd.args(["--oversubscribe", "--bind-to", "none", "-n", "2", DETUNE])
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = cmd.spawn().expect("mpirun");
    // Wait for the first checkpoint, then interrupt the whole job through mpirun.
    wait_until("no checkpoint came", || {
        out.join("checkpoint.json").exists()
    });
    // Signal the ranks, as Slurm does.
    terminate_ranks(
        &format!("{DETUNE} tune --mpi .*{}", out.display()),
        &child,
        2,
    );
    let stopped = Instant::now();
    let done = child.wait_with_output().expect("wait for mpirun");
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(stopped.elapsed() < Duration::from_secs(60), "{stderr}");
    assert!(!done.status.success(), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(stderr.contains("SIGTERM"), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let saved: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap())
            .unwrap();
    let next = (saved["generation"].as_u64().unwrap() + 1).to_string();
    let resume: Vec<String> = [
        "tune",
        "--resume",
        out.to_str().unwrap(),
        "--generations",
        &next,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    ok(&detune(&resume));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `bench --mpi` on cpu-f64 with one thread a rank and JSON out, then `extra`.
fn cluster_bench(extra: &[&str]) -> Vec<String> {
    let mut args = [
        "bench",
        "--mpi",
        "--backend",
        "cpu-f64",
        "--threads",
        "1",
        "--json",
    ]
    .to_vec();
    args.extend(extra);
    args.iter().map(|s| s.to_string()).collect()
}

#[test]
fn bench_over_two_ranks_reports_the_exchange_each_ranks_rate_and_the_efficiency() {
    let args = cluster_bench(&[
        "--pop",
        "16,33",
        "--ensemble",
        "3",
        "--ensemble-pop",
        "8",
        "--duration",
        "20",
        "--reps",
        "2",
    ]);
    let run = mpirun(&[(2, &[])], &args);
    ok(&run);
    let report: Value = serde_json::from_slice(&run.stdout).expect("JSON on stdout");
    let rows = report["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for (row, (pop, seas)) in rows.iter().zip([(16u64, 1u64), (33, 1), (8, 3)]) {
        assert_eq!(row["pop"].as_u64(), Some(pop));
        assert_eq!(row["seas"].as_u64(), Some(seas));
        assert_eq!(row["ranks"].as_u64(), Some(2));
        let generation = row["generation_s"].as_f64().unwrap();
        let exchange = row["exchange_s"].as_f64().unwrap();
        assert!(
            generation > 0.0 && exchange >= 0.0 && exchange < generation,
            "{row}"
        );
        let rates = row["rank_instance_steps_per_s"].as_array().unwrap();
        assert_eq!(rates.len(), 2);
        assert!(rates.iter().all(|r| r.as_f64().unwrap() > 0.0), "{row}");
        assert_eq!(row["rank_backends"].as_array().unwrap().len(), 2);
        // Both ranks share this machine: both baselines are measured, and the efficiencies
        // are the rates' ratios.
        let rate = row["instance_steps_per_s"].as_f64().unwrap();
        let one_rank = row["one_rank_instance_steps_per_s"].as_f64().unwrap();
        let vs_rank = row["efficiency_vs_one_rank"].as_f64().unwrap();
        assert!(
            (vs_rank - rate / (2.0 * one_rank)).abs() < 1e-9 * vs_rank,
            "{row}"
        );
        assert_eq!(row["one_process_threads"].as_u64(), Some(2));
        let process = row["one_process_instance_steps_per_s"].as_f64().unwrap();
        let vs_process = row["efficiency_vs_one_process"].as_f64().unwrap();
        assert!(
            (vs_process - rate / process).abs() < 1e-9 * vs_process,
            "{row}"
        );
        assert!(vs_rank > 0.0 && vs_process > 0.0, "{row}");
    }
}

/// SIGTERM to the ranks of `bench --mpi` (as Slurm sends it) ends the measuring after the row
/// in flight: the leader prints the rows measured (`interrupted` true in the JSON) and says so.
#[test]
fn an_interrupted_cluster_bench_prints_the_rows_it_measured() {
    let args = cluster_bench(&[
        "--pop",
        "64,65,66,67",
        "--ensemble",
        "none",
        "--duration",
        "600",
        "--reps",
        "1",
    ]);
    let child = Command::new("mpirun")
        .args(["--oversubscribe", "--bind-to", "none", "-n", "2", DETUNE])
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mpirun");
    let (progress, done) = signal_at_line::signal_at_line(
        child,
        |line| line.starts_with("NP 64 x 1 seas"),
        |child| terminate_ranks(&format!("{DETUNE} bench --mpi"), child, 2),
    );
    let report: Value = serde_json::from_slice(&done.stdout).expect("JSON on stdout");
    assert_eq!(report["interrupted"], true, "{progress:?}");
    let rows = report["rows"].as_array().unwrap();
    assert!(!rows.is_empty() && rows.len() < 4, "{progress:?}");
    assert_eq!(rows[0]["pop"].as_u64(), Some(64));
    assert!(!done.status.success(), "{progress:?}");
    assert!(
        progress.iter().any(|l| l.contains("interrupted (SIGTERM)")),
        "{progress:?}"
    );
}
