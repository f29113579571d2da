//! `detune adapt --voyages N`: the four controllers over N drawn voyages, their statistics and
//! paired differences (docs/model.md §8.8).

use super::print_stdout;
use crate::app::cli::AdaptArgs;
use crate::app::config::{default_run_dir, FileTables};
use crate::app::run_folder::RunFolder;
use crate::de::DeSettings;
use crate::eval::Backend;
use crate::experiment::adapt::AdaptSettings;
use crate::experiment::voyages::run_voyages;
use crate::numerics::error::{Error, Result};
use crate::report::voyages::{voyages_table, write_voyages_files};
use crate::scenario::Scenario;

/// Runs `count` voyages drawn around `sc` with the file's `[ensemble]` and `[voyages]` tables.
pub fn adapt_voyages(
    args: &AdaptArgs,
    sc: &Scenario,
    tables: FileTables,
    settings: &AdaptSettings,
    offline_de: &DeSettings,
    count: usize,
) -> Result<()> {
    let mut voyages = tables.voyages.unwrap_or_default();
    voyages.count = count;
    if let Some(seed) = args.voyage_seed {
        voyages.seed = seed;
    }
    voyages.validate()?;
    let departure = tables.ensemble.unwrap_or_default();
    let fixed = match &args.fixed_from {
        Some(from) => {
            crate::app::fixed_gains::fixed_from(from, &voyages, &departure, settings, offline_de)?
        }
        None => Vec::new(),
    };
    // The backend opens (a GPU compiles its kernel for every voyage) before the run folder
    // exists, so a backend that cannot start leaves nothing behind.
    let horizons = Backend::from(args.backend).voyages(&voyages.draw(sc, &departure)?)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir("adapt-voyages", &sc.spec.name, settings.de.seed));
    let folder = RunFolder::create(&dir, args.force, false)?;
    crate::app::signals::install()?;
    eprintln!(
        "adapt: {count} voyages of {} (seed {}), each: departure and oracle tunes NP {} x G {}, \
         re-tunes every {} s over {} s NP {} x G {}, model mismatch {}",
        sc.spec.name,
        voyages.seed,
        offline_de.pop,
        offline_de.generations,
        settings.retune_every_s,
        settings.horizon_s,
        settings.de.pop,
        settings.de.generations,
        settings.model_mismatch
    );
    let report = match run_voyages(
        sc,
        &voyages,
        &departure,
        settings,
        offline_de,
        &horizons,
        &fixed,
        &|line| eprintln!("  {line}"),
    ) {
        Ok(report) => report,
        Err(Error::Cancelled) => {
            let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
            let removed = folder.discard()?;
            let left = if removed {
                "removed"
            } else {
                "kept: it holds files detune did not write"
            };
            return Err(Error::Interrupted {
                code,
                message: format!(
                    "interrupted ({name}) before any voyage finished: nothing to write, {} {left}",
                    dir.display()
                ),
            });
        }
        Err(e) => {
            // A failed run leaves no empty folder behind either; the error is what matters.
            let _ = folder.discard();
            return Err(e);
        }
    };
    let dir = folder.path();
    let json = write_voyages_files(dir, &report)?;
    if report.interrupted {
        let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
        return Err(Error::Interrupted {
            code,
            message: format!(
                "interrupted ({name}): {} of {count} voyages finished, written to {}",
                report.outcomes.len(),
                dir.display()
            ),
        });
    }
    if args.json {
        return print_stdout(&(json + "\n"));
    }
    print_stdout(&voyages_table(dir, &sc.spec.name, &report))
}
