//! Population × ensemble in one dispatch: every member's sea is a scenario of the params buffer,
//! and every (member, candidate) pair a lane.
//!
//! Lanes are member-major (lane = member · NP + row): consecutive lanes, hence whole warps and
//! workgroups for NP ≥ 32, share one scenario, so the params reads of a warp stay broadcast loads
//! of one address. Only the per-lane cost totals come back; the host turns them into summaries
//! with each member's own cost constants and [`crate::scenario::ensemble::Aggregate::combine`] reduces
//! them in member order, exactly as it does for the CPU's [`crate::eval::CpuEnsemble`].

use super::context::{GpuContext, GpuDevice};
use super::layout::{self, Genome};
use super::{pack_genomes, AdapterSummary, GpuError};
use crate::eval::{MemberEvaluator, GENES};
use crate::model::cost::CostSummary;
use crate::numerics::error::Result;
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::SimParams;

/// Scores a batch in every member of an ensemble with one kernel dispatch (split only where the
/// batch exceeds what one dispatch can hold).
#[derive(Debug)]
pub struct GpuEnsemble {
    context: GpuContext,
    /// Each member's parameters at t = 0, and the params block its lanes start in (a member
    /// whose sea changes takes one block per stretch).
    params: Vec<(SimParams<f32>, u32)>,
}

impl GpuEnsemble {
    /// Opens the preferred adapter and uploads every member's sea.
    pub fn new(members: &[Scenario]) -> Result<Self> {
        Self::with_device(GpuDevice::request()?, members)
    }

    /// Uploads every member's sea to a device the caller opened.
    pub fn with_device(gpu: GpuDevice, members: &[Scenario]) -> Result<Self> {
        if members.is_empty() {
            return Err(crate::numerics::error::Error::field(
                "--ensemble",
                0,
                "at least 1 member",
            ));
        }
        let mut params = Vec::with_capacity(members.len());
        let mut packed = Vec::with_capacity(members.len());
        let mut legs = Vec::new();
        for member in members {
            let voyage = Voyage::<f32>::new(member)?;
            let first = packed.len();
            let (blocks, member_legs) = layout::pack_voyage(&voyage, first)?;
            packed.extend(blocks);
            legs.extend(member_legs);
            let block = u32::try_from(first)
                .map_err(|_| GpuError::Input(format!("params block {first} exceeds u32")))?;
            params.push((voyage.first().clone(), block));
        }
        let context = GpuContext::new(gpu, &packed, &legs)?;
        Ok(GpuEnsemble { context, params })
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        self.context.device().summary()
    }

    /// The kernel context (dispatch limits, device).
    pub fn context_mut(&mut self) -> &mut GpuContext {
        &mut self.context
    }

    /// The lanes of `genomes` in every member, member-major.
    fn lanes(&self, genomes: &[f64]) -> std::result::Result<Vec<Genome>, GpuError> {
        let rows = pack_genomes(genomes)?;
        let mut lanes = Vec::with_capacity(rows.len() * self.params.len());
        for &(_, scenario) in &self.params {
            lanes.extend(rows.iter().map(|g| Genome { scenario, ..*g }));
        }
        Ok(lanes)
    }
}

impl MemberEvaluator for GpuEnsemble {
    fn describe(&self) -> String {
        format!("gpu ({}), one dispatch per batch", self.adapter())
    }

    fn members(&self) -> usize {
        self.params.len()
    }

    fn device_counters(&self) -> Option<crate::eval::DeviceCounters> {
        Some(crate::eval::DeviceCounters {
            dispatches: self.context.dispatches(),
            kernel_seconds: self.context.kernel_seconds(),
        })
    }

    fn evaluate_span(
        &mut self,
        genomes: &[f64],
        span: std::ops::Range<usize>,
    ) -> Result<Vec<CostSummary>> {
        let pieces = crate::eval::member_pieces(genomes.len() / GENES, self.params.len(), &span)?;
        let rows = pack_genomes(genomes)?;
        let mut lanes = Vec::with_capacity(span.len());
        for &(member, start, end) in &pieces {
            let scenario = self.params[member].1;
            lanes.extend(rows[start..end].iter().map(|g| Genome { scenario, ..*g }));
        }
        let (results, _) = self.context.run(&lanes, None)?;
        let mut summaries = Vec::with_capacity(span.len());
        let mut results = results.iter();
        for &(member, start, end) in &pieces {
            let c = &self.params[member].0.cost;
            summaries.extend(
                results.by_ref().take(end - start).map(|r| {
                    layout::totals_of(r).summary(c.steps, f64::from(c.runaway_track), c.dt)
                }),
            );
        }
        Ok(summaries)
    }

    fn evaluate_members(&mut self, genomes: &[f64]) -> Result<Vec<Vec<CostSummary>>> {
        let rows = genomes.len() / GENES;
        let lanes = self.lanes(genomes)?;
        let (results, _) = self.context.run(&lanes, None)?;
        if rows == 0 {
            return Ok(vec![Vec::new(); self.params.len()]);
        }
        Ok(results
            .chunks(rows)
            .zip(&self.params)
            .map(|(member, (p, _))| {
                let c = &p.cost;
                member
                    .iter()
                    .map(|r| {
                        layout::totals_of(r).summary(c.steps, f64::from(c.runaway_track), c.dt)
                    })
                    .collect()
            })
            .collect())
    }
}
