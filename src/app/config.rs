//! Validated configuration built from raw flags ([`crate::app::cli`]) and files, before any work
//! runs. Every error names the flag or file field and its allowed range.

use std::path::PathBuf;

use crate::app::cli::{DeFlags, EnsembleFlags, ManeuverCommon, ScenarioArgs, TuneArgs};
use crate::de::{DeSettings, Init, Strategy};
use crate::experiment::adapt::AdaptSettings;
use crate::experiment::spec::ExperimentSpec;
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::scenario::ensemble::{EnsembleSpec, Statistic};
use crate::scenario::load_ship;
use crate::scenario::voyages::VoyagesSpec;
use crate::scenario::{validate_gains, Scenario};

/// The built-in scenario of every command but `adapt`.
pub const DEFAULT_SCENARIO: &str = "paper-circle";

/// Loads the scenario named by the flags, applies `--ship`, `--duration` and `--dt`, and
/// validates the result.
pub fn scenario_from_args(args: &ScenarioArgs) -> Result<Scenario> {
    scenario_or(args, DEFAULT_SCENARIO)
}

/// As [`scenario_from_args`], with `default` when `--scenario` is absent.
pub fn scenario_or(args: &ScenarioArgs, default: &str) -> Result<Scenario> {
    Ok(experiment_or(args, default)?.0)
}

/// The experiment file's tables beside its scenario.
pub struct FileTables {
    /// `[de]`.
    pub de: Option<DeSettings>,
    /// `[ensemble]`.
    pub ensemble: Option<EnsembleSpec>,
    /// `[voyages]`.
    pub voyages: Option<crate::scenario::voyages::VoyagesSpec>,
}

/// The scenario of a command that runs no optimiser (`simulate`), with the file's `[de]` table
/// checked all the same: a file that `tune` would refuse is refused here too, by its fields
/// (`de.pop`), before any work. (`[ensemble]` is checked when the file is read.)
pub fn scenario_with_checked_tables(args: &ScenarioArgs) -> Result<Scenario> {
    let (sc, tables) = experiment_or(args, DEFAULT_SCENARIO)?;
    check_de_table(&tables)?;
    Ok(sc)
}

/// Refuses the file's `[de]` table, by its fields (`de.pop`), where `tune` would refuse it:
/// for the commands that do not read it.
pub fn check_de_table(tables: &FileTables) -> Result<()> {
    match &tables.de {
        Some(de) => de
            .validate()
            .map_err(|e| name_as_written(e, &DeFlags::default())),
        None => Ok(()),
    }
}

/// As [`scenario_or`], with the file's `[de]` and `[ensemble]` tables.
pub fn experiment_or(args: &ScenarioArgs, default: &str) -> Result<(Scenario, FileTables)> {
    let (file, base) = ExperimentSpec::load(args.scenario.as_deref().unwrap_or(default))?;
    let mut spec = file.scenario;
    if let Some(d) = args.duration {
        let (lo, hi) = crate::scenario::DURATION_RANGE_S;
        if !(d.is_finite() && (lo..=hi).contains(&d)) {
            return Err(Error::field("--duration", d, format!("[{lo}, {hi}] s")));
        }
        spec.simulation.duration_s = d;
    }
    if let Some(dt) = args.dt {
        if !(dt.is_finite() && (0.001..=1.0).contains(&dt)) {
            return Err(Error::field("--dt", dt, "[0.001, 1] s"));
        }
        spec.simulation.dt_s = dt;
    }
    if let Some(w) = args.rudder_weight {
        if !(w.is_finite() && (0.0..=1e6).contains(&w)) {
            return Err(Error::field("--rudder-weight", w, "[0, 1e6]"));
        }
        spec.cost.lambda[4] = w;
    }
    let ship = match &args.ship {
        Some(name) => {
            spec.ship = name.clone();
            Some(load_ship(name, None)?)
        }
        None => None,
    };
    let tables = FileTables {
        de: file.de,
        ensemble: file.ensemble,
        voyages: file.voyages,
    };
    let sc = Scenario::resolve(spec, ship, base.as_deref())?;
    for note in &sc.notes {
        crate::numerics::say!("note: {note}");
    }
    Ok((sc, tables))
}

/// Parses `--gains k0,k1,k2,k3,k4,k5`.
pub fn parse_gains(text: &str) -> Result<Gains> {
    parse_gains_flag("--gains", text)
}

/// Parses six comma-separated gains given with `flag`.
pub fn parse_gains_flag(flag: &str, text: &str) -> Result<Gains> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 6 {
        return Err(Error::field(
            flag,
            text,
            format!(
                "six comma-separated numbers k0,k1,k2,k3,k4,k5 (got {})",
                parts.len()
            ),
        ));
    }
    let mut k = [0.0; 6];
    for (i, p) in parts.iter().enumerate() {
        k[i] = p
            .parse::<f64>()
            .map_err(|_| Error::field(format!("{flag} k{i}"), p, "a number"))?;
    }
    let k = Gains(k);
    validate_gains(flag, &k)?;
    Ok(k)
}

/// `gains` as the text [`parse_gains_flag`] reads back to the same numbers, to the last bit.
pub fn gains_flag_text(gains: &Gains) -> String {
    gains
        .as_genome()
        .iter()
        .map(f64::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// DE settings: the scenario's `[de]` table (or the defaults) with the flags on top.
pub fn de_settings(file: Option<DeSettings>, args: &TuneArgs) -> Result<DeSettings> {
    overlay_de(file.unwrap_or_default(), &args.de)
}

/// `base` with every DE flag given in `flags` on top, validated: the one flag overlay of the
/// tune, compare and adapt commands.
pub fn overlay_de(mut s: DeSettings, args: &DeFlags) -> Result<DeSettings> {
    if let Some(v) = args.pop {
        s.pop = v;
    }
    if let Some(v) = args.generations {
        s.generations = v;
    }
    if let Some(v) = args.f {
        s.f = v;
    }
    if let Some(v) = args.cr {
        s.cr = v;
    }
    if let Some(v) = &args.strategy {
        s.strategy = v.parse::<Strategy>()?;
    }
    if let Some(v) = args.seed {
        s.seed = v;
    }
    if let Some(v) = &args.init {
        s.init = v.parse::<Init>()?;
    }
    if args.no_baseline {
        s.include_baseline = false;
    }
    if let Some(v) = args.stagnation {
        s.stagnation_generations = Some(v);
    }
    if let Some(v) = args.stagnation_tol {
        s.stagnation_tol = v;
    }
    if let Some(v) = args.target_j {
        s.target_j = Some(v);
    }
    s.validate().map_err(|e| name_as_written(e, args))?;
    Ok(s)
}

/// A DE setting out of range is named as the user wrote it: the flag when it was given, the
/// `[de]` field of the file otherwise.
fn name_as_written(e: Error, args: &DeFlags) -> Error {
    let Error::Field {
        field,
        value,
        allowed,
    } = e
    else {
        return e;
    };
    let given = match field.as_str() {
        "--pop" => args.pop.is_some(),
        "--generations" => args.generations.is_some(),
        "--f" => args.f.is_some(),
        "--cr" => args.cr.is_some(),
        "--stagnation" => args.stagnation.is_some(),
        "--stagnation-tol" => args.stagnation_tol.is_some(),
        "--target-j" => args.target_j.is_some(),
        _ => true,
    };
    let field = match (given, field.as_str()) {
        (true, _) => field,
        (false, "--stagnation") => "de.stagnation_generations".into(),
        (false, flag) => format!("de.{}", flag.trim_start_matches("--").replace('-', "_")),
    };
    Error::Field {
        field,
        value,
        allowed,
    }
}

/// The ensemble of a tune: the scenario's `[ensemble]` table with the flags on top; `None`
/// without members.
pub fn ensemble_spec(
    file: Option<EnsembleSpec>,
    args: &EnsembleFlags,
) -> Result<Option<EnsembleSpec>> {
    let has_members = args.ensemble.is_some() || file.as_ref().is_some_and(|e| e.members > 0);
    let alone = [
        ("--ensemble-seed", args.ensemble_seed.is_some()),
        ("--ensemble-statistic", args.ensemble_statistic.is_some()),
        ("--out-of-sample", args.out_of_sample.is_some()),
    ];
    if let Some((flag, _)) = alone.iter().find(|(_, given)| *given && !has_members) {
        return Err(Error::Invalid(format!(
            "{flag} applies to a robust tune: give --ensemble N (or an [ensemble] table with \
             members) or drop {flag}"
        )));
    }
    let mut e = file.unwrap_or_default();
    if let Some(n) = args.ensemble {
        if n == 0 || n > 4096 {
            return Err(Error::field("--ensemble", n, "1 to 4096 members"));
        }
        e.members = n;
    }
    if let Some(s) = args.ensemble_seed {
        e.seed = s;
    }
    if let Some(st) = &args.ensemble_statistic {
        e.aggregate.statistic = match st.as_str() {
            "mean" => Statistic::Mean,
            "worst" => Statistic::Worst,
            "worst-decile" => Statistic::WorstDecile,
            _ => {
                return Err(Error::unknown(
                    "--ensemble-statistic",
                    st,
                    &["mean", "worst", "worst-decile"],
                ))
            }
        };
    }
    e.validate()?;
    Ok((e.members > 0).then_some(e))
}

/// Checks `--threads` (1 to 1024); absent means all cores (0).
pub fn threads(flag: Option<usize>) -> Result<usize> {
    match flag {
        Some(t) if t == 0 || t > 1024 => Err(Error::field("--threads", t, "1 to 1024")),
        Some(t) => Ok(t),
        None => Ok(0),
    }
}

/// A new run folder under `runs/` named after the command, scenario and seed, with a numeric
/// suffix when a folder of that name exists already (two runs started in the same second).
pub fn default_run_dir(command: &str, scenario: &str, seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = PathBuf::from("runs");
    let stem = format!("{command}-{scenario}-seed{seed}-{secs}");
    let mut dir = base.join(&stem);
    let mut n = 1;
    while dir.exists() {
        n += 1;
        dir = base.join(format!("{stem}-{n}"));
    }
    dir
}

/// An error of a manoeuvre names the flag or ship field that set the value, not the option's
/// name inside the library (`turning.speed_kn` is `--speed-kn` when given, the ship's
/// `trial_speed_kn` otherwise), in field names and in advice alike.
pub fn maneuver_name_as_written(e: Error, trial: &str, common: &ManeuverCommon) -> Error {
    let given_or = |flag: &str, given: bool, ship_field: &str| {
        if given {
            flag.to_string()
        } else {
            format!("ship.{ship_field}")
        }
    };
    let names = [
        (
            "speed_kn",
            given_or("--speed-kn", common.speed_kn.is_some(), "trial_speed_kn"),
        ),
        (
            "rudder_rate_degs",
            given_or(
                "--rudder-rate",
                common.rudder_rate.is_some(),
                "trial_rudder_rate_degs",
            ),
        ),
        ("dt_s", "--dt".to_string()),
        ("run_length_s", "--duration".to_string()),
        ("propeller_rps", "--rps".to_string()),
        (
            "rudder_deg",
            if trial == "turning" {
                "--rudder"
            } else {
                "--angle"
            }
            .to_string(),
        ),
    ];
    let rename = |text: String| {
        names.iter().fold(text, |text, (option, written)| {
            text.replace(&format!("{trial}.{option}"), written)
        })
    };
    match e {
        Error::Field {
            field,
            value,
            allowed,
        } => Error::Field {
            field: rename(field),
            value,
            allowed,
        },
        Error::Invalid(message) => Error::Invalid(rename(message)),
        other => other,
    }
}

/// The settings both manoeuvres take from the command line, over the ship's trial values.
pub struct CommonSettings<'a> {
    /// Approach speed [kn].
    pub speed_kn: &'a mut f64,
    /// Rudder rate [deg/s].
    pub rudder_rate_degs: &'a mut f64,
    /// RK4 step [s].
    pub dt_s: &'a mut f64,
    /// Run length [s].
    pub run_length_s: &'a mut Option<f64>,
    /// Propeller rate [rps].
    pub propeller_rps: &'a mut Option<f64>,
}

/// Lays the manoeuvre flags over the ship's trial settings.
pub fn apply_common(common: &ManeuverCommon, to: CommonSettings<'_>) {
    if let Some(v) = common.speed_kn {
        *to.speed_kn = v;
    }
    if let Some(v) = common.rudder_rate {
        *to.rudder_rate_degs = v;
    }
    *to.dt_s = common.dt;
    *to.run_length_s = common.duration;
    *to.propeller_rps = common.rps;
}

/// How the propeller rate was set, for the printed table.
pub fn rate_source(common: &ManeuverCommon) -> &'static str {
    if common.rps.is_some() {
        "given"
    } else {
        "self-propulsion"
    }
}

/// The re-tuning choices of `detune adapt` (and of Python's `detune.adapt`), each `None` for
/// its default.
#[derive(Debug, Clone, Default)]
pub struct RetuneChoices {
    /// Re-tune every this many seconds of simulated time.
    pub retune_every: Option<f64>,
    /// Horizon of each candidate's run [s].
    pub horizon: Option<f64>,
    /// DE settings of every re-tune.
    pub de: DeFlags,
    /// How far the optimiser's model is perturbed (fraction).
    pub model_mismatch: Option<f64>,
    /// CPU threads.
    pub threads: Option<usize>,
    /// Rescale the integrator at each switch so that σ2 stays continuous.
    pub bumpless: bool,
    /// Put the departure-tuned gains into every re-tune's population.
    pub anchor_departure: bool,
    /// Generations of the departure and oracle tunes.
    pub offline_generations: Option<usize>,
}

impl RetuneChoices {
    /// The re-tuning settings and the fixed tunes' DE budget for `sc`, checked (the fixed
    /// tunes' generations named `--offline-generations`).
    pub fn settle(&self, sc: &Scenario) -> Result<(AdaptSettings, DeSettings)> {
        let mut settings = AdaptSettings::default();
        if let Some(v) = self.retune_every {
            settings.retune_every_s = v;
        }
        if let Some(v) = self.horizon {
            settings.horizon_s = v;
        }
        settings.de = overlay_de(settings.de, &self.de)?;
        if let Some(v) = self.model_mismatch {
            settings.model_mismatch = v;
        }
        settings.threads = threads(self.threads)?;
        settings.bumpless = self.bumpless;
        settings.anchor_departure = self.anchor_departure;
        settings.validate(sc)?;
        let mut offline_de = DeSettings {
            seed: settings.de.seed,
            ..DeSettings::default()
        };
        if let Some(g) = self.offline_generations {
            offline_de.generations = g;
        }
        offline_de.validate().map_err(|e| match e {
            Error::Field {
                field,
                value,
                allowed,
            } if field == "--generations" => Error::Field {
                field: "--offline-generations".into(),
                value,
                allowed,
            },
            e => e,
        })?;
        Ok((settings, offline_de))
    }
}

/// The voyages of `adapt --voyages count`: the file's `[voyages]` table (or the defaults) with
/// its count, and its seed replaced by `seed` when given, checked.
pub fn voyages_spec(
    table: Option<VoyagesSpec>,
    count: usize,
    seed: Option<u64>,
) -> Result<VoyagesSpec> {
    let mut voyages = table.unwrap_or_default();
    voyages.count = count;
    if let Some(seed) = seed {
        voyages.seed = seed;
    }
    voyages.validate()?;
    Ok(voyages)
}
