//! Standard manoeuvres: the turning circle and the zig-zag test (docs/model.md §2; the definitions are
//! those of the project's validation reference, `tests/data/README.md`, and of its
//! independent implementation `tests/data/scripts/mmg_ref.py`: `Rudder`, `rk4_step`, `turning`,
//! `turning_metrics`, `zigzag`, `zigzag_metrics`).
//!
//! # The run
//! Calm water from a straight, steady approach: x = y = ψ = 0, u = u0 (the approach speed
//! through the water), v = r = δ = 0, and the propeller held at the self-propulsion rate n_P
//! that gives X = 0 at u0 ([`self_propulsion_rps`]). The ship is the MMG model of
//! [`crate::model::ship::mmg`] (equations of motion at midship with the exact x_G coupling) through
//! [`plant_rates`]; the only force besides hull, propeller and rudder would be the still-air
//! drag of the wind model, which the standard method leaves out of its manoeuvring
//! predictions, so it is switched off here (see [`still_water`]).
//!
//! The rudder is not controlled but prescribed ([`RudderRamp`]): from its current angle it
//! moves towards the command at the constant rate δ̇ (no actuator lag), then holds:
//!
//! ```text
//! δ(t_k + τ) = δ_c                          if |δ_c − δ_k| ≤ δ̇ τ
//!            = δ_k + sign(δ_c − δ_k) δ̇ τ    otherwise,      0 ≤ τ ≤ dt
//! ```
//!
//! evaluated exactly at each RK4 stage time (τ = 0, dt/2, dt), so the stages see the true
//! piecewise-linear δ(t). The command δ_c changes only at step ends. Integration is classical
//! RK4 with a fixed step (default dt = 0.05 s, as the reference), t_k = k·dt.
//!
//! # Turning circle ([`turning`])
//! The command is δ_c = the rudder angle (+ = starboard) from t = 0. The run lasts 40 L/U0 (or
//! the given length) and stops early once |ψ| > 1080°. With s = sign(ψ at the end) and the
//! heading change Δψ = s ψ, measured on the **midship** track from the start of rudder
//! execution (t = 0), each by linear interpolation between the two step ends that bracket the
//! angle:
//! - advance: x at Δψ = 90° [m];
//! - transfer: s·y at Δψ = 90° [m];
//! - tactical diameter: s·y at Δψ = 180° [m];
//! - t90, t180: the times of Δψ = 90° and 180° [s].
//!
//! Steady values average the step-end samples whose Δψ lies within the last 360° of the run
//! (Δψ ≥ Δψ_end − 360°):
//! - U_s = mean √(u² + v²), r_s = mean |r|;
//! - steady turning diameter D_s = 2 U_s / r_s [m];
//! - speed loss 100 (1 − U_s/u0) [%];
//! - steady drift angle = mean of atan2(−s v, u) [deg].
//!
//! # Zig-zag ([`zigzag`])
//! The |A|/|ψ_A| test (IMO MSC.137(76); ITTC 7.5-04-02-01): the rudder goes to side·|A| at
//! t = 0, side = +1 (starboard first) if A > 0 and −1 if A < 0. At the end of each step, if
//! side·ψ ≥ ψ_A, the command reverses to −side·|A| and side changes sign (a **reversal**; its
//! time is that step end, so reversals are resolved to dt). The run stops after the fifth
//! reversal or after 60 L/U0. With s the sign of A:
//! - reversal times: the step ends at which the heading reaches the threshold, counted from the
//!   first rudder execute at t = 0 (the first reversal is the time to reach ψ_A);
//! - first overshoot: max(s ψ) − ψ_A over the samples between the first and second reversals;
//! - second overshoot: max(−s ψ) − ψ_A between the second and third reversals;
//! - time to check yaw: from a reversal to the following overshoot peak.
//!
//! Units: metres, seconds, knots and degrees in options and results (as their names say),
//! SI and radians inside.

use serde::{Deserialize, Serialize};

use crate::model::env::{Disturbances, EnvConsts};
use crate::model::ship::{self_propulsion_rps, MmgConsts, ShipParams};
use crate::numerics::error::{Error, Result};
use crate::numerics::real::{Real, Scalar};
use crate::numerics::KNOT;
use crate::sim::{plant_rates, State};

/// Turning stops once the heading has changed by more than this [deg] (three full circles).
pub const TURNING_MAX_HEADING_DEG: f64 = 1080.0;
/// Default turning run length in ship lengths travelled at the approach speed (40 L/U0).
pub const TURNING_RUN_LENGTHS: f64 = 40.0;
/// Default zig-zag run length in ship lengths travelled at the approach speed (60 L/U0).
pub const ZIGZAG_RUN_LENGTHS: f64 = 60.0;
/// A zig-zag run stops after this many rudder reversals (three are measured).
pub const ZIGZAG_REVERSALS: usize = 5;
/// The largest number of RK4 steps one manoeuvre may take (keeps the stored series below
/// ~130 MB); longer runs are refused with a message naming dt and the run length.
pub const MAX_STEPS: usize = 2_000_000;

/// Default step of the manoeuvres [s]: the reference's; turning indices agree to 2 mm between
/// dt = 0.05 and 0.5 s (the validation notes in tests/data/README.md (§2.3)), zig-zag reversals are resolved to dt.
pub const DEFAULT_DT_S: f64 = 0.05;

/// Options of a turning-circle test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurningOptions {
    /// Rudder angle [deg]; + turns to starboard. |δ| in [1, 35]; typically ±35.
    pub rudder_deg: f64,
    /// Approach speed through the water u0 [kn], in [1, 40]; default the ship's
    /// `trial_speed_kn`.
    pub speed_kn: f64,
    /// Rudder rate [deg/s], in [0.1, 20]; default the ship's `trial_rudder_rate_degs`
    /// (KVLCC2: 1.76, the MMG paper's full-scale rate).
    pub rudder_rate_degs: f64,
    /// RK4 step [s], in [0.001, 1]; default 0.05.
    pub dt_s: f64,
    /// Run length [s]; `None` means 40 L/U0. The run also stops once |ψ| > 1080°.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_length_s: Option<f64>,
    /// Propeller rate [rps], in [0.1, 50]; `None` means the self-propulsion rate at u0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub propeller_rps: Option<f64>,
}

impl TurningOptions {
    /// The standard 35° starboard turn of `ship` at its trial speed and rudder rate.
    pub fn for_ship(ship: &ShipParams) -> Self {
        TurningOptions {
            rudder_deg: 35.0,
            speed_kn: ship.trial_speed_kn,
            rudder_rate_degs: ship.trial_rudder_rate_degs,
            dt_s: DEFAULT_DT_S,
            run_length_s: None,
            propeller_rps: None,
        }
    }

    /// The same options with another rudder angle [deg] (+ = starboard).
    pub fn with_rudder(mut self, rudder_deg: f64) -> Self {
        self.rudder_deg = rudder_deg;
        self
    }
}

/// Options of a zig-zag test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZigzagOptions {
    /// Rudder angle A [deg]: the rudder swings between ±|A|, starboard first if A > 0, port
    /// first if A < 0. |A| in [1, 35]; typically 10 or 20.
    pub rudder_deg: f64,
    /// Heading threshold ψ_A [deg] at which the rudder reverses, in [1, 45]; default |A| (the
    /// 10/10 and 20/20 tests).
    pub heading_deg: f64,
    /// Approach speed through the water u0 [kn], in [1, 40]; default the ship's trial speed.
    pub speed_kn: f64,
    /// Rudder rate [deg/s], in [0.1, 20]; default the ship's trial rudder rate.
    pub rudder_rate_degs: f64,
    /// RK4 step [s], in [0.001, 1]; default 0.05. Reversals are resolved to dt.
    pub dt_s: f64,
    /// Run length [s]; `None` means 60 L/U0. The run also stops after the fifth reversal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_length_s: Option<f64>,
    /// Propeller rate [rps], in [0.1, 50]; `None` means the self-propulsion rate at u0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub propeller_rps: Option<f64>,
}

impl ZigzagOptions {
    /// The |A|/|A| zig-zag of `ship` at its trial speed and rudder rate (A = 10 gives the
    /// starboard-first 10/10 test, A = −20 the port-first 20/20).
    pub fn for_ship(ship: &ShipParams, rudder_deg: f64) -> Self {
        ZigzagOptions {
            rudder_deg,
            heading_deg: rudder_deg.abs(),
            speed_kn: ship.trial_speed_kn,
            rudder_rate_degs: ship.trial_rudder_rate_degs,
            dt_s: DEFAULT_DT_S,
            run_length_s: None,
            propeller_rps: None,
        }
    }
}

/// Turning-circle measures (definitions in the module doc) and the inputs that produced them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TurningResult {
    /// Ship name.
    pub ship: String,
    /// L_pp [m] (the `_l` fields are lengths over it).
    pub lpp_m: f64,
    /// Rudder angle [deg] (+ = starboard).
    pub rudder_deg: f64,
    /// Approach speed [kn].
    pub speed_kn: f64,
    /// Approach speed u0 [m/s].
    pub approach_speed_ms: f64,
    /// Rudder rate [deg/s].
    pub rudder_rate_degs: f64,
    /// RK4 step [s].
    pub dt_s: f64,
    /// Self-propulsion propeller rate at the approach speed, held constant [rps].
    pub propeller_rps: f64,
    /// Time actually run [s].
    pub duration_s: f64,
    /// Heading change at the end of the run, s·ψ [deg].
    pub final_heading_change_deg: f64,
    /// Advance: x of midship at 90° heading change [m].
    pub advance_m: f64,
    /// Transfer: lateral offset of midship at 90° heading change [m].
    pub transfer_m: f64,
    /// Tactical diameter: lateral offset of midship at 180° heading change [m].
    pub tactical_diameter_m: f64,
    /// Steady turning diameter 2 U_s / r_s [m].
    pub steady_diameter_m: f64,
    /// Advance over L_pp [-].
    pub advance_l: f64,
    /// Transfer over L_pp [-].
    pub transfer_l: f64,
    /// Tactical diameter over L_pp [-].
    pub tactical_diameter_l: f64,
    /// Steady turning diameter over L_pp [-].
    pub steady_diameter_l: f64,
    /// Steady speed loss 100 (1 − U_s/u0) [%].
    pub speed_loss_pct: f64,
    /// Time to 90° heading change [s].
    pub t90_s: f64,
    /// Time to 180° heading change [s].
    pub t180_s: f64,
    /// Steady speed U_s [m/s].
    pub steady_speed_ms: f64,
    /// Steady yaw rate r_s (magnitude) [deg/s].
    pub steady_yaw_rate_degs: f64,
    /// Steady drift angle at midship (positive: bow inside the circle) [deg].
    pub steady_drift_deg: f64,
}

/// Zig-zag measures (definitions in the module doc) and the inputs that produced them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZigzagResult {
    /// Ship name.
    pub ship: String,
    /// Rudder angle A [deg] (+ = starboard first).
    pub rudder_deg: f64,
    /// Heading threshold ψ_A [deg].
    pub heading_deg: f64,
    /// Approach speed [kn].
    pub speed_kn: f64,
    /// Approach speed u0 [m/s].
    pub approach_speed_ms: f64,
    /// Rudder rate [deg/s].
    pub rudder_rate_degs: f64,
    /// RK4 step [s].
    pub dt_s: f64,
    /// Self-propulsion propeller rate at the approach speed, held constant [rps].
    pub propeller_rps: f64,
    /// Time actually run [s].
    pub duration_s: f64,
    /// First overshoot angle [deg].
    pub first_overshoot_deg: f64,
    /// Second overshoot angle [deg].
    pub second_overshoot_deg: f64,
    /// First rudder reversal: the heading first reaches the threshold [s].
    pub first_reversal_s: f64,
    /// Second rudder reversal [s].
    pub second_reversal_s: f64,
    /// Third rudder reversal [s].
    pub third_reversal_s: f64,
    /// Time of the first overshoot peak [s].
    pub first_peak_s: f64,
    /// Time of the second overshoot peak [s].
    pub second_peak_s: f64,
    /// First time to check yaw: first reversal to first peak [s].
    pub first_check_yaw_s: f64,
    /// Second time to check yaw: second reversal to second peak [s].
    pub second_check_yaw_s: f64,
    /// Every reversal time of the run [s] (up to five).
    pub reversals_s: Vec<f64>,
}

/// One step-end sample of a manoeuvre, in SI units and radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ManeuverSample {
    /// t_k = k·dt [s].
    pub t: f64,
    /// North position of midship [m].
    pub x: f64,
    /// East position of midship [m].
    pub y: f64,
    /// Heading ψ [rad] (not wrapped).
    pub psi: f64,
    /// Surge through the water [m/s].
    pub u: f64,
    /// Sway of midship through the water [m/s].
    pub v: f64,
    /// Yaw rate [rad/s].
    pub r: f64,
    /// Rudder angle [rad].
    pub delta: f64,
}

/// The step-end samples of a manoeuvre, k = 0 (the approach state) to the end.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ManeuverSeries {
    /// The samples, one per step end.
    pub samples: Vec<ManeuverSample>,
}

/// A turning circle: its measures and its time series.
#[derive(Debug, Clone, PartialEq)]
pub struct TurningRun {
    /// The measures.
    pub result: TurningResult,
    /// Every step end.
    pub series: ManeuverSeries,
}

/// A zig-zag test: its measures and its time series.
#[derive(Debug, Clone, PartialEq)]
pub struct ZigzagRun {
    /// The measures.
    pub result: ZigzagResult,
    /// Every step end.
    pub series: ManeuverSeries,
}

/// A rate-limited rudder moving at a constant rate towards its command (the validation notes in tests/data/README.md (§2.1)).
/// Between command changes δ(t) is exactly piecewise linear, so RK4 stages evaluate it
/// exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RudderRamp<T> {
    /// Rudder rate δ̇ > 0 [rad/s].
    pub rate: T,
    /// Angle at the start of the current step δ_k [rad].
    pub delta: T,
    /// Commanded angle δ_c [rad].
    pub command: T,
}

impl<T: Real> RudderRamp<T> {
    /// A rudder at rest at `delta` [rad], moving at `rate` [rad/s] once commanded.
    pub fn new(rate: T, delta: T) -> Self {
        RudderRamp {
            rate,
            delta,
            command: delta,
        }
    }

    /// The angle `tau` seconds after the start of the current step (0 ≤ τ ≤ dt) [rad].
    #[inline(always)]
    pub fn at(&self, tau: T) -> T {
        let diff = self.command - self.delta;
        let travel = self.rate * tau;
        let reached = diff.abs().le(travel);
        // Sign of the remaining travel, with the command already reached covering diff = 0.
        let towards = T::select(diff.gt(T::zero()), travel, -travel);
        T::select(reached, self.command, self.delta + towards)
    }

    /// Moves to the end of a step of length `dt`.
    #[inline(always)]
    pub fn advance(&mut self, dt: T) {
        self.delta = self.at(dt);
    }
}

/// The open-loop right-hand side: the plant with every force at rudder angle `delta`; δ is
/// prescribed (its rate here is zero) and the controller integrator is idle.
#[inline(always)]
fn open_loop_rates<T: Real>(
    ship: &MmgConsts<T>,
    env: &EnvConsts<T>,
    s: &State<T>,
    delta: T,
    t: T,
) -> State<T> {
    let p = plant_rates(ship, env, s, delta, t);
    State {
        x: p.position[0],
        y: p.position[1],
        psi: s.r,
        u: p.acc[0],
        v: p.acc[1],
        r: p.acc[2],
        delta: T::zero(),
        integ: T::zero(),
    }
}

/// One classical RK4 step of the ship with a prescribed rudder, from step index `k`
/// (t_k = k·dt): the stages see δ(t_k), δ(t_k + dt/2) (twice) and δ(t_k + dt) from `rudder`,
/// which is then moved to the step end; the returned state carries that δ.
///
/// `env` may hold any sea (the manoeuvres use [`still_water`]): the same open-loop ship can be
/// put in wind, waves or current.
#[inline(always)]
pub fn open_loop_step<T: Real>(
    ship: &MmgConsts<T>,
    env: &EnvConsts<T>,
    s: &State<T>,
    rudder: &mut RudderRamp<T>,
    k: usize,
    dt: T,
) -> State<T> {
    let half = dt * T::from_f64(0.5);
    let t0 = T::from_f64(k as f64) * dt;
    let k1 = open_loop_rates(ship, env, s, rudder.at(T::zero()), t0);
    let k2 = open_loop_rates(
        ship,
        env,
        &s.add_scaled(&k1, half),
        rudder.at(half),
        t0 + half,
    );
    let k3 = open_loop_rates(
        ship,
        env,
        &s.add_scaled(&k2, half),
        rudder.at(half),
        t0 + half,
    );
    let k4 = open_loop_rates(ship, env, &s.add_scaled(&k3, dt), rudder.at(dt), t0 + dt);
    let mut next = s.rk4_combine([&k1, &k2, &k3, &k4], dt);
    rudder.advance(dt);
    next.delta = rudder.delta;
    next
}

/// The sea of the standard manoeuvres: no wind, waves or current, and no air resistance.
///
/// [`Disturbances::calm`] is still air, and the wind model forms the relative wind from the
/// ship's own velocity, so a moving ship would still feel a head wind of its own speed (0.9 %
/// of the hull resistance for KVLCC2 at 15.5 kn, 2.2 % for container5446 at 20 kn). The MMG
/// standard method's manoeuvring predictions, and the reference numbers, are hull + propeller
/// + rudder only.
pub fn still_water<T: Real>(ship: &ShipParams) -> EnvConsts<T> {
    let mut env = EnvConsts::new(&Disturbances::calm(), ship);
    env.wind_factors = [T::zero(); 3];
    env
}

fn check_range(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Error::field(field, value, format!("[{lo}, {hi}] {unit}")))
    }
}

fn check_rudder(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && (1.0..=35.0).contains(&value.abs()) {
        Ok(())
    } else {
        Err(Error::field(
            field,
            value,
            "1 to 35 deg in magnitude (+ starboard, − port)",
        ))
    }
}

/// The common inputs of both manoeuvres, checked and converted to SI.
struct Setup {
    u0: f64,
    n_rps: f64,
    rate: f64,
    dt: f64,
    /// Steps run while t_k < end_s − 1e-9 (the reference's loop condition).
    end_s: f64,
}

/// What both manoeuvres set the same way (their options' common fields).
struct Common {
    speed_kn: f64,
    rudder_rate_degs: f64,
    dt: f64,
    run_length_s: Option<f64>,
    propeller_rps: Option<f64>,
}

fn setup(ship: &ShipParams, prefix: &str, common: Common, default_lengths: f64) -> Result<Setup> {
    let Common {
        speed_kn,
        rudder_rate_degs: rate_degs,
        dt,
        run_length_s,
        propeller_rps,
    } = common;
    ship.validate()?;
    check_range(&format!("{prefix}.speed_kn"), speed_kn, 1.0, 40.0, "kn")?;
    check_range(
        &format!("{prefix}.rudder_rate_degs"),
        rate_degs,
        0.1,
        20.0,
        "deg/s",
    )?;
    check_range(&format!("{prefix}.dt_s"), dt, 0.001, 1.0, "s")?;
    let u0 = speed_kn * KNOT;
    let run = match run_length_s {
        Some(t) => {
            if !(t.is_finite() && t > 0.0 && t <= 1e6) {
                return Err(Error::field(
                    format!("{prefix}.run_length_s"),
                    t,
                    "(0, 1e6] s",
                ));
            }
            t
        }
        None => default_lengths * ship.lpp / u0,
    };
    let steps = run / dt;
    if steps > MAX_STEPS as f64 {
        return Err(Error::Invalid(format!(
            "{prefix}: a run of {run:.1} s at dt_s = {dt} s takes {steps:.0} steps, more than \
             the {MAX_STEPS} allowed: use a larger {prefix}.dt_s or a shorter \
             {prefix}.run_length_s"
        )));
    }
    let n_rps = match propeller_rps {
        Some(n) => {
            check_range(&format!("{prefix}.propeller_rps"), n, 0.1, 50.0, "rps")?;
            n
        }
        None => self_propulsion_rps(ship, u0)
            .map_err(|e| e.advise(&format!("give the rate ({prefix}.propeller_rps)")))?,
    };
    Ok(Setup {
        u0,
        n_rps,
        rate: rate_degs.to_radians(),
        dt,
        end_s: run,
    })
}

/// The ship, sea and rudder of one manoeuvre, stepped in precision `T`.
struct Runner<T> {
    ship: MmgConsts<T>,
    env: EnvConsts<T>,
    state: State<T>,
    rudder: RudderRamp<T>,
    dt: T,
    dt_f64: f64,
    u0: f64,
    step: usize,
}

impl<T: Scalar> Runner<T> {
    fn new(ship: &ShipParams, s: &Setup, command: f64) -> Self {
        let f = T::from_f64;
        let mut rudder = RudderRamp::new(f(s.rate), T::zero());
        rudder.command = f(command);
        Runner {
            ship: MmgConsts::new(ship, s.n_rps),
            env: still_water(ship),
            state: State {
                x: T::zero(),
                y: T::zero(),
                psi: T::zero(),
                u: f(s.u0),
                v: T::zero(),
                r: T::zero(),
                delta: T::zero(),
                integ: T::zero(),
            },
            rudder,
            dt: f(s.dt),
            dt_f64: s.dt,
            u0: s.u0,
            step: 0,
        }
    }

    fn sample(&self) -> ManeuverSample {
        let s = &self.state;
        ManeuverSample {
            t: self.step as f64 * self.dt_f64,
            x: s.x.to_f64(),
            y: s.y.to_f64(),
            psi: s.psi.to_f64(),
            u: s.u.to_f64(),
            v: s.v.to_f64(),
            r: s.r.to_f64(),
            delta: s.delta.to_f64(),
        }
    }

    /// True while the next step starts before the end of the run.
    fn going(&self, s: &Setup) -> bool {
        (self.step as f64) * self.dt_f64 < s.end_s - 1e-9
    }

    /// One step; an error once the state leaves every plausible bound (which also catches a
    /// non-finite state, as the comparisons fail for NaN).
    fn step(&mut self) -> Result<ManeuverSample> {
        self.state = open_loop_step(
            &self.ship,
            &self.env,
            &self.state,
            &mut self.rudder,
            self.step,
            self.dt,
        );
        self.step += 1;
        let s = self.sample();
        let bound = 2.0 * self.u0 + 1.0;
        let plausible = s.u.abs() <= bound
            && s.v.abs() <= bound
            && s.r.abs() <= 1.0
            && s.x.abs() <= 1e8
            && s.y.abs() <= 1e8;
        if !plausible {
            return Err(Error::Runtime(format!(
                "the manoeuvre diverged at t = {:.2} s (u = {}, v = {} m/s, r = {} rad/s)",
                s.t, s.u, s.v, s.r
            )));
        }
        Ok(s)
    }
}

/// Runs a turning circle in `f64` and returns its measures.
pub fn turning(ship: &ShipParams, opts: &TurningOptions) -> Result<TurningResult> {
    turning_run::<f64>(ship, opts).map(|run| run.result)
}

/// Runs a turning circle in precision `T` and returns its measures and every step end.
pub fn turning_run<T: Scalar>(ship: &ShipParams, opts: &TurningOptions) -> Result<TurningRun> {
    check_rudder("turning.rudder_deg", opts.rudder_deg)?;
    let common = Common {
        speed_kn: opts.speed_kn,
        rudder_rate_degs: opts.rudder_rate_degs,
        dt: opts.dt_s,
        run_length_s: opts.run_length_s,
        propeller_rps: opts.propeller_rps,
    };
    let s = setup(ship, "turning", common, TURNING_RUN_LENGTHS)?;
    let mut run = Runner::<T>::new(ship, &s, opts.rudder_deg.to_radians());
    let mut samples = vec![run.sample()];
    let max_heading = TURNING_MAX_HEADING_DEG.to_radians();
    while run.going(&s) {
        let sample = run.step()?;
        samples.push(sample);
        if sample.psi.abs() > max_heading {
            break;
        }
    }
    let m = turning_metrics(&samples, ship.lpp, s.u0)?;
    let last = samples[samples.len() - 1];
    let result = TurningResult {
        ship: ship.name.clone(),
        lpp_m: ship.lpp,
        rudder_deg: opts.rudder_deg,
        speed_kn: opts.speed_kn,
        approach_speed_ms: s.u0,
        rudder_rate_degs: opts.rudder_rate_degs,
        dt_s: s.dt,
        propeller_rps: s.n_rps,
        duration_s: last.t,
        final_heading_change_deg: m.final_heading_change.to_degrees(),
        advance_m: m.advance,
        transfer_m: m.transfer,
        tactical_diameter_m: m.tactical,
        steady_diameter_m: m.steady_diameter,
        advance_l: m.advance / ship.lpp,
        transfer_l: m.transfer / ship.lpp,
        tactical_diameter_l: m.tactical / ship.lpp,
        steady_diameter_l: m.steady_diameter / ship.lpp,
        speed_loss_pct: 100.0 * (1.0 - m.steady_speed / s.u0),
        t90_s: m.t90,
        t180_s: m.t180,
        steady_speed_ms: m.steady_speed,
        steady_yaw_rate_degs: m.steady_yaw_rate.to_degrees(),
        steady_drift_deg: m.steady_drift.to_degrees(),
    };
    Ok(TurningRun {
        result,
        series: ManeuverSeries { samples },
    })
}

/// The turning measures in SI units and radians.
struct TurningMetrics {
    final_heading_change: f64,
    advance: f64,
    transfer: f64,
    tactical: f64,
    t90: f64,
    t180: f64,
    steady_diameter: f64,
    steady_speed: f64,
    steady_yaw_rate: f64,
    steady_drift: f64,
}

fn turning_metrics(h: &[ManeuverSample], lpp: f64, u0: f64) -> Result<TurningMetrics> {
    let end = h[h.len() - 1];
    let side = if end.psi > 0.0 { 1.0 } else { -1.0 };
    let turned = side * end.psi;
    let too_short = |need_deg: f64, what: &str| {
        Error::Invalid(format!(
            "turning: the heading changed only {:.1} deg in {:.1} s ({:.1} L/U0); {what} needs \
             {need_deg} deg: give a longer turning.run_length_s",
            turned.to_degrees(),
            end.t,
            end.t * u0 / lpp,
        ))
    };
    // First step end at or past the angle, interpolated linearly with the one before.
    let at = |angle: f64, value: fn(&ManeuverSample) -> f64| -> Option<f64> {
        let i = h.iter().position(|s| side * s.psi >= angle)?;
        if i == 0 {
            return Some(value(&h[0]));
        }
        let (a, b) = (&h[i - 1], &h[i]);
        let f = (angle - side * a.psi) / (side * b.psi - side * a.psi);
        Some(value(a) + f * (value(b) - value(a)))
    };
    let quarter = 90f64.to_radians();
    let half = 180f64.to_radians();
    let full = 360f64.to_radians();
    let need = |v: Option<f64>, deg: f64, what: &str| v.ok_or_else(|| too_short(deg, what));
    let advance = need(at(quarter, |s| s.x), 90.0, "the advance")?;
    let transfer = side * need(at(quarter, |s| s.y), 90.0, "the transfer")?;
    let tactical = side * need(at(half, |s| s.y), 180.0, "the tactical diameter")?;
    let t90 = need(at(quarter, |s| s.t), 90.0, "t90")?;
    let t180 = need(at(half, |s| s.t), 180.0, "t180")?;
    if turned < full {
        return Err(too_short(
            360.0,
            "the steady turn (averaged over the last 360 deg)",
        ));
    }

    let (mut n, mut speed, mut yaw, mut drift) = (0usize, 0.0, 0.0, 0.0);
    for s in h.iter().filter(|s| side * s.psi >= turned - full) {
        n += 1;
        speed += s.u.hypot(s.v);
        yaw += s.r.abs();
        drift += (-side * s.v).atan2(s.u);
    }
    let count = n as f64;
    let steady_speed = speed / count;
    let steady_yaw_rate = yaw / count;
    Ok(TurningMetrics {
        final_heading_change: turned,
        advance,
        transfer,
        tactical,
        t90,
        t180,
        steady_diameter: 2.0 * steady_speed / steady_yaw_rate,
        steady_speed,
        steady_yaw_rate,
        steady_drift: drift / count,
    })
}

/// Runs a zig-zag test in `f64` and returns its measures.
pub fn zigzag(ship: &ShipParams, opts: &ZigzagOptions) -> Result<ZigzagResult> {
    zigzag_run::<f64>(ship, opts).map(|run| run.result)
}

/// Runs a zig-zag test in precision `T` and returns its measures and every step end.
pub fn zigzag_run<T: Scalar>(ship: &ShipParams, opts: &ZigzagOptions) -> Result<ZigzagRun> {
    check_rudder("zigzag.rudder_deg", opts.rudder_deg)?;
    check_range("zigzag.heading_deg", opts.heading_deg, 1.0, 45.0, "deg")?;
    let common = Common {
        speed_kn: opts.speed_kn,
        rudder_rate_degs: opts.rudder_rate_degs,
        dt: opts.dt_s,
        run_length_s: opts.run_length_s,
        propeller_rps: opts.propeller_rps,
    };
    let s = setup(ship, "zigzag", common, ZIGZAG_RUN_LENGTHS)?;
    let first = if opts.rudder_deg > 0.0 { 1.0 } else { -1.0 };
    let amplitude = opts.rudder_deg.abs().to_radians();
    let threshold = opts.heading_deg.to_radians();
    let mut side = first;
    let mut run = Runner::<T>::new(ship, &s, side * amplitude);
    let mut samples = vec![run.sample()];
    let mut reversals: Vec<(usize, f64)> = Vec::with_capacity(ZIGZAG_REVERSALS);
    while run.going(&s) && reversals.len() < ZIGZAG_REVERSALS {
        let sample = run.step()?;
        if side * sample.psi >= threshold {
            side = -side;
            run.rudder.command = T::from_f64(side * amplitude);
            reversals.push((samples.len(), sample.t));
        }
        samples.push(sample);
    }
    if reversals.len() < 3 {
        let end = samples[samples.len() - 1].t;
        return Err(Error::Invalid(format!(
            "zigzag: only {} rudder reversal(s) in {end:.1} s; the overshoots need three: give \
             a longer zigzag.run_length_s",
            reversals.len()
        )));
    }
    // The extreme heading between two reversals (both ends included), first peak on ties.
    let peak = |from: usize, to: usize, sign: f64| -> (f64, f64) {
        let mut best = (f64::NEG_INFINITY, 0.0);
        for s in &samples[from..=to] {
            if sign * s.psi > best.0 {
                best = (sign * s.psi, s.t);
            }
        }
        best
    };
    let (psi1, t1) = peak(reversals[0].0, reversals[1].0, first);
    let (psi2, t2) = peak(reversals[1].0, reversals[2].0, -first);
    let result = ZigzagResult {
        ship: ship.name.clone(),
        rudder_deg: opts.rudder_deg,
        heading_deg: opts.heading_deg,
        speed_kn: opts.speed_kn,
        approach_speed_ms: s.u0,
        rudder_rate_degs: opts.rudder_rate_degs,
        dt_s: s.dt,
        propeller_rps: s.n_rps,
        duration_s: samples[samples.len() - 1].t,
        first_overshoot_deg: (psi1 - threshold).to_degrees(),
        second_overshoot_deg: (psi2 - threshold).to_degrees(),
        first_reversal_s: reversals[0].1,
        second_reversal_s: reversals[1].1,
        third_reversal_s: reversals[2].1,
        first_peak_s: t1,
        second_peak_s: t2,
        first_check_yaw_s: t1 - reversals[0].1,
        second_check_yaw_s: t2 - reversals[1].1,
        reversals_s: reversals.iter().map(|r| r.1).collect(),
    };
    Ok(ZigzagRun {
        result,
        series: ManeuverSeries { samples },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_reaches_the_command_and_holds() {
        let mut r = RudderRamp::new(2.0_f64, 0.0);
        r.command = 5.0;
        assert_eq!(r.at(1.0), 2.0);
        assert_eq!(r.at(2.5), 5.0);
        assert_eq!(r.at(3.0), 5.0);
        r.advance(2.0);
        r.command = -1.0;
        assert_eq!(r.at(1.0), 2.0);
        assert_eq!(r.at(10.0), -1.0);
        let held = RudderRamp::new(1.0_f64, 0.3);
        assert_eq!(held.at(0.7), 0.3);
    }

    #[test]
    fn bad_options_name_the_field_and_range() {
        let ship = crate::model::ship::presets::kvlcc2();
        let bad = TurningOptions::for_ship(&ship).with_rudder(50.0);
        let msg = turning(&ship, &bad).unwrap_err().to_string();
        assert!(
            msg.contains("turning.rudder_deg") && msg.contains("35"),
            "{msg}"
        );
        let mut bad = ZigzagOptions::for_ship(&ship, 10.0);
        bad.dt_s = 2.0;
        let msg = zigzag(&ship, &bad).unwrap_err().to_string();
        assert!(
            msg.contains("zigzag.dt_s") && msg.contains("[0.001, 1]"),
            "{msg}"
        );
        let mut bad = TurningOptions::for_ship(&ship);
        bad.speed_kn = f64::NAN;
        assert!(turning(&ship, &bad).is_err());
        let mut short = TurningOptions::for_ship(&ship);
        short.run_length_s = Some(100.0);
        let msg = turning(&ship, &short).unwrap_err().to_string();
        assert!(msg.contains("run_length_s"), "{msg}");
    }

    #[test]
    fn results_serialise_with_the_documented_keys() {
        let ship = crate::model::ship::presets::kvlcc2();
        let turn = serde_json::to_value(turning(&ship, &TurningOptions::for_ship(&ship)).unwrap())
            .unwrap();
        for key in [
            "advance_m",
            "transfer_m",
            "tactical_diameter_m",
            "steady_diameter_m",
            "speed_loss_pct",
            "propeller_rps",
        ] {
            assert!(turn[key].is_number(), "turning result lacks {key}");
        }
        let zz =
            serde_json::to_value(zigzag(&ship, &ZigzagOptions::for_ship(&ship, 10.0)).unwrap())
                .unwrap();
        for key in [
            "first_overshoot_deg",
            "second_overshoot_deg",
            "first_reversal_s",
            "second_reversal_s",
            "third_reversal_s",
            "propeller_rps",
        ] {
            assert!(zz[key].is_number(), "zig-zag result lacks {key}");
        }
    }
}
