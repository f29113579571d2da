//! `detune.Scenario`: a validated scenario from a built-in name or a TOML file, with the
//! command line's overrides, and `simulate`, its one recorded run.

use std::path::PathBuf;

use detune::app::cli::{DeFlags, ScenarioArgs};
use detune::app::config::{experiment_or, overlay_de, DEFAULT_SCENARIO};
use detune::de::DeSettings;
use detune::experiment::spec::ExperimentSpec;
use detune::experiment::tune::reference_run;
use detune::model::control::Gains;
use detune::report::csv::trajectory_columns;
use detune::report::summary::RunSummary;
use detune::scenario::ensemble::EnsembleSpec;
use detune::scenario::voyages::VoyagesSpec;
use detune::scenario::Scenario;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::blocking::run_released;
use crate::errors::to_py;
use crate::gains::gains_rows;

/// A scenario: ship, sea, path, controller and cost, validated.
#[pyclass(module = "detune._detune", name = "Scenario", frozen)]
pub(crate) struct PyScenario {
    pub(crate) scenario: Scenario,
    /// The file's `[de]` table, if any: what `tune` starts from.
    pub(crate) de: Option<DeSettings>,
    /// The file's `[ensemble]` table, if any.
    pub(crate) ensemble: Option<EnsembleSpec>,
    /// The file's `[voyages]` table, if any: what `voyages` draws from.
    pub(crate) voyages: Option<VoyagesSpec>,
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (name_or_path = None, ship = None, duration = None, dt = None, rudder_weight = None))]
    fn new(
        name_or_path: Option<PathBuf>,
        ship: Option<PathBuf>,
        duration: Option<f64>,
        dt: Option<f64>,
        rudder_weight: Option<f64>,
    ) -> PyResult<Self> {
        let args = ScenarioArgs {
            scenario: Some(name_or_path.map_or(DEFAULT_SCENARIO.into(), |p| {
                p.to_string_lossy().into_owned()
            })),
            ship: ship.map(|s| s.to_string_lossy().into_owned()),
            duration,
            dt,
            rudder_weight,
        };
        let (scenario, tables) = experiment_or(&args, DEFAULT_SCENARIO).map_err(to_py)?;
        if let Some(de) = &tables.de {
            // The file's table with no flags on top: checked, and named as the file's fields.
            overlay_de(de.clone(), &DeFlags::default()).map_err(to_py)?;
        }
        Ok(PyScenario {
            scenario,
            de: tables.de,
            ensemble: tables.ensemble,
            voyages: tables.voyages,
        })
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.scenario.spec.name.clone()
    }

    /// The ship's name.
    #[getter]
    fn ship(&self) -> String {
        self.scenario.ship.name.clone()
    }

    /// Run length [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.scenario.run_length_s()
    }

    /// RK4 time step [s].
    #[getter]
    fn dt(&self) -> f64 {
        self.scenario.spec.simulation.dt_s
    }

    /// RK4 steps of one run.
    #[getter]
    fn steps(&self) -> usize {
        self.scenario.steps()
    }

    /// Propeller rate [rps] (the self-propulsion rate unless the file gives one).
    #[getter]
    fn propeller_rps(&self) -> f64 {
        self.scenario.propeller_rps
    }

    /// The hand-tuned baseline gains k0..k5.
    #[getter]
    fn baseline_gains<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.scenario.spec.controller.baseline_gains.as_genome())
    }

    /// Lower corner of the DE search box.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.scenario.spec.controller.lower)
    }

    /// Upper corner of the DE search box.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.scenario.spec.controller.upper)
    }

    /// The scenario as a TOML file (with the file's `[ensemble]`, `[de]` and `[voyages]`
    /// tables) that `Scenario(path)` reads back to the same scenario.
    fn to_toml(&self) -> PyResult<String> {
        let file = ExperimentSpec {
            voyages: self.voyages.clone(),
            ..ExperimentSpec::of(
                self.scenario.spec.clone(),
                self.ensemble.clone(),
                self.de.clone(),
            )
        };
        file.to_toml().map_err(to_py)
    }

    /// One closed-loop run of `gains` (default: the baseline) on the f64 reference.
    #[pyo3(signature = (gains = None))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        gains: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let gains = match gains {
            Some(g) => {
                let (rows, genomes) = gains_rows(g, "gains", true)?;
                debug_assert_eq!(rows, 1);
                Gains::from_genome(&genomes).ok_or_else(|| {
                    crate::errors::value_error("gains", "expected six gains k0..k5")
                })?
            }
            None => self.scenario.spec.controller.baseline_gains,
        };
        let sc = &self.scenario;
        let (summary, trajectory) = run_released(py, || {
            let (cost, trajectory) = reference_run(sc, &gains)?;
            let summary = RunSummary::new(sc, gains, cost, "cpu-f64").to_json()?;
            Ok((summary, trajectory))
        })?;
        let out = PyDict::new(py);
        let json = py.import("json")?;
        out.set_item("summary", json.call_method1("loads", (summary,))?)?;
        let columns = PyDict::new(py);
        for (name, values) in trajectory_columns(&trajectory) {
            columns.set_item(name, PyArray1::from_vec(py, values))?;
        }
        out.set_item("trajectory", columns)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, ship={:?}, duration={}, dt={})",
            self.scenario.spec.name,
            self.scenario.ship.name,
            self.scenario.run_length_s(),
            self.scenario.spec.simulation.dt_s
        )
    }
}
