//! Differential evolution (docs/model.md §7; paper §3.2 steps 1–5): chooses the genes (for the ISMC the
//! gains k0..k5) that minimise J under Deb's feasibility rules.
//!
//! # Algorithm
//! NP members x_i in a box (Storn & Price 1997, J. Global Optim. 11:341–359):
//!
//! 1. **Initialise**: row 0 the baseline (when included), then the warm-start genomes, the rest
//!    sampled uniformly, by Latin hypercube or by shifted Sobol points ([`Init`]). All rows are
//!    scored in one batch: generation 0.
//! 2. **Trials**, for every i from the frozen old population — mutation ([`Strategy`]):
//!    `v = x_r1 + F (x_r2 − x_r3)` (rand/1), `x_best + F (x_r1 − x_r2)` (best/1),
//!    `x_i + F (x_best − x_i) + F (x_r1 − x_r2)` (current-to-best/1), with r1, r2, r3 distinct
//!    and ≠ i, drawn by rejection; binomial crossover `u_j = v_j` if `U_j < CR` or `j = j_rand`,
//!    else `x_ij`; every u_j outside `[lo_j, hi_j]` resampled uniformly between x_ij and the
//!    violated bound; then the ordered pair (k3 ≤ k4 for the ISMC) repaired by swapping.
//!    jDE (Brest, Greiner, Bošković, Mernik & Žumer 2006, IEEE TEVC 10:646–657) first redraws
//!    each member's own F (in [0.1, 1.0)) and CR (in [0, 1)) with probability 0.1 each.
//! 3. **Evaluate** all NP trials in **one** batch ([`Objective::evaluate`]).
//! 4. **Select** element-wise: the trial replaces x_i when it is at least as good under Deb's
//!    rules (Deb 2000, CMAME 186:311–338): feasible beats infeasible, the smaller violation
//!    between infeasible ones, J(trial) ≤ J(parent) between feasible ones (the paper's
//!    "f = 1/J" is a typo, docs/model.md §6). jDE keeps the trial's F and CR with it.
//! 5. Stop after `generations`, or earlier on a target J or on stagnation.
//!
//! Selection is greedy, so the best member never gets worse: with the baseline in row 0 a tune
//! never returns worse than the baseline.
//!
//! # Reproducibility
//! One seeded `ChaCha8Rng`, used only here, on the host, in a fixed order of draws (each
//! sampling and trial function states its order); evaluators are deterministic functions of
//! their inputs. Same seed, settings and evaluator ⇒ the same run bit for bit, whatever the
//! thread count. [`DeState`] holds everything, the generator's position included, so a resumed run
//! ends bit-identical to an uninterrupted one.

mod bounds;
mod init;
mod observer;
mod rng;
mod score;
mod select;
mod settings;
mod state;
mod strategy;

use std::fmt;
use std::path::Path;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};

pub use bounds::Bounds;
pub use init::SOBOL_MAX_GENES;
pub use observer::{GenerationStats, NoObserver, Observer, PhaseTimes};
pub use rng::RngState;
pub use score::{Fitness, Objective, Score};
pub use select::{deb_better, deb_replaces};
pub use settings::{DeSettings, Init, Strategy, MAX_GENERATIONS, MAX_POP};
pub use state::{DeState, Stagnation, STATE_FORMAT};
pub use strategy::{JDE_F_MAX, JDE_F_MIN, JDE_TAU_CR, JDE_TAU_F};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// `generations` generations were run.
    Generations,
    /// The best member was feasible with J ≤ `target_j`.
    Target,
    /// No counted improvement for `stagnation_generations` generations.
    Stagnation,
    /// The observer asked to stop.
    Requested,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StopReason::Generations => "reached the generation limit",
            StopReason::Target => "reached the target J",
            StopReason::Stagnation => "stagnated",
            StopReason::Requested => "stopped on request",
        })
    }
}

/// What a run returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeResult<S> {
    /// Genes of the best member.
    pub best_genome: Vec<f64>,
    /// Its score.
    pub best: S,
    /// One entry per generation, from generation 0 (the initial population).
    pub history: Vec<GenerationStats>,
    /// Why the run ended.
    pub stop: StopReason,
    /// Generations completed.
    pub generations: usize,
    /// Evaluations over the whole run.
    pub evaluations: u64,
}

/// The population once it exists (after [`Optimizer::initialize`]).
#[derive(Debug, Clone)]
struct Population<S> {
    x: Vec<f64>,
    costs: Vec<S>,
    control: Vec<[f64; 2]>,
    best: usize,
    generation: usize,
    evaluations: u64,
    stagnation: Stagnation,
    history: Vec<GenerationStats>,
}

/// The DE driver. Synchronous: [`Optimizer::step`] returns when a generation is done.
#[derive(Debug, Clone)]
pub struct Optimizer<S> {
    settings: DeSettings,
    bounds: Bounds,
    baseline: Option<Vec<f64>>,
    digest: String,
    rng: ChaCha8Rng,
    pop: Option<Population<S>>,
    // Reused across generations so a step allocates nothing of its own beyond the statistics.
    trials: Vec<f64>,
    trial_control: Vec<[f64; 2]>,
}

impl<S: Score> Optimizer<S> {
    /// A run of `settings` in `bounds`. `baseline` becomes row 0 when
    /// `settings.include_baseline` (and is ignored otherwise, or when `None`); it and every
    /// warm-start genome must lie in the bounds with the ordered pair satisfied.
    pub fn new(settings: DeSettings, bounds: Bounds, baseline: Option<&[f64]>) -> Result<Self> {
        settings.validate()?;
        bounds.validate()?;
        let d = bounds.genes();
        if settings.init == Init::Sobol && d > SOBOL_MAX_GENES {
            return Err(Error::field(
                "de.init",
                "sobol",
                format!(
                    "random or lhs: the Sobol table covers at most {SOBOL_MAX_GENES} genes, \
                     these bounds have {d}"
                ),
            ));
        }
        let baseline = match baseline {
            Some(b) if settings.include_baseline => {
                bounds.check_genome("baseline genome", b).map_err(|e| {
                    Error::Invalid(format!(
                        "{e} (the baseline is member 0 of the initial population: widen the \
                         bounds or set de.include_baseline = false)"
                    ))
                })?;
                Some(b.to_vec())
            }
            _ => None,
        };
        for (r, g) in settings.initial_population.iter().enumerate() {
            bounds.check_genome(&format!("de.initial_population[{r}]"), g)?;
        }
        let reserved = usize::from(baseline.is_some());
        let free = settings.pop - reserved;
        if settings.initial_population.len() > free {
            return Err(Error::field(
                "de.initial_population",
                format!("{} genomes", settings.initial_population.len()),
                format!(
                    "at most {free} genomes: --pop {} has {free} rows free{}",
                    settings.pop,
                    if reserved > 0 {
                        " after the baseline in row 0 (or set de.include_baseline = false)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        let rng = ChaCha8Rng::seed_from_u64(settings.seed);
        Ok(Optimizer {
            settings,
            bounds,
            baseline,
            digest: String::new(),
            rng,
            pop: None,
            trials: Vec::new(),
            trial_control: Vec::new(),
        })
    }

    /// Sets the digest saved in checkpoints (the CLI's digest of the scenario and ship).
    pub fn with_digest(mut self, digest: impl Into<String>) -> Self {
        self.digest = digest.into();
        self
    }

    /// Continues the run saved in `state`. Refuses a state written with other bounds, another
    /// digest, or settings that shape the trajectory differently (`pop`, `f`, `cr`,
    /// `strategy`, `seed`, `init`, `include_baseline`, `initial_population`); the stopping rules
    /// of `settings` (`generations`, stagnation, target) replace the saved ones, so a finished
    /// run can be extended.
    pub fn resume(
        settings: DeSettings,
        bounds: Bounds,
        digest: &str,
        state: DeState<S>,
    ) -> Result<Self> {
        settings.validate()?;
        bounds.validate()?;
        let refuse = |what: String| {
            Err(Error::Invalid(format!(
                "cannot resume the DE checkpoint: {what}; resume with the same inputs or start \
                 a fresh run"
            )))
        };
        if state.format != STATE_FORMAT {
            return refuse(format!(
                "it has format {}, not {STATE_FORMAT}",
                state.format
            ));
        }
        if state.digest != digest {
            return refuse(format!(
                "it was written for digest `{}`, this run has digest `{digest}` (another \
                 scenario or ship)",
                state.digest
            ));
        }
        if state.bounds != bounds {
            return refuse(format!(
                "it was written with bounds {:?}..{:?}, this run has {:?}..{:?}",
                state.bounds.lower, state.bounds.upper, bounds.lower, bounds.upper
            ));
        }
        if let Some((field, saved, now)) = state.settings.trajectory_difference(&settings) {
            return refuse(format!(
                "it was written with {field} {saved}, this run asks for {field} {now}"
            ));
        }
        let np = settings.pop;
        let d = bounds.genes();
        let corrupt = |what: &str| {
            Err(Error::Invalid(format!(
                "the DE checkpoint is inconsistent: {what}"
            )))
        };
        if state.population.len() != np || state.costs.len() != np {
            return corrupt("population and costs must have one entry per member");
        }
        if state.population.iter().any(|g| !bounds.contains(g)) {
            return corrupt("a member is outside the bounds");
        }
        let jde = settings.strategy == Strategy::Jde;
        if state.control.len() != if jde { np } else { 0 } {
            return corrupt("jDE parameters must be given for every member (and only for jDE)");
        }
        if state.history.len() != state.generation + 1 {
            return corrupt("the history must have one entry per generation from 0");
        }
        let best = select::Tally::of(&state.costs).best;
        if best != state.best {
            return corrupt("the saved best member is not the best of the saved costs");
        }
        let rng = state.rng.restore()?;
        if rng.get_seed() != ChaCha8Rng::seed_from_u64(settings.seed).get_seed() {
            return corrupt("the generator's key does not come from the saved seed");
        }
        let x = state.population.concat();
        debug_assert_eq!(x.len(), np * d);
        Ok(Optimizer {
            settings,
            bounds,
            baseline: None,
            digest: state.digest,
            rng,
            pop: Some(Population {
                x,
                costs: state.costs,
                control: state.control,
                best,
                generation: state.generation,
                evaluations: state.evaluations,
                stagnation: state.stagnation,
                history: state.history,
            }),
            trials: Vec::new(),
            trial_control: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &DeSettings {
        &self.settings
    }

    /// The search box.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The checkpoint digest.
    pub fn digest(&self) -> &str {
        &self.digest
    }

    /// True once the initial population is evaluated.
    pub fn is_initialized(&self) -> bool {
        self.pop.is_some()
    }

    /// Generations completed (0 after initialisation); `None` before.
    pub fn generation(&self) -> Option<usize> {
        self.pop.as_ref().map(|p| p.generation)
    }

    /// Evaluations so far, across a resume too.
    pub fn evaluations(&self) -> u64 {
        self.pop.as_ref().map_or(0, |p| p.evaluations)
    }

    /// The members, row-major (empty before initialisation).
    pub fn population(&self) -> &[f64] {
        self.pop.as_ref().map_or(&[], |p| &p.x)
    }

    /// The members' scores (empty before initialisation).
    pub fn costs(&self) -> &[S] {
        self.pop.as_ref().map_or(&[], |p| &p.costs)
    }

    /// jDE's [F, CR] per member (empty for other strategies and before initialisation).
    pub fn jde_parameters(&self) -> &[[f64; 2]] {
        self.pop.as_ref().map_or(&[], |p| &p.control)
    }

    /// The best member's genes and score, once initialised.
    pub fn best(&self) -> Option<(&[f64], &S)> {
        let p = self.pop.as_ref()?;
        let d = self.bounds.genes();
        Some((&p.x[p.best * d..(p.best + 1) * d], &p.costs[p.best]))
    }

    /// One entry per generation so far.
    pub fn history(&self) -> &[GenerationStats] {
        self.pop.as_ref().map_or(&[], |p| &p.history)
    }

    /// Samples and evaluates the initial population (generation 0). On an evaluation error the
    /// optimiser is left as it was, so the call can be retried.
    pub fn initialize(&mut self, eval: &mut dyn Objective<Score = S>) -> Result<GenerationStats> {
        if self.pop.is_some() {
            return Err(Error::Invalid(
                "the DE population is already initialised".into(),
            ));
        }
        let t0 = Instant::now();
        let np = self.settings.pop;
        let d = self.bounds.genes();
        let mut x = Vec::with_capacity(np * d);
        if let Some(b) = &self.baseline {
            x.extend_from_slice(b);
        }
        for g in &self.settings.initial_population {
            x.extend_from_slice(g);
        }
        let sampled = np - x.len() / d;
        let rng_before = self.rng.clone();
        init::sample(
            self.settings.init,
            &self.bounds,
            sampled,
            &mut self.rng,
            &mut x,
        );
        let t1 = Instant::now();
        let costs = match evaluate(eval, &x, np, d) {
            Ok(c) => c,
            Err(e) => {
                self.rng = rng_before;
                return Err(e);
            }
        };
        let t2 = Instant::now();
        let control = if self.settings.strategy == Strategy::Jde {
            vec![[self.settings.f, self.settings.cr]; np]
        } else {
            Vec::new()
        };
        let tally = select::Tally::of(&costs);
        let best = tally.best;
        let stagnation = Stagnation::at(&costs[best]);
        let mut pop = Population {
            x,
            costs,
            control,
            best,
            generation: 0,
            evaluations: np as u64,
            stagnation,
            history: Vec::new(),
        };
        let times = PhaseTimes {
            trials_s: (t1 - t0).as_secs_f64(),
            evaluate_s: (t2 - t1).as_secs_f64(),
            select_s: 0.0,
        };
        let stats = finish_generation(&mut pop, d, tally, times, t2);
        self.pop = Some(pop);
        Ok(stats)
    }

    /// Runs one generation: all trials from the frozen population, one batch evaluation,
    /// element-wise selection. It ignores the stopping rules ([`Optimizer::run`] applies them).
    /// On an evaluation error the optimiser is left as it was, so the call can be retried.
    pub fn step(&mut self, eval: &mut dyn Objective<Score = S>) -> Result<GenerationStats> {
        let Optimizer {
            settings,
            bounds,
            rng,
            pop,
            trials,
            trial_control,
            ..
        } = self;
        let pop = pop.as_mut().ok_or_else(|| {
            Error::Invalid("the DE population must be initialised before a generation".into())
        })?;
        let np = settings.pop;
        let d = bounds.genes();
        let jde = settings.strategy == Strategy::Jde;

        let t0 = Instant::now();
        let rng_before = rng.clone();
        trials.resize(np * d, 0.0);
        trial_control.resize(if jde { np } else { 0 }, [0.0; 2]);
        let old = strategy::Frozen {
            x: &pop.x,
            genes: d,
            best: pop.best,
            control: &pop.control,
        };
        strategy::build_trials(
            settings.strategy,
            [settings.f, settings.cr],
            &old,
            bounds,
            rng,
            trials,
            trial_control,
        );
        let t1 = Instant::now();

        let trial_costs = match evaluate(eval, trials, np, d) {
            Ok(c) => c,
            Err(e) => {
                *rng = rng_before;
                return Err(e);
            }
        };
        let t2 = Instant::now();

        // Selection and the tally in one pass: at large NP the scores no longer fit in cache.
        let mut tally = select::Tally::default();
        for (i, (trial, cost)) in trials.chunks_exact(d).zip(trial_costs).enumerate() {
            if deb_replaces(&cost, &pop.costs[i]) {
                pop.x[i * d..(i + 1) * d].copy_from_slice(trial);
                pop.costs[i] = cost;
                if jde {
                    pop.control[i] = trial_control[i];
                }
            }
            tally.add(i, &pop.costs);
        }
        pop.best = tally.best;
        pop.generation += 1;
        pop.evaluations += np as u64;
        pop.stagnation
            .update(&pop.costs[pop.best], settings.stagnation_tol);
        let times = PhaseTimes {
            trials_s: (t1 - t0).as_secs_f64(),
            evaluate_s: (t2 - t1).as_secs_f64(),
            select_s: 0.0,
        };
        Ok(finish_generation(pop, d, tally, times, t2))
    }

    /// Why the run should stop now, if it should: the target (checked first, so a run that
    /// reaches it on its last generation says so), then stagnation, then the generation limit.
    /// `None` before initialisation.
    pub fn stop_reason(&self) -> Option<StopReason> {
        let p = self.pop.as_ref()?;
        let best = &p.costs[p.best];
        if let Some(t) = self.settings.target_j {
            if best.feasible() && best.j() <= t {
                return Some(StopReason::Target);
            }
        }
        if let Some(k) = self.settings.stagnation_generations {
            if p.stagnation.generations >= k {
                return Some(StopReason::Stagnation);
            }
        }
        (p.generation >= self.settings.generations).then_some(StopReason::Generations)
    }

    /// The whole state, for a checkpoint; `None` before initialisation.
    pub fn state(&self) -> Option<DeState<S>> {
        let p = self.pop.as_ref()?;
        let d = self.bounds.genes();
        Some(DeState {
            format: STATE_FORMAT,
            digest: self.digest.clone(),
            settings: self.settings.clone(),
            bounds: self.bounds.clone(),
            generation: p.generation,
            evaluations: p.evaluations,
            population: p.x.chunks_exact(d).map(<[f64]>::to_vec).collect(),
            costs: p.costs.clone(),
            control: p.control.clone(),
            best: p.best,
            stagnation: p.stagnation,
            rng: RngState::of(&self.rng),
            history: p.history.clone(),
            checksum: None,
        })
    }

    /// Runs to a stop: initialises if needed, then steps until [`Optimizer::stop_reason`] or
    /// the observer says stop. The observer sees generation 0 and every later generation (a
    /// resumed run reports only the generations it runs). With `checkpoint`, the state is saved
    /// atomically after every generation, generation 0 included, before the observer hears of
    /// it: a generation that was reported is on disk.
    pub fn run(
        &mut self,
        eval: &mut dyn Objective<Score = S>,
        observer: &mut dyn Observer,
        checkpoint: Option<&Path>,
    ) -> Result<DeResult<S>> {
        if self.pop.is_none() {
            let stats = self.initialize(eval)?;
            self.save(checkpoint)?;
            observer.generation(&stats);
        }
        let stop = loop {
            if let Some(reason) = self.stop_reason() {
                break reason;
            }
            if observer.stop_requested() {
                break StopReason::Requested;
            }
            let stats = self.step(eval)?;
            self.save(checkpoint)?;
            observer.generation(&stats);
        };
        self.result(stop)
            .ok_or_else(|| Error::Runtime("the DE run ended without a population".into()))
    }

    /// The result so far, with `stop` as the reason; `None` before initialisation.
    pub fn result(&self, stop: StopReason) -> Option<DeResult<S>> {
        let p = self.pop.as_ref()?;
        let (genome, best) = self.best()?;
        Some(DeResult {
            best_genome: genome.to_vec(),
            best: best.clone(),
            history: p.history.clone(),
            stop,
            generations: p.generation,
            evaluations: p.evaluations,
        })
    }

    fn save(&self, checkpoint: Option<&Path>) -> Result<()> {
        match (checkpoint, self.state()) {
            (Some(path), Some(state)) => state.save_atomic(path),
            _ => Ok(()),
        }
    }
}

/// One batch call, checked to return one score per row. A mismatch means the evaluator's genes
/// differ from the bounds' (the evaluator reshapes the flat batch by its own count).
fn evaluate<S: Score>(
    eval: &mut dyn Objective<Score = S>,
    genomes: &[f64],
    rows: usize,
    genes: usize,
) -> Result<Vec<S>> {
    let out = eval.evaluate(genomes)?;
    if out.len() != rows {
        return Err(Error::Invalid(format!(
            "evaluator {} scored {} rows for {rows} genomes of {genes} genes: it expects another \
             number of genes than the DE bounds have",
            eval.describe(),
            out.len()
        )));
    }
    Ok(out)
}

/// Statistics of the population as it now stands (`tally` of its scores), appended to its
/// history. `select_from` is when selection began, so the selection time includes these
/// statistics.
fn finish_generation<S: Score>(
    pop: &mut Population<S>,
    d: usize,
    tally: select::Tally,
    mut times: PhaseTimes,
    select_from: Instant,
) -> GenerationStats {
    let best = &pop.costs[pop.best];
    let feasible = tally.feasible;
    let mut stats = GenerationStats {
        generation: pop.generation,
        best_j: best.j(),
        best_genome: pop.x[pop.best * d..(pop.best + 1) * d].to_vec(),
        best_feasible: best.feasible(),
        best_violation: best.violation(),
        mean_feasible_j: (feasible > 0).then(|| tally.feasible_j_sum / feasible as f64),
        feasible,
        population: pop.costs.len(),
        evaluations: pop.evaluations,
        timing: times,
    };
    times.select_s = select_from.elapsed().as_secs_f64();
    stats.timing = times;
    pop.history.push(stats.clone());
    stats
}
