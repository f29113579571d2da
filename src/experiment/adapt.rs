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

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::de::{Bounds, DeSettings, NoObserver, Optimizer};
use crate::eval::{Counted, Horizon, HorizonEvaluator, GENES};
use crate::model::control::Gains;
use crate::model::cost::CostSummary;
use crate::model::env::Disturbances;
use crate::numerics::count;
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;
use crate::sim::voyage::Voyage;
use crate::sim::{Run, SimParams, Trajectory};

/// Settings of a receding-horizon run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptSettings {
    /// Re-tune every T_r seconds of simulated time [s]; default 50 (docs/model.md §8).
    pub retune_every_s: f64,
    /// Horizon H of each candidate's run [s]; default 300 (docs/model.md §8).
    pub horizon_s: f64,
    /// DE per re-tune (NP, G, F, CR, strategy, seed); default NP 20, G 8, the paper's F and CR.
    pub de: DeSettings,
    /// Relative perturbation of the optimiser's model (hull derivatives, wind and current
    /// speed, wave height), in [0, 0.5]; default 0 (the plant's own model).
    pub model_mismatch: f64,
    /// Warm-start perturbation of the previous population, log scale, in (0, 1]; default 0.1.
    pub perturbation: f64,
    /// CPU threads (0: all cores).
    pub threads: usize,
}

impl Default for AdaptSettings {
    fn default() -> Self {
        AdaptSettings {
            retune_every_s: 50.0,
            horizon_s: 300.0,
            de: DeSettings {
                pop: 20,
                generations: 8,
                ..DeSettings::default()
            },
            model_mismatch: 0.0,
            perturbation: 0.1,
            threads: 0,
        }
    }
}

impl AdaptSettings {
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

/// The optimiser's copy of the ship and sea: the plant's, or perturbed by up to ±`mismatch`.
fn estimate(
    sc: &Scenario,
    sea: &Disturbances,
    mismatch: f64,
    rng: &mut ChaCha8Rng,
) -> Result<SimParams<f64>> {
    let mut est = sc.clone();
    let mut sea = sea.clone();
    // The propeller rate is measured, not estimated: keep the plant's.
    est.spec.propeller.rps = Some(sc.propeller_rps);
    if mismatch > 0.0 {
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
        sea.wind.speed_ms *= f();
        sea.current.speed_ms *= f();
        sea.waves.height_m *= f();
    }
    SimParams::with_sea(&est, &sea)
}

/// The previous population with its best member kept and the others perturbed in log scale,
/// clamped into the box and repaired (k3 ≤ k4).
fn warm_start(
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

/// Runs the voyage of `sc` with gains re-tuned every T_r seconds, the horizons on the CPU in
/// `f64` with `settings.threads` threads; `progress` hears of every re-tune.
pub fn adapt(
    sc: &Scenario,
    settings: &AdaptSettings,
    progress: impl FnMut(&RetuneRecord),
) -> Result<AdaptResult> {
    settings.validate(sc)?;
    let mut horizon = HorizonEvaluator::<f64>::for_scenario(sc, settings.threads)?;
    adapt_on(sc, settings, &mut horizon, progress)
}

/// [`adapt`] with the horizons scored by `horizon` (CPU or GPU), which is pointed at each
/// re-tune's snapshot in turn.
pub fn adapt_on(
    sc: &Scenario,
    settings: &AdaptSettings,
    horizon: &mut dyn Horizon,
    mut progress: impl FnMut(&RetuneRecord),
) -> Result<AdaptResult> {
    settings.validate(sc)?;
    let voyage = Voyage::<f64>::new(sc)?;
    let p0 = voyage.first();
    let dt = sc.spec.simulation.dt_s;
    let retune_steps = count(settings.retune_every_s / dt).max(1);
    let horizon_steps = count(settings.horizon_s / dt);
    let bounds = super::ismc_bounds(&sc.spec.controller)?;
    let baseline = sc.spec.controller.baseline_gains;
    let schedule = sc.spec.sea_schedule();
    let mut model_rng = ChaCha8Rng::seed_from_u64(settings.de.seed ^ 0x6d6f_6465_6c00);
    let mismatch_seed = model_rng.random::<u64>();
    let mut warm_rng = ChaCha8Rng::seed_from_u64(settings.de.seed ^ 0x7761_726d);

    let mut run = Run::start(p0);
    let mut trajectory = Trajectory::default();
    let mut retunes = Vec::new();
    let mut warm: Option<Vec<Vec<f64>>> = None;
    let mut interrupted_at_s = None;
    while run.going(p0) {
        // A stop request ends the voyage at a re-tune boundary, with what it has so far.
        if crate::numerics::cancel::requested() {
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
        // The same perturbed model at every re-tune: model error is systematic.
        let mut rng = ChaCha8Rng::seed_from_u64(mismatch_seed);
        let model = estimate(sc, sea, settings.model_mismatch, &mut rng)?;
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
            &mut warm_rng,
        ));
        let wall = started.elapsed().as_secs_f64();
        let record = RetuneRecord {
            t_s: run.step as f64 * dt,
            gains,
            horizon_j: result.best.j,
            horizon_feasible: result.best.feasible,
            wall_s: wall,
            real_time_factor: settings.retune_every_s / wall.max(1e-9),
            evaluations: result.evaluations,
        };
        progress(&record);
        retunes.push(record);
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

/// One controller's showing on the voyage.
#[derive(Debug, Clone, Serialize)]
pub struct Showing {
    /// `fixed baseline`, `fixed offline-tuned` or `adaptive (receding horizon)`.
    pub label: &'static str,
    /// Its cost and metrics over the whole voyage.
    #[serde(flatten)]
    pub cost: CostSummary,
    /// Settling time after the first sea change [s] (`None`: no change, or never settled).
    pub settling_after_change_s: Option<f64>,
    /// RMS |y_e| after the first sea change [m].
    pub rms_ye_after_change_m: Option<f64>,
}

/// The adaptive voyage beside the fixed baseline and fixed offline-tuned gains.
#[derive(Debug, Clone)]
pub struct AdaptComparison {
    /// The receding-horizon run.
    pub adaptive: AdaptResult,
    /// The offline-tuned gains (given, or tuned on the whole voyage).
    pub offline_gains: Gains,
    /// The scenario's baseline gains.
    pub baseline_gains: Gains,
    /// The voyage under the baseline gains.
    pub baseline_trajectory: Trajectory,
    /// The voyage under the offline gains.
    pub offline_trajectory: Trajectory,
    /// Baseline, offline, adaptive, in that order.
    pub runs: Vec<Showing>,
    /// Time of the first sea change [s].
    pub first_change_s: Option<f64>,
}

/// Runs the adaptive voyage on `horizon` and the two fixed controllers beside it: the
/// baseline, and `offline` gains (or, when `None`, gains tuned with `offline_de` on the whole
/// voyage on the f64 CPU reference, announced on stderr).
pub fn compare_adaptive(
    sc: &Scenario,
    settings: &AdaptSettings,
    horizon: &mut dyn Horizon,
    offline: Option<Gains>,
    offline_de: &DeSettings,
    progress: impl FnMut(&RetuneRecord),
) -> Result<AdaptComparison> {
    settings.validate(sc)?;
    let voyage = Voyage::<f64>::new(sc)?;
    let baseline_gains = sc.spec.controller.baseline_gains;
    let offline_gains = match offline {
        Some(g) => g,
        None => {
            eprintln!(
                "adapt: offline tune on the whole voyage (NP {} x G {})",
                offline_de.pop, offline_de.generations
            );
            let mut cpu = crate::eval::CpuEvaluator::<f64>::new(sc, settings.threads)?;
            super::tune_gains(sc, offline_de, &mut cpu)?
        }
    };
    eprintln!(
        "adapt: re-tune every {} s over {} s, NP {} x G {}, model mismatch {}, horizons on {}",
        settings.retune_every_s,
        settings.horizon_s,
        settings.de.pop,
        settings.de.generations,
        settings.model_mismatch,
        horizon.describe()
    );
    let adaptive = adapt_on(sc, settings, horizon, progress)?;
    let mut baseline_trajectory = Trajectory::default();
    let base = voyage.simulate(&baseline_gains, &mut baseline_trajectory);
    let mut offline_trajectory = Trajectory::default();
    let off = voyage.simulate(&offline_gains, &mut offline_trajectory);
    let first_change_s = sc.spec.changes.first().map(|c| c.at_s);
    let threshold = sc.spec.cost.settle_threshold_m;
    let showing = |label, cost: CostSummary, traj: &Trajectory| {
        let (settle, rms) =
            first_change_s.map_or((None, None), |c| after_change(traj, c, threshold));
        Showing {
            label,
            cost,
            settling_after_change_s: settle,
            rms_ye_after_change_m: rms,
        }
    };
    let runs = vec![
        showing("fixed baseline", base, &baseline_trajectory),
        showing("fixed offline-tuned", off, &offline_trajectory),
        showing(
            "adaptive (receding horizon)",
            adaptive.summary,
            &adaptive.trajectory,
        ),
    ];
    Ok(AdaptComparison {
        adaptive,
        offline_gains,
        baseline_gains,
        baseline_trajectory,
        offline_trajectory,
        runs,
        first_change_s,
    })
}
