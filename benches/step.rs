//! One closed-loop RK4 step (f64 reference and f32) and one full 1500 s paper-circle run.
//! Throughput is reported in instance-steps (one RK4 step of one ship with its controller and
//! cost update).

#![allow(
    missing_docs,
    reason = "criterion_main! generates an undocumented main"
)]

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use detune::numerics::real::Scalar;
use detune::scenario::{Scenario, ScenarioSpec};
use detune::sim::{rk4_step, simulate, NoSink, SimParams};

fn scenario() -> Scenario {
    Scenario::resolve(ScenarioSpec::builtin("paper-circle").unwrap(), None, None).unwrap()
}

fn bench_step<T: Scalar>(c: &mut Criterion, name: &str) {
    let sc = scenario();
    let p = SimParams::<T>::new(&sc).unwrap();
    let gains = sc.spec.controller.baseline_gains.map(T::from_f64);
    let mut group = c.benchmark_group("model_step");
    group.throughput(Throughput::Elements(1));
    group.bench_function(name, |b| {
        let mut s = p.initial;
        let mut k = 0;
        b.iter(|| {
            s = rk4_step(&p, &p.legs[0], &gains, black_box(&s), k).state;
            k = (k + 1) % 1000;
            if k == 0 {
                s = p.initial;
            }
        })
    });
    group.finish();
}

/// Closed-loop steps in both precisions.
fn steps(c: &mut Criterion) {
    bench_step::<f64>(c, "f64");
    bench_step::<f32>(c, "f32");
}

/// A whole 1500 s paper-circle run.
fn full_run(c: &mut Criterion) {
    let sc = scenario();
    let p = SimParams::<f64>::new(&sc).unwrap();
    let gains = sc.spec.controller.baseline_gains;
    let mut group = c.benchmark_group("paper_circle_run");
    group.throughput(Throughput::Elements(p.steps as u64));
    group.sample_size(20);
    group.bench_function("f64_1500s", |b| {
        b.iter(|| simulate(&p, black_box(&gains), &mut NoSink))
    });
    group.finish();
}

criterion_group!(benches, steps, full_run);

criterion_main!(benches);
