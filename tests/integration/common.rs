//! Helpers shared by the integration tests: a tolerance assertion that prints both values and
//! the relative error, and access to the reference data in `tests/data/`.

use std::path::PathBuf;

/// Asserts |got − want| ≤ abs + rel·|want|, printing both values, the difference and the
/// relative error; an optional trailing format string says what was compared.
#[macro_export]
macro_rules! assert_close {
    ($got:expr, $want:expr, $rel:expr, $abs:expr $(,)?) => {
        $crate::assert_close!($got, $want, $rel, $abs, "{}", stringify!($got))
    };
    ($got:expr, $want:expr, $rel:expr, $abs:expr, $($what:tt)+) => {{
        let (got, want): (f64, f64) = ($got, $want);
        let (rel, abs): (f64, f64) = ($rel, $abs);
        let diff = (got - want).abs();
        let allowed = abs + rel * want.abs();
        // A NaN compares false, so it fails too.
        let within = diff <= allowed;
        if !within {
            panic!(
                "{}: got {:e}, want {:e}: |diff| {:e} > allowed {:e} (rel {:e}, abs {:e}); \
                 relative error {:e}",
                format_args!($($what)+),
                got,
                want,
                diff,
                allowed,
                rel,
                abs,
                diff / want.abs(),
            );
        }
    }};
}

/// The repository root: where cargo built the tests, or `DETUNE_REPO` when the test binary runs
/// on another machine (`scripts/device-check.sh`).
pub(crate) fn repo_root() -> PathBuf {
    std::env::var_os("DETUNE_REPO")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
}

/// The `detune` binary: cargo's, or `DETUNE_BIN` when the test binary runs on another machine.
pub(crate) fn detune_bin() -> PathBuf {
    std::env::var_os("DETUNE_BIN").map_or_else(
        || PathBuf::from(env!("CARGO_BIN_EXE_detune")),
        PathBuf::from,
    )
}

/// The JSON a run printed on stdout; fails the test, with the run's stderr, if the run failed
/// or printed something else.
pub(crate) fn json_stdout(out: &std::process::Output) -> serde_json::Value {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the run failed: {stderr}");
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON on stdout ({e}): {stderr}"))
}

/// The path of a file in `tests/data/`.
pub(crate) fn data_path(name: &str) -> PathBuf {
    repo_root().join("tests").join("data").join(name)
}

/// The text of a file in `tests/data/`.
pub(crate) fn read_data(name: &str) -> String {
    let path = data_path(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON file of `tests/data/`.
pub(crate) fn read_json(name: &str) -> serde_json::Value {
    serde_json::from_str(&read_data(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A number inside a JSON value, by a path of keys.
pub(crate) fn json_f64(v: &serde_json::Value, keys: &[&str]) -> f64 {
    let mut cur = v;
    for k in keys {
        cur = &cur[*k];
    }
    cur.as_f64()
        .unwrap_or_else(|| panic!("no number at {keys:?}"))
}

/// A CSV file of `tests/data/` as a header and rows of numbers.
pub(crate) fn read_csv(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = read_data(name);
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or_else(|| panic!("{name}: empty"))
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|x| {
                    x.trim()
                        .parse::<f64>()
                        .unwrap_or_else(|e| panic!("{name}: {x}: {e}"))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

use detune::scenario::{Scenario, ScenarioSpec};

/// A built-in scenario, resolved, with an optional shorter duration.
pub(crate) fn builtin(name: &str, duration_s: Option<f64>) -> Scenario {
    let mut spec = ScenarioSpec::builtin(name).expect("built-in scenario");
    if let Some(d) = duration_s {
        spec.simulation.duration_s = d;
        spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(d);
    }
    Scenario::resolve(spec, None, None).expect("valid scenario")
}

/// The paper scenario on a four-leg polyline (its lanes switch legs at different steps) over
/// `duration_s`.
pub(crate) fn polyline_scenario(duration_s: f64) -> Scenario {
    let mut spec = builtin("paper-circle", Some(duration_s)).spec;
    spec.path = detune::model::path::PathSpec::Polyline {
        waypoints_m: vec![
            [0.0, 0.0],
            [2500.0, 0.0],
            [4500.0, 1500.0],
            [6000.0, 1500.0],
            [8000.0, 0.0],
        ],
        switch_ahead_m: 0.0,
    };
    Scenario::resolve(spec, None, None).expect("valid scenario")
}

/// A small seeded generator for test inputs (SplitMix64), so tests need no RNG crate setup.
pub(crate) struct TestRng(pub u64);

impl TestRng {
    /// Next value in [0, 1).
    pub(crate) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A gain vector uniform in the scenario's DE box, with k3 ≤ k4 repaired by swapping.
    pub(crate) fn gains_in(&mut self, lower: &[f64; 6], upper: &[f64; 6]) -> [f64; 6] {
        let mut k = [0.0; 6];
        for i in 0..6 {
            k[i] = lower[i] + self.next_f64() * (upper[i] - lower[i]);
        }
        if k[3] > k[4] {
            k.swap(3, 4);
        }
        k
    }
}

/// Runs the `detune` binary with `args`.
pub(crate) fn detune(args: &[&str]) -> std::process::Output {
    std::process::Command::new(detune_bin())
        .args(args)
        .output()
        .expect("run detune")
}

/// Starts the `detune` binary with `args`, stdout dropped and stderr piped, for a test that
/// signals it mid-run.
pub(crate) fn spawn_detune(args: &[&str]) -> std::process::Child {
    std::process::Command::new(detune_bin())
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start detune")
}

/// Waits until `path` exists or `limit` has passed; whether it exists.
pub(crate) fn wait_for(path: &std::path::Path, limit: std::time::Duration) -> bool {
    let started = std::time::Instant::now();
    while !path.exists() && started.elapsed() < limit {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    path.exists()
}

/// Sends `signal` (`INT`, `TERM`, ...) to `child` with `kill`, asserting it was delivered.
pub(crate) fn send_signal(child: &std::process::Child, signal: &str) {
    let sent = std::process::Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(sent.success(), "kill -{signal} failed");
}

/// Runs `args` with `--out` a new folder, sends SIGINT once the folder exists (long before any
/// result), and asserts exit 130, a line saying nothing was written `before`, and no folder
/// left behind.
pub(crate) fn assert_stopped_in_port(tag: &str, args: &[&str], before: &str) {
    let dir = temp_dir(tag);
    let run = dir.join("run");
    let mut all = args.to_vec();
    all.extend(["--out", run.to_str().unwrap()]);
    let child = spawn_detune(&all);
    let marker = run.join(".detune-run");
    assert!(
        wait_for(&marker, std::time::Duration::from_secs(60)),
        "the run folder never appeared"
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    send_signal(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{e}");
    let said = format!("{before}: nothing to write");
    assert!(e.contains(&said) && e.contains("removed"), "{e}");
    assert!(!run.exists(), "the empty run folder is still there");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fresh, empty temporary folder for one test.
pub(crate) fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("detune-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Asserts that a detune run exited with `code`, showing its stderr when it did not.
#[track_caller]
pub(crate) fn assert_exit(out: &std::process::Output, code: i32) {
    assert_eq!(
        out.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Writes past the test harness's capture, so skips and measured figures show in every log.
pub(crate) fn note(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Asserts exit 2 with every `needle` in stderr, a message of sane length (no number written
/// out in full) and no panic; `what` labels the case.
pub(crate) fn assert_refused_naming(out: &std::process::Output, what: &str, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
    for n in needles {
        assert!(
            stderr.contains(n),
            "{what}: stderr does not name {n:?}: {stderr}"
        );
    }
    assert!(stderr.len() < 600, "{what}: a long message: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
}
