//! The bench's settings: its constants, the backends it measures and the validated `detune bench`
//! flags, apart from the measuring so that the flag checks read (and are tested) on their own.

use crate::eval::{Backend, EnsembleEvaluator, Evaluator};
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::Aggregate;
use crate::scenario::Scenario;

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
pub(super) const ENSEMBLE_SEED: u64 = 7;

/// Rows of the scalar reference measurement.
pub(super) const SCALAR_REFERENCE_POP: usize = 64;

/// Population of the one-thread rows (the thread scaling), or the largest listed below it.
pub(super) const SCALING_POP: usize = 1024;

/// Seed of the benchmark's random gains.
pub(super) const SEED: u64 = 2021;

/// The names `detune bench --backend` accepts: groups first, then single backends.
pub const BACKEND_NAMES: [&str; 6] = ["all", "cpu", "gpu", "cpu-f64", "cpu-f32", "cpu-scalar"];

/// The backends of a `--backend` value: `all` (every backend this build has), `cpu` (cpu-f64
/// and cpu-f32), `gpu`, or one backend by name. `auto` is no row of its own: it is one of these.
pub fn parse_backends(name: &str) -> Result<Vec<Backend>> {
    use Backend::*;
    Ok(match name {
        // A build without the GPU backend has no GPU row to skip.
        "all" if !Gpu.available() => vec![CpuF64, CpuF32],
        "all" => vec![CpuF64, CpuF32, Gpu],
        "cpu" => vec![CpuF64, CpuF32],
        "gpu" => vec![Gpu],
        "cpu-f64" => vec![CpuF64],
        "cpu-f32" => vec![CpuF32],
        "cpu-scalar" => vec![CpuScalar],
        _ => return Err(Error::unknown("--backend", name, &BACKEND_NAMES)),
    })
}

/// The robust-tuning evaluator of `backend` over `members` (mean J): population × members as
/// one batch, as `detune tune --ensemble` runs it. `None` for the scalar reference, which has
/// no ensemble path.
pub fn ensemble_evaluator(
    backend: Backend,
    members: &[Scenario],
    threads: usize,
) -> Option<Result<Box<dyn Evaluator>>> {
    if backend == Backend::CpuScalar {
        return None;
    }
    Some(
        backend.members(members, threads).and_then(|b| {
            EnsembleEvaluator::new(b, Aggregate::default()).map(|e| Box::new(e) as _)
        }),
    )
}

/// Validated `detune bench` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchConfig {
    /// Backends in order.
    pub backends: Vec<Backend>,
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
    /// Checks the raw flags: `backend` one of [`Backend::NAMES`], `pops` a comma list of
    /// populations in [1, [`MAX_BENCH_POP`]], `duration` in the scenario's range
    /// ([`crate::scenario::DURATION_RANGE_S`]), `threads` in [1, 1024],
    /// `reps` in [1, 100].
    pub fn new(
        backend: &str,
        pops: &str,
        duration_s: Option<f64>,
        threads: Option<usize>,
        reps: Option<usize>,
    ) -> Result<Self> {
        let backends = parse_backends(backend)?;
        let list = parse_sizes(pops, MAX_BENCH_POP, |item| {
            Error::field(
                "--pop",
                item,
                format!("comma-separated populations, each in [1, {MAX_BENCH_POP}]"),
            )
        })?;
        if let Some(d) = duration_s {
            let (lo, hi) = crate::scenario::DURATION_RANGE_S;
            if !(d.is_finite() && (lo..=hi).contains(&d)) {
                return Err(Error::field("--duration", d, format!("[{lo}, {hi}] s")));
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
        for &members in &self.ensembles {
            crate::eval::ensemble::check_ensemble_runs("--ensemble-pop", pop, members)?;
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
#[cfg(test)]
mod tests {
    use super::*;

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

    /// Flags are checked before anything runs, and errors name the flag.
    #[test]
    fn config_checks_every_flag() {
        let c = BenchConfig::new("cpu", "64, 256,64", None, None, None).unwrap();
        assert_eq!(c.pops, [64, 256]);
        assert_eq!(c.backends, [Backend::CpuF64, Backend::CpuF32]);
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
}
