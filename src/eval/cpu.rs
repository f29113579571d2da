//! The CPU backend: every row simulated independently on a rayon pool, so results are
//! bit-identical whatever the thread count.

use rayon::prelude::*;

use super::{Evaluator, GENES};
use crate::cost::CostSummary;
use crate::error::{Error, Result};
use crate::real::Scalar;
use crate::scenario::Scenario;
use crate::sim::{NoSink, SimParams};
use crate::voyage::Voyage;

/// Evaluates ISMC genomes on the CPU in precision `T` (`f64` is the reference).
pub struct CpuEvaluator<T> {
    voyage: Voyage<T>,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl<T: Scalar> CpuEvaluator<T> {
    /// A backend for `scenario` on `threads` threads (0: all cores).
    pub fn new(scenario: &Scenario, threads: usize) -> Result<Self> {
        Self::from_voyage(Voyage::new(scenario)?, threads)
    }

    /// A backend for a prepared voyage.
    pub fn from_voyage(voyage: Voyage<T>, threads: usize) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
        let threads = pool.current_num_threads();
        Ok(CpuEvaluator {
            voyage,
            pool,
            threads,
        })
    }

    /// The simulation parameters at t = 0.
    pub fn params(&self) -> &SimParams<T> {
        self.voyage.first()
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
        let voyage = &self.voyage;
        self.pool.install(|| {
            genomes
                .par_chunks_exact(GENES)
                .zip(out.par_iter_mut())
                .for_each(|(genome, slot)| {
                    let gains = std::array::from_fn(|i| T::from_f64(genome[i]));
                    *slot = voyage.simulate(&gains, &mut NoSink);
                });
        });
        Ok(())
    }
}
