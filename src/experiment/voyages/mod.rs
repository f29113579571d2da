//! `adapt --voyages N` (docs/model.md §8.8): the four controllers of [`compare_adaptive`] on N
//! voyages drawn from the `[ensemble]` and `[voyages]` tables, each voyage with its own DE seeds
//! and its own model error, and the paired differences between the controllers with bootstrap
//! confidence intervals. The voyages are independent: each re-tunes on its own thread, so a
//! voyage's results are those it gets alone. On the CPU they run side by side, a voyage to a
//! core, and a re-tune's wall time is one core's; on a GPU every voyage sails at once and a
//! generation of all of them is one dispatch ([`VoyageHorizons`]), so a re-tune's wall time is
//! that of the shared batch.

#[cfg(feature = "mpi")]
pub mod cluster;
pub mod finished;

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use super::adapt::{compare_adaptive, AdaptSettings, FixedGains, Showing, Watch, SHOWINGS};
pub use super::paired::{paired, Paired};
use crate::de::DeSettings;
use crate::eval::{Backend, Horizon, VoyageHorizons};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::{EnsembleSpec, Spread};
use crate::scenario::voyages::VoyagesSpec;
use crate::scenario::Scenario;

/// The controllers in the order every voyage reports them.
pub const CONTROLLERS: [&str; 4] = [SHOWINGS[0].0, SHOWINGS[1].0, SHOWINGS[2].0, SHOWINGS[3].0];

/// One voyage's outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VoyageOutcome {
    /// Its index (its draws depend on it and the seeds alone).
    pub index: usize,
    /// The DE seed of its re-tunes and fixed tunes (also the seed of its model error).
    pub de_seed: u64,
    /// Times of its sea changes [s].
    pub changes_at_s: Vec<f64>,
    /// The departure-tuned gains.
    pub departure_gains: Gains,
    /// The oracle's gains.
    pub oracle_gains: Gains,
    /// The four controllers, in [`CONTROLLERS`] order.
    pub runs: Vec<Showing>,
    /// Re-tunes after the first that changed the gains.
    pub gain_changes: usize,
    /// Mean wall time of a re-tune, on one thread [s].
    pub mean_retune_s: f64,
    /// Slowest re-tune, on one thread [s].
    pub max_retune_s: f64,
    /// Wall time of the whole voyage on its thread: fixed tunes (unless given), re-tunes and
    /// the four closed loops [s]; what sharing voyages over ranks balances. Absent (0) from
    /// reports written before it was recorded.
    #[serde(default)]
    pub sail_s: f64,
}

impl VoyageOutcome {
    /// The voyage's J of each controller, in [`CONTROLLERS`] order, on one line.
    pub fn line(&self) -> String {
        let j: Vec<String> = self
            .runs
            .iter()
            .map(|r| format!("{:.2}", r.cost.j))
            .collect();
        format!("voyage {}: J {}", self.index, j.join(" / "))
    }
}

/// What hears of each voyage as it finishes, on the thread that sailed it. Its `Break` stops
/// this run alone, as a stop request stops every run: no voyage starts after it, and those in
/// flight end at their next re-tune boundary and are left out (the report says `interrupted`).
pub type OutcomeHook<'a> = dyn Fn(&VoyageOutcome) -> ControlFlow<()> + Sync + 'a;

/// A hook that writes each voyage's [`VoyageOutcome::line`] to `log` and never stops the run.
pub fn logging<'a>(
    log: &'a (dyn Fn(&str) + Sync),
) -> impl Fn(&VoyageOutcome) -> ControlFlow<()> + Sync + 'a {
    move |outcome| {
        log(&outcome.line());
        ControlFlow::Continue(())
    }
}

/// One controller over every voyage.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerStats {
    /// The controller.
    pub label: &'static str,
    /// J over the voyages.
    #[serde(rename = "J")]
    pub j: Spread,
    /// Fraction of voyages where it is feasible.
    pub feasible_fraction: f64,
    /// Last-third RMS |y_e| over the voyages [m] (a voyage that never reaches its last third
    /// counts as infinite).
    pub rms_ye_last_third_m: Spread,
    /// Mean chattering sum M [deg]: how much the rudder works.
    pub mean_chatter_deg: f64,
    /// Mean rudder reversals [1/min].
    pub mean_reversals_per_min: f64,
}

/// What defines a run of voyages, and the voyages it finished: the head of its report, and all
/// that a continuation of the run reads back from it ([`finished`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VoyagesRecord {
    /// How the voyages were drawn.
    pub voyages: VoyagesSpec,
    /// The departure seas' distributions.
    pub departure: EnsembleSpec,
    /// The re-tuning settings (the DE seed is the first voyage's).
    pub settings: AdaptSettings,
    /// The fixed tunes' DE budget.
    pub offline_de: DeSettings,
    /// Where the re-tunes' horizons ran, as the backend described itself;
    /// [`UNRECORDED_BACKEND`] in a report written before it was recorded.
    #[serde(default = "unrecorded_backend")]
    pub backend: String,
    /// Every voyage that finished, in index order.
    pub outcomes: Vec<VoyageOutcome>,
}

/// The backend of a report written before reports recorded it (2026-12-21). Its voyages
/// re-tuned on the CPU in f64 or f32, which the report cannot tell apart, so a continuation
/// sails on the backend its caller names. No backend's name is in it, so that
/// [`crate::eval::backend::kind_of`] finds none.
pub const UNRECORDED_BACKEND: &str = "not recorded (a report from before 2026-12-21, when runs of \
                                      voyages re-tuned on the CPU in f64 or f32)";

fn unrecorded_backend() -> String {
    UNRECORDED_BACKEND.to_string()
}

/// What `adapt --voyages` reports: the run and its voyages, then the statistics over them.
#[derive(Debug, Clone, Serialize)]
pub struct VoyagesReport {
    /// The run and the voyages that finished (its fields are the report's first).
    #[serde(flatten)]
    pub record: VoyagesRecord,
    /// Each controller over the voyages, in [`CONTROLLERS`] order.
    pub controllers: Vec<ControllerStats>,
    /// The adaptive voyage against each fixed controller, and the departure-tuned gains
    /// against the oracle's.
    pub paired: Vec<Paired>,
    /// Set when a stop request ended the run: the voyages not finished are left out.
    pub interrupted: bool,
}

/// The inputs of one run of voyages, checked, beside the scenario they are drawn around.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VoyagesInputs {
    /// How the voyages are drawn.
    pub voyages: VoyagesSpec,
    /// The departure seas' distributions.
    pub departure: EnsembleSpec,
    /// The re-tuning settings.
    pub settings: AdaptSettings,
    /// The fixed tunes' DE budget.
    pub offline_de: DeSettings,
    /// The backend of the re-tunes.
    pub backend: Backend,
    /// Voyage i's departure and oracle gains from an earlier run, where given.
    pub fixed: Vec<FixedGains>,
    /// The voyages an interrupted run of these inputs finished (`adapt --resume`): reported
    /// as they are, not sailed again.
    #[serde(default)]
    pub finished: Vec<VoyageOutcome>,
}

impl VoyagesInputs {
    /// The voyages still to sail, in index order: every voyage `finished` does not hold.
    pub fn to_sail(&self) -> Vec<usize> {
        (0..self.voyages.count)
            .filter(|i| !self.finished.iter().any(|o| o.index == *i))
            .collect()
    }

    /// What the voyages share.
    pub fn fleet(&self) -> Fleet<'_> {
        Fleet {
            settings: &self.settings,
            offline_de: &self.offline_de,
            fixed: &self.fixed,
        }
    }

    /// The voyages already finished, as the share of an earlier part of the run.
    pub fn finished_share(&self) -> Sailed {
        Sailed {
            outcomes: self.finished.clone(),
            interrupted: false,
        }
    }
}

/// Sails the voyages of `inputs` still to sail ([`VoyagesInputs::to_sail`]) around `sc`, on
/// `horizons` made for those voyages in that order, and reports them together with the ones
/// `inputs.finished` holds: a run resumed ends with the report of a run never stopped (the
/// wall times aside), as every voyage's outcome depends on its index and the seeds alone.
pub fn sail_inputs(
    sc: &Scenario,
    inputs: &VoyagesInputs,
    horizons: &VoyageHorizons,
    on_outcome: &OutcomeHook<'_>,
) -> Result<VoyagesReport> {
    let drawn = inputs.voyages.draw(sc, &inputs.departure)?;
    let fleet = inputs.fleet();
    let sailed = fleet.sail(&drawn, &inputs.to_sail(), horizons, on_outcome)?;
    summarise(
        &inputs.voyages,
        &inputs.departure,
        &fleet,
        horizons.describe(),
        vec![inputs.finished_share(), sailed],
    )
}

/// Runs every voyage of `voyages` drawn around `sc` (departure seas from `departure`) with
/// the horizons from `horizons` (made by [`crate::eval::Backend::voyages`] for these voyages):
/// on the CPU `settings.threads` voyages at a time (0: one per core), batched on a GPU all at
/// once; voyage i uses the DE seed `settings.de.seed + i` for its re-tunes, its fixed tunes
/// (`offline_de`'s budget) and its model error. `fixed[i]`, where given, holds voyage i's
/// departure and oracle gains from an earlier run of the same voyages, so a sweep of the
/// re-tuning settings tunes them once. `on_outcome` hears of each voyage as it ends and may
/// stop the run.
#[allow(clippy::too_many_arguments, reason = "the voyages' inputs, spelt out")]
pub fn run_voyages(
    sc: &Scenario,
    voyages: &VoyagesSpec,
    departure: &EnsembleSpec,
    settings: &AdaptSettings,
    offline_de: &DeSettings,
    horizons: &VoyageHorizons,
    fixed: &[FixedGains],
    on_outcome: &OutcomeHook<'_>,
) -> Result<VoyagesReport> {
    let drawn = voyages.draw(sc, departure)?;
    let all: Vec<usize> = (0..drawn.len()).collect();
    let fleet = Fleet {
        settings,
        offline_de,
        fixed,
    };
    let sailed = fleet.sail(&drawn, &all, horizons, on_outcome)?;
    summarise(
        voyages,
        departure,
        &fleet,
        horizons.describe(),
        vec![sailed],
    )
}

/// What the voyages of one run share: the re-tuning settings, the fixed tunes' budget and any
/// fixed gains given.
pub struct Fleet<'a> {
    /// The re-tuning settings (the DE seed is the first voyage's).
    pub settings: &'a AdaptSettings,
    /// The fixed tunes' DE budget.
    pub offline_de: &'a DeSettings,
    /// Voyage i's departure and oracle gains, where given.
    pub fixed: &'a [FixedGains],
}

/// The voyages one share of a run sailed (all of them in one process, a rank's share over
/// MPI).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Sailed {
    /// The voyages that finished, in the order sailed.
    pub outcomes: Vec<VoyageOutcome>,
    /// Set when a stop request cut one of the share's voyages short (or kept it in port).
    pub interrupted: bool,
}

impl Fleet<'_> {
    /// Sails the voyages `chosen` of `drawn` (indices into it), with the horizons from
    /// `horizons`, made for those voyages in that order; `on_outcome` hears of each as it
    /// finishes and may stop the rest.
    pub fn sail(
        &self,
        drawn: &[Scenario],
        chosen: &[usize],
        horizons: &VoyageHorizons,
        on_outcome: &OutcomeHook<'_>,
    ) -> Result<Sailed> {
        let Fleet {
            settings,
            offline_de,
            fixed,
        } = *self;
        settings.validate(
            drawn
                .first()
                .ok_or_else(|| Error::Invalid("there are no voyages to sail".into()))?,
        )?;
        let ours: Vec<(usize, &Scenario)> = chosen
            .iter()
            .map(|&i| {
                drawn.get(i).map(|v| (i, v)).ok_or_else(|| {
                    Error::Invalid(format!("voyage {i} of {} does not exist", drawn.len()))
                })
            })
            .collect::<Result<_>>()?;
        // Plain threads, each taking the next voyage: a voyage's own evaluators block its
        // thread while they run (a rayon worker would instead steal another voyage meanwhile,
        // and its re-tunes' wall times would count that voyage too).
        let threads = match settings.threads {
            _ if horizons.batched() => ours.len(),
            0 => std::thread::available_parallelism().map_or(1, usize::from),
            t => t,
        }
        .min(ours.len());
        // A batched horizon waits for every voyage holding one, so all are handed out before
        // any voyage sails (else an early voyage could dispatch alone), and a voyage that will
        // not sail gives its back. Horizons are numbered by place in `chosen`.
        let handed: Vec<Mutex<Option<Box<dyn Horizon>>>> = if horizons.batched() {
            ours.iter()
                .enumerate()
                .map(|(p, (_, v))| Ok(Mutex::new(Some(horizons.voyage(p, v)?))))
                .collect::<Result<_>>()?
        } else {
            Vec::new()
        };
        let take = |p: usize| {
            handed
                .get(p)
                .and_then(|m| m.lock().unwrap_or_else(|e| e.into_inner()).take())
        };
        let next = AtomicUsize::new(0);
        // The hook's stop, for this run only.
        let stop = AtomicBool::new(false);
        let stopped = || stop.load(Ordering::SeqCst) || crate::numerics::cancel::requested();
        let slots: Vec<Mutex<Option<Result<Option<VoyageOutcome>>>>> =
            ours.iter().map(|_| Mutex::new(None)).collect();
        std::thread::scope(|scope| {
            for _ in 0..threads {
                scope.spawn(|| loop {
                    let p = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(i, voyage)) = ours.get(p) else {
                        break;
                    };
                    let horizon = take(p).map_or_else(|| horizons.voyage(p, voyage), Ok);
                    let outcome = match horizon {
                        _ if stopped() => Ok(None),
                        Ok(horizon) => {
                            let given = fixed.get(i).copied().unwrap_or_default();
                            let going = || !stop.load(Ordering::SeqCst);
                            one_voyage(i, voyage, settings, offline_de, horizon, given, &going)
                        }
                        Err(e) => Err(e),
                    };
                    if let Ok(Some(o)) = &outcome {
                        if on_outcome(o).is_break() {
                            stop.store(true, Ordering::SeqCst);
                        }
                    }
                    let failed = outcome.is_err();
                    *slots[p].lock().unwrap_or_else(|e| e.into_inner()) = Some(outcome);
                    if failed {
                        // No new voyage starts once one has failed, nor holds up the batch.
                        next.store(ours.len(), Ordering::SeqCst);
                        (0..ours.len()).for_each(|q| drop(take(q)));
                    }
                });
            }
        });
        let outcomes: Vec<Option<VoyageOutcome>> = slots
            .into_iter()
            .filter_map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner()))
            .collect::<Result<_>>()?;
        Ok(Sailed {
            interrupted: outcomes.iter().any(Option::is_none),
            outcomes: outcomes.into_iter().flatten().collect(),
        })
    }
}

/// The report of the voyages `shares` sailed, each controller's statistics and the paired
/// differences over them, with the voyages in index order whatever share sailed them; `backend`
/// says where the re-tunes ran. A stop request that left no voyage finished is
/// [`Error::Cancelled`].
pub fn summarise(
    voyages: &VoyagesSpec,
    departure: &EnsembleSpec,
    fleet: &Fleet<'_>,
    backend: String,
    shares: Vec<Sailed>,
) -> Result<VoyagesReport> {
    let interrupted = shares.iter().any(|s| s.interrupted);
    let mut outcomes: Vec<VoyageOutcome> = shares.into_iter().flat_map(|s| s.outcomes).collect();
    outcomes.sort_by_key(|o| o.index);
    if outcomes.is_empty() {
        return Err(Error::Cancelled);
    }
    let j = |o: &VoyageOutcome, c: usize| o.runs[c].cost.j;
    let controllers = (0..CONTROLLERS.len())
        .map(|c| stats(&outcomes, c))
        .collect();
    let pair = |a: usize, b: usize| {
        let d: Vec<f64> = outcomes.iter().map(|o| j(o, a) - j(o, b)).collect();
        paired(CONTROLLERS[a], CONTROLLERS[b], &d, voyages.seed)
    };
    Ok(VoyagesReport {
        paired: vec![pair(3, 1), pair(3, 2), pair(3, 0), pair(1, 2)],
        controllers,
        record: VoyagesRecord {
            voyages: voyages.clone(),
            departure: departure.clone(),
            settings: fleet.settings.clone(),
            offline_de: fleet.offline_de.clone(),
            backend,
            outcomes,
        },
        interrupted,
    })
}

/// One voyage on one thread, or `None` when a stop request, or `going` turning false (polled
/// before every generation of its fixed tunes and at every re-tune), cut it short.
fn one_voyage(
    index: usize,
    voyage: &Scenario,
    settings: &AdaptSettings,
    offline_de: &DeSettings,
    mut horizon: Box<dyn Horizon>,
    fixed: FixedGains,
    going: &dyn Fn() -> bool,
) -> Result<Option<VoyageOutcome>> {
    let mut own = settings.clone();
    own.de.seed = settings.de.seed.wrapping_add(index as u64);
    own.threads = 1;
    let fixed_de = DeSettings {
        seed: own.de.seed,
        ..offline_de.clone()
    };
    let started = std::time::Instant::now();
    let c = match compare_adaptive(
        voyage,
        &own,
        &mut *horizon,
        fixed,
        &fixed_de,
        Watch {
            going,
            ..Watch::QUIET
        },
        |_| {
            if going() {
                ControlFlow::Continue(())
            } else {
                ControlFlow::Break(())
            }
        },
    ) {
        Ok(c) => c,
        Err(Error::Cancelled) => return Ok(None),
        Err(e) => return Err(e),
    };
    if c.adaptive.interrupted_at_s.is_some() {
        return Ok(None);
    }
    let walls: Vec<f64> = c.adaptive.retunes.iter().map(|r| r.wall_s).collect();
    Ok(Some(VoyageOutcome {
        index,
        de_seed: own.de.seed,
        changes_at_s: voyage.spec.changes.iter().map(|ch| ch.at_s).collect(),
        departure_gains: c.departure_gains,
        oracle_gains: c.oracle_gains,
        gain_changes: c.switches.iter().filter(|s| s.gains_changed).count(),
        mean_retune_s: walls.iter().sum::<f64>() / walls.len().max(1) as f64,
        max_retune_s: walls.iter().copied().fold(0.0, f64::max),
        sail_s: started.elapsed().as_secs_f64(),
        runs: c.runs,
    }))
}

fn stats(outcomes: &[VoyageOutcome], c: usize) -> ControllerStats {
    let n = outcomes.len() as f64;
    let runs: Vec<&Showing> = outcomes.iter().map(|o| &o.runs[c]).collect();
    let js: Vec<f64> = runs.iter().map(|r| r.cost.j).collect();
    let rms: Vec<f64> = runs
        .iter()
        .map(|r| r.cost.rms_ye_last_third_m.unwrap_or(f64::INFINITY))
        .collect();
    ControllerStats {
        label: CONTROLLERS[c],
        j: Spread::of(&js),
        feasible_fraction: runs.iter().filter(|r| r.cost.feasible).count() as f64 / n,
        rms_ye_last_third_m: Spread::of(&rms),
        mean_chatter_deg: runs.iter().map(|r| r.cost.chatter_total_deg).sum::<f64>() / n,
        mean_reversals_per_min: runs.iter().map(|r| r.cost.reversals_per_min).sum::<f64>() / n,
    }
}
