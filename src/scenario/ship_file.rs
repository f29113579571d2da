//! Ship files: a `--ship` value resolved to a preset or read from a ship TOML file
//! (schema in `docs/ship-file.md`). The model layer holds the data and presets; reading files
//! is this layer's job.

use crate::model::ship::ShipParams;
use crate::numerics::error::{Error, Result};
use std::path::Path;

/// Resolves a `--ship` value: a preset name, or the path of a ship TOML file.
pub fn load_ship(name_or_path: &str, base_dir: Option<&Path>) -> Result<ShipParams> {
    if crate::model::ship::presets::PRESET_NAMES.contains(&name_or_path) {
        return crate::model::ship::presets::preset(name_or_path);
    }
    let looks_like_file = name_or_path.ends_with(".toml") || name_or_path.contains('/');
    if !looks_like_file {
        return Err(Error::unknown(
            "ship preset",
            name_or_path,
            crate::model::ship::presets::PRESET_NAMES,
        ));
    }
    let path = match base_dir {
        Some(dir) if Path::new(name_or_path).is_relative() => dir.join(name_or_path),
        _ => Path::new(name_or_path).to_path_buf(),
    };
    read_ship_file(&path)
}

/// Reads and checks the ship TOML file at `path` (a user's file, or a run folder's copy).
pub fn read_ship_file(path: &Path) -> Result<ShipParams> {
    let text = crate::numerics::fs::read_input(path)?;
    let ship: ShipParams = toml::from_str(&text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    ship.validate()?;
    Ok(ship)
}
