//! `detune show`: a built-in ship or scenario as TOML, to copy and edit.

use super::print_stdout;
use crate::app::cli::{ShowArgs, ShowKind};
use crate::numerics::error::{Error, Result};

/// Runs `detune show`.
pub fn show_command(args: &ShowArgs) -> Result<()> {
    let text = match args.kind {
        ShowKind::Ship => {
            let ship = crate::model::ship::presets::preset(&args.name)?;
            toml::to_string(&ship).map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))?
        }
        ShowKind::Scenario => crate::scenario::ScenarioSpec::builtin(&args.name)?.to_toml()?,
    };
    print_stdout(&text)
}
