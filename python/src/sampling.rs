//! Gain vectors drawn as detune draws them: DE's random start, and the batch `detune bench`
//! times (so a Python benchmark scores the very same candidates).

use detune::de::MAX_POP;
use detune::experiment::bench::{random_batch, row_batch};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::counts::{self, count};
use crate::scenario::PyScenario;

/// `count`, the rows asked for as `argument`, checked against DE's population ceiling: more
/// would be an allocation the process cannot survive rather than an error.
fn row_count(argument: &str, count: usize) -> PyResult<usize> {
    if count > MAX_POP {
        return Err(PyValueError::new_err(format!(
            "{argument} = {count} is out of range: allowed 0 to {MAX_POP} rows (DE's largest \
             population)"
        )));
    }
    Ok(count)
}

fn rows<'py>(py: Python<'py>, genes: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = genes.len() / detune::eval::GENES;
    PyArray1::from_vec(py, genes).reshape([n, detune::eval::GENES])
}

/// `n` gain vectors uniform in the scenario's search box, k3 <= k4 repaired by swapping, from
/// detune's seeded generator (ChaCha8): DE's random initial population's distribution.
#[pyfunction]
#[pyo3(signature = (scenario, n, seed = 0))]
pub(crate) fn random_gains<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    n: i128,
    seed: i128,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = row_count("n", count("n", n)?)?;
    rows(
        py,
        random_batch(&scenario.scenario, n, counts::seed("seed", seed)?),
    )
}

/// The `(pop, 6)` batch `detune bench` times in its row of NP `pop`.
#[pyfunction]
pub(crate) fn bench_gains<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    pop: i128,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pop = row_count("pop", count("pop", pop)?)?;
    rows(py, row_batch(&scenario.scenario, pop))
}
