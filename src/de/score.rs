//! What DE needs to know of a candidate's result, and the batch objective that produces them.
//! DE compares scores by Deb's rules alone ([`super::deb_better`]), so any result type that
//! states its J, feasibility and violation can be optimised; the rest of it (cost terms,
//! metrics) is carried along untouched, into checkpoints too.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::numerics::error::Result;

/// A candidate's result as DE sees it.
pub trait Score: Clone + std::fmt::Debug + PartialEq + Serialize + DeserializeOwned {
    /// The cost J (compared only between feasible candidates; smaller is better).
    fn j(&self) -> f64;
    /// Whether the candidate satisfies every constraint.
    fn feasible(&self) -> bool;
    /// How far an infeasible candidate is from feasible (≥ 0; compared only between infeasible
    /// candidates).
    fn violation(&self) -> f64;
}

/// The objective DE minimises, one batch at a time.
pub trait Objective {
    /// The result of one candidate.
    type Score: Score;

    /// Who scores the batches, for messages (e.g. `cpu-f64 (2 threads)`).
    fn describe(&self) -> String;

    /// Scores a flat row-major batch of genomes: one result per row, in row order. A row's
    /// result must depend on its own genes alone, so a run is the same whatever the batch is
    /// split into.
    fn evaluate(&mut self, genomes: &[f64]) -> Result<Vec<Self::Score>>;
}

/// The plainest score: J, feasibility and violation and nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Fitness {
    /// The cost.
    #[serde(rename = "J")]
    pub j: f64,
    /// Feasible or not.
    pub feasible: bool,
    /// Constraint violation (0 when feasible).
    pub violation: f64,
}

impl Score for Fitness {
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

/// A borrowed objective is an objective, so a caller keeps its own after a run.
impl<O: Objective + ?Sized> Objective for &mut O {
    type Score = O::Score;

    fn describe(&self) -> String {
        (**self).describe()
    }

    fn evaluate(&mut self, genomes: &[f64]) -> Result<Vec<Self::Score>> {
        (**self).evaluate(genomes)
    }
}
