//! Online re-tuning: exact snapshots across sea changes, the horizon cost, and reproducibility.

use std::ops::ControlFlow;

use detune::eval::HorizonEvaluator;
use detune::eval::{Counted, Evaluator};
use detune::experiment::adapt::{adapt, AdaptSettings};
use detune::sim::voyage::Voyage;
use detune::sim::{NoSink, Run, Trajectory};

use crate::common::builtin;

/// A voyage whose sea changes at 800 s, snapshotted (cloned) before the change and continued,
/// ends bit-identical to the uninterrupted voyage.
#[test]
fn snapshots_are_exact_across_a_sea_change() {
    let sc = builtin("paper-circle-changing", None);
    let voyage = Voyage::<f64>::new(&sc).unwrap();
    assert!(voyage.changes());
    let g = sc.spec.controller.baseline_gains;
    let whole = voyage.simulate(&g, &mut NoSink);
    let p = voyage.first();
    let mut run = Run::start(p);
    voyage.advance(&mut run, &g, 7_321, &mut NoSink);
    let mut resumed = run.clone();
    drop(run);
    voyage.advance(&mut resumed, &g, usize::MAX, &mut NoSink);
    assert_eq!(resumed.summary(p), whole);
    // The change matters: the same gains on the unchanged sea score differently.
    let calm_after = Voyage::<f64>::new(&builtin("paper-circle", None))
        .unwrap()
        .simulate(&g, &mut NoSink);
    assert_ne!(calm_after.j, whole.j);
}

/// The horizon cost of a candidate from a snapshot at step s is the mean of the per-step cost
/// terms over steps s+1..s+H of the same run, with the chattering window carried over.
#[test]
fn horizon_cost_is_the_mean_over_the_horizon() {
    let sc = builtin("paper-circle", Some(900.0));
    let voyage = Voyage::<f64>::new(&sc).unwrap();
    let p = voyage.first();
    let g = sc.spec.controller.baseline_gains;
    let mut traj = Trajectory::default();
    voyage.simulate(&g, &mut traj);
    let (s0, h) = (5_000, 2_000);
    let mut run = Run::start(p);
    voyage.advance(&mut run, &g, s0, &mut NoSink);
    let mut eval = HorizonEvaluator::<f64>::new(p.clone(), &run, h, 1).unwrap();
    let mut counted = Counted::new(&mut eval as &mut dyn Evaluator);
    let got = counted.evaluate(g.as_genome()).unwrap()[0];

    let l = sc.spec.cost.lambda;
    let m_bar = sc.spec.cost.chatter_target_deg;
    let delta_max = sc.spec.steering.max_angle_deg;
    let mut sum = 0.0;
    for row in &traj.rows[s0 + 1..=s0 + h] {
        let chatter = ((row.chatter_deg - m_bar) / m_bar).max(0.0);
        sum += l[0] * row.y_e.powi(2)
            + l[1] * row.phi_e_deg.to_radians().powi(2)
            + l[2] * chatter * chatter
            + l[3] * row.r_degs.to_radians().powi(2)
            + l[4] * (row.delta_deg / delta_max).powi(2);
    }
    let want = sum / h as f64;
    assert!(
        (got.j - want).abs() <= 1e-9 * want,
        "horizon J {} vs {}",
        got.j,
        want
    );
    assert!(got.feasible);
    assert_eq!(got.steps_run, h);
}

/// A 900 s voyage whose sea changes, re-tuned every 300 s (three re-tunes) by NP 6 x 2
/// generations over 60 s with a 10 % model error, on `threads` threads.
fn three_retunes(threads: usize) -> (detune::scenario::Scenario, AdaptSettings) {
    let sc = builtin("paper-circle-changing", Some(900.0));
    let settings = AdaptSettings {
        retune_every_s: 300.0,
        horizon_s: 60.0,
        de: detune::de::DeSettings {
            pop: 6,
            generations: 2,
            ..Default::default()
        },
        model_mismatch: 0.1,
        threads,
        // `adapt` alone has no departure-tuned gains to anchor.
        anchor_departure: false,
        ..Default::default()
    };
    (sc, settings)
}

/// Same seed, same re-tunes and the same closed loop; gains stay in the box, and the applied
/// gains change at the re-tune times.
#[test]
fn adapt_is_reproducible_and_applies_its_gains() {
    let (sc, settings) = three_retunes(2);
    let a = adapt(&sc, &settings, None, |_| ControlFlow::Continue(())).unwrap();
    let b = adapt(&sc, &settings, None, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(a.retunes.len(), 3);
    assert_eq!(a.summary, b.summary);
    for (x, y) in a.retunes.iter().zip(&b.retunes) {
        assert_eq!(x.gains, y.gains);
    }
    let c = &sc.spec.controller;
    for r in &a.retunes {
        for i in 0..6 {
            assert!(r.gains[i] >= c.lower[i] && r.gains[i] <= c.upper[i]);
        }
        assert!(r.gains[3] <= r.gains[4]);
        // Samples after the re-tune carry its gains.
        let row = a
            .trajectory
            .rows
            .iter()
            .find(|row| row.t > r.t_s + 1e-9)
            .unwrap();
        assert_eq!(row.gains, r.gains);
    }
    assert!(AdaptSettings {
        horizon_s: 0.01,
        ..settings.clone()
    }
    .validate(&sc)
    .is_err());
    assert!(AdaptSettings {
        model_mismatch: 0.9,
        ..settings
    }
    .validate(&sc)
    .is_err());
}

/// A progress hook that asks to stop ends the voyage at the next re-tune boundary: the re-tune
/// it was shown flies its interval, the voyage so far equals the whole voyage's start, and the
/// stop is this run's alone (no process-wide request is left behind).
#[test]
fn a_progress_hook_stops_the_voyage_at_the_next_retune() {
    let (sc, settings) = three_retunes(1);
    let whole = adapt(&sc, &settings, None, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(whole.interrupted_at_s, None);
    let mut shown = 0;
    let stopped = adapt(&sc, &settings, None, |_| {
        shown += 1;
        if shown == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert!(!detune::numerics::cancel::requested());
    assert_eq!(shown, 2);
    assert_eq!(stopped.retunes.len(), 2);
    assert_eq!(stopped.interrupted_at_s, Some(600.0));
    for (a, b) in stopped.retunes.iter().zip(&whole.retunes) {
        assert_eq!(a.gains, b.gains);
    }
    let last = stopped.trajectory.rows.last().unwrap();
    assert!((last.t - 600.0).abs() < 0.1 + 1e-9, "{}", last.t);
    let sailed = stopped.trajectory.rows.len();
    assert_eq!(stopped.trajectory.rows[..], whole.trajectory.rows[..sailed]);
}

/// The optimiser's `f64` model and snapshot reach an `f32` backend rounded exactly as the `f32`
/// path rounds (`Real::from_f64`): the `f64` parameters of every built-in sea, kvlcc2 and a
/// polyline cast to `f32` are bit for bit the parameters built in `f32`, and a cast snapshot
/// holds the rounded `f64` values.
#[test]
fn f64_models_and_snapshots_cast_to_f32_as_the_f32_path_builds_them() {
    use detune::model::path::PathSpec;
    use detune::scenario::{Scenario, ScenarioSpec};
    use detune::sim::SimParams;
    let mut scenarios: Vec<Scenario> = detune::scenario::BUILTIN_SCENARIOS
        .iter()
        .map(|name| builtin(name, None))
        .collect();
    let mut spec = ScenarioSpec::builtin("paper-circle").unwrap();
    spec.ship = "kvlcc2".into();
    spec.path = PathSpec::Polyline {
        waypoints_m: vec![[0.0, 200.0], [700.0, 450.0], [1400.0, 200.0]],
        switch_ahead_m: 120.0,
    };
    scenarios.push(Scenario::resolve(spec, None, None).unwrap());
    for sc in &scenarios {
        let direct = SimParams::<f32>::new(sc).unwrap();
        let cast = SimParams::<f64>::new(sc).unwrap().cast::<f32>();
        assert_eq!(cast, direct, "{}", sc.spec.name);
    }
    let sc = &scenarios[0];
    let p = SimParams::<f64>::new(sc).unwrap();
    let mut run = Run::start(&p);
    run.advance(&p, &sc.spec.controller.baseline_gains, 3_017, &mut NoSink);
    let r32 = run.cast::<f32>();
    let s = &run.state;
    let f = <f32 as detune::numerics::real::Real>::from_f64;
    assert_eq!(
        [r32.state.x, r32.state.psi, r32.state.delta, r32.state.integ],
        [f(s.x), f(s.psi), f(s.delta), f(s.integ)]
    );
    assert_eq!((r32.step, r32.leg), (run.step, run.leg));
    assert_eq!(r32.cost.chatter_measure(), f(run.cost.chatter_measure()));
}

/// The CPU horizon evaluator in f32 scores a snapshot's horizon like the f64 reference (J to
/// f32 precision), and `retarget` points an evaluator built for the scenario's start at the
/// snapshot exactly as a new evaluator would be.
#[test]
fn cpu_horizons_retarget_and_agree_across_precisions() {
    use detune::eval::Horizon;
    let sc = builtin("paper-circle", Some(900.0));
    let p = detune::sim::SimParams::<f64>::new(&sc).unwrap();
    let g = sc.spec.controller.baseline_gains;
    let mut run = Run::start(&p);
    run.advance(&p, &g, 4_000, &mut NoSink);
    let h = 1_500;
    let mut f64_new = HorizonEvaluator::<f64>::new(p.clone(), &run, h, 1).unwrap();
    let mut f64_re = HorizonEvaluator::<f64>::for_scenario(&sc, 1).unwrap();
    f64_re.retarget(&p, &run, h).unwrap();
    let mut f32_re = HorizonEvaluator::<f32>::for_scenario(&sc, 1).unwrap();
    f32_re.retarget(&p, &run, h).unwrap();
    assert!(f32_re.describe().starts_with("cpu-f32 horizon"));
    let score = |e: &mut dyn Evaluator| Counted::new(e).evaluate(g.as_genome()).unwrap()[0];
    let (a, b, c) = (score(&mut f64_new), score(&mut f64_re), score(&mut f32_re));
    assert_eq!(a, b);
    assert_eq!(c.steps_run, h);
    assert!(c.feasible == a.feasible);
    assert!((c.j - a.j).abs() <= 1e-3 * a.j, "f32 {} f64 {}", c.j, a.j);
}

/// `detune adapt --backend BACKEND --json` on a short voyage (200 s, two re-tunes of NP 6 × 2
/// generations over 60 s, the baseline as the departure and oracle gains): its output and run
/// folder.
pub(crate) fn short_adapt(backend: &str) -> (std::process::Output, std::path::PathBuf) {
    short_adapt_with(backend, &[])
}

/// The short voyage of the CLI tests: 200 s, two re-tunes of NP 6 × 2 generations over 60 s,
/// on 2 threads.
pub(crate) const SHORT_VOYAGE: [&str; 14] = [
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
    "--threads",
    "2",
];

/// The scenario's baseline gains as the text of `--departure-gains` or `--offline-gains`.
pub(crate) fn baseline_gains_flag() -> String {
    detune::scenario::ControllerSpec::default()
        .baseline_gains
        .map(|g| format!("{g:e}"))
        .join(",")
}

/// [`short_adapt`] with `extra` flags.
pub(crate) fn short_adapt_with(
    backend: &str,
    extra: &[&str],
) -> (std::process::Output, std::path::PathBuf) {
    let dir = crate::common::temp_dir(&format!("adapt-{backend}-{}", extra.join("")));
    let baseline = baseline_gains_flag();
    let mut args = vec!["adapt", "--backend", backend];
    args.extend(SHORT_VOYAGE);
    args.extend([
        "--offline-gains",
        &baseline,
        "--departure-gains",
        &baseline,
        "--no-plots",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    args.extend(extra);
    (crate::common::detune(&args), dir)
}

/// `detune adapt --backend cpu-f32` runs a short voyage end to end and names its horizon
/// backend in the JSON summary.
#[test]
fn adapt_cli_names_its_horizon_backend() {
    let (out, dir) = short_adapt("cpu-f32");
    let v = crate::common::json_stdout(&out);
    assert_eq!(v["backend"], "cpu-f32 horizon (2 threads)");
    assert_eq!(v["retunes"].as_array().map(Vec::len), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Horizons in SIMD lanes (the snapshot splatted into every lane) score like the scalar
/// horizon rows: J within 1e-9 in f64 and 1e-2 in f32 (the tolerances of the plain lanes), the
/// same feasibility and steps, on fresh random gains from a snapshot whose chattering window
/// is partly filled; and on a polyline snapshot past its first leg, where lanes gather legs.
#[test]
fn simd_horizons_agree_with_scalar_horizons() {
    use crate::common::TestRng;
    let circle = builtin("paper-circle", Some(900.0));
    let polyline = crate::common::polyline_scenario(900.0);
    for (sc, at) in [(&circle, 3_017), (&polyline, 4_000)] {
        let p = detune::sim::SimParams::<f64>::new(sc).unwrap();
        let c = &sc.spec.controller;
        let mut run = Run::start(&p);
        run.advance(&p, &c.baseline_gains, at, &mut NoSink);
        assert!(
            run.cost.chatter_measure() > 0.0,
            "{}: empty window",
            sc.spec.name
        );
        assert!(
            p.legs.len() == 1 || run.leg > 0,
            "the polyline snapshot is on its first leg"
        );
        let h = 2_000;
        let mut rng = TestRng(at as u64);
        let mut genomes = c.baseline_gains.to_vec();
        genomes.extend((0..20).flat_map(|_| rng.gains_in(&c.lower, &c.upper)));
        let score = |e: &mut dyn Evaluator| Counted::new(e).evaluate(&genomes).unwrap();
        let mut f64_lanes = HorizonEvaluator::<f64>::new(p.clone(), &run, h, 2).unwrap();
        let mut f32_lanes = HorizonEvaluator::<f32>::new(p.clone(), &run, h, 2).unwrap();
        assert!(f64_lanes.is_lockstep() && f32_lanes.is_lockstep());
        let scalar = score(&mut HorizonEvaluator::<f64>::scalar(p.clone(), &run, h, 2).unwrap());
        let scalar32 = score(&mut HorizonEvaluator::<f32>::scalar(p.clone(), &run, h, 2).unwrap());
        for (name, got, want, tol) in [
            ("f64", score(&mut f64_lanes), &scalar, 1e-9),
            ("f32", score(&mut f32_lanes), &scalar32, 1e-2),
        ] {
            for (i, (g, w)) in got.iter().zip(want).enumerate() {
                let what = format!("{} {name} row {i}", sc.spec.name);
                assert_eq!((g.runaway, g.steps_run), (w.runaway, w.steps_run), "{what}");
                assert!(
                    (g.j - w.j).abs() <= tol * w.j,
                    "{what}: J {} vs {}",
                    g.j,
                    w.j
                );
            }
        }
    }
}

/// Ctrl-C during the departure tune, before the voyage sails, exits 130 saying nothing was
/// written, and takes the empty run folder away with it.
#[test]
fn adapt_stopped_before_its_voyage_leaves_no_folder() {
    // A departure tune of 1 500 s runs, NP 60 x G 50 on one thread: minutes.
    let args = ["adapt", "--threads", "1"];
    crate::common::assert_stopped_in_port("adapt-stopped", &args, "before the voyage sailed");
}

/// Ctrl-C in the oracle's tune still loses no tuning: the message names the departure tune's
/// gains as the `--departure-gains` flag, and that text gives, to the last bit, the gains a run
/// never stopped tunes and sails with.
#[test]
fn adapt_stopped_in_its_oracle_tune_names_the_departure_gains() {
    let dir = crate::common::temp_dir("adapt-oracle-stopped");
    let run = dir.join("run");
    let baseline = baseline_gains_flag();
    let short = [
        "adapt",
        "--duration",
        "200",
        "--offline-generations",
        "20",
        "--threads",
        "2",
        "--no-plots",
    ];
    let mut args = short.to_vec();
    args.extend(["--out", run.to_str().unwrap()]);
    let (lines, out) = crate::signal_at_line::signal_at_line(
        crate::common::spawn_detune(&args),
        |line| line.starts_with("adapt: oracle tune on"),
        |child| crate::common::send_signal(child, "INT"),
    );
    assert_eq!(out.status.code(), Some(130), "{lines:?}");
    let said = lines.last().expect("a message");
    assert!(said.contains("before the voyage sailed"), "{said}");
    let flag = said
        .split("--departure-gains ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("no --departure-gains in {said}"));
    assert!(!said.contains("--offline-gains"), "{said}");
    assert!(!run.exists(), "the empty run folder is still there");

    let straight = dir.join("straight");
    let mut args = short.to_vec();
    args.extend(["--offline-gains", &baseline, "--json", "--out"]);
    args.push(straight.to_str().unwrap());
    let out = crate::common::detune(&args);
    let tuned: Vec<f64> = crate::common::json_stdout(&out)["departure_gains"]
        .as_array()
        .expect("departure_gains")
        .iter()
        .map(|k| k.as_f64().unwrap())
        .collect();
    let printed: Vec<f64> = flag.split(',').map(|k| k.parse().unwrap()).collect();
    assert_eq!(
        printed.iter().map(|k| k.to_bits()).collect::<Vec<_>>(),
        tuned.iter().map(|k| k.to_bits()).collect::<Vec<_>>(),
        "{flag}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An interrupted `adapt` writes what it has — the re-tunes so far in `gains.csv` and
/// `summary.json` (which says where it stopped), the voyage up to there in `trajectory.csv` —
/// says so on stderr, and exits with the signal's code.
#[test]
fn an_interrupted_adapt_writes_the_voyage_so_far() {
    use std::io::{BufRead, BufReader};
    let dir = crate::common::temp_dir("adapt-interrupted");
    let run = dir.join("run");
    let baseline = baseline_gains_flag();
    let mut child = std::process::Command::new(crate::common::detune_bin())
        .args(["adapt", "--scenario", "paper-circle", "--duration", "1500"])
        .args(["--retune-every", "25", "--horizon", "100", "--pop", "8"])
        .args(["--generations", "3", "--threads", "1", "--backend", "cpu"])
        .args(["--offline-gains", &baseline, "--departure-gains", &baseline])
        .args(["--no-plots", "--out"])
        .arg(&run)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    while seen
        .iter()
        .filter(|l: &&String| l.contains("horizon J"))
        .count()
        < 2
    {
        match lines.next() {
            Some(Ok(line)) => seen.push(line),
            _ => panic!("adapt ended before two re-tunes: {seen:?}"),
        }
    }
    crate::common::send_signal(&child, "INT");
    let rest: Vec<String> = lines.map_while(std::result::Result::ok).collect();
    let status = child.wait().unwrap();
    let stderr = rest.join("\n");
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("voyage so far"),
        "{stderr}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let at = summary["interrupted_at_s"]
        .as_f64()
        .expect("interrupted_at_s");
    let retunes = summary["retunes"].as_array().unwrap().len();
    assert!(
        retunes >= 2 && at < 1500.0,
        "{retunes} re-tunes, stopped at {at} s"
    );
    let gains = std::fs::read_to_string(run.join("gains.csv")).unwrap();
    assert_eq!(
        gains.lines().count(),
        retunes + 1,
        "a header and a row per re-tune"
    );
    let trajectory = std::fs::read_to_string(run.join("trajectory.csv")).unwrap();
    let last_t: f64 = trajectory
        .lines()
        .last()
        .and_then(|l| l.split(',').next())
        .and_then(|t| t.parse().ok())
        .unwrap();
    assert!(
        (last_t - at).abs() < 1e-6,
        "the voyage ends where it stopped: {last_t} vs {at}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario of 200 s whose sea changes at 60 s as `change` says.
fn changing_voyage(change: &str) -> detune::scenario::Scenario {
    let text = format!(
        "{}\n[[changes]]\nat_s = 60.0\n{change}\n",
        detune::scenario::ScenarioSpec::builtin("paper-circle")
            .unwrap()
            .to_toml()
            .unwrap()
            .replace("duration_s = 1500.0", "duration_s = 200.0")
    );
    let spec =
        detune::scenario::ScenarioSpec::from_toml(&text, std::path::Path::new("voyage.toml"))
            .unwrap();
    let sc = detune::scenario::Scenario::resolve(spec, None, None).unwrap();
    assert_eq!(sc.run_length_s(), 200.0);
    sc
}

/// The departure tune sees only what is known at departure: two voyages that differ only in
/// a later sea change get the same departure gains (on the same imperfect model), while the
/// oracle, which foresees the change, tunes them apart; and the model error is drawn from the
/// seed, so the departure gains of another seed's model differ.
#[test]
fn the_departure_tune_cannot_know_a_later_sea_change() {
    use detune::experiment::adapt::{tune_departure, tune_oracle, AdaptSettings};
    let calm = changing_voyage("[changes.current]\nspeed_ms = 0.5\ntowards_deg = 0.0");
    let rough = changing_voyage(
        "[changes.wind]\nspeed_ms = 30.0\nfrom_deg = 90.0\n[changes.current]\nspeed_ms = 4.0\ntowards_deg = 270.0",
    );
    let settings = AdaptSettings {
        threads: 2,
        ..AdaptSettings::default()
    };
    assert_eq!(
        settings.model_mismatch, 0.1,
        "model mismatch is the default"
    );
    // Without the baseline in the population, so the tunes' choices are the optimiser's own.
    let de = detune::de::DeSettings {
        pop: 12,
        generations: 4,
        include_baseline: false,
        ..detune::de::DeSettings::default()
    };
    let departure = tune_departure(&calm, &settings, &de).unwrap();
    assert_ne!(departure, calm.spec.controller.baseline_gains);
    assert_eq!(departure, tune_departure(&rough, &settings, &de).unwrap());
    // The change matters: the same gains fare differently on the two voyages, and the
    // oracle, which foresees it, tunes them apart.
    let j = |sc: &detune::scenario::Scenario| {
        detune::sim::voyage::Voyage::<f64>::new(sc)
            .unwrap()
            .simulate(&departure, &mut detune::sim::NoSink)
            .j
    };
    assert_ne!(j(&calm), j(&rough));
    assert_ne!(
        tune_oracle(&calm, &settings, &de).unwrap(),
        tune_oracle(&rough, &settings, &de).unwrap()
    );
}

/// The optimiser's model: the same for the same seed, another for another seed, the plant's
/// own with no mismatch; its sea changes are perturbed by the same factors as the departure
/// sea.
#[test]
fn the_optimisers_model_is_drawn_from_its_seed() {
    use detune::experiment::adapt::model_scenario;
    let sc = changing_voyage("[changes.wind]\nspeed_ms = 30.0\nfrom_deg = 90.0");
    let a = model_scenario(&sc, 0.1, 5);
    assert_eq!(a, model_scenario(&sc, 0.1, 5));
    assert_ne!(a, model_scenario(&sc, 0.1, 6));
    assert_eq!(model_scenario(&sc, 0.0, 5).ship, sc.ship);
    let factor = a.spec.wind.speed_ms / sc.spec.wind.speed_ms;
    assert!((0.9..=1.1).contains(&factor) && factor != 1.0, "{factor}");
    let changed = a.spec.changes[0].wind.as_ref().unwrap().speed_ms;
    assert!((changed / 30.0 - factor).abs() < 1e-12);
    assert!((a.ship.n_r / sc.ship.n_r - 1.0).abs() <= 0.1);
}

/// A bumpless switch keeps σ2 = φ_e + k2·I continuous: the integrator is rescaled to the new
/// k2. Every horizon path starts each candidate from the snapshot rescaled to its own k2,
/// exactly as the plant continues after the switch: the scalar rows equal that continuation
/// bit for bit, the SIMD lanes agree within 1e-9 (as plain lanes do), and the rescale changes
/// the candidates' J.
#[test]
fn bumpless_horizons_continue_the_snapshot_as_the_plant_does() {
    use crate::common::TestRng;
    let sc = builtin("paper-circle", Some(900.0));
    let p = detune::sim::SimParams::<f64>::new(&sc).unwrap();
    let c = &sc.spec.controller;
    let mut run = Run::start(&p);
    run.advance(&p, &c.baseline_gains, 3_017, &mut NoSink);
    assert!(
        run.state.integ.abs() > 1.0,
        "the integrator is still near 0"
    );
    let k2_before = c.baseline_gains[2];

    let mut switched = run.clone();
    switched.bumpless_k2 = Some(k2_before);
    switched.switch_gains(0.008);
    assert!((0.008 * switched.state.integ - k2_before * run.state.integ).abs() < 1e-12);
    assert_eq!(switched.bumpless_k2, None);

    let h = 1_500;
    let mut rng = TestRng(0xb0b);
    let genomes: Vec<f64> = (0..12)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect();
    let mut marked = run.clone();
    marked.bumpless_k2 = Some(k2_before);
    let score = |e: &mut dyn Evaluator| Counted::new(e).evaluate(&genomes).unwrap();
    let scalar = score(&mut HorizonEvaluator::<f64>::scalar(p.clone(), &marked, h, 2).unwrap());
    let lanes = score(&mut HorizonEvaluator::<f64>::new(p.clone(), &marked, h, 2).unwrap());
    let kicked = score(&mut HorizonEvaluator::<f64>::scalar(p.clone(), &run, h, 2).unwrap());
    let mut differ = 0;
    for (i, g) in genomes.chunks(6).enumerate() {
        let gains: [f64; 6] = std::array::from_fn(|k| g[k]);
        let (hp, mut plant) = marked.horizon(&p, h);
        plant.switch_gains(gains[2]);
        plant.advance(&hp, &gains, h, &mut NoSink);
        assert_eq!(scalar[i], plant.summary(&hp), "row {i}");
        assert!(
            (lanes[i].j - scalar[i].j).abs() <= 1e-9 * scalar[i].j,
            "row {i}: lanes {} scalar {}",
            lanes[i].j,
            scalar[i].j
        );
        differ += usize::from(kicked[i].j != scalar[i].j);
    }
    assert!(
        differ >= 10,
        "the rescale changed only {differ} of 12 candidates"
    );
}

/// `adapt` switches bumplessly and anchors the departure gains by default and says so in its
/// summary and its opening line; `--no-bumpless` keeps the integrator, and its voyage differs;
/// `--no-anchor-departure` is reported likewise.
#[test]
fn adapt_bumpless_is_reported_and_changes_the_voyage() {
    let opening = |out: &std::process::Output| {
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .find(|l| l.starts_with("adapt: "))
            .unwrap_or_default()
            .to_owned()
    };
    let (kicked, dir) = short_adapt_with("cpu", &["--no-bumpless"]);
    let a = crate::common::json_stdout(&kicked);
    assert_eq!(a["settings"]["bumpless"], false);
    assert!(
        opening(&kicked).contains("kicked switches, departure gains anchored"),
        "{}",
        opening(&kicked)
    );
    let _ = std::fs::remove_dir_all(&dir);
    let (smooth, dir) = short_adapt("cpu");
    let b = crate::common::json_stdout(&smooth);
    assert_eq!(b["settings"]["bumpless"], true);
    assert_eq!(b["settings"]["anchor_departure"], true);
    assert!(
        opening(&smooth).contains("bumpless switches, departure gains anchored"),
        "{}",
        opening(&smooth)
    );
    assert_ne!(
        a["runs"][3]["J"], b["runs"][3]["J"],
        "the switch changed nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let (free, dir) = short_adapt_with("cpu", &["--no-anchor-departure"]);
    assert_eq!(
        crate::common::json_stdout(&free)["settings"]["anchor_departure"],
        false
    );
    assert!(
        opening(&free).contains("bumpless switches, no anchor"),
        "{}",
        opening(&free)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The caller's `going` is polled before every generation of the fixed tunes, and its first
/// `false` abandons the comparison there: no further generation, no re-tune. `tuned` has heard
/// the gains of every fixed tune that had ended (the departure tune's when stopped in the
/// oracle's), and they are the gains the comparison would have used.
#[test]
fn a_watch_abandons_the_fixed_tunes_between_generations() {
    use std::cell::Cell;

    use detune::eval::backend::Backend;
    use detune::experiment::adapt::{compare_adaptive, FixedGains, Watch};
    use detune::numerics::error::Error;
    let sc = changing_voyage("[changes.current]\nspeed_ms = 0.5\ntowards_deg = 0.0");
    let settings = AdaptSettings {
        threads: 2,
        ..AdaptSettings::default()
    };
    let de = detune::de::DeSettings {
        pop: 8,
        generations: 6,
        ..detune::de::DeSettings::default()
    };
    let compare = |fixed: FixedGains, allowed: usize| {
        let polls = Cell::new(0);
        let going = || {
            polls.set(polls.get() + 1);
            polls.get() <= allowed
        };
        let heard = Cell::new(None);
        let watch = Watch {
            going: &going,
            tuned: &|known| heard.set(Some(*known)),
            ..Watch::QUIET
        };
        let mut horizon = Backend::CpuF64.horizon(&sc, 2).unwrap();
        let retunes = Cell::new(0);
        let result = compare_adaptive(&sc, &settings, &mut *horizon, fixed, &de, watch, |_| {
            retunes.set(retunes.get() + 1);
            ControlFlow::Continue(())
        });
        assert!(matches!(result, Err(Error::Cancelled)), "{result:?}");
        assert_eq!(retunes.get(), 0);
        (polls.get(), heard.get())
    };
    // Two generations of the departure tune, then the stop: no tune had ended.
    assert_eq!(compare(FixedGains::default(), 2), (3, None));
    // The departure tune's six generations, the oracle's first, then the stop: the departure
    // tune's gains were heard, and they are the gains it gives when run alone.
    let (polls, heard) = compare(FixedGains::default(), 7);
    assert_eq!(polls, 8);
    let departure = detune::experiment::adapt::tune_departure(&sc, &settings, &de).unwrap();
    assert_eq!(
        heard,
        Some(FixedGains {
            departure: Some(departure),
            oracle: None
        })
    );
    // Given departure gains, the oracle's tune is the first polled, and nothing had ended.
    let given = FixedGains {
        departure: Some(sc.spec.controller.baseline_gains),
        oracle: None,
    };
    assert_eq!(compare(given, 0), (1, None));
}

/// Anchoring is the default and needs the departure gains: `adapt` without them refuses it,
/// naming the flag that turns it off; a comparison supplies them, and the anchor changes the
/// adaptive voyage.
#[test]
fn anchoring_puts_the_departure_gains_into_the_retunes() {
    use detune::eval::backend::Backend;
    use detune::experiment::adapt::{compare_adaptive, FixedGains, Watch};
    let sc = changing_voyage("[changes.current]\nspeed_ms = 2.5\ntowards_deg = 90.0");
    let mut settings = AdaptSettings {
        retune_every_s: 50.0,
        horizon_s: 60.0,
        threads: 2,
        ..AdaptSettings::default()
    };
    assert!(settings.anchor_departure);
    settings.de.pop = 6;
    settings.de.generations = 2;
    let refused = adapt(&sc, &settings, None, |_| ControlFlow::Continue(())).unwrap_err();
    assert!(
        refused.to_string().contains("--no-anchor-departure"),
        "{refused}"
    );
    let departure = sc.spec.controller.baseline_gains;
    let fixed = FixedGains {
        departure: Some(departure),
        oracle: Some(departure),
    };
    let de = detune::de::DeSettings::default();
    let adaptive = |settings: &AdaptSettings| {
        let mut horizon = Backend::CpuF64.horizon(&sc, 2).unwrap();
        compare_adaptive(
            &sc,
            settings,
            &mut *horizon,
            fixed,
            &de,
            Watch::QUIET,
            |_| ControlFlow::Continue(()),
        )
        .unwrap()
        .adaptive
    };
    let anchored = adaptive(&settings);
    let free = adaptive(&AdaptSettings {
        anchor_departure: false,
        ..settings.clone()
    });
    assert_eq!(anchored.retunes.len(), free.retunes.len());
    assert_eq!(
        anchored.retunes[0].gains, free.retunes[0].gains,
        "the first re-tune has no anchor"
    );
    assert_ne!(anchored.summary, free.summary);
    let with_departure = adapt(&sc, &settings, Some(&departure), |_| {
        ControlFlow::Continue(())
    });
    assert_eq!(with_departure.unwrap().summary, anchored.summary);

    // An anchor is a member of every population, so it must lie within the DE bounds: gains
    // outside them are refused before any re-tune, and before any run folder exists.
    let mut outside = departure;
    outside.0[0] = sc.spec.controller.upper[0] * 2.0;
    let refused = adapt(
        &sc,
        &settings,
        Some(&outside),
        |_| ControlFlow::Continue(()),
    );
    let refused = refused.unwrap_err().to_string();
    assert!(
        refused.contains("departure gains[0]") && refused.contains("--no-anchor-departure"),
        "{refused}"
    );
    let dir = crate::common::temp_dir("anchor-outside");
    let run = dir.join("run");
    let gains = outside.0.map(|g| g.to_string()).join(",");
    let mut args = vec![
        "adapt",
        "--departure-gains",
        &gains,
        "--offline-gains",
        &gains,
    ];
    args.extend(SHORT_VOYAGE);
    args.extend(["--no-plots", "--out", run.to_str().unwrap()]);
    crate::common::assert_refused_naming(
        &crate::common::detune(&args),
        "anchor outside the bounds",
        &["departure gains[0]", "DE bounds"],
    );
    assert!(!run.exists(), "the refused run left {}", run.display());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario file's `[de]` table is tune's: `adapt` says it does not read it. The run folder's
/// `config.toml` holds the scenario as sailed (the flag's duration, no `[de]`), and sailing
/// `--scenario DIR/config.toml` with the same re-tuning flags gives the same voyage.
#[test]
fn an_adapt_folder_sails_again_from_its_config() {
    let dir = crate::common::temp_dir("adapt-config");
    let shown = crate::common::detune(&["show", "scenario", "paper-circle"]);
    let file = dir.join("with-de.toml");
    let text = String::from_utf8(shown.stdout).unwrap() + "\n[de]\npop = 7\n";
    std::fs::write(&file, text).unwrap();
    let (first, again) = (dir.join("first"), dir.join("again"));
    let retuning = &SHORT_VOYAGE[4..];
    let mut args = vec![
        "adapt",
        "--offline-generations",
        "1",
        "--json",
        "--no-plots",
    ];
    args.extend(retuning);
    let mut original = args.clone();
    original.extend(["--scenario", file.to_str().unwrap(), "--duration", "200"]);
    original.extend(["--out", first.to_str().unwrap()]);
    let out = crate::common::detune(&original);
    crate::common::assert_exit(&out, 0);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains("[de] table is tune's and adapt does not read it"),
        "{said}"
    );
    let config_text = std::fs::read_to_string(first.join("config.toml")).unwrap();
    assert!(!config_text.contains("[de]"), "{config_text}");
    assert!(config_text.contains("duration_s = 200"), "{config_text}");
    let config = first.join("config.toml");
    args.extend(["--scenario", config.to_str().unwrap()]);
    args.extend(["--out", again.to_str().unwrap()]);
    let out = crate::common::detune(&args);
    crate::common::assert_exit(&out, 0);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("[de]"));
    let sailed = |d: &std::path::Path| -> (serde_json::Value, Vec<serde_json::Value>) {
        let text = std::fs::read_to_string(d.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let gains = v["retunes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["gains"].clone());
        (v["runs"].clone(), gains.collect())
    };
    assert_eq!(sailed(&first), sailed(&again));
    // scripts/rerun-adapt.py builds that command line from the folder and finds the same voyage.
    if let Some(out) = rerun_adapt(&first, &dir.join("rerun")) {
        let said = String::from_utf8_lossy(&out.stdout);
        let why = String::from_utf8_lossy(&out.stderr);
        assert!(
            out.status.success() && said.contains("same:"),
            "{said}{why}"
        );
        // A folder from before the re-tunes recorded their violation still compares, the
        // field named as not compared.
        let summary_path = first.join("summary.json");
        let mut older: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
        for retune in older["retunes"].as_array_mut().unwrap() {
            retune
                .as_object_mut()
                .unwrap()
                .remove("horizon_violation_m");
        }
        std::fs::write(&summary_path, older.to_string()).unwrap();
        let out = rerun_adapt(&first, &dir.join("rerun-older")).unwrap();
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success()
                && said.contains("not compared: retunes[].horizon_violation_m")
                && said.contains("same:"),
            "{said}{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `scripts/rerun-adapt.py folder --out out` with the tests' binary; `None`, said in the log,
/// where this machine has no `python3` (CI installs it).
pub(crate) fn rerun_adapt(
    folder: &std::path::Path,
    out: &std::path::Path,
) -> Option<std::process::Output> {
    let ran = std::process::Command::new("python3")
        .arg(crate::common::repo_root().join("scripts/rerun-adapt.py"))
        .arg(folder)
        .arg("--out")
        .arg(out)
        .arg("--binary")
        .arg(crate::common::detune_bin())
        .output();
    if ran.is_err() {
        crate::common::note("no python3: scripts/rerun-adapt.py is not run");
    }
    ran.ok()
}

/// A voyage whose sea never changes says so in the table's heading (it read "sea change at
/// none") and leaves out the rows about the change (n/a in every column).
#[test]
fn a_voyage_without_a_sea_change_says_so() {
    let dir = crate::common::temp_dir("adapt-no-change");
    let baseline = baseline_gains_flag();
    let run = dir.join("run");
    let mut args = vec!["adapt"];
    args.extend(SHORT_VOYAGE);
    args.extend(["--offline-gains", &baseline, "--departure-gains", &baseline]);
    args.extend(["--no-plots", "--out", run.to_str().unwrap()]);
    let out = crate::common::detune(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let heading = stdout.lines().next().unwrap_or_default();
    assert_eq!(heading, "paper-circle (200 s, dt 0.1 s; no sea change)");
    assert!(
        !stdout.contains("after change"),
        "rows with nothing to say: {stdout}"
    );
    assert!(stdout.contains("\nmax |rudder| [deg]"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A re-tune whose best gains break the track bound says by how much: the progress line names
/// the violation, and `gains.csv` and `summary.json` record the same figure. The bound holds
/// from t = 0 here, while the ship starts 828 m off the circle, so the first horizon cannot be
/// feasible.
#[test]
fn an_infeasible_retune_names_its_violation() {
    let dir = crate::common::temp_dir("adapt-infeasible-retune");
    std::fs::create_dir_all(&dir).unwrap();
    let shown = crate::common::detune(&["show", "scenario", "paper-circle"]);
    let text = String::from_utf8_lossy(&shown.stdout)
        .replace("track_bound_after_s = 400.0", "track_bound_after_s = 0.0");
    assert!(text.contains("track_bound_after_s = 0.0"), "{text}");
    let scenario = dir.join("bound-from-start.toml");
    std::fs::write(&scenario, text).unwrap();
    let baseline = baseline_gains_flag();
    let run = dir.join("run");
    let mut args = vec!["adapt", "--scenario", scenario.to_str().unwrap()];
    args.extend(&SHORT_VOYAGE[2..]);
    args.extend(["--offline-gains", &baseline, "--departure-gains", &baseline]);
    args.extend(["--no-plots", "--out", run.to_str().unwrap()]);
    let out = crate::common::detune(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.contains("t     0.0 s: horizon J"))
        .unwrap_or_else(|| panic!("no first re-tune line: {stderr}"));
    let shown_violation: f64 = line
        .split("(infeasible, violation ")
        .nth(1)
        .and_then(|rest| rest.split(" m)").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no violation in {line}"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let first = &summary["retunes"][0];
    assert_eq!(first["horizon_feasible"], false, "{first}");
    let recorded = first["horizon_violation_m"].as_f64().unwrap();
    assert!(recorded > 100.0, "the ship starts 828 m off: {recorded}");
    assert!(
        (shown_violation - recorded).abs() < 1e-3,
        "{line} vs {recorded}"
    );
    let gains = std::fs::read_to_string(run.join("gains.csv")).unwrap();
    let header: Vec<&str> = gains.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|&c| c == "horizon_violation_m")
        .expect("a violation column");
    let row: Vec<&str> = gains.lines().nth(1).unwrap().split(',').collect();
    let in_csv: f64 = row[column].parse().unwrap();
    assert!(
        (in_csv - recorded).abs() <= 1e-6 * recorded,
        "{in_csv} vs {recorded}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
