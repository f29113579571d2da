//! The CPU backend: rows evaluated in lockstep SIMD chunks ([`super::lanes`]) on a rayon pool.
//!
//! A batch is cut into fixed chunks of `LANES` consecutive rows (two interleaved `f64x4`: 8
//! rows, or two `f32x8`: 16 rows); the last chunk is padded by repeating its last row and the
//! padding lanes' results are dropped. Chunk composition depends only on the row index, never on the thread
//! count, and every lane is computed by lane-wise operations alone, so a row's result depends
//! only on its own genes: results are bit-identical for any thread count and permuting a batch
//! permutes its results. The lane transcendentals are `wide`'s, not libm's, so a row's SIMD
//! result agrees with the scalar reference ([`crate::sim::simulate`]) to the tolerances of the
//! `lanes` integration tests, not bit for bit; [`CpuEvaluator::scalar`] keeps the scalar path
//! available as a backend (what the reports re-run and what the SIMD path is measured against).

use rayon::prelude::*;
use wide::{f32x8, f64x4};

use super::lanes::{evaluate_chunks, LanePath};
use super::{Evaluator, GENES};
use crate::cost::CostSummary;
use crate::error::{Error, Result};
use crate::real::{Interleave, Lanes, Scalar};
use crate::scenario::Scenario;
use crate::sim::{NoSink, SimParams};
use crate::voyage::Voyage;

/// Vectors interleaved per chunk. One f64x4 chain leaves the FP pipes waiting on latency; two
/// independent chains in one instruction stream measured +10–20 % for f64 and within noise for
/// f32 on the 2-core EPYC, three no better than two (`docs/performance.md`); a wider chunk only
/// adds padding at small NP.
pub const INTERLEAVE: usize = 2;

/// A scalar precision the CPU backend runs in, with the SIMD vector of its lanes.
pub trait CpuPrecision: Scalar {
    /// The lockstep value of one chunk: [`INTERLEAVE`] 256-bit vectors (one AVX2 register each)
    /// of four `f64` or eight `f32` lanes.
    type Lanes: Lanes<Elem = Self>;
    /// `f64` or `f32`, for [`Evaluator::describe`].
    const NAME: &'static str;
}

impl CpuPrecision for f64 {
    type Lanes = Interleave<f64x4, INTERLEAVE>;
    const NAME: &'static str = "f64";
}

impl CpuPrecision for f32 {
    type Lanes = Interleave<f32x8, INTERLEAVE>;
    const NAME: &'static str = "f32";
}

/// Evaluates ISMC genomes on the CPU in precision `T` (`f64` is the reference).
pub struct CpuEvaluator<T: CpuPrecision> {
    params: SimParams<T>,
    voyage: Voyage<T>,
    lanes: SimParams<T::Lanes>,
    lockstep: bool,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl<T: CpuPrecision> CpuEvaluator<T> {
    /// A SIMD backend for `scenario` on `threads` threads (0: all cores).
    pub fn new(scenario: &Scenario, threads: usize) -> Result<Self> {
        Self::build(scenario, threads, true)
    }

    /// The scalar reference backend: one [`crate::sim::simulate`] per row with the platform's libm, as
    /// before the lanes existed (for benchmarks and checks against the SIMD path).
    pub fn scalar(scenario: &Scenario, threads: usize) -> Result<Self> {
        Self::build(scenario, threads, false)
    }

    fn build(scenario: &Scenario, threads: usize, simd: bool) -> Result<Self> {
        let params = SimParams::<T>::new(scenario)?;
        let lanes = SimParams::<T::Lanes>::new(scenario)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
        let threads = pool.current_num_threads();
        let voyage = Voyage::<T>::new(scenario)?;
        // A sea that changes along the voyage runs on the scalar path (lanes would need the
        // change in their own loop; not done yet).
        let lockstep = simd && !voyage.changes() && LanePath::new(&params.legs).is_some();
        Ok(CpuEvaluator {
            params,
            voyage,
            lanes,
            lockstep,
            pool,
            threads,
        })
    }

    /// The simulation parameters (scalar precision).
    pub fn params(&self) -> &SimParams<T> {
        &self.params
    }

    /// Whether batches run in SIMD lanes (false for [`CpuEvaluator::scalar`], and for a path
    /// the lanes cannot follow).
    pub fn is_lockstep(&self) -> bool {
        self.lockstep
    }

    /// Lanes per SIMD chunk (1 on the scalar path).
    pub fn lanes(&self) -> usize {
        if self.lockstep {
            T::Lanes::LANES
        } else {
            1
        }
    }
}

impl<T: CpuPrecision> Evaluator for CpuEvaluator<T> {
    fn describe(&self) -> String {
        let path = if self.lockstep { "" } else { " scalar" };
        format!("cpu-{}{path} ({} threads)", T::NAME, self.threads)
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        let (params, lanes, voyage) = (&self.params, &self.lanes, &self.voyage);
        if !self.lockstep {
            self.pool.install(|| {
                genomes
                    .par_chunks_exact(GENES)
                    .zip(out.par_iter_mut())
                    .for_each(|(genome, slot)| {
                        let gains = std::array::from_fn(|i| T::from_f64(genome[i]));
                        *slot = voyage.simulate(&gains, &mut NoSink);
                    });
            });
            return Ok(());
        }
        let Some(path) = LanePath::new(&params.legs) else {
            return Err(Error::Runtime(
                "lockstep lanes cannot follow this path".into(),
            ));
        };
        self.pool
            .install(|| evaluate_chunks(lanes, &path, genomes, out));
        Ok(())
    }
}
