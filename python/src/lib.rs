//! The native module `detune._detune` behind the Python package `detune`: thin bindings over
//! detune's scenario, evaluator and experiment layers (the package's `__init__.py` adds the
//! result type and the optimiser adapters).

mod adapt;
mod blocking;
mod counts;
mod errors;
mod evaluator;
mod gains;
mod sampling;
mod scenario;
mod tune;

use pyo3::prelude::*;

#[pymodule]
fn _detune(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<evaluator::PyEvaluator>()?;
    m.add_function(wrap_pyfunction!(tune::tune_raw, m)?)?;
    m.add_function(wrap_pyfunction!(adapt::adapt, m)?)?;
    m.add_function(wrap_pyfunction!(adapt::voyages, m)?)?;
    m.add_function(wrap_pyfunction!(sampling::random_gains, m)?)?;
    m.add_function(wrap_pyfunction!(sampling::bench_gains, m)?)?;
    m.add("GENES", detune::eval::GENES)?;
    m.add(
        "BACKENDS",
        detune::eval::Backend::ALL.map(|b| b.name()).to_vec(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
