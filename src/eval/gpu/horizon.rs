//! The receding-horizon evaluator on a GPU (docs/model.md §8: "on a GPU each re-tune is one batch per
//! generation").
//!
//! Every lane continues the voyage's snapshot over the horizon: the kernel starts it from the
//! scenario's start record ([`super::layout::StartState`]: state, active leg, step, and the
//! chattering history its restarted cost carries over), which for a plain tune is the run's
//! t = 0. The snapshot and the optimiser's model arrive in `f64` and are rounded once to `f32`
//! by [`Real::from_f64`] ([`Run::cast`], [`SimParams::cast`]), the conversion the CPU `f32`
//! path uses, so the GPU continues exactly the `f32` numbers a CPU `f32` horizon would.
//!
//! The kernel is compiled once per `adapt` run, in the constructor; each re-tune rewrites the
//! parameters and legs in place ([`GpuContext::set_scenarios`]).
//!
//! [`Real::from_f64`]: crate::numerics::real::Real::from_f64

use super::layout;
use super::{AdapterSummary, GpuContext, GpuDevice, GpuEvaluator, TraceRecord};
use crate::eval::{Evaluator, Horizon};
use crate::model::cost::CostSummary;
use crate::numerics::error::Result;
use crate::scenario::Scenario;
use crate::sim::{Run, SimParams};

/// Scores candidates from a snapshot over a horizon on a GPU, one lane per candidate: a
/// single-scenario [`GpuEvaluator`] whose one params block is rewritten at every re-tune.
#[derive(Debug)]
pub struct GpuHorizonEvaluator {
    /// Its params are the horizon's (their step count and cost length the horizon's).
    inner: GpuEvaluator,
}

impl GpuHorizonEvaluator {
    /// Opens the preferred adapter and compiles the kernel; until [`Horizon::retarget`], the
    /// candidates run `scenario` from t = 0 over its whole length (in its first sea: a horizon
    /// assumes the sea in force).
    pub fn new(scenario: &Scenario) -> Result<Self> {
        let gpu = GpuDevice::request()?;
        Self::with_device(gpu, scenario)
    }

    /// As [`GpuHorizonEvaluator::new`], on a device the caller opened (tests inject theirs).
    pub fn with_device(gpu: GpuDevice, scenario: &Scenario) -> Result<Self> {
        let params = SimParams::<f32>::new(scenario)?;
        let (packed, legs) = layout::pack_params(&params)?;
        let context = GpuContext::new(gpu, &[packed], &legs)?;
        Ok(GpuHorizonEvaluator {
            inner: GpuEvaluator { context, params },
        })
    }

    /// Points the candidates at a snapshot already in `f32`: they continue `run` for
    /// `horizon_steps` steps under `model`. [`Horizon::retarget`] is this after rounding its
    /// `f64` arguments; tests use it to start lanes from a CPU `f32` run.
    pub fn retarget_f32(
        &mut self,
        model: &SimParams<f32>,
        run: &Run<f32>,
        horizon_steps: usize,
    ) -> Result<()> {
        let (params, packed, legs) = pack_horizon_block(model, run, horizon_steps)?;
        self.inner.context.set_scenarios(&[packed], &legs)?;
        self.inner.params = params;
        Ok(())
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        self.inner.adapter()
    }

    /// The `f32` parameters of the current horizon.
    pub fn params(&self) -> &SimParams<f32> {
        self.inner.params()
    }

    /// Evaluates `genomes` and records the first `lanes` lanes for up to `steps` steps from the
    /// snapshot: row 0 is the snapshot's state, row j the state j steps later (rows whose
    /// `valid` is 0 were not reached).
    pub fn evaluate_traced(
        &mut self,
        genomes: &[f64],
        lanes: usize,
        steps: usize,
    ) -> Result<(Vec<CostSummary>, Vec<Vec<TraceRecord>>)> {
        self.inner.evaluate_traced(genomes, lanes, steps)
    }
}

impl Evaluator for GpuHorizonEvaluator {
    fn describe(&self) -> String {
        format!("gpu horizon ({})", self.adapter())
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        self.inner.evaluate(genomes, out)
    }
}

impl Horizon for GpuHorizonEvaluator {
    fn retarget(
        &mut self,
        model: &SimParams<f64>,
        run: &Run<f64>,
        horizon_steps: usize,
    ) -> Result<()> {
        self.retarget_f32(&model.cast(), &run.cast(), horizon_steps)
    }
}

/// The horizon's `f32` constants and its params block with legs: lanes continue `run` for
/// `horizon_steps` steps under `model`, refused like every backend's horizon when it has no
/// step.
pub(super) fn pack_horizon_block(
    model: &SimParams<f32>,
    run: &Run<f32>,
    horizon_steps: usize,
) -> Result<(SimParams<f32>, layout::Params, Vec<layout::Leg>)> {
    crate::eval::horizon::check_horizon(horizon_steps)?;
    let (params, start) = run.horizon(model, horizon_steps);
    let (packed, legs) = layout::pack_params_from(&params, &start)?;
    Ok((params, packed, legs))
}
