//! The CPU horizon evaluator: candidates continue a snapshot of a run over a receding horizon
//! (docs/model.md §8), in SIMD lanes or row by row, in f64 (the reference) or f32.

use rayon::prelude::*;

use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::{NoSink, Run, SimParams};

use super::cpu::CpuPrecision;
use super::lanes::{evaluate_chunks_from, LanePath, LaneRun};
use super::{Evaluator, Horizon, GENES};

/// A horizon needs a sample to average: J is a mean over its steps.
pub(crate) fn check_horizon(steps: usize) -> Result<()> {
    if steps == 0 {
        return Err(Error::field("horizon_steps", steps, "1 or more steps"));
    }
    Ok(())
}

/// A horizon in lockstep lanes: its constants and the snapshot in every lane.
type LaneHorizon<T> = (
    SimParams<<T as CpuPrecision>::Lanes>,
    LaneRun<<T as CpuPrecision>::Lanes>,
);

/// Scores candidates from a snapshot over a horizon on the CPU, in precision `T` (`f64` the
/// reference; `f32` the GPU's precision, rounded as the GPU rounds): in lockstep SIMD lanes
/// with the snapshot splatted into every lane ([`LaneRun::splat`]), as the plain tune's
/// evaluator runs its chunks, or row by row on the scalar path ([`HorizonEvaluator::scalar`],
/// the one the GPU mirrors).
pub struct HorizonEvaluator<T: CpuPrecision = f64> {
    params: SimParams<T>,
    snapshot: Run<T>,
    /// The horizon's constants and the snapshot in the lanes; `None` on the scalar path.
    lanes: Option<LaneHorizon<T>>,
    lockstep: bool,
    horizon_steps: usize,
    pool: rayon::ThreadPool,
}

impl<T: CpuPrecision> HorizonEvaluator<T> {
    /// Candidates continue `run` for `horizon_steps` under `model` (its constants; its step
    /// count and cost length are set here), in SIMD lanes.
    pub fn new(
        model: SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
        threads: usize,
    ) -> Result<Self> {
        Self::build(model, run, horizon_steps, threads, true)
    }

    /// As [`HorizonEvaluator::new`], one scalar run per row with the platform's libm.
    pub fn scalar(
        model: SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
        threads: usize,
    ) -> Result<Self> {
        Self::build(model, run, horizon_steps, threads, false)
    }

    fn build(
        model: SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
        threads: usize,
        lockstep: bool,
    ) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Runtime(format!("cannot start {threads} CPU threads: {e}")))?;
        let mut eval = HorizonEvaluator {
            params: model.cast(),
            snapshot: run.cast(),
            lanes: None,
            lockstep,
            horizon_steps,
            pool,
        };
        eval.retarget(&model, run, horizon_steps)?;
        Ok(eval)
    }

    /// Until [`Horizon::retarget`], candidates run `sc` from t = 0 over its whole length.
    pub fn for_scenario(sc: &Scenario, threads: usize) -> Result<Self> {
        let p = SimParams::<f64>::new(sc)?;
        let run = Run::start(&p);
        let steps = p.steps;
        Self::new(p, &run, steps, threads)
    }

    /// Whether rows run in SIMD lanes.
    pub fn is_lockstep(&self) -> bool {
        self.lanes.is_some()
    }
}

impl<T: CpuPrecision> Evaluator for HorizonEvaluator<T> {
    fn describe(&self) -> String {
        let path = if self.lanes.is_some() { "" } else { " scalar" };
        format!(
            "cpu-{}{path} horizon ({} threads)",
            T::NAME,
            self.pool.current_num_threads()
        )
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        let (p, snap, h) = (&self.params, &self.snapshot, self.horizon_steps);
        if let Some((lanes, start)) = &self.lanes {
            let path = LanePath::new(&p.legs)
                .ok_or_else(|| Error::Runtime("lockstep lanes cannot follow this path".into()))?;
            self.pool
                .install(|| evaluate_chunks_from(start, lanes, &path, genomes, out))?;
            return Ok(());
        }
        self.pool.install(|| {
            genomes
                .par_chunks_exact(GENES)
                .zip(out.par_iter_mut())
                .for_each(|(g, slot)| {
                    let gains: [T; 6] = std::array::from_fn(|i| T::from_f64(g[i]));
                    let mut run = snap.clone();
                    run.switch_gains(gains[2]);
                    run.advance(p, &gains, h, &mut NoSink);
                    *slot = run.summary(p);
                });
        });
        Ok(())
    }
}

impl<T: CpuPrecision> Horizon for HorizonEvaluator<T> {
    fn retarget(
        &mut self,
        model: &SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
    ) -> Result<()> {
        check_horizon(horizon_steps)?;
        let (params, snapshot) = run.cast::<T>().horizon(&model.cast(), horizon_steps);
        self.lanes = (self.lockstep && LanePath::new(&params.legs).is_some())
            .then(|| (params.cast::<T::Lanes>(), LaneRun::splat(&snapshot)));
        self.params = params;
        self.snapshot = snapshot;
        self.horizon_steps = horizon_steps;
        Ok(())
    }
}
