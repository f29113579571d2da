//! The last step of a robust `tune` or `compare`: the tuned and the baseline gains scored on a
//! fresh ensemble of seas the tune never saw, written as `robust.json` and printed.

use std::path::Path;

use crate::app::cli::TuneArgs;
use crate::app::commands::print_stdout;
use crate::experiment::robust::{compare_out_of_sample, default_members, Place};
use crate::experiment::tune::TuneInputs;
use crate::numerics::error::Result;
use crate::numerics::fs::write_atomic;
use crate::report::tune::{robust_json, robust_table, write_robust_figure};

/// Scores `best_genome` out of sample when the tune was robust (nothing otherwise), into the
/// run folder `dir`, with each evaluator placed by `place`.
pub fn out_of_sample_report(
    args: &TuneArgs,
    inputs: &TuneInputs,
    best_genome: &[f64],
    dir: &Path,
    place: Place<'_>,
) -> Result<()> {
    let Some(e) = &inputs.ensemble else {
        return Ok(());
    };
    let members = args.sea.out_of_sample.unwrap_or_else(|| default_members(e));
    let comparison = compare_out_of_sample(
        &inputs.scenario,
        e,
        &inputs.de,
        best_genome,
        inputs.backend,
        inputs.threads,
        members,
        place,
        &|line| crate::numerics::say!("{line}"),
    )?;
    write_atomic(
        &dir.join("robust.json"),
        robust_json(&comparison)?.as_bytes(),
    )?;
    if !args.no_plots {
        write_robust_figure(dir, &inputs.scenario.spec.name, &comparison)?;
    }
    let text = robust_table(&comparison);
    if args.json {
        crate::numerics::say!("{}", text.trim_end_matches('\n'));
        Ok(())
    } else {
        print_stdout(&text)
    }
}
