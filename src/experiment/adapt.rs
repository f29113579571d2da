//! Online re-tuning along the voyage: a receding-horizon DE (docs/model.md §8; the paper's Fig. 8,
//! "when the disturbances change, the parameters adapt").
//!
//! Every T_r seconds of simulated time the whole simulation state is snapshotted (ship, rudder,
//! controller integrator, chattering window, polyline leg). DE then runs G generations in which
//! every candidate is simulated from that snapshot over a horizon H, on the optimiser's own copy
//! of the model: the sea *in force at the snapshot* (the future is not known) and, with
//! `model_mismatch` > 0, hull derivatives and disturbance magnitudes perturbed by up to that
//! fraction (a fixed, seeded perturbation for the whole voyage), so the benefit is not an
//! artefact of a perfect model. The best gains are applied to the "plant" — the true voyage,
//! sea changes included — until the next re-tune. The population is warm-started from the
//! previous re-tune: its best kept, the others perturbed by up to ±`perturbation` in log scale.
//!
//! The horizon cost restarts at the snapshot (its sums, metrics and feasibility), while the
//! chattering window and the last rudder increment carry over ([`CostAccumulator::restart_at`]).
//!
//! The horizons are scored through the [`Horizon`] seam: [`HorizonEvaluator`] on the CPU
//! (`f64` or `f32`), or [`crate::eval::gpu::GpuHorizonEvaluator`], whose lanes start from the
//! snapshot; [`adapt_on`] takes either, [`adapt`] uses the CPU `f64` reference.
//!
//! [`CostAccumulator::restart_at`]: crate::model::cost::CostAccumulator::restart_at

use std::ops::ControlFlow;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::de::{Bounds, DeSettings, GenerationStats, NoObserver, Observer, Optimizer, StopReason};
use crate::eval::{Counted, Horizon, HorizonEvaluator, GENES};
use crate::model::control::Gains;
use crate::model::cost::CostSummary;
use crate::numerics::count;
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::{Run, SimParams, Trajectory};

/// Settings of a receding-horizon run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptSettings {
    /// Re-tune every T_r seconds of simulated time [s]; default 25 (docs/model.md §8.7).
    pub retune_every_s: f64,
    /// Horizon H of each candidate's run [s]; default 600 (docs/model.md §8.7).
    pub horizon_s: f64,
    /// DE per re-tune (NP, G, F, CR, strategy, seed); default NP 30, G 15 (docs/model.md §8.7),
    /// the paper's F and CR.
    pub de: DeSettings,
    /// Relative perturbation of the optimiser's model (hull derivatives, wind and current
    /// speed, wave height), in [0, 0.5]; default 0.1: no optimiser knows the plant exactly.
    pub model_mismatch: f64,
    /// Warm-start perturbation of the previous population, log scale, in (0, 1]; default 0.1.
    pub perturbation: f64,
    /// CPU threads (0: all cores).
    pub threads: usize,
    /// Switch gains without a kick (default): at each re-tune the integrator is rescaled so
    /// that σ2 = φ_e + k2·I stays continuous, in the plant and in every candidate's horizon
    /// alike (docs/model.md §8.6).
    #[serde(default)]
    pub bumpless: bool,
    /// Put the departure-tuned gains back into every warm-started re-tune population, in place
    /// of one member other than the best, so that each re-tune weighs them against its own
    /// candidates (docs/model.md §8.4). On by default (docs/model.md §8.7); [`compare_adaptive`]
    /// supplies the gains, and [`adapt`] without them refuses it. Absent from the settings of
    /// runs made before it existed, which were unanchored.
    #[serde(default)]
    pub anchor_departure: bool,
}

impl Default for AdaptSettings {
    fn default() -> Self {
        AdaptSettings {
            // Chosen by the sweep over training voyages (docs/adapt.md, docs/model.md §8.7).
            retune_every_s: 25.0,
            horizon_s: 600.0,
            de: DeSettings {
                pop: 30,
                generations: 15,
                ..DeSettings::default()
            },
            model_mismatch: 0.1,
            perturbation: 0.1,
            threads: 0,
            bumpless: true,
            // Chosen on 64 fresh voyages (docs/adapt.md §Anchoring).
            anchor_departure: true,
        }
    }
}

impl AdaptSettings {
    /// How gains are switched and whether the departure gains are anchored, in words for the
    /// line that opens a run: the two choices that are not numbers.
    pub fn switching_in_words(&self) -> String {
        let switches = if self.bumpless { "bumpless" } else { "kicked" };
        let anchor = if self.anchor_departure {
            "departure gains anchored"
        } else {
            "no anchor"
        };
        format!("{switches} switches, {anchor}")
    }

    /// Checks ranges against the scenario's step and length.
    pub fn validate(&self, sc: &Scenario) -> Result<()> {
        let dt = sc.spec.simulation.dt_s;
        let duration = sc.run_length_s();
        if !(self.retune_every_s.is_finite()
            && self.retune_every_s >= dt
            && self.retune_every_s <= duration)
        {
            return Err(Error::field(
                "--retune-every",
                self.retune_every_s,
                format!("[dt = {dt}, duration = {duration}] s"),
            ));
        }
        if !(self.horizon_s.is_finite() && self.horizon_s >= 10.0 * dt && self.horizon_s <= 1e4) {
            return Err(Error::field(
                "--horizon",
                self.horizon_s,
                format!("[{}, 10000] s", 10.0 * dt),
            ));
        }
        if !(self.model_mismatch.is_finite() && (0.0..=0.5).contains(&self.model_mismatch)) {
            return Err(Error::field(
                "--model-mismatch",
                self.model_mismatch,
                "[0, 0.5]",
            ));
        }
        if !(self.perturbation.is_finite() && self.perturbation > 0.0 && self.perturbation <= 1.0) {
            return Err(Error::field(
                "adapt.perturbation",
                self.perturbation,
                "(0, 1]",
            ));
        }
        self.de.validate()
    }
}

/// One re-tune.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetuneRecord {
    /// Simulated time of the snapshot [s].
    pub t_s: f64,
    /// Gains applied from here to the next re-tune.
    pub gains: Gains,
    /// Their J over the horizon, on the optimiser's model.
    #[serde(rename = "horizon_J")]
    pub horizon_j: f64,
    /// Whether they were feasible over the horizon.
    pub horizon_feasible: bool,
    /// Their constraint violation over the horizon [m] (docs/model.md §6.4; 0 when feasible).
    /// Absent from run folders written before it was recorded, read back as 0.
    #[serde(default)]
    pub horizon_violation_m: f64,
    /// Wall time of the re-tune [s].
    pub wall_s: f64,
    /// Real-time factor T_r / wall time (> 1: faster than real time).
    pub real_time_factor: f64,
    /// Evaluations of the re-tune.
    pub evaluations: u64,
}

/// What a receding-horizon run returns.
#[derive(Debug, Clone)]
pub struct AdaptResult {
    /// The re-tunes in time order.
    pub retunes: Vec<RetuneRecord>,
    /// The closed-loop voyage (gains per step included).
    pub trajectory: Trajectory,
    /// Its cost and metrics over the whole voyage.
    pub summary: CostSummary,
    /// The backend that scored the horizons ([`Evaluator::describe`]).
    pub backend: String,
    /// Where a stop request ended the voyage early ([`crate::numerics::cancel`]): the time
    /// reached [s]. The re-tunes, trajectory and summary then cover the voyage up to there.
    pub interrupted_at_s: Option<f64>,
}

/// The optimiser's copy of the voyage (docs/model.md §8.3): the plant's ship and sea with the
/// sixteen hull derivatives and the wind speed, current speed and wave height — at departure
/// and in every later change alike — each multiplied by one factor 1 + `mismatch`·U(−1, 1)
/// drawn from `seed`. The propeller rate is the plant's: it is measured, not estimated. With no
/// mismatch it is the plant's scenario itself.
pub fn model_scenario(sc: &Scenario, mismatch: f64, seed: u64) -> Scenario {
    let mut est = sc.clone();
    est.spec.propeller.rps = Some(sc.propeller_rps);
    if mismatch <= 0.0 {
        return est;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = || 1.0 + mismatch * (2.0 * rng.random::<f64>() - 1.0);
    let s = &mut est.ship;
    for c in [
        &mut s.x_vv,
        &mut s.x_vr,
        &mut s.x_rr,
        &mut s.x_vvvv,
        &mut s.y_v,
        &mut s.y_r,
        &mut s.y_vvv,
        &mut s.y_vvr,
        &mut s.y_vrr,
        &mut s.y_rrr,
        &mut s.n_v,
        &mut s.n_r,
        &mut s.n_vvv,
        &mut s.n_vvr,
        &mut s.n_vrr,
        &mut s.n_rrr,
    ] {
        *c *= f();
    }
    let (wind, current, waves) = (f(), f(), f());
    let spec = &mut est.spec;
    spec.wind.speed_ms *= wind;
    spec.current.speed_ms *= current;
    spec.waves.height_m *= waves;
    for change in &mut spec.changes {
        if let Some(w) = &mut change.wind {
            w.speed_ms *= wind;
        }
        if let Some(c) = &mut change.current {
            c.speed_ms *= current;
        }
        if let Some(w) = &mut change.waves {
            w.height_m *= waves;
        }
    }
    est
}

/// What a captain knows at departure: `model` with the sea at departure held for the whole
/// voyage (no change foreseen), over the same length.
pub fn departure_scenario(model: &Scenario) -> Scenario {
    let mut departure = model.clone();
    departure.spec.changes.clear();
    departure
}

/// The seed of a voyage's model error, from the DE seed (docs/model.md §8.3).
fn mismatch_seed(de_seed: u64) -> u64 {
    ChaCha8Rng::seed_from_u64(de_seed ^ 0x6d6f_6465_6c00).random::<u64>()
}

/// The previous population with its best member kept and the others perturbed in log scale,
/// clamped into the box and repaired (k3 ≤ k4); with an `anchor`, those gains take the place
/// of the last member (the first when the last is the best).
fn warm_start(
    pop: &[f64],
    best: usize,
    bounds: &Bounds,
    spread: f64,
    anchor: Option<&Gains>,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    let mut next = perturbed(pop, best, bounds, spread, rng);
    if let Some(anchor) = anchor {
        let slot = if best + 1 == next.len() {
            0
        } else {
            next.len() - 1
        };
        next[slot] = anchor.as_genome().to_vec();
    }
    next
}

fn perturbed(
    pop: &[f64],
    best: usize,
    bounds: &Bounds,
    spread: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<f64>> {
    pop.chunks_exact(GENES)
        .enumerate()
        .map(|(i, row)| {
            let mut g = row.to_vec();
            if i != best {
                for (j, x) in g.iter_mut().enumerate() {
                    let factor = (spread * (2.0 * rng.random::<f64>() - 1.0)).exp();
                    *x = (*x * factor).clamp(bounds.lower[j], bounds.upper[j]);
                }
            }
            if g[3] > g[4] {
                g.swap(3, 4);
            }
            g
        })
        .collect()
}

/// The gains `settings.anchor_departure` puts into every re-tune's population: `departure`,
/// which anchoring needs and which must then lie within the DE bounds, as every member does.
pub fn anchored<'g>(
    sc: &Scenario,
    settings: &AdaptSettings,
    departure: Option<&'g Gains>,
) -> Result<Option<&'g Gains>> {
    match (settings.anchor_departure, departure) {
        (false, _) => Ok(None),
        (true, Some(gains)) => {
            let bounds = super::ismc_bounds(&sc.spec.controller)?;
            bounds
                .check_genome("departure gains", gains.as_genome())
                .map_err(|e| {
                    Error::Invalid(format!(
                        "{e}: anchoring (the default) puts the departure gains into every \
                         re-tune's population, so they must lie within the DE bounds; give \
                         gains within them or leave them out with --no-anchor-departure"
                    ))
                })?;
            Ok(Some(gains))
        }
        (true, None) => Err(Error::Invalid(
            "anchoring (the default) needs the departure-tuned gains: give them, run the \
             comparison that tunes them, or leave them out with --no-anchor-departure"
                .into(),
        )),
    }
}

/// Runs the voyage of `sc` with gains re-tuned every T_r seconds, the horizons on the CPU in
/// `f64` with `settings.threads` threads; `progress` hears of every re-tune, and its `Break`
/// ends the voyage at the next re-tune boundary (the re-tune it was shown flies its interval),
/// as a stop request does. `departure` is the departure-tuned gains that
/// `settings.anchor_departure` puts into every re-tune; anchoring without them is refused.
pub fn adapt(
    sc: &Scenario,
    settings: &AdaptSettings,
    departure: Option<&Gains>,
    progress: impl FnMut(&RetuneRecord) -> ControlFlow<()>,
) -> Result<AdaptResult> {
    settings.validate(sc)?;
    let mut horizon = HorizonEvaluator::<f64>::for_scenario(sc, settings.threads)?;
    adapt_on(sc, settings, &mut horizon, departure, progress)
}

/// [`adapt`] with the horizons scored by `horizon` (CPU or GPU), which is pointed at each
/// re-tune's snapshot in turn.
pub fn adapt_on(
    sc: &Scenario,
    settings: &AdaptSettings,
    horizon: &mut dyn Horizon,
    departure: Option<&Gains>,
    mut progress: impl FnMut(&RetuneRecord) -> ControlFlow<()>,
) -> Result<AdaptResult> {
    settings.validate(sc)?;
    let anchor = anchored(sc, settings, departure)?;
    let voyage = Voyage::<f64>::new(sc)?;
    let p0 = voyage.first();
    let dt = sc.spec.simulation.dt_s;
    let retune_steps = count(settings.retune_every_s / dt).max(1);
    let horizon_steps = count(settings.horizon_s / dt);
    let bounds = super::ismc_bounds(&sc.spec.controller)?;
    let baseline = sc.spec.controller.baseline_gains;
    // The same perturbed model at every re-tune: model error is systematic.
    let model_sc = model_scenario(sc, settings.model_mismatch, mismatch_seed(settings.de.seed));
    let schedule = model_sc.spec.sea_schedule();
    let mut warm_rng = ChaCha8Rng::seed_from_u64(settings.de.seed ^ 0x7761_726d);

    let mut run = Run::start(p0);
    let mut trajectory = Trajectory::default();
    let mut retunes = Vec::new();
    let mut warm: Option<Vec<Vec<f64>>> = None;
    let mut interrupted_at_s = None;
    let mut in_force: Option<Gains> = None;
    let mut stopping = false;
    while run.going(p0) {
        // A stop request, or the caller's, ends the voyage at a re-tune boundary, with what it
        // has so far.
        if stopping || crate::numerics::cancel::requested() {
            interrupted_at_s = Some(run.step as f64 * dt);
            break;
        }
        let started = Instant::now();
        let sea = &schedule
            .iter()
            .rev()
            .find(|(s, _)| *s <= run.step)
            .unwrap_or(&schedule[0])
            .1;
        let model = SimParams::with_sea(&model_sc, sea)?;
        // The candidates, like the plant after the switch, continue with the integrator
        // rescaled to their own k2 when the switch is bumpless.
        run.bumpless_k2 = in_force.filter(|_| settings.bumpless).map(|g| g.0[2]);
        horizon.retarget(&model, &run, horizon_steps)?;
        let mut de = settings.de.clone();
        de.seed = settings.de.seed.wrapping_add(retunes.len() as u64);
        match warm.take() {
            Some(pop) => {
                de.include_baseline = false;
                de.initial_population = pop;
            }
            None => de.include_baseline = true,
        }
        let mut opt = Optimizer::new(de, bounds.clone(), Some(baseline.as_genome()))?;
        let result = {
            let mut counted = Counted::new(&mut *horizon);
            match opt.run(&mut counted, &mut NoObserver, None) {
                Err(crate::numerics::error::Error::Cancelled) => {
                    interrupted_at_s = Some(run.step as f64 * dt);
                    break;
                }
                other => other?,
            }
        };
        let gains = Gains(std::array::from_fn(|i| result.best_genome[i]));
        let best_index = opt
            .population()
            .chunks_exact(GENES)
            .position(|row| row == result.best_genome.as_slice())
            .unwrap_or(0);
        warm = Some(warm_start(
            opt.population(),
            best_index,
            &bounds,
            settings.perturbation,
            anchor,
            &mut warm_rng,
        ));
        let wall = started.elapsed().as_secs_f64();
        let record = RetuneRecord {
            t_s: run.step as f64 * dt,
            gains,
            horizon_j: result.best.j,
            horizon_feasible: result.best.feasible,
            horizon_violation_m: result.best.violation,
            wall_s: wall,
            real_time_factor: settings.retune_every_s / wall.max(1e-9),
            evaluations: result.evaluations,
        };
        stopping = progress(&record).is_break();
        retunes.push(record);
        run.switch_gains(gains.0[2]);
        in_force = Some(gains);
        voyage.advance(&mut run, &gains, retune_steps, &mut trajectory);
    }
    let summary = run.summary(p0);
    Ok(AdaptResult {
        retunes,
        trajectory,
        summary,
        backend: horizon.describe(),
        interrupted_at_s,
    })
}

/// Tracking after the first sea change at `change_s`: the time from the change until |y_e|
/// stays below `threshold` (None if it never does), and the RMS |y_e| after the change.
pub fn after_change(
    traj: &Trajectory,
    change_s: f64,
    threshold: f64,
) -> (Option<f64>, Option<f64>) {
    let rows: Vec<_> = traj.rows.iter().filter(|r| r.t > change_s + 1e-9).collect();
    if rows.is_empty() {
        return (None, None);
    }
    let rms = (rows.iter().map(|r| r.y_e * r.y_e).sum::<f64>() / rows.len() as f64).sqrt();
    let last_out = rows.iter().rposition(|r| r.y_e.abs() >= threshold);
    let settle = match last_out {
        None => Some(0.0),
        Some(i) if i + 1 < rows.len() => Some(rows[i + 1].t - change_s),
        Some(_) => None,
    };
    (settle, Some(rms))
}

/// The four controllers of a comparison, in the order it reports them, each with what its
/// gains were chosen on.
pub const SHOWINGS: [(&str, &str); 4] = [
    ("fixed baseline", "none (hand-tuned)"),
    (
        "departure-tuned",
        "optimiser's model, sea at departure held",
    ),
    (
        "oracle offline-tuned",
        "optimiser's model, whole voyage foreseen",
    ),
    (
        "adaptive (receding horizon)",
        "optimiser's model, sea in force at each re-tune",
    ),
];

/// One controller's showing on the voyage.
#[derive(Debug, Clone, Serialize)]
pub struct Showing {
    /// `fixed baseline`, `departure-tuned`, `oracle offline-tuned` or
    /// `adaptive (receding horizon)`.
    pub label: &'static str,
    /// What its gains were chosen on (no model for the baseline).
    pub model: &'static str,
    /// Its cost and metrics over the whole voyage.
    #[serde(flatten)]
    pub cost: CostSummary,
    /// Settling time after the first sea change [s] (`None`: no change, or never settled).
    pub settling_after_change_s: Option<f64>,
    /// RMS |y_e| after the first sea change [m].
    pub rms_ye_after_change_m: Option<f64>,
}

/// A [`Showing`] read back (an outcome sent between the ranks of an MPI job), its label and
/// model still text.
#[derive(Deserialize)]
struct ShowingRead {
    label: String,
    model: String,
    #[serde(flatten)]
    cost: CostSummary,
    settling_after_change_s: Option<f64>,
    rms_ye_after_change_m: Option<f64>,
}

// By hand: a derived impl would borrow the `&'static str` names from its input.
impl<'de> Deserialize<'de> for Showing {
    /// The showing of the controller of [`SHOWINGS`] it names, or an error naming it.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let read = ShowingRead::deserialize(d)?;
        let &(label, model) = SHOWINGS
            .iter()
            .find(|(label, model)| *label == read.label && *model == read.model)
            .ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "no controller is {:?} on {:?}",
                    read.label, read.model
                ))
            })?;
        Ok(Showing {
            label,
            model,
            cost: read.cost,
            settling_after_change_s: read.settling_after_change_s,
            rms_ye_after_change_m: read.rms_ye_after_change_m,
        })
    }
}

/// The rudder's response to one re-tune's gains, over the first [`SWITCH_WINDOW_S`] after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Switch {
    /// Time of the re-tune [s].
    pub t_s: f64,
    /// Whether the re-tune changed the gains in force.
    pub gains_changed: bool,
    /// Largest |δ̇| within the window [deg/s].
    pub peak_rudder_rate_degs: f64,
    /// Largest |δ − δ at the switch| within the window [deg].
    pub max_rudder_change_deg: f64,
}

/// The window after a switch in which its rudder transient is measured [s].
pub const SWITCH_WINDOW_S: f64 = 10.0;

/// Every later re-tune's rudder transient on the adaptive voyage (the first re-tune at t = 0
/// replaces no gains in force).
pub fn switches(retunes: &[RetuneRecord], traj: &Trajectory, dt: f64) -> Vec<Switch> {
    retunes
        .windows(2)
        .map(|w| {
            let (before, at) = (&w[0], &w[1]);
            let rows: Vec<_> = traj
                .rows
                .iter()
                .filter(|r| r.t >= at.t_s - 1e-9 && r.t <= at.t_s + SWITCH_WINDOW_S + 1e-9)
                .collect();
            let start = rows.first().map_or(0.0, |r| r.delta_deg);
            let max_change = rows
                .iter()
                .map(|r| (r.delta_deg - start).abs())
                .fold(0.0, f64::max);
            let peak_rate = rows
                .windows(2)
                .map(|p| ((p[1].delta_deg - p[0].delta_deg) / dt).abs())
                .fold(0.0, f64::max);
            Switch {
                t_s: at.t_s,
                gains_changed: at.gains != before.gains,
                peak_rudder_rate_degs: peak_rate,
                max_rudder_change_deg: max_change,
            }
        })
        .collect()
}

/// The gains of the fixed controllers, given or (when `None`) tuned now.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FixedGains {
    /// Tuned on the optimiser's model with the sea at departure held for the whole voyage.
    pub departure: Option<Gains>,
    /// Tuned on the optimiser's model of the whole voyage, its sea changes included: an oracle.
    pub oracle: Option<Gains>,
}

impl FixedGains {
    /// The gains `self` holds that `before` did not: the fixed tunes that ended in between
    /// (`before` the gains given, or those known at an earlier [`Watch::tuned`]).
    pub fn added_since(&self, before: &FixedGains) -> FixedGains {
        FixedGains {
            departure: self.departure.filter(|_| before.departure.is_none()),
            oracle: self.oracle.filter(|_| before.oracle.is_none()),
        }
    }
}

/// The adaptive voyage beside three fixed controllers.
#[derive(Debug, Clone)]
pub struct AdaptComparison {
    /// The receding-horizon run.
    pub adaptive: AdaptResult,
    /// Gains tuned on what was known at departure (given, or tuned now).
    pub departure_gains: Gains,
    /// Gains tuned on the whole voyage, its sea changes foreseen (given, or tuned now).
    pub oracle_gains: Gains,
    /// The scenario's baseline gains.
    pub baseline_gains: Gains,
    /// The voyage under the baseline gains.
    pub baseline_trajectory: Trajectory,
    /// The voyage under the departure-tuned gains.
    pub departure_trajectory: Trajectory,
    /// The voyage under the oracle's gains.
    pub oracle_trajectory: Trajectory,
    /// Baseline, departure-tuned, oracle, adaptive, in that order.
    pub runs: Vec<Showing>,
    /// The rudder's transient after each later re-tune of the adaptive voyage.
    pub switches: Vec<Switch>,
    /// Time of the first sea change [s].
    pub first_change_s: Option<f64>,
}

/// Gains tuned with `de` on what a captain knows at departure: the optimiser's model of `sc`
/// (the adaptive voyage's, mismatch included) with the sea at departure held for the whole
/// voyage, on the f64 CPU reference. A sea change of `sc` does not reach it.
pub fn tune_departure(sc: &Scenario, settings: &AdaptSettings, de: &DeSettings) -> Result<Gains> {
    tune_on_model(sc, settings, de, Foresight::DepartureHeld, &|| true)
}

/// Gains tuned with `de` on the optimiser's model of the whole voyage of `sc`, its sea changes
/// foreseen: an oracle no ship has.
pub fn tune_oracle(sc: &Scenario, settings: &AdaptSettings, de: &DeSettings) -> Result<Gains> {
    tune_on_model(sc, settings, de, Foresight::WholeVoyage, &|| true)
}

/// What a fixed tune knows of the voyage's sea.
#[derive(Clone, Copy)]
enum Foresight {
    /// The sea at departure, held for the whole voyage.
    DepartureHeld,
    /// The whole voyage, its sea changes included.
    WholeVoyage,
}

/// A fixed tune on the optimiser's model of `sc` (the re-tunes' model, mismatch included).
fn tune_on_model(
    sc: &Scenario,
    settings: &AdaptSettings,
    de: &DeSettings,
    foresight: Foresight,
    going: &dyn Fn() -> bool,
) -> Result<Gains> {
    let model = model_scenario(sc, settings.model_mismatch, mismatch_seed(settings.de.seed));
    let tuned_on = match foresight {
        Foresight::DepartureHeld => departure_scenario(&model),
        Foresight::WholeVoyage => model,
    };
    tune_fixed(&tuned_on, de, settings.threads, going)
}

/// The best gains of `de` on `sc`, on the f64 CPU reference; abandoned ([`Error::Cancelled`])
/// once `going`, polled before every generation, answers `false`.
fn tune_fixed(
    sc: &Scenario,
    de: &DeSettings,
    threads: usize,
    going: &dyn Fn() -> bool,
) -> Result<Gains> {
    struct While<'a>(&'a dyn Fn() -> bool);
    impl Observer for While<'_> {
        fn generation(&mut self, _: &GenerationStats) {}
        fn stop_requested(&mut self) -> bool {
            !(self.0)()
        }
    }
    let mut cpu = crate::eval::CpuEvaluator::<f64>::new(sc, threads)?;
    let start = super::Start::Fresh {
        digest: String::new(),
    };
    let run = super::optimise(
        super::optimizer(sc, de, start)?,
        &mut cpu,
        &mut While(going),
        None,
    )?;
    if run.stop == StopReason::Requested {
        return Err(Error::Cancelled);
    }
    super::tune::gains_of(&run.best_genome)
}

/// What [`compare_adaptive`] tells its caller while it works, and how the caller abandons it
/// before the re-tunes begin (the re-tunes answer to its `progress` hook instead).
#[derive(Clone, Copy)]
pub struct Watch<'a> {
    /// Hears what is being done: each fixed tune as it starts, then the re-tuning settings.
    pub log: &'a dyn Fn(&str),
    /// Polled before every generation of the fixed tunes; `false` abandons the comparison
    /// with [`Error::Cancelled`].
    pub going: &'a dyn Fn() -> bool,
    /// Hears the fixed gains known so far, given or tuned, each time a fixed tune ends: a
    /// comparison abandoned in the oracle's tune still leaves the departure tune's gains with
    /// the caller, to give next time instead of tuning them again.
    pub tuned: &'a dyn Fn(&FixedGains),
}

impl Watch<'_> {
    /// Hears nothing and never stops.
    pub const QUIET: Watch<'static> = Watch {
        log: &|_| {},
        going: &|| true,
        tuned: &|_| {},
    };
}

/// Runs the adaptive voyage on `horizon` and three fixed controllers beside it: the baseline;
/// gains tuned with `offline_de` on the optimiser's model with the sea at departure held (what
/// a captain could have had); and gains tuned with the same budget on the optimiser's model of
/// the whole voyage, its sea changes foreseen (an oracle). Both tunes use the adaptive voyage's
/// model, mismatch included, so no controller knows the plant better than another. Gains given
/// in `fixed` are used instead of tuning. `watch` hears what is being done and each fixed
/// tune's gains as it ends, and may abandon the fixed tunes; `progress` hears of every re-tune
/// and may end the adaptive voyage early, as in [`adapt`] (the fixed controllers still sail the
/// whole voyage).
pub fn compare_adaptive(
    sc: &Scenario,
    settings: &AdaptSettings,
    horizon: &mut dyn Horizon,
    fixed: FixedGains,
    offline_de: &DeSettings,
    watch: Watch<'_>,
    progress: impl FnMut(&RetuneRecord) -> ControlFlow<()>,
) -> Result<AdaptComparison> {
    let log = watch.log;
    let budget = format!("(NP {} x G {})", offline_de.pop, offline_de.generations);
    settings.validate(sc)?;
    if fixed.departure.is_some() {
        // Given gains are checked before any tune spends minutes.
        anchored(sc, settings, fixed.departure.as_ref())?;
    }
    let voyage = Voyage::<f64>::new(sc)?;
    let baseline_gains = sc.spec.controller.baseline_gains;
    let mut known = fixed;
    let departure_gains = match fixed.departure {
        Some(g) => g,
        None => {
            log(&format!(
                "adapt: departure tune on the sea known at departure, held for the whole voyage \
                 {budget}"
            ));
            let g = tune_on_model(
                sc,
                settings,
                offline_de,
                Foresight::DepartureHeld,
                watch.going,
            )?;
            known.departure = Some(g);
            (watch.tuned)(&known);
            g
        }
    };
    let oracle_gains = match fixed.oracle {
        Some(g) => g,
        None => {
            log(&format!(
                "adapt: oracle tune on the whole voyage, its sea changes foreseen {budget}"
            ));
            let g = tune_on_model(
                sc,
                settings,
                offline_de,
                Foresight::WholeVoyage,
                watch.going,
            )?;
            known.oracle = Some(g);
            (watch.tuned)(&known);
            g
        }
    };
    log(&format!(
        "adapt: re-tune every {} s over {} s, NP {} x G {}, model mismatch {}, {}, horizons on {}",
        settings.retune_every_s,
        settings.horizon_s,
        settings.de.pop,
        settings.de.generations,
        settings.model_mismatch,
        settings.switching_in_words(),
        horizon.describe()
    ));
    let adaptive = adapt_on(sc, settings, horizon, Some(&departure_gains), progress)?;
    let fly = |gains: &Gains| {
        let mut traj = Trajectory::default();
        let cost = voyage.simulate(gains, &mut traj);
        (cost, traj)
    };
    let (base, baseline_trajectory) = fly(&baseline_gains);
    let (departure, departure_trajectory) = fly(&departure_gains);
    let (oracle, oracle_trajectory) = fly(&oracle_gains);
    let first_change_s = sc.spec.changes.first().map(|c| c.at_s);
    let threshold = sc.spec.cost.settle_threshold_m;
    let showing = |label, model, cost: CostSummary, traj: &Trajectory| {
        let (settle, rms) =
            first_change_s.map_or((None, None), |c| after_change(traj, c, threshold));
        Showing {
            label,
            model,
            cost,
            settling_after_change_s: settle,
            rms_ye_after_change_m: rms,
        }
    };
    let fixed_runs = [
        (base, &baseline_trajectory),
        (departure, &departure_trajectory),
        (oracle, &oracle_trajectory),
        (adaptive.summary, &adaptive.trajectory),
    ];
    let runs = SHOWINGS
        .iter()
        .zip(fixed_runs)
        .map(|(&(label, model), (cost, traj))| showing(label, model, cost, traj))
        .collect();
    let switches = switches(
        &adaptive.retunes,
        &adaptive.trajectory,
        sc.spec.simulation.dt_s,
    );
    Ok(AdaptComparison {
        adaptive,
        departure_gains,
        oracle_gains,
        baseline_gains,
        baseline_trajectory,
        departure_trajectory,
        oracle_trajectory,
        runs,
        switches,
        first_change_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The anchor takes the last member's place, or the first's when the last is the best,
    /// and the best member is kept as it was.
    #[test]
    fn an_anchor_replaces_one_member_other_than_the_best() {
        let bounds = Bounds::new(vec![1e-4; GENES], vec![1e3; GENES], None).unwrap();
        let pop: Vec<f64> = (0..4 * GENES).map(|i| 1.0 + i as f64).collect();
        let anchor = Gains([0.5, 0.6, 0.7, 0.8, 0.9, 1.0]);
        for best in [1, 3] {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let next = warm_start(&pop, best, &bounds, 0.1, Some(&anchor), &mut rng);
            let slot = if best == 3 { 0 } else { 3 };
            assert_eq!(next.len(), 4);
            assert_eq!(next[slot], anchor.as_genome());
            assert_eq!(next[best], pop[best * GENES..(best + 1) * GENES]);
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let free = warm_start(&pop, best, &bounds, 0.1, None, &mut rng);
            assert!(free.iter().all(|row| row != anchor.as_genome()));
            for i in (0..4).filter(|&i| i != slot) {
                assert_eq!(
                    next[i], free[i],
                    "member {i} is the same without the anchor"
                );
            }
        }
    }
}
