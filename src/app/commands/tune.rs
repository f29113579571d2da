//! `detune tune` and `detune compare`: DE over the ISMC gains, every generation one batch, with
//! checkpoints, progress, and the outputs of SPEC §9.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::{ensure_dir, print_stdout};
use crate::app::cli::{BackendChoice, TuneArgs};
use crate::app::config::scenario_from_args;
use crate::de::{
    Bounds, DeResult, DeSettings, DeState, GenerationStats, Init, Observer, Optimizer, StopReason,
    Strategy,
};
use crate::eval::EnsembleEvaluator;
use crate::eval::{Counted, CpuEnsemble, CpuEvaluator, Evaluator, MemberEvaluator};
use crate::numerics::error::{Error, Result};
use crate::report::summary::{write_atomic, RunSummary};
use crate::scenario::ensemble::{EnsembleSpec, Spread, Statistic};
use crate::scenario::Scenario;
use crate::sim::Trajectory;

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.json";

/// DE settings: the scenario's `[de]` table (or the defaults) with the flags on top.
pub fn de_settings(sc: &Scenario, args: &TuneArgs) -> Result<DeSettings> {
    let mut s = sc.spec.de.clone().unwrap_or_default();
    if let Some(v) = args.pop {
        s.pop = v;
    }
    if let Some(v) = args.generations {
        s.generations = v;
    }
    if let Some(v) = args.f {
        s.f = v;
    }
    if let Some(v) = args.cr {
        s.cr = v;
    }
    if let Some(v) = &args.strategy {
        s.strategy = v.parse::<Strategy>()?;
    }
    if let Some(v) = args.seed {
        s.seed = v;
    }
    if let Some(v) = &args.init {
        s.init = v.parse::<Init>()?;
    }
    if args.no_baseline {
        s.include_baseline = false;
    }
    if let Some(v) = args.stagnation {
        s.stagnation_generations = Some(v);
    }
    if let Some(v) = args.stagnation_tol {
        s.stagnation_tol = v;
    }
    if let Some(v) = args.target_j {
        s.target_j = Some(v);
    }
    s.validate()?;
    Ok(s)
}

/// A stable 64-bit FNV-1a digest, in hex.
fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// What a checkpoint is tied to: the scenario (without its `[de]` table), the ship data and the
/// backend kind (backends differ in precision, so a resume must use the same one).
pub fn run_digest(sc: &Scenario, backend: &str, ensemble: Option<&EnsembleSpec>) -> Result<String> {
    let mut spec = sc.spec.clone();
    spec.de = None;
    spec.ensemble = ensemble.cloned();
    let ship = toml::to_string(&sc.ship)
        .map_err(|e| Error::Runtime(format!("cannot encode ship: {e}")))?;
    Ok(format!(
        "scenario {} ship {} backend {}",
        fnv1a(&spec.to_toml()?),
        fnv1a(&ship),
        backend
    ))
}

/// The evaluator for a `--backend` choice. `auto` falls back to the CPU with a note on stderr.
pub fn make_evaluator(
    choice: BackendChoice,
    sc: &Scenario,
    threads: usize,
) -> Result<Box<dyn Evaluator>> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(CpuEvaluator::<f64>::new(sc, threads)?)),
        BackendChoice::CpuF32 => Ok(Box::new(CpuEvaluator::<f32>::new(sc, threads)?)),
        BackendChoice::Gpu => gpu_evaluator(sc),
        BackendChoice::Auto => super::auto_backend(
            || gpu_evaluator(sc),
            || Ok(Box::new(CpuEvaluator::<f64>::new(sc, threads)?)),
        ),
    }
}

/// The evaluator for a tune: one scenario, or an ensemble of drawn seas scored as one batch of
/// population × members (one parallel loop on the CPU, one dispatch on the GPU) and aggregated
/// on the host.
fn make_tune_evaluator(
    choice: BackendChoice,
    sc: &Scenario,
    ensemble: Option<&EnsembleSpec>,
    threads: usize,
) -> Result<Box<dyn Evaluator>> {
    let Some(e) = ensemble else {
        return make_evaluator(choice, sc, threads);
    };
    let members = e.draw(sc, e.members, e.seed)?;
    let gpu = || -> Result<Box<dyn MemberEvaluator>> {
        Ok(Box::new(crate::eval::gpu::GpuEnsemble::new(&members)?))
    };
    let cpu = || -> Result<Box<dyn MemberEvaluator>> {
        Ok(Box::new(CpuEnsemble::<f64>::new(&members, threads)?))
    };
    let backend = match choice {
        BackendChoice::Gpu => gpu()?,
        BackendChoice::CpuF32 => Box::new(CpuEnsemble::<f32>::new(&members, threads)?),
        BackendChoice::Cpu => cpu()?,
        BackendChoice::Auto => super::auto_backend(gpu, cpu)?,
    };
    Ok(Box::new(EnsembleEvaluator::new(backend, e.aggregate)?))
}

/// The ensemble of a tune: the scenario's `[ensemble]` table with the flags on top; `None`
/// without members.
pub fn ensemble_spec(sc: &Scenario, args: &TuneArgs) -> Result<Option<EnsembleSpec>> {
    let mut e = sc.spec.ensemble.clone().unwrap_or_default();
    if let Some(n) = args.ensemble {
        if n == 0 {
            return Err(Error::field("--ensemble", n, "1 to 4096 members"));
        }
        e.members = n;
    }
    if let Some(s) = args.ensemble_seed {
        e.seed = s;
    }
    if let Some(st) = &args.ensemble_statistic {
        e.aggregate.statistic = match st.as_str() {
            "mean" => Statistic::Mean,
            "worst" => Statistic::Worst,
            "worst-decile" => Statistic::WorstDecile,
            _ => {
                return Err(Error::unknown(
                    "--ensemble-statistic",
                    st,
                    &["mean", "worst", "worst-decile"],
                ))
            }
        };
    }
    e.validate()?;
    Ok((e.members > 0).then_some(e))
}

fn gpu_evaluator(sc: &Scenario) -> Result<Box<dyn Evaluator>> {
    Ok(Box::new(crate::eval::gpu::GpuEvaluator::new(sc)?))
}

/// Backend kind name for digests and file names (`cpu-f64`, `cpu-f32`, `gpu`).
fn backend_kind(describe: &str) -> &str {
    describe.split_whitespace().next().unwrap_or(describe)
}

/// Progress: an indicatif bar on a terminal, plain lines otherwise (both on stderr).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    steps_per_eval: u64,
    started: Instant,
    first_evals: Option<u64>,
}

impl Progress {
    fn new(total: usize, steps_per_eval: u64, quiet_bar: bool) -> Self {
        let bar = (std::io::stderr().is_terminal() && !quiet_bar).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "gen {pos:>3}/{len} [{bar:30}] {msg} ETA {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            bar
        });
        Progress {
            bar,
            total,
            steps_per_eval,
            started: Instant::now(),
            first_evals: None,
        }
    }
}

impl Observer for Progress {
    fn generation(&mut self, s: &GenerationStats) {
        let first = *self
            .first_evals
            .get_or_insert(s.evaluations - s.population as u64);
        let elapsed = self.started.elapsed().as_secs_f64().max(1e-9);
        let rate = (s.evaluations - first) as f64 / elapsed;
        let mean = s
            .mean_feasible_j
            .map_or("n/a".to_string(), |m| format!("{m:.3}"));
        let msg = format!(
            "best J {:.4}{} | mean J {mean} | feasible {}/{} | {:.0} evals/s ({:.2e} steps/s)",
            s.best_j,
            if s.best_feasible { "" } else { " (infeasible)" },
            s.feasible,
            s.population,
            rate,
            rate * self.steps_per_eval as f64
        );
        match &self.bar {
            Some(bar) => {
                bar.set_position(s.generation as u64);
                bar.set_message(msg);
            }
            None => eprintln!("gen {:>3}/{} {msg}", s.generation, self.total),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

/// What `summary.json` of a tune holds beyond the run summary of the best gains.
#[derive(Debug, Serialize)]
struct TuneSummary<'a> {
    /// The best gains re-simulated on the CPU f64 reference.
    #[serde(flatten)]
    best: &'a RunSummary,
    /// J of the best gains as the tuning backend computed it.
    #[serde(rename = "backend_J")]
    backend_j: f64,
    /// The baseline gains on the same reference.
    baseline: &'a RunSummary,
    /// DE settings.
    de: &'a DeSettings,
    /// Backend and device that evaluated the generations.
    tuning_backend: String,
    /// Why the run ended.
    stop: StopReason,
    /// Generations completed.
    generations: usize,
    /// Evaluations.
    evaluations: u64,
    /// Wall time of the DE run in this process [s].
    wall_time_s: f64,
    /// Wall time spent in batch evaluation [s].
    evaluation_time_s: f64,
    /// Instance-steps per second of batch evaluation.
    instance_steps_per_s: f64,
    /// DE overhead (trial construction + selection) per candidate [µs].
    de_overhead_us_per_candidate: f64,
    /// Run folder.
    run_dir: String,
}

fn default_run_dir(sc: &Scenario, settings: &DeSettings, command: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = PathBuf::from("runs");
    let stem = format!("{command}-{}-seed{}-{secs}", sc.spec.name, settings.seed);
    let mut dir = base.join(&stem);
    let mut n = 1;
    while dir.exists() {
        n += 1;
        dir = base.join(format!("{stem}-{n}"));
    }
    dir
}

/// Runs `detune tune` (or `compare`, which adds the side-by-side table).
pub fn tune_command(args: &TuneArgs, compare: bool) -> Result<()> {
    let sc = scenario_from_args(&args.scenario)?;
    let settings = de_settings(&sc, args)?;
    let bounds = Bounds::ismc(&sc.spec.controller)?;
    let ensemble = ensemble_spec(&sc, args)?;
    if let Some(n) = args.out_of_sample {
        if !(1..=4096).contains(&n) {
            return Err(Error::field("--out-of-sample", n, "1 to 4096 members"));
        }
    }
    if args.print_config {
        let mut spec = sc.spec.clone();
        spec.de = Some(settings);
        spec.ensemble = ensemble;
        return print_stdout(&spec.to_toml()?);
    }
    if let Some(t) = args.threads {
        if t == 0 || t > 1024 {
            return Err(Error::field("--threads", t, "1 to 1024"));
        }
    }
    let threads = args.threads.unwrap_or(0);

    let resume_state = match &args.resume {
        Some(dir) => {
            let path = dir.join(CHECKPOINT);
            if !path.exists() {
                return Err(Error::field(
                    "--resume",
                    dir.display(),
                    format!("a run folder holding {CHECKPOINT}"),
                ));
            }
            Some(DeState::load(&path)?)
        }
        None => None,
    };

    let mut backend = make_tune_evaluator(args.backend, &sc, ensemble.as_ref(), threads)?;
    let described = backend.describe();
    let digest = run_digest(&sc, backend_kind(&described), ensemble.as_ref())?;
    let baseline = sc.spec.controller.baseline_gains;
    let mut optimizer = match resume_state {
        Some(state) => Optimizer::resume(settings.clone(), bounds, &digest, state)?,
        None => Optimizer::new(settings.clone(), bounds, Some(&baseline))?.with_digest(digest),
    };

    let dir = match (&args.resume, &args.out) {
        (Some(d), _) | (None, Some(d)) => d.clone(),
        (None, None) => default_run_dir(&sc, &settings, if compare { "compare" } else { "tune" }),
    };
    ensure_dir(&dir)?;
    let mut config = sc.spec.clone();
    config.de = Some(settings.clone());
    config.ensemble = ensemble.clone();
    write_atomic(&dir.join("config.toml"), config.to_toml()?.as_bytes())?;
    eprintln!(
        "{} {} on {}: NP {} x G {}, {} steps per run, backend {described}; run folder {}",
        if compare { "compare:" } else { "tune:" },
        settings.strategy,
        sc.spec.name,
        settings.pop,
        settings.generations,
        sc.steps(),
        dir.display()
    );

    // An ensemble candidate is one run per member.
    let steps_per_eval = sc.steps() as u64 * ensemble.as_ref().map_or(1, |e| e.members as u64);
    let started = Instant::now();
    let result = {
        let mut counted = Counted::new(backend.as_mut());
        let mut progress =
            Progress::new(settings.generations, steps_per_eval, args.json && !compare);
        optimizer.run(&mut counted, &mut progress, Some(&dir.join(CHECKPOINT)))?
    };
    let wall = started.elapsed().as_secs_f64();
    let run = FinishedRun {
        result: &result,
        backend: &described,
        wall,
        steps_per_eval,
    };
    finish(&sc, &settings, &run, &dir, args, compare)?;
    if let Some(e) = &ensemble {
        robust_report(&sc, e, &settings, &result, threads, &dir, args)?;
    }
    Ok(())
}

/// How one gain vector fares over the out-of-sample ensemble.
#[derive(Debug, Serialize)]
struct OutOfSample {
    label: &'static str,
    gains: [f64; 6],
    #[serde(rename = "J")]
    j: Spread,
    feasible_fraction: f64,
    rms_ye_last_third_m: Spread,
}

/// Robust-tuned vs single-scenario-tuned vs baseline gains over a fresh, larger ensemble.
fn robust_report(
    sc: &Scenario,
    e: &EnsembleSpec,
    settings: &DeSettings,
    robust: &DeResult,
    threads: usize,
    dir: &Path,
    args: &TuneArgs,
) -> Result<()> {
    eprintln!("robust: single-scenario tune with the same DE settings, for comparison");
    let single = {
        let mut eval = make_evaluator(args.backend, sc, threads)?;
        let mut counted = Counted::new(eval.as_mut());
        let baseline = sc.spec.controller.baseline_gains;
        let mut opt = Optimizer::new(
            settings.clone(),
            Bounds::ismc(&sc.spec.controller)?,
            Some(&baseline),
        )?;
        opt.run(&mut counted, &mut crate::de::NoObserver, None)?
    };
    let n = args.out_of_sample.unwrap_or((4 * e.members).max(32));
    // A seed the tuning draws never use: the fresh ensemble shares no member with them.
    let fresh_seed = e.seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    eprintln!("robust: scoring three gain vectors over {n} fresh seas (seed {fresh_seed})");
    let members = e.draw(sc, n, fresh_seed)?;
    let candidates: [(&'static str, [f64; 6]); 3] = [
        (
            "robust-tuned",
            std::array::from_fn(|i| robust.best_genome[i]),
        ),
        (
            "single-scenario-tuned",
            std::array::from_fn(|i| single.best_genome[i]),
        ),
        ("baseline", sc.spec.controller.baseline_gains),
    ];
    let genomes: Vec<f64> = candidates.iter().flat_map(|(_, g)| *g).collect();
    // Scored on the f64 reference whatever backend tuned.
    let per_member = CpuEnsemble::<f64>::new(&members, threads)?.evaluate_members(&genomes)?;
    let report: Vec<OutOfSample> = candidates
        .iter()
        .enumerate()
        .map(|(c, (label, gains))| {
            let js: Vec<f64> = per_member.iter().map(|r| r[c].j).collect();
            // A run that never reaches its last third is charged an infinite error, so it
            // lands in the tail of the spread instead of vanishing from it.
            let rms: Vec<f64> = per_member
                .iter()
                .map(|r| r[c].rms_ye_last_third_m.unwrap_or(f64::INFINITY))
                .collect();
            OutOfSample {
                label,
                gains: *gains,
                j: Spread::of(&js),
                feasible_fraction: per_member.iter().filter(|r| r[c].feasible).count() as f64
                    / n as f64,
                rms_ye_last_third_m: Spread::of(&rms),
            }
        })
        .collect();
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "tuning_members": e.members,
        "tuning_seed": e.seed,
        "out_of_sample_members": n,
        "out_of_sample_seed": fresh_seed,
        "ensemble": e,
        "results": report,
    }))
    .map_err(|err| Error::Runtime(err.to_string()))?;
    write_atomic(&dir.join("robust.json"), json.as_bytes())?;
    let mut text = format!(
        "\nout of sample: {n} fresh seas (seed {fresh_seed}); tuned on {} (aggregate {:?}, \
         feasible when >= {:.0} % of members are)\n{:<22} {:>9} {:>9} {:>12} {:>9} {:>15} {:>15}\n",
        e.members,
        e.aggregate.statistic,
        100.0 * e.aggregate.min_feasible_fraction,
        "gains",
        "mean J",
        "median J",
        "worst-10% J",
        "feasible",
        "RMS ye 1/3 med",
        "RMS ye 1/3 p90"
    );
    for r in &report {
        text.push_str(&format!(
            "{:<22} {:>9.3} {:>9.3} {:>12.3} {:>8.1}% {:>13.2} m {:>13.2} m\n",
            r.label,
            r.j.mean,
            r.j.median,
            r.j.worst_decile_mean,
            100.0 * r.feasible_fraction,
            r.rms_ye_last_third_m.median,
            r.rms_ye_last_third_m.p90
        ));
    }
    if args.json {
        eprint!("{text}");
        Ok(())
    } else {
        print_stdout(&text)
    }
}

/// What the optimiser's run left for the report.
struct FinishedRun<'a> {
    result: &'a DeResult,
    backend: &'a str,
    wall: f64,
    /// Instance-steps of one candidate evaluation (steps × ensemble members).
    steps_per_eval: u64,
}

fn finish(
    sc: &Scenario,
    settings: &DeSettings,
    run: &FinishedRun<'_>,
    dir: &Path,
    args: &TuneArgs,
    compare: bool,
) -> Result<()> {
    let FinishedRun {
        result,
        backend,
        wall,
        steps_per_eval,
    } = *run;
    let gains: [f64; 6] = std::array::from_fn(|i| result.best_genome[i]);
    let baseline_gains = sc.spec.controller.baseline_gains;
    let voyage = crate::sim::voyage::Voyage::<f64>::new(sc)?;
    let mut best_traj = Trajectory::default();
    let best_cost = voyage.simulate(&gains, &mut best_traj);
    let mut base_traj = Trajectory::default();
    let base_cost = voyage.simulate(&baseline_gains, &mut base_traj);
    let best = RunSummary::new(
        sc,
        gains,
        best_cost,
        "cpu-f64 (reference re-run of the best gains)",
    );
    let base = RunSummary::new(sc, baseline_gains, base_cost, "cpu-f64");

    let eval_time: f64 = result.history.iter().map(|h| h.timing.evaluate_s).sum();
    let overhead: f64 = result.history.iter().map(|h| h.timing.overhead_s()).sum();
    let evaluated: u64 = result.history.iter().map(|h| h.population as u64).sum();
    let steps = steps_per_eval as f64;
    let summary = TuneSummary {
        best: &best,
        backend_j: result.best.j,
        baseline: &base,
        de: settings,
        tuning_backend: backend.to_string(),
        stop: result.stop,
        generations: result.generations,
        evaluations: result.evaluations,
        wall_time_s: wall,
        evaluation_time_s: eval_time,
        instance_steps_per_s: if eval_time > 0.0 {
            evaluated as f64 * steps / eval_time
        } else {
            0.0
        },
        de_overhead_us_per_candidate: if evaluated > 0 {
            overhead / evaluated as f64 * 1e6
        } else {
            0.0
        },
        run_dir: dir.display().to_string(),
    };

    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Runtime(format!("cannot encode JSON: {e}")))?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    write_atomic(
        &dir.join("history.csv"),
        history_csv(&result.history).as_bytes(),
    )?;
    let csv = |t: &Trajectory, name: &str| -> Result<()> {
        let mut buf = Vec::new();
        t.write_csv(&mut buf)
            .map_err(|e| Error::io(&dir.join(name), e))?;
        write_atomic(&dir.join(name), &buf)
    };
    csv(&best_traj, "trajectory.csv")?;
    csv(&base_traj, "baseline_trajectory.csv")?;
    if !args.no_plots {
        super::figures::write_tune_figures(dir, sc, result, &base_traj, &best_traj)?;
    }

    if args.json {
        return print_stdout(&(json + "\n"));
    }
    let mut text = String::new();
    if compare {
        text.push_str(&comparison_table(&base, &best));
    } else {
        text.push_str(&best.table());
    }
    text.push_str(&format!(
        "\nDE {} NP {} F {} CR {} seed {}: {} generations, {} evaluations, {} ({:.1} s, {:.2e} instance-steps/s on {backend})\nrun folder: {}\n",
        settings.strategy,
        settings.pop,
        settings.f,
        settings.cr,
        settings.seed,
        result.generations,
        result.evaluations,
        result.stop,
        wall,
        summary.instance_steps_per_s,
        dir.display()
    ));
    print_stdout(&text)
}

/// `history.csv`: one row per generation.
fn history_csv(history: &[GenerationStats]) -> String {
    let mut s = String::from(
        "generation,best_J,mean_feasible_J,feasible,population,best_feasible,k0,k1,k2,k3,k4,k5,evaluations,trials_s,evaluate_s,select_s\n",
    );
    for h in history {
        let g = &h.best_genome;
        s.push_str(&format!(
            "{},{:.9e},{},{},{},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{:.6},{:.6},{:.6}\n",
            h.generation,
            h.best_j,
            h.mean_feasible_j.map_or(String::new(), |m| format!("{m:.9e}")),
            h.feasible,
            h.population,
            h.best_feasible,
            g[0],
            g[1],
            g[2],
            g[3],
            g[4],
            g[5],
            h.evaluations,
            h.timing.trials_s,
            h.timing.evaluate_s,
            h.timing.select_s
        ));
    }
    s
}

/// The paper's comparison, baseline ISMC vs DE-ISMC, one metric per row.
pub fn comparison_table(base: &RunSummary, best: &RunSummary) -> String {
    let (a, b) = (&base.cost, &best.cost);
    let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    let rows: Vec<(&str, String, String)> = vec![
        (
            "max |rudder| [deg]",
            format!("{:.2}", a.max_rudder_deg),
            format!("{:.2}", b.max_rudder_deg),
        ),
        (
            "settling time [s]",
            opt(a.settling_time_s),
            opt(b.settling_time_s),
        ),
        (
            "RMS |y_e| after settling [m]",
            opt(a.rms_ye_after_settling_m),
            opt(b.rms_ye_after_settling_m),
        ),
        (
            "max |y_e| after settling [m]",
            opt(a.max_ye_after_settling_m),
            opt(b.max_ye_after_settling_m),
        ),
        (
            "RMS |y_e| last third [m]",
            opt(a.rms_ye_last_third_m),
            opt(b.rms_ye_last_third_m),
        ),
        (
            "max |y_e| last third [m]",
            opt(a.max_ye_last_third_m),
            opt(b.max_ye_last_third_m),
        ),
        (
            "mean |phi_e| after settling [deg]",
            opt(a.mean_abs_phie_after_settling_deg),
            opt(b.mean_abs_phie_after_settling_deg),
        ),
        (
            "rudder reversals [1/min]",
            format!("{:.2}", a.reversals_per_min),
            format!("{:.2}", b.reversals_per_min),
        ),
        (
            "chattering sum M [deg]",
            format!("{:.3}", a.chatter_total_deg),
            format!("{:.3}", b.chatter_total_deg),
        ),
        ("J", format!("{:.4}", a.j), format!("{:.4}", b.j)),
        (
            "  track (λ1 y_e²)",
            format!("{:.4}", a.terms.track),
            format!("{:.4}", b.terms.track),
        ),
        (
            "  heading (λ2 φ_e²)",
            format!("{:.4}", a.terms.heading),
            format!("{:.4}", b.terms.heading),
        ),
        (
            "  chatter (λ3 δ̃²)",
            format!("{:.4}", a.terms.chatter),
            format!("{:.4}", b.terms.chatter),
        ),
        (
            "  yaw rate (λ4 r²)",
            format!("{:.4}", a.terms.yaw_rate),
            format!("{:.4}", b.terms.yaw_rate),
        ),
        (
            "  rudder (λ5 (δ/δmax)²)",
            format!("{:.4}", a.terms.rudder),
            format!("{:.4}", b.terms.rudder),
        ),
        ("feasible", a.feasible.to_string(), b.feasible.to_string()),
    ];
    let mut s = format!(
        "{} ({}, dt {} s, {} s)\n{:<36} {:>16} {:>16}\n",
        base.scenario, base.ship, base.dt_s, base.duration_s, "", "ISMC (baseline)", "DE-ISMC"
    );
    for (name, x, y) in rows {
        s.push_str(&format!("{name:<36} {x:>16} {y:>16}\n"));
    }
    let fmt_gains = |g: &[f64; 6]| {
        g.iter()
            .map(|k| format!("{k:.4e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    s.push_str(&format!(
        "gains baseline: {}\ngains DE:       {}\n",
        fmt_gains(&base.gains),
        fmt_gains(&best.gains)
    ));
    if base.cost.terms.rudder == 0.0 && best.cost.max_rudder_deg > base.cost.max_rudder_deg {
        s.push_str(
            "note: this J has no rudder-effort term (λ5 = 0), so DE is free to use more rudder \
             to cut the approach error; rerun with --rudder-weight to trade tracking for rudder.\n",
        );
    }
    s
}
