//! Scenarios: the path, initial state, ship, propeller, sea, steering gear, controller gains and
//! bounds, time step and cost settings of one run, as TOML (schema in `docs/scenario-file.md`).
//!
//! Degrees and knots at the interface, SI and radians inside. A [`ScenarioSpec`] is what a
//! file holds; [`Scenario`] is the validated, resolved bundle (ship loaded, propeller rate
//! computed) that everything downstream consumes.

mod compile;
pub mod ensemble;
mod ship_file;
pub mod voyages;

pub use ship_file::{load_ship, read_ship_file};

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::model::control::{Gains, MAX_GAIN};
use crate::model::cost::{ChatterPenalty, MAX_CHATTER_WINDOW};
use crate::model::env::{Current, Disturbances, Waves, Wind};
use crate::model::path::PathSpec;
use crate::model::ship::{self, ShipParams};
use crate::numerics::error::{Error, Result};
use crate::numerics::{count, KNOT};
use ensemble::EnsembleSpec;

/// Names of the built-in scenarios.
pub const BUILTIN_SCENARIOS: &[&str] = &[
    "paper-circle",
    "paper-circle-calm",
    "paper-circle-wind",
    "paper-circle-current",
    "paper-circle-waves",
    "paper-circle-changing",
];

/// A change of the sea along the voyage: from `at_s` on, each disturbance given here replaces
/// the one in force (the others stay).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceChange {
    /// Time the change happens [s] (rounded to the step; after the previous change).
    pub at_s: f64,
    /// New wind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<Wind>,
    /// New current.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub current: Option<Current>,
    /// New waves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waves: Option<Waves>,
}

/// Initial state of the ship (paper: at the origin heading north at 20 kn, at rest otherwise).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSpec {
    /// North position of midship [m].
    pub x_m: f64,
    /// East position of midship [m].
    pub y_m: f64,
    /// Heading ψ, clockwise from north [deg].
    pub heading_deg: f64,
    /// Surge speed through the water u(0) [kn]; also the self-propulsion speed.
    pub speed_kn: f64,
    /// Sway speed through the water v(0) [m/s].
    pub sway_ms: f64,
    /// Yaw rate r(0) [deg/s].
    pub yaw_rate_degs: f64,
    /// Rudder angle δ(0) [deg].
    pub rudder_deg: f64,
}

impl Default for InitialSpec {
    fn default() -> Self {
        InitialSpec {
            x_m: 0.0,
            y_m: 0.0,
            heading_deg: 0.0,
            speed_kn: 20.0,
            sway_ms: 0.0,
            yaw_rate_degs: 0.0,
            rudder_deg: 0.0,
        }
    }
}

/// Propeller rate; held constant during a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PropellerSpec {
    /// Revolutions per second; absent means the self-propulsion rate at the initial speed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rps: Option<f64>,
}

/// Steering-gear limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringSpec {
    /// |δ| ≤ this [deg]; 35 (SOLAS).
    pub max_angle_deg: f64,
    /// |δ̇| ≤ this [deg/s]; 2.32 (SOLAS: 35° to 30° the other side in 28 s).
    pub max_rate_degs: f64,
}

impl Default for SteeringSpec {
    fn default() -> Self {
        SteeringSpec {
            max_angle_deg: 35.0,
            max_rate_degs: 2.32,
        }
    }
}

/// The ISMC's fixed parameters, baseline gains and DE search box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// ε of the reaching law δ̇_c = −k5 σ4 − ε tanh σ4 [rad/s]; paper: 0.001.
    pub epsilon: f64,
    /// Hand-tuned "ISMC" gains k0..k5 (units: 1/m, m/s, rad/s, 1/s, 1/s², s).
    pub baseline_gains: Gains,
    /// Lower DE bounds of k0..k5.
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub lower: [f64; 6],
    /// Upper DE bounds of k0..k5.
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub upper: [f64; 6],
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec {
            epsilon: 0.001,
            baseline_gains: Gains([0.0015, 8.0, 0.005, 0.002, 0.4, 20.0]),
            lower: [5e-4, 1.0, 0.002, 5e-4, 0.05, 5.0],
            upper: [5e-3, 15.0, 0.01, 0.02, 1.0, 200.0],
        }
    }
}

/// Time step and length of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSpec {
    /// RK4 step [s]; 0.1.
    pub dt_s: f64,
    /// Run length [s]; 1500.
    pub duration_s: f64,
}

impl Default for SimulationSpec {
    fn default() -> Self {
        SimulationSpec {
            dt_s: 0.1,
            duration_s: 1500.0,
        }
    }
}

/// Cost weights, chattering measure, feasibility bounds (docs/model.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostSpec {
    /// λ1..λ5 in SI: [1/m², 1/rad², -, s²/rad², -]. Defaults normalise each term by a reference
    /// scale: 1/(10 m)², 1/(5°)², 1, 1/(0.5°/s)², 0 (no rudder-effort term, as in the paper).
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub lambda: [f64; 5],
    /// Chattering window n [steps]; 50 (paper).
    pub chatter_window_steps: usize,
    /// Target chattering M̄ [deg]; 0.1 (paper).
    pub chatter_target_deg: f64,
    /// `excess` (default) or `two-sided` (the paper literally).
    pub chatter_penalty: ChatterPenalty,
    /// Track bound D [m]; 100.
    pub track_bound_m: f64,
    /// The bound applies from t_D [s]; 400 (after the approach).
    pub track_bound_after_s: f64,
    /// Runaway cross-track bound D_runaway [m]; 1000.
    pub runaway_track_m: f64,
    /// Runaway bound on |r| [deg/s]; 0.05 rad/s = 2.865°/s.
    pub runaway_yaw_rate_degs: f64,
    /// Settling threshold on |y_e| [m]; 50.
    pub settle_threshold_m: f64,
}

impl Default for CostSpec {
    fn default() -> Self {
        CostSpec {
            lambda: default_lambda(),
            chatter_window_steps: 50,
            chatter_target_deg: 0.1,
            chatter_penalty: ChatterPenalty::Excess,
            track_bound_m: 100.0,
            track_bound_after_s: 400.0,
            runaway_track_m: 1000.0,
            runaway_yaw_rate_degs: 0.05_f64.to_degrees(),
            settle_threshold_m: 50.0,
        }
    }
}

/// The default weights λ1..λ5 (docs/model.md §6).
pub fn default_lambda() -> [f64; 5] {
    [
        1.0 / (10.0 * 10.0),
        1.0 / 5.0_f64.to_radians().powi(2),
        1.0,
        1.0 / 0.5_f64.to_radians().powi(2),
        0.0,
    ]
}

/// A scenario as written in a TOML file. Missing tables take their defaults; a missing
/// disturbance is absent (calm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Display name.
    pub name: String,
    /// Ship preset name or ship TOML path (relative to the scenario file).
    #[serde(default = "default_ship")]
    pub ship: String,
    /// Reference path.
    pub path: PathSpec,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialSpec,
    /// Propeller.
    #[serde(default)]
    pub propeller: PropellerSpec,
    /// Wind (absent: none).
    #[serde(default = "calm_wind")]
    pub wind: Wind,
    /// Current (absent: none).
    #[serde(default = "calm_current")]
    pub current: Current,
    /// Waves (absent: none).
    #[serde(default = "calm_waves")]
    pub waves: Waves,
    /// Steering gear.
    #[serde(default)]
    pub steering: SteeringSpec,
    /// Controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// Time step and length.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// Cost.
    #[serde(default)]
    pub cost: CostSpec,
    /// Changes of the sea along the voyage, in time order (`[[changes]]` tables).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<DisturbanceChange>,
}

fn default_ship() -> String {
    "container5446".into()
}
fn calm_wind() -> Wind {
    Disturbances::calm().wind
}
fn calm_current() -> Current {
    Disturbances::calm().current
}
fn calm_waves() -> Waves {
    Disturbances::calm().waves
}

impl ScenarioSpec {
    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Result<Self> {
        let paper = Disturbances::paper();
        let calm = Disturbances::calm();
        let mut changes = Vec::new();
        let sea = match name {
            "paper-circle" => paper.clone(),
            "paper-circle-changing" => {
                // Something to adapt to (docs/model.md §8): at 800 s the wind veers 90° (the waves with
                // it) and the current doubles.
                let mut wind = paper.wind.clone();
                wind.from_deg += 90.0;
                let mut current = paper.current.clone();
                current.speed_ms *= 2.0;
                changes.push(DisturbanceChange {
                    at_s: 800.0,
                    wind: Some(wind),
                    current: Some(current),
                    waves: None,
                });
                paper.clone()
            }
            "paper-circle-calm" => calm.clone(),
            "paper-circle-wind" => Disturbances {
                wind: paper.wind.clone(),
                ..calm.clone()
            },
            "paper-circle-current" => Disturbances {
                current: paper.current.clone(),
                ..calm.clone()
            },
            "paper-circle-waves" => Disturbances {
                waves: Waves {
                    from_deg: Some(paper.wind.from_deg),
                    ..paper.waves.clone()
                },
                ..calm.clone()
            },
            _ => return Err(Error::unknown("scenario", name, BUILTIN_SCENARIOS)),
        };
        Ok(ScenarioSpec {
            name: name.into(),
            ship: default_ship(),
            path: PathSpec::paper_circle(),
            initial: InitialSpec::default(),
            propeller: PropellerSpec::default(),
            wind: sea.wind,
            current: sea.current,
            waves: sea.waves,
            steering: SteeringSpec::default(),
            controller: ControllerSpec::default(),
            simulation: SimulationSpec::default(),
            cost: CostSpec::default(),
            changes,
        })
    }

    /// The disturbances as one bundle.
    pub fn disturbances(&self) -> Disturbances {
        Disturbances {
            wind: self.wind.clone(),
            current: self.current.clone(),
            waves: self.waves.clone(),
        }
    }

    /// The disturbances in force after each change, with the step each starts at: the first
    /// entry is the initial sea at step 0.
    pub fn sea_schedule(&self) -> Vec<(usize, Disturbances)> {
        let dt = self.simulation.dt_s;
        let mut sea = self.disturbances();
        let mut out = vec![(0, sea.clone())];
        for c in &self.changes {
            if let Some(w) = &c.wind {
                sea.wind = w.clone();
            }
            if let Some(w) = &c.current {
                sea.current = w.clone();
            }
            if let Some(w) = &c.waves {
                sea.waves = w.clone();
            }
            out.push((count(c.at_s / dt), sea.clone()));
        }
        out
    }

    /// Reads a scenario TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        Ok(Self::from_file_with(path, &[])?.0)
    }

    /// Parses scenario TOML text (`origin` names it in errors).
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        Ok(Self::from_toml_with(text, origin, &[])?.0)
    }

    /// Reads a scenario TOML file that may also hold the top-level tables named in `others`
    /// (the experiment layer's `[de]`), returned apart for their owner to parse.
    pub fn from_file_with(path: &Path, others: &[&str]) -> Result<(Self, toml::Table)> {
        let text = crate::numerics::fs::read_input(path)?;
        Self::from_toml_with(&text, path, others)
    }

    /// Parses scenario TOML text with the tables named in `others` set apart. Without such
    /// tables the text is parsed directly, so errors point at their line.
    pub fn from_toml_with(
        text: &str,
        origin: &Path,
        others: &[&str],
    ) -> Result<(Self, toml::Table)> {
        let parse_error = |e: &dyn std::fmt::Display| Error::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_error(&e))?;
        let mut apart = toml::Table::new();
        for name in others {
            if let Some(v) = table.remove(*name) {
                apart.insert((*name).to_string(), v);
            }
        }
        let spec = if apart.is_empty() {
            toml::from_str(text).map_err(|e| parse_error(&e))?
        } else {
            table.try_into().map_err(|e| parse_error(&e))?
        };
        Ok((spec, apart))
    }

    /// The scenario as TOML text (round-trips through [`ScenarioSpec::from_toml`]).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))
    }
}

/// Loads `--scenario`: a built-in name or a TOML file, whose top-level tables named in
/// `others` are returned apart. Returns the spec, those tables and the folder that relative
/// ship paths are resolved against.
pub fn load_scenario(
    name_or_path: &str,
    others: &[&str],
) -> Result<(ScenarioSpec, toml::Table, Option<PathBuf>)> {
    if BUILTIN_SCENARIOS.contains(&name_or_path) {
        return Ok((
            ScenarioSpec::builtin(name_or_path)?,
            toml::Table::new(),
            None,
        ));
    }
    let path = Path::new(name_or_path);
    if !(name_or_path.ends_with(".toml") || name_or_path.contains('/')) {
        return Err(Error::unknown(
            "scenario",
            name_or_path,
            &[BUILTIN_SCENARIOS, &["a path to a .toml file"]].concat(),
        ));
    }
    let (spec, apart) = ScenarioSpec::from_file_with(path, others)?;
    Ok((spec, apart, path.parent().map(Path::to_path_buf)))
}

/// A validated scenario with its ship loaded and its propeller rate fixed: the input of every
/// simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario as given (after overrides such as `--dt`).
    pub spec: ScenarioSpec,
    /// The ship.
    pub ship: ShipParams,
    /// Propeller rate used [rps].
    pub propeller_rps: f64,
    /// True when the rate is the computed self-propulsion value.
    pub self_propelled: bool,
    /// What resolving changed in the scenario's definition, for the user to read.
    pub notes: Vec<String>,
}

/// A resolved scenario as text, for another process to resolve again (a rank of an MPI job):
/// the scenario's TOML and the resolved ship's, so the receiver reads no file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioText {
    /// The scenario's TOML ([`ScenarioSpec::to_toml`]).
    pub scenario: String,
    /// The ship's TOML (the resolved ship, not the name it was given by).
    pub ship: String,
}

impl ScenarioText {
    /// `sc` as text.
    pub fn of(sc: &Scenario) -> Result<ScenarioText> {
        let ship = toml::to_string(&sc.ship)
            .map_err(|e| Error::Runtime(format!("cannot encode the ship: {e}")))?;
        Ok(ScenarioText {
            scenario: sc.spec.to_toml()?,
            ship,
        })
    }

    /// The scenario again, resolved as the sender resolved it.
    pub fn resolve(&self) -> Result<Scenario> {
        let origin = Path::new("<the sender's scenario>");
        let spec = ScenarioSpec::from_toml(&self.scenario, origin)?;
        let ship = toml::from_str(&self.ship).map_err(|e| Error::Parse {
            path: origin.to_path_buf(),
            message: format!("the sender's ship: {e}"),
        })?;
        Scenario::resolve(spec, Some(ship), None)
    }
}

impl Scenario {
    /// Validates `spec`, loads its ship (unless `ship` overrides it) and computes the propeller
    /// rate.
    pub fn resolve(
        mut spec: ScenarioSpec,
        ship: Option<ShipParams>,
        base: Option<&Path>,
    ) -> Result<Self> {
        let mut notes = Vec::new();
        // One rule for files and --duration alike: a run shorter than t_D applies the track
        // bound from its end.
        let (t_d, end) = (spec.cost.track_bound_after_s, spec.simulation.duration_s);
        if t_d.is_finite() && end.is_finite() && t_d > end {
            spec.cost.track_bound_after_s = end;
            notes.push(format!(
                "cost.track_bound_after_s = {t_d} s is past the run's end \
                 (simulation.duration_s = {end} s): the track bound applies from {end} s"
            ));
        }
        let ship = match ship {
            Some(s) => s,
            None => load_ship(&spec.ship, base)?,
        };
        ship.validate()?;
        validate_spec(&spec)?;
        let u0 = spec.initial.speed_kn * KNOT;
        let (propeller_rps, self_propelled) = match spec.propeller.rps {
            Some(n) => {
                // Below 0.1 rps the advance ratio u (1 − w_P) / (n D_P) of any ship in range
                // grows past where the thrust polynomial means anything (and overflows as n → 0).
                if !(n.is_finite() && (0.1..=50.0).contains(&n)) {
                    return Err(Error::field("propeller.rps", n, "[0.1, 50] rps"));
                }
                (n, false)
            }
            None => {
                let rate = ship::self_propulsion_rps(&ship, u0).map_err(|e| {
                    e.advise(
                        "give the rate as propeller.rps in the scenario file ([propeller] rps = N)",
                    )
                })?;
                (rate, true)
            }
        };
        Ok(Scenario {
            spec,
            ship,
            propeller_rps,
            self_propelled,
            notes,
        })
    }

    /// Number of RK4 steps N = round(duration / dt).
    pub fn steps(&self) -> usize {
        steps_of(&self.spec.simulation)
    }

    /// Simulated length of a run, N·dt [s] (the duration rounded to whole steps).
    pub fn run_length_s(&self) -> f64 {
        self.steps() as f64 * self.spec.simulation.dt_s
    }

    /// Initial speed U0 = √(u0² + v0²) [m/s].
    pub fn initial_speed(&self) -> f64 {
        let u0 = self.spec.initial.speed_kn * KNOT;
        u0.hypot(self.spec.initial.sway_ms)
    }
}

fn steps_of(sim: &SimulationSpec) -> usize {
    count(sim.duration_s / sim.dt_s)
}

/// The allowed run length `simulation.duration_s` [s] (and of every flag that sets it).
pub const DURATION_RANGE_S: (f64, f64) = (10.0, 1e5);

fn in_range(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(Error::field(field, v, format!("[{lo}, {hi}] {unit}")))
    }
}

/// Checks every numeric field of a scenario against its allowed range.
pub fn validate_spec(s: &ScenarioSpec) -> Result<()> {
    // The fields others are checked against come first, so a bad one is named itself.
    let sim = &s.simulation;
    in_range("simulation.dt_s", sim.dt_s, 0.001, 1.0, "s")?;
    let (shortest, longest) = DURATION_RANGE_S;
    in_range(
        "simulation.duration_s",
        sim.duration_s,
        shortest,
        longest,
        "s",
    )?;
    in_range(
        "steering.max_angle_deg",
        s.steering.max_angle_deg,
        1.0,
        45.0,
        "deg",
    )?;
    in_range(
        "steering.max_rate_degs",
        s.steering.max_rate_degs,
        0.1,
        20.0,
        "deg/s",
    )?;
    let i = &s.initial;
    in_range("initial.x_m", i.x_m, -1e7, 1e7, "m")?;
    in_range("initial.y_m", i.y_m, -1e7, 1e7, "m")?;
    in_range("initial.heading_deg", i.heading_deg, -360.0, 360.0, "deg")?;
    in_range("initial.speed_kn", i.speed_kn, 1.0, 40.0, "kn")?;
    in_range("initial.sway_ms", i.sway_ms, -5.0, 5.0, "m/s")?;
    in_range("initial.yaw_rate_degs", i.yaw_rate_degs, -2.0, 2.0, "deg/s")?;
    in_range(
        "initial.rudder_deg",
        i.rudder_deg,
        -s.steering.max_angle_deg,
        s.steering.max_angle_deg,
        "deg (within steering.max_angle_deg)",
    )?;
    s.disturbances().validate("")?;
    let mut previous = 0.0;
    for (i, c) in s.changes.iter().enumerate() {
        in_range(
            &format!("changes[{i}].at_s"),
            c.at_s,
            previous + s.simulation.dt_s,
            1e5,
            "s (after the previous change; a change after the run's end never happens)",
        )?;
        previous = c.at_s;
    }
    for (i, (_, sea)) in s.sea_schedule().iter().enumerate().skip(1) {
        sea.validate(&format!("changes[{}].", i - 1))?;
    }
    s.path.legs::<f64>()?;

    let steps = steps_of(sim);
    if steps > 10_000_000 {
        return Err(Error::field(
            "simulation.duration_s",
            sim.duration_s,
            format!("at most 1e7 steps of dt = {} s", sim.dt_s),
        ));
    }

    let c = &s.controller;
    in_range("controller.epsilon", c.epsilon, 0.0, 1.0, "rad/s")?;
    validate_bounds(&c.lower, &c.upper)?;
    validate_gains("controller.baseline_gains", &c.baseline_gains)?;

    let cost = &s.cost;
    for (k, &l) in cost.lambda.iter().enumerate() {
        in_range(&format!("cost.lambda[{k}]"), l, 0.0, 1e9, "(SI units)")?;
    }
    if !(1..=MAX_CHATTER_WINDOW).contains(&cost.chatter_window_steps) {
        return Err(Error::field(
            "cost.chatter_window_steps",
            cost.chatter_window_steps,
            format!("1 to {MAX_CHATTER_WINDOW} steps"),
        ));
    }
    in_range(
        "cost.chatter_target_deg",
        cost.chatter_target_deg,
        1e-6,
        100.0,
        "deg",
    )?;
    in_range("cost.runaway_track_m", cost.runaway_track_m, 1.0, 1e6, "m")?;
    in_range(
        "cost.track_bound_m",
        cost.track_bound_m,
        0.1,
        cost.runaway_track_m,
        "m (up to cost.runaway_track_m)",
    )?;
    in_range(
        "cost.track_bound_after_s",
        cost.track_bound_after_s,
        0.0,
        1e5,
        "s (past simulation.duration_s it is moved to the run's end)",
    )?;
    in_range(
        "cost.runaway_yaw_rate_degs",
        cost.runaway_yaw_rate_degs,
        0.01,
        20.0,
        "deg/s",
    )?;
    in_range(
        "cost.settle_threshold_m",
        cost.settle_threshold_m,
        0.1,
        1e5,
        "m",
    )?;
    Ok(())
}

/// Checks a gain vector: every gain in (0, [`MAX_GAIN`]], and k3 ≤ k4 (docs/model.md §4).
pub fn validate_gains(field: &str, k: &Gains) -> Result<()> {
    for (i, &g) in k.iter().enumerate() {
        if !(g.is_finite() && g > 0.0 && g <= MAX_GAIN) {
            return Err(Error::field(
                format!("{field}[{i}] (k{i})"),
                g,
                format!("(0, {MAX_GAIN:e}] (the controller's gain ceiling)"),
            ));
        }
    }
    if k.k3() > k.k4() {
        return Err(Error::field(
            format!("{field}[3] (k3)"),
            k[3],
            format!("<= k4 = {} (the ISMC needs k3 <= k4)", k[4]),
        ));
    }
    Ok(())
}

/// Checks DE bounds: 0 < lower < upper, finite, and lo3 ≤ lo4, hi3 ≤ hi4 so the k3 ↔ k4 swap
/// repair stays inside the box (docs/model.md §4).
pub fn validate_bounds(lower: &[f64; 6], upper: &[f64; 6]) -> Result<()> {
    for i in 0..6 {
        if !(lower[i].is_finite() && lower[i] > 0.0) {
            return Err(Error::field(
                format!("controller.lower[{i}] (k{i})"),
                lower[i],
                "a finite number > 0",
            ));
        }
        if !(upper[i].is_finite() && upper[i] > lower[i] && upper[i] <= MAX_GAIN) {
            return Err(Error::field(
                format!("controller.upper[{i}] (k{i})"),
                upper[i],
                format!(
                    "(controller.lower[{i}] = {}, {MAX_GAIN:e}] (the controller's gain ceiling)",
                    lower[i]
                ),
            ));
        }
    }
    if lower[3] > lower[4] {
        return Err(Error::field(
            "controller.lower[3] (k3)",
            lower[3],
            format!("<= controller.lower[4] = {} (k3 <= k4 repair)", lower[4]),
        ));
    }
    if upper[3] > upper[4] {
        return Err(Error::field(
            "controller.upper[3] (k3)",
            upper[3],
            format!("<= controller.upper[4] = {} (k3 <= k4 repair)", upper[4]),
        ));
    }
    Ok(())
}

/// The text a run's checkpoint digest hashes for its scenario: the scenario's TOML with the
/// ensemble of a robust tune as its last table and no DE table. Frozen: run folders written by
/// earlier versions hash the same text, so their checkpoints resume.
pub fn digest_text(spec: &ScenarioSpec, ensemble: Option<&EnsembleSpec>) -> Result<String> {
    /// The layout the digest was defined on: the scenario's tables, then `[ensemble]`.
    #[derive(Serialize)]
    struct DigestV1<'a> {
        #[serde(flatten)]
        spec: &'a ScenarioSpec,
        #[serde(skip_serializing_if = "Option::is_none")]
        ensemble: Option<&'a EnsembleSpec>,
    }
    toml::to_string(&DigestV1 { spec, ensemble })
        .map_err(|e| Error::Runtime(format!("cannot write TOML: {e}")))
}
