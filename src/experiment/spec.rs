//! The experiment file: a scenario plus what an experiment does with it — the optimiser's
//! settings (`[de]`) and the ensemble of seas of a robust tune (`[ensemble]`). The scenario
//! layer sets those tables apart unread and this layer parses them, so a scenario knows
//! neither while the file format stays one TOML file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::de::DeSettings;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::voyages::VoyagesSpec;
use crate::scenario::{load_scenario, ScenarioSpec};

/// The top-level tables of a scenario file that belong to the experiment, not the scenario.
const EXPERIMENT_TABLES: &[&str] = &["ensemble", "de", "voyages"];

/// A scenario and the DE settings and ensemble a file gives for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentSpec {
    /// The scenario.
    pub scenario: ScenarioSpec,
    /// The file's `[ensemble]` table: the seas of a robust tune (absent or 0 members: tune on
    /// the scenario's own sea).
    pub ensemble: Option<EnsembleSpec>,
    /// The file's `[de]` table (absent: the defaults, overridden by flags).
    pub de: Option<DeSettings>,
    /// The file's `[voyages]` table: how the sea changes along `adapt --voyages`' voyages
    /// (absent: the defaults).
    pub voyages: Option<VoyagesSpec>,
}

/// The experiment's tables, in the order files have always had them.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Tables {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ensemble: Option<EnsembleSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    de: Option<DeSettings>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    voyages: Option<VoyagesSpec>,
}

impl ExperimentSpec {
    /// A scenario with an ensemble and DE settings, and no `[voyages]` table.
    pub fn of(
        scenario: ScenarioSpec,
        ensemble: Option<EnsembleSpec>,
        de: Option<DeSettings>,
    ) -> Self {
        ExperimentSpec {
            scenario,
            ensemble,
            de,
            voyages: None,
        }
    }

    /// Loads `--scenario`: a built-in name or a TOML file, with its `[ensemble]` and `[de]`
    /// tables if any (the ensemble checked). Returns the folder that relative ship paths are
    /// resolved against too.
    pub fn load(name_or_path: &str) -> Result<(Self, Option<PathBuf>)> {
        let (scenario, apart, base) = load_scenario(name_or_path, EXPERIMENT_TABLES)?;
        let tables: Tables = apart.try_into().map_err(|e| Error::Parse {
            path: Path::new(name_or_path).to_path_buf(),
            message: format!("[ensemble], [de] or [voyages]: {e}"),
        })?;
        if let Some(e) = &tables.ensemble {
            e.validate()?;
        }
        let file = ExperimentSpec {
            scenario,
            ensemble: tables.ensemble,
            de: tables.de,
            voyages: tables.voyages,
        };
        Ok((file, base))
    }

    /// The file as TOML: the scenario, then `[ensemble]`, `[de]` and `[voyages]` (round-trips through
    /// [`ExperimentSpec::load`]).
    pub fn to_toml(&self) -> Result<String> {
        let mut text = self.scenario.to_toml()?;
        let tables = Tables {
            ensemble: self.ensemble.clone(),
            de: self.de.clone(),
            voyages: self.voyages.clone(),
        };
        let tables = toml::to_string(&tables)
            .map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))?;
        if !tables.is_empty() {
            text.push('\n');
            text.push_str(&tables);
        }
        Ok(text)
    }
}
