//! Absurd physics is refused by name, and a run that diverges is a runaway with its step, never
//! a NaN in a file: ship fields outside their stated ranges (docs/ship-file.md), a propeller
//! rate that makes the advance ratio infinite, gains beyond the controller's ceiling, a
//! controller whose surfaces blow up, and a ship with no self-propulsion rate.

use crate::common::{assert_refused_naming, detune, json_stdout, temp_dir};

/// A kvlcc2 ship file with one `field = value` line replaced.
fn ship_with(dir: &std::path::Path, field: &str, value: &str) -> std::path::PathBuf {
    let text = String::from_utf8(detune(&["show", "ship", "kvlcc2"]).stdout).unwrap();
    let prefix = format!("{field} = ");
    assert!(
        text.lines().any(|l| l.starts_with(&prefix)),
        "kvlcc2 has no field {field}"
    );
    let edited: String = text
        .lines()
        .map(|l| {
            if l.starts_with(&prefix) {
                format!("{prefix}{value}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let path = dir.join(format!("{field}.toml"));
    std::fs::write(&path, edited).unwrap();
    path
}

/// Every ship field has a range: a hull derivative 10× beyond the reference hulls, a length
/// beyond 500 m, a displacement inconsistent with the hull's box, a rudder area beyond the hull
/// are exit 2 naming the field, for closed-loop runs and for the manoeuvres alike. Huge
/// numbers are printed in short form.
#[test]
fn absurd_ship_fields_are_refused_by_name() {
    let dir = temp_dir("absurd-ship");
    let cases = [
        ("y_v", "1e308", "1e308"),
        ("n_r", "-40.0", "-40"),
        ("lpp", "5000.0", "5000"),
        ("displacement", "1.0", "1"),
        ("rudder_area", "1e9", "1000000000"),
        ("rho", "1e-300", "1e-300"),
    ];
    for (field, value, shown) in cases {
        let ship = ship_with(&dir, field, value);
        let ship = ship.to_str().unwrap();
        let named = format!("ship.{field} = {shown}");
        let out = detune(&["simulate", "--ship", ship, "--duration", "20"]);
        assert_refused_naming(&out, &format!("simulate {field}"), &[&named]);
        let out = detune(&["maneuver", "turning", "--rudder", "35", "--ship", ship]);
        assert_refused_naming(&out, &format!("maneuver {field}"), &[&named]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A propeller rate so small that the advance ratio overflows is refused by its field.
#[test]
fn a_vanishing_propeller_rate_is_refused() {
    let dir = temp_dir("tiny-rps");
    let base = String::from_utf8(detune(&["show", "scenario", "paper-circle"]).stdout).unwrap();
    let file = dir.join("rps.toml");
    std::fs::write(
        &file,
        base.replace("[propeller]\n", "[propeller]\nrps = 1e-300\n"),
    )
    .unwrap();
    let out = detune(&["simulate", "--scenario", file.to_str().unwrap()]);
    assert_refused_naming(&out, "rps", &["propeller.rps = 1e-300"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Gains beyond the controller's ceiling are refused up front, by flag and in short form.
#[test]
fn gains_beyond_the_ceiling_are_refused() {
    let out = detune(&["simulate", "--gains", "1e308,8,0.005,0.002,0.4,20"]);
    assert_refused_naming(&out, "--gains", &["--gains", "1e308"]);
}

/// Gains inside the ceiling whose surfaces blow up at once (k2 = k3 = k4 = 1e4 make σ4 about
/// 1e8): the run is a runaway at a named step, on the f64 and f32 paths at the same step (the
/// GPU's is checked in `gpu::robustness`), and no file holds a NaN or an infinity.
#[test]
fn a_diverging_controller_is_a_named_runaway_without_nan() {
    let dir = temp_dir("diverging-controller");
    let mut steps = Vec::new();
    for backend in ["cpu", "cpu-f32"] {
        let run = dir.join(backend);
        let out = detune(&[
            "simulate",
            "--gains",
            "0.0015,8,10000,10000,10000,20",
            "--duration",
            "60",
            "--backend",
            backend,
            "--no-plots",
            "--json",
            "--out",
            run.to_str().unwrap(),
        ]);
        let v = json_stdout(&out);
        assert_eq!(v["runaway"], true, "{backend}: {v}");
        let run_steps = v["steps_run"].as_u64().unwrap();
        assert!(run_steps < 600, "{backend}: ran {run_steps} of 600 steps");
        let table = String::from_utf8_lossy(
            &detune(&[
                "simulate",
                "--gains",
                "0.0015,8,10000,10000,10000,20",
                "--duration",
                "60",
            ])
            .stdout,
        )
        .to_string();
        assert!(
            table.contains(&format!("ran away in step {}", run_steps + 1)),
            "{table}"
        );
        steps.push(run_steps);
        for file in ["trajectory.csv", "summary.json"] {
            let text = std::fs::read_to_string(run.join(file)).unwrap();
            let lower = text.to_lowercase();
            assert!(
                !lower.contains("nan") && !lower.contains("inf"),
                "{backend}: {file} holds a NaN or an infinity"
            );
        }
    }
    assert!(
        steps.windows(2).all(|w| w[0] == w[1]),
        "the runaway step differs between backends: {steps:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A ship whose propeller cannot push it to the approach speed names the ship fields the
/// self-propulsion rate depends on and how to give the rate: `[propeller] rps` in a scenario,
/// `--rps` for a manoeuvre (which then uses it).
#[test]
fn no_self_propulsion_rate_names_the_fields_and_the_way_out() {
    let dir = temp_dir("no-self-propulsion");
    let ship = ship_with(&dir, "kt0", "0.0001");
    let ship = ship.to_str().unwrap();
    let out = detune(&["simulate", "--ship", ship, "--duration", "20"]);
    assert_refused_naming(
        &out,
        "simulate",
        &["ship.kt0", "ship.r0_nd", "propeller.rps"],
    );
    let out = detune(&["maneuver", "turning", "--rudder", "35", "--ship", ship]);
    assert_refused_naming(&out, "maneuver", &["ship.kt0", "--rps"]);
    let out = detune(&[
        "maneuver", "turning", "--rudder", "35", "--rps", "1.5", "--json",
    ]);
    assert_eq!(
        json_stdout(&out)["propeller_rps"],
        1.5,
        "--rps is the rate used"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
