//! Robust tuning over disturbance ensembles: reproducible draws, host-side aggregation.

use detune::eval::EnsembleEvaluator;
use detune::eval::{Counted, CpuEnsemble, CpuEvaluator, MemberEvaluator};
use detune::model::cost::CostSummary;
use detune::scenario::ensemble::{Aggregate, EnsembleSpec, Spread, Statistic};

use crate::common::{builtin, TestRng};

/// The same seed draws the same seas (and another seed other seas), each within its range and
/// valid as a scenario.
#[test]
fn ensemble_draws_are_reproducible_and_in_range() {
    let base = builtin("paper-circle", Some(300.0));
    let spec = EnsembleSpec::default();
    let a = spec.draw(&base, 16, 7).unwrap();
    let b = spec.draw(&base, 16, 7).unwrap();
    let c = spec.draw(&base, 16, 8).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    for m in &a {
        let s = &m.spec;
        assert!((10.0..=20.0).contains(&s.wind.speed_ms));
        assert!((1.5..=3.5).contains(&s.current.speed_ms));
        assert!((2.0..=5.0).contains(&s.waves.height_m));
        let off = s.waves.from_deg.unwrap() - s.wind.from_deg;
        assert!((-20.0..=20.0).contains(&off));
        assert_eq!(
            m.propeller_rps, base.propeller_rps,
            "the engine setting does not follow the sea"
        );
    }
    // The first members do not depend on how many are drawn.
    assert_eq!(spec.draw(&base, 4, 7).unwrap()[..], a[..4]);
}

/// The ensemble evaluator equals scoring every member separately and combining in member
/// order; permuting the genomes permutes the results.
#[test]
fn ensemble_evaluation_is_the_aggregate_of_its_members() {
    let base = builtin("paper-circle", Some(300.0));
    let spec = EnsembleSpec::default();
    let members = spec.draw(&base, 3, 1).unwrap();
    let c = &base.spec.controller;
    let mut rng = TestRng(3);
    let genomes: Vec<f64> = (0..5)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect();
    let make = || Box::new(CpuEnsemble::<f64>::new(&members, 2).unwrap());
    for statistic in [Statistic::Mean, Statistic::Worst, Statistic::WorstDecile] {
        let aggregate = Aggregate {
            statistic,
            min_feasible_fraction: 0.6,
        };
        let mut ens = EnsembleEvaluator::new(make(), aggregate).unwrap();
        let got = Counted::new(&mut ens).evaluate(&genomes).unwrap();
        let per: Vec<Vec<CostSummary>> = members
            .iter()
            .map(|m| {
                Counted::new(&mut CpuEvaluator::<f64>::new(m, 1).unwrap())
                    .evaluate(&genomes)
                    .unwrap()
            })
            .collect();
        for (row, g) in got.iter().enumerate() {
            let ms: Vec<CostSummary> = per.iter().map(|p| p[row]).collect();
            assert_eq!(*g, aggregate.combine(&ms));
            let js: Vec<f64> = ms.iter().map(|m| m.j).collect();
            let want = match statistic {
                Statistic::Mean => js.iter().sum::<f64>() / 3.0,
                Statistic::Worst | Statistic::WorstDecile => {
                    js.iter().copied().fold(f64::MIN, f64::max)
                }
            };
            assert!((g.j - want).abs() <= 1e-12 * want.abs());
            let feasible = ms.iter().filter(|m| m.feasible).count();
            assert_eq!(g.feasible, feasible >= 2, "0.6 of 3 members");
            if g.feasible {
                assert_eq!(g.violation, 0.0);
            }
        }
    }
}

#[test]
fn spread_statistics() {
    let s = Spread::of(&[5.0, 1.0, 3.0, 2.0, 4.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
    assert_eq!(s.median, 5.0);
    assert_eq!(s.p90, 9.0);
    assert_eq!(s.max, 10.0);
    assert_eq!(s.worst_decile_mean, 10.0);
    assert!((s.mean - 5.5).abs() < 1e-12);
    let bad = EnsembleSpec {
        wind_speed_ms: [20.0, 10.0],
        ..Default::default()
    };
    assert!(bad.validate().is_err());
}

/// The CPU ensemble runs every member's chunks in one parallel loop; each member's results are
/// its own evaluator's, bit for bit, whatever the thread count.
#[test]
fn cpu_ensemble_equals_its_members_evaluated_alone() {
    let base = builtin("paper-circle", Some(200.0));
    let members = EnsembleSpec::default().draw(&base, 5, 11).unwrap();
    let c = &base.spec.controller;
    let mut rng = TestRng(17);
    let genomes: Vec<f64> = (0..11)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect();
    let one = CpuEnsemble::<f32>::new(&members, 1)
        .unwrap()
        .evaluate_members(&genomes)
        .unwrap();
    let two = CpuEnsemble::<f32>::new(&members, 2)
        .unwrap()
        .evaluate_members(&genomes)
        .unwrap();
    assert_eq!(one, two);
    for (m, got) in members.iter().zip(&one) {
        let alone = Counted::new(&mut CpuEvaluator::<f32>::new(m, 2).unwrap())
            .evaluate(&genomes)
            .unwrap();
        assert_eq!(*got, alone);
    }
    assert!(CpuEnsemble::<f64>::new(&[], 1).is_err());
}

/// Population × ensemble on the GPU is one dispatch per batch; every member's lanes give what
/// that member's own single-scenario GPU evaluator gives, bit for bit (a lane's result depends
/// on its genome and its member's sea only), and agree with the CPU f64 reference within the
/// GPU tolerance. Skips without an adapter unless DETUNE_REQUIRE_GPU=1.
#[test]
#[cfg(feature = "gpu")]
fn gpu_ensemble_is_one_dispatch_and_matches_its_members() {
    use detune::eval::gpu::{GpuEnsemble, GpuEvaluator};
    let Some(gpu) =
        crate::gpu::shared_device("gpu_ensemble_is_one_dispatch_and_matches_its_members")
    else {
        return;
    };
    let base = builtin("paper-circle", Some(300.0));
    let members = EnsembleSpec::default().draw(&base, 6, 5).unwrap();
    let c = &base.spec.controller;
    let mut rng = TestRng(23);
    let mut genomes = c.baseline_gains.to_vec();
    genomes.extend((0..11).flat_map(|_| rng.gains_in(&c.lower, &c.upper)));
    let rows = genomes.len() / 6;

    let mut ens = GpuEnsemble::with_device(gpu.clone(), &members).unwrap();
    let before = ens.context_mut().submissions();
    let got = ens.evaluate_members(&genomes).unwrap();
    assert_eq!(
        ens.context_mut().submissions(),
        before + 1,
        "one submission per batch (one dispatch, or its dispatches in time)"
    );
    assert_eq!(got.len(), members.len());

    let reference = CpuEnsemble::<f64>::new(&members, 2)
        .unwrap()
        .evaluate_members(&genomes)
        .unwrap();
    let mut compared = 0;
    for (m, member) in members.iter().enumerate() {
        let mut alone = GpuEvaluator::with_device(gpu.clone(), member).unwrap();
        let want = Counted::new(&mut alone).evaluate(&genomes).unwrap();
        assert_eq!(
            got[m], want,
            "member {m}: ensemble lanes differ from the member alone"
        );
        for row in 0..rows {
            let (g, r) = (&got[m][row], &reference[m][row]);
            assert!(g.j.is_finite() && g.violation.is_finite());
            if g.feasible && r.feasible {
                let rel = (g.j - r.j).abs() / r.j.abs().max(1e-12);
                assert!(
                    rel <= 1e-3,
                    "member {m} row {row}: J {} vs f64 {}",
                    g.j,
                    r.j
                );
                compared += 1;
            }
        }
    }
    assert!(compared >= 10, "only {compared} feasible pairs compared");

    let aggregate = Aggregate::default();
    let mut robust = EnsembleEvaluator::new(Box::new(ens), aggregate).unwrap();
    let combined = Counted::new(&mut robust).evaluate(&genomes).unwrap();
    for (row, summary) in combined.iter().enumerate() {
        let ms: Vec<CostSummary> = got.iter().map(|m| m[row]).collect();
        assert_eq!(*summary, aggregate.combine(&ms));
    }
}

/// A seed that differs from run to run, printed with every failure so it can be replayed.
fn fresh_seed() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_secs() ^ u64::from(d.subsec_nanos()))
}

/// Spans of the member-major (member, row) runs, as a cluster rank scores its share: the
/// start, the end, whole members, pieces of one member and spans that cross members.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "draws in [0, runs), floored"
)]
fn spans(rows: usize, members: usize, rng: &mut TestRng) -> Vec<std::ops::Range<usize>> {
    let runs = rows * members;
    let mut spans = vec![
        0..runs,
        0..0,
        0..1,
        runs - 1..runs,
        rows..2 * rows,
        1..rows + 2,
    ];
    for _ in 0..6 {
        let a = (rng.next_f64() * runs as f64) as usize;
        let b = a + (rng.next_f64() * (runs - a) as f64) as usize;
        spans.push(a..b.max(a));
    }
    spans
}

fn assert_spans_match(
    ens: &mut dyn MemberEvaluator,
    genomes: &[f64],
    rows: usize,
    seed: u64,
    rng: &mut TestRng,
) {
    let all: Vec<CostSummary> = ens.evaluate_members(genomes).unwrap().concat();
    for span in spans(rows, ens.members(), rng) {
        let got = ens.evaluate_span(genomes, span.clone()).unwrap();
        assert_eq!(
            got[..],
            all[span.clone()],
            "{} span {span:?}, seed {seed}",
            ens.describe()
        );
    }
    let beyond = ens.evaluate_span(genomes, 0..all.len() + 1).unwrap_err();
    assert!(beyond.to_string().contains("outside"), "{beyond}");
}

/// A span of (member, row) runs gives exactly those runs' results of the whole batch, on the
/// CPU in f64 and f32, for fresh random genomes and spans.
#[test]
fn a_span_of_member_row_runs_equals_those_runs_of_the_whole_batch_on_the_cpu() {
    let base = builtin("paper-circle", Some(150.0));
    let members = EnsembleSpec::default().draw(&base, 4, 3).unwrap();
    let c = &base.spec.controller;
    let seed = fresh_seed();
    let mut rng = TestRng(seed);
    let rows = 7;
    let genomes: Vec<f64> = (0..rows)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect();
    let mut f64s = CpuEnsemble::<f64>::new(&members, 2).unwrap();
    assert_spans_match(&mut f64s, &genomes, rows, seed, &mut rng);
    let mut f32s = CpuEnsemble::<f32>::new(&members, 2).unwrap();
    assert_spans_match(&mut f32s, &genomes, rows, seed, &mut rng);
}

/// As above on the GPU: a span's lanes give those runs' results of the whole dispatch.
#[test]
#[cfg(feature = "gpu")]
fn a_span_of_member_row_runs_equals_those_runs_of_the_whole_batch_on_the_gpu() {
    use detune::eval::gpu::GpuEnsemble;
    let Some(gpu) = crate::gpu::shared_device(
        "a_span_of_member_row_runs_equals_those_runs_of_the_whole_batch_on_the_gpu",
    ) else {
        return;
    };
    let base = builtin("paper-circle", Some(150.0));
    let members = EnsembleSpec::default().draw(&base, 3, 9).unwrap();
    let c = &base.spec.controller;
    let seed = fresh_seed();
    let mut rng = TestRng(seed);
    let rows = 9;
    let genomes: Vec<f64> = (0..rows)
        .flat_map(|_| rng.gains_in(&c.lower, &c.upper))
        .collect();
    let mut ens = GpuEnsemble::with_device(gpu, &members).unwrap();
    assert_spans_match(&mut ens, &genomes, rows, seed, &mut rng);
}
