//! `adapt --voyages N --mpi` (feature `mpi`): the voyages of one run shared over the ranks of
//! an MPI job (docs/cluster.md). Voyage i sails on rank i mod K (a resumed run deals out the
//! voyages left to sail the same way). Its draws and seeds depend on
//! i alone and it re-tunes on its own horizons, so its outcome is the one it gets in one
//! process; rank 0 gathers every rank's outcomes and summarises them as one process does.
//!
//! The exchanges are three collectives that every rank enters whatever happened to it: the job
//! handed out, every rank's word that its backend opened (so all sail or none does), and the
//! outcomes gathered, a rank's error in place of its outcomes.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{summarise, Sailed, VoyagesInputs, VoyagesReport};
use crate::eval::cluster::{all_ready, gather_texts, hand_out, receive_shares, Mpi, LEADER};
use crate::numerics::error::{Error, Result};
use crate::scenario::{Scenario, ScenarioText};

/// What a rank needs to sail its share: the validated inputs, so workers read no file.
#[derive(Serialize, Deserialize)]
struct Handed {
    scenario: ScenarioText,
    inputs: VoyagesInputs,
}

/// What each rank of the job did, in rank order.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RankVoyages {
    /// Each rank's re-tuning backend as it describes itself.
    pub backends: Vec<String>,
    /// The voyages each rank finished.
    pub voyages: Vec<Vec<usize>>,
    /// Each rank's wall time sailing its share [s].
    pub sail_s: Vec<f64>,
}

impl RankVoyages {
    /// What `rank` did, in words.
    pub fn summary(&self, rank: usize) -> String {
        sailed(
            self.voyages.get(rank).map_or(0, Vec::len),
            self.sail_s.get(rank).copied().unwrap_or(0.0),
        )
    }
}

/// One rank's share as the leader reads it.
#[derive(Deserialize)]
struct Share {
    sailed: Sailed,
    sail_s: f64,
}

/// [`Share`] as a rank sends it.
#[derive(Serialize)]
struct ShareOut<'a> {
    sailed: &'a Sailed,
    sail_s: f64,
}

/// The refusal of a job of `count` voyages over more ranks.
pub fn too_few_voyages(count: usize, ranks: usize) -> Error {
    Error::field(
        "--voyages",
        count,
        format!("at least the job's {ranks} ranks (voyage i sails on rank i mod {ranks})"),
    )
}

/// The voyages of `to_sail` (a run's voyages still to sail, in index order) that `rank` of
/// `ranks` sails: every `ranks`-th from its `rank`-th, so a whole run's voyage i sails on rank
/// i mod `ranks`.
pub fn share_of(rank: usize, ranks: usize, to_sail: &[usize]) -> Vec<usize> {
    to_sail
        .iter()
        .skip(rank)
        .step_by(ranks.max(1))
        .copied()
        .collect()
}

/// On the leader: hands out the voyages of `job` drawn around `sc`, sails the leader's share and
/// returns the run's report with what each rank did. Call it after every input check and the
/// run folder's lock; the job needs at least as many voyages as ranks. `log` hears of the
/// leader's voyages as they end.
pub fn lead_voyages(
    mpi: &Mpi,
    sc: &Scenario,
    job: &VoyagesInputs,
    log: &(dyn Fn(&str) + Sync),
) -> Result<(VoyagesReport, RankVoyages)> {
    let left = job.to_sail().len();
    let handed = if left < mpi.size() && job.finished.is_empty() {
        Err(too_few_voyages(left, mpi.size()))
    } else if left < mpi.size() {
        Err(Error::Invalid(format!(
            "--resume: {left} voyages are left to sail, fewer than the job's {} ranks: resume \
             with `mpirun -n {left}` or fewer",
            mpi.size()
        )))
    } else {
        ScenarioText::of(sc).map(|scenario| Handed {
            scenario,
            inputs: job.clone(),
        })
    };
    let text = handed.and_then(|h| {
        let text = serde_json::to_string(&h)
            .map_err(|e| Error::Runtime(format!("cannot encode the job: {e}")))?;
        Ok((h, text))
    });
    // The workers hear of a refusal too: they end without a job.
    hand_out(mpi, text.as_ref().ok().map(|(_, t)| t.as_str()))?;
    let (handed, _) = text?;
    let (backends, mine, sail_s) = take_part(mpi, Ok(handed), log).map_err(Refusal::error)?;
    let texts = gather_texts(&encode(&mine, sail_s))?;
    // The leader's own error first, as it is.
    mine?;
    let plural = if mpi.size() == 1 { "" } else { "s" };
    let backend = format!(
        "{}; the voyages over {} MPI rank{plural}",
        backends[LEADER],
        mpi.size()
    );
    let mut ranks = RankVoyages {
        backends,
        ..RankVoyages::default()
    };
    let mut shares = vec![job.finished_share()];
    for (rank, text) in texts.into_iter().enumerate() {
        let share: Share = text
            .map_err(|message| Error::Runtime(format!("rank {rank}: {message}")))
            .and_then(|t| {
                serde_json::from_str(&t).map_err(|e| {
                    Error::Runtime(format!("rank {rank}: cannot read its outcomes: {e}"))
                })
            })?;
        ranks
            .voyages
            .push(share.sailed.outcomes.iter().map(|o| o.index).collect());
        ranks.sail_s.push(share.sail_s);
        shares.push(share.sailed);
    }
    let report = summarise(&job.voyages, &job.departure, &job.fleet(), backend, shares)?;
    Ok((report, ranks))
}

/// On a worker: sails this rank's share of the job the leader hands out. Returns how many
/// voyages it finished and in what time, or `None` when the leader had no job (it says why)
/// or another rank could not start (the leader names it). This rank's own failure has gone to
/// the leader already; it is returned to be printed under this rank too.
pub fn serve_voyages(mpi: &Mpi, log: &(dyn Fn(&str) + Sync)) -> Result<Option<String>> {
    let Some(text) = receive_shares(mpi)? else {
        return Ok(None);
    };
    let job = serde_json::from_str::<Handed>(&text)
        .map_err(|e| Error::Runtime(format!("cannot read the leader's job: {e}")));
    let (_, mine, sail_s) = match take_part(mpi, job, log) {
        Ok(part) => part,
        Err(Refusal::Own(e)) => return Err(e),
        // Another rank's failure is the leader's to report.
        Err(Refusal::Other(_)) => return Ok(None),
    };
    gather_texts(&encode(&mine, sail_s))?;
    mine.map(|s| Some(sailed(s.outcomes.len(), sail_s)))
}

/// A rank's share in words: every voyage of a short one, the first few of a long one.
fn listed(share: &[usize]) -> String {
    const SHOWN: usize = 4;
    let first: Vec<String> = share.iter().take(SHOWN).map(ToString::to_string).collect();
    let plural = if share.len() == 1 { "" } else { "s" };
    if share.len() <= SHOWN {
        format!("voyage{plural} {}", first.join(", "))
    } else {
        format!("{} voyages: {}, ...", share.len(), first.join(", "))
    }
}

/// How many voyages a rank finished and in what time.
fn sailed(voyages: usize, sail_s: f64) -> String {
    let plural = if voyages == 1 { "" } else { "s" };
    format!("sailed {voyages} voyage{plural} in {sail_s:.1} s")
}

/// Why the ranks did not sail: this rank could not start, or another could not.
enum Refusal {
    Own(Error),
    Other(Error),
}

impl Refusal {
    fn error(self) -> Error {
        match self {
            Refusal::Own(e) | Refusal::Other(e) => e,
        }
    }
}

/// This rank's part: open its horizons, agree with every rank that all did, sail its share.
/// Returns every rank's backend, this rank's share and its wall time, or why the ranks do not
/// sail (every rank learns of the first failure to open).
fn take_part(
    mpi: &Mpi,
    job: Result<Handed>,
    log: &(dyn Fn(&str) + Sync),
) -> std::result::Result<(Vec<String>, Result<Sailed>, f64), Refusal> {
    let opened = job.and_then(|handed| {
        let sc = handed.scenario.resolve()?;
        let job = handed.inputs;
        let drawn = job.voyages.draw(&sc, &job.departure)?;
        let chosen = share_of(mpi.rank(), mpi.size(), &job.to_sail());
        let ours: Vec<_> = chosen.iter().map(|&i| drawn[i].clone()).collect();
        let horizons = job.backend.voyages(&ours, job.settings.de.pop)?;
        Ok((job, drawn, chosen, horizons))
    });
    let ready = all_ready(&match &opened {
        Ok((.., horizons)) => Ok(horizons.describe()),
        Err(e) => Err(e.to_string()),
    });
    let (job, drawn, chosen, horizons) = opened.map_err(Refusal::Own)?;
    let backends = ready.map_err(Refusal::Other)?;
    if mpi.rank() == LEADER {
        for (rank, backend) in backends.iter().enumerate() {
            let share = share_of(rank, mpi.size(), &job.to_sail());
            log(&format!("rank {rank}: {backend}; {}", listed(&share)));
        }
    }
    let started = Instant::now();
    let sailed = job
        .fleet()
        .sail(&drawn, &chosen, &horizons, &super::logging(log));
    Ok((backends, sailed, started.elapsed().as_secs_f64()))
}

/// A share as the leader reads it, or its error.
fn encode(share: &Result<Sailed>, sail_s: f64) -> std::result::Result<String, String> {
    match share {
        Ok(sailed) => serde_json::to_string(&ShareOut { sailed, sail_s })
            .map_err(|e| format!("cannot encode the outcomes: {e}")),
        Err(e) => Err(e.to_string()),
    }
}
