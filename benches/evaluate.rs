//! Batch evaluation per backend × population: one DE generation's worth of paper-circle runs
//! (random gains in the DE box), throughput in instance-steps (NP × N per batch).
//!
//! Groups: `evaluate` (cpu-f64 and cpu-f32 SIMD lanes, NP 64 and 1024, all cores), `scalar`
//! (the scalar f64 reference at NP 64), `lane_layout` (one vector per chunk against the two
//! interleaved vectors the CPU backend uses, one thread), `gpu` (NP 64 and 1024; skipped, with a
//! note, without an adapter) and `ensemble` (NP 64 × 16 seas, a robust-tuning generation, per
//! backend). Runs are 300 s (3000 steps) so a sample stays well under a
//! second; `detune bench` measures the full 1500 s.

#![allow(
    missing_docs,
    reason = "criterion_group! and criterion_main! generate undocumented items"
)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use detune::eval::lanes::{evaluate_chunks, LanePath};
use detune::eval::Backend;
use detune::eval::Evaluator;
use detune::experiment::bench::ensemble_evaluator;
use detune::model::cost::CostSummary;
use detune::numerics::real::{Interleave, Lanes};
use detune::scenario::ensemble::EnsembleSpec;
use detune::scenario::{Scenario, ScenarioSpec};
use detune::sim::SimParams;
use wide::{f32x8, f64x4};

const DURATION_S: f64 = 300.0;

fn scenario() -> Scenario {
    let mut spec = match ScenarioSpec::builtin("paper-circle") {
        Ok(s) => s,
        Err(e) => panic!("paper-circle: {e}"),
    };
    spec.simulation.duration_s = DURATION_S;
    spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(DURATION_S);
    match Scenario::resolve(spec, None, None) {
        Ok(s) => s,
        Err(e) => panic!("scenario: {e}"),
    }
}

/// `rows` gain vectors spread over the DE box (a fixed low-discrepancy walk, k3 ≤ k4).
fn genomes(sc: &Scenario, rows: usize) -> Vec<f64> {
    let c = &sc.spec.controller;
    let mut out = Vec::with_capacity(rows * 6);
    for i in 0..rows {
        let mut k: [f64; 6] = std::array::from_fn(|g| {
            let u = ((i as f64 + 0.5) * (0.618_034 + 0.1 * g as f64)).fract();
            c.lower[g] + u * (c.upper[g] - c.lower[g])
        });
        if k[3] > k[4] {
            k.swap(3, 4);
        }
        out.extend_from_slice(&k);
    }
    out
}

fn evaluator(b: Backend, sc: &Scenario, threads: usize) -> Box<dyn Evaluator> {
    match b.batch(sc, threads) {
        Ok(e) => e,
        Err(e) => panic!("{}: {e}", b.name()),
    }
}

fn batches(c: &mut Criterion) {
    let sc = scenario();
    let steps = sc.steps() as u64;
    let mut group = c.benchmark_group("evaluate");
    group.sample_size(10);
    for backend in [Backend::CpuF64, Backend::CpuF32] {
        let mut eval = evaluator(backend, &sc, 0);
        for pop in [64usize, 1024] {
            let g = genomes(&sc, pop);
            let mut out = vec![CostSummary::default(); pop];
            group.throughput(Throughput::Elements(pop as u64 * steps));
            group.bench_with_input(BenchmarkId::new(backend.name(), pop), &pop, |b, _| {
                b.iter(|| match eval.evaluate(black_box(&g), &mut out) {
                    Ok(()) => black_box(out[0].j),
                    Err(e) => panic!("evaluate: {e}"),
                })
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("scalar");
    group.sample_size(10);
    let mut eval = evaluator(Backend::CpuScalar, &sc, 0);
    let pop = 64;
    let g = genomes(&sc, pop);
    let mut out = vec![CostSummary::default(); pop];
    group.throughput(Throughput::Elements(pop as u64 * steps));
    group.bench_function(BenchmarkId::new("cpu-scalar", pop), |b| {
        b.iter(|| match eval.evaluate(black_box(&g), &mut out) {
            Ok(()) => black_box(out[0].j),
            Err(e) => panic!("evaluate: {e}"),
        })
    });
    group.finish();

    let mut group = c.benchmark_group("gpu");
    group.sample_size(10);
    match Backend::Gpu.batch(&sc, 0) {
        Ok(mut eval) => {
            for pop in [64usize, 1024] {
                let g = genomes(&sc, pop);
                let mut out = vec![CostSummary::default(); pop];
                group.throughput(Throughput::Elements(pop as u64 * steps));
                group.bench_with_input(BenchmarkId::new("gpu", pop), &pop, |b, _| {
                    b.iter(|| match eval.evaluate(black_box(&g), &mut out) {
                        Ok(()) => black_box(out[0].j),
                        Err(e) => panic!("evaluate: {e}"),
                    })
                });
            }
        }
        Err(e) => eprintln!("gpu group skipped: {e}"),
    }
    group.finish();
}

/// Robust tuning: one generation of NP 64 candidates over 16 drawn seas (1024 runs) per
/// backend, as `tune --ensemble 16` batches it.
fn ensembles(c: &mut Criterion) {
    let sc = scenario();
    let seas = match EnsembleSpec::default().draw(&sc, 16, 7) {
        Ok(m) => m,
        Err(e) => panic!("ensemble: {e}"),
    };
    let pop = 64;
    let g = genomes(&sc, pop);
    let mut group = c.benchmark_group("ensemble");
    group.sample_size(10);
    group.throughput(Throughput::Elements(
        (pop * seas.len()) as u64 * sc.steps() as u64,
    ));
    for backend in [Backend::CpuF64, Backend::CpuF32, Backend::Gpu] {
        let mut eval = match ensemble_evaluator(backend, &seas, 0) {
            Some(Ok(e)) => e,
            Some(Err(e)) => {
                eprintln!("ensemble {} skipped: {e}", backend.name());
                continue;
            }
            None => continue,
        };
        let mut out = vec![CostSummary::default(); pop];
        group.bench_function(BenchmarkId::new(backend.name(), pop * seas.len()), |b| {
            b.iter(|| match eval.evaluate(black_box(&g), &mut out) {
                Ok(()) => black_box(out[0].j),
                Err(e) => panic!("evaluate: {e}"),
            })
        });
    }
    group.finish();
}

fn layout<V: Lanes>(c: &mut Criterion, name: &str, pop: usize) {
    let sc = scenario();
    let p = match SimParams::<V>::new(&sc) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    let scalar = match SimParams::<V::Elem>::new(&sc) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    let Some(path) = LanePath::new(&scalar.legs) else {
        panic!("the paper circle is one leg")
    };
    let g = genomes(&sc, pop);
    let mut out = vec![CostSummary::default(); pop];
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    };
    let mut group = c.benchmark_group("lane_layout");
    group.sample_size(10);
    group.throughput(Throughput::Elements((pop * sc.steps()) as u64));
    group.bench_function(BenchmarkId::new(name, pop), |b| {
        b.iter(|| pool.install(|| evaluate_chunks(&p, &path, black_box(&g), &mut out).unwrap()))
    });
    group.finish();
}

fn layouts(c: &mut Criterion) {
    layout::<f64x4>(c, "f64x4", 256);
    layout::<Interleave<f64x4, 2>>(c, "2xf64x4", 256);
    layout::<f32x8>(c, "f32x8", 256);
    layout::<Interleave<f32x8, 2>>(c, "2xf32x8", 256);
}

criterion_group!(benches, batches, ensembles, layouts);
criterion_main!(benches);
