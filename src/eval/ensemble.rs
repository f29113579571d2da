//! The ensemble evaluator: one candidate scored over every member of an ensemble of seas, its
//! cost the members' aggregate (docs/model.md §5, §6). The members are scored as one batch by a
//! [`MemberEvaluator`]; aggregation runs on the host in member order, whichever backend scored
//! them.

use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::Aggregate;

use super::{Evaluator, MemberEvaluator, GENES};

/// The most (member, row) runs one ensemble batch holds. Every run's [`CostSummary`] is kept
/// until its row's members are aggregated, so the batch's memory grows with rows × members:
/// without a ceiling a typo (NP 1 000 000 × 4096 seas) grows until the system kills the
/// process. 2^25 runs hold about 6 GiB of results (192 bytes each, measured as ≈ 200 bytes of
/// resident memory a run).
pub const MAX_ENSEMBLE_RUNS: usize = 1 << 25;

/// Refuses `rows` rows (named `rows_name`: the flag or argument that sets them) of `members`
/// members each beyond [`MAX_ENSEMBLE_RUNS`] runs.
pub fn check_ensemble_runs(rows_name: &str, rows: usize, members: usize) -> Result<()> {
    if rows.saturating_mul(members) <= MAX_ENSEMBLE_RUNS {
        return Ok(());
    }
    Err(Error::field(
        rows_name,
        rows,
        format!(
            "at most {} with {members} ensemble members (rows x members at most \
             {MAX_ENSEMBLE_RUNS} runs a batch: each run's result, {} bytes, is held until its \
             row is aggregated)",
            MAX_ENSEMBLE_RUNS / members.max(1),
            std::mem::size_of::<CostSummary>()
        ),
    ))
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
