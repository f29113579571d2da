//! A run of `adapt --voyages` in its run folder: sailed into a new folder or continued in its
//! own (`adapt --resume DIR`), and what the folder keeps so that it can be. It holds every
//! input of the run: `config.toml` the scenario and the voyages' tables, `voyages.json` the
//! re-tuning settings, the fixed tunes' budget, the backend and the voyages that finished, and
//! `fixed-gains.json` the departure and oracle gains a run given `--fixed-from` took (a folder
//! from before `config.toml` names its scenario with `--scenario`). A resumed run takes only
//! flags that shape no result (`--threads`, `--json`, `--no-plots`, `--mpi`, a `--backend` of
//! the kind the run used) and a larger `--voyages`, which extends it; clap refuses the rest,
//! naming them.

use std::path::Path;

use crate::app::cli::{BackendChoice, ScenarioArgs};
use crate::app::config::{experiment_or, DEFAULT_SCENARIO};
use crate::app::resume::CONFIG;
use crate::app::run_folder::RunFolder;
use crate::eval::Backend;
use crate::experiment::adapt::FixedGains;
use crate::experiment::spec::ExperimentSpec;
use crate::experiment::voyages::finished::{resumed_backend, BackendRefusal};
use crate::experiment::voyages::{
    logging, sail_inputs, VoyagesInputs, VoyagesRecord, VoyagesReport,
};
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::{read_input, write_atomic};
use crate::report::voyages::{write_voyages_figure, write_voyages_files};
use crate::scenario::Scenario;

/// The voyages' report in a run folder.
pub const REPORT: &str = "voyages.json";

/// The departure and oracle gains a run given `--fixed-from` sailed with, one entry per voyage.
pub const FIXED_GAINS: &str = "fixed-gains.json";

/// What a resumed run of voyages sails with.
#[derive(Debug)]
pub struct ResumedVoyages {
    /// The scenario the voyages are drawn around, from the folder's `config.toml` (or the
    /// `--scenario` an older folder was given).
    pub scenario: Scenario,
    /// The run's inputs, with the voyages that finished.
    pub inputs: VoyagesInputs,
    /// What the folder said of the run.
    pub resumed: Resumed,
}

/// What a resumed run keeps of the run it continues.
#[derive(Debug, Clone)]
pub struct Resumed {
    /// Where the finished voyages' re-tunes ran, as the report says.
    pub backend_was: String,
    /// The voyage count the run had, where `--voyages` extends it.
    pub extended_from: Option<usize>,
    /// Whether the folder held its `config.toml` (else the resumed run writes it).
    pub config_written: bool,
}

/// Loads the run of voyages in `dir`. Of the flags given with it, `backend` and `threads` say
/// where it sails, `voyages` (a larger count) extends it, as voyage i does not depend on the
/// count, and `scenario` names the scenario of a folder written before folders held their
/// `config.toml`.
pub fn voyages_from(
    dir: &Path,
    backend: Option<BackendChoice>,
    threads: Option<usize>,
    voyages: Option<usize>,
    scenario: Option<&str>,
) -> Result<ResumedVoyages> {
    let refuse = |why: String| Error::field("--resume", dir.display(), why);
    let config = dir.join(CONFIG);
    if !dir.is_dir() {
        return Err(refuse("an existing run folder".into()));
    }
    if !dir.join(REPORT).is_file() {
        return Err(refuse(format!(
            "an `adapt --voyages` run folder, holding {REPORT} (a tune continues with `detune \
             tune --resume DIR`; one voyage's adapt folder is sailed again whole with \
             `scripts/rerun-adapt.py DIR`)"
        )));
    }
    let has_config = config.is_file();
    let named = match (has_config, scenario) {
        (true, None) => config.to_string_lossy().into_owned(),
        (false, Some(name)) => name.to_string(),
        (true, Some(_)) => {
            return Err(Error::Invalid(format!(
                "--scenario: {} holds its {CONFIG}, which names the run's scenario: drop \
                 --scenario",
                dir.display()
            )))
        }
        (false, None) => {
            return Err(refuse(format!(
                "a run folder holding {CONFIG} beside {REPORT} (adapt writes it since \
                 2026-12-24): for an older folder name the scenario it sailed with \
                 --scenario (`adapt --voyages` defaults to paper-circle-changing)"
            )))
        }
    };
    let text = read_input(&dir.join(REPORT))?;
    let was = VoyagesRecord::parse(&text, REPORT).map_err(refuse)?;
    let flags = ScenarioArgs {
        scenario: Some(named),
        ..ScenarioArgs::default()
    };
    let (scenario, tables) = experiment_or(&flags, DEFAULT_SCENARIO)?;
    // A file given by --scenario need not carry the tables, but those it carries must agree.
    let agree = |table: Option<bool>| table.unwrap_or(!has_config);
    if !agree(tables.voyages.as_ref().map(|v| *v == was.voyages))
        || !agree(tables.ensemble.as_ref().map(|e| *e == was.departure))
    {
        return Err(refuse(format!(
            "a folder whose scenario file and {REPORT} describe the same voyages (their \
             [voyages] or [ensemble] tables differ)"
        )));
    }
    let fixed = match dir.join(FIXED_GAINS) {
        path if path.is_file() => serde_json::from_str::<Vec<FixedGains>>(&read_input(&path)?)
            .map_err(|e| refuse(format!("a readable {FIXED_GAINS} ({e})")))?,
        _ => Vec::new(),
    };
    let asked = backend.map_or(Backend::Auto, Backend::from);
    let now = match was.backend_to_continue_on(asked) {
        Ok(now) => now,
        Err(BackendRefusal::Unnamed) => {
            return Err(refuse(format!(
                "a report whose backend names its kind (`{}`): give --backend",
                was.backend
            )))
        }
        Err(BackendRefusal::OtherKind { recorded }) => {
            return Err(Error::Invalid(format!(
                "--backend: the run's voyages re-tuned on {recorded}; {} would give the voyages \
                 left another precision than those it finished: resume with a {recorded} backend",
                asked.name()
            )))
        }
    };
    if !was.backend_recorded() {
        crate::numerics::say!(
            "note: {REPORT} does not record the backend its voyages re-tuned on ({}); the \
             voyages left sail on {}, as --backend says",
            was.backend,
            now.name()
        );
    }
    let mut settings = was.settings;
    settings.threads = crate::app::config::threads(threads)?;
    let had = was.voyages.count;
    let mut spec = was.voyages;
    if let Some(count) = voyages {
        if count < had {
            return Err(Error::field(
                "--voyages",
                count,
                format!("at least the run's {had} voyages (a run is extended, never cut short)"),
            ));
        }
        spec.count = count;
        spec.validate()?;
    }
    Ok(ResumedVoyages {
        scenario,
        inputs: VoyagesInputs {
            voyages: spec,
            departure: was.departure,
            settings,
            offline_de: was.offline_de,
            backend: now,
            fixed,
            finished: was.outcomes,
        },
        resumed: Resumed {
            backend_was: was.backend,
            extended_from: voyages.filter(|&n| n != had).map(|_| had),
            config_written: has_config,
        },
    })
}

/// Sails a run's voyages somewhere other than in this process (over the ranks of an MPI job),
/// given the scenario, the inputs and the run folder.
pub type SailElsewhere<'a> =
    &'a mut dyn FnMut(&Scenario, &VoyagesInputs, &Path) -> Result<VoyagesReport>;

/// Where the voyages sail: in this process on these horizons, or elsewhere.
enum Place<'a> {
    Here(crate::eval::VoyageHorizons),
    Elsewhere(SailElsewhere<'a>),
}

/// Sails the voyages of `inputs` still to sail into the run folder `dir`: a new one (`force`
/// replaces detune's files in it), or, for a resumed run, the one whose report says its
/// re-tunes ran as `resumed` says. Returns the report and its JSON as written; a stop request
/// is [`Error::Interrupted`], saying what was written and how to continue. `plots` draws
/// `voyages.png` beside the report.
pub fn sail(
    force: bool,
    plots: bool,
    sc: &Scenario,
    inputs: &VoyagesInputs,
    dir: &Path,
    resumed: Option<Resumed>,
    elsewhere: Option<SailElsewhere<'_>>,
) -> Result<(VoyagesReport, String)> {
    // The backend opens (a GPU compiles its kernel for every voyage) before the run folder
    // is touched, so a backend that cannot start leaves nothing behind.
    let place = match elsewhere {
        None => Place::Here(
            inputs
                .backend
                .voyages(&inputs.left_to_sail(sc)?, inputs.settings.de.pop)?,
        ),
        Some(sail) => Place::Elsewhere(sail),
    };
    let folder = match resumed {
        None => RunFolder::create(dir, force, true)?,
        Some(_) => RunFolder::resume(dir)?,
    };
    crate::app::signals::install()?;
    let (s, off) = (&inputs.settings, &inputs.offline_de);
    crate::numerics::say!(
        "adapt: {} voyages of {} (seed {}), each: departure and oracle tunes NP {} x G {}, \
         re-tunes every {} s over {} s NP {} x G {}, model mismatch {}, {}",
        inputs.voyages.count,
        sc.spec.name,
        inputs.voyages.seed,
        off.pop,
        off.generations,
        s.retune_every_s,
        s.horizon_s,
        s.de.pop,
        s.de.generations,
        s.model_mismatch,
        s.switching_in_words()
    );
    let sailed = match place {
        Place::Elsewhere(sail) => sail(sc, inputs, folder.path()),
        Place::Here(horizons) => sail_inputs(
            sc,
            inputs,
            &horizons,
            &logging(&|line| crate::numerics::say!("  {line}")),
        ),
    };
    let mut report = match sailed {
        Ok(report) => report,
        // A new run with nothing finished leaves no folder behind (only it can be cancelled:
        // a resumed run's report holds the voyages it had).
        Err(e) if inputs.finished.is_empty() => {
            return Err(folder.give_up(e, "before any voyage finished"))
        }
        Err(e) => return Err(e),
    };
    let dir = folder.path();
    match resumed {
        None => keep_run(dir, sc, inputs, true)?,
        Some(was) => {
            report.record.backend = resumed_backend(&was.backend_was, report.record.backend);
            if !was.config_written {
                keep_run(dir, sc, inputs, true)?;
            } else if was.extended_from.is_some() {
                // Its [voyages] table now counts the voyages of the report.
                keep_run(dir, sc, inputs, false)?;
            }
        }
    }
    let json = write_voyages_files(dir, &report)?;
    if plots {
        write_voyages_figure(dir, &sc.spec.name, &report)?;
    }
    if report.interrupted {
        let (name, code) = crate::app::signals::received().unwrap_or(("a stop request", 130));
        let message = format!(
            "interrupted ({name}): {} of {} voyages finished, written to {}; continue with \
             `detune adapt --resume {}`",
            report.record.outcomes.len(),
            inputs.voyages.count,
            dir.display(),
            dir.display()
        );
        return Err(Error::Interrupted { code, message });
    }
    Ok((report, json))
}

/// A run's inputs beside its report: `config.toml` with the voyages' own tables, so
/// `--scenario DIR/config.toml --voyages N` sails them again and `--resume` finds them, and
/// the gains `--fixed-from` gave, which only the folder they came from held; `fresh` for a new
/// run ([`crate::app::resume::keep_experiment`]).
fn keep_run(dir: &Path, sc: &Scenario, inputs: &VoyagesInputs, fresh: bool) -> Result<()> {
    let experiment = ExperimentSpec {
        scenario: sc.spec.clone(),
        ensemble: Some(inputs.departure.clone()),
        de: None,
        voyages: Some(inputs.voyages.clone()),
    };
    crate::app::resume::keep_experiment(dir, sc, experiment, fresh)?;
    if inputs.fixed.is_empty() {
        return Ok(());
    }
    let json = serde_json::to_string_pretty(&inputs.fixed)
        .map_err(|e| Error::Runtime(format!("cannot encode the fixed gains: {e}")))?;
    write_atomic(&dir.join(FIXED_GAINS), (json + "\n").as_bytes())
}
