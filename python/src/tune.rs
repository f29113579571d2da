//! `detune.tune`: detune's own DE over a scenario (or an ensemble of seas), with the command
//! line's options, a per-generation callback that can stop the run, and the reference re-runs
//! of the best and the baseline gains.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use detune::app::cli::{DeFlags, EnsembleFlags};
use detune::app::config::{overlay_de, threads};
use detune::de::{GenerationStats, Observer};
use detune::experiment::robust::compare_out_of_sample;
use detune::experiment::tune::{
    reference_runs, start, tune, ReferenceRuns, TuneInputs, TuneState, Tuned,
};
use detune::model::cost::CostSummary;
use detune::numerics::cancel;
use detune::report::tune::robust_json;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::blocking::{callback_argument, run_keeping_partial, Reporter};
use crate::counts::{count_or_none, seed_or_none};
use crate::errors::to_py;
use crate::evaluator::{backend_argument, ensemble_argument, result_arrays};
use crate::scenario::PyScenario;

/// Hands every generation to the caller and stops when it asks (or on an interrupt). Each
/// goes to `seen` too, so that an interrupt that abandons the generation in flight still has
/// the run so far.
struct Forward<'a> {
    reporter: Reporter<GenerationStats>,
    stop: bool,
    seen: &'a Mutex<Vec<GenerationStats>>,
}

impl Observer for Forward<'_> {
    fn generation(&mut self, stats: &GenerationStats) {
        self.seen
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(stats.clone());
        self.stop |= self.reporter.report(stats.clone());
    }

    fn stop_requested(&mut self) -> bool {
        self.stop || cancel::requested()
    }
}

/// A generation's statistics as the callback sees them.
fn stats_dict<'py>(py: Python<'py>, s: &GenerationStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("generation", s.generation)?;
    d.set_item("best_J", s.best_j)?;
    d.set_item("best_gains", PyArray1::from_slice(py, &s.best_genome))?;
    d.set_item("best_feasible", s.best_feasible)?;
    d.set_item("best_violation", s.best_violation)?;
    d.set_item("mean_feasible_J", s.mean_feasible_j.unwrap_or(f64::NAN))?;
    d.set_item("feasible", s.feasible)?;
    d.set_item("population", s.population)?;
    d.set_item("evaluations", s.evaluations)?;
    Ok(d)
}

/// A single run's result arrays reduced to scalars (one row).
fn summary_dict<'py>(py: Python<'py>, c: &CostSummary) -> PyResult<Bound<'py, PyDict>> {
    let arrays = result_arrays(py, std::slice::from_ref(c))?;
    let out = PyDict::new(py);
    for (k, v) in arrays.iter() {
        out.set_item(k, v.get_item(0)?.call_method0("item")?)?;
    }
    Ok(out)
}

/// The history as one array per statistic over generations 0..=G.
fn history_dict<'py>(py: Python<'py>, history: &[GenerationStats]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let column =
        |f: &dyn Fn(&GenerationStats) -> f64| -> Vec<f64> { history.iter().map(f).collect() };
    d.set_item(
        "generation",
        PyArray1::from_vec(py, history.iter().map(|s| s.generation as i64).collect()),
    )?;
    d.set_item("best_J", PyArray1::from_vec(py, column(&|s| s.best_j)))?;
    d.set_item(
        "mean_feasible_J",
        PyArray1::from_vec(py, column(&|s| s.mean_feasible_j.unwrap_or(f64::NAN))),
    )?;
    d.set_item(
        "feasible",
        PyArray1::from_vec(py, history.iter().map(|s| s.feasible as i64).collect()),
    )?;
    d.set_item(
        "best_feasible",
        PyArray1::from_vec(py, history.iter().map(|s| s.best_feasible).collect()),
    )?;
    d.set_item(
        "evaluations",
        PyArray1::from_vec(py, history.iter().map(|s| s.evaluations as i64).collect()),
    )?;
    let genes: Vec<f64> = history
        .iter()
        .flat_map(|s| s.best_genome.iter().copied())
        .collect();
    d.set_item(
        "best_gains",
        PyArray1::from_vec(py, genes).reshape([history.len(), detune::eval::GENES])?,
    )?;
    d.set_item(
        "evaluate_s",
        PyArray1::from_vec(py, column(&|s| s.timing.evaluate_s)),
    )?;
    Ok(d)
}

/// Runs detune's DE on `scenario`; returns a dict that `detune.tune` wraps as a `TuneResult`.
#[pyfunction]
#[pyo3(signature = (scenario, *, pop = None, generations = None, f = None, cr = None, strategy = None, seed = None, init = None, baseline = true, stagnation = None, stagnation_tol = None, target_j = None, ensemble = None, ensemble_seed = None, ensemble_statistic = None, out_of_sample = None, backend = "auto", threads = None, checkpoint = None, callback = None))]
#[allow(
    clippy::too_many_arguments,
    reason = "the keyword arguments of the CLI's tune flags"
)]
pub(crate) fn tune_raw<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    pop: Option<i128>,
    generations: Option<i128>,
    f: Option<f64>,
    cr: Option<f64>,
    strategy: Option<String>,
    seed: Option<i128>,
    init: Option<String>,
    baseline: bool,
    stagnation: Option<i128>,
    stagnation_tol: Option<f64>,
    target_j: Option<f64>,
    ensemble: Option<&Bound<'py, PyAny>>,
    ensemble_seed: Option<i128>,
    ensemble_statistic: Option<String>,
    out_of_sample: Option<i128>,
    backend: &str,
    threads: Option<i128>,
    checkpoint: Option<PathBuf>,
    callback: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (pop, generations) = (
        count_or_none("pop", pop)?,
        count_or_none("generations", generations)?,
    );
    let (seed, ensemble_seed) = (
        seed_or_none("seed", seed)?,
        seed_or_none("ensemble_seed", ensemble_seed)?,
    );
    let stagnation = count_or_none("stagnation", stagnation)?;
    let out_of_sample = count_or_none("out_of_sample", out_of_sample)?;
    let threads = count_or_none("threads", threads)?;
    let flags = DeFlags {
        pop,
        generations,
        f,
        cr,
        strategy,
        seed,
        init,
        no_baseline: !baseline,
        stagnation,
        stagnation_tol,
        target_j,
    };
    let de = overlay_de(scenario.de.clone().unwrap_or_default(), &flags).map_err(to_py)?;
    let sea = EnsembleFlags {
        ensemble: None,
        ensemble_seed,
        ensemble_statistic,
        out_of_sample: None,
    };
    let ensemble = ensemble_argument(scenario, ensemble, sea)?;
    let callback = callback_argument(callback)?;
    let sc = &scenario.scenario;
    detune::experiment::ismc_bounds(&sc.spec.controller).map_err(to_py)?;
    let inputs = TuneInputs {
        scenario: sc.clone(),
        de,
        ensemble,
        backend: backend_argument(backend)?,
        threads: self::threads(threads).map_err(to_py)?,
    };
    if let Some(path) = &checkpoint {
        checkpoint_argument(path)?;
    }
    match (out_of_sample, &inputs.ensemble) {
        (Some(_), None) => {
            return Err(crate::errors::value_error(
                "out_of_sample",
                "scores a robust tune's gains on fresh seas: give ensemble= too",
            ))
        }
        (Some(m), Some(_)) if !(1..=4096).contains(&m) => {
            return Err(crate::errors::value_error(
                "out_of_sample",
                format!("{m} is not 1 to 4096 members"),
            ))
        }
        _ => {}
    }
    let inputs = &inputs;
    let seen = Mutex::new(Vec::new());
    let backend = Mutex::new(String::new());
    let started = Instant::now();
    let ran = run_keeping_partial(
        py,
        |reporter| {
            let mut evaluator = inputs.evaluator()?;
            *backend.lock().unwrap_or_else(|e| e.into_inner()) = evaluator.describe();
            // A checkpoint that exists is the run to continue; either way it is kept up to
            // date after every generation, as `tune`'s checkpoint.json is.
            let resume = match checkpoint.as_deref() {
                Some(path) if path.is_file() => Some(TuneState::load(path)?),
                _ => None,
            };
            let optimizer = start(inputs, &evaluator.describe(), resume)?;
            let mut observer = Forward {
                reporter,
                stop: false,
                seen: &seen,
            };
            let tuned = tune(
                inputs,
                optimizer,
                evaluator.as_mut(),
                &mut observer,
                checkpoint.as_deref(),
            )?;
            let reference = reference_runs(&inputs.scenario, &tuned.result.best_genome)?;
            // `detune tune --ensemble`'s last step, where asked: robust.json's object.
            let robust = match (out_of_sample, &inputs.ensemble) {
                (Some(members), Some(e)) => Some(robust_json(&compare_out_of_sample(
                    &inputs.scenario,
                    e,
                    &inputs.de,
                    &tuned.result.best_genome,
                    inputs.backend,
                    inputs.threads,
                    members,
                    &mut |_, _, parts| Ok(parts),
                    &|_| {},
                )?)?),
                _ => None,
            };
            Ok((tuned, reference, robust))
        },
        |py, stats| match &callback {
            Some(cb) => cb.call1((stats_dict(py, stats)?,))?.is_truthy(),
            None => Ok(false),
        },
    );
    let finished = |tuned: &Tuned, reference: &ReferenceRuns, robust: Option<&str>| {
        let r = &tuned.result;
        let outcome = Outcome {
            best_genome: &r.best_genome,
            tuned_j: r.best.j,
            history: &r.history,
            stop: r.stop.to_string(),
            generations: r.generations,
            evaluations: r.evaluations,
            backend: &tuned.backend,
            wall_s: tuned.wall_s,
            out_of_sample: robust,
        };
        result_dict(py, &outcome, reference)
    };
    match ran {
        Ok((tuned, reference, robust)) => finished(&tuned, &reference, robust.as_deref()),
        // Ctrl-C between generations stops the run there, with its result.
        Err((interrupt, Some((tuned, reference, robust)))) => {
            let partial = finished(&tuned, &reference, robust.as_deref())?;
            interrupt.value(py).setattr("report", partial)?;
            Err(interrupt)
        }
        // Ctrl-C abandons the generation in flight: the run so far is the last one heard of
        // (DE's selection never loses its best member, so that generation's best is the run's).
        Err((interrupt, None)) if interrupt.is_instance_of::<PyKeyboardInterrupt>(py) => {
            let history = seen.into_inner().unwrap_or_else(|e| e.into_inner());
            let Some(last) = history.last() else {
                return Err(interrupt);
            };
            let reference = reference_runs(&inputs.scenario, &last.best_genome).map_err(to_py)?;
            let backend = backend.into_inner().unwrap_or_else(|e| e.into_inner());
            let outcome = Outcome {
                best_genome: &last.best_genome,
                tuned_j: last.best_j,
                history: &history,
                stop: format!(
                    "interrupted: generation {} was abandoned",
                    last.generation + 1
                ),
                generations: last.generation,
                evaluations: last.evaluations,
                backend: &backend,
                wall_s: started.elapsed().as_secs_f64(),
                out_of_sample: None,
            };
            interrupt
                .value(py)
                .setattr("report", result_dict(py, &outcome, &reference)?)?;
            Err(interrupt)
        }
        Err((e, _)) => Err(e),
    }
}

/// A `checkpoint` keyword, checked before any generation runs: a file, or a new name in an
/// existing folder.
fn checkpoint_argument(path: &std::path::Path) -> PyResult<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if path.exists() && !path.is_file() {
        Err(crate::errors::value_error(
            "checkpoint",
            format!(
                "{} is not a file (give a file's path; it need not exist)",
                path.display()
            ),
        ))
    } else if !folder.is_dir() {
        Err(crate::errors::value_error(
            "checkpoint",
            format!(
                "{}: its folder {} does not exist",
                path.display(),
                folder.display()
            ),
        ))
    } else {
        Ok(())
    }
}

/// What a tune found, beside the reference runs of its best and the baseline gains.
struct Outcome<'a> {
    best_genome: &'a [f64],
    /// The best J as the tuning backend scored it (an ensemble statistic for a robust tune).
    tuned_j: f64,
    history: &'a [GenerationStats],
    stop: String,
    generations: usize,
    evaluations: u64,
    backend: &'a str,
    wall_s: f64,
    /// `robust.json`'s object, where the out-of-sample scoring ran.
    out_of_sample: Option<&'a str>,
}

/// The dict `detune.tune` wraps as a `TuneResult`.
fn result_dict<'py>(
    py: Python<'py>,
    r: &Outcome<'_>,
    reference: &ReferenceRuns,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("best_gains", PyArray1::from_slice(py, r.best_genome))?;
    out.set_item("J", reference.best.j)?;
    out.set_item("feasible", reference.best.feasible)?;
    out.set_item("best", summary_dict(py, &reference.best)?)?;
    out.set_item(
        "baseline_gains",
        PyArray1::from_slice(py, reference.baseline_gains.as_genome()),
    )?;
    out.set_item("baseline", summary_dict(py, &reference.baseline)?)?;
    out.set_item("tuned_J", r.tuned_j)?;
    out.set_item("history", history_dict(py, r.history)?)?;
    out.set_item("stop", &r.stop)?;
    out.set_item("generations", r.generations)?;
    out.set_item("evaluations", r.evaluations)?;
    out.set_item("backend", r.backend)?;
    out.set_item("wall_s", r.wall_s)?;
    let robust = match r.out_of_sample {
        Some(text) => Some(py.import("json")?.call_method1("loads", (text,))?),
        None => None,
    };
    out.set_item("out_of_sample", robust)?;
    Ok(out)
}
