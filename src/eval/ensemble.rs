//! The ensemble evaluator: one candidate scored over every member of an ensemble of seas, its
//! cost the members' aggregate (docs/model.md §5, §6). The members are scored as one batch by a
//! [`MemberEvaluator`]; aggregation runs on the host in member order, whichever backend scored
//! them.

use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::Aggregate;

use super::{Evaluator, MemberEvaluator, GENES};

/// Refuses `rows` rows (named `rows_name`: the flag or argument that sets them) of `members`
/// members each beyond [`super::MAX_BATCH_RUNS`] runs: every run's result is held until its
/// row's members are aggregated.
pub fn check_ensemble_runs(rows_name: &str, rows: usize, members: usize) -> Result<()> {
    super::check_batch_runs(
        rows_name,
        rows,
        members,
        "ensemble members",
        &format!(
            "rows x members at most {} runs a batch: each run's result, {} bytes, is held until \
             its row is aggregated",
            super::MAX_BATCH_RUNS,
            std::mem::size_of::<CostSummary>()
        ),
    )
}

/// How an ensemble's aggregate over `members` describes itself (in reports and checkpoints).
pub fn describe(members: &dyn MemberEvaluator) -> String {
    format!(
        "ensemble of {} on {}",
        members.members(),
        members.describe()
    )
}

/// Scores each genome over every member of an ensemble, then aggregates: the [`Evaluator`] the
/// optimiser sees for a robust tune.
pub struct EnsembleEvaluator {
    members: Box<dyn MemberEvaluator>,
    aggregate: Aggregate,
}

impl EnsembleEvaluator {
    /// The members' batch backend, combined with `aggregate`.
    pub fn new(members: Box<dyn MemberEvaluator>, aggregate: Aggregate) -> Result<Self> {
        if members.members() == 0 {
            return Err(Error::field("--ensemble", 0, "at least 1 member"));
        }
        aggregate.validate()?;
        Ok(EnsembleEvaluator { members, aggregate })
    }

    /// Every member's results for `genomes`: `[member][row]`.
    pub fn member_results(&mut self, genomes: &[f64]) -> Result<Vec<Vec<CostSummary>>> {
        let rows = genomes.len() / GENES;
        check_ensemble_runs("rows", rows, self.members.members())?;
        let results = self.members.evaluate_members(genomes)?;
        if results.len() != self.members.members() || results.iter().any(|m| m.len() != rows) {
            return Err(Error::Runtime(format!(
                "backend {} returned the wrong number of member results",
                self.members.describe()
            )));
        }
        Ok(results)
    }

    /// Each row's aggregate beside every member's results (`[member][row]`), from one batch.
    pub fn evaluate_with_members(
        &mut self,
        genomes: &[f64],
    ) -> Result<(Vec<CostSummary>, Vec<Vec<CostSummary>>)> {
        let per_member = self.member_results(genomes)?;
        let rows = genomes.len() / GENES;
        let aggregate = (0..rows)
            .map(|row| {
                let members: Vec<CostSummary> = per_member.iter().map(|m| m[row]).collect();
                self.aggregate.combine(&members)
            })
            .collect();
        Ok((aggregate, per_member))
    }
}

impl Evaluator for EnsembleEvaluator {
    fn describe(&self) -> String {
        describe(self.members.as_ref())
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        let (aggregate, _) = self.evaluate_with_members(genomes)?;
        out.copy_from_slice(&aggregate);
        Ok(())
    }

    fn device_counters(&self) -> Option<super::DeviceCounters> {
        self.members.device_counters()
    }
}
