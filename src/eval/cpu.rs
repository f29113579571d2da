//! The CPU backend: every row simulated independently on a rayon pool, so results are
//! bit-identical whatever the thread count.

use rayon::prelude::*;

use super::{Evaluator, GENES};
use crate::cost::CostSummary;
use crate::error::{Error, Result};
use crate::real::Scalar;
use crate::scenario::Scenario;
use crate::sim::{simulate, NoSink, SimParams};

/// Evaluates ISMC genomes on the CPU in precision `T` (`f64` is the reference).
pub struct CpuEvaluator<T> {
    params: SimParams<T>,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl<T: Scalar> CpuEvaluator<T> {
    /// A backend for `scenario` on `threads` threads (0: all cores).
    pub fn new(scenario: &Scenario, threads: usize) -> Result<Self> {
        let params = SimParams::new(scenario)?;
        Self::from_params(params, threads)
    }

    /// A backend for prepared parameters.
    pub fn from_params(params: SimParams<T>, threads: usize) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
        let threads = pool.current_num_threads();
        Ok(CpuEvaluator {
            params,
            pool,
            threads,
        })
    }

    /// The simulation parameters.
    pub fn params(&self) -> &SimParams<T> {
        &self.params
    }

    fn precision() -> &'static str {
        if std::mem::size_of::<T>() == 4 {
            "f32"
        } else {
            "f64"
        }
    }
}

impl<T: Scalar> Evaluator for CpuEvaluator<T> {
    fn describe(&self) -> String {
        format!("cpu-{} ({} threads)", Self::precision(), self.threads)
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        let params = &self.params;
        self.pool.install(|| {
            genomes
                .par_chunks_exact(GENES)
                .zip(out.par_iter_mut())
                .for_each(|(genome, slot)| {
                    let gains = std::array::from_fn(|i| T::from_f64(genome[i]));
                    *slot = simulate(params, &gains, &mut NoSink);
                });
        });
        Ok(())
    }
}
