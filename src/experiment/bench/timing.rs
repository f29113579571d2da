//! Timing one row: the seeded batches, the timed generations and their statistics, the
//! optimiser's own overhead, and [`Measure`], which turns the samples into a [`BenchRow`]; apart
//! from the loop in `mod.rs` that decides what to measure.

use std::hint::black_box;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::host::peak_rss_mib;
use super::report::{BenchRow, Ceiling, ScalarReference};
use crate::de::{DeSettings, Optimizer};
use crate::eval::Backend;
use crate::eval::{Counted, Evaluator, GENES};
use crate::model::cost::CostSummary;
use crate::numerics::error::Result;
use crate::scenario::{Scenario, ScenarioSpec};

/// Median, minimum and maximum of a sample (empty: zeros).
pub(super) fn stats(samples: &[f64]) -> (f64, f64, f64) {
    let s = crate::numerics::stats::sorted(samples);
    match (s.first(), s.last()) {
        (Some(&lo), Some(&hi)) => (crate::numerics::stats::median_of_sorted(&s), lo, hi),
        _ => (0.0, 0.0, 0.0),
    }
}

/// Seeded random gains in the scenario's DE box (k3 ≤ k4 repaired by swapping), as DE's
/// random initial population draws them.
pub fn random_batch(scenario: &Scenario, rows: usize, seed: u64) -> Vec<f64> {
    let c = &scenario.spec.controller;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(rows * GENES);
    for _ in 0..rows {
        let mut k: [f64; GENES] =
            std::array::from_fn(|g| c.lower[g] + rng.random::<f64>() * (c.upper[g] - c.lower[g]));
        if k[3] > k[4] {
            k.swap(3, 4);
        }
        out.extend_from_slice(&k);
    }
    out
}

/// The candidates of a bench row of NP `pop`: [`random_batch`] seeded by the row, so a front
/// end can time the very batch `detune bench` times.
pub fn row_batch(scenario: &Scenario, pop: usize) -> Vec<f64> {
    random_batch(scenario, pop, super::config::SEED ^ pop as u64)
}

/// The paper circle with `duration_s`.
pub(super) fn scenario(duration_s: f64) -> Result<Scenario> {
    let mut spec = ScenarioSpec::builtin("paper-circle")?;
    spec.simulation.duration_s = duration_s;
    spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(duration_s);
    Scenario::resolve(spec, None, None)
}

/// The timed generations of one row [s]: wall time, the device's own time where the evaluator
/// measures one (the GPU kernel by timestamps), and the dispatches per generation of a device.
pub(super) struct Samples {
    pub(super) wall: Vec<f64>,
    pub(super) device: Option<Vec<f64>>,
    pub(super) dispatches_per_generation: Option<f64>,
}

/// Times `reps` generations of `eval` on `genomes` after one warm-up.
pub(super) fn time_generations(
    eval: &mut dyn Evaluator,
    genomes: &[f64],
    reps: Option<usize>,
) -> Result<Samples> {
    let mut counted = Counted::new(eval);
    let t = Instant::now();
    black_box(counted.evaluate(genomes)?);
    let warm = t.elapsed().as_secs_f64();
    let reps = reps.unwrap_or(if warm > 2.0 { 3 } else { 5 });
    let mut wall = Vec::with_capacity(reps);
    let kernel = |c: &Counted<'_>| c.device_counters().and_then(|d| d.kernel_seconds);
    let mut device = kernel(&counted).map(|_| Vec::with_capacity(reps));
    let first = counted.device_counters();
    for _ in 0..reps {
        let before = kernel(&counted);
        let t = Instant::now();
        black_box(counted.evaluate(genomes)?);
        wall.push(t.elapsed().as_secs_f64());
        if let (Some(samples), Some(b), Some(a)) = (&mut device, before, kernel(&counted)) {
            samples.push(a - b);
        }
    }
    let dispatches_per_generation = match (first, counted.device_counters()) {
        (Some(a), Some(b)) => Some((b.dispatches - a.dispatches) as f64 / reps.max(1) as f64),
        _ => None,
    };
    Ok(Samples {
        wall,
        device,
        dispatches_per_generation,
    })
}

/// Scores every genome J = 0, feasible, at once: every trial replaces its parent, the most
/// copying selection can do, and the generation time is the optimiser's own.
struct NoopEvaluator;

impl Evaluator for NoopEvaluator {
    fn describe(&self) -> String {
        "no-op".into()
    }

    fn evaluate(&mut self, _genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        out.fill(CostSummary {
            feasible: true,
            ..CostSummary::default()
        });
        Ok(())
    }
}

/// The optimiser's own time per candidate at population `pop` [µs]: median wall time of a DE
/// generation with a no-op evaluator, divided by NP.
pub fn de_overhead_us(scenario: &Scenario, pop: usize) -> Result<f64> {
    let bounds = crate::experiment::ismc_bounds(&scenario.spec.controller)?;
    let settings = DeSettings {
        pop: pop.max(DeSettings::default().strategy.min_pop()),
        ..DeSettings::default()
    };
    let np = settings.pop;
    let mut opt = Optimizer::new(settings, bounds, None)?;
    let mut noop = NoopEvaluator;
    let mut eval = Counted::new(&mut noop);
    opt.initialize(&mut eval)?;
    opt.step(&mut eval)?;
    // Enough generations for a stable median at small NP, few at large NP.
    let reps = (2_000_000 / np).clamp(3, 200);
    let mut samples = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        black_box(opt.step(&mut eval)?);
        samples.push(t.elapsed().as_secs_f64());
    }
    Ok(stats(&samples).0 * 1e6 / np as f64)
}

/// What every row is measured against: the FMA peaks, the flop count and the scalar reference
/// of the same run.
pub(super) struct Measure {
    pub(super) reps: Option<usize>,
    /// Flops per instance-step, f64 and f32.
    pub(super) flops_per_step: [f64; 2],
    /// The FMA peaks each row's fraction is against.
    pub(super) ceiling: Ceiling,
    pub(super) threads: usize,
    pub(super) scalar_reference: Option<ScalarReference>,
}

impl Measure {
    /// Times `eval` on `genomes` (NP rows, each `members` runs of `steps` steps).
    #[allow(
        clippy::too_many_arguments,
        reason = "the coordinates of one table row"
    )]
    pub(super) fn row(
        &self,
        backend: Backend,
        eval: &mut dyn Evaluator,
        genomes: &[f64],
        members: usize,
        steps: usize,
        duration_s: f64,
        threads: usize,
        de_overhead_us: f64,
    ) -> Result<BenchRow> {
        let pop = genomes.len() / GENES;
        let timed = time_generations(eval, genomes, self.reps)?;
        let samples = timed.wall;
        let (median, min, max) = stats(&samples);
        let instance_steps = (pop * members * steps) as f64;
        let rate = instance_steps / median;
        let kernel_s = timed.device.filter(|d| !d.is_empty()).map(|d| stats(&d).0);
        let precision = usize::from(backend.is_f32());
        let peak = self.ceiling.peak(backend.is_f32(), threads == 1);
        let gflops = rate * self.flops_per_step[precision] / 1e9;
        Ok(BenchRow {
            backend: backend.name(),
            pop,
            members,
            threads,
            duration_s,
            steps,
            instance_steps_per_s: rate,
            generation_s: median,
            generation_min_s: min,
            generation_max_s: max,
            spread_pct: 100.0 * (max - min) / median,
            reps: samples.len(),
            de_overhead_us,
            peak_rss_mib: peak_rss_mib(),
            gflops,
            ceiling_fraction: gflops / peak,
            speedup_vs_scalar: (threads == self.threads)
                .then_some(self.scalar_reference)
                .flatten()
                .map(|r| rate / r.instance_steps_per_s),
            speedup_vs_1_thread: None,
            kernel_generation_s: kernel_s,
            dispatches_per_generation: timed.dispatches_per_generation,
            kernel_instance_steps_per_s: kernel_s.map(|k| instance_steps / k.max(1e-12)),
        })
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_range() {
        assert_eq!(stats(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(stats(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0, 4.0));
        assert_eq!(stats(&[]), (0.0, 0.0, 0.0));
    }
}
