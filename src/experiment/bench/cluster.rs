//! `detune bench --mpi`: the cluster evaluator's generation time on the very candidates
//! `detune bench` times, and the exchange's own time per generation apart from evaluation
//! (docs/cluster.md). One process with as many threads is measured by `detune bench` itself,
//! alternating with this (`scripts/mpi-efficiency.sh`): measured here, beside workers that
//! wait in MPI, it would share its cores with their polling.

use std::time::Instant;

use serde::Serialize;

use super::timing::{row_batch, scenario, stats};
use crate::eval::cluster::{ClusterEvaluator, Job, Mpi, RankStats};
use crate::eval::{Backend, Counted};
use crate::numerics::error::Result;

/// One population measured over the cluster and in one process.
#[derive(Debug, Clone, Serialize)]
pub struct ClusterRow {
    /// Population NP.
    pub pop: usize,
    /// MPI ranks.
    pub ranks: usize,
    /// CPU threads per rank.
    pub threads_per_rank: usize,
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
    /// Instance-steps per second over all ranks (NP × steps / generation).
    pub instance_steps_per_s: f64,
    /// Each rank's own rate over its blocks (its rows × steps / its block time).
    pub rank_instance_steps_per_s: Vec<f64>,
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
}

impl ClusterReport {
    /// Pretty JSON text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| crate::numerics::error::Error::Runtime(format!("cannot encode JSON: {e}")))
    }

    /// The table.
    pub fn table(&self) -> String {
        let mut text = String::from(
            "   NP ranks x threads  generation s  exchange s  slowest block s  inst-step/s  \
             bytes/gen  per rank inst-step/s\n",
        );
        for r in &self.rows {
            let per_rank: Vec<String> = r
                .rank_instance_steps_per_s
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect();
            text.push_str(&format!(
                "{:>5} {:>5} x {:<7} {:>12.4} {:>11.2e} {:>16.4} {:>12.3e} {:>10}  {}\n",
                r.pop,
                r.ranks,
                r.threads_per_rank,
                r.generation_s,
                r.exchange_s,
                r.slowest_block_s,
                r.instance_steps_per_s,
                r.bytes_per_generation,
                per_rank.join(" ")
            ));
        }
        text
    }
}

/// Measures each of `pops` on `backend` over the job's ranks (`threads` per rank; 0: all
/// cores), `reps` generations after a warm-up.
pub fn run_cluster(
    mpi: &Mpi,
    backend: Backend,
    threads: usize,
    pops: &[usize],
    duration_s: f64,
    reps: usize,
    log: &mut dyn FnMut(&str),
) -> Result<ClusterReport> {
    let date = super::utc_now();
    let sc = scenario(duration_s)?;
    let threads = if threads == 0 {
        super::device().cores
    } else {
        threads
    };
    let mut rows = Vec::new();
    for &pop in pops {
        let genomes = row_batch(&sc, pop);
        let job = Job::new(&sc, None, backend, threads)?;
        let mut cluster = ClusterEvaluator::lead(mpi, &job, backend.batch(&sc, threads)?)?;
        let shared = cluster.stats();
        let snapshot = || shared.lock().map(|s| s.clone()).unwrap_or_default();
        let (mut wall, mut exchange, mut slowest) = (Vec::new(), Vec::new(), Vec::new());
        for rep in 0..=reps {
            let before: RankStats = snapshot();
            let started = Instant::now();
            Counted::new(&mut cluster).evaluate(&genomes)?;
            let took = started.elapsed().as_secs_f64();
            let after = snapshot();
            if rep > 0 {
                let block = after.slowest_block_s - before.slowest_block_s;
                wall.push(took);
                slowest.push(block);
                exchange.push((after.batch_s - before.batch_s) - block);
            }
        }
        let timed = snapshot();
        let rank_backends = timed.backends.clone();
        drop(cluster);
        // The warm-up batch is in the totals too: rates over every batch.
        let rank_instance_steps_per_s: Vec<f64> = timed
            .evaluations
            .iter()
            .zip(&timed.rank_block_s)
            .map(|(&rows, &secs)| rows as f64 * sc.steps() as f64 / secs.max(f64::MIN_POSITIVE))
            .collect();
        let median = |v: &[f64]| stats(v).0;
        let generation_s = median(&wall);
        let row = ClusterRow {
            pop,
            ranks: mpi.size(),
            threads_per_rank: threads,
            duration_s,
            rank_backends,
            generation_s,
            exchange_s: median(&exchange),
            slowest_block_s: median(&slowest),
            instance_steps_per_s: (pop * sc.steps()) as f64 / generation_s,
            rank_instance_steps_per_s,
            bytes_per_generation: RankStats::bytes_per_batch(pop, mpi.size()),
            reps,
        };
        log(&format!(
            "NP {pop}: {} ranks x {threads} threads: {:.4} s per generation, exchange {:.2e} s",
            row.ranks, row.generation_s, row.exchange_s
        ));
        rows.push(row);
    }
    Ok(ClusterReport {
        date,
        commit: super::commit(),
        device: super::device(),
        rows,
    })
}
