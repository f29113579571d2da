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

use super::lanes::{evaluate_voyage_chunks, LanePath};
use super::{Evaluator, MemberEvaluator, GENES};
use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::numerics::real::{Interleave, Lanes, Scalar};
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::{NoSink, SimParams};

/// Vectors interleaved per chunk. One f64x4 chain leaves the FP pipes waiting on latency; two
/// independent chains in one instruction stream measured +10–20 % for f64 and within noise for
/// f32 on the 2-core EPYC, three no better than two (`docs/performance.md`); a wider chunk only
/// adds padding at small NP.
pub const INTERLEAVE: usize = 2;

/// A scalar precision the CPU backend runs in, with the SIMD vector of its lanes.
pub trait CpuPrecision: Scalar + Into<f64> {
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

/// One scenario prepared for the CPU: its scalar and lane parameters, and whether its batches
/// can run in lockstep lanes. Evaluates on whichever rayon pool is current, so one pool can
/// serve a single scenario or every member of an ensemble.
struct CpuModel<T: CpuPrecision> {
    params: SimParams<T>,
    voyage: Voyage<T>,
    lane_voyage: Voyage<T::Lanes>,
    lockstep: bool,
}

impl<T: CpuPrecision> CpuModel<T> {
    fn new(scenario: &Scenario, simd: bool) -> Result<Self> {
        let params = SimParams::<T>::new(scenario)?;
        let lane_voyage = Voyage::<T::Lanes>::new(scenario)?;
        let voyage = Voyage::<T>::new(scenario)?;
        let lockstep = simd && LanePath::new(&params.legs).is_some();
        Ok(CpuModel {
            params,
            voyage,
            lane_voyage,
            lockstep,
        })
    }

    fn evaluate(&self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        if !self.lockstep {
            return genomes
                .par_chunks_exact(GENES)
                .zip(out.par_iter_mut())
                .try_for_each(|(genome, slot)| {
                    crate::numerics::cancel::check()?;
                    let gains = std::array::from_fn(|i| T::from_f64(genome[i]));
                    *slot = self.voyage.simulate(&gains, &mut NoSink);
                    Ok(())
                });
        }
        let Some(path) = LanePath::new(&self.params.legs) else {
            return Err(Error::Runtime(
                "lockstep lanes cannot follow this path".into(),
            ));
        };
        evaluate_voyage_chunks(&self.lane_voyage, &path, genomes, out)
    }

    fn describe(&self, threads: usize) -> String {
        let path = if self.lockstep { "" } else { " scalar" };
        format!("cpu-{}{path} ({threads} threads)", T::NAME)
    }
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))
}

/// Evaluates ISMC genomes on the CPU in precision `T` (`f64` is the reference).
pub struct CpuEvaluator<T: CpuPrecision> {
    model: CpuModel<T>,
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
        let model = CpuModel::new(scenario, simd)?;
        let pool = thread_pool(threads)?;
        let threads = pool.current_num_threads();
        Ok(CpuEvaluator {
            model,
            pool,
            threads,
        })
    }

    /// The simulation parameters (scalar precision).
    pub fn params(&self) -> &SimParams<T> {
        &self.model.params
    }

    /// Whether batches run in SIMD lanes (false for [`CpuEvaluator::scalar`], and for a path
    /// the lanes cannot follow).
    pub fn is_lockstep(&self) -> bool {
        self.model.lockstep
    }

    /// Lanes per SIMD chunk (1 on the scalar path).
    pub fn lanes(&self) -> usize {
        if self.model.lockstep {
            T::Lanes::LANES
        } else {
            1
        }
    }
}

impl<T: CpuPrecision> Evaluator for CpuEvaluator<T> {
    fn describe(&self) -> String {
        self.model.describe(self.threads)
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        let model = &self.model;
        self.pool.install(|| model.evaluate(genomes, out))
    }
}

/// Evaluates a batch in every member of an ensemble on one thread pool: every member's SIMD
/// chunks are work items of the same parallel loop, so a small population over many members
/// still fills the cores. Each member's results are those of its own [`CpuEvaluator`], bit for
/// bit.
pub struct CpuEnsemble<T: CpuPrecision> {
    models: Vec<CpuModel<T>>,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl<T: CpuPrecision> CpuEnsemble<T> {
    /// The members' seas, on `threads` threads (0: all cores).
    pub fn new(members: &[Scenario], threads: usize) -> Result<Self> {
        if members.is_empty() {
            return Err(Error::field("--ensemble", 0, "at least 1 member"));
        }
        let models = members
            .iter()
            .map(|m| CpuModel::new(m, true))
            .collect::<Result<Vec<_>>>()?;
        let pool = thread_pool(threads)?;
        let threads = pool.current_num_threads();
        Ok(CpuEnsemble {
            models,
            pool,
            threads,
        })
    }
}

impl<T: CpuPrecision> MemberEvaluator for CpuEnsemble<T> {
    fn describe(&self) -> String {
        self.models[0].describe(self.threads)
    }

    fn members(&self) -> usize {
        self.models.len()
    }

    fn evaluate_members(&mut self, genomes: &[f64]) -> Result<Vec<Vec<CostSummary>>> {
        let rows = genomes.len() / GENES;
        let mut out = vec![vec![CostSummary::default(); rows]; self.models.len()];
        let models = &self.models;
        self.pool.install(|| {
            models
                .par_iter()
                .zip(out.par_iter_mut())
                .try_for_each(|(model, slots)| model.evaluate(genomes, slots))
        })?;
        Ok(out)
    }

    fn evaluate_span(
        &mut self,
        genomes: &[f64],
        span: std::ops::Range<usize>,
    ) -> Result<Vec<CostSummary>> {
        let rows = genomes.len() / GENES;
        let pieces = super::member_pieces(rows, self.models.len(), &span)?;
        let mut out = vec![CostSummary::default(); span.len()];
        let mut slots = Vec::with_capacity(pieces.len());
        let mut rest = &mut out[..];
        for &(_, start, end) in &pieces {
            let (piece, tail) = rest.split_at_mut(end - start);
            slots.push(piece);
            rest = tail;
        }
        let models = &self.models;
        self.pool.install(|| {
            pieces.par_iter().zip(slots.into_par_iter()).try_for_each(
                |(&(member, start, end), slots)| {
                    models[member].evaluate(&genomes[start * GENES..end * GENES], slots)
                },
            )
        })?;
        Ok(out)
    }
}
