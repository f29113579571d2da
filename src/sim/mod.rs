//! The closed loop: ship + disturbances + path + ISMC, integrated with fixed-step classical RK4
//! on the full state (x, y, ψ, u, v, r, δ, I), and the cost sampled after every step (docs/model.md §2,
//! §6).
//!
//! Time is t_k = k·dt from the integer step index (never accumulated); the stage times are t_k,
//! t_k + dt/2 and t_k + dt. The control law is evaluated inside each stage from that stage's
//! state; after each full step δ is clamped to ±δ_max. A polyline's active leg is switched only
//! between steps. One loop ([`Run::advance`]) serves both "cost only" (the [`NoSink`]) and
//! "full time series" (a recording [`Sink`]); the sink decides at compile time whether the
//! extra per-step diagnostics are computed.

pub mod maneuver;
pub mod voyage;

use crate::model::control::{
    ismc_rudder_rate, steering_gear, GainVector, Gains, IsmcOutput, SteeringConsts,
};
use crate::model::cost::{CostAccumulator, CostConsts, CostSample, CostSummary};
use crate::model::env::{wave_forces, wind_forces, EnvConsts};
use crate::model::path::{error_rates, next_leg, path_errors, Leg, PathErrors};
use crate::model::ship::{accelerations, mmg_forces, MmgConsts};
use crate::numerics::real::{sum_of_products, Real, Scalar};

/// The integrated state (positions of midship, velocities through the water).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<T> {
    /// North [m].
    pub x: T,
    /// East [m].
    pub y: T,
    /// Heading ψ [rad] (not wrapped).
    pub psi: T,
    /// Surge through the water [m/s].
    pub u: T,
    /// Sway through the water at midship [m/s].
    pub v: T,
    /// Yaw rate [rad/s].
    pub r: T,
    /// Rudder angle [rad].
    pub delta: T,
    /// ISMC integrator I [s].
    pub integ: T,
}

impl<T: Real> State<T> {
    /// `self + h · d`.
    #[inline(always)]
    pub fn add_scaled(&self, d: &State<T>, h: T) -> State<T> {
        State {
            x: h.mul_add(d.x, self.x),
            y: h.mul_add(d.y, self.y),
            psi: h.mul_add(d.psi, self.psi),
            u: h.mul_add(d.u, self.u),
            v: h.mul_add(d.v, self.v),
            r: h.mul_add(d.r, self.r),
            delta: h.mul_add(d.delta, self.delta),
            integ: h.mul_add(d.integ, self.integ),
        }
    }

    /// The state in another precision (each component by [`Real::from_f64`]).
    pub fn cast<U: Real>(&self) -> State<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        State {
            x: f(self.x),
            y: f(self.y),
            psi: f(self.psi),
            u: f(self.u),
            v: f(self.v),
            r: f(self.r),
            delta: f(self.delta),
            integ: f(self.integ),
        }
    }

    /// The classical RK4 combination `self + dt/6 (k1 + 2 (k2 + k3) + k4)`.
    #[inline(always)]
    pub fn rk4_combine(&self, k: [&State<T>; 4], dt: T) -> State<T> {
        let w = dt / T::from_f64(6.0);
        let two = T::from_f64(2.0);
        let f = |x: T, a: T, b: T, c: T, d: T| w.mul_add(two.mul_add(b + c, a + d), x);
        State {
            x: f(self.x, k[0].x, k[1].x, k[2].x, k[3].x),
            y: f(self.y, k[0].y, k[1].y, k[2].y, k[3].y),
            psi: f(self.psi, k[0].psi, k[1].psi, k[2].psi, k[3].psi),
            u: f(self.u, k[0].u, k[1].u, k[2].u, k[3].u),
            v: f(self.v, k[0].v, k[1].v, k[2].v, k[3].v),
            r: f(self.r, k[0].r, k[1].r, k[2].r, k[3].r),
            delta: f(self.delta, k[0].delta, k[1].delta, k[2].delta, k[3].delta),
            integ: f(self.integ, k[0].integ, k[1].integ, k[2].integ, k[3].integ),
        }
    }
}

/// Everything a run needs, in the working precision: model, sea, path, gear, controller and
/// cost constants. Built once per scenario (f64 data converted per field).
#[derive(Debug, Clone, PartialEq)]
pub struct SimParams<T> {
    /// Ship model.
    pub ship: MmgConsts<T>,
    /// Disturbances.
    pub env: EnvConsts<T>,
    /// Path legs.
    pub legs: Vec<Leg<T>>,
    /// Steering gear.
    pub steering: SteeringConsts<T>,
    /// ε of the reaching law [rad/s].
    pub epsilon: T,
    /// Cost.
    pub cost: CostConsts<T>,
    /// dt [s].
    pub dt: T,
    /// Number of steps N.
    pub steps: usize,
    /// Initial state.
    pub initial: State<T>,
}

impl<T: Real> SimParams<T> {
    /// Converts every constant to another precision. Each one is built in `f64` and rounded once
    /// by [`Real::from_f64`], so the `f64` parameters cast to `f32` are bit for bit those
    /// [`SimParams::new`] builds in `f32` (the optimiser's `f64` model runs on an `f32` backend).
    pub fn cast<U: Real>(&self) -> SimParams<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        SimParams {
            ship: self.ship.cast(),
            env: self.env.cast(),
            legs: self.legs.iter().map(Leg::cast).collect(),
            steering: SteeringConsts {
                max_angle: f(self.steering.max_angle),
                max_rate: f(self.steering.max_rate),
            },
            epsilon: f(self.epsilon),
            cost: self.cost.cast(),
            dt: f(self.dt),
            steps: self.steps,
            initial: self.initial.cast(),
        }
    }
}

/// The ship's equations of motion with every force: position rates (over ground), and
/// accelerations (u̇, v̇, ṙ) at rudder angle δ and time t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRates<T> {
    /// ẋ, ẏ over ground [m/s].
    pub position: [T; 2],
    /// u̇, v̇ [m/s²], ṙ [rad/s²].
    pub acc: [T; 3],
    /// cos ψ, sin ψ.
    pub heading: [T; 2],
}

/// Ship dynamics at one state: MMG hull/propeller/rudder forces, wind and waves, the x_G
/// coupled equations of motion, and the ground track with the current added.
#[inline(always)]
pub fn plant_rates<T: Real>(
    ship: &MmgConsts<T>,
    env: &EnvConsts<T>,
    s: &State<T>,
    delta: T,
    t: T,
) -> PlantRates<T> {
    let (sin_psi, cos_psi) = s.psi.sin_cos();
    let hydro = mmg_forces(ship, s.u, s.v, s.r, delta).total;
    let wind = wind_forces(env, s.u, s.v, cos_psi, sin_psi);
    let wave = wave_forces(env, s.x, s.y, cos_psi, sin_psi, t);
    let force = [
        hydro[0] + wind[0] + wave[0],
        hydro[1] + wind[1] + wave[1],
        hydro[2] + wind[2] + wave[2],
    ];
    let acc = accelerations(ship, s.u, s.v, s.r, force);
    PlantRates {
        position: [
            sum_of_products(env.current[0], [(s.u, cos_psi), (-s.v, sin_psi)]),
            sum_of_products(env.current[1], [(s.u, sin_psi), (s.v, cos_psi)]),
        ],
        acc,
        heading: [cos_psi, sin_psi],
    }
}

/// The closed-loop right-hand side at one stage, with the controller's diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoop<T> {
    /// d/dt of the state.
    pub rate: State<T>,
    /// Path errors at the stage state.
    pub errors: PathErrors<T>,
    /// Controller output at the stage state.
    pub control: IsmcOutput<T>,
    /// u̇, v̇, ṙ.
    pub acc: [T; 3],
}

/// The closed-loop right-hand side: plant, path errors, ISMC and steering gear.
#[inline(always)]
pub fn closed_loop_rhs<T: Real>(
    p: &SimParams<T>,
    leg: &Leg<T>,
    gains: &GainVector<T>,
    s: &State<T>,
    t: T,
) -> ClosedLoop<T> {
    let plant = plant_rates(&p.ship, &p.env, s, s.delta, t);
    let [cos_psi, sin_psi] = plant.heading;
    let errors = path_errors(leg, s.x, s.y, cos_psi, sin_psi);
    let rates = error_rates(&errors, [s.u, s.v, s.r], plant.acc, p.env.current);
    let control = ismc_rudder_rate(gains, p.epsilon, &errors, &rates, plant.acc[2], s.integ);
    let delta_dot = steering_gear(&p.steering, s.delta, control.rudder_rate_cmd);
    ClosedLoop {
        rate: State {
            x: plant.position[0],
            y: plant.position[1],
            psi: s.r,
            u: plant.acc[0],
            v: plant.acc[1],
            r: plant.acc[2],
            delta: delta_dot,
            integ: control.integrator_rate,
        },
        errors,
        control,
        acc: plant.acc,
    }
}

/// One RK4 step's outcome: the stepped state, and whether the controller at the step's start
/// state (its first stage, the values a recorded run shows for t_k) stayed within the
/// controller limit; the cost sample of the step end checks it with the state bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<T: Real> {
    /// The state at t_{k+1}, rudder clamped.
    pub state: State<T>,
    /// |σ1|..|σ4| and |δ̇_c| at t_k within [`CostConsts::controller_limit`].
    pub controller_within: T::Mask,
}

/// One classical RK4 step from step index `k` (time t_k = k·dt), then the rudder clamp.
#[inline(always)]
pub fn rk4_step<T: Real>(
    p: &SimParams<T>,
    leg: &Leg<T>,
    gains: &GainVector<T>,
    s: &State<T>,
    k: usize,
) -> Step<T> {
    let dt = p.dt;
    let half = dt * T::from_f64(0.5);
    let t0 = T::from_f64(k as f64) * dt;
    let first = closed_loop_rhs(p, leg, gains, s, t0);
    let controller_within = CostAccumulator::controller_within(
        &p.cost,
        &first.control.sigma,
        first.control.rudder_rate_cmd,
    );
    let k1 = first.rate;
    let k2 = closed_loop_rhs(p, leg, gains, &s.add_scaled(&k1, half), t0 + half).rate;
    let k3 = closed_loop_rhs(p, leg, gains, &s.add_scaled(&k2, half), t0 + half).rate;
    let k4 = closed_loop_rhs(p, leg, gains, &s.add_scaled(&k3, dt), t0 + dt).rate;
    let mut next = s.rk4_combine([&k1, &k2, &k3, &k4], dt);
    next.delta = next
        .delta
        .clamp_to(-p.steering.max_angle, p.steering.max_angle);
    Step {
        state: next,
        controller_within,
    }
}

/// Samples the cost at the end of step `k` (1-based) from the stepped state `s` on `leg`, and
/// returns the path errors there (their along-track distance decides a polyline's next leg).
/// Scalar runs and lockstep lanes both call this, so they sample in the same operation order.
#[inline(always)]
pub fn sample_cost<T: Real>(
    c: &CostConsts<T>,
    leg: &Leg<T>,
    s: &State<T>,
    controller_within: T::Mask,
    k: usize,
    cost: &mut CostAccumulator<T>,
) -> PathErrors<T> {
    let (sin_psi, cos_psi) = s.psi.sin_cos();
    let e = path_errors(leg, s.x, s.y, cos_psi, sin_psi);
    cost.update(
        c,
        k,
        &CostSample {
            y_e: e.y_e,
            phi_e: e.phi_e,
            delta: s.delta,
            u: s.u,
            v: s.v,
            r: s.r,
            curvature: e.curvature,
            controller_within,
        },
    );
    e
}

/// One recorded sample of a run (after step k; k = 0 is the initial state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord<T> {
    /// Step index k.
    pub k: usize,
    /// t_k [s].
    pub t: f64,
    /// State at t_k.
    pub state: State<T>,
    /// Path errors at t_k.
    pub errors: PathErrors<T>,
    /// Controller output at t_k.
    pub control: IsmcOutput<T>,
    /// Chattering measure M after step k [deg].
    pub chatter: T,
    /// Gains in force during the step.
    pub gains: GainVector<T>,
}

/// Receives a run's samples. Cost-only runs use [`NoSink`], which compiles the diagnostics
/// away.
pub trait Sink<T> {
    /// Whether [`Sink::record`] is called (and the diagnostics computed).
    const RECORDS: bool;
    /// One sample.
    fn record(&mut self, rec: &StepRecord<T>);
}

/// Discards everything: the cost-only sink.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoSink;

impl<T> Sink<T> for NoSink {
    const RECORDS: bool = false;
    #[inline(always)]
    fn record(&mut self, _rec: &StepRecord<T>) {}
}

/// A run in progress: the whole simulation state, so it can be snapshotted (cloned) and
/// continued exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct Run<T: Real> {
    /// Ship, rudder and integrator state.
    pub state: State<T>,
    /// Active path leg.
    pub leg: usize,
    /// Steps done (the next step starts at t = step·dt).
    pub step: usize,
    /// Cost accumulated so far.
    pub cost: CostAccumulator<T>,
    /// The k2 under which the integrator I was accumulated, when candidates with other gains
    /// are to continue this run without a jump of σ2 = φ_e + k2·I (a bumpless switch,
    /// docs/model.md §8.6): each starts from I·(k2_run / k2) ([`Run::switch_gains`]). `None`:
    /// I is taken as it is.
    pub bumpless_k2: Option<T>,
}

impl<T: Real> Run<T> {
    /// Prepares this run to continue under gains whose k2 is `k2`: with [`Run::bumpless_k2`]
    /// set, the integrator is rescaled so that σ2 does not jump, and the mark is cleared.
    pub fn switch_gains(&mut self, k2: T) {
        if let Some(k) = self.bumpless_k2.take() {
            self.state.integ *= k / k2;
        }
    }
}

impl<T: Scalar> Run<T> {
    /// A run at t = 0.
    pub fn start(p: &SimParams<T>) -> Self {
        Run {
            state: p.initial,
            leg: 0,
            step: 0,
            cost: CostAccumulator::new(&p.cost, p.initial.delta, true),
            bumpless_k2: None,
        }
    }

    /// The run in another precision, every value rounded by [`Real::from_f64`]: an `f64`
    /// snapshot continued by an `f32` backend starts from exactly these numbers.
    pub fn cast<U: Scalar>(&self) -> Run<U> {
        let f = |x: T| U::from_f64(x.to_f64());
        let s = &self.state;
        Run {
            state: State {
                x: f(s.x),
                y: f(s.y),
                psi: f(s.psi),
                u: f(s.u),
                v: f(s.v),
                r: f(s.r),
                delta: f(s.delta),
                integ: f(s.integ),
            },
            leg: self.leg,
            step: self.step,
            cost: self.cost.cast(),
            bumpless_k2: self.bumpless_k2.map(f),
        }
    }

    /// A receding horizon from this run (docs/model.md §8): the parameters `p` with the run ending
    /// `steps` steps from here and a cost of `steps` samples, and this run with its cost
    /// restarted here ([`CostAccumulator::restart_at`]). Every backend that scores candidates
    /// over a horizon builds it with this one function.
    pub fn horizon(&self, p: &SimParams<T>, steps: usize) -> (SimParams<T>, Run<T>) {
        let mut params = p.clone();
        params.steps = self.step.saturating_add(steps);
        params.cost.steps = steps;
        let mut start = self.clone();
        start.cost.restart_at(&params.cost, self.step);
        (params, start)
    }

    /// True while the run has steps left and has not run away.
    pub fn going(&self, p: &SimParams<T>) -> bool {
        self.step < p.steps && self.cost.alive
    }

    fn emit<S: Sink<T>>(&self, p: &SimParams<T>, gains: &GainVector<T>, sink: &mut S) {
        let t = T::from_f64(self.step as f64) * p.dt;
        let out = closed_loop_rhs(p, &p.legs[self.leg], gains, &self.state, t);
        sink.record(&StepRecord {
            k: self.step,
            t: self.step as f64 * p.cost.dt,
            state: self.state,
            errors: out.errors,
            control: out.control,
            chatter: self.cost.chatter_measure(),
            gains: *gains,
        });
    }

    /// Advances up to `max_steps` steps with `gains` (stops early at the end or on a runaway).
    pub fn advance<S: Sink<T>>(
        &mut self,
        p: &SimParams<T>,
        gains: &GainVector<T>,
        max_steps: usize,
        sink: &mut S,
    ) {
        if S::RECORDS && self.step == 0 {
            self.emit(p, gains, sink);
        }
        let end = self.step.saturating_add(max_steps).min(p.steps);
        while self.step < end && self.cost.alive {
            let leg = &p.legs[self.leg];
            let stepped = rk4_step(p, leg, gains, &self.state, self.step);
            self.state = stepped.state;
            self.step += 1;
            let within = stepped.controller_within;
            let e = sample_cost(&p.cost, leg, &self.state, within, self.step, &mut self.cost);
            if S::RECORDS && self.cost.alive {
                self.emit(p, gains, sink);
            }
            self.leg = next_leg(&p.legs, self.leg, e.along);
        }
    }

    /// The cost summary so far (final once `going` is false).
    pub fn summary(&self, p: &SimParams<T>) -> CostSummary {
        self.cost.finish(&p.cost)
    }
}

/// Runs one controller over the whole scenario and returns its cost summary.
pub fn simulate<T: Scalar, S: Sink<T>>(
    p: &SimParams<T>,
    gains: &GainVector<T>,
    sink: &mut S,
) -> CostSummary {
    let mut run = Run::start(p);
    run.advance(p, gains, p.steps, sink);
    run.summary(p)
}

/// A recorded time series in `f64` (docs/model.md §9 columns).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// The samples, k = 0..=N (fewer if the run ran away).
    pub rows: Vec<TrajectoryRow>,
}

/// One row of a [`Trajectory`] in report units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// t [s].
    pub t: f64,
    /// North [m].
    pub x: f64,
    /// East [m].
    pub y: f64,
    /// Heading [deg].
    pub psi_deg: f64,
    /// Surge [m/s].
    pub u: f64,
    /// Sway [m/s].
    pub v: f64,
    /// Yaw rate [deg/s].
    pub r_degs: f64,
    /// Rudder [deg].
    pub delta_deg: f64,
    /// Cross-track error [m].
    pub y_e: f64,
    /// Heading error [deg].
    pub phi_e_deg: f64,
    /// σ1..σ4 (SI: m/s, rad, rad/s, rad/s²).
    pub sigma: [f64; 4],
    /// Chattering measure M [deg].
    pub chatter_deg: f64,
    /// Gains k0..k5.
    pub gains: Gains,
}

impl<T: Scalar> Sink<T> for Trajectory {
    const RECORDS: bool = true;
    fn record(&mut self, rec: &StepRecord<T>) {
        let s = &rec.state;
        self.rows.push(TrajectoryRow {
            t: rec.t,
            x: s.x.to_f64(),
            y: s.y.to_f64(),
            psi_deg: s.psi.to_f64().to_degrees(),
            u: s.u.to_f64(),
            v: s.v.to_f64(),
            r_degs: s.r.to_f64().to_degrees(),
            delta_deg: s.delta.to_f64().to_degrees(),
            y_e: rec.errors.y_e.to_f64(),
            phi_e_deg: rec.errors.phi_e.to_f64().to_degrees(),
            sigma: rec.control.sigma.map(Scalar::to_f64),
            chatter_deg: rec.chatter.to_f64(),
            gains: Gains(rec.gains.map(Scalar::to_f64)),
        });
    }
}
