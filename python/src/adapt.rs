//! `detune.adapt` and `detune.voyages`: online re-tuning along a voyage against the three fixed
//! controllers, and the same over drawn voyages with paired statistics, with the command
//! line's options and its results (`adapt --json`, `adapt --voyages N --json`).

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::Mutex;

use detune::app::cli::DeFlags;
use detune::app::config::{voyages_spec, RetuneChoices};
use detune::app::fixed_gains::fixed_from;
use detune::experiment::adapt::{
    compare_adaptive, AdaptComparison, FixedGains, RetuneRecord, Watch,
};
use detune::experiment::voyages::finished::resumed_backend;
use detune::experiment::voyages::{sail_inputs, VoyageOutcome, VoyagesInputs, VoyagesRecord};
use detune::model::control::Gains;
use detune::numerics::fs::read_input;
use detune::report::adapt::adapt_summary_json;
use detune::report::csv::trajectory_columns;
use detune::report::voyages::voyages_json;
use numpy::PyArray1;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::blocking::{callback_argument, run_keeping_partial, tell, Reporter};
use crate::counts::{self, count_or_none, seed_or_none};
use crate::errors::value_error;
use crate::evaluator::backend_argument;
use crate::gains::gains_rows;
use crate::scenario::PyScenario;

/// The re-tuning keywords, each `None` for the command line's default.
#[allow(
    clippy::too_many_arguments,
    reason = "the keyword arguments of the CLI's adapt flags"
)]
fn choices(
    retune_every: Option<f64>,
    horizon: Option<f64>,
    pop: Option<i128>,
    generations: Option<i128>,
    seed: Option<i128>,
    model_mismatch: Option<f64>,
    bumpless: bool,
    anchor_departure: bool,
    offline_generations: Option<i128>,
    threads: Option<i128>,
) -> PyResult<RetuneChoices> {
    Ok(RetuneChoices {
        anchor_departure,
        retune_every,
        horizon,
        de: DeFlags {
            pop: count_or_none("pop", pop)?,
            generations: count_or_none("generations", generations)?,
            seed: seed_or_none("seed", seed)?,
            ..DeFlags::default()
        },
        model_mismatch,
        threads: count_or_none("threads", threads)?,
        bumpless,
        offline_generations: count_or_none("offline_generations", offline_generations)?,
    })
}

/// Warns, as the command line notes, that the scenario file's `[de]` table is tune's and not
/// read here (a warning, not an error: the same file serves `tune`).
fn warn_unread_de(py: Python<'_>, scenario: &PyScenario) -> PyResult<()> {
    if scenario.de.is_none() {
        return Ok(());
    }
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    PyErr::warn(
        py,
        &category,
        c"the scenario file's [de] table is tune's and adapt does not read it: the re-tunes take pop, generations and seed, the departure and oracle tunes NP 60 x offline_generations",
        1,
    )
}

/// The work's side of a callback: `Break` when the caller asked to stop.
fn heard<M>(reporter: &Reporter<M>, news: M) -> ControlFlow<()> {
    if reporter.report(news) {
        ControlFlow::Break(())
    } else {
        ControlFlow::Continue(())
    }
}

/// A gain vector given as a keyword, checked, or `None`.
fn gains_argument(gains: Option<&Bound<'_, PyAny>>, argument: &str) -> PyResult<Option<Gains>> {
    gains
        .map(|g| {
            let (_, genes) = gains_rows(g, argument, true)?;
            Gains::from_genome(&genes)
                .ok_or_else(|| crate::errors::value_error(argument, "expected six gains k0..k5"))
        })
        .transpose()
}

/// Re-tunes the scenario's voyage online and compares it with the baseline, departure-tuned
/// and oracle gains; returns `{"summary": ..., "trajectories": {...}}`. `callback` hears of
/// every re-tune (as `summary["retunes"]` lists them); a truthy answer ends the voyage at the
/// next re-tune. Ctrl-C in the re-tunes raises `KeyboardInterrupt` with the voyage so far as
/// `report`; in the fixed tunes, with `fixed_gains`, the keywords that give the gains of the
/// tunes that had ended.
#[pyfunction]
#[pyo3(signature = (scenario, *, retune_every = None, horizon = None, pop = None, generations = None, seed = None, model_mismatch = None, bumpless = true, anchor_departure = true, departure_gains = None, offline_gains = None, offline_generations = None, backend = "cpu", threads = None, callback = None))]
#[allow(
    clippy::too_many_arguments,
    reason = "the keyword arguments of the CLI's adapt flags"
)]
pub(crate) fn adapt<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    retune_every: Option<f64>,
    horizon: Option<f64>,
    pop: Option<i128>,
    generations: Option<i128>,
    seed: Option<i128>,
    model_mismatch: Option<f64>,
    bumpless: bool,
    anchor_departure: bool,
    departure_gains: Option<&Bound<'py, PyAny>>,
    offline_gains: Option<&Bound<'py, PyAny>>,
    offline_generations: Option<i128>,
    backend: &str,
    threads: Option<i128>,
    callback: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    warn_unread_de(py, scenario)?;
    let sc = &scenario.scenario;
    let (settings, offline_de) = choices(
        retune_every,
        horizon,
        pop,
        generations,
        seed,
        model_mismatch,
        bumpless,
        anchor_departure,
        offline_generations,
        threads,
    )?
    .settle(sc)
    .map_err(crate::errors::to_py)?;
    let fixed = FixedGains {
        departure: gains_argument(departure_gains, "departure_gains")?,
        oracle: gains_argument(offline_gains, "offline_gains")?,
    };
    let backend = backend_argument(backend)?;
    let callback = callback_argument(callback)?;
    let settings = &settings;
    let known = Mutex::new(fixed);
    let known = &known;
    let ran = run_keeping_partial(
        py,
        move |reporter: Reporter<RetuneRecord>| {
            let mut horizon = backend.horizon(sc, settings.threads)?;
            let watch = Watch {
                tuned: &|now| *known.lock().unwrap_or_else(|e| e.into_inner()) = *now,
                ..Watch::QUIET
            };
            let c = compare_adaptive(
                sc,
                settings,
                &mut *horizon,
                fixed,
                &offline_de,
                watch,
                |r| heard(&reporter, r.clone()),
            )?;
            Ok((adapt_summary_json(sc, settings, &c)?, c))
        },
        |py, record| tell(py, callback.as_ref(), record),
    );
    match ran {
        Ok((summary, comparison)) => adapt_result(py, &summary, &comparison),
        // Ctrl-C during the re-tunes ends the adaptive voyage there (the fixed controllers
        // still sail the whole voyage), and what it gives goes with the interrupt.
        Err((interrupt, Some((summary, comparison)))) => {
            let partial = adapt_result(py, &summary, &comparison)?;
            interrupt.value(py).setattr("report", partial)?;
            Err(interrupt)
        }
        // Ctrl-C in the fixed tunes: the gains of those that had ended go with the interrupt,
        // as the keywords that give them next time (`adapt(scenario, **e.fixed_gains)`).
        Err((interrupt, None)) if interrupt.is_instance_of::<PyKeyboardInterrupt>(py) => {
            let ended = known
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .added_since(&fixed);
            let tuned = PyDict::new(py);
            for (keyword, g) in [
                ("departure_gains", ended.departure),
                ("offline_gains", ended.oracle),
            ] {
                if let Some(g) = g {
                    tuned.set_item(keyword, PyArray1::from_slice(py, g.as_genome()))?;
                }
            }
            interrupt.value(py).setattr("fixed_gains", tuned)?;
            Err(interrupt)
        }
        Err((e, None)) => Err(e),
    }
}

/// `adapt`'s dict: the summary and the four trajectories.
fn adapt_result<'py>(
    py: Python<'py>,
    summary: &str,
    comparison: &AdaptComparison,
) -> PyResult<Bound<'py, PyAny>> {
    let out = PyDict::new(py);
    let json = py.import("json")?;
    out.set_item("summary", json.call_method1("loads", (summary,))?)?;
    let trajectories = PyDict::new(py);
    for (name, trajectory) in [
        ("adaptive", &comparison.adaptive.trajectory),
        ("baseline", &comparison.baseline_trajectory),
        ("departure", &comparison.departure_trajectory),
        ("oracle", &comparison.oracle_trajectory),
    ] {
        let columns = PyDict::new(py);
        for (column, values) in trajectory_columns(trajectory) {
            columns.set_item(column, PyArray1::from_vec(py, values))?;
        }
        trajectories.set_item(name, columns)?;
    }
    out.set_item("trajectories", trajectories)?;
    Ok(out.into_any())
}

/// The four controllers over `count` voyages drawn around the scenario (its file's
/// `[ensemble]` and `[voyages]` tables, or the defaults); returns the report `voyages.json`
/// holds. `callback` hears of every voyage as it finishes (as the report's `outcomes` list
/// them); a truthy answer keeps the voyages not started in port and ends those sailing at
/// their next re-tune, and the report holds those finished (`interrupted`). `finished`, a report
/// of an earlier call (or the path of a `voyages.json`) with the same settings and at most
/// `count` voyages, continues that run: its voyages are kept and only the others sail, so a
/// stopped run is finished, or a finished one extended, with the report of one straight run.
#[pyfunction]
#[pyo3(signature = (scenario, count, *, voyage_seed = None, retune_every = None, horizon = None, pop = None, generations = None, seed = None, model_mismatch = None, bumpless = true, anchor_departure = true, offline_generations = None, fixed_from = None, finished = None, backend = "cpu", threads = None, callback = None))]
#[allow(
    clippy::too_many_arguments,
    reason = "the keyword arguments of the CLI's adapt --voyages flags"
)]
pub(crate) fn voyages<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    count: i128,
    voyage_seed: Option<i128>,
    retune_every: Option<f64>,
    horizon: Option<f64>,
    pop: Option<i128>,
    generations: Option<i128>,
    seed: Option<i128>,
    model_mismatch: Option<f64>,
    bumpless: bool,
    anchor_departure: bool,
    offline_generations: Option<i128>,
    fixed_from: Option<PathBuf>,
    finished: Option<&Bound<'py, PyAny>>,
    backend: &str,
    threads: Option<i128>,
    callback: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    warn_unread_de(py, scenario)?;
    let sc = &scenario.scenario;
    let to_py = crate::errors::to_py;
    let (settings, offline_de) = choices(
        retune_every,
        horizon,
        pop,
        generations,
        seed,
        model_mismatch,
        bumpless,
        anchor_departure,
        offline_generations,
        threads,
    )?
    .settle(sc)
    .map_err(to_py)?;
    let (count, voyage_seed) = (
        counts::count("count", count)?,
        seed_or_none("voyage_seed", voyage_seed)?,
    );
    let voyages = voyages_spec(scenario.voyages.clone(), count, voyage_seed).map_err(to_py)?;
    let departure = scenario.ensemble.clone().unwrap_or_default();
    let fixed = match &fixed_from {
        Some(dir) => {
            self::fixed_from(dir, &voyages, &departure, &settings, &offline_de).map_err(to_py)?
        }
        None => Vec::new(),
    };
    let inputs = VoyagesInputs {
        voyages,
        departure,
        settings,
        offline_de,
        backend: backend_argument(backend)?,
        fixed,
        finished: Vec::new(),
    };
    let (inputs, backend_was) = match finished_argument(py, finished)? {
        Some(was) => {
            let backend_was = was.backend.clone();
            let inputs = inputs
                .continuing(was)
                .map_err(|why| value_error("finished", why))?;
            (inputs, Some(backend_was))
        }
        None => (inputs, None),
    };
    let callback = callback_argument(callback)?;
    let sailed = run_keeping_partial(
        py,
        |reporter: Reporter<VoyageOutcome>| {
            let mut report = match &backend_was {
                Some(was) if inputs.to_sail().is_empty() => inputs.finished_report(was.clone())?,
                _ => {
                    let horizons = inputs
                        .backend
                        .voyages(&inputs.left_to_sail(sc)?, inputs.settings.de.pop)?;
                    // The voyages finish on threads of their own; each waits for its own answer.
                    let reporter = Mutex::new(reporter);
                    sail_inputs(sc, &inputs, &horizons, &|o| {
                        heard(
                            &reporter.lock().unwrap_or_else(|e| e.into_inner()),
                            o.clone(),
                        )
                    })?
                }
            };
            if let Some(was) = &backend_was {
                report.record.backend = resumed_backend(was, report.record.backend);
            }
            voyages_json(&report)
        },
        |py, outcome| tell(py, callback.as_ref(), outcome),
    );
    let loads = |text: String| py.import("json")?.call_method1("loads", (text,));
    match sailed {
        Ok(report) => loads(report),
        // Ctrl-C drops the voyages sailing; those that had finished go with the interrupt, for
        // `finished=` to continue from.
        Err((interrupt, Some(partial))) => {
            interrupt.value(py).setattr("report", loads(partial)?)?;
            Err(interrupt)
        }
        Err((e, None)) => Err(e),
    }
}

/// The report a `finished` keyword gives: a dict as `voyages` returns it, or the path of a
/// `voyages.json` (an `adapt --voyages` run folder's report).
fn finished_argument(
    py: Python<'_>,
    finished: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<VoyagesRecord>> {
    let Some(given) = finished else {
        return Ok(None);
    };
    let text: String = if given.is_instance_of::<PyDict>() {
        py.import("json")?
            .call_method1("dumps", (given,))
            .and_then(|t| t.extract())
            .map_err(|e| {
                value_error(
                    "finished",
                    format!("a report as voyages() returns it, in JSON's types ({e})"),
                )
            })?
    } else if let Ok(path) = given.extract::<PathBuf>() {
        read_input(&path).map_err(|e| match e {
            e if e.is_usage() => value_error("finished", e),
            e => crate::errors::to_py(e),
        })?
    } else {
        return Err(value_error(
            "finished",
            "a report as voyages() returns it, or the path of a voyages.json",
        ));
    };
    VoyagesRecord::parse(&text, "report")
        .map(Some)
        .map_err(|why| value_error("finished", why))
}
