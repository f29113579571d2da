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
//! Adding a backend is one arm of [`crate::eval::Backend`]; without a GPU adapter the GPU
//! row is skipped with a note (or is an error when `--backend gpu` asks for it alone).
//!
//! [`Optimizer`]: crate::de::Optimizer

mod ceiling;
#[cfg(feature = "mpi")]
pub mod cluster;
mod config;
mod host;
mod opcount;
mod report;
mod timing;

pub use ceiling::peak_gflops;
pub use config::{
    default_duration_s, ensemble_evaluator, parse_backends, BenchConfig, BACKEND_NAMES,
    DEFAULT_ENSEMBLE, DEFAULT_ENSEMBLE_POP, FULL_DURATION_S, GENERATION_BUDGET, MAX_BENCH_ENSEMBLE,
    MAX_BENCH_POP,
};
pub use host::{commit, device, peak_rss_mib, utc_now};
pub use opcount::{count_instance_step, CountedOps, OpCounts, FLOPS_PER_CALL};
pub use report::{BenchReport, BenchRow, Ceiling, Device, GpuInfo, ScalarReference};
pub use timing::de_overhead_us;
pub use timing::{random_batch, row_batch};

use crate::eval::Backend;
use crate::numerics::cancel;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::Scenario;
use config::{ENSEMBLE_SEED, SCALAR_REFERENCE_POP, SCALING_POP, SEED};
use host::target_features;
use timing::{scenario, stats, time_generations, Measure};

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
        let built = if b == Backend::Gpu {
            gpu_info(&base).map(|info| gpu = Some(info))
        } else {
            b.batch(&base, threads).map(drop)
        };
        match built {
            Ok(()) => backends.push(b),
            Err(e) if cfg.skip_missing && !e.is_usage() => {
                notes.push(format!("{} skipped: {e}", b.name()))
            }
            Err(e) => return Err(e),
        }
    }

    let op_counts = count_instance_step(&base)?;
    let flops_per_step = [op_counts.flops(false), op_counts.flops(true)];
    let mut ceiling = measure_ceiling(threads)?;
    log(&format!(
        "FMA peak: f64 {:.1} GFLOP/s, f32 {:.1} GFLOP/s on {threads} threads",
        ceiling.f64_gflops, ceiling.f32_gflops
    ));

    let needs_scalar = backends.iter().any(|b| *b != Backend::CpuScalar);
    let mut scalar_reference = None;
    if needs_scalar && !cancel::requested() {
        let duration = cfg.duration_s.unwrap_or(FULL_DURATION_S);
        let sc = scenario(duration)?;
        let genomes = random_batch(&sc, SCALAR_REFERENCE_POP, SEED);
        let mut eval = Backend::CpuScalar.batch(&sc, threads)?;
        // Abandoned by a stop request: no reference, and no row after it.
        let samples = unless_cancelled(time_generations(eval.as_mut(), &genomes, Some(3)))?
            .map_or_else(Vec::new, |timed| timed.wall);
        let (median, _, _) = stats(&samples);
        scalar_reference = (median > 0.0).then(|| ScalarReference {
            pop: SCALAR_REFERENCE_POP,
            threads,
            duration_s: duration,
            instance_steps_per_s: (SCALAR_REFERENCE_POP * sc.steps()) as f64 / median,
        });
        if let Some(r) = &scalar_reference {
            log(&format!(
                "scalar f64 reference: {:.3e} instance-steps/s (NP {}, {} threads)",
                r.instance_steps_per_s, r.pop, r.threads
            ));
        }
    }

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
        ceiling,
        threads,
        scalar_reference,
    };
    let mut rows: Vec<BenchRow> = Vec::new();
    // A stop request (Ctrl-C) ends the measuring after the row in flight, or abandons that row
    // when it outlasts the grace; the rows measured so far are the report.
    let mut interrupted = cancel::requested();
    'measuring: for &pop in &cfg.pops {
        if interrupted {
            break;
        }
        let duration = cfg
            .duration_s
            .unwrap_or_else(|| default_duration_s(pop, dt));
        let sc = scenario(duration)?;
        let genomes = row_batch(&sc, pop);
        let de_us = de_overhead_us(&sc, pop)?;
        for &b in &backends {
            let mut thread_counts = vec![threads];
            // The GPU backend takes no thread count: a one-thread row would measure nothing new.
            let cpu_simd = !matches!(b, Backend::CpuScalar | Backend::Gpu);
            if threads > 1 && Some(pop) == scaling_pop && cpu_simd {
                thread_counts.push(1);
            }
            for &t in &thread_counts {
                let mut eval = b.batch(&sc, t)?;
                let measured = measure.row(
                    b,
                    eval.as_mut(),
                    &genomes,
                    1,
                    sc.steps(),
                    duration,
                    t,
                    de_us,
                );
                let Some(row) = unless_cancelled(measured)? else {
                    interrupted = true;
                    break 'measuring;
                };
                log(&format!(
                    "{} NP {} {} threads: {:.3e} instance-steps/s, {:.3} s/generation",
                    row.backend, pop, t, row.instance_steps_per_s, row.generation_s
                ));
                rows.push(row);
                interrupted = cancel::requested();
                if interrupted {
                    break 'measuring;
                }
            }
        }
    }
    // Robust tuning: NP candidates × members seas per generation, as `tune --ensemble` batches
    // them.
    'robust: for &members in &cfg.ensembles {
        if interrupted {
            break;
        }
        let pop = cfg.ensemble_pop;
        let duration = cfg
            .duration_s
            .unwrap_or_else(|| default_duration_s(pop * members, dt));
        let sc = scenario(duration)?;
        let seas = EnsembleSpec::default().draw(&sc, members, ENSEMBLE_SEED)?;
        let genomes = row_batch(&sc, pop);
        let de_us = de_overhead_us(&sc, pop)?;
        for &b in &backends {
            let Some(eval) = ensemble_evaluator(b, &seas, threads) else {
                continue;
            };
            let mut eval = eval?;
            let measured = measure.row(
                b,
                eval.as_mut(),
                &genomes,
                members,
                sc.steps(),
                duration,
                threads,
                de_us,
            );
            let Some(row) = unless_cancelled(measured)? else {
                interrupted = true;
                break 'robust;
            };
            log(&format!(
                "{} NP {} x {} members {} threads: {:.3e} instance-steps/s, {:.3} s/generation",
                row.backend, pop, members, threads, row.instance_steps_per_s, row.generation_s
            ));
            rows.push(row);
            interrupted = cancel::requested();
            if interrupted {
                break 'robust;
            }
        }
    }
    // The ceiling again after the rows: a peak is what the machine can do, and a host that
    // took a core from this guest for the first measurement's second or so (seen: a two-thread
    // f64 peak equal to the one-thread one) only lowers it, so the higher of the two is kept
    // and every row's fraction recomputed against it.
    if !interrupted {
        let again = measure_ceiling(threads)?;
        log(&format!(
            "FMA peak after the rows: f64 {:.1} GFLOP/s, f32 {:.1} GFLOP/s on {threads} threads \
             (the higher of each is the ceiling)",
            again.f64_gflops, again.f32_gflops
        ));
        ceiling = Ceiling {
            kernel: CEILING_KERNEL_TWICE,
            ..ceiling.max(&again)
        };
        for row in &mut rows {
            let f32 = row.backend.parse::<Backend>().is_ok_and(Backend::is_f32);
            row.ceiling_fraction = row.gflops / ceiling.peak(f32, row.threads == 1);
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
        interrupted,
    })
}

/// What the ceiling runs, and how a ceiling measured again after the rows reads.
const CEILING_KERNEL: &str =
    "12 independent mul_add chains per thread (f64x4 / f32x8), FMA = 2 flops";
const CEILING_KERNEL_TWICE: &str = "12 independent mul_add chains per thread (f64x4 / f32x8), \
                                    FMA = 2 flops; the higher of the measurements before and \
                                    after the rows";

/// The FMA peaks on `threads` threads and on one.
fn measure_ceiling(threads: usize) -> Result<Ceiling> {
    let (f64_gflops, f32_gflops) = peak_gflops(threads)?;
    let (f64_gflops_1_thread, f32_gflops_1_thread) = peak_gflops(1)?;
    Ok(Ceiling {
        f64_gflops,
        f32_gflops,
        f64_gflops_1_thread,
        f32_gflops_1_thread,
        kernel: CEILING_KERNEL,
    })
}

/// A measurement, or `None` when a stop request abandoned its batch.
fn unless_cancelled<T>(measured: Result<T>) -> Result<Option<T>> {
    match measured {
        Ok(m) => Ok(Some(m)),
        Err(Error::Cancelled) => Ok(None),
        Err(e) => Err(e),
    }
}

/// The GPU's adapter, kernel settings and fma rounding, from a backend started
/// on `base`.
#[cfg(feature = "gpu")]
fn gpu_info(base: &Scenario) -> Result<GpuInfo> {
    use crate::eval::gpu::KernelVariant;
    let mut g = crate::eval::gpu::GpuEvaluator::new(base)?;
    let options = g.context_mut().kernel_options();
    let fused_fma = g.context_mut().device().fuses_fma()?;
    Ok(GpuInfo {
        adapter: g.adapter().describe(),
        vendor: g.adapter().vendor,
        workgroup_size: g.context_mut().workgroup_size(),
        workgroup_origin: g.context_mut().workgroup_origin().describe(),
        params_memory: g.context_mut().params_memory().name(),
        chatter_sum: options.chatter_sum.name(),
        rk4_sums: options.rk4_sums.name(),
        leg_loads: options.leg_loads.name(),
        fused_fma,
        timestamps: g.context_mut().kernel_seconds().is_some(),
    })
}

/// A build without the GPU backend: the registry's error, which says so.
#[cfg(not(feature = "gpu"))]
fn gpu_info(base: &Scenario) -> Result<GpuInfo> {
    Backend::Gpu.batch(base, 0)?;
    Err(Error::Invalid("no GPU backend in this build".into()))
}
