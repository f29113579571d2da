//! `tune --resume DIR` and `compare --resume DIR`: every setting comes from the run folder
//! (`config.toml`, and `ship.toml` when the run's ship came from a file), so the folder alone
//! continues the run from any directory. Flags that define the run may be given again, but one
//! that contradicts the folder is a usage error naming the flag and both values; flags that
//! only affect execution (`--threads`, `--json`, `--no-plots`, a `--backend` of the same
//! precision) are free, and `--generations` may extend or shorten the run.

use std::path::Path;

use crate::app::cli::{BackendChoice, TuneArgs};
use crate::app::config::{ensemble_spec, experiment_or, overlay_de, DEFAULT_SCENARIO};
use crate::de::DeSettings;
use crate::eval::backend::kind_of;
use crate::experiment::spec::ExperimentSpec;
use crate::experiment::tune::{TuneState, CHECKPOINT};
use crate::model::ship::presets::PRESET_NAMES;
use crate::model::ship::ShipParams;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::Scenario;

pub use crate::experiment::tune::SHIP_COPY;

/// The run's experiment file in a run folder.
pub const CONFIG: &str = "config.toml";

/// What a resumed tune runs with.
#[derive(Debug)]
pub struct Resumed {
    /// The run's scenario, from the folder.
    pub scenario: Scenario,
    /// The DE settings: the folder's, with the stopping rules of the flags.
    pub de: DeSettings,
    /// The run's ensemble.
    pub ensemble: Option<EnsembleSpec>,
    /// The saved optimiser state.
    pub state: TuneState,
    /// What the resumed run scores on: `--backend`, or for `auto` (the default) the backend
    /// the run was tuned on, which its checkpoint requires, rather than what auto would pick on
    /// this machine now (a robust run's checkpoint names its ensemble: auto stays auto).
    pub backend: BackendChoice,
}

/// Writes the run's experiment into `dir` as `config.toml`, which `--scenario` reads back from
/// any directory: a ship that came from a file is copied beside it as `ship.toml`, and a fresh
/// run's file names that copy (the path it was given by is relative to wherever the run was
/// started). A resumed run's file keeps the name it had, which an older checkpoint's digest
/// may hold ([`crate::experiment::tune::run_digest`]).
pub fn keep_experiment(
    dir: &Path,
    sc: &Scenario,
    mut experiment: ExperimentSpec,
    fresh: bool,
) -> Result<()> {
    if keep_ship(dir, &sc.spec.ship, &sc.ship)? && fresh {
        experiment.scenario.ship = SHIP_COPY.to_string();
    }
    write_atomic(&dir.join(CONFIG), experiment.to_toml()?.as_bytes())
}

/// Writes a fresh run's scenario alone (no `[ensemble]`, `[de]` or `[voyages]` table) into
/// `dir` as [`keep_experiment`] does: the folder of a command that reads none of them.
pub fn keep_scenario(dir: &Path, sc: &Scenario) -> Result<()> {
    keep_experiment(
        dir,
        sc,
        ExperimentSpec::of(sc.spec.clone(), None, None),
        true,
    )
}

/// Copies `ship`, named `given` (a preset's name or the file it came from), into `dir` as
/// `ship.toml` when it came from a file; returns whether it did.
pub fn keep_ship(dir: &Path, given: &str, ship: &ShipParams) -> Result<bool> {
    if PRESET_NAMES.contains(&given) {
        return Ok(false);
    }
    let text = toml::to_string(ship)
        .map_err(|e| Error::Runtime(format!("cannot write the ship as TOML: {e}")))?;
    write_atomic(&dir.join(SHIP_COPY), text.as_bytes())?;
    Ok(true)
}

/// Loads the run in `dir` and checks the flags of `args` against it.
pub fn resume_from(dir: &Path, args: &TuneArgs) -> Result<Resumed> {
    let shown = dir.display();
    let checkpoint = dir.join(CHECKPOINT);
    let config = dir.join(CONFIG);
    if !checkpoint.is_file() || !config.is_file() {
        return Err(Error::field(
            "--resume",
            shown,
            format!(
                "a tune's run folder, holding {CHECKPOINT} and config.toml (an `adapt --voyages` \
                 folder continues with `detune adapt --resume DIR`)"
            ),
        ));
    }
    let state = TuneState::load(&checkpoint)?;
    if !state.is_verified() {
        crate::numerics::say!(
            "note: {} predates checkpoint checksums, so it cannot be verified unchanged",
            checkpoint.display()
        );
    }
    let config_name = config.to_string_lossy().into_owned();
    let (file, base) = ExperimentSpec::load(&config_name)?;
    let ship = match PRESET_NAMES.contains(&file.scenario.ship.as_str()) {
        true => None,
        false => Some(load_ship_copy(dir)?),
    };
    let scenario = Scenario::resolve(file.scenario.clone(), ship, base.as_deref())?;
    check_scenario_flags(dir, args, &scenario)?;

    let saved = file.de.clone().unwrap_or_default();
    let de = overlay_de(saved.clone(), &args.de)?;
    if let Some((flag, was, now)) = saved.trajectory_difference(&de) {
        return Err(Error::Invalid(format!(
            "{flag} {now} contradicts the run in {shown}, which has {flag} {was}: drop the flag \
             to resume that run, or start a new one"
        )));
    }
    if de.generations != saved.generations {
        crate::numerics::say!(
            "resume: --generations {} {} the run in {shown} (it was started for {})",
            de.generations,
            if de.generations > saved.generations {
                "extends"
            } else {
                "shortens"
            },
            saved.generations
        );
    }
    let saved_ensemble = file.ensemble.filter(|e| e.members > 0);
    let ensemble = ensemble_spec(saved_ensemble.clone(), &args.sea)?;
    if ensemble != saved_ensemble {
        let members = |e: &Option<EnsembleSpec>| e.as_ref().map_or(0, |e| e.members);
        return Err(Error::Invalid(format!(
            "the ensemble flags (--ensemble, --ensemble-seed, --ensemble-statistic) contradict \
             the run in {shown} ({} members there, {} asked): drop them to resume that run",
            members(&saved_ensemble),
            members(&ensemble)
        )));
    }
    let backend = match args.backend {
        BackendChoice::Auto => BackendChoice::of_kind(tuned_kind(&state)).unwrap_or(args.backend),
        given => given,
    };
    Ok(Resumed {
        scenario,
        de,
        ensemble,
        state,
        backend,
    })
}

/// What a robust run's checkpoint named as its backend before it recorded its members' kind.
const LEGACY_ENSEMBLE_KIND: &str = "ensemble";

/// A resumed run must score on the backend kind its checkpoint's results came from (the last
/// word of its digest): another precision would mix two models in one population. A robust
/// run checkpointed before its digest named the members' kind continues on the backend
/// `describe` names, which its digest records from now on.
pub fn check_backend(state: &mut TuneState, describe: &str) -> Result<()> {
    let was = tuned_kind(state);
    let now = kind_of(describe);
    if was == LEGACY_ENSEMBLE_KIND {
        crate::numerics::say!(
            "note: this robust run's checkpoint does not say which backend scored it (it \
             predates that record); it continues on {now}, and its checkpoints record that"
        );
        let kept = state.digest.len() - was.len();
        state.digest = format!("{}{now}", &state.digest[..kept]);
        return Ok(());
    }
    if was == now {
        return Ok(());
    }
    Err(Error::Invalid(format!(
        "--backend: the run was tuned on {was} and its checkpoint holds {was} results; this run \
         would score on {now} (another precision): resume with a {was} backend"
    )))
}

/// The backend kind a checkpoint's results came from: the last word of its digest.
fn tuned_kind(state: &TuneState) -> &str {
    state.digest.rsplit(' ').next().unwrap_or("")
}

fn load_ship_copy(dir: &Path) -> Result<ShipParams> {
    crate::scenario::read_ship_file(&dir.join(SHIP_COPY))
}

/// Scenario flags given with `--resume` must describe the folder's scenario.
fn check_scenario_flags(dir: &Path, args: &TuneArgs, folder: &Scenario) -> Result<()> {
    let a = &args.scenario;
    let given = a.scenario.is_some()
        || a.ship.is_some()
        || a.duration.is_some()
        || a.dt.is_some()
        || a.rudder_weight.is_some();
    if !given {
        return Ok(());
    }
    let shown = dir.display();
    let s = &folder.spec;
    let contradiction = |flag: &str, now: String, was: String| {
        Err(Error::Invalid(format!(
            "{flag} {now} contradicts the run in {shown}, which has {was}: drop the flag to \
             resume that run, or start a new one"
        )))
    };
    if let Some(d) = a.duration {
        if d != s.simulation.duration_s {
            return contradiction(
                "--duration",
                d.to_string(),
                format!("simulation.duration_s = {}", s.simulation.duration_s),
            );
        }
    }
    if let Some(dt) = a.dt {
        if dt != s.simulation.dt_s {
            return contradiction(
                "--dt",
                dt.to_string(),
                format!("simulation.dt_s = {}", s.simulation.dt_s),
            );
        }
    }
    if let Some(w) = a.rudder_weight {
        if w != s.cost.lambda[4] {
            return contradiction(
                "--rudder-weight",
                w.to_string(),
                format!("cost.lambda[4] = {}", s.cost.lambda[4]),
            );
        }
    }
    let (flags, _) = experiment_or(a, a.scenario.as_deref().unwrap_or(DEFAULT_SCENARIO))?;
    if a.ship.is_some() && flags.ship != folder.ship {
        return contradiction(
            "--ship",
            a.ship.clone().unwrap_or_default(),
            format!("the ship `{}` (other ship data)", s.ship),
        );
    }
    if a.scenario.is_some() && flags.spec != folder.spec {
        return contradiction(
            "--scenario",
            a.scenario.clone().unwrap_or_default(),
            format!("another scenario, `{}` (see its config.toml)", s.name),
        );
    }
    Ok(())
}
