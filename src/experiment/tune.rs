//! Tuning the ISMC gains by DE on one scenario or on an ensemble of seas (docs/model.md §7):
//! the inputs, the evaluator they call for, the run, and the reference re-runs of the best and
//! the baseline gains that every tune report rests on.

use std::path::Path;
use std::time::Instant;

use crate::de::{DeResult, DeSettings, DeState, Observer, Optimizer};
use crate::eval::backend::check_values;
use crate::eval::{Backend, Evaluator, TuneEvaluator};
use crate::model::control::Gains;
use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::numerics::hash::fnv1a;
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::Trajectory;

use super::{optimise, optimizer, Start};

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.json";

/// The copy of a file-given ship in a run folder, which its `config.toml` names.
pub const SHIP_COPY: &str = "ship.toml";

/// The DE state of a tune, as checkpoints hold it.
pub type TuneState = DeState<CostSummary>;

/// The outcome of a tune's DE run.
pub type TuneResult = DeResult<CostSummary>;

/// Everything a tune needs, validated.
#[derive(Debug, Clone)]
pub struct TuneInputs {
    /// The scenario (with its ship).
    pub scenario: Scenario,
    /// DE settings.
    pub de: DeSettings,
    /// The ensemble of seas for a robust tune; `None` tunes on the scenario's own sea.
    pub ensemble: Option<EnsembleSpec>,
    /// Which backend scores the generations.
    pub backend: Backend,
    /// CPU threads (0: all cores).
    pub threads: usize,
}

impl TuneInputs {
    /// The evaluator of the generations: the scenario alone, or population × members of the
    /// drawn ensemble as one batch, aggregated on the host. Built before anything is written,
    /// so a missing GPU is reported at once.
    pub fn evaluator(&self) -> Result<Box<dyn Evaluator>> {
        self.parts()?.into_evaluator()
    }

    /// [`TuneInputs::evaluator`] before its members' results are combined, for a front end
    /// that places the parts elsewhere (the cluster splits an ensemble's (member, row) runs).
    pub fn parts(&self) -> Result<TuneEvaluator> {
        if let Some(ensemble) = &self.ensemble {
            crate::eval::ensemble::check_ensemble_runs("--pop", self.de.pop, ensemble.members)?;
        }
        let e = self
            .backend
            .tune(&self.scenario, self.ensemble.as_ref(), self.threads)?;
        let c = &self.scenario.spec.controller;
        let describe = e.describe();
        check_values(&describe, "controller.lower", &c.lower)?;
        check_values(&describe, "controller.upper", &c.upper)?;
        check_values(
            &describe,
            "controller.baseline_gains",
            c.baseline_gains.as_genome(),
        )?;
        for (r, g) in self.de.initial_population.iter().enumerate() {
            check_values(&describe, &format!("de.initial_population[{r}]"), g)?;
        }
        Ok(e)
    }

    /// Instance-steps of one candidate: the run's steps times the ensemble's members.
    pub fn steps_per_candidate(&self) -> u64 {
        self.scenario.steps() as u64 * self.ensemble.as_ref().map_or(1, |e| e.members as u64)
    }
}

/// A finished tune.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// The DE outcome.
    pub result: TuneResult,
    /// The backend that scored the generations ([`Evaluator::describe`]).
    pub backend: String,
    /// Wall time of the DE run in this process [s].
    pub wall_s: f64,
    /// Instance-steps of one candidate (steps × members).
    pub steps_per_candidate: u64,
}

/// The optimiser of a tune scored by a backend described as `backend`
/// ([`Evaluator::describe`]), from scratch or continuing `resume`; refuses a checkpoint of
/// another scenario, ship, backend kind or DE trajectory before anything runs.
pub fn start(
    inputs: &TuneInputs,
    backend: &str,
    resume: Option<TuneState>,
) -> Result<Optimizer<CostSummary>> {
    let kind = crate::eval::backend::kind_of(backend);
    let digest = run_digest(&inputs.scenario, kind, inputs.ensemble.as_ref())?;
    let start = match resume {
        Some(state) => {
            // A checkpoint from before the digest left a ship file's name out has it in, and
            // its folder's config.toml still names that file.
            let named = named_ship_digest(&inputs.scenario, kind, inputs.ensemble.as_ref())?;
            Start::Resume {
                digest: if state.digest == named { named } else { digest },
                state: Box::new(state),
            }
        }
        None => Start::Fresh { digest },
    };
    optimizer(&inputs.scenario, &inputs.de, start)
}

/// Runs the tune prepared by [`start`] on `evaluator` (from [`TuneInputs::evaluator`]),
/// saving the state to `checkpoint` after every generation.
pub fn tune(
    inputs: &TuneInputs,
    optimizer: Optimizer<CostSummary>,
    evaluator: &mut dyn Evaluator,
    observer: &mut dyn Observer,
    checkpoint: Option<&Path>,
) -> Result<Tuned> {
    let started = Instant::now();
    let result = optimise(optimizer, evaluator, observer, checkpoint)?;
    Ok(Tuned {
        result,
        backend: evaluator.describe(),
        wall_s: started.elapsed().as_secs_f64(),
        steps_per_candidate: inputs.steps_per_candidate(),
    })
}

/// What a checkpoint is tied to: the scenario, the ensemble, the ship data and the backend
/// kind (backends differ in precision, so a resume must use the same one). The scenario part
/// hashes the TOML of the scenario with the ensemble as its last table, exactly as run folders
/// written before the experiment file type existed hashed it, so their checkpoints still
/// resume; a test holds that against a committed run folder. A ship from a file is hashed by
/// its data alone: the scenario part names it by its copy in the run folder ([`SHIP_COPY`])
/// whatever path it was given by.
pub fn run_digest(sc: &Scenario, backend: &str, ensemble: Option<&EnsembleSpec>) -> Result<String> {
    let mut spec = sc.spec.clone();
    if !crate::model::ship::presets::PRESET_NAMES.contains(&spec.ship.as_str()) {
        spec.ship = SHIP_COPY.to_string();
    }
    digest_of(&spec, sc, backend, ensemble)
}

/// [`run_digest`] as checkpoints had it before 2026-12-24, a ship file's path included.
fn named_ship_digest(
    sc: &Scenario,
    backend: &str,
    ensemble: Option<&EnsembleSpec>,
) -> Result<String> {
    digest_of(&sc.spec, sc, backend, ensemble)
}

fn digest_of(
    spec: &crate::scenario::ScenarioSpec,
    sc: &Scenario,
    backend: &str,
    ensemble: Option<&EnsembleSpec>,
) -> Result<String> {
    let ship = toml::to_string(&sc.ship)
        .map_err(|e| Error::Runtime(format!("cannot encode ship: {e}")))?;
    Ok(format!(
        "scenario {} ship {} backend {}",
        fnv1a(crate::scenario::digest_text(spec, ensemble)?.as_bytes()),
        fnv1a(ship.as_bytes()),
        backend
    ))
}

/// The best and the baseline gains re-run on the f64 reference over the whole voyage: what a
/// tune's summary, trajectories and figures show, whichever backend tuned.
#[derive(Debug, Clone)]
pub struct ReferenceRuns {
    /// The tuned gains.
    pub best_gains: Gains,
    /// Their cost.
    pub best: CostSummary,
    /// Their time series.
    pub best_trajectory: Trajectory,
    /// The scenario's baseline gains.
    pub baseline_gains: Gains,
    /// Their cost.
    pub baseline: CostSummary,
    /// Their time series.
    pub baseline_trajectory: Trajectory,
}

/// One recorded run of `gains` over the whole of `sc` on the f64 reference: what `simulate`
/// reports and every tune report rests on.
pub fn reference_run(sc: &Scenario, gains: &Gains) -> Result<(CostSummary, Trajectory)> {
    let voyage = Voyage::<f64>::new(sc)?;
    let mut trajectory = Trajectory::default();
    let cost = voyage.simulate(gains, &mut trajectory);
    Ok((cost, trajectory))
}

/// Re-runs `best_genome` and the baseline gains of `sc` on the f64 reference.
pub fn reference_runs(sc: &Scenario, best_genome: &[f64]) -> Result<ReferenceRuns> {
    let best_gains = gains_of(best_genome)?;
    let baseline_gains = sc.spec.controller.baseline_gains;
    let (best, best_trajectory) = reference_run(sc, &best_gains)?;
    let (baseline, baseline_trajectory) = reference_run(sc, &baseline_gains)?;
    Ok(ReferenceRuns {
        best_gains,
        best,
        best_trajectory,
        baseline_gains,
        baseline,
        baseline_trajectory,
    })
}

/// The ISMC gains of a DE genome.
pub fn gains_of(genome: &[f64]) -> Result<Gains> {
    Gains::from_genome(genome).ok_or_else(|| {
        Error::Invalid(format!(
            "a genome of {} genes is not an ISMC gain vector (6 genes)",
            genome.len()
        ))
    })
}
