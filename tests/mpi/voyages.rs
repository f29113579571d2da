//! `adapt --voyages N --mpi`: voyage i sails on rank i mod K, and the run's report equals the
//! one process's less its timings, and a run resumed over the ranks too; a stop request to
//! the ranks writes the voyages finished; a rank that cannot start ends the job with its
//! message; too few voyages are refused.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::{detune, mpirun, ok, temp_dir, terminate_ranks, wait_until, DETUNE};

/// Short voyages (200 s, a re-tune every 100 s of NP 6 x 2 generations, fixed tunes of 2
/// generations) on one thread each, into `out`.
fn short_voyages(count: usize, out: &Path, extra: &[&str]) -> Vec<String> {
    let count = count.to_string();
    let mut args: Vec<&str> = vec!["adapt", "--voyages", &count];
    args.extend([
        "--scenario",
        "paper-circle",
        "--duration",
        "200",
        "--retune-every",
        "100",
        "--horizon",
        "60",
        "--pop",
        "6",
        "--generations",
        "2",
        "--offline-generations",
        "2",
        "--threads",
        "1",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    args.extend(extra);
    args.iter().map(|s| s.to_string()).collect()
}

/// voyages.json without the re-tunes' wall times and the backend's description.
fn report(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("voyages.json")).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("backend");
    for outcome in o["outcomes"].as_array_mut().unwrap() {
        let outcome = outcome.as_object_mut().unwrap();
        outcome.remove("mean_retune_s");
        outcome.remove("max_retune_s");
        outcome.remove("sail_s");
    }
    v
}

/// `cluster.json`'s voyages, rank by rank.
fn rank_voyages(dir: &Path) -> Vec<Vec<u64>> {
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cluster.json")).unwrap()).unwrap();
    v["voyages"]["voyages"]
        .as_array()
        .expect("cluster.json lists each rank's voyages")
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn voyages_over_two_and_three_ranks_equal_one_process() {
    let dir = temp_dir("voyages");
    let single = dir.join("single");
    ok(&detune(&short_voyages(5, &single, &[])));
    let whole = report(&single);
    assert_eq!(whole["outcomes"].as_array().unwrap().len(), 5);
    resume_over_ranks(&dir, &single, &whole);
    for (ranks, shares) in [
        (2, vec![vec![0, 2, 4], vec![1, 3]]),
        (3, vec![vec![0, 3], vec![1, 4], vec![2]]),
    ] {
        let out = dir.join(format!("ranks{ranks}"));
        let args = short_voyages(5, &out, &["--mpi"]);
        let stderr = ok(&mpirun(&[(ranks, &[])], &args));
        assert_eq!(report(&out), whole, "{ranks} ranks: voyages.json");
        assert_eq!(rank_voyages(&out), shares, "{ranks} ranks");
        for (rank, share) in shares.iter().enumerate() {
            let line = format!("rank {rank}: sailed {} voyage", share.len());
            assert!(
                stderr.contains(&line),
                "{ranks} ranks: no `{line}` in {stderr}"
            );
        }
        // An existing run folder is refused by rank 0 alone, and the workers end quietly.
        let again = mpirun(&[(ranks, &[])], &args);
        let stderr = String::from_utf8_lossy(&again.stderr);
        assert_eq!(again.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.matches("--force").count(), 1, "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `single`'s folder as a run stopped after voyages 0, 2 and 3 leaves it, resumed with
/// `--mpi`: over three ranks it is refused (two voyages are left), over two each rank sails one
/// of the voyages left and the report equals `whole`.
fn resume_over_ranks(dir: &Path, single: &Path, whole: &Value) {
    let part = dir.join("part");
    std::fs::create_dir_all(&part).unwrap();
    for name in ["config.toml", ".detune-run"] {
        std::fs::copy(single.join(name), part.join(name)).unwrap();
    }
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(single.join("voyages.json")).unwrap())
            .unwrap();
    let outcomes = v["outcomes"].as_array_mut().unwrap();
    outcomes.retain(|o| ![1, 4].contains(&o["index"].as_u64().unwrap()));
    v["interrupted"] = Value::Bool(true);
    std::fs::write(part.join("voyages.json"), v.to_string()).unwrap();
    // The job that sailed voyages 0, 2 and 3, and one before it that stopped with none.
    let earlier = serde_json::json!({
        "voyages": { "backends": ["cpu-f64", "cpu-f64"], "voyages": [[0, 2], [3]], "sail_s": [2.0, 1.0] },
        "earlier": [{ "voyages": { "backends": ["cpu-f64"], "voyages": [[]], "sail_s": [0.5] } }],
    });
    std::fs::write(part.join("cluster.json"), earlier.to_string()).unwrap();
    let args: Vec<String> = [
        "adapt",
        "--resume",
        part.to_str().unwrap(),
        "--mpi",
        "--threads",
        "1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let refused = mpirun(&[(3, &[])], &args);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("2 voyages are left to sail"), "{stderr}");
    ok(&mpirun(&[(2, &[])], &args));
    assert_eq!(report(&part), *whole, "resumed over 2 ranks: voyages.json");
    assert_eq!(rank_voyages(&part), [vec![1], vec![4]]);
    let record: Value =
        serde_json::from_str(&std::fs::read_to_string(part.join("cluster.json")).unwrap()).unwrap();
    assert_eq!(
        record["earlier"],
        serde_json::json!([earlier["earlier"][0], { "voyages": earlier["voyages"] }]),
        "cluster.json keeps the earlier jobs, oldest first"
    );
}

#[test]
fn fewer_voyages_than_ranks_are_refused_and_leave_no_folder() {
    let dir = temp_dir("voyages-few");
    let out = dir.join("run");
    let run = mpirun(&[(3, &[])], &short_voyages(2, &out, &["--mpi"]));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--voyages = 2 is out of range") && stderr.contains("3 ranks"),
        "{stderr}"
    );
    // Refused before any work or banner: nothing was drawn or tuned.
    assert!(!stderr.contains("adapt: 2 voyages"), "{stderr}");
    assert!(!out.exists(), "the refused run left {}", out.display());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rank_that_cannot_start_ends_the_voyages_with_its_message() {
    let dir = temp_dir("voyages-fail");
    let out = dir.join("run");
    let args = short_voyages(2, &out, &["--mpi", "--backend", "gpu"]);
    let started = Instant::now();
    let run = mpirun(&[(1, &[]), (1, &[("DETUNE_GPU_ADAPTER", "99")])], &args);
    let took = started.elapsed();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(took < Duration::from_secs(120), "took {took:?}");
    assert!(
        stderr.contains("rank 1: ") && stderr.contains("DETUNE_GPU_ADAPTER = 99 is out of range"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("  voyage 0: J"),
        "a voyage sailed: {stderr}"
    );
    assert!(!out.exists(), "the failed run left {}", out.display());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_signal_to_the_ranks_writes_the_voyages_finished() {
    let dir = temp_dir("voyages-signal");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run");
    let log = dir.join("stderr.txt");
    let args = short_voyages(200, &out, &["--mpi"]);
    let child = Command::new("mpirun")
        .args(["--oversubscribe", "--bind-to", "none", "-n", "2", DETUNE])
        .args(&args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("mpirun");
    // Wait until each rank has finished a voyage, then stop the ranks as Slurm does.
    wait_until("no voyage ended", || {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        (0..2).all(|i| text.contains(&format!("  voyage {i}: J")))
    });
    let pattern = format!("{DETUNE} adapt --voyages 200 .*{}", out.display());
    terminate_ranks(&pattern, &child, 2);
    let done = child.wait_with_output().expect("wait for mpirun");
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert!(!done.status.success(), "{stderr}");
    assert!(stderr.contains("interrupted (SIGTERM)"), "{stderr}");
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("voyages.json")).unwrap()).unwrap();
    assert_eq!(v["interrupted"], Value::Bool(true));
    let finished: Vec<u64> = v["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["index"].as_u64().unwrap())
        .collect();
    assert!(finished.len() >= 2 && finished.len() < 200, "{finished:?}");
    // What cluster.json says each rank finished is what the report holds.
    let mut listed: Vec<u64> = rank_voyages(&out).concat();
    listed.sort_unstable();
    assert_eq!(listed, finished);
    let _ = std::fs::remove_dir_all(&dir);
}
