//! `detune bench`: throughput of the evaluators, the optimiser's own overhead, and how close
//! the CPU backend runs to this machine's floating-point ceiling.
//!
//! Unit: **instance-steps per second**, one RK4 step of one ship with its controller and cost
//! update (docs/model.md §9), counted as NP × N per generation (N = duration / dt; a run that stops early
//! still counts N, so the figure is what a DE generation of NP candidates costs).
//!
//! For each backend and population: one warm-up generation, then the median of several timed
//! generations (one batch of NP paper-circle runs with seeded random gains in the DE box) and
//! their spread; the DE overhead per candidate (an [`Optimizer`] generation with a no-op
//! evaluator: trial construction, the batch check, selection and statistics); the process's
//! peak resident memory (`VmHWM`). The same run measures the scalar f64 reference, a
//! one-thread row per SIMD backend (the thread scaling), the FMA peak of this CPU
//! ([`peak_gflops`]) and the operation count of one instance-step ([`count_instance_step`]),
//! so every ratio it prints comes from one run on one machine.
//!
//! Adding a backend is one arm of [`BenchBackend::evaluator`]; without a GPU adapter the GPU
//! row is skipped with a note (or is an error when `--backend gpu` asks for it alone).

use std::cell::RefCell;
use std::hint::black_box;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use wide::{f32x8, f64x4};

use crate::de::{DeSettings, Optimizer};
use crate::eval::{Backend, EnsembleEvaluator};
use crate::eval::{Counted, Evaluator, GENES};
use crate::model::cost::{CostAccumulator, CostSummary};
use crate::numerics::error::{Error, Result};
use crate::numerics::real::Real;
use crate::scenario::ensemble::{Aggregate, EnsembleSpec};
use crate::scenario::{Scenario, ScenarioSpec};
use crate::sim::{rk4_step, sample_cost, SimParams};

/// Instance-steps per generation above which the default duration is shortened (NP > 1024), so
/// the default bench stays within a few minutes on two cores.
pub const GENERATION_BUDGET: f64 = 1.5e7;

/// Duration of the paper circle up to NP 1024 [s] (the paper's run length).
pub const FULL_DURATION_S: f64 = 1500.0;

/// Largest population `--pop` accepts.
pub const MAX_BENCH_POP: usize = 1 << 20;

/// Members of the default robust-tuning row.
pub const DEFAULT_ENSEMBLE: usize = 64;

/// Population of the default robust-tuning row.
pub const DEFAULT_ENSEMBLE_POP: usize = 64;

/// Largest ensemble `--ensemble` accepts (what `tune --ensemble` accepts).
pub const MAX_BENCH_ENSEMBLE: usize = 4096;

/// Seed of the robust-tuning rows' seas.
const ENSEMBLE_SEED: u64 = 7;

/// Rows of the scalar reference measurement.
const SCALAR_REFERENCE_POP: usize = 64;

/// Population of the one-thread rows (the thread scaling), or the largest listed below it.
const SCALING_POP: usize = 1024;

/// Seed of the benchmark's random gains.
const SEED: u64 = 2021;

/// An evaluator the bench can measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum BenchBackend {
    /// SIMD lanes, f64 (four per chunk).
    #[serde(rename = "cpu-f64")]
    CpuF64,
    /// SIMD lanes, f32 (eight per chunk).
    #[serde(rename = "cpu-f32")]
    CpuF32,
    /// The scalar f64 reference (libm, one run per row).
    #[serde(rename = "cpu-scalar")]
    CpuScalar,
    /// The WGSL compute backend.
    #[serde(rename = "gpu")]
    Gpu,
}

impl BenchBackend {
    /// The names `--backend` accepts: groups first, then single backends.
    pub const NAMES: [&'static str; 6] = ["all", "cpu", "gpu", "cpu-f64", "cpu-f32", "cpu-scalar"];

    /// The name in tables and JSON.
    pub fn name(self) -> &'static str {
        match self {
            BenchBackend::CpuF64 => "cpu-f64",
            BenchBackend::CpuF32 => "cpu-f32",
            BenchBackend::CpuScalar => "cpu-scalar",
            BenchBackend::Gpu => "gpu",
        }
    }

    /// `--backend` values: `all` (every backend this build has), `cpu` (cpu-f64 and cpu-f32),
    /// `gpu`, or one backend by name.
    pub fn parse(name: &str) -> Result<Vec<BenchBackend>> {
        use BenchBackend::*;
        Ok(match name {
            "all" => vec![CpuF64, CpuF32, Gpu],
            "cpu" => vec![CpuF64, CpuF32],
            "gpu" => vec![Gpu],
            "cpu-f64" => vec![CpuF64],
            "cpu-f32" => vec![CpuF32],
            "cpu-scalar" => vec![CpuScalar],
            _ => return Err(Error::unknown("--backend", name, &Self::NAMES)),
        })
    }

    /// Precision of the model arithmetic, for the FLOP ceiling.
    fn precision(self) -> Precision {
        match self {
            BenchBackend::CpuF32 | BenchBackend::Gpu => Precision::F32,
            BenchBackend::CpuF64 | BenchBackend::CpuScalar => Precision::F64,
        }
    }

    /// The backend in the registry.
    pub fn backend(self) -> Backend {
        match self {
            BenchBackend::CpuF64 => Backend::CpuF64,
            BenchBackend::CpuF32 => Backend::CpuF32,
            BenchBackend::CpuScalar => Backend::CpuScalar,
            BenchBackend::Gpu => Backend::Gpu,
        }
    }

    /// The evaluator for `scenario` on `threads` threads (0: all cores).
    pub fn evaluator(self, scenario: &Scenario, threads: usize) -> Result<Box<dyn Evaluator>> {
        self.backend().batch(scenario, threads)
    }

    /// The robust-tuning evaluator over `members` (mean J): population × members as one batch,
    /// as `detune tune --ensemble` runs it. `None` for the scalar reference, which has no
    /// ensemble path.
    pub fn ensemble_evaluator(
        self,
        members: &[Scenario],
        threads: usize,
    ) -> Option<Result<Box<dyn Evaluator>>> {
        if self == BenchBackend::CpuScalar {
            return None;
        }
        Some(self.backend().members(members, threads).and_then(|b| {
            EnsembleEvaluator::new(b, Aggregate::default()).map(|e| Box::new(e) as _)
        }))
    }
}

/// Floating-point precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Precision {
    F64,
    F32,
}

/// Validated `detune bench` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchConfig {
    /// Backends in order.
    pub backends: Vec<BenchBackend>,
    /// `all` was asked for: a backend this build lacks is skipped with a note, not an error.
    pub skip_missing: bool,
    /// Populations NP in order.
    pub pops: Vec<usize>,
    /// Simulated duration per run [s]; `None`: [`default_duration_s`].
    pub duration_s: Option<f64>,
    /// CPU threads (0: all cores).
    pub threads: usize,
    /// Timed generations per row (after one warm-up); `None`: 5, or 3 when a generation takes
    /// longer than 2 s.
    pub reps: Option<usize>,
    /// Ensemble sizes of the robust-tuning rows (empty: none).
    pub ensembles: Vec<usize>,
    /// Population of the robust-tuning rows.
    pub ensemble_pop: usize,
}

impl BenchConfig {
    /// Checks the raw flags: `backend` one of [`BenchBackend::NAMES`], `pops` a comma list of
    /// populations in [1, [`MAX_BENCH_POP`]], `duration` in [1, 1e5] s, `threads` in [1, 1024],
    /// `reps` in [1, 100].
    pub fn new(
        backend: &str,
        pops: &str,
        duration_s: Option<f64>,
        threads: Option<usize>,
        reps: Option<usize>,
    ) -> Result<Self> {
        let backends = BenchBackend::parse(backend)?;
        let list = parse_sizes(pops, MAX_BENCH_POP, |item| {
            Error::field(
                "--pop",
                item,
                format!("comma-separated populations, each in [1, {MAX_BENCH_POP}]"),
            )
        })?;
        if let Some(d) = duration_s {
            if !(d.is_finite() && (1.0..=1e5).contains(&d)) {
                return Err(Error::field("--duration", d, "[1, 100000] s"));
            }
        }
        if let Some(t) = threads {
            if !(1..=1024).contains(&t) {
                return Err(Error::field("--threads", t, "[1, 1024]"));
            }
        }
        if let Some(r) = reps {
            if !(1..=100).contains(&r) {
                return Err(Error::field("--reps", r, "[1, 100]"));
            }
        }
        Ok(BenchConfig {
            backends,
            skip_missing: backend == "all",
            pops: list,
            duration_s,
            threads: threads.unwrap_or(0),
            reps,
            ensembles: vec![DEFAULT_ENSEMBLE],
            ensemble_pop: DEFAULT_ENSEMBLE_POP,
        })
    }

    /// The robust-tuning rows: `members` a comma list of ensemble sizes, each in
    /// [1, [`MAX_BENCH_ENSEMBLE`]], or `none`; `pop` their population, in [4, [`MAX_BENCH_POP`]].
    pub fn with_ensembles(mut self, members: &str, pop: usize) -> Result<Self> {
        self.ensembles = if members.trim() == "none" {
            Vec::new()
        } else {
            parse_sizes(members, MAX_BENCH_ENSEMBLE, |item| {
                Error::field(
                    "--ensemble",
                    item,
                    format!(
                        "`none` or comma-separated ensemble sizes, each in [1, {MAX_BENCH_ENSEMBLE}]"
                    ),
                )
            })?
        };
        if !(4..=MAX_BENCH_POP).contains(&pop) {
            return Err(Error::field(
                "--ensemble-pop",
                pop,
                format!("[4, {MAX_BENCH_POP}]"),
            ));
        }
        self.ensemble_pop = pop;
        Ok(self)
    }
}

/// A comma list of sizes in [1, `max`], first occurrences in order; `bad` names the flag for an
/// item that is not one.
fn parse_sizes(list: &str, max: usize, bad: impl Fn(&str) -> Error) -> Result<Vec<usize>> {
    let mut sizes = Vec::new();
    for item in list.split(',').map(str::trim) {
        let n = item
            .parse::<usize>()
            .ok()
            .filter(|n| (1..=max).contains(n))
            .ok_or_else(|| bad(item))?;
        if !sizes.contains(&n) {
            sizes.push(n);
        }
    }
    Ok(sizes)
}

/// The default run length for population `pop` at step `dt` [s]: the full 1500 s up to NP 1024,
/// beyond that [`GENERATION_BUDGET`] instance-steps per generation (whole seconds, at least 10
/// steps).
pub fn default_duration_s(pop: usize, dt: f64) -> f64 {
    if pop <= 1024 {
        FULL_DURATION_S
    } else {
        (GENERATION_BUDGET * dt / pop as f64).floor().max(10.0 * dt)
    }
}

/// Median, minimum and maximum of a sample (empty: zeros).
fn stats(samples: &[f64]) -> (f64, f64, f64) {
    let mut s = samples.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        return (0.0, 0.0, 0.0);
    }
    let median = if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    };
    (median, s[0], s[n - 1])
}

/// One measured backend × population × thread count.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Backend name.
    pub backend: &'static str,
    /// Population NP (candidates per batch).
    pub pop: usize,
    /// Ensemble members each candidate runs in (1: the single paper scenario); a batch is
    /// NP × members runs.
    pub members: usize,
    /// Threads the evaluator ran on.
    pub threads: usize,
    /// Simulated duration per run [s].
    pub duration_s: f64,
    /// Steps per run N.
    pub steps: usize,
    /// NP × members × N / median generation time.
    pub instance_steps_per_s: f64,
    /// Median wall time of one generation (one batch evaluation) [s].
    pub generation_s: f64,
    /// Fastest timed generation [s].
    pub generation_min_s: f64,
    /// Slowest timed generation [s].
    pub generation_max_s: f64,
    /// (max − min) / median of the timed generations [%].
    pub spread_pct: f64,
    /// Timed generations.
    pub reps: usize,
    /// The optimiser's own time per candidate [µs] (median no-op generation / NP).
    pub de_overhead_us: f64,
    /// Process peak resident memory after this row [MiB] (VmHWM; grows monotonically).
    pub peak_rss_mib: Option<f64>,
    /// Model flops per second (instance-steps/s × flops per instance-step).
    pub gflops: f64,
    /// `gflops` over the measured FMA peak of this precision on the same threads.
    pub ceiling_fraction: f64,
    /// Instance-steps/s over the scalar f64 reference's (all threads).
    pub speedup_vs_scalar: Option<f64>,
    /// Instance-steps/s over the same backend's one-thread row at this population.
    pub speedup_vs_1_thread: Option<f64>,
}

/// The FMA peak of this CPU [GFLOP/s] (an FMA counts 2 flops).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ceiling {
    /// `f64x4` FMA chains on all bench threads.
    pub f64_gflops: f64,
    /// `f32x8` FMA chains on all bench threads.
    pub f32_gflops: f64,
    /// `f64x4` on one thread.
    pub f64_gflops_1_thread: f64,
    /// `f32x8` on one thread.
    pub f32_gflops_1_thread: f64,
    /// What was run.
    pub kernel: &'static str,
}

/// Everything one `detune bench` run measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// CPU model and core count.
    pub device: Device,
    /// The GPU the `gpu` rows ran on, when they ran.
    pub gpu: Option<GpuInfo>,
    /// `git rev-parse HEAD`, or "unknown".
    pub commit: String,
    /// Cargo profile: `debug` (debug assertions on) or `release`.
    pub profile: &'static str,
    /// SIMD features the binary was compiled for (x86-64-v3 by `.cargo/config.toml`).
    pub target_features: String,
    /// UTC start time, ISO 8601.
    pub date: String,
    /// Scenario measured.
    pub scenario: String,
    /// How the default duration was chosen.
    pub duration_rule: String,
    /// The measured rows.
    pub rows: Vec<BenchRow>,
    /// The scalar f64 reference: instance-steps/s on all threads.
    pub scalar_reference: Option<ScalarReference>,
    /// The FMA peak.
    pub ceiling: Ceiling,
    /// Operation count of one instance-step.
    pub op_counts: OpCounts,
    /// Flops of one instance-step in f64 and f32 (the lanes' transcendental implementations).
    pub flops_per_step: [f64; 2],
    /// Backends skipped, and why.
    pub notes: Vec<String>,
}

/// The adapter of the `gpu` rows.
#[derive(Debug, Clone, Serialize)]
pub struct GpuInfo {
    /// Name, backend and device type (`NVIDIA H100 80GB HBM3, Vulkan, DiscreteGpu`).
    pub adapter: String,
    /// Invocations per workgroup (`DETUNE_GPU_WORKGROUP_SIZE` overrides the default 64).
    pub workgroup_size: u32,
    /// Where the single-scenario rows read their params, `uniform` or `storage`
    /// (`DETUNE_GPU_PARAMS` forces one; ensembles of more members than a uniform holds use
    /// storage).
    pub params_memory: &'static str,
    /// Whether the device rounds WGSL `fma` once, as the CPU paths do
    /// ([`crate::eval::gpu::GpuDevice::fuses_fma`]; llvmpipe does not).
    pub fused_fma: bool,
}

/// The scalar reference measurement.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ScalarReference {
    /// Rows per batch.
    pub pop: usize,
    /// Threads.
    pub threads: usize,
    /// Simulated duration [s].
    pub duration_s: f64,
    /// Instance-steps per second (median generation).
    pub instance_steps_per_s: f64,
}

/// The machine.
#[derive(Debug, Clone, Serialize)]
pub struct Device {
    /// CPU model (`/proc/cpuinfo`).
    pub cpu: String,
    /// Logical cores available to this process.
    pub cores: usize,
}

/// Seeded random gains in the scenario's DE box (k3 ≤ k4 repaired by swapping), as DE's
/// random initial population draws them.
fn random_batch(scenario: &Scenario, rows: usize, seed: u64) -> Vec<f64> {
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

/// The paper circle with `duration_s`.
fn scenario(duration_s: f64) -> Result<Scenario> {
    let mut spec = ScenarioSpec::builtin("paper-circle")?;
    spec.simulation.duration_s = duration_s;
    spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(duration_s);
    Scenario::resolve(spec, None, None)
}

/// Times `reps` generations of `eval` on `genomes` after one warm-up; returns the samples [s].
fn time_generations(
    eval: &mut dyn Evaluator,
    genomes: &[f64],
    reps: Option<usize>,
) -> Result<Vec<f64>> {
    let mut counted = Counted::new(eval);
    let t = Instant::now();
    black_box(counted.evaluate(genomes)?);
    let warm = t.elapsed().as_secs_f64();
    let reps = reps.unwrap_or(if warm > 2.0 { 3 } else { 5 });
    let mut samples = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        black_box(counted.evaluate(genomes)?);
        samples.push(t.elapsed().as_secs_f64());
    }
    Ok(samples)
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
    let bounds = super::ismc_bounds(&scenario.spec.controller)?;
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

macro_rules! fma_kernel {
    ($name:ident, $v:ty, $lanes:expr) => {
        /// Runs independent FMA chains for `iters` rounds; returns the flops done.
        fn $name(iters: u64) -> f64 {
            // 12 chains: enough to cover 2 FMA pipes × 4-5 cycles latency, few enough to stay
            // in the 16 vector registers.
            const CHAINS: usize = 12;
            let a = black_box(<$v>::splat(0.999_99));
            let b = black_box(<$v>::splat(1e-6));
            let mut seed = <$v>::splat(1.0);
            let mut acc: [$v; CHAINS] = std::array::from_fn(|_| {
                seed += <$v>::splat(0.125);
                seed
            });
            for _ in 0..iters {
                for x in acc.iter_mut() {
                    *x = x.mul_add(a, b);
                }
            }
            black_box(acc);
            (iters as f64) * (CHAINS * $lanes * 2) as f64
        }
    };
}

fma_kernel!(fma_f64x4, f64x4, 4);
fma_kernel!(fma_f32x8, f32x8, 8);

/// The FMA throughput of `threads` threads (0: all cores) [GFLOP/s] in f64x4 and f32x8: every
/// thread runs independent `mul_add` chains at once, best of three runs of ≈ 0.2 s each.
pub fn peak_gflops(threads: usize) -> Result<(f64, f64)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
    let measure = |kernel: fn(u64) -> f64| {
        // Calibrate on one thread: double the rounds until a run takes 50 ms, then run 4×.
        let mut iters: u64 = 1 << 12;
        loop {
            let t = Instant::now();
            kernel(iters);
            if t.elapsed().as_secs_f64() >= 0.05 || iters >= 1 << 40 {
                break;
            }
            iters *= 2;
        }
        iters *= 4;
        // Best of three: a peak is what the machine can do, and other load only lowers it.
        (0..3)
            .map(|_| {
                let t = Instant::now();
                let flops: f64 = pool.broadcast(|_| kernel(iters)).iter().sum();
                flops / t.elapsed().as_secs_f64() / 1e9
            })
            .fold(0.0, f64::max)
    };
    Ok((measure(fma_f64x4), measure(fma_f32x8)))
}

/// Operations of the model at the [`Real`] level (every call of the physics code), from a
/// counting [`Real`] ([`CountedOps`]); transcendental calls count once each.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct OpCounts {
    /// Additions.
    pub add: f64,
    /// Subtractions.
    pub sub: f64,
    /// Multiplications.
    pub mul: f64,
    /// Fused multiply-adds (two flops each).
    pub fma: f64,
    /// Divisions.
    pub div: f64,
    /// Negations (a sign flip, not a flop).
    pub neg: f64,
    /// Square roots.
    pub sqrt: f64,
    /// `sin_cos` calls.
    pub sin_cos: f64,
    /// `atan2` calls.
    pub atan2: f64,
    /// `exp` calls.
    pub exp: f64,
    /// `tanh` calls.
    pub tanh: f64,
    /// abs, floor, min, max (not flops).
    pub abs_floor_min_max: f64,
    /// Comparisons (not flops).
    pub compare: f64,
    /// Selects (not flops).
    pub select: f64,
}

/// Flops of one call of the SIMD transcendentals (FMA = 2), counted from `wide` 0.7's
/// `sin_cos`, `atan2` and `exp` and this crate's lane `tanh` (its `exp` included); `[f64, f32]`.
pub const FLOPS_PER_CALL: [(&str, [f64; 2]); 4] = [
    ("sin_cos", [40.0, 26.0]),
    ("atan2", [34.0, 18.0]),
    ("exp", [35.0, 23.0]),
    ("tanh", [52.0, 39.0]),
];

impl OpCounts {
    /// Arithmetic flops (add, sub, mul, div, sqrt: 1 each; fused multiply-add: 2).
    pub fn arithmetic(&self) -> f64 {
        self.add + self.sub + self.mul + 2.0 * self.fma + self.div + self.sqrt
    }

    /// Flops of one instance-step with the transcendentals expanded per [`FLOPS_PER_CALL`];
    /// `f32` picks the single-precision column.
    pub fn flops(&self, f32: bool) -> f64 {
        let col = usize::from(f32);
        let calls = [self.sin_cos, self.atan2, self.exp, self.tanh];
        self.arithmetic()
            + calls
                .iter()
                .zip(FLOPS_PER_CALL)
                .map(|(n, (_, f))| n * f[col])
                .sum::<f64>()
    }

    /// The mean of `a` over `na` steps and `b` over `nb` steps.
    fn mean(a: &OpCounts, na: usize, b: &OpCounts, nb: usize) -> OpCounts {
        let n = (na + nb).max(1) as f64;
        let (na, nb) = (na as f64, nb as f64);
        let m = |x: f64, y: f64| (x * na + y * nb) / n;
        OpCounts {
            add: m(a.add, b.add),
            sub: m(a.sub, b.sub),
            mul: m(a.mul, b.mul),
            fma: m(a.fma, b.fma),
            div: m(a.div, b.div),
            neg: m(a.neg, b.neg),
            sqrt: m(a.sqrt, b.sqrt),
            sin_cos: m(a.sin_cos, b.sin_cos),
            atan2: m(a.atan2, b.atan2),
            exp: m(a.exp, b.exp),
            tanh: m(a.tanh, b.tanh),
            abs_floor_min_max: m(a.abs_floor_min_max, b.abs_floor_min_max),
            compare: m(a.compare, b.compare),
            select: m(a.select, b.select),
        }
    }
}

thread_local! {
    static TALLY: RefCell<OpCounts> = RefCell::new(OpCounts::default());
}

#[inline(always)]
fn tally(f: impl FnOnce(&mut OpCounts)) {
    TALLY.with(|t| f(&mut t.borrow_mut()));
}

/// An `f64` that counts every [`Real`] operation done on it (per thread), to count the
/// operations of the model from its own code.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct CountedOps(pub f64);

/// One more operation of a kind.
fn bump(count: &mut f64) {
    *count += 1.0;
}

macro_rules! tally_binop {
    ($tr:ident, $f:ident, $field:ident, $op:tt) => {
        impl $tr for CountedOps {
            type Output = CountedOps;
            fn $f(self, o: CountedOps) -> CountedOps {
                tally(|c| bump(&mut c.$field));
                CountedOps(self.0 $op o.0)
            }
        }
    };
}
tally_binop!(Add, add, add, +);
tally_binop!(Sub, sub, sub, -);
tally_binop!(Mul, mul, mul, *);
tally_binop!(Div, div, div, /);

impl Neg for CountedOps {
    type Output = CountedOps;
    fn neg(self) -> CountedOps {
        tally(|c| c.neg += 1.0);
        CountedOps(-self.0)
    }
}
impl AddAssign for CountedOps {
    fn add_assign(&mut self, o: CountedOps) {
        *self = *self + o;
    }
}
impl SubAssign for CountedOps {
    fn sub_assign(&mut self, o: CountedOps) {
        *self = *self - o;
    }
}
impl MulAssign for CountedOps {
    fn mul_assign(&mut self, o: CountedOps) {
        *self = *self * o;
    }
}

impl Real for CountedOps {
    type Mask = bool;
    fn from_f64(x: f64) -> Self {
        CountedOps(x)
    }
    fn mul_add(self, a: Self, b: Self) -> Self {
        tally(|c| c.fma += 1.0);
        CountedOps(self.0.mul_add(a.0, b.0))
    }
    fn flip_sign(self) -> Self {
        -self
    }
    fn sqrt(self) -> Self {
        tally(|c| c.sqrt += 1.0);
        CountedOps(self.0.sqrt())
    }
    fn sin_cos(self) -> (Self, Self) {
        tally(|c| c.sin_cos += 1.0);
        let (s, c) = self.0.sin_cos();
        (CountedOps(s), CountedOps(c))
    }
    fn atan2(self, x: Self) -> Self {
        tally(|c| c.atan2 += 1.0);
        CountedOps(self.0.atan2(x.0))
    }
    fn exp(self) -> Self {
        tally(|c| c.exp += 1.0);
        CountedOps(self.0.exp())
    }
    fn tanh(self) -> Self {
        tally(|c| c.tanh += 1.0);
        CountedOps(self.0.tanh())
    }
    fn abs(self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.abs())
    }
    fn floor(self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.floor())
    }
    fn min(self, o: Self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.min(o.0))
    }
    fn max(self, o: Self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.max(o.0))
    }
    fn gt(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 > o.0
    }
    fn lt(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 < o.0
    }
    fn ge(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 >= o.0
    }
    fn le(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 <= o.0
    }
    fn select(mask: bool, a: Self, b: Self) -> Self {
        tally(|c| c.select += 1.0);
        if mask {
            a
        } else {
            b
        }
    }
}

/// The operations of one instance-step of `scenario` (an RK4 step with the controller in every
/// stage, then the cost sample), averaged over a whole run: the cost update does a little more
/// in the last third of the run (its last-third statistics), so the counts of a step before and
/// after 2N/3 are weighted by how many steps fall on each side. The model is branch-free, so the
/// counts do not depend on the state.
pub fn count_instance_step(scenario: &Scenario) -> Result<OpCounts> {
    let p = SimParams::<CountedOps>::new(scenario)?;
    let gains = scenario.spec.controller.baseline_gains.map(CountedOps);
    let leg = &p.legs[0];
    let n = p.steps;
    let count_at = |k: usize| {
        let mut cost = CostAccumulator::new(&p.cost, p.initial.delta, true);
        TALLY.with(|t| *t.borrow_mut() = OpCounts::default());
        let s = rk4_step(&p, leg, &gains, &p.initial, k - 1);
        sample_cost(&p.cost, leg, &s, k, &mut cost);
        TALLY.with(|t| *t.borrow())
    };
    let early_steps = (2 * n) / 3;
    let late_steps = n - early_steps;
    let early = count_at(1);
    let late = count_at(n.max(1));
    Ok(OpCounts::mean(&early, early_steps, &late, late_steps))
}

/// CPU model from `/proc/cpuinfo` and the cores available.
pub fn device() -> Device {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Device { cpu, cores }
}

/// `git rev-parse HEAD` in the working directory, or "unknown".
pub fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Peak resident memory of this process [MiB] (`VmHWM` of `/proc/self/status`).
pub fn peak_rss_mib() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The current UTC time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_from_unix(secs)
}

/// `secs` after 1970-01-01T00:00:00Z as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian calendar,
/// the civil-from-days algorithm of H. Hinnant).
fn utc_from_unix(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let z = i64::try_from(days).unwrap_or(0) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

fn target_features() -> String {
    let f = [
        ("sse4.1", cfg!(target_feature = "sse4.1")),
        ("avx", cfg!(target_feature = "avx")),
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("avx512f", cfg!(target_feature = "avx512f")),
    ];
    let on: Vec<&str> = f.iter().filter(|(_, on)| *on).map(|(n, _)| *n).collect();
    if on.is_empty() {
        "baseline (no AVX)".into()
    } else {
        on.join("+")
    }
}

/// What every row is measured against: the FMA peaks, the flop count and the scalar reference
/// of the same run.
struct Measure {
    reps: Option<usize>,
    /// Flops per instance-step, f64 and f32.
    flops_per_step: [f64; 2],
    /// [precision][all threads, one thread] FMA peaks [GFLOP/s].
    peaks: [[f64; 2]; 2],
    threads: usize,
    scalar_reference: Option<ScalarReference>,
}

impl Measure {
    /// Times `eval` on `genomes` (NP rows, each `members` runs of `steps` steps).
    #[allow(
        clippy::too_many_arguments,
        reason = "the coordinates of one table row"
    )]
    fn row(
        &self,
        backend: BenchBackend,
        eval: &mut dyn Evaluator,
        genomes: &[f64],
        members: usize,
        steps: usize,
        duration_s: f64,
        threads: usize,
        de_overhead_us: f64,
    ) -> Result<BenchRow> {
        let pop = genomes.len() / GENES;
        let samples = time_generations(eval, genomes, self.reps)?;
        let (median, min, max) = stats(&samples);
        let rate = (pop * members * steps) as f64 / median;
        let precision = usize::from(backend.precision() == Precision::F32);
        let peak = self.peaks[precision][usize::from(threads == 1)];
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
        })
    }
}

/// Runs the bench; `log` receives one line per measurement as it finishes (progress).
pub fn run(cfg: &BenchConfig, log: &mut dyn FnMut(&str)) -> Result<BenchReport> {
    let date = utc_now();
    let base = scenario(FULL_DURATION_S)?;
    let dt = base.spec.simulation.dt_s;
    let device = device();
    let threads = if cfg.threads == 0 {
        device.cores
    } else {
        cfg.threads
    };

    // Every requested backend is built once before anything is measured, so a missing one
    // fails (or is skipped under `all`) at once.
    let mut backends = Vec::new();
    let mut notes = Vec::new();
    let mut gpu = None;
    for &b in &cfg.backends {
        let built = if b == BenchBackend::Gpu {
            gpu_info(&base).map(|info| gpu = Some(info))
        } else {
            b.evaluator(&base, threads).map(drop)
        };
        match built {
            Ok(()) => backends.push(b),
            Err(e) if cfg.skip_missing => notes.push(format!("{} skipped: {e}", b.name())),
            Err(e) => return Err(e),
        }
    }

    let op_counts = count_instance_step(&base)?;
    let flops_per_step = [op_counts.flops(false), op_counts.flops(true)];
    let (f64_peak, f32_peak) = peak_gflops(threads)?;
    let (f64_peak_1, f32_peak_1) = peak_gflops(1)?;
    let ceiling = Ceiling {
        f64_gflops: f64_peak,
        f32_gflops: f32_peak,
        f64_gflops_1_thread: f64_peak_1,
        f32_gflops_1_thread: f32_peak_1,
        kernel: "12 independent mul_add chains per thread (f64x4 / f32x8), FMA = 2 flops",
    };
    log(&format!(
        "FMA peak: f64 {:.1} GFLOP/s, f32 {:.1} GFLOP/s on {threads} threads",
        f64_peak, f32_peak
    ));

    let needs_scalar = backends.iter().any(|b| *b != BenchBackend::CpuScalar);
    let scalar_reference = if needs_scalar {
        let duration = cfg.duration_s.unwrap_or(FULL_DURATION_S);
        let sc = scenario(duration)?;
        let genomes = random_batch(&sc, SCALAR_REFERENCE_POP, SEED);
        let mut eval = BenchBackend::CpuScalar.evaluator(&sc, threads)?;
        let samples = time_generations(eval.as_mut(), &genomes, Some(3))?;
        let (median, _, _) = stats(&samples);
        let r = ScalarReference {
            pop: SCALAR_REFERENCE_POP,
            threads,
            duration_s: duration,
            instance_steps_per_s: (SCALAR_REFERENCE_POP * sc.steps()) as f64 / median,
        };
        log(&format!(
            "scalar f64 reference: {:.3e} instance-steps/s (NP {}, {} threads)",
            r.instance_steps_per_s, r.pop, r.threads
        ));
        Some(r)
    } else {
        None
    };

    let scaling_pop = cfg
        .pops
        .iter()
        .copied()
        .filter(|&p| p <= SCALING_POP)
        .max()
        .or_else(|| cfg.pops.iter().copied().min());

    let measure = Measure {
        reps: cfg.reps,
        flops_per_step,
        peaks: [[f64_peak, f64_peak_1], [f32_peak, f32_peak_1]],
        threads,
        scalar_reference,
    };
    let mut rows: Vec<BenchRow> = Vec::new();
    for &pop in &cfg.pops {
        let duration = cfg
            .duration_s
            .unwrap_or_else(|| default_duration_s(pop, dt));
        let sc = scenario(duration)?;
        let genomes = random_batch(&sc, pop, SEED ^ pop as u64);
        let de_us = de_overhead_us(&sc, pop)?;
        for &b in &backends {
            let mut thread_counts = vec![threads];
            // The GPU backend takes no thread count: a one-thread row would measure nothing new.
            let cpu_simd = !matches!(b, BenchBackend::CpuScalar | BenchBackend::Gpu);
            if threads > 1 && Some(pop) == scaling_pop && cpu_simd {
                thread_counts.push(1);
            }
            for &t in &thread_counts {
                let mut eval = b.evaluator(&sc, t)?;
                let row = measure.row(
                    b,
                    eval.as_mut(),
                    &genomes,
                    1,
                    sc.steps(),
                    duration,
                    t,
                    de_us,
                )?;
                log(&format!(
                    "{} NP {} {} threads: {:.3e} instance-steps/s, {:.3} s/generation",
                    row.backend, pop, t, row.instance_steps_per_s, row.generation_s
                ));
                rows.push(row);
            }
        }
    }
    // Robust tuning: NP candidates × members seas per generation, as `tune --ensemble` batches
    // them.
    for &members in &cfg.ensembles {
        let pop = cfg.ensemble_pop;
        let duration = cfg
            .duration_s
            .unwrap_or_else(|| default_duration_s(pop * members, dt));
        let sc = scenario(duration)?;
        let seas = EnsembleSpec::default().draw(&sc, members, ENSEMBLE_SEED)?;
        let genomes = random_batch(&sc, pop, SEED ^ pop as u64);
        let de_us = de_overhead_us(&sc, pop)?;
        for &b in &backends {
            let Some(eval) = b.ensemble_evaluator(&seas, threads) else {
                continue;
            };
            let mut eval = eval?;
            let row = measure.row(
                b,
                eval.as_mut(),
                &genomes,
                members,
                sc.steps(),
                duration,
                threads,
                de_us,
            )?;
            log(&format!(
                "{} NP {} x {} members {} threads: {:.3e} instance-steps/s, {:.3} s/generation",
                row.backend, pop, members, threads, row.instance_steps_per_s, row.generation_s
            ));
            rows.push(row);
        }
    }
    // Thread scaling: the all-threads row over the one-thread row of the same backend and NP.
    let singles: Vec<(&'static str, usize, f64)> = rows
        .iter()
        .filter(|r| r.threads == 1 && threads > 1)
        .map(|r| (r.backend, r.pop, r.instance_steps_per_s))
        .collect();
    for r in rows.iter_mut().filter(|r| r.threads == threads) {
        if let Some((_, _, one)) = singles
            .iter()
            .find(|(b, p, _)| *b == r.backend && *p == r.pop && r.members == 1)
        {
            r.speedup_vs_1_thread = Some(r.instance_steps_per_s / one);
        }
    }

    Ok(BenchReport {
        device,
        gpu,
        commit: commit(),
        profile: if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
        target_features: target_features(),
        date,
        scenario: format!(
            "paper-circle (container5446, wind + current + waves), dt {dt} s, random gains in the DE box"
        ),
        duration_rule: match cfg.duration_s {
            Some(d) => format!("--duration {d} s for every population"),
            None => format!(
                "{FULL_DURATION_S} s up to NP 1024; above, shortened to {GENERATION_BUDGET:.1e} \
                 instance-steps per generation (NP 4096: {} s, 16384: {} s, 65536: {} s) so the \
                 whole bench stays within a few minutes on 2 cores",
                default_duration_s(4096, dt),
                default_duration_s(16384, dt),
                default_duration_s(65536, dt)
            ),
        },
        rows,
        scalar_reference,
        ceiling,
        op_counts,
        flops_per_step,
        notes,
    })
}

impl BenchReport {
    /// The report as pretty JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::Runtime(format!("cannot write the bench JSON: {e}")))
    }

    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let d = &self.device;
        s += &format!(
            "detune bench — {} ({} cores), {} build, {}, commit {}, {}\n",
            d.cpu, d.cores, self.profile, self.target_features, self.commit, self.date
        );
        if let Some(g) = &self.gpu {
            s += &format!(
                "gpu: {}, workgroup size {}, params in {}, fma {}\n",
                g.adapter,
                g.workgroup_size,
                g.params_memory,
                if g.fused_fma { "fused" } else { "not fused" }
            );
        }
        s += &format!("scenario: {}\n", self.scenario);
        s += &format!("duration: {}\n", self.duration_rule);
        if self.profile == "debug" {
            s += "note: a debug build; measure with `cargo run --release -- bench`\n";
        }
        s += "\n";
        s += &format!(
            "{:<11} {:>6} {:>5} {:>3} {:>6} {:>11} {:>9} {:>7} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8}\n",
            "backend",
            "NP",
            "seas",
            "thr",
            "dur s",
            "inst-step/s",
            "s/gen",
            "spread",
            "DE us/c",
            "GFLOP/s",
            "ceil %",
            "x scal",
            "x 1thr",
            "RSS MiB"
        );
        for r in &self.rows {
            let opt = |x: Option<f64>, w: usize| match x {
                Some(v) => format!("{v:>w$.1}"),
                None => format!("{:>w$}", "-"),
            };
            s += &format!(
                "{:<11} {:>6} {:>5} {:>3} {:>6} {:>11.3e} {:>9.4} {:>6.1}% {:>8.3} {:>7.2} {:>6.1}% {} {} {}\n",
                r.backend,
                r.pop,
                r.members,
                r.threads,
                r.duration_s,
                r.instance_steps_per_s,
                r.generation_s,
                r.spread_pct,
                r.de_overhead_us,
                r.gflops,
                100.0 * r.ceiling_fraction,
                opt(r.speedup_vs_scalar, 7),
                opt(r.speedup_vs_1_thread, 7),
                opt(r.peak_rss_mib, 8),
            );
        }
        s += "\n";
        if let Some(r) = &self.scalar_reference {
            s += &format!(
                "scalar f64 reference (libm, one run per row): {:.3e} instance-steps/s (NP {}, {} threads, {} s)\n",
                r.instance_steps_per_s, r.pop, r.threads, r.duration_s
            );
        }
        let c = &self.ceiling;
        s += &format!(
            "FMA ceiling: f64 {:.1} GFLOP/s, f32 {:.1} GFLOP/s ({:.1} / {:.1} on 1 thread); {}\n",
            c.f64_gflops, c.f32_gflops, c.f64_gflops_1_thread, c.f32_gflops_1_thread, c.kernel
        );
        let o = &self.op_counts;
        s += &format!(
            "one instance-step: {:.0} add, {:.0} sub, {:.0} mul, {:.0} fma, {:.0} div, {:.0} sqrt, \
             {:.0} sin_cos, {:.0} atan2, {:.0} exp, {:.0} tanh; {:.0} abs/floor/min/max, \
             {:.0} compares, {:.0} selects\n",
            o.add,
            o.sub,
            o.mul,
            o.fma,
            o.div,
            o.sqrt,
            o.sin_cos,
            o.atan2,
            o.exp,
            o.tanh,
            o.abs_floor_min_max,
            o.compare,
            o.select
        );
        s += &format!(
            "flops per instance-step (transcendentals expanded): f64 {:.0}, f32 {:.0}\n",
            self.flops_per_step[0], self.flops_per_step[1]
        );
        s += "columns: seas = ensemble members per candidate (a generation is NP x seas runs); \
              DE us/c = optimiser time per candidate with a no-op evaluator; ceil % = \
              model GFLOP/s over the FMA ceiling of the same precision and threads; x scal = over \
              the scalar f64 reference; x 1thr = over the one-thread row\n";
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        s
    }
}

/// The GPU's adapter, workgroup size, params memory and fma rounding, from a backend started
/// on `base`.
#[cfg(feature = "gpu")]
fn gpu_info(base: &Scenario) -> Result<GpuInfo> {
    let mut g = crate::eval::gpu::GpuEvaluator::new(base)?;
    let fused_fma = g.context_mut().device().fuses_fma()?;
    Ok(GpuInfo {
        adapter: g.adapter().describe(),
        workgroup_size: g.context_mut().workgroup_size(),
        params_memory: g.context_mut().params_memory().name(),
        fused_fma,
    })
}

/// A build without the GPU backend: the registry's error, which says so.
#[cfg(not(feature = "gpu"))]
fn gpu_info(base: &Scenario) -> Result<GpuInfo> {
    Backend::Gpu.batch(base, 0)?;
    Err(Error::Invalid("no GPU backend in this build".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates_follow_the_gregorian_calendar() {
        assert_eq!(utc_from_unix(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_from_unix(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_from_unix(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(utc_now().len(), 20);
    }

    /// Up to NP 1024 a generation is the full 1500 s run; above, NP × N stays near the budget.
    #[test]
    fn default_duration_keeps_large_populations_within_the_budget() {
        assert_eq!(default_duration_s(64, 0.1), 1500.0);
        assert_eq!(default_duration_s(1024, 0.1), 1500.0);
        assert_eq!(default_duration_s(4096, 0.1), 366.0);
        for pop in [2048, 65_536, MAX_BENCH_POP] {
            let steps = default_duration_s(pop, 0.1) / 0.1;
            assert!(pop as f64 * steps <= GENERATION_BUDGET * 1.01 || steps <= 10.0 + 1e-9);
        }
    }

    #[test]
    fn median_and_range() {
        assert_eq!(stats(&[3.0, 1.0, 2.0]), (2.0, 1.0, 3.0));
        assert_eq!(stats(&[4.0, 1.0, 2.0, 3.0]), (2.5, 1.0, 4.0));
        assert_eq!(stats(&[]), (0.0, 0.0, 0.0));
    }

    /// Flags are checked before anything runs, and errors name the flag.
    #[test]
    fn config_checks_every_flag() {
        let c = BenchConfig::new("cpu", "64, 256,64", None, None, None).unwrap();
        assert_eq!(c.pops, [64, 256]);
        assert_eq!(c.backends, [BenchBackend::CpuF64, BenchBackend::CpuF32]);
        assert!(!c.skip_missing);
        assert!(
            BenchConfig::new("all", "64", None, None, None)
                .unwrap()
                .skip_missing
        );
        for (backend, pops, duration, threads, reps, flag) in [
            ("tpu", "64", None, None, None, "--backend"),
            ("cpu", "0", None, None, None, "--pop"),
            ("cpu", "64,", None, None, None, "--pop"),
            ("cpu", "64", Some(0.5), None, None, "--duration"),
            ("cpu", "64", Some(f64::NAN), None, None, "--duration"),
            ("cpu", "64", None, Some(0), None, "--threads"),
            ("cpu", "64", None, None, Some(0), "--reps"),
        ] {
            let err = BenchConfig::new(backend, pops, duration, threads, reps).unwrap_err();
            assert!(err.is_usage() && err.to_string().contains(flag), "{err}");
        }
    }

    /// Counting through the model: every op kind the model uses shows up, and the flop total
    /// adds the transcendentals' own flops.
    #[test]
    fn op_counts_expand_transcendentals() {
        let c = count_instance_step(&scenario(100.0).unwrap()).unwrap();
        assert!(c.mul > 0.0 && c.sin_cos > 0.0 && c.select > 0.0);
        let extra: f64 = [c.sin_cos, c.atan2, c.exp, c.tanh]
            .iter()
            .zip(FLOPS_PER_CALL)
            .map(|(n, (_, f))| n * f[0])
            .sum();
        assert!((c.flops(false) - c.arithmetic() - extra).abs() < 1e-9);
        assert!(c.flops(true) < c.flops(false));
    }
}
