//! The experiment layer: what a user asks detune to do, as library functions that take
//! validated inputs and return result values — [`tune`] (plain and robust), [`robust`] (the
//! out-of-sample comparison), [`adapt`] (online re-tuning along a voyage) and [`bench`]. The
//! app layer turns flags into these inputs and writes what comes back; other front ends call
//! the same functions.

pub mod adapt;
pub mod bench;
pub mod paired;
pub mod robust;
pub mod spec;
pub mod tune;
pub mod voyages;

use std::path::Path;

use crate::de::{Bounds, DeResult, DeSettings, DeState, NoObserver, Observer, Optimizer};
use crate::eval::{Counted, Evaluator};
use crate::model::control::ismc::ORDERED_GAINS;
use crate::model::control::Gains;
use crate::model::cost::CostSummary;
use crate::numerics::error::Result;
use crate::scenario::{validate_bounds, ControllerSpec, Scenario};

/// The DE search box of the ISMC: the controller's `lower`/`upper` with the ordered pair
/// k3 ≤ k4 (docs/model.md §4, §7).
pub fn ismc_bounds(controller: &ControllerSpec) -> Result<Bounds> {
    validate_bounds(&controller.lower, &controller.upper)?;
    Bounds::new(
        controller.lower.to_vec(),
        controller.upper.to_vec(),
        Some(ORDERED_GAINS),
    )
}

/// Where a DE run starts: afresh (the baseline gains in row 0 when the settings include it,
/// `digest` saved in every checkpoint) or from a saved state with that digest.
pub enum Start {
    /// A new run.
    Fresh {
        /// What checkpoints are tied to ([`tune::run_digest`]).
        digest: String,
    },
    /// Continues a checkpoint; refused when its digest or settings differ.
    Resume {
        /// The digest this run has.
        digest: String,
        /// The saved state.
        state: Box<DeState<CostSummary>>,
    },
}

/// The DE optimiser over the ISMC gains of `sc` (search box from the controller, baseline in
/// row 0), fresh or resumed: built before anything is written, so bad settings or a
/// checkpoint that does not match are reported while the run folder is untouched.
pub fn optimizer(
    sc: &Scenario,
    settings: &DeSettings,
    start: Start,
) -> Result<Optimizer<CostSummary>> {
    let bounds = ismc_bounds(&sc.spec.controller)?;
    let baseline = sc.spec.controller.baseline_gains;
    match start {
        Start::Fresh { digest } => {
            Ok(
                Optimizer::new(settings.clone(), bounds, Some(baseline.as_genome()))?
                    .with_digest(digest),
            )
        }
        Start::Resume { digest, state } => {
            Optimizer::resume(settings.clone(), bounds, &digest, *state)
        }
    }
}

/// Runs `optimizer` to its stop, every generation one checked batch on `evaluator`: the one
/// sequence every experiment uses.
pub fn optimise(
    mut optimizer: Optimizer<CostSummary>,
    evaluator: &mut dyn Evaluator,
    observer: &mut dyn Observer,
    checkpoint: Option<&Path>,
) -> Result<DeResult<CostSummary>> {
    let mut counted = Counted::new(evaluator);
    optimizer.run(&mut counted, observer, checkpoint)
}

/// [`optimise`] from scratch with no checkpoint and no observer: the best gains found.
pub fn tune_gains(
    sc: &Scenario,
    settings: &DeSettings,
    evaluator: &mut dyn Evaluator,
) -> Result<Gains> {
    let start = Start::Fresh {
        digest: String::new(),
    };
    let r = optimise(
        optimizer(sc, settings, start)?,
        evaluator,
        &mut NoObserver,
        None,
    )?;
    tune::gains_of(&r.best_genome)
}

/// A run's cost is what DE optimises: J, and Deb's feasibility and violation.
impl crate::de::Score for crate::model::cost::CostSummary {
    fn j(&self) -> f64 {
        self.j
    }
    fn feasible(&self) -> bool {
        self.feasible
    }
    fn violation(&self) -> f64 {
        self.violation
    }
}

/// The checked, counting wrapper of a batch evaluator is DE's objective.
impl crate::de::Objective for Counted<'_> {
    type Score = crate::model::cost::CostSummary;

    fn describe(&self) -> String {
        Counted::describe(self)
    }

    fn evaluate(&mut self, genomes: &[f64]) -> Result<Vec<Self::Score>> {
        Counted::evaluate(self, genomes)
    }
}
