//! The experiment file: a scenario plus the optimiser's settings. A scenario file may carry a
//! `[de]` table; the scenario layer sets it apart unread and this layer parses it, so the
//! scenario knows nothing of the optimiser while the file format stays one TOML file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::de::DeSettings;
use crate::numerics::error::{Error, Result};
use crate::scenario::{load_scenario, ScenarioSpec};

/// The top-level tables of a scenario file that belong to the experiment, not the scenario.
const EXPERIMENT_TABLES: &[&str] = &["de"];

/// A scenario and the DE settings a file gives for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentSpec {
    /// The scenario (its `[ensemble]` table included).
    pub scenario: ScenarioSpec,
    /// The file's `[de]` table (absent: the defaults, overridden by flags).
    pub de: Option<DeSettings>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DeTable {
    de: DeSettings,
}

impl ExperimentSpec {
    /// Loads `--scenario`: a built-in name or a TOML file, with its `[de]` table if any.
    /// Returns the folder that relative ship paths are resolved against too.
    pub fn load(name_or_path: &str) -> Result<(Self, Option<PathBuf>)> {
        let (scenario, apart, base) = load_scenario(name_or_path, EXPERIMENT_TABLES)?;
        let de = match apart.get("de") {
            None => None,
            Some(_) => {
                let t: DeTable = apart.try_into().map_err(|e| Error::Parse {
                    path: Path::new(name_or_path).to_path_buf(),
                    message: format!("[de]: {e}"),
                })?;
                Some(t.de)
            }
        };
        Ok((ExperimentSpec { scenario, de }, base))
    }

    /// The file as TOML: the scenario, then the `[de]` table (round-trips through
    /// [`ExperimentSpec::load`]).
    pub fn to_toml(&self) -> Result<String> {
        let mut text = self.scenario.to_toml()?;
        if let Some(de) = &self.de {
            let table = toml::to_string(&DeTable { de: de.clone() })
                .map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))?;
            text.push('\n');
            text.push_str(&table);
        }
        Ok(text)
    }
}
