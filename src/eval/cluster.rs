//! The cluster backend (feature `mpi`): one batch evaluator over the ranks of an MPI job
//! (docs/cluster.md).
//!
//! Rank 0 runs the optimiser and sees, through [`lead`], an evaluator like any other. Every
//! other rank runs [`serve`]: it receives each job (the validated scenario, ship, ensemble,
//! backend and threads, as text), builds the same local evaluator rank 0 has, and then scores
//! its contiguous block of every batch rank 0 broadcasts: a block of rows for a plain tune, a
//! block of the member-major (member, row) runs for a robust one, so NP 64 over 1 024 seas
//! spreads over more ranks than NP. The blocks are equal, or follow each rank's measured speed
//! ([`Weights`]); the leader sends them with each batch. The results come back to rank 0 in run
//! order, bit for bit what the local evaluator returns, and rank 0 combines an ensemble's
//! members as one process does, so a tune over K ranks equals the same tune in one process: a
//! run's result depends on its own genes and sea alone.
//!
//! Every exchange is a collective that every rank enters whatever happened to it: a rank whose
//! evaluator failed still answers, with its error in place of results, so an error on any rank
//! ends the job cleanly with that rank's message instead of leaving the others waiting. Only
//! the thread that started MPI calls it (thread level Funneled); this module holds no
//! communicator, it asks for the world communicator at each exchange.

use std::ops::Range;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mpi::datatype::PartitionMut;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives, Root};
use mpi::{Count, Threading};
use serde::{Deserialize, Serialize};

use super::shares::{Speeds, Weights};
use super::{Backend, Evaluator, MemberEvaluator, TuneEvaluator, GENES};
use crate::model::cost::{CostSummary, CostTerms};
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::{Scenario, ScenarioText};

/// The rank that runs the optimiser, does every input check and writes the run folder.
pub const LEADER: usize = 0;

/// The leader as MPI names it.
fn leader_of(world: &SimpleCommunicator) -> mpi::topology::Process<'_> {
    world.process_at_rank(0)
}

/// Bytes of a rank's report to the leader (its status, then a message): enough for a
/// backend's name or an error message, which are cut at this length.
const REPORT_BYTES: usize = 1024;

/// f64 values that carry one [`CostSummary`] (see [`encode`]).
const RECORD: usize = 25;

/// What the leader broadcasts before each batch: stop, or score this many rows.
const STOP: u64 = 0;
const EVALUATE: u64 = 1;

/// Where the leader stands with the workers; they wait on its next broadcast until it says
/// there is no job or the job is over.
const IDLE: u8 = 0;
const LED: u8 = 1;
const RELEASED: u8 = 2;
static LEADER_STATE: AtomicU8 = AtomicU8::new(IDLE);

/// An MPI job in progress: MPI stays initialised while this lives.
pub struct Mpi {
    _universe: mpi::environment::Universe,
    rank: usize,
    size: usize,
    local_rank: usize,
    local_size: usize,
}

impl Mpi {
    /// Initialises MPI with thread level Funneled (only this thread calls MPI; the local
    /// evaluators' own threads never do).
    pub fn init() -> Result<Mpi> {
        let (universe, level) = mpi::initialize_with_threading(Threading::Funneled)
            .ok_or_else(|| Error::Runtime("MPI was initialised already".into()))?;
        if level < Threading::Funneled {
            return Err(Error::Runtime(format!(
                "this MPI offers thread level {level:?}; detune --mpi needs Funneled"
            )));
        }
        let world = universe.world();
        let rank = usize::try_from(world.rank()).unwrap_or(0);
        let size = usize::try_from(world.size()).unwrap_or(1);
        // The ranks that share this node's memory, in world order: one GPU each.
        let node = world.split_shared(world.rank());
        let local_rank = usize::try_from(node.rank()).unwrap_or(0);
        let local_size = usize::try_from(node.size()).unwrap_or(1);
        // A panic on one rank would leave the others waiting in a collective for ever.
        let default_hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            default_hook(info);
            SimpleCommunicator::world().abort(101);
        }));
        Ok(Mpi {
            _universe: universe,
            rank,
            size,
            local_rank,
            local_size,
        })
    }

    /// This process's rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Ranks in the job.
    pub fn size(&self) -> usize {
        self.size
    }

    /// This process's rank among those on its node.
    pub fn local_rank(&self) -> usize {
        self.local_rank
    }

    /// Ranks on this process's node.
    pub fn local_size(&self) -> usize {
        self.local_size
    }

    /// Ends the leader's part: tells the workers that the job in progress is over, if any,
    /// and that no other job follows (also when the leader failed before it could lead).
    /// Called once on the leader whatever the command returned.
    pub fn release_workers(&self) {
        if self.rank != LEADER {
            return;
        }
        match LEADER_STATE.swap(RELEASED, Ordering::SeqCst) {
            IDLE => broadcast_job(None),
            LED => {
                broadcast_header(&stop_header());
                broadcast_job(None);
            }
            _ => {}
        }
    }
}

/// What a worker needs to build the leader's evaluator: the validated inputs as text, so
/// workers read no file and repeat no check.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Job {
    /// The scenario and its resolved ship.
    pub scenario: ScenarioText,
    /// The ensemble of a robust tune.
    pub ensemble: Option<EnsembleSpec>,
    /// The backend each rank runs.
    pub backend: Backend,
    /// CPU threads per rank (0: all cores).
    pub threads: usize,
}

impl Job {
    /// The job of a tune of `sc` (over `ensemble`, when given) on `backend`.
    pub fn new(
        sc: &Scenario,
        ensemble: Option<&EnsembleSpec>,
        backend: Backend,
        threads: usize,
    ) -> Result<Job> {
        Ok(Job {
            scenario: ScenarioText::of(sc)?,
            ensemble: ensemble.cloned(),
            backend,
            threads,
        })
    }

    /// The local evaluator this job calls for, before its members are combined.
    pub fn evaluator(&self) -> Result<TuneEvaluator> {
        let sc = self.scenario.resolve()?;
        self.backend.tune(&sc, self.ensemble.as_ref(), self.threads)
    }
}

/// A rank's own evaluator of a job: a plain tune's batch evaluator, scoring rows, or a robust
/// tune's members, scoring (member, row) runs.
enum Share {
    Rows(Box<dyn Evaluator>),
    Runs(Box<dyn MemberEvaluator>),
}

impl Share {
    fn describe(&self) -> String {
        match self {
            Share::Rows(e) => e.describe(),
            Share::Runs(m) => m.describe(),
        }
    }

    fn device_counters(&self) -> Option<super::DeviceCounters> {
        match self {
            Share::Rows(e) => e.device_counters(),
            Share::Runs(m) => m.device_counters(),
        }
    }

    /// Runs of one row of the batch: 1, or the ensemble's members.
    fn runs_per_row(&self) -> usize {
        match self {
            Share::Rows(_) => 1,
            Share::Runs(m) => m.members(),
        }
    }

    /// Scores the runs `span` of `genomes` (member-major for an ensemble).
    fn score(&mut self, genomes: &[f64], span: Range<usize>) -> Result<Vec<CostSummary>> {
        match self {
            Share::Rows(e) => {
                let mut counted = super::Counted::new(e.as_mut());
                counted.evaluate(&genomes[span.start * GENES..span.end * GENES])
            }
            Share::Runs(m) => {
                let results = m.evaluate_span(genomes, span)?;
                super::check_results(&m.describe(), &results)?;
                Ok(results)
            }
        }
    }
}

impl From<TuneEvaluator> for Share {
    fn from(parts: TuneEvaluator) -> Share {
        match parts {
            TuneEvaluator::Scenario(e) => Share::Rows(e),
            TuneEvaluator::Ensemble(m, _) => Share::Runs(m),
        }
    }
}

/// What each rank did in one job, in rank order, as the leader keeps count.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RankStats {
    /// The step of the command this job scored (`tune`, `single-scenario tune`, ...).
    pub job: String,
    /// How the blocks were sized (`--mpi-weights`).
    pub weights: Weights,
    /// Each rank's backend as it describes itself.
    pub backends: Vec<String>,
    /// Runs each rank scored: candidates, or (member, candidate) pairs of an ensemble.
    pub evaluations: Vec<u64>,
    /// Runs of one candidate (the ensemble's members, or 1).
    pub runs_per_candidate: usize,
    /// Batches scored (one per generation of a tune).
    pub batches: u64,
    /// Wall time of the batches on the leader, exchanges included [s].
    pub batch_s: f64,
    /// Of that, the leader's own block [s].
    pub leader_block_s: f64,
    /// Of that, the slowest rank's block, batch by batch [s]: the rest of `batch_s` is the
    /// broadcast, the gather and the leader's bookkeeping.
    pub slowest_block_s: f64,
    /// Each rank's own block time summed over the batches [s] (rank order).
    pub rank_block_s: Vec<f64>,
}

impl RankStats {
    /// Bytes one batch of `rows` candidates of `runs_per_candidate` runs each moves: the
    /// header and the genomes to every other rank, the results and the reports back.
    pub fn bytes_per_batch(rows: usize, runs_per_candidate: usize, ranks: usize) -> usize {
        let others = ranks.saturating_sub(1);
        others * (header_len(ranks) * 8 + rows * GENES * 8)
            + rows * runs_per_candidate * RECORD * 8
            + ranks * REPORT_BYTES
    }
}

/// The leader's side of one job: each batch's runs split into contiguous blocks, one per rank,
/// its own block scored by `local`.
struct Exchange {
    local: Share,
    ranks: usize,
    weights: Weights,
    speeds: Speeds,
    stats: Arc<Mutex<RankStats>>,
}

/// Sends `job` to the workers, waits until each has built its evaluator, and returns the
/// leader's `parts` spread over the ranks (split by rows, or by (member, row) runs for an
/// ensemble, combined here as in one process) with the job's counts, which go on updating
/// while it runs. Any rank's failure to build its evaluator ends the job with its message.
/// Call it after every input check and the run folder's lock, so workers never start on a job
/// the leader then refuses; the job ends when the returned evaluator is dropped.
pub fn lead(
    mpi: &Mpi,
    label: &str,
    job: &Job,
    parts: TuneEvaluator,
    weights: Weights,
) -> Result<(TuneEvaluator, Arc<Mutex<RankStats>>)> {
    if mpi.rank != LEADER {
        return Err(Error::Runtime(format!(
            "rank {} cannot lead: rank {LEADER} runs the optimiser",
            mpi.rank
        )));
    }
    if LEADER_STATE.load(Ordering::SeqCst) != IDLE {
        return Err(Error::Runtime(
            "this MPI job is in the middle of another".into(),
        ));
    }
    let aggregate = match &parts {
        TuneEvaluator::Ensemble(_, a) => Some(*a),
        TuneEvaluator::Scenario(_) => None,
    };
    let local = Share::from(parts);
    let text = serde_json::to_string(job)
        .map_err(|e| Error::Runtime(format!("cannot encode the job: {e}")))?;
    broadcast_job(Some(text.as_bytes()));
    LEADER_STATE.store(LED, Ordering::SeqCst);
    let reports = gather_reports(&Ok(local.describe()));
    let backends = match first_failure(reports) {
        Ok(b) => b,
        Err(e) => {
            end_job();
            return Err(e);
        }
    };
    let stats = Arc::new(Mutex::new(RankStats {
        job: label.to_string(),
        weights,
        backends,
        evaluations: vec![0; mpi.size],
        runs_per_candidate: local.runs_per_row(),
        rank_block_s: vec![0.0; mpi.size],
        ..RankStats::default()
    }));
    let exchange = Exchange {
        local,
        ranks: mpi.size,
        weights,
        speeds: Speeds::new(mpi.size),
        stats: Arc::clone(&stats),
    };
    let spread = match aggregate {
        None => TuneEvaluator::Scenario(Box::new(ClusterEvaluator { exchange })),
        Some(a) => TuneEvaluator::Ensemble(Box::new(ClusterMembers { exchange }), a),
    };
    Ok((spread, stats))
}

impl Exchange {
    fn describe(&self) -> String {
        format!("{} on {} MPI ranks", self.local.describe(), self.ranks)
    }

    /// Every run of `genomes`, scored over the ranks, in run order.
    fn run(&mut self, genomes: &[f64]) -> Result<Vec<CostSummary>> {
        let started = Instant::now();
        let rows = genomes.len() / GENES;
        let runs = rows.saturating_mul(self.local.runs_per_row());
        if runs.saturating_mul(RECORD) > Count::MAX as usize {
            return Err(Error::Invalid(format!(
                "a batch of {runs} runs is more than one MPI gather holds ({} runs)",
                Count::MAX as usize / RECORD
            )));
        }
        let blocks = self.speeds.blocks(self.weights, runs);
        broadcast_header(&header(EVALUATE, rows, &blocks));
        let mut batch = genomes.to_vec();
        if rows > 0 {
            leader_of(&SimpleCommunicator::world()).broadcast_into(&mut batch[..]);
        }
        let (start, end) = blocks[LEADER];
        let block_started = Instant::now();
        let mine = self.local.score(&batch, start..end);
        let block_s = block_started.elapsed().as_secs_f64();
        let records = gather_records(&mine, &blocks);
        let reports = gather_reports(&status(&mine));
        // The leader's own error first, as it is (an interrupt stays `Cancelled`).
        mine?;
        let cancelled = Error::Cancelled.to_string();
        if reports.iter().any(|r| r.as_ref().err() == Some(&cancelled)) {
            return Err(Error::Cancelled);
        }
        let reported = first_failure(reports)?;
        let block_times: Vec<f64> = std::iter::once(block_s)
            .chain(
                reported
                    .iter()
                    .skip(1)
                    .map(|t| t.parse::<f64>().unwrap_or(0.0)),
            )
            .collect();
        self.speeds.record(&blocks, &block_times);
        let results: Vec<CostSummary> = records.chunks_exact(RECORD).map(decode).collect();
        let mut stats = self.stats.lock().unwrap_or_else(|p| p.into_inner());
        for (count, (start, end)) in stats.evaluations.iter_mut().zip(&blocks) {
            *count += (end - start) as u64;
        }
        stats.batches += 1;
        stats.batch_s += started.elapsed().as_secs_f64();
        stats.leader_block_s += block_s;
        stats.slowest_block_s += block_times.iter().copied().fold(0.0, f64::max);
        for (total, t) in stats.rank_block_s.iter_mut().zip(&block_times) {
            *total += t;
        }
        Ok(results)
    }
}

impl Drop for Exchange {
    /// Ends this job; the workers then wait for the next one (or for
    /// [`Mpi::release_workers`]).
    fn drop(&mut self) {
        end_job();
    }
}

/// Tells the workers the job in progress is over, if one is.
fn end_job() {
    if LEADER_STATE
        .compare_exchange(LED, IDLE, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok()
    {
        broadcast_header(&stop_header());
    }
}

/// A plain tune's evaluator on the leader: rows split over the ranks.
struct ClusterEvaluator {
    exchange: Exchange,
}

impl Evaluator for ClusterEvaluator {
    fn describe(&self) -> String {
        self.exchange.describe()
    }

    fn evaluate(&mut self, genomes: &[f64], out: &mut [CostSummary]) -> Result<()> {
        out.copy_from_slice(&self.exchange.run(genomes)?);
        Ok(())
    }

    fn device_counters(&self) -> Option<super::DeviceCounters> {
        self.exchange.local.device_counters()
    }
}

/// A robust tune's members on the leader: (member, row) runs split over the ranks, returned
/// per member for the leader's [`super::EnsembleEvaluator`] to combine.
struct ClusterMembers {
    exchange: Exchange,
}

impl MemberEvaluator for ClusterMembers {
    fn describe(&self) -> String {
        self.exchange.describe()
    }

    fn members(&self) -> usize {
        self.exchange.local.runs_per_row()
    }

    fn evaluate_members(&mut self, genomes: &[f64]) -> Result<Vec<Vec<CostSummary>>> {
        let rows = genomes.len() / GENES;
        let runs = self.exchange.run(genomes)?;
        if rows == 0 {
            return Ok(vec![Vec::new(); self.members()]);
        }
        Ok(runs.chunks(rows).map(<[CostSummary]>::to_vec).collect())
    }

    fn device_counters(&self) -> Option<super::DeviceCounters> {
        self.exchange.local.device_counters()
    }
}

/// A worker's life: for each job the leader sends, build its evaluator and score this rank's
/// block of every batch until the leader stops it; end when the leader says no job follows.
/// Returns the runs it scored, or `None` when the leader had no job for it (it failed its own
/// checks and says why). A failure here has been reported to the leader already, which ends
/// the job; the worker returns it to print it under its rank.
pub fn serve(mpi: &Mpi) -> Result<Option<u64>> {
    let mut scored: Option<u64> = None;
    let mut failure = None;
    // After a failed job it still waits for the leader's last word, so no broadcast is left
    // without a receiver.
    while let Some(text) = receive_job() {
        match serve_job(mpi, &text) {
            Ok(n) => scored = Some(scored.unwrap_or(0) + n),
            Err(e) => {
                failure.get_or_insert(e);
            }
        }
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(scored),
    }
}

/// One job: build its evaluator, report, score blocks until the leader's stop.
fn serve_job(mpi: &Mpi, text: &[u8]) -> Result<u64> {
    let built = serde_json::from_slice::<Job>(text)
        .map_err(|e| Error::Runtime(format!("cannot read the leader's job: {e}")))
        .and_then(|job| job.evaluator())
        .map(Share::from);
    gather_reports(&match &built {
        Ok(e) => Ok(e.describe()),
        Err(e) => Err(e.to_string()),
    });
    // A rank that failed stays in the exchanges until the leader ends the job, answering
    // with its error, so that no collective waits for it.
    let (mut evaluator, mut failure) = match built {
        Ok(e) => (Some(e), None),
        Err(e) => (None, Some(e)),
    };
    let mut scored = 0u64;
    loop {
        let header = receive_header(mpi.size);
        let Some((rows, blocks)) = read_header(&header) else {
            break;
        };
        let mut batch = vec![0.0; rows * GENES];
        if rows > 0 {
            leader_of(&SimpleCommunicator::world()).broadcast_into(&mut batch[..]);
        }
        let (start, end) = blocks[mpi.rank];
        let block_started = Instant::now();
        let mine = match (&mut evaluator, &failure) {
            (Some(e), None) => e.score(&batch, start..end),
            (_, failed) => Err(Error::Runtime(
                failed
                    .as_ref()
                    .map_or("no evaluator".into(), |e| e.to_string()),
            )),
        };
        let block_s = block_started.elapsed().as_secs_f64();
        gather_records(&mine, &blocks);
        gather_reports(&status(&mine).map(|_| block_s.to_string()));
        match mine {
            Ok(_) => scored += (end - start) as u64,
            Err(e) => {
                failure.get_or_insert(e);
                evaluator = None;
            }
        }
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(scored),
    }
}

/// Hands every worker the text of a job of independent shares (`None`: there is none, the
/// leader refused its inputs), which they take with [`receive_shares`]. Each rank then does its
/// own share, the ranks agree they are ready with [`all_ready`] and the leader collects the
/// shares' results with [`gather_texts`]. No job of [`lead`] follows in this MPI job.
pub fn hand_out(mpi: &Mpi, text: Option<&str>) -> Result<()> {
    if mpi.rank != LEADER {
        return Err(Error::Runtime(format!(
            "rank {} cannot hand out a job: rank {LEADER} does",
            mpi.rank
        )));
    }
    if LEADER_STATE.swap(RELEASED, Ordering::SeqCst) != IDLE {
        return Err(Error::Runtime(
            "this MPI job is in the middle of another".into(),
        ));
    }
    broadcast_job(text.map(str::as_bytes));
    Ok(())
}

/// On a worker: the text the leader handed out, or `None` when it had no job.
pub fn receive_shares(mpi: &Mpi) -> Result<Option<String>> {
    if mpi.rank == LEADER {
        return Err(Error::Runtime(format!(
            "rank {LEADER} hands out the job; it does not receive one"
        )));
    }
    receive_job()
        .map(|bytes| {
            String::from_utf8(bytes)
                .map_err(|e| Error::Runtime(format!("cannot read the leader's job: {e}")))
        })
        .transpose()
}

/// Every rank's word that it is ready (`Ok` with how it describes itself) or why not, on every
/// rank, so that all ranks go on or none does: the descriptions in rank order, or the first
/// failure as the error, naming its rank. A rank ready first waits for the others (one may be
/// compiling its GPU kernel) in a napping barrier.
pub fn all_ready(mine: &std::result::Result<String, String>) -> Result<Vec<String>> {
    let world = SimpleCommunicator::world();
    wait_napping(world.immediate_barrier());
    let size = usize::try_from(world.size()).unwrap_or(1);
    let mut all = vec![0u8; REPORT_BYTES * size];
    world.all_gather_into(&encode_report(mine)[..], &mut all[..]);
    first_failure(decode_reports(&all))
}

/// Gathers each rank's text of any length (its share's result, or its error) to the leader, in
/// rank order; empty elsewhere. A rank that finished its share first waits for the others in a
/// napping barrier.
pub fn gather_texts(
    mine: &std::result::Result<String, String>,
) -> Result<Vec<std::result::Result<String, String>>> {
    let world = SimpleCommunicator::world();
    wait_napping(world.immediate_barrier());
    let root = leader_of(&world);
    let (status, text) = match mine {
        Ok(t) => (0u64, t.as_bytes()),
        Err(e) => (1u64, e.as_bytes()),
    };
    // A text too long for one gather is sent as an error saying so.
    let too_long;
    let (status, text) = if Count::try_from(text.len()).is_ok() {
        (status, text)
    } else {
        too_long = format!(
            "a result of {} bytes is more than one MPI gather holds",
            text.len()
        );
        (1, too_long.as_bytes())
    };
    let head = [status, text.len() as u64];
    if usize::try_from(world.rank()) != Ok(LEADER) {
        root.gather_into(&head[..]);
        root.gather_varcount_into(text);
        return Ok(Vec::new());
    }
    let size = usize::try_from(world.size()).unwrap_or(1);
    let mut heads = vec![0u64; 2 * size];
    root.gather_into_root(&head[..], &mut heads[..]);
    let counts: Vec<Count> = heads
        .chunks_exact(2)
        .map(|h| Count::try_from(h[1]).unwrap_or(Count::MAX))
        .collect();
    let mut displs = Vec::with_capacity(size);
    let mut total: Count = 0;
    for &c in &counts {
        displs.push(total);
        total = total.checked_add(c).ok_or_else(|| {
            Error::Runtime("the ranks' results are more than one MPI gather holds".into())
        })?;
    }
    let mut all = vec![0u8; usize::try_from(total).unwrap_or(0)];
    {
        let mut partition = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
        root.gather_varcount_into_root(text, &mut partition);
    }
    Ok(heads
        .chunks_exact(2)
        .zip(displs.iter().zip(&counts))
        .map(|(h, (&at, &len))| {
            let (at, len) = (at as usize, len as usize);
            let text = String::from_utf8_lossy(&all[at..at + len]).into_owned();
            if h[0] == 0 {
                Ok(text)
            } else {
                Err(text)
            }
        })
        .collect())
}

/// Points this rank's GPU backend at the adapter of its node-local rank (modulo the node's
/// adapters) unless `DETUNE_GPU_ADAPTER` names one; returns the index chosen.
#[cfg(feature = "gpu")]
pub fn assign_local_adapter(mpi: &Mpi) -> Option<usize> {
    use super::gpu::{adapter_list, choose_adapter, ADAPTER_ENV};
    if std::env::var_os(ADAPTER_ENV).is_some() {
        return None;
    }
    let adapters = adapter_list().len();
    if adapters == 0 {
        return None;
    }
    let index = mpi.local_rank % adapters;
    choose_adapter(Some(index));
    Some(index)
}

fn broadcast_job(job: Option<&[u8]>) {
    let world = SimpleCommunicator::world();
    let root = leader_of(&world);
    let mut len = [job.map_or(0u64, |j| j.len() as u64)];
    broadcast_idle(&mut len[..]);
    if let Some(j) = job {
        let mut bytes = j.to_vec();
        root.broadcast_into(&mut bytes[..]);
    }
}

fn receive_job() -> Option<Vec<u8>> {
    let world = SimpleCommunicator::world();
    let root = leader_of(&world);
    let mut len = [0u64];
    broadcast_idle(&mut len[..]);
    let [len] = len;
    if len == 0 {
        return None;
    }
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the leader sent the length of a buffer it holds"
    )]
    let mut bytes = vec![0u8; len as usize];
    root.broadcast_into(&mut bytes[..]);
    Some(bytes)
}

/// Header words before a batch: the command, the rows, and each rank's block of runs as
/// `ranks + 1` boundaries.
fn header_len(ranks: usize) -> usize {
    ranks + 3
}

fn header(command: u64, rows: usize, blocks: &[(usize, usize)]) -> Vec<u64> {
    let mut h = vec![command, rows as u64, 0];
    h.extend(blocks.iter().map(|&(_, end)| end as u64));
    h
}

fn stop_header() -> Vec<u64> {
    let ranks = usize::try_from(SimpleCommunicator::world().size()).unwrap_or(1);
    let mut h = vec![0; header_len(ranks)];
    h[0] = STOP;
    h
}

/// The rows and blocks of a header, or `None` for the job's stop.
fn read_header(h: &[u64]) -> Option<(usize, Vec<(usize, usize)>)> {
    if h[0] == STOP {
        return None;
    }
    #[allow(
        clippy::cast_possible_truncation,
        reason = "the leader sent usizes of the same width"
    )]
    let words: Vec<usize> = h[1..].iter().map(|&w| w as usize).collect();
    let blocks = words[1..].windows(2).map(|w| (w[0], w[1])).collect();
    Some((words[0], blocks))
}

fn broadcast_header(header: &[u64]) {
    let mut h = header.to_vec();
    broadcast_idle(&mut h[..]);
}

fn receive_header(ranks: usize) -> Vec<u64> {
    let mut h = vec![0u64; header_len(ranks)];
    broadcast_idle(&mut h[..]);
    h
}

/// A broadcast from the leader that workers may wait in for long (between batches, while the
/// leader runs the optimiser, writes figures or prepares the next job): non-blocking on every
/// rank, and a worker naps between tests instead of spinning, so the cores it shares with the
/// leader's threads stay theirs. Every rank calls it for the same broadcasts (a non-blocking
/// collective matches only non-blocking calls).
fn broadcast_idle<T: mpi::datatype::Equivalence>(buffer: &mut [T]) {
    let world = SimpleCommunicator::world();
    let root = leader_of(&world);
    let leads = usize::try_from(world.rank()) == Ok(LEADER);
    mpi::request::scope(|scope| {
        let request = root.immediate_broadcast_into(scope, buffer);
        if leads {
            request.wait();
        } else {
            wait_napping(request);
        }
    });
}

/// Waits for `request` testing it between naps, so a rank that waits long leaves the cores it
/// shares with other ranks' threads to them.
fn wait_napping<'a, D: ?Sized, S: mpi::request::Scope<'a>>(
    mut request: mpi::request::Request<'a, D, S>,
) {
    let mut nap = Duration::from_micros(20);
    loop {
        match request.test() {
            Ok(_) => return,
            Err(pending) => {
                request = pending;
                std::thread::sleep(nap);
                nap = (nap * 2).min(Duration::from_millis(1));
            }
        }
    }
}

/// Gathers every rank's block of results to the leader in row order (a failed rank sends
/// zeros, which its report then voids). Returns the whole batch on the leader, nothing
/// elsewhere.
fn gather_records(mine: &Result<Vec<CostSummary>>, blocks: &[(usize, usize)]) -> Vec<f64> {
    let world = SimpleCommunicator::world();
    let root = leader_of(&world);
    let rank = usize::try_from(world.rank()).unwrap_or(0);
    let (start, end) = blocks[rank];
    let send: Vec<f64> = match mine {
        Ok(results) => results.iter().flat_map(encode).collect(),
        Err(_) => vec![0.0; (end - start) * RECORD],
    };
    if rank != LEADER {
        root.gather_varcount_into(&send[..]);
        return Vec::new();
    }
    // The leader refused batches whose counts MPI cannot hold (`ClusterEvaluator::evaluate`).
    let count = |n: usize| Count::try_from(n * RECORD).unwrap_or(Count::MAX);
    let counts: Vec<Count> = blocks.iter().map(|(s, e)| count(e - s)).collect();
    let displs: Vec<Count> = blocks.iter().map(|(s, _)| count(*s)).collect();
    let total = blocks.last().map_or(0, |(_, e)| *e) * RECORD;
    let mut all = vec![0.0; total];
    {
        let mut partition = PartitionMut::new(&mut all[..], counts, &displs[..]);
        root.gather_varcount_into_root(&send[..], &mut partition);
    }
    all
}

/// Gathers each rank's status and message (`Ok(text)` or its error) to the leader, in rank
/// order; empty elsewhere.
fn gather_reports(
    mine: &std::result::Result<String, String>,
) -> Vec<std::result::Result<String, String>> {
    let world = SimpleCommunicator::world();
    let root = leader_of(&world);
    let report = encode_report(mine);
    if usize::try_from(world.rank()) != Ok(LEADER) {
        root.gather_into(&report[..]);
        return Vec::new();
    }
    let size = usize::try_from(world.size()).unwrap_or(1);
    let mut all = vec![0u8; REPORT_BYTES * size];
    root.gather_into_root(&report[..], &mut all[..]);
    decode_reports(&all)
}

/// A report as [`REPORT_BYTES`] bytes: its status, then its text cut to fit.
fn encode_report(mine: &std::result::Result<String, String>) -> [u8; REPORT_BYTES] {
    let mut report = [0u8; REPORT_BYTES];
    let (status, text) = match mine {
        Ok(t) => (0u8, t),
        Err(e) => (1u8, e),
    };
    report[0] = status;
    let mut cut = text.len().min(REPORT_BYTES - 1);
    while !text.is_char_boundary(cut) {
        cut -= 1;
    }
    report[1..=cut].copy_from_slice(&text.as_bytes()[..cut]);
    report
}

/// The reports of every rank, in rank order, from their bytes.
fn decode_reports(all: &[u8]) -> Vec<std::result::Result<String, String>> {
    all.chunks_exact(REPORT_BYTES)
        .map(|r| {
            let end = r[1..]
                .iter()
                .position(|&b| b == 0)
                .map_or(r.len(), |i| i + 1);
            let text = String::from_utf8_lossy(&r[1..end]).into_owned();
            if r[0] == 0 {
                Ok(text)
            } else {
                Err(text)
            }
        })
        .collect()
}

/// A block's outcome as a report: nothing to say, or its error.
fn status<T>(r: &Result<T>) -> std::result::Result<String, String> {
    match r {
        Ok(_) => Ok(String::new()),
        Err(e) => Err(e.to_string()),
    }
}

/// The reports' texts, or the first failure as the error, naming its rank.
fn first_failure(reports: Vec<std::result::Result<String, String>>) -> Result<Vec<String>> {
    reports
        .into_iter()
        .enumerate()
        .map(|(rank, r)| r.map_err(|message| Error::Runtime(format!("rank {rank}: {message}"))))
        .collect()
}

/// A cost summary as [`RECORD`] f64 values, exactly (an absent metric as a 0 flag and 0).
fn encode(c: &CostSummary) -> [f64; RECORD] {
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    let opt = |v: Option<f64>| (flag(v.is_some()), v.unwrap_or(0.0));
    let t = &c.terms;
    let o = [
        opt(c.settling_time_s),
        opt(c.rms_ye_after_settling_m),
        opt(c.max_ye_after_settling_m),
        opt(c.rms_ye_last_third_m),
        opt(c.max_ye_last_third_m),
        opt(c.mean_abs_phie_after_settling_deg),
    ];
    [
        c.j,
        t.track,
        t.heading,
        t.chatter,
        t.yaw_rate,
        t.rudder,
        flag(c.feasible),
        flag(c.runaway),
        c.violation,
        c.steps_run as f64,
        c.max_rudder_deg,
        c.reversals_per_min,
        c.chatter_total_deg,
        o[0].0,
        o[0].1,
        o[1].0,
        o[1].1,
        o[2].0,
        o[2].1,
        o[3].0,
        o[3].1,
        o[4].0,
        o[4].1,
        o[5].0,
        o[5].1,
    ]
}

/// The inverse of [`encode`].
fn decode(r: &[f64]) -> CostSummary {
    let opt = |flag: f64, v: f64| (flag == 1.0).then_some(v);
    CostSummary {
        j: r[0],
        terms: CostTerms {
            track: r[1],
            heading: r[2],
            chatter: r[3],
            yaw_rate: r[4],
            rudder: r[5],
        },
        feasible: r[6] == 1.0,
        runaway: r[7] == 1.0,
        violation: r[8],
        #[allow(
            clippy::cast_possible_truncation,
            reason = "a step count, encoded exactly as an f64"
        )]
        steps_run: r[9] as usize,
        max_rudder_deg: r[10],
        reversals_per_min: r[11],
        chatter_total_deg: r[12],
        settling_time_s: opt(r[13], r[14]),
        rms_ye_after_settling_m: opt(r[15], r[16]),
        max_ye_after_settling_m: opt(r[17], r[18]),
        rms_ye_last_third_m: opt(r[19], r[20]),
        max_ye_last_third_m: opt(r[21], r[22]),
        mean_abs_phie_after_settling_deg: opt(r[23], r[24]),
    }
}
