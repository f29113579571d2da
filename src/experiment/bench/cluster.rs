//! `detune bench --mpi`: the cluster evaluator's generation time on the very candidates
//! `detune bench` times (plain rows, and robust rows whose (member, row) runs the ranks share),
//! the exchange's own time per generation apart from evaluation, and the parallel efficiency
//! against one rank and against one process on the same cores, measured in the same run
//! (docs/cluster.md). The one-rank and one-process baselines run on the leader between the
//! cluster's batches, while the workers nap in their wait for the next batch.

use std::time::Instant;

use serde::Serialize;

use super::config::ENSEMBLE_SEED;
use super::timing::{row_batch, scenario, stats};
use crate::eval::cluster::{lead, Job, Mpi, RankStats};
use crate::eval::shares::Weights;
use crate::eval::{Backend, Counted, Evaluator};
use crate::numerics::cancel;
use crate::numerics::error::Result;
use crate::scenario::ensemble::EnsembleSpec;

/// One population (over the scenario alone, or over an ensemble of seas) measured over the
/// cluster, on one rank and in one process.
#[derive(Debug, Clone, Serialize)]
pub struct ClusterRow {
    /// Population NP.
    pub pop: usize,
    /// Seas per candidate (1: the scenario alone); a generation is NP x seas runs.
    pub seas: usize,
    /// MPI ranks.
    pub ranks: usize,
    /// CPU threads per rank.
    pub threads_per_rank: usize,
    /// How the blocks were sized.
    pub weights: Weights,
    /// Simulated duration per run [s].
    pub duration_s: f64,
    /// Each rank's backend.
    pub rank_backends: Vec<String>,
    /// Median generation over the ranks [s].
    pub generation_s: f64,
    /// Of that, the median exchange (broadcast, gather, waiting past the slowest block) [s].
    pub exchange_s: f64,
    /// Median slowest rank's block [s].
    pub slowest_block_s: f64,
    /// Instance-steps per second over all ranks (runs × steps / generation).
    pub instance_steps_per_s: f64,
    /// Each rank's own rate over its blocks (its runs × steps / its block time).
    pub rank_instance_steps_per_s: Vec<f64>,
    /// The same generation on the leader alone with one rank's threads [instance-steps/s].
    pub one_rank_instance_steps_per_s: f64,
    /// `instance_steps_per_s` over ranks × `one_rank_instance_steps_per_s`.
    pub efficiency_vs_one_rank: f64,
    /// Threads of the one-process baseline: every rank's threads, when every rank shares the
    /// leader's node and runs on the CPU (`None` otherwise).
    pub one_process_threads: Option<usize>,
    /// The same generation in one process with those threads [instance-steps/s].
    pub one_process_instance_steps_per_s: Option<f64>,
    /// `instance_steps_per_s` over `one_process_instance_steps_per_s`: what MPI costs against
    /// threads on the same cores.
    pub efficiency_vs_one_process: Option<f64>,
    /// Bytes one generation moves between the ranks.
    pub bytes_per_generation: usize,
    /// Timed generations of each (after one warm-up).
    pub reps: usize,
}

/// What `bench --mpi` prints: when, where, and one row per population.
#[derive(Debug, Clone, Serialize)]
pub struct ClusterReport {
    /// UTC date and time of the run.
    pub date: String,
    /// The source commit.
    pub commit: String,
    /// The leader's machine.
    pub device: super::Device,
    /// The rows.
    pub rows: Vec<ClusterRow>,
    /// True when a stop request (Ctrl-C, SIGTERM) ended the measuring: `rows` are those
    /// finished before it.
    pub interrupted: bool,
}

impl ClusterReport {
    /// Pretty JSON text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| crate::numerics::error::Error::Runtime(format!("cannot encode JSON: {e}")))
    }

    /// The table.
    pub fn table(&self) -> String {
        let mut text = format!(
            "detune bench --mpi — leader on {}, commit {}, {}\n",
            self.device.describe(),
            self.commit,
            self.date
        );
        text.push_str(
            "   NP  seas ranks x threads  generation s  exchange s  inst-step/s  vs 1 rank  \
             vs 1 process  bytes/gen  per rank inst-step/s\n",
        );
        for r in &self.rows {
            let per_rank: Vec<String> = r
                .rank_instance_steps_per_s
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect();
            let process = r
                .efficiency_vs_one_process
                .map_or("-".to_string(), |e| format!("{e:.3}"));
            text.push_str(&format!(
                "{:>5} {:>5} {:>5} x {:<7} {:>12.4} {:>11.2e} {:>12.3e} {:>10.3} {:>13} {:>10}  {}\n",
                r.pop,
                r.seas,
                r.ranks,
                r.threads_per_rank,
                r.generation_s,
                r.exchange_s,
                r.instance_steps_per_s,
                r.efficiency_vs_one_rank,
                process,
                r.bytes_per_generation,
                per_rank.join(" ")
            ));
        }
        if self.interrupted {
            text.push_str(super::report::INTERRUPTED_LINE);
        }
        text.push_str(
            "vs 1 rank: the cluster's rate over ranks x the leader's alone with one rank's \
             threads; vs 1 process: over one process with every rank's threads (same node, \
             CPU)\n",
        );
        text
    }
}

/// What `bench --mpi` measures: the backend, its threads per rank, how blocks are sized, the
/// plain populations, the ensemble sizes of the robust rows and their population, the
/// simulated duration and the timed generations.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterBench {
    /// The backend every rank runs.
    pub backend: Backend,
    /// CPU threads per rank (0: all cores).
    pub threads: usize,
    /// How the blocks are sized.
    pub weights: Weights,
    /// Populations of the plain rows.
    pub pops: Vec<usize>,
    /// Ensemble sizes of the robust rows.
    pub ensembles: Vec<usize>,
    /// Population of the robust rows.
    pub ensemble_pop: usize,
    /// Simulated duration per run [s].
    pub duration_s: f64,
    /// Timed generations of each row, after a warm-up.
    pub reps: usize,
}

/// Measures every row of `bench` over the job's ranks.
pub fn run_cluster(
    mpi: &Mpi,
    bench: &ClusterBench,
    log: &mut dyn FnMut(&str),
) -> Result<ClusterReport> {
    let date = super::utc_now();
    let threads = if bench.threads == 0 {
        super::device().cores
    } else {
        bench.threads
    };
    let cases = bench
        .pops
        .iter()
        .map(|&pop| (pop, None))
        .chain(bench.ensembles.iter().map(|&members| {
            let spec = EnsembleSpec {
                members,
                seed: ENSEMBLE_SEED,
                ..EnsembleSpec::default()
            };
            (bench.ensemble_pop, Some(spec))
        }));
    let mut rows = Vec::new();
    // A stop request ends the measuring after the row in flight (or the batch it abandons,
    // which every rank finishes together); the rows measured so far are the report.
    let mut interrupted = cancel::requested();
    for (pop, ensemble) in cases {
        if interrupted {
            break;
        }
        let Some(row) =
            super::unless_cancelled(measure(mpi, bench, threads, pop, ensemble.as_ref()))?
        else {
            interrupted = true;
            break;
        };
        log(&format!(
            "NP {pop} x {} seas: {} ranks x {threads} threads: {:.4} s per generation, exchange \
             {:.2e} s, efficiency {:.3} against one rank",
            row.seas, row.ranks, row.generation_s, row.exchange_s, row.efficiency_vs_one_rank
        ));
        rows.push(row);
        interrupted = cancel::requested();
    }
    Ok(ClusterReport {
        date,
        commit: super::commit(),
        device: super::device(),
        rows,
        interrupted,
    })
}

/// One row: the cluster's batches alternating with the one-rank and one-process baselines.
fn measure(
    mpi: &Mpi,
    bench: &ClusterBench,
    threads: usize,
    pop: usize,
    ensemble: Option<&EnsembleSpec>,
) -> Result<ClusterRow> {
    let sc = scenario(bench.duration_s)?;
    let genomes = row_batch(&sc, pop);
    let seas = ensemble.map_or(1, |e| e.members);
    let runs_steps = (pop * seas * sc.steps()) as f64;
    let backend = bench.backend;
    let local = |threads| backend.tune(&sc, ensemble, threads);
    let job = Job::new(&sc, ensemble, backend, threads)?;
    let (spread, shared) = lead(mpi, "bench", &job, local(threads)?, bench.weights)?;
    let mut cluster = spread.into_evaluator()?;
    let mut one_rank = local(threads)?.into_evaluator()?;
    let process_threads =
        (mpi.local_size() == mpi.size() && mpi.size() > 1 && backend != Backend::Gpu)
            .then_some(threads * mpi.size());
    let mut one_process = match process_threads {
        Some(t) => Some(local(t)?.into_evaluator()?),
        None => None,
    };
    let snapshot = || shared.lock().map(|s| s.clone()).unwrap_or_default();
    let time = |e: &mut dyn Evaluator| -> Result<f64> {
        let started = Instant::now();
        Counted::new(e).evaluate(&genomes)?;
        Ok(started.elapsed().as_secs_f64())
    };
    let (mut wall, mut exchange, mut slowest) = (Vec::new(), Vec::new(), Vec::new());
    let (mut alone, mut process) = (Vec::new(), Vec::new());
    for rep in 0..=bench.reps {
        let before: RankStats = snapshot();
        let took = time(cluster.as_mut())?;
        let after = snapshot();
        let took_alone = time(one_rank.as_mut())?;
        let took_process = match one_process.as_mut() {
            Some(e) => Some(time(e.as_mut())?),
            None => None,
        };
        if rep > 0 {
            let block = after.slowest_block_s - before.slowest_block_s;
            wall.push(took);
            slowest.push(block);
            exchange.push((after.batch_s - before.batch_s) - block);
            alone.push(took_alone);
            process.extend(took_process);
        }
    }
    let timed = snapshot();
    drop(cluster);
    // The warm-up batch is in the totals too: rates over every batch.
    let rank_instance_steps_per_s: Vec<f64> = timed
        .evaluations
        .iter()
        .zip(&timed.rank_block_s)
        .map(|(&runs, &secs)| runs as f64 * sc.steps() as f64 / secs.max(f64::MIN_POSITIVE))
        .collect();
    let median = |v: &[f64]| stats(v).0;
    let generation_s = median(&wall);
    let rate = runs_steps / generation_s;
    let one_rank_rate = runs_steps / median(&alone);
    let process_rate = process_threads.map(|_| runs_steps / median(&process));
    Ok(ClusterRow {
        pop,
        seas,
        ranks: mpi.size(),
        threads_per_rank: threads,
        weights: bench.weights,
        duration_s: bench.duration_s,
        rank_backends: timed.backends.clone(),
        generation_s,
        exchange_s: median(&exchange),
        slowest_block_s: median(&slowest),
        instance_steps_per_s: rate,
        rank_instance_steps_per_s,
        one_rank_instance_steps_per_s: one_rank_rate,
        efficiency_vs_one_rank: rate / (mpi.size() as f64 * one_rank_rate),
        one_process_threads: process_threads,
        one_process_instance_steps_per_s: process_rate,
        efficiency_vs_one_process: process_rate.map(|p| rate / p),
        bytes_per_generation: RankStats::bytes_per_batch(pop, seas, mpi.size()),
        reps: bench.reps,
    })
}
