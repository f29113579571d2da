//! `detune tune` and `detune compare`: flags to tune inputs, the run folder, the experiment,
//! and its report (docs/model.md §7, §9).

use std::path::Path;

use super::print_stdout;
use crate::app::cli::TuneArgs;
use crate::app::config::{
    de_settings, default_run_dir, ensemble_spec, experiment_or, threads, DEFAULT_SCENARIO,
};
use crate::app::progress::Progress;
use crate::app::resume::{check_backend, keep_experiment, resume_from};
use crate::app::run_folder::RunFolder;
use crate::app::signals::check_interrupted;
use crate::eval::TuneEvaluator;
use crate::experiment::spec::ExperimentSpec;
use crate::experiment::tune::{reference_runs, start, tune, TuneInputs, CHECKPOINT};
use crate::numerics::error::{Error, Result};
use crate::report::figures::write_tune_figures;
use crate::report::tune::{write_tune_files, TuneSummary};

/// Runs `detune tune` (or `compare`, which prints the side-by-side table).
pub fn tune_command(args: &TuneArgs, compare: bool) -> Result<()> {
    tune_with(args, compare, &mut |_, _, _, parts| Ok(parts))
}

/// Places each of a tune's evaluators (the tune's own, then those of a robust tune's
/// out-of-sample step) once the inputs are checked and the run folder (the path) is locked:
/// the cluster's leader spreads them over the ranks (docs/cluster.md).
pub type Distribute<'a> =
    &'a mut dyn FnMut(&'static str, &TuneInputs, &Path, TuneEvaluator) -> Result<TuneEvaluator>;

/// [`tune_command`] with the evaluator passed through `distribute`.
pub fn tune_with(args: &TuneArgs, compare: bool, distribute: Distribute<'_>) -> Result<()> {
    if let Some(n) = args.sea.out_of_sample {
        if !(1..=4096).contains(&n) {
            return Err(Error::field("--out-of-sample", n, "1 to 4096 members"));
        }
    }
    let (sc, settings, ensemble, mut resume, backend) = match &args.resume {
        Some(dir) => {
            let r = resume_from(dir, args)?;
            (r.scenario, r.de, r.ensemble, Some(r.state), r.backend)
        }
        None => {
            let (sc, file) = experiment_or(&args.scenario, DEFAULT_SCENARIO)?;
            let settings = de_settings(file.de, args)?;
            let ensemble = ensemble_spec(file.ensemble, &args.sea)?;
            (sc, settings, ensemble, None, args.backend)
        }
    };
    crate::experiment::ismc_bounds(&sc.spec.controller)?;
    if args.print_config {
        let file = ExperimentSpec::of(sc.spec.clone(), ensemble, Some(settings));
        return print_stdout(&file.to_toml()?);
    }
    let inputs = TuneInputs {
        scenario: sc,
        de: settings,
        ensemble,
        backend: backend.into(),
        threads: threads(args.threads)?,
    };
    let parts = inputs.parts()?;
    if let Some(state) = &mut resume {
        check_backend(state, &parts.describe())?;
    }
    let optimizer = start(&inputs, &parts.describe(), resume)?;
    let (sc, settings) = (&inputs.scenario, &inputs.de);

    let command = if compare { "compare" } else { "tune" };
    let folder = match (&args.resume, &args.out) {
        (Some(d), _) => RunFolder::resume(d)?,
        (None, Some(d)) => RunFolder::create(d, args.force, true)?,
        (None, None) => RunFolder::create(
            &default_run_dir(command, &sc.spec.name, settings.seed),
            false,
            true,
        )?,
    };
    let dir = folder.path().to_path_buf();
    let config = ExperimentSpec::of(
        sc.spec.clone(),
        inputs.ensemble.clone(),
        Some(settings.clone()),
    );
    keep_experiment(&dir, sc, config, args.resume.is_none())?;
    let mut evaluator = distribute("tune", &inputs, &dir, parts)?.into_evaluator()?;
    crate::numerics::say!(
        "{command}: {} on {}: NP {} x G {}, {} steps per run, backend {}; run folder {}",
        settings.strategy,
        sc.spec.name,
        settings.pop,
        settings.generations,
        sc.steps(),
        evaluator.describe(),
        dir.display()
    );

    crate::app::signals::install()?;
    let mut progress = Progress::new(
        settings.generations,
        inputs.steps_per_candidate(),
        args.json && !compare,
    );
    let tuned = tune(
        &inputs,
        optimizer,
        evaluator.as_mut(),
        &mut progress,
        Some(&dir.join(CHECKPOINT)),
    )
    .map_err(|e| crate::app::signals::abandoned(e, command, &dir))?;
    drop(progress);
    check_interrupted(tuned.result.stop, tuned.result.generations, command, &dir)?;
    let runs = reference_runs(sc, &tuned.result.best_genome)?;
    let summary = TuneSummary::new(sc, settings, &tuned, &runs, &dir);
    let json = write_tune_files(&dir, &summary, &tuned, &runs)?;
    if !args.no_plots {
        write_tune_figures(
            &dir,
            sc,
            &tuned.result,
            &runs.baseline_trajectory,
            &runs.best_trajectory,
        )?;
    }
    if args.json {
        print_stdout(&(json + "\n"))?;
    } else {
        print_stdout(&summary.text(compare))?;
    }

    // The tune's evaluator ends its job before the out-of-sample step places its own.
    drop(evaluator);
    crate::app::robust::out_of_sample_report(
        args,
        &inputs,
        &tuned.result.best_genome,
        &dir,
        &mut |job, inputs, parts| distribute(job, inputs, &dir, parts),
    )
}
