//! `adapt --voyages` on the GPU: every voyage's generation in one batch, each voyage's outcome
//! the one it gets alone.

use std::ops::ControlFlow;
use std::sync::Arc;

use detune::de::DeSettings;
use detune::eval::gpu::{GpuHorizonEvaluator, GpuVoyageHorizons};
use detune::eval::VoyageHorizons;
use detune::experiment::adapt::{compare_adaptive, AdaptSettings, FixedGains, Watch};
use detune::experiment::voyages::{run_voyages, Fleet};
use detune::scenario::ensemble::EnsembleSpec;
use detune::scenario::voyages::VoyagesSpec;

use super::{shared_device, shared_gpu};
use crate::common::builtin;

/// Three short voyages batched on one GPU equal, bit for bit, each voyage re-tuned alone on its
/// own GPU horizon evaluator, and every batch held all three: as many batches as one voyage
/// makes evaluations.
#[test]
fn batched_gpu_voyages_equal_each_voyage_alone() {
    let Some(device) = shared_device("batched_gpu_voyages_equal_each_voyage_alone") else {
        return;
    };
    let base = builtin("paper-circle", Some(200.0));
    let voyages = VoyagesSpec {
        count: 3,
        seed: 9,
        ..VoyagesSpec::default()
    };
    let departure = EnsembleSpec::default();
    let drawn = voyages.draw(&base, &departure).unwrap();
    let (settings, offline) = crate::voyages::short_retuning(0);
    // The fixed controllers' tunes run on the CPU whatever the backend: given here, so the
    // test measures only what the GPU does.
    let baseline = base.spec.controller.baseline_gains;
    let fixed = FixedGains {
        departure: Some(baseline),
        oracle: Some(baseline),
    };
    let shared = Arc::new(GpuVoyageHorizons::with_device(device.clone(), &drawn).unwrap());
    let horizons = VoyageHorizons::Batched(Arc::clone(&shared));
    assert!(horizons.batched());
    let report = run_voyages(
        &base,
        &voyages,
        &departure,
        &settings,
        &offline,
        &horizons,
        &[fixed; 3],
        &|_| ControlFlow::Continue(()),
    )
    .unwrap();
    assert_eq!(report.record.outcomes.len(), 3);
    let mut evaluations_alone = Vec::new();
    for (i, (outcome, voyage)) in report.record.outcomes.iter().zip(&drawn).enumerate() {
        let mut own = settings.clone();
        own.de.seed += i as u64;
        own.threads = 1;
        let mut alone = GpuHorizonEvaluator::with_device(device.clone(), voyage).unwrap();
        let c = compare_adaptive(
            voyage,
            &own,
            &mut alone,
            fixed,
            &offline,
            Watch::QUIET,
            |_| ControlFlow::Continue(()),
        )
        .unwrap();
        for (a, b) in outcome.runs.iter().zip(&c.runs) {
            assert_eq!(a.cost, b.cost, "voyage {i}: {}", a.label);
        }
        let calls: u64 = c
            .adaptive
            .retunes
            .iter()
            .map(|r| r.evaluations / settings.de.pop as u64)
            .sum();
        evaluations_alone.push(calls);
    }
    assert!(evaluations_alone.iter().all(|&c| c == evaluations_alone[0]));
    assert_eq!(shared.batches(), evaluations_alone[0]);

    // A rank's share of the voyages (`adapt --voyages --mpi`) batched on its own: its horizons
    // are numbered by place in the share, and each voyage's outcome is the whole run's.
    let chosen = [2, 0];
    let ours: Vec<_> = chosen.iter().map(|&i| drawn[i].clone()).collect();
    let share_horizons = VoyageHorizons::Batched(Arc::new(
        GpuVoyageHorizons::with_device(device.clone(), &ours).unwrap(),
    ));
    let fleet = Fleet {
        settings: &settings,
        offline_de: &offline,
        fixed: &[fixed; 3],
    };
    let share = fleet
        .sail(&drawn, &chosen, &share_horizons, &|_| {
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(share.outcomes.len(), 2);
    for o in &share.outcomes {
        let whole = &report.record.outcomes[o.index];
        for (a, b) in o.runs.iter().zip(&whole.runs) {
            assert_eq!(
                a.cost, b.cost,
                "voyage {} of the share: {}",
                o.index, a.label
            );
        }
    }
}

/// `detune adapt --voyages 2 --backend gpu` runs end to end and names the batched backend.
#[test]
fn adapt_voyages_cli_batches_on_the_gpu() {
    let Some(held) = shared_gpu("adapt_voyages_cli_batches_on_the_gpu") else {
        return;
    };
    // Held while the child runs, so no other GPU test shares the device with it.
    let _held = held;
    let dir = crate::common::temp_dir("voyages-gpu-cli");
    let mut args = vec!["adapt", "--voyages", "2", "--offline-generations", "1"];
    args.extend(crate::adapt::SHORT_VOYAGE);
    args.extend(["--backend", "gpu", "--json", "--out", dir.to_str().unwrap()]);
    let out = crate::common::detune(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = crate::common::json_stdout(&out);
    assert_eq!(v["outcomes"].as_array().unwrap().len(), 2);
    let backend = v["backend"].as_str().unwrap_or_default();
    assert!(backend.starts_with("gpu horizons of every voyage"), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A measurement, not a check (ignored unless asked for): `DETUNE_VOYAGES` (default 16) voyages
/// of 300 s with the default re-tuning (docs/model.md §8.7), their horizons
/// batched on the GPU against the same voyages one by one, each on its own GPU horizon
/// evaluator (its kernel built once per voyage, as separate `adapt` runs would). The fixed
/// controllers' gains are given, so only the re-tuning is timed; both ways give the same
/// costs, bit for bit.
/// `WGPU_BACKEND=vulkan NODEVICE_SELECT=1 cargo test --release --test integration voyages_batched_against_one_by_one -- --ignored --nocapture`
#[test]
#[ignore = "a measurement, not a check: run it explicitly"]
fn voyages_batched_against_one_by_one() {
    let Some(mut held) = shared_gpu("voyages_batched_against_one_by_one") else {
        return;
    };
    // `held` stays held: no other GPU test runs on the device meanwhile.
    let device = held.context_mut().device().clone();
    let count: usize = std::env::var("DETUNE_VOYAGES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(16);
    let base = builtin("paper-circle-changing", Some(300.0));
    let voyages = VoyagesSpec {
        count,
        seed: 5,
        changes: [1, 1],
        ..VoyagesSpec::default()
    };
    let departure = EnsembleSpec::default();
    let drawn = voyages.draw(&base, &departure).unwrap();
    let baseline = base.spec.controller.baseline_gains;
    let fixed = vec![
        FixedGains {
            departure: Some(baseline),
            oracle: Some(baseline),
        };
        count
    ];
    let settings = AdaptSettings::default();
    let offline = DeSettings::default();
    let timed = |horizons: &VoyageHorizons, threads: usize| {
        let s = AdaptSettings {
            threads,
            ..settings.clone()
        };
        let started = std::time::Instant::now();
        let report = run_voyages(
            &base,
            &voyages,
            &departure,
            &s,
            &offline,
            horizons,
            &fixed,
            &|_| ControlFlow::Continue(()),
        )
        .unwrap();
        (started.elapsed().as_secs_f64(), report)
    };
    let batched = VoyageHorizons::Batched(Arc::new(
        GpuVoyageHorizons::with_device(device, &drawn).unwrap(),
    ));
    let one_by_one = VoyageHorizons::PerVoyage(detune::eval::Backend::Gpu);
    let (batched_s, a) = timed(&batched, 0);
    // Said at once, so a run cut short by a timeout still has it.
    crate::common::note(&format!("{count} voyages batched: {batched_s:.2} s"));
    let (alone_s, b) = timed(&one_by_one, 1);
    for (x, y) in a.record.outcomes.iter().zip(&b.record.outcomes) {
        for (p, q) in x.runs.iter().zip(&y.runs) {
            assert_eq!(p.cost, q.cost, "voyage {}: {}", x.index, p.label);
        }
    }
    crate::common::note(&format!(
        "{count} voyages of 300 s on {}: batched {batched_s:.2} s, one by one {alone_s:.2} s, \
         ratio {:.2}",
        batched.describe(),
        alone_s / batched_s
    ));
}
