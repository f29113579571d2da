//! `detune adapt --voyages N`: the four controllers over N drawn voyages, their statistics and
//! paired differences (docs/model.md §8.8).

use std::path::Path;

use super::print_stdout;
use crate::app::cli::AdaptArgs;
use crate::app::config::{default_run_dir, voyages_spec, FileTables};
use crate::app::run_folder::RunFolder;
use crate::de::DeSettings;
use crate::eval::Backend;
use crate::experiment::adapt::AdaptSettings;
use crate::experiment::spec::ExperimentSpec;
use crate::experiment::voyages::{logging, run_voyages, VoyagesInputs, VoyagesReport};
use crate::numerics::error::{Error, Result};
use crate::report::voyages::{voyages_table, write_voyages_files};
use crate::scenario::Scenario;

/// Sails a run's voyages somewhere other than in this process (over the ranks of an MPI job),
/// given the scenario, the inputs and the run folder.
pub type SailElsewhere<'a> =
    &'a mut dyn FnMut(&Scenario, &VoyagesInputs, &Path) -> Result<VoyagesReport>;

/// Where the voyages sail: in this process on these horizons, or elsewhere.
enum Place<'a> {
    Here(crate::eval::VoyageHorizons),
    Elsewhere(SailElsewhere<'a>),
}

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
        backend: Backend::from(args.backend),
        fixed,
    };
    // The backend opens (a GPU compiles its kernel for every voyage) before the run folder
    // exists, so a backend that cannot start leaves nothing behind.
    let place = match elsewhere {
        None => Place::Here(
            inputs
                .backend
                .voyages(&inputs.voyages.draw(sc, &inputs.departure)?)?,
        ),
        Some(sail) => Place::Elsewhere(sail),
    };
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir("adapt-voyages", &sc.spec.name, settings.de.seed));
    let folder = RunFolder::create(&dir, args.force, false)?;
    crate::app::signals::install()?;
    eprintln!(
        "adapt: {count} voyages of {} (seed {}), each: departure and oracle tunes NP {} x G {}, \
         re-tunes every {} s over {} s NP {} x G {}, model mismatch {}, {}",
        sc.spec.name,
        inputs.voyages.seed,
        offline_de.pop,
        offline_de.generations,
        settings.retune_every_s,
        settings.horizon_s,
        settings.de.pop,
        settings.de.generations,
        settings.model_mismatch,
        settings.switching_in_words()
    );
    let sailed = match place {
        Place::Elsewhere(sail) => sail(sc, &inputs, folder.path()),
        Place::Here(horizons) => run_voyages(
            sc,
            &inputs.voyages,
            &inputs.departure,
            settings,
            offline_de,
            &horizons,
            &inputs.fixed,
            &logging(&|line| eprintln!("  {line}")),
        ),
    };
    let report = match sailed {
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
    // The voyages' own tables with it, so `--scenario DIR/config.toml --voyages N` sails them again.
    let experiment = ExperimentSpec {
        scenario: sc.spec.clone(),
        ensemble: Some(inputs.departure.clone()),
        de: None,
        voyages: Some(inputs.voyages.clone()),
    };
    crate::app::resume::keep_experiment(dir, sc, experiment, true)?;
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
