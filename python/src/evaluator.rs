//! `detune.Evaluator`: detune's batch evaluator over a scenario or an ensemble of seas, as a
//! function from an `(N, 6)` array of gains to numpy arrays of the results.

use std::str::FromStr;
use std::sync::{Mutex, TryLockError};
use std::time::Instant;

use detune::app::config::{ensemble_spec, threads};
use detune::eval::backend::check_values;
use detune::eval::{check_batch, check_results, Backend, Counted, EnsembleEvaluator, Evaluator};
use detune::model::cost::CostSummary;
use detune::scenario::ensemble::EnsembleSpec;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde_json::Value;

use crate::blocking::run_released;
use crate::counts::count_or_none;
use crate::errors::to_py;
use crate::gains::gains_rows;
use crate::scenario::PyScenario;

/// The backend behind an evaluator: the scenario's own sea, or the members of an ensemble
/// with their results kept beside the aggregate.
enum Inner {
    Plain(Box<dyn Evaluator>),
    Ensemble(EnsembleEvaluator),
}

/// A batch evaluator kept across calls (its thread pool, its compiled GPU kernel).
#[pyclass(module = "detune._detune", name = "Evaluator", frozen)]
pub(crate) struct PyEvaluator {
    inner: Mutex<Inner>,
    backend: String,
    members: usize,
    evaluations: Mutex<u64>,
    last_batch_s: Mutex<f64>,
}

/// The ensemble named by the `ensemble` argument: a member count over the scenario file's
/// `[ensemble]` distributions (or the defaults), or a table of `[ensemble]` fields.
pub(crate) fn ensemble_argument(
    scenario: &PyScenario,
    ensemble: Option<&Bound<'_, PyAny>>,
    flags: detune::app::cli::EnsembleFlags,
) -> PyResult<Option<EnsembleSpec>> {
    let mut flags = flags;
    let mut file = scenario.ensemble.clone();
    match ensemble {
        None => {}
        Some(e) if e.is_instance_of::<pyo3::types::PyBool>() => {
            return Err(crate::errors::value_error(
                "ensemble",
                "expected a member count or a dict of [ensemble] fields, not a bool",
            ))
        }
        Some(e) => {
            if let Ok(n) = e.extract::<i64>() {
                let n = usize::try_from(n).map_err(|_| {
                    crate::errors::value_error("ensemble", format!("{n} is not 1 to 4096 members"))
                })?;
                flags.ensemble = Some(n);
            } else if e.is_instance_of::<PyDict>() {
                let text: String = e
                    .py()
                    .import("json")?
                    .call_method1("dumps", (e,))?
                    .extract()?;
                let table: toml::Value = serde_json::from_str(&text).map_err(|err| {
                    crate::errors::value_error("ensemble", format!("cannot read the dict: {err}"))
                })?;
                let spec: EnsembleSpec = table.try_into().map_err(|err| {
                    crate::errors::value_error("ensemble", format!("[ensemble] table: {err}"))
                })?;
                if spec.members == 0 {
                    return Err(crate::errors::value_error(
                        "ensemble",
                        "the table's members = 0: give 1 to 4096 members",
                    ));
                }
                file = Some(spec);
            } else {
                return Err(crate::errors::value_error(
                    "ensemble",
                    "expected a member count or a dict of [ensemble] fields",
                ));
            }
        }
    }
    ensemble_spec(file, &flags).map_err(to_py)
}

/// The backend named by the `backend` argument.
pub(crate) fn backend_argument(backend: &str) -> PyResult<Backend> {
    Backend::from_str(backend).map_err(to_py)
}

#[pymethods]
impl PyEvaluator {
    #[new]
    #[pyo3(signature = (scenario, backend = "auto", threads = None, ensemble = None))]
    fn new(
        py: Python<'_>,
        scenario: &PyScenario,
        backend: &str,
        threads: Option<i128>,
        ensemble: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let kind = backend_argument(backend)?;
        let threads = self::threads(count_or_none("threads", threads)?).map_err(to_py)?;
        let spec = ensemble_argument(scenario, ensemble, Default::default())?;
        let sc = &scenario.scenario;
        let inner = run_released(py, || match &spec {
            Some(e) => Ok(Inner::Ensemble(kind.ensemble(sc, e, threads)?)),
            None => Ok(Inner::Plain(kind.batch(sc, threads)?)),
        })?;
        let (backend, members) = match &inner {
            Inner::Plain(e) => (e.describe(), 1),
            Inner::Ensemble(e) => (e.describe(), spec.as_ref().map_or(1, |s| s.members)),
        };
        Ok(PyEvaluator {
            inner: Mutex::new(inner),
            backend,
            members,
            evaluations: Mutex::new(0),
            last_batch_s: Mutex::new(0.0),
        })
    }

    /// The backend and device, as reports name it (e.g. `cpu-f64 (2 threads)`).
    #[getter]
    fn backend(&self) -> String {
        self.backend.clone()
    }

    /// Seas each candidate is scored over (1 without an ensemble).
    #[getter]
    fn members(&self) -> usize {
        self.members
    }

    /// Candidates scored so far.
    #[getter]
    fn evaluations(&self) -> u64 {
        *self.evaluations.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Seconds the backend spent on the last batch (inside detune, without the conversions to
    /// and from numpy): what `evaluate`'s own overhead is measured against.
    #[getter]
    fn last_batch_s(&self) -> f64 {
        *self.last_batch_s.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Scores every row of `gains` (shape `(N, 6)`, or `(6,)` for one row).
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (rows, genomes) = gains_rows(gains, "gains", false)?;
        for (r, row) in genomes.chunks_exact(detune::eval::GENES).enumerate() {
            check_values(&self.backend, &format!("gains[{r}]"), row).map_err(to_py)?;
        }
        let mut inner = match self.inner.try_lock() {
            Ok(guard) => guard,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => {
                return Err(PyRuntimeError::new_err(
                    "this Evaluator is busy in another thread: give each thread its own",
                ))
            }
        };
        let inner = &mut *inner;
        let (results, members, seconds) = run_released(py, move || {
            let started = Instant::now();
            let (results, members) = match inner {
                Inner::Plain(e) => (Counted::new(e.as_mut()).evaluate(&genomes)?, None),
                Inner::Ensemble(e) => {
                    check_batch(detune::eval::GENES, &genomes)?;
                    let (aggregate, members) = e.evaluate_with_members(&genomes)?;
                    check_results(&e.describe(), &aggregate)?;
                    (aggregate, Some(members))
                }
            };
            Ok((results, members, started.elapsed().as_secs_f64()))
        })?;
        *self.evaluations.lock().unwrap_or_else(|p| p.into_inner()) += rows as u64;
        *self.last_batch_s.lock().unwrap_or_else(|p| p.into_inner()) = seconds;
        let out = result_arrays(py, &results)?;
        if let Some(members) = members {
            let j: Vec<Vec<f64>> = members
                .iter()
                .map(|m| m.iter().map(|c| c.j).collect())
                .collect();
            let feasible: Vec<Vec<bool>> = members
                .iter()
                .map(|m| m.iter().map(|c| c.feasible).collect())
                .collect();
            out.set_item("member_J", array2(py, &j, rows)?)?;
            out.set_item("member_feasible", array2(py, &feasible, rows)?)?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "Evaluator(backend={:?}, members={})",
            self.backend, self.members
        )
    }
}

/// A `(members, rows)` array (a zero-row batch keeps its shape).
fn array2<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    values: &[Vec<T>],
    rows: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let flat: Vec<T> = values.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([values.len(), rows])
}

/// One numpy array per key of a run's JSON summary (`detune simulate --json`), `terms`
/// flattened as `terms_<name>`, an absent metric as NaN, and `settled` beside them: the keys
/// follow the summary's serialisation, so the two faces cannot drift apart.
pub(crate) fn result_arrays<'py>(
    py: Python<'py>,
    results: &[CostSummary],
) -> PyResult<Bound<'py, PyDict>> {
    let encode = |c: &CostSummary| {
        serde_json::to_value(c).map_err(|e| PyRuntimeError::new_err(format!("{e}")))
    };
    let rows: Vec<Vec<(String, Value)>> = results
        .iter()
        .map(|c| encode(c).map(flatten))
        .collect::<PyResult<_>>()?;
    let template = flatten(encode(&CostSummary::default())?);
    let out = PyDict::new(py);
    for (column, (key, example)) in template.iter().enumerate() {
        let cells = rows.iter().map(|r| &r[column].1);
        match example {
            Value::Bool(_) => {
                let v: Vec<bool> = cells.map(|c| c.as_bool().unwrap_or(false)).collect();
                out.set_item(key, PyArray1::from_vec(py, v))?;
            }
            Value::Number(n) if n.is_u64() || n.is_i64() => {
                let v: Vec<i64> = cells.map(|c| c.as_i64().unwrap_or(-1)).collect();
                out.set_item(key, PyArray1::from_vec(py, v))?;
            }
            _ => {
                let v: Vec<f64> = cells.map(|c| c.as_f64().unwrap_or(f64::NAN)).collect();
                out.set_item(key, PyArray1::from_vec(py, v))?;
            }
        }
    }
    let settled: Vec<bool> = results
        .iter()
        .map(|c| c.settling_time_s.is_some())
        .collect();
    out.set_item("settled", PyArray1::from_vec(py, settled))?;
    Ok(out)
}

/// A summary's fields in order, nested objects as `<outer>_<inner>`.
fn flatten(value: Value) -> Vec<(String, Value)> {
    let Value::Object(map) = value else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(map.len() + 4);
    for (key, v) in map {
        match v {
            Value::Object(inner) => {
                out.extend(inner.into_iter().map(|(k, v)| (format!("{key}_{k}"), v)));
            }
            v => out.push((key, v)),
        }
    }
    out
}
