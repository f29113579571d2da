//! Batch evaluation: the seam between the optimiser and the backends.
//!
//! An [`Evaluator`] takes a flat batch of genomes (rows × [`Evaluator::genes`], row-major) and
//! writes one [`CostSummary`] per row. The CPU backend ([`cpu`]) and the GPU backend implement
//! it; the optimiser sees only `&mut dyn Evaluator`. Input checks and evaluation counting
//! happen once, in [`Counted`], not in each backend.

pub mod backend;
#[cfg(feature = "mpi")]
pub mod cluster;
pub mod cpu;
pub mod ensemble;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod horizon;
pub mod lanes;
pub mod shares;

use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};

pub use backend::{Backend, VoyageHorizons};
pub use cpu::{CpuEnsemble, CpuEvaluator};
pub use ensemble::EnsembleEvaluator;
pub use horizon::HorizonEvaluator;

/// Number of genes of an ISMC genome (k0..k5).
pub const GENES: usize = 6;

/// The most runs one batch holds where a batch multiplies the population: a robust tune's NP
/// rows × its ensemble's members, or every voyage's generation batched on one GPU (voyages ×
/// NP lanes). Every run's result is held on the host until the batch is combined, so without a
/// ceiling a typo (NP 1 000 000 × 4096 seas) grows until the system kills the process. 2^25
/// runs hold about 6 GiB of results (192 bytes each, measured as ≈ 200 bytes of resident
/// memory a run).
pub const MAX_BATCH_RUNS: usize = 1 << 25;

/// Refuses `rows` rows (named `rows_name`: the flag or argument that sets them) of `per_row`
/// runs each (`per_row_what`: what those runs are, e.g. "ensemble members") beyond
/// [`MAX_BATCH_RUNS`], naming the largest `rows` allowed and `why`.
pub fn check_batch_runs(
    rows_name: &str,
    rows: usize,
    per_row: usize,
    per_row_what: &str,
    why: &str,
) -> Result<()> {
    if rows.saturating_mul(per_row) <= MAX_BATCH_RUNS {
        return Ok(());
    }
    Err(Error::field(
        rows_name,
        rows,
        format!(
            "at most {} with {per_row} {per_row_what} ({why})",
            MAX_BATCH_RUNS / per_row.max(1)
        ),
    ))
}

/// Evaluates a batch of candidate genomes. `Send`, so a front end can run a batch on a
/// thread of its own while its caller stays responsive (the Python face polls for Ctrl-C).
pub trait Evaluator: Send {
    /// Backend and device, for reports (e.g. `cpu-f64 (2 threads)`).
    fn describe(&self) -> String;

    /// Genes per row.
    fn genes(&self) -> usize {
        GENES
    }

    /// Scores `genomes.len() / genes()` rows into `out` (same length). Implementations may
    /// assume the batch was checked by [`Counted`].
    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()>;

    /// What the device behind this evaluator did so far (a GPU's dispatches and kernel time);
    /// `None` for the CPU.
    fn device_counters(&self) -> Option<DeviceCounters> {
        None
    }
}

/// A device-side evaluator's running counts, for `bench`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DeviceCounters {
    /// Kernel dispatches so far (more than one per batch when a batch is split by the device's
    /// limits or in time).
    pub dispatches: u64,
    /// The kernel's own time so far [s], from timestamp queries; `None` without them.
    pub kernel_seconds: Option<f64>,
}

/// Evaluates one batch of genomes in each of several scenarios (the members of an ensemble) at
/// once, so a backend can schedule population × members as one batch: the CPU as one parallel
/// loop ([`CpuEnsemble`]), the GPU as one dispatch. The optimiser never sees it: an
/// [`EnsembleEvaluator`] combines its results into an [`Evaluator`].
pub trait MemberEvaluator: Send {
    /// Backend and device, for reports.
    fn describe(&self) -> String;

    /// Number of members (scenarios).
    fn members(&self) -> usize;

    /// Scores every row of `genomes` (row-major, [`GENES`] each, already checked) in every
    /// member: `[member][row]`.
    fn evaluate_members(&mut self, genomes: &[f64]) -> Result<Vec<Vec<CostSummary>>>;

    /// Scores the runs `span` of the member-major (member, row) space of `genomes` (run
    /// `member · rows + row`), one summary per run in span order, each bit for bit that run's
    /// result in [`MemberEvaluator::evaluate_members`]: a cluster rank's share of a robust
    /// batch. This fallback scores every member and keeps the span; the backends score the
    /// span alone.
    fn evaluate_span(
        &mut self,
        genomes: &[f64],
        span: std::ops::Range<usize>,
    ) -> Result<Vec<CostSummary>> {
        let rows = genomes.len() / GENES;
        member_pieces(rows, self.members(), &span)?;
        let all = self.evaluate_members(genomes)?;
        Ok(all.concat()[span].to_vec())
    }

    /// As [`Evaluator::device_counters`].
    fn device_counters(&self) -> Option<DeviceCounters> {
        None
    }
}

/// The pieces of the runs `span` of a member-major (member, row) space of `members` × `rows`:
/// `(member, first row, end row)` in span order, so a backend can score each piece as a
/// contiguous block of one member's rows. Refuses a span beyond the space.
pub fn member_pieces(
    rows: usize,
    members: usize,
    span: &std::ops::Range<usize>,
) -> Result<Vec<(usize, usize, usize)>> {
    let runs = rows.saturating_mul(members);
    if span.start > span.end || span.end > runs {
        return Err(Error::Invalid(format!(
            "runs {}..{} are outside the {members} members x {rows} rows of the batch",
            span.start, span.end
        )));
    }
    let mut pieces = Vec::new();
    let mut run = span.start;
    while run < span.end {
        let (member, row) = (run / rows, run % rows);
        let end = (span.end - member * rows).min(rows);
        pieces.push((member, row, end));
        run += end - row;
    }
    Ok(pieces)
}

/// A tune's evaluator before its results are combined: the scenario's own batch evaluator, or
/// the members of an ensemble and the rule that aggregates them. A cluster splits the first by
/// rows and the second by (member, row) runs, then combines on the leader as one process does.
pub enum TuneEvaluator {
    /// Candidates over the scenario alone.
    Scenario(Box<dyn Evaluator>),
    /// Candidates over every member of an ensemble, aggregated on the host.
    Ensemble(
        Box<dyn MemberEvaluator>,
        crate::scenario::ensemble::Aggregate,
    ),
}

impl TuneEvaluator {
    /// The description of the evaluator [`TuneEvaluator::into_evaluator`] makes.
    pub fn describe(&self) -> String {
        match self {
            TuneEvaluator::Scenario(e) => e.describe(),
            TuneEvaluator::Ensemble(m, _) => ensemble::describe(m.as_ref()),
        }
    }

    /// The evaluator the optimiser sees.
    pub fn into_evaluator(self) -> Result<Box<dyn Evaluator>> {
        match self {
            TuneEvaluator::Scenario(e) => Ok(e),
            TuneEvaluator::Ensemble(m, aggregate) => {
                Ok(Box::new(EnsembleEvaluator::new(m, aggregate)?))
            }
        }
    }
}

/// Wraps an evaluator: checks every batch once and counts evaluations.
pub struct Counted<'a> {
    inner: &'a mut dyn Evaluator,
    evaluations: u64,
}

impl<'a> Counted<'a> {
    /// Wraps `inner`.
    pub fn new(inner: &'a mut dyn Evaluator) -> Self {
        Counted {
            inner,
            evaluations: 0,
        }
    }

    /// Evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The wrapped backend's description.
    pub fn describe(&self) -> String {
        self.inner.describe()
    }

    /// The wrapped backend's device counts so far ([`Evaluator::device_counters`]).
    pub fn device_counters(&self) -> Option<DeviceCounters> {
        self.inner.device_counters()
    }

    /// Checks shape and finiteness, then evaluates; returns one summary per row.
    pub fn evaluate(&mut self, genomes: &[f64]) -> Result<Vec<CostSummary>> {
        let rows = check_batch(self.inner.genes(), genomes)?;
        let mut out = vec![CostSummary::default(); rows];
        self.inner.evaluate(genomes, &mut out)?;
        check_results(&self.inner.describe(), &out)?;
        self.evaluations += rows as u64;
        Ok(out)
    }
}

/// The rows of a flat batch of `genes`-gene genomes, refused when the batch is not a whole
/// number of genomes or holds a non-finite gene: the one input check of every evaluation
/// ([`Counted`], and the front ends that read member results beside the aggregate).
pub fn check_batch(genes: usize, genomes: &[f64]) -> Result<usize> {
    if genes == 0 || !genomes.len().is_multiple_of(genes) {
        return Err(Error::Invalid(format!(
            "a batch of {} numbers is not a whole number of {genes}-gene genomes",
            genomes.len()
        )));
    }
    if let Some(i) = genomes.iter().position(|g| !g.is_finite()) {
        return Err(Error::Invalid(format!(
            "genome {} gene {} is {}: genes must be finite",
            i / genes,
            i % genes,
            genomes[i]
        )));
    }
    Ok(genomes.len() / genes)
}

/// Refuses results with a non-finite J or violation: a backend fault, never a candidate's.
pub fn check_results(describe: &str, results: &[CostSummary]) -> Result<()> {
    match results
        .iter()
        .position(|r| !(r.j.is_finite() && r.violation.is_finite()))
    {
        Some(bad) => Err(Error::Runtime(format!(
            "backend {describe} returned a non-finite cost for genome {bad}"
        ))),
        None => Ok(()),
    }
}

/// An evaluator whose candidates continue a snapshot of a run over a receding horizon
/// (docs/model.md §8), pointed at each re-tune's snapshot in turn. The re-tuning loop of the
/// experiment layer sees only this, so it runs unchanged on the CPU ([`HorizonEvaluator`]) or a
/// GPU (`gpu::GpuHorizonEvaluator`), and a backend keeps what is costly to set up (a thread
/// pool, a compiled kernel) across re-tunes.
pub trait Horizon: Evaluator {
    /// From now on every candidate continues `run` for `horizon_steps` steps under `model`
    /// (the optimiser's copy of ship and sea), its cost restarted at the snapshot
    /// ([`crate::sim::Run::horizon`]).
    fn retarget(
        &mut self,
        model: &crate::sim::SimParams<f64>,
        run: &crate::sim::Run<f64>,
        horizon_steps: usize,
    ) -> Result<()>;
}
