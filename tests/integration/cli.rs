//! The `detune` binary as users meet it: output keys, files, and a clear error (exit code 2,
//! the field named) for every bad input.

use crate::common::{detune, temp_dir};

use clap::CommandFactory;

/// Asserts exit code 2 and that stderr names every `needle`.
fn assert_usage_error(args: &[&str], needles: &[&str]) {
    let out = detune(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: stderr {stderr}");
    for n in needles {
        assert!(
            stderr.contains(n),
            "{args:?}: stderr does not name {n:?}: {stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn clap_definition_is_consistent() {
    detune::app::cli::Cli::command().debug_assert();
}

#[test]
fn simulate_json_has_the_documented_keys() {
    let out = detune(&["simulate", "--baseline", "--duration", "120", "--json"]);
    let v = crate::common::json_stdout(&out);
    for key in [
        "J",
        "gains",
        "terms",
        "feasible",
        "violation",
        "max_rudder_deg",
        "settling_time_s",
        "rms_ye_after_settling_m",
        "max_ye_after_settling_m",
        "rms_ye_last_third_m",
        "max_ye_last_third_m",
        "mean_abs_phie_after_settling_deg",
        "reversals_per_min",
        "chatter_total_deg",
        "propeller_rps",
        "dt_s",
        "duration_s",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    for key in ["track", "heading", "chatter", "yaw_rate", "rudder"] {
        assert!(v["terms"].get(key).is_some(), "missing terms.{key}");
    }
    assert_eq!(v["gains"].as_array().unwrap().len(), 6);
    assert_eq!(v["duration_s"].as_f64(), Some(120.0));
    // 120 s is inside the approach: the ship has not settled, so the metric is null.
    assert!(v["settling_time_s"].is_null());
}

#[test]
fn simulate_out_writes_summary_and_trajectory() {
    let dir = temp_dir("simulate-out");
    let d = dir.to_str().unwrap();
    let out = detune(&[
        "simulate",
        "--gains",
        "0.0015,8,0.005,0.002,0.4,20",
        "--duration",
        "60",
        "--out",
        d,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("max |rudder|") && text.contains("RMS |y_e| last third"),
        "{text}"
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t_s,x_m,y_m,psi_deg"));
    assert_eq!(csv.lines().count(), 1 + 601, "header + samples k = 0..=600");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(json["J"].as_f64().unwrap() > 0.0);
    // The folder holds the scenario it ran (its --duration included), so the run is repeated
    // from the folder alone, to the same summary.
    let again = detune(&[
        "simulate",
        "--gains",
        "0.0015,8,0.005,0.002,0.4,20",
        "--scenario",
        dir.join("config.toml").to_str().unwrap(),
        "--json",
    ]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let repeated: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(repeated["J"], json["J"]);
    assert_eq!(repeated["duration_s"], 60.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_name_the_flag_and_range() {
    assert_usage_error(&["simulate", "--dt", "0"], &["--dt", "[0.001, 1]"]);
    assert_usage_error(&["simulate", "--dt", "abc"], &["--dt"]);
    assert_usage_error(&["simulate", "--duration", "-5"], &["--duration"]);
    assert_usage_error(&["simulate", "--gains", "1,2,3"], &["--gains", "six"]);
    assert_usage_error(
        &["simulate", "--gains", "0.001,8,0.005,0.5,0.4,20"],
        &["k3", "k4"],
    );
    assert_usage_error(&["simulate", "--gains", "0.001,8,x,0.002,0.4,20"], &["k2"]);
    assert_usage_error(
        &["simulate", "--gains", "0.001,8,-1,0.002,0.4,20"],
        &["k2", "(0, 1e4]"],
    );
    assert_usage_error(
        &["simulate", "--ship", "titanic"],
        &["titanic", "container5446", "kvlcc2"],
    );
    assert_usage_error(
        &["simulate", "--scenario", "nowhere"],
        &["nowhere", "paper-circle"],
    );
    assert_usage_error(
        &["simulate", "--gains", "1,1,1,1,1,1", "--baseline"],
        &["--baseline"],
    );
    assert_usage_error(&["frobnicate"], &["frobnicate"]);
    // NP x seas beyond what a generation's batch holds: refused before the tune writes its
    // folder (before, NP 1 000 000 x 4096 seas grew to the machine's memory and was killed).
    assert_usage_error(
        &[
            "tune",
            "--ensemble",
            "4096",
            "--pop",
            "8193",
            "--out",
            "/nonexistent/run",
        ],
        &[
            "--pop = 8193 is out of range",
            "at most 8192 with 4096 ensemble members",
        ],
    );
    // The same for the voyages one GPU batch holds: every voyage's generation is one batch,
    // voyages x NP lanes (before, 1024 voyages at NP 40 000 were accepted).
    #[cfg(feature = "gpu")]
    assert_usage_error(
        &[
            "adapt",
            "--voyages",
            "1024",
            "--pop",
            "40000",
            "--backend",
            "gpu",
            "--out",
            "/nonexistent/run",
        ],
        &[
            "--pop = 40000 is out of range",
            "at most 32768 with 1024 voyages",
        ],
    );
}

#[test]
fn missing_and_malformed_files_are_clear() {
    let dir = temp_dir("bad-files");
    assert_usage_error(
        &[
            "simulate",
            "--scenario",
            dir.join("absent.toml").to_str().unwrap(),
        ],
        &["absent.toml"],
    );
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let base = "name = \"t\"\n[path]\nkind = \"circle\"\ncenter_m = [2000.0, 2000.0]\nradius_m = 2000.0\ndirection = \"clockwise\"\n";
    let syntax = write("syntax.toml", "name = \n");
    assert_usage_error(&["simulate", "--scenario", &syntax], &["syntax.toml"]);
    let unknown = write(
        "unknown.toml",
        &format!("{base}[wind]\nspeed_ms = 10.0\nfrom_deg = 0.0\ngusts = 3\n"),
    );
    assert_usage_error(&["simulate", "--scenario", &unknown], &["gusts"]);
    let wind = write(
        "wind.toml",
        &format!("{base}[wind]\nspeed_ms = 99.0\nfrom_deg = 0.0\n"),
    );
    assert_usage_error(
        &["simulate", "--scenario", &wind],
        &["wind.speed_ms", "[0, 60]"],
    );
    let unit = write(
        "unit.toml",
        &format!("{base}[waves]\nheight_m = 2.0\nfrequency = {{ value = 0.6, unit = \"rpm\" }}\n"),
    );
    assert_usage_error(&["simulate", "--scenario", &unit], &["rpm"]);
    let radius = write(
        "radius.toml",
        &base.replace("radius_m = 2000.0", "radius_m = 1.0"),
    );
    assert_usage_error(&["simulate", "--scenario", &radius], &["path.radius_m"]);
    let bounds = write(
        "bounds.toml",
        &format!("{base}[controller]\nlower = [5e-4, 1.0, 0.002, 0.06, 0.05, 5.0]\n"),
    );
    assert_usage_error(
        &["simulate", "--scenario", &bounds],
        &["controller.lower[3]"],
    );
    let window = write(
        "window.toml",
        &format!("{base}[cost]\nchatter_window_steps = 0\n"),
    );
    assert_usage_error(
        &["simulate", "--scenario", &window],
        &["cost.chatter_window_steps"],
    );
    // A polyline switches legs at most its shortest switching leg ahead, and only a polyline
    // switches legs at all.
    let ahead = write(
        "ahead.toml",
        "name = \"t\"\n[path]\nkind = \"polyline\"\nwaypoints_m = [[0.0, 0.0], [800.0, 0.0], \
         [800.0, 900.0], [0.0, 900.0]]\nswitch_ahead_m = 800.0\n",
    );
    assert_usage_error(
        &["simulate", "--scenario", &ahead],
        &[
            "path.switch_ahead_m = 800 is out of range",
            "[0, 800) m: less than the shortest leg before the last (path.waypoints_m[0] to [1])",
        ],
    );
    let circle_ahead = write(
        "circle-ahead.toml",
        &format!("{base}switch_ahead_m = 100.0\n"),
    );
    assert_usage_error(
        &["simulate", "--scenario", &circle_ahead],
        &["path.switch_ahead_m is not a field of a circle path"],
    );
    let ship = write("ship.toml", "name = \"x\"\n");
    assert_usage_error(
        &["simulate", "--ship", &ship],
        &["ship.toml", "missing field"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_scenario_file_round_trips_and_runs() {
    let dir = temp_dir("roundtrip");
    let spec = detune::scenario::ScenarioSpec::builtin("paper-circle").unwrap();
    let text = spec.to_toml().unwrap();
    let back =
        detune::scenario::ScenarioSpec::from_toml(&text, std::path::Path::new("x.toml")).unwrap();
    assert_eq!(back, spec);
    let p = dir.join("paper.toml");
    std::fs::write(&p, text).unwrap();
    let a = detune(&[
        "simulate",
        "--scenario",
        p.to_str().unwrap(),
        "--duration",
        "100",
        "--json",
    ]);
    let b = detune(&["simulate", "--duration", "100", "--json"]);
    let ja: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let jb: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(ja["J"], jb["J"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The example files are what `detune show` prints, so the docs cannot drift from the code.
#[test]
fn examples_match_the_presets_and_run() {
    let root = crate::common::repo_root();
    let root = root.as_path();
    for (kind, name, file) in [
        ("ship", "kvlcc2", "examples/kvlcc2.toml"),
        ("ship", "container5446", "examples/container5446.toml"),
        ("scenario", "paper-circle", "examples/paper-circle.toml"),
    ] {
        let shown = detune(&["show", kind, name]);
        assert!(shown.status.success());
        let file_text = std::fs::read_to_string(root.join(file)).unwrap();
        assert_eq!(
            String::from_utf8_lossy(&shown.stdout),
            file_text,
            "{file} is stale: regenerate with detune show {kind} {name}"
        );
    }
    let ship = root.join("examples/kvlcc2.toml");
    let parsed = detune::scenario::load_ship(ship.to_str().unwrap(), None).unwrap();
    assert_eq!(parsed, detune::model::ship::presets::kvlcc2());
    let wp = root.join("examples/waypoints.toml");
    let out = detune(&["simulate", "--scenario", wp.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_usage_error(&["show", "ship", "titanic"], &["titanic"]);
}

/// The adapt and bench flags are range-checked like every other (exit 2, the flag named).
#[test]
fn bad_adapt_and_bench_flags_are_usage_errors() {
    assert_usage_error(&["adapt", "--horizon", "0"], &["--horizon"]);
    assert_usage_error(&["adapt", "--retune-every", "-1"], &["--retune-every"]);
    assert_usage_error(
        &["adapt", "--model-mismatch", "0.9"],
        &["--model-mismatch", "[0, 0.5]"],
    );
    assert_usage_error(&["adapt", "--pop", "2"], &["--pop"]);
    assert_usage_error(&["adapt", "--offline-gains", "1,2"], &["--offline-gains"]);
    assert_usage_error(&["adapt", "--backend", "tpu"], &["tpu"]);
    assert_usage_error(
        &["adapt", "--anchor-departure", "--no-anchor-departure"],
        &["--anchor-departure", "--no-anchor-departure"],
    );
    assert_usage_error(&["bench", "--pop", "0"], &["--pop"]);
    assert_usage_error(&["bench", "--backend", "tpu"], &["tpu"]);
}

/// Every fixed-length array in a scenario file has exactly its length: one element too many
/// (a number, a string or `nan`) or too few is exit 2 naming the field and the length it needs,
/// never silently cut.
#[test]
fn arrays_have_exactly_their_length() {
    let dir = temp_dir("array-lengths");
    let base = detune(&["show", "scenario", "paper-circle"]);
    let base = String::from_utf8(base.stdout).unwrap();
    let cases = [
        (
            "baseline_gains = [",
            "baseline_gains = [1.0, ",
            "baseline_gains",
            6,
        ),
        ("lower = [", "lower = [\"x\", ", "lower", 6),
        ("upper = [", "upper = [nan, ", "upper", 6),
        ("lambda = [", "lambda = [0.5, ", "lambda", 5),
        (
            "coefficients = [",
            "coefficients = [0.5, ",
            "coefficients",
            3,
        ),
    ];
    for (i, (find, replace, field, n)) in cases.iter().enumerate() {
        assert!(base.contains(find), "{find} not in the scenario");
        let file = dir.join(format!("s{i}.toml"));
        std::fs::write(&file, base.replacen(find, replace, 1)).unwrap();
        let out = detune(&["simulate", "--scenario", file.to_str().unwrap()]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{field}: {e}");
        assert!(
            e.contains(field) && e.contains(&n.to_string()),
            "{field}: {e}"
        );
    }
    let ensemble = dir.join("ensemble.toml");
    std::fs::write(
        &ensemble,
        format!("{base}\n[ensemble]\nmembers = 2\nwind_speed_ms = [10.0, 20.0, 30.0]\n"),
    )
    .unwrap();
    let out = detune(&["simulate", "--scenario", ensemble.to_str().unwrap()]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("wind_speed_ms") && e.contains('2'), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Checked before any work: ensemble flags without an ensemble are an error, not ignored, and
/// an input file larger than any scenario or ship (here an endless one) is refused at once.
#[test]
fn inputs_are_checked_before_work() {
    for flags in [
        &["--ensemble-statistic", "worst"][..],
        &["--ensemble-seed", "3"][..],
        &["--out-of-sample", "40"][..],
    ] {
        let mut args = vec!["tune", "--print-config"];
        args.extend(flags);
        let out = detune(&args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {e}");
        assert!(
            e.contains(flags[0]) && e.contains("--ensemble"),
            "{flags:?}: {e}"
        );
    }
    for flag in ["--scenario", "--ship"] {
        let out = detune(&["simulate", flag, "/dev/zero"]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag}: {e}");
        assert!(e.contains("/dev/zero") && e.contains("MiB"), "{flag}: {e}");
    }
}

/// One rule for t_D and short runs: a run shorter than `cost.track_bound_after_s`, from a file
/// or from `--duration`, applies the track bound from its end, and says so in a note naming
/// the field.
#[test]
fn a_short_run_moves_t_d_with_a_note() {
    let dir = temp_dir("short-run");
    let base = String::from_utf8(detune(&["show", "scenario", "paper-circle"]).stdout).unwrap();
    let file = dir.join("short.toml");
    std::fs::write(
        &file,
        base.replace("duration_s = 1500.0", "duration_s = 100.0"),
    )
    .unwrap();
    for args in [
        vec!["simulate", "--scenario", file.to_str().unwrap()],
        vec!["simulate", "--duration", "100"],
    ] {
        let out = detune(&args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {e}");
        assert!(
            e.contains("note") && e.contains("cost.track_bound_after_s"),
            "{args:?}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// One validation for every backend: gains or DE bounds beyond what f32 holds are refused up
/// front with exit 2 naming the value and its range, instead of turning into infinities
/// mid-run on the f32 backends. They are beyond the controller's gain ceiling too, so the one
/// range that refuses them is the same on every backend.
#[test]
fn f32_backends_refuse_values_beyond_f32() {
    let huge = "0.0015,8,0.005,0.002,0.4,1e39";
    for backend in ["cpu-f32", "cpu"] {
        let out = detune(&[
            "simulate",
            "--backend",
            backend,
            "--gains",
            huge,
            "--duration",
            "20",
        ]);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{backend}: {e}");
        assert!(
            e.contains("--gains[5]") && e.contains("1e4"),
            "{backend}: {e}"
        );
    }

    let dir = temp_dir("f32-bounds");
    let base = String::from_utf8(detune(&["show", "scenario", "paper-circle"]).stdout).unwrap();
    let file = dir.join("wide.toml");
    std::fs::write(
        &file,
        base.replace(
            "upper = [0.005, 15.0, 0.01, 0.02, 1.0, 200.0]",
            "upper = [0.005, 15.0, 0.01, 0.02, 1.0, 1e300]",
        ),
    )
    .unwrap();
    assert!(std::fs::read_to_string(&file).unwrap().contains("1e300"));
    let out = detune(&[
        "tune",
        "--scenario",
        file.to_str().unwrap(),
        "--backend",
        "cpu-f32",
        "--duration",
        "20",
        "--generations",
        "1",
        "--pop",
        "4",
        "--no-plots",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(
        e.contains("controller.upper[5]") && e.contains("1e4"),
        "{e}"
    );
    assert!(!dir.join("run").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Messages name the field the user wrote: a `[de]` or `[ensemble]` value from a file by its
/// file field, `--offline-generations` by itself, and a bad `simulation.dt_s` or
/// `steering.max_angle_deg` by itself rather than a field checked against it.
#[test]
fn messages_name_the_field_the_user_wrote() {
    let dir = temp_dir("named-fields");
    let base =
        String::from_utf8(detune(&["show", "scenario", "paper-circle-changing"]).stdout).unwrap();
    let cases: [(&str, String, &[&str], &str); 5] = [
        (
            "de",
            format!("{base}\n[de]\npop = 2\n"),
            &["tune", "--print-config"],
            "de.pop",
        ),
        (
            "ensemble",
            format!("{base}\n[ensemble]\nmembers = 4097\n"),
            &["tune", "--print-config"],
            "ensemble.members",
        ),
        (
            "dt",
            base.replace("dt_s = 0.1", "dt_s = nan"),
            &["simulate"],
            "simulation.dt_s",
        ),
        (
            "angle",
            base.replace("max_angle_deg = 35.0", "max_angle_deg = -1.0"),
            &["simulate"],
            "steering.max_angle_deg",
        ),
        (
            "offline",
            base.clone(),
            &["adapt", "--offline-generations", "0"],
            "--offline-generations",
        ),
    ];
    for (name, text, cmd, field) in cases {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, text).unwrap();
        let mut args = cmd.to_vec();
        args.extend(["--scenario", file.to_str().unwrap()]);
        let out = detune(&args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {e}");
        assert!(e.starts_with(&format!("error: {field}")), "{name}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `compare` prints the paper's side-by-side table and writes the run folder; `maneuver
/// turning` (both ways) and `zigzag` print their measures as JSON and write their time series
/// with `--out`.
#[test]
fn compare_and_maneuvers_run_from_the_command_line() {
    let dir = temp_dir("compare-maneuver");
    let run = dir.join("compare");
    let out = detune(&[
        "compare",
        "--duration",
        "60",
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
    let table = String::from_utf8_lossy(&out.stdout);
    crate::common::assert_exit(&out, 0);
    assert!(
        table.contains("ISMC (baseline)") && table.contains("DE-ISMC"),
        "{table}"
    );
    for f in [
        "summary.json",
        "history.csv",
        "trajectory.csv",
        "config.toml",
        "checkpoint.json",
    ] {
        assert!(run.join(f).is_file(), "{f}");
    }
    for rudder in ["35", "-35"] {
        let out = detune(&["maneuver", "turning", "--rudder", rudder, "--json"]);
        let v = crate::common::json_stdout(&out);
        let td = v["tactical_diameter_m"]
            .as_f64()
            .expect("tactical diameter");
        assert!(td > 0.0 && td.is_finite(), "{v}");
        let turned = v["final_heading_change_deg"].as_f64().unwrap();
        assert!(
            turned > 360.0,
            "a full turn (the heading change's magnitude): {v}"
        );
    }
    let zig = dir.join("zigzag");
    let out = detune(&[
        "maneuver",
        "zigzag",
        "--angle",
        "10",
        "--json",
        "--out",
        zig.to_str().unwrap(),
    ]);
    let v = crate::common::json_stdout(&out);
    let overshoot = v["first_overshoot_deg"].as_f64().expect("first overshoot");
    assert!(overshoot > 0.0 && overshoot < 20.0, "{v}");
    assert!(zig.join("maneuver.csv").is_file() && zig.join("maneuver.json").is_file());
    assert!(!zig.join("ship.toml").exists(), "a preset needs no copy");
    // A ship from a file is kept beside the result, so the folder alone repeats the trial.
    let shown = detune(&["show", "ship", "kvlcc2"]);
    let ship = dir.join("my-tanker.toml");
    std::fs::write(&ship, &shown.stdout).unwrap();
    let own = dir.join("own-ship");
    let trial = |ship: &std::path::Path, out: Option<&std::path::Path>| {
        let mut args = vec![
            "maneuver",
            "zigzag",
            "--json",
            "--ship",
            ship.to_str().unwrap(),
        ];
        if let Some(out) = out {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        crate::common::json_stdout(&detune(&args))
    };
    let first = trial(&ship, Some(&own));
    std::fs::remove_file(&ship).unwrap();
    assert_eq!(trial(&own.join("ship.toml"), None), first);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A whole-number flag given a negative, fractional or too large value is refused naming the
/// flag and what it takes (clap alone took `-3` for an unknown flag).
#[test]
fn whole_number_flags_say_what_they_take() {
    for (args, what) in [
        (&["tune", "--pop", "-3"][..], "--pop"),
        (&["tune", "--generations", "1.5"][..], "--generations"),
        (&["adapt", "--voyages", "-1"][..], "--voyages"),
        (&["tune", "--threads", "two"][..], "--threads"),
    ] {
        assert_usage_error(args, &[what, "expected a whole number ≥ 0"]);
    }
    assert_usage_error(
        &["tune", "--seed", "18446744073709551616"],
        &["--seed", "at most 18446744073709551615"],
    );
}

/// The manoeuvres run with nothing but their name: the IMO turning test (35 deg to starboard)
/// and the 10/10 zig-zag, the same runs as with those values given.
#[test]
fn the_manoeuvres_default_to_the_imo_tests() {
    for (bare, given) in [
        (["maneuver", "turning"], ["--rudder", "35"]),
        (["maneuver", "zigzag"], ["--angle", "10"]),
    ] {
        let defaulted = crate::common::json_stdout(&detune(&[bare[0], bare[1], "--json"]));
        let explicit =
            crate::common::json_stdout(&detune(&[bare[0], bare[1], given[0], given[1], "--json"]));
        assert_eq!(defaulted, explicit, "{}", bare[1]);
        assert_eq!(defaulted["rudder_deg"].as_f64(), given[1].parse().ok());
    }
}

/// The default build has no MPI: `--mpi` is refused before any work and says how to get it.
#[test]
#[cfg(not(feature = "mpi"))]
fn mpi_without_the_feature_says_how_to_build_it() {
    let dir = temp_dir("no-mpi");
    let out = dir.join("run");
    let out = out.to_str().unwrap();
    assert_usage_error(
        &["tune", "--mpi", "--duration", "100", "--out", out],
        &["--mpi", "--features mpi"],
    );
    assert_usage_error(
        &["bench", "--mpi", "--pop", "64"],
        &["--mpi", "--features mpi"],
    );
    assert!(!dir.join("run").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ctrl-C during `bench` ends the measuring after the row in flight: the rows measured before
/// it are printed (here as JSON, `interrupted` true) and the exit code is 130, so minutes of
/// measuring are not lost to one keystroke.
#[test]
fn an_interrupted_bench_prints_the_rows_it_measured() {
    // Four CPU rows of NP 64 over 600 s, one timed generation each: well over a second in all
    // even in a release build, so the signal lands after the first row and before the last.
    let child = std::process::Command::new(crate::common::detune_bin())
        .args([
            "bench",
            "--backend",
            "cpu",
            "--pop",
            "64,65,66,67",
            "--duration",
            "600",
            "--reps",
            "1",
            "--threads",
            "1",
            "--ensemble",
            "none",
            "--json",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start detune");
    let (progress, out) = crate::signal_at_line::signal_at_line(
        child,
        |line| line.starts_with("cpu-f64 NP 64 "),
        |child| crate::common::send_signal(child, "INT"),
    );
    assert_eq!(out.status.code(), Some(130), "{progress:?}");
    assert!(
        progress.iter().any(|l| l.contains("interrupted (SIGINT)")),
        "{progress:?}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("the JSON report");
    assert_eq!(v["interrupted"], true, "{v}");
    let rows = v["rows"].as_array().expect("rows");
    assert!(!rows.is_empty() && rows.len() < 4, "{} rows", rows.len());
    assert_eq!(rows[0]["pop"], 64);
    assert!(rows
        .iter()
        .all(|r| r["instance_steps_per_s"].as_f64().unwrap() > 0.0));
    // A stopped bench does not measure its ceiling again, and does not claim to have.
    let kernel = v["ceiling"]["kernel"].as_str().unwrap();
    assert!(!kernel.contains("after the rows"), "{kernel}");
}

/// A closed stderr (`detune tune 2>&1 | head -2`) ends no run: the progress lines that cannot
/// be written are dropped, and the run finishes and writes its folder.
#[test]
fn a_closed_stderr_does_not_stop_a_run() {
    use std::io::{BufRead, BufReader};
    let dir = temp_dir("closed-stderr");
    let run = dir.join("run");
    let mut child = std::process::Command::new(crate::common::detune_bin())
        .args([
            "tune",
            "--backend",
            "cpu",
            "--pop",
            "8",
            "--generations",
            "5",
            "--duration",
            "60",
            "--no-plots",
            "--out",
            run.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start detune");
    let mut first = String::new();
    BufReader::new(child.stderr.take().expect("stderr"))
        .read_line(&mut first)
        .expect("a first line");
    // The reader is gone: every later write to stderr meets a closed pipe.
    let status = child.wait().expect("wait for detune");
    assert_eq!(status.code(), Some(0), "after {first:?}");
    assert!(run.join("summary.json").is_file() && run.join("history.csv").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}
