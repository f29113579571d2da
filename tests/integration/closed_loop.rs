//! The closed loop on the paper scenario: baseline tracking, precision, determinism, divergence
//! handling and exact snapshots.

use detune::eval::{Counted, CpuEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::sim::{simulate, NoSink, Run, SimParams, Trajectory};

use crate::common::{builtin, TestRng};

/// The paper's claim for its hand-tuned ISMC, made precise (docs/model.md §4, issue acceptance): on the
/// paper circle in the paper's wind, waves and current, the baseline gains settle within
/// 600 s, keep RMS |y_e| over the last third below 20 m and its max below 50 m, and never ask
/// for more than 35° of rudder.
#[test]
fn baseline_tracks_the_paper_circle() {
    let sc = builtin("paper-circle", None);
    let p = SimParams::<f64>::new(&sc).unwrap();
    let s = simulate(&p, &sc.spec.controller.baseline_gains, &mut NoSink);
    println!("{s:#?}");
    assert!(s.feasible, "baseline infeasible: {s:?}");
    assert!(s.settling_time_s.unwrap() < 600.0);
    assert!(s.rms_ye_last_third_m.unwrap() < 20.0);
    assert!(s.max_ye_last_third_m.unwrap() < 50.0);
    assert!(s.max_rudder_deg <= 35.0 + 1e-9);
    // docs/model.md §6: the approach dominates J; the waves make the rudder reverse ~11 times a minute.
    assert!(
        s.terms.track / s.j > 0.85,
        "track share {}",
        s.terms.track / s.j
    );
    assert!(
        (5.0..20.0).contains(&s.reversals_per_min),
        "{}",
        s.reversals_per_min
    );
}

/// In calm water the same controller converges onto the circle, with the steady heading error
/// of the ship's drift angle in the turn.
#[test]
fn calm_water_tracking_converges() {
    let sc = builtin("paper-circle-calm", None);
    let p = SimParams::<f64>::new(&sc).unwrap();
    let s = simulate(&p, &sc.spec.controller.baseline_gains, &mut NoSink);
    assert!(s.feasible);
    assert!(s.max_ye_last_third_m.unwrap() < 10.0, "{s:?}");
    assert!(s.reversals_per_min < 2.0);
}

/// f32 and f64 models agree over a full 1500 s run. Tolerance: 0.1 % on J and 1 m on the
/// last-third RMS error — the trajectories separate slowly (the rudder reacts to the waves), so
/// the bound is on run statistics, not on the state at 1500 s.
#[test]
fn f32_and_f64_models_agree_over_1500_s() {
    let sc = builtin("paper-circle", None);
    let p64 = SimParams::<f64>::new(&sc).unwrap();
    let p32 = SimParams::<f32>::new(&sc).unwrap();
    let g = sc.spec.controller.baseline_gains;
    let g32 = g.map(<f32 as detune::numerics::real::Real>::from_f64);
    let (mut t64, mut t32) = (Trajectory::default(), Trajectory::default());
    let a = simulate(&p64, &g, &mut t64);
    let b = simulate(&p32, &g32, &mut t32);
    println!(
        "J f64 {} f32 {} rel {:.2e}",
        a.j,
        b.j,
        (a.j - b.j).abs() / a.j
    );
    assert_eq!(a.feasible, b.feasible);
    // A few times the measured 4.3e-7.
    assert_close!(b.j, a.j, 2e-6, 0.0);
    assert_close!(
        b.rms_ye_last_third_m.unwrap(),
        a.rms_ye_last_third_m.unwrap(),
        0.0,
        1.0
    );
    // Over the first 300 s (the approach) the two trajectories stay within 0.5 m.
    for (r64, r32) in t64.rows.iter().zip(&t32.rows).take(3001) {
        assert_close!(r32.x, r64.x, 0.0, 0.5, "x at t = {}", r64.t);
        assert_close!(r32.y, r64.y, 0.0, 0.5, "y at t = {}", r64.t);
    }
}

fn batch(n: usize, seed: u64) -> Vec<f64> {
    let sc = builtin("paper-circle", None);
    let c = &sc.spec.controller;
    let mut rng = TestRng(seed);
    (0..n)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect()
}

fn evaluate(threads: usize, genomes: &[f64], duration: f64) -> Vec<CostSummary> {
    let sc = builtin("paper-circle", Some(duration));
    let mut cpu = CpuEvaluator::<f64>::new(&sc, threads).unwrap();
    let mut counted = Counted::new(&mut cpu);
    let out = counted.evaluate(genomes).unwrap();
    assert_eq!(counted.evaluations(), (genomes.len() / 6) as u64);
    out
}

/// Rows are simulated independently: one thread equals two threads bit for bit, and permuting
/// a batch permutes its results.
#[test]
fn batch_results_are_independent_of_threads_and_order() {
    let genomes = batch(24, 7);
    let one = evaluate(1, &genomes, 300.0);
    let two = evaluate(2, &genomes, 300.0);
    assert_eq!(one, two);
    let n = genomes.len() / 6;
    let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
    let shuffled: Vec<f64> = perm
        .iter()
        .flat_map(|&i| genomes[6 * i..6 * i + 6].to_vec())
        .collect();
    let out = evaluate(2, &shuffled, 300.0);
    for (j, &i) in perm.iter().enumerate() {
        assert_eq!(out[j], one[i]);
    }
}

/// Gains far outside the DE box make the loop diverge: the run is stopped, reported
/// infeasible with a finite J and violation, and charged for the steps it did not run.
#[test]
fn diverging_candidates_are_infeasible_never_nan() {
    let wild = [
        [1.0, 50.0, 0.5, 1.0, 1.0, 1.0],
        [1e-6, 0.01, 1e-5, 1e-6, 1e-6, 1e-3],
        [0.005, 15.0, 0.2, 0.02, 1.0, 200.0],
        [0.1, 100.0, 1.0, 5.0, 10.0, 1000.0],
    ];
    let genomes: Vec<f64> = wild.iter().flatten().copied().collect();
    for r in evaluate(2, &genomes, 1500.0) {
        assert!(r.j.is_finite() && r.violation.is_finite(), "{r:?}");
        assert!(!r.feasible, "{r:?}");
        assert!(r.violation > 0.0);
        if r.runaway {
            assert!(r.steps_run < 15_000);
            assert!(r.settling_time_s.is_none() && r.rms_ye_last_third_m.is_none());
        }
    }
}

/// A run continued from a snapshot (a clone of the whole simulation state) equals the
/// uninterrupted run bit for bit.
#[test]
fn snapshot_and_resume_are_exact() {
    let sc = builtin("paper-circle", None);
    let p = SimParams::<f64>::new(&sc).unwrap();
    let g = sc.spec.controller.baseline_gains;
    let whole = simulate(&p, &g, &mut NoSink);
    let mut run = Run::start(&p);
    run.advance(&p, &g, 4321, &mut NoSink);
    let snapshot = run.clone();
    drop(run);
    let mut resumed = snapshot;
    resumed.advance(&p, &g, usize::MAX, &mut NoSink);
    assert_eq!(resumed.summary(&p), whole);
}

/// The evaluator refuses malformed batches instead of guessing.
#[test]
fn malformed_batches_are_rejected() {
    let sc = builtin("paper-circle", Some(60.0));
    let mut cpu = CpuEvaluator::<f64>::new(&sc, 1).unwrap();
    let mut counted = Counted::new(&mut cpu as &mut dyn Evaluator);
    assert!(counted.evaluate(&[1.0; 7]).is_err());
    assert!(counted
        .evaluate(&[f64::NAN, 1.0, 1.0, 1.0, 1.0, 1.0])
        .is_err());
    assert_eq!(counted.evaluations(), 0);
}

/// A polyline's next leg takes over `switch_ahead_m` before the waypoint (docs/model.md §3.4):
/// on the example route, whose first leg runs 3000 m north, the baseline run leaves leg 0 in the
/// step that carries it past 3000 m − R along the track, and not before; the example's own
/// choice of R (300 m) steers it closer to its legs than switching at the waypoints.
#[test]
fn a_polyline_switches_legs_the_chosen_distance_ahead() {
    use detune::model::path::PathSpec;
    use detune::scenario::{Scenario, ScenarioSpec};
    let file = crate::common::repo_root().join("examples/waypoints.toml");
    let example = ScenarioSpec::from_file(&file).unwrap();
    let with_ahead = |ahead: f64| {
        let mut spec = example.clone();
        let PathSpec::Polyline { switch_ahead_m, .. } = &mut spec.path else {
            panic!("the example is a polyline");
        };
        *switch_ahead_m = ahead;
        Scenario::resolve(spec, None, None).unwrap()
    };
    let mut js = Vec::new();
    for ahead in [0.0, 300.0, 1000.0] {
        let sc = with_ahead(ahead);
        let p = SimParams::<f64>::new(&sc).unwrap();
        let g = sc.spec.controller.baseline_gains;
        let mut run = Run::start(&p);
        let mut before = run.state.x;
        while run.leg == 0 {
            before = run.state.x;
            run.advance(&p, &g, 1, &mut NoSink);
            assert!(run.going(&p), "R = {ahead}: the run ended on leg 0");
        }
        let switch_at = 3000.0 - ahead;
        assert!(
            before <= switch_at && run.state.x > switch_at,
            "R = {ahead}: left leg 0 between x = {before} and {} m, not across {switch_at} m",
            run.state.x
        );
        js.push(simulate(&p, &g, &mut NoSink).j);
    }
    println!("baseline J at R = 0, 300, 1000 m: {js:?}");
    assert!(js[1] < 0.5 * js[0], "{js:?}");
}
