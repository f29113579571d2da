//! Online re-tuning: exact snapshots across sea changes, the horizon cost, and reproducibility.

use detune::adapt::{adapt, AdaptSettings, HorizonEvaluator};
use detune::eval::{Counted, Evaluator};
use detune::sim::{NoSink, Run, Trajectory};
use detune::voyage::Voyage;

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
    let mut eval = HorizonEvaluator::new(p.clone(), &run, h, 1).unwrap();
    let mut counted = Counted::new(&mut eval as &mut dyn Evaluator);
    let got = counted.evaluate(&g).unwrap()[0];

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

/// Same seed, same re-tunes and the same closed loop; gains stay in the box, and the applied
/// gains change at the re-tune times.
#[test]
fn adapt_is_reproducible_and_applies_its_gains() {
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
        threads: 2,
        ..Default::default()
    };
    let a = adapt(&sc, &settings, |_| {}).unwrap();
    let b = adapt(&sc, &settings, |_| {}).unwrap();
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
