//! `detune adapt --voyages N`: the four controllers over N drawn voyages, their statistics and
//! paired differences (docs/model.md §8.8); `detune adapt --resume DIR` finishes such a run.

use std::path::Path;

use super::print_stdout;
use crate::app::cli::{AdaptArgs, BackendChoice};
use crate::app::config::{default_run_dir, voyages_spec, FileTables};
use crate::app::run_folder::RunFolder;
pub use crate::app::voyages_folder::SailElsewhere;
use crate::app::voyages_folder::{sail, voyages_from, ResumedVoyages};
use crate::de::DeSettings;
use crate::eval::Backend;
use crate::experiment::adapt::AdaptSettings;
use crate::experiment::voyages::{VoyagesInputs, VoyagesReport};
use crate::numerics::error::Result;
use crate::report::plot::VOYAGES;
use crate::report::voyages::{voyages_json, voyages_table, write_voyages_figure};
use crate::scenario::Scenario;

/// Runs `count` voyages drawn around `sc` with the file's `[ensemble]` and `[voyages]` tables,
/// in this process or through `elsewhere`.
pub fn adapt_voyages(
    args: &AdaptArgs,
    sc: &Scenario,
    tables: FileTables,
    settings: &AdaptSettings,
    offline_de: &DeSettings,
    count: usize,
    elsewhere: Option<SailElsewhere<'_>>,
) -> Result<()> {
    let voyages = voyages_spec(tables.voyages, count, args.voyage_seed)?;
    let departure = tables.ensemble.unwrap_or_default();
    let fixed = match &args.fixed_from {
        Some(from) => {
            crate::app::fixed_gains::fixed_from(from, &voyages, &departure, settings, offline_de)?
        }
        None => Vec::new(),
    };
    let inputs = VoyagesInputs {
        voyages,
        departure,
        settings: settings.clone(),
        offline_de: offline_de.clone(),
        backend: Backend::from(args.backend.unwrap_or(BackendChoice::Cpu)),
        fixed,
        finished: Vec::new(),
    };
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir("adapt-voyages", &sc.spec.name, settings.de.seed));
    let plots = !args.no_plots;
    let (report, json) = sail(args.force, plots, sc, &inputs, &dir, None, elsewhere)?;
    print_report(args, &dir, sc, &report, json)
}

/// `adapt --resume DIR`: the voyages of the run in `dir` that did not finish, sailed and
/// reported with those that did (a run that finished them all is only reported again).
pub fn resume_voyages(
    args: &AdaptArgs,
    dir: &Path,
    elsewhere: Option<SailElsewhere<'_>>,
) -> Result<()> {
    let ResumedVoyages {
        scenario,
        inputs,
        resumed,
    } = voyages_from(
        dir,
        args.backend,
        args.threads,
        args.voyages,
        args.scenario.scenario.as_deref(),
    )?;
    let (count, left) = (inputs.voyages.count, inputs.to_sail().len());
    if left == 0 {
        crate::numerics::say!(
            "resume: all {count} voyages of {} finished, nothing to sail: their report",
            dir.display()
        );
    } else {
        let extended = match resumed.extended_from {
            Some(had) => format!(" (extended from {had})"),
            None => String::new(),
        };
        crate::numerics::say!(
            "resume: {} of {count} voyages{extended} of {} finished, {left} to sail",
            count - left,
            dir.display()
        );
        let (report, json) = sail(
            args.force,
            !args.no_plots,
            &scenario,
            &inputs,
            dir,
            Some(resumed),
            elsewhere,
        )?;
        return print_report(args, dir, &scenario, &report, json);
    }
    let report = inputs.finished_report(resumed.backend_was)?;
    // A folder from before the figure existed gets it; no other file is touched. One that
    // cannot take it (read-only, held by another process) is still reported.
    if !args.no_plots && !dir.join(format!("{VOYAGES}.png")).is_file() {
        let drawn = RunFolder::resume(dir)
            .and_then(|_held| write_voyages_figure(dir, &scenario.spec.name, &report));
        if let Err(e) = drawn {
            crate::numerics::say!("note: {VOYAGES}.png was not drawn: {e}");
        }
    }
    print_report(args, dir, &scenario, &report, voyages_json(&report)?)
}

/// Prints the report as JSON or as the table.
fn print_report(
    args: &AdaptArgs,
    dir: &Path,
    sc: &Scenario,
    report: &VoyagesReport,
    json: String,
) -> Result<()> {
    if args.json {
        return print_stdout(&(json + "\n"));
    }
    print_stdout(&voyages_table(dir, &sc.spec.name, report))
}
