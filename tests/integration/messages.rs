//! Messages name the field the user wrote, in the units they wrote it: fields inside `[path]`
//! by their own name, a wave frequency in hertz with its conversion, the manoeuvres' speed by
//! the flag or ship field that set it, `bench --duration` by its flag before any work.

use crate::common::{assert_refused_naming, detune, temp_dir};

/// A scenario file from a built-in, with `from` replaced by `to` (which must occur).
fn edited(dir: &std::path::Path, name: &str, builtin: &str, from: &str, to: &str) -> String {
    let base = String::from_utf8(detune(&["show", "scenario", builtin]).stdout).unwrap();
    assert!(base.contains(from), "{builtin} has no {from:?}");
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, base.replace(from, to)).unwrap();
    file.to_str().unwrap().to_string()
}

/// Inside `[path]`, a bad direction, a missing radius, a field of another kind of path and an
/// unknown kind are named by their field; a malformed waypoint is shown on its own line.
#[test]
fn path_errors_name_the_field() {
    let dir = temp_dir("path-fields");
    let circle = "kind = \"circle\"\ncenter_m = [2000.0, 2000.0]\nradius_m = 2000.0\ndirection = \"clockwise\"\n";
    let cases: [(&str, String, &[&str]); 5] = [
        (
            "direction",
            circle.replace("\"clockwise\"", "\"up\""),
            &["path.direction", "clockwise"],
        ),
        (
            "missing",
            circle.replace("radius_m = 2000.0\n", ""),
            &["path.radius_m", "circle"],
        ),
        (
            "foreign",
            format!("{circle}heading_deg = 10.0\n"),
            &["path.heading_deg", "circle"],
        ),
        (
            "waypoint",
            "kind = \"polyline\"\nwaypoints_m = [[0.0, 0.0], [3000.0]]\n".into(),
            &[
                "waypoints_m = [[0.0, 0.0], [3000.0]]",
                "element 1 needs exactly 2",
            ],
        ),
        (
            "kind",
            circle.replace("\"circle\"", "\"spiral\""),
            &["path.kind", "polyline"],
        ),
    ];
    for (name, path, needles) in cases {
        let file = edited(&dir, name, "paper-circle", circle, &path);
        let out = detune(&["simulate", "--scenario", &file]);
        assert_refused_naming(&out, name, needles);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A wave frequency in hertz is shown as written, with its angular value, and never by an
/// internal name.
#[test]
fn a_wave_frequency_is_shown_in_its_unit() {
    let dir = temp_dir("wave-frequency");
    let file = edited(
        &dir,
        "hz",
        "paper-circle",
        "value = 0.6\nunit = \"rad/s\"",
        "value = 1.0\nunit = \"Hz\"",
    );
    let out = detune(&["simulate", "--scenario", &file]);
    assert_refused_naming(&out, "Hz", &["waves.frequency = 1 Hz", "6.283"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("Hertz") && !stderr.contains("RadPerSecond"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The manoeuvres' speed is named by what set it: `--speed-kn` when given, the ship's
/// `trial_speed_kn` otherwise; advice names only flags that exist.
#[test]
fn maneuver_settings_are_named_as_given() {
    let out = detune(&[
        "maneuver",
        "turning",
        "--rudder",
        "35",
        "--speed-kn",
        "1e308",
    ]);
    assert_refused_naming(&out, "--speed-kn", &["--speed-kn = 1e308"]);
    let out = detune(&["maneuver", "zigzag", "--angle", "10", "--rudder-rate", "0"]);
    assert_refused_naming(&out, "--rudder-rate", &["--rudder-rate = 0"]);
    let out = detune(&["maneuver", "turning", "--rudder", "35", "--dt", "5"]);
    assert_refused_naming(&out, "--dt", &["--dt = 5"]);
    let dir = temp_dir("maneuver-names");
    let text = String::from_utf8(detune(&["show", "ship", "kvlcc2"]).stdout).unwrap();
    let ship = dir.join("slow.toml");
    std::fs::write(
        &ship,
        text.replace("trial_speed_kn = 15.5", "trial_speed_kn = 1e308"),
    )
    .unwrap();
    let out = detune(&[
        "maneuver",
        "turning",
        "--rudder",
        "35",
        "--ship",
        ship.to_str().unwrap(),
    ]);
    assert_refused_naming(&out, "trial speed", &["ship.trial_speed_kn = 1e308"]);
    let out = detune(&[
        "maneuver",
        "turning",
        "--rudder",
        "35",
        "--dt",
        "0.001",
        "--speed-kn",
        "1",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--dt") && !stderr.contains("turning."),
        "advice names a field no one can set: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `bench --duration` out of range is named by its flag, with the flag's range, at once.
#[test]
fn bench_flags_are_checked_before_measuring() {
    let started = std::time::Instant::now();
    let out = detune(&["bench", "--duration", "9"]);
    assert_refused_naming(
        &out,
        "bench --duration",
        &["--duration = 9", "[10, 100000]"],
    );
    assert!(
        started.elapsed() < std::time::Duration::from_secs(3),
        "the check came after {:?} of work",
        started.elapsed()
    );
}

/// `simulate` and `adapt` do not read the file's `[de]` table but check it as `tune` would,
/// naming the file's field (`adapt` before its run folder exists).
#[test]
fn simulate_and_adapt_check_the_files_de_table() {
    let dir = temp_dir("simulate-de");
    let base = String::from_utf8(detune(&["show", "scenario", "paper-circle"]).stdout).unwrap();
    let file = dir.join("de.toml");
    std::fs::write(&file, format!("{base}\n[de]\npop = 2\n")).unwrap();
    let out = detune(&["simulate", "--scenario", file.to_str().unwrap()]);
    assert_refused_naming(&out, "[de] pop", &["de.pop = 2"]);
    let run = dir.join("adapt");
    let out = detune(&[
        "adapt",
        "--scenario",
        file.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_refused_naming(&out, "adapt's [de] pop", &["de.pop = 2"]);
    assert!(!run.exists(), "the refused adapt left its folder");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A file that cannot be read is named once with the system's reason, which is not printed a
/// second time as a cause.
#[test]
fn a_missing_file_is_named_once_with_its_reason() {
    let dir = temp_dir("missing-file");
    let missing = dir.join("no-such-ship.toml");
    let out = detune(&["simulate", "--ship", missing.to_str().unwrap()]);
    assert_refused_naming(&out, "missing ship", &["cannot read", "no-such-ship.toml"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("No such file").count(), 1, "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
