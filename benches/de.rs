//! One DE generation with an evaluator that costs nothing, at NP 64, 1024 and 65 536: the time
//! per element is the optimiser's own overhead per candidate (trial construction, the batch
//! check in `Counted`, selection and statistics), which should stay flat in NP and well under
//! 1 µs.
#![allow(
    missing_docs,
    reason = "criterion_group! generates an undocumented function"
)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use detune::de::{DeSettings, Optimizer};
use detune::eval::{Counted, Evaluator, GENES};
use detune::model::cost::CostSummary;
use detune::scenario::ControllerSpec;
use detune::Result;

/// Scores every genome J = 0, feasible, instantly: every trial then replaces its parent, the
/// most copying selection can do.
struct Noop;

impl Evaluator for Noop {
    fn describe(&self) -> String {
        "no-op".into()
    }

    fn evaluate(&mut self, _genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        for o in out {
            *o = CostSummary {
                feasible: true,
                ..CostSummary::default()
            };
        }
        Ok(())
    }
}

fn generation(c: &mut Criterion) {
    let mut group = c.benchmark_group("de_generation");
    let bounds = match detune::experiment::ismc_bounds(&ControllerSpec::default()) {
        Ok(b) => b,
        Err(e) => panic!("default ISMC bounds: {e}"),
    };
    assert_eq!(bounds.genes(), GENES);
    for np in [64usize, 1024, 65_536] {
        let settings = DeSettings {
            pop: np,
            ..DeSettings::default()
        };
        let mut noop = Noop;
        let mut eval = Counted::new(&mut noop);
        let mut opt = match Optimizer::new(settings, bounds.clone(), None) {
            Ok(o) => o,
            Err(e) => panic!("settings: {e}"),
        };
        if let Err(e) = opt.initialize(&mut eval) {
            panic!("initialise: {e}");
        }
        group.throughput(Throughput::Elements(np as u64));
        group.bench_with_input(BenchmarkId::from_parameter(np), &np, |b, _| {
            b.iter(|| match opt.step(&mut eval) {
                Ok(stats) => black_box(stats),
                Err(e) => panic!("step: {e}"),
            });
        });
        // The optimiser's own share, apart from Counted's allocation of the result batch.
        let last = &opt.history()[opt.history().len() - 1].timing;
        eprintln!(
            "NP {np}: trials {:.0} ns + selection {:.0} ns per candidate (evaluate {:.0} ns)",
            last.trials_s * 1e9 / np as f64,
            last.select_s * 1e9 / np as f64,
            last.evaluate_s * 1e9 / np as f64,
        );
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = generation
}
criterion_main!(benches);
