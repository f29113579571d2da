//! Progress reporting: what the optimiser tells its caller after every generation.

use serde::{Deserialize, Serialize};

/// Wall time of the three phases of one generation [s]. For generation 0, `trials_s` is the
/// time to sample the initial population.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTimes {
    /// Building every trial from the frozen old population (the optimiser's own work).
    pub trials_s: f64,
    /// The one batch call to the evaluator.
    pub evaluate_s: f64,
    /// Selection, the best member and these statistics (the optimiser's own work).
    pub select_s: f64,
}

impl PhaseTimes {
    /// The optimiser's own time (trials + selection), excluding evaluation.
    pub fn overhead_s(&self) -> f64 {
        self.trials_s + self.select_s
    }
}

/// The population after one generation (0 = the initial population).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerationStats {
    /// Generation index; 0 is the evaluated initial population.
    pub generation: usize,
    /// J of the best member (Deb's rules: a feasible member when there is one).
    #[serde(rename = "best_J")]
    pub best_j: f64,
    /// Genes of the best member.
    pub best_genome: Vec<f64>,
    /// Whether the best member is feasible.
    pub best_feasible: bool,
    /// Constraint violation of the best member (0 when feasible).
    pub best_violation: f64,
    /// Arithmetic mean of J over the feasible members only, in index order; `None` when no
    /// member is feasible. Infeasible J values are left out because a run that stopped early
    /// has a meaningless partial J.
    #[serde(rename = "mean_feasible_J")]
    pub mean_feasible_j: Option<f64>,
    /// Feasible members.
    pub feasible: usize,
    /// Population size.
    pub population: usize,
    /// Evaluations so far, counted over the whole run (across a resume too).
    pub evaluations: u64,
    /// Wall time of the phases; the only field that differs between identical runs.
    pub timing: PhaseTimes,
}

impl GenerationStats {
    /// A copy with the wall times zeroed, for comparing runs.
    pub fn without_timing(&self) -> Self {
        GenerationStats {
            timing: PhaseTimes::default(),
            ..self.clone()
        }
    }
}

/// Receives progress (a progress bar, a log, a history file).
pub trait Observer {
    /// Called after the initial population is evaluated and after every generation.
    fn generation(&mut self, stats: &GenerationStats);

    /// Polled before every generation; `true` ends the run with
    /// [`super::StopReason::Requested`] (e.g. on Ctrl-C, with the last checkpoint intact).
    fn stop_requested(&mut self) -> bool {
        false
    }
}

/// An observer that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn generation(&mut self, _stats: &GenerationStats) {}
}

impl<F: FnMut(&GenerationStats)> Observer for F {
    fn generation(&mut self, stats: &GenerationStats) {
        self(stats);
    }
}
