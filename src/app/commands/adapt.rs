//! `detune adapt`: online re-tuning along a voyage, against the fixed baseline, gains tuned on
//! what was known at departure and an oracle's offline-tuned gains (docs/model.md §8).

use std::ops::ControlFlow;

use super::print_stdout;
use super::voyages::SailElsewhere;
use crate::app::cli::AdaptArgs;
use crate::app::config::{check_de_table, default_run_dir, experiment_or, RetuneChoices};
use crate::app::fixed_gains::{fixed_gains_flags, TunedAsFlags};
use crate::app::progress::infeasible_note;
use crate::app::resume::keep_scenario;
use crate::app::run_folder::RunFolder;
use crate::eval::Backend;
use crate::experiment::adapt::{compare_adaptive, Watch};
use crate::numerics::error::Result;
use crate::report::adapt::{adapt_table, write_adapt_figures, write_adapt_files};

/// Runs `detune adapt`.
pub fn adapt_command(args: &AdaptArgs) -> Result<()> {
    adapt_with(args, None)
}

/// Runs `detune adapt`, its voyages (`--voyages`) sailed through `elsewhere` when given.
pub fn adapt_with(args: &AdaptArgs, elsewhere: Option<SailElsewhere<'_>>) -> Result<()> {
    if let Some(dir) = &args.resume {
        return super::voyages::resume_voyages(args, dir, elsewhere);
    }
    let (sc, tables) = experiment_or(&args.scenario, "paper-circle-changing")?;
    check_de_table(&tables)?;
    if tables.de.is_some() {
        crate::numerics::say!(
            "note: the scenario file's [de] table is tune's and adapt does not read it: the \
             re-tunes take --pop, --generations and the other DE flags, the departure and \
             oracle tunes NP 60 x --offline-generations"
        );
    }
    let (settings, offline_de) = RetuneChoices {
        retune_every: args.retune_every,
        horizon: args.horizon,
        de: args.de.clone(),
        model_mismatch: args.model_mismatch,
        threads: args.threads,
        bumpless: !args.no_bumpless,
        anchor_departure: !args.no_anchor_departure,
        offline_generations: args.offline_generations,
    }
    .settle(&sc)?;
    let fixed = fixed_gains_flags(
        args.departure_gains.as_deref(),
        args.offline_gains.as_deref(),
    )?;
    if let Some(count) = args.voyages {
        return super::voyages::adapt_voyages(
            args,
            &sc,
            tables,
            &settings,
            &offline_de,
            count,
            elsewhere,
        );
    }
    // Before the run folder and the offline tune, so a missing GPU is reported at once.
    let choice = args.backend.unwrap_or(crate::app::cli::BackendChoice::Cpu);
    let mut horizon = Backend::from(choice).horizon(&sc, settings.threads)?;
    let c = &sc.spec.controller;
    for (field, values) in [
        ("controller.lower", &c.lower),
        ("controller.upper", &c.upper),
    ] {
        crate::eval::backend::check_values(&horizon.describe(), field, values)?;
    }

    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir("adapt", &sc.spec.name, settings.de.seed));
    let folder = RunFolder::create(&dir, args.force, false)?;
    crate::app::signals::install()?;
    let tuned = TunedAsFlags::new(fixed);
    let watch = Watch {
        log: &|line| crate::numerics::say!("{line}"),
        going: &|| crate::app::signals::received().is_none(),
        tuned: &|known| tuned.hear(known),
    };
    let comparison = compare_adaptive(
        &sc,
        &settings,
        &mut *horizon,
        fixed,
        &offline_de,
        watch,
        |r| {
            crate::numerics::say!(
                "  t {:7.1} s: horizon J {:10.4}{} in {:.2} s (real-time factor {:.0}) gains {}",
                r.t_s,
                r.horizon_j,
                infeasible_note(r.horizon_feasible, r.horizon_violation_m),
                r.wall_s,
                r.real_time_factor,
                r.gains
                    .iter()
                    .map(|k| format!("{k:.3e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
            ControlFlow::Continue(())
        },
    );
    let comparison = match comparison {
        Ok(c) => c,
        // Stopped or failed in the fixed tunes, before the voyage: nothing to write, but the
        // tunes that ended are named as flags.
        Err(e) => return Err(tuned.interrupted(folder.give_up(e, "before the voyage sailed"))),
    };
    let dir = folder.path();
    keep_scenario(dir, &sc)?;
    let json = write_adapt_files(dir, &sc, &settings, &comparison)?;
    if !args.no_plots {
        write_adapt_figures(dir, &sc, &comparison)?;
    }
    if let Some(t) = comparison.adaptive.interrupted_at_s {
        let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
        return Err(crate::Error::Interrupted {
            code,
            message: format!(
                "interrupted ({name}) at t = {t} s of the voyage: {} re-tunes, the voyage so far \
                 and the fixed controllers' whole voyages are written to {} (summary.json says \
                 interrupted_at_s; the adaptive J covers only the part sailed)",
                comparison.adaptive.retunes.len(),
                dir.display()
            ),
        });
    }
    if args.json {
        return print_stdout(&(json + "\n"));
    }
    print_stdout(&adapt_table(dir, &sc, &comparison))
}
