//! The cost J, its feasibility and the report metrics (docs/model.md §6; paper eqs. 21–24).
//!
//! Sampled after each RK4 step k = 1..N (the state at the end of the step, rudder clamped):
//!
//! ```text
//! J = (1/N) Σ_k ( λ1 y_e² + λ2 φ_e² + λ3 δ̃² + λ4 r² + λ5 (δ/δ_max)² ),   |y_e| ≤ D after t_D
//! Δ_k = δ_k − δ_{k−1} [deg],  ρ_k = [Δ_k Δ_{k−1} < 0],  M_k = Σ_{l<n} ρ_{k−l} |Δ_{k−l}|
//! δ̃ = max(0, M − M̄)/M̄  ("excess", default)   or   (M − M̄)/M̄  ("two-sided", the paper)
//! ```
//!
//! y_e [m], φ_e [rad], r [rad/s], so λ1 [1/m²], λ2 [1/rad²], λ4 [s²/rad²], λ3 and λ5 [-].
//!
//! Feasibility: a run *runs away* (and stops at once) when at a step end |y_e| > D_runaway,
//! u < 0.1 U0, u > 2 U0, |v| > U0, |r| > r_max or 1 − κ y_e < 0.05, or when the controller at
//! the step's start state has a surface σ1..σ4 or a rudder-rate command δ̇_c beyond
//! [`CONTROLLER_LIMIT`], each written so a NaN also trips it on the CPU; the sample that ran
//! away is not accumulated. A run is infeasible when it
//! runs away or when |y_e| > D at any sample with t ≥ t_D. The violation for Deb's rules is
//! (1/N) Σ_k max(0, |y_e,k| − D_k) with D_k = D_runaway before t_D and D after, plus D_runaway for
//! every step a runaway run did not run. Divergence is found by magnitude: no NaN reaches a
//! result.

use serde::{Deserialize, Serialize};

use crate::numerics::real::{Lanes, Mask, Real, Scalar};

/// The controller's runaway bound: |σ1|..|σ4| and |δ̇_c| at most this, each in its SI unit
/// (docs/model.md §6). A working controller's values are of order 1 (δ̇_c of order the gear's
/// rate, 0.04 rad/s); a million means the surfaces have left any steering purpose, and it is
/// far below where `f32` products overflow, so every backend finds it by magnitude at the
/// same step.
pub const CONTROLLER_LIMIT: f64 = 1e6;

/// Largest chattering window [steps] (the GPU keeps the window in a fixed-size array).
pub const MAX_CHATTER_WINDOW: usize = 128;

/// How the chattering measure is penalised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChatterPenalty {
    /// max(0, M − M̄)/M̄: chattering below the target costs nothing (default).
    Excess,
    /// (M − M̄)/M̄, the paper's eq. 22 taken literally.
    TwoSided,
}

/// Cost constants in the working precision (see [`crate::scenario::CostSpec`] for the file
/// fields and their defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct CostConsts<T> {
    /// λ1..λ5.
    pub weights: [T; 5],
    /// Chattering window n [steps].
    pub window: usize,
    /// Target chattering M̄ [deg].
    pub chatter_target_deg: T,
    /// Penalise chattering below M̄ too.
    pub two_sided: bool,
    /// δ_max [rad], the scale of the λ5 term.
    pub max_rudder: T,
    /// Track bound D after t_D [m].
    pub track_bound: T,
    /// First step index k with t_k ≥ t_D.
    pub bound_from_step: usize,
    /// Runaway cross-track distance D_runaway [m].
    pub runaway_track: T,
    /// Runaway bounds on surge: u < lo or u > hi [m/s].
    pub surge_limits: [T; 2],
    /// Runaway bound on |v| [m/s].
    pub max_sway: T,
    /// Runaway bound on |r| [rad/s].
    pub max_yaw_rate: T,
    /// Runaway bound on 1 − κ y_e (near a circle's centre).
    pub min_path_scale: T,
    /// Runaway bound on |σ1|..|σ4| and |δ̇_c| ([`CONTROLLER_LIMIT`]).
    pub controller_limit: T,
    /// Settling threshold on |y_e| [m].
    pub settle_threshold: T,
    /// N, the number of steps.
    pub steps: usize,
    /// Step length dt [s] (for metrics in seconds).
    pub dt: f64,
}

impl<T: Real> CostConsts<T> {
    /// Converts every constant to another precision (each by [`Real::from_f64`], so an `f64`
    /// set cast to `f32` is the set built in `f32` from the same scenario).
    pub fn cast<U: Real>(&self) -> CostConsts<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        CostConsts {
            weights: self.weights.map(f),
            window: self.window,
            chatter_target_deg: f(self.chatter_target_deg),
            two_sided: self.two_sided,
            max_rudder: f(self.max_rudder),
            track_bound: f(self.track_bound),
            bound_from_step: self.bound_from_step,
            runaway_track: f(self.runaway_track),
            surge_limits: self.surge_limits.map(f),
            max_sway: f(self.max_sway),
            max_yaw_rate: f(self.max_yaw_rate),
            min_path_scale: f(self.min_path_scale),
            controller_limit: f(self.controller_limit),
            settle_threshold: f(self.settle_threshold),
            steps: self.steps,
            dt: self.dt,
        }
    }
}

/// The five weighted terms of J, each already divided by N.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CostTerms {
    /// λ1 mean y_e².
    pub track: f64,
    /// λ2 mean φ_e².
    pub heading: f64,
    /// λ3 mean δ̃².
    pub chatter: f64,
    /// λ4 mean r².
    pub yaw_rate: f64,
    /// λ5 mean (δ/δ_max)².
    pub rudder: f64,
}

impl CostTerms {
    /// The terms in order λ1..λ5.
    pub fn as_array(&self) -> [f64; 5] {
        [
            self.track,
            self.heading,
            self.chatter,
            self.yaw_rate,
            self.rudder,
        ]
    }
    /// J: the sum of the terms.
    pub fn total(&self) -> f64 {
        self.track + self.heading + self.chatter + self.yaw_rate + self.rudder
    }
}

/// What one run scores: J, its terms, feasibility and the metrics of docs/model.md §6.
/// Metrics that do not exist for a run (after settling when it never settles) are `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CostSummary {
    /// J.
    #[serde(rename = "J")]
    pub j: f64,
    /// Its terms.
    pub terms: CostTerms,
    /// Feasible (no runaway, |y_e| ≤ D after t_D).
    pub feasible: bool,
    /// The run ran away and stopped early.
    pub runaway: bool,
    /// Constraint violation for Deb's rules [m].
    pub violation: f64,
    /// Steps run (N unless it ran away).
    pub steps_run: usize,
    /// Largest |δ| [deg].
    pub max_rudder_deg: f64,
    /// Settling time [s].
    pub settling_time_s: Option<f64>,
    /// RMS |y_e| after settling [m].
    pub rms_ye_after_settling_m: Option<f64>,
    /// Largest |y_e| after settling [m].
    pub max_ye_after_settling_m: Option<f64>,
    /// RMS |y_e| over the last third of the run [m].
    pub rms_ye_last_third_m: Option<f64>,
    /// Largest |y_e| over the last third [m].
    pub max_ye_last_third_m: Option<f64>,
    /// Mean |φ_e| after settling [deg].
    pub mean_abs_phie_after_settling_deg: Option<f64>,
    /// Rudder reversals per minute.
    pub reversals_per_min: f64,
    /// Σ ρ_k |Δ_k| [deg].
    pub chatter_total_deg: f64,
}

/// A compensated (Kahan) running sum, so `f32` totals over 10⁴ steps keep their digits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KahanSum<T> {
    sum: T,
    compensation: T,
}

impl<T: Real> KahanSum<T> {
    /// An empty sum.
    pub fn new() -> Self {
        KahanSum {
            sum: T::zero(),
            compensation: T::zero(),
        }
    }
    /// Adds `x`.
    #[inline(always)]
    pub fn add(&mut self, x: T) {
        let y = x - self.compensation;
        let t = self.sum + y;
        self.compensation = (t - self.sum) - y;
        self.sum = t;
    }
    /// The total.
    pub fn value(&self) -> T {
        self.sum
    }
}

impl<T: Real> Default for KahanSum<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// One sample of the cost: the state at a step end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostSample<T: Real> {
    /// y_e [m].
    pub y_e: T,
    /// φ_e [rad].
    pub phi_e: T,
    /// δ [rad], clamped.
    pub delta: T,
    /// u [m/s].
    pub u: T,
    /// v [m/s].
    pub v: T,
    /// r [rad/s].
    pub r: T,
    /// κ of the active leg [1/m].
    pub curvature: T,
    /// The controller at the step's start state stayed within [`CostConsts::controller_limit`]
    /// ([`CostAccumulator::controller_within`]).
    pub controller_within: T::Mask,
}

/// Running state of the cost over one run. Everything is a lane value (no branches), so the
/// same update serves scalar runs and lockstep batches, and the WGSL twin mirrors it.
#[derive(Debug, Clone, PartialEq)]
pub struct CostAccumulator<T: Real> {
    terms: [KahanSum<T>; 5],
    violation: KahanSum<T>,
    /// Not run away yet.
    pub alive: T::Mask,
    /// Ever |y_e| > D after t_D.
    pub bound_broken: T::Mask,
    steps_run: T,
    prev_delta_deg: T,
    prev_increment: T,
    window: Vec<T>,
    chatter_now: T,
    reversals: T,
    chatter_total: KahanSum<T>,
    max_abs_delta: T,
    last_exceed_step: T,
    after_sum_y2: KahanSum<T>,
    after_max_y: T,
    after_sum_phi: KahanSum<T>,
    last_third_sum_y2: KahanSum<T>,
    last_third_max_y: T,
    /// Step the cost counts from (0, or the snapshot a horizon starts at).
    origin_step: usize,
}

/// Cost state frozen at a step (for snapshots).
pub type CostState<T> = CostAccumulator<T>;

impl<T: Real> CostAccumulator<T> {
    /// A fresh accumulator; `initial_delta` is δ_0 [rad].
    pub fn new(c: &CostConsts<T>, initial_delta: T, alive: T::Mask) -> Self {
        let bound_broken = alive.and(alive.not());
        CostAccumulator {
            terms: [KahanSum::new(); 5],
            violation: KahanSum::new(),
            alive,
            bound_broken,
            steps_run: T::zero(),
            prev_delta_deg: initial_delta * T::from_f64(180.0 / std::f64::consts::PI),
            prev_increment: T::zero(),
            window: vec![T::zero(); c.window],
            chatter_now: T::zero(),
            reversals: T::zero(),
            chatter_total: KahanSum::new(),
            max_abs_delta: T::zero(),
            last_exceed_step: T::zero(),
            after_sum_y2: KahanSum::new(),
            after_max_y: T::zero(),
            after_sum_phi: KahanSum::new(),
            last_third_sum_y2: KahanSum::new(),
            last_third_max_y: T::zero(),
            origin_step: 0,
        }
    }

    /// Starts a fresh cost from step `origin` on (a re-tuning horizon, docs/model.md §8): every sum
    /// and metric restarts, while what describes the rudder's recent motion — the chattering
    /// window, the last angle and increment — and the runaway flag carry over, so the horizon's
    /// chattering measure continues the voyage's.
    pub fn restart_at(&mut self, c: &CostConsts<T>, origin: usize) {
        let fresh = CostAccumulator::new(c, T::zero(), self.alive);
        *self = CostAccumulator {
            alive: self.alive,
            prev_delta_deg: self.prev_delta_deg,
            prev_increment: self.prev_increment,
            window: std::mem::take(&mut self.window),
            chatter_now: self.chatter_now,
            origin_step: origin,
            ..fresh
        };
    }

    /// The current chattering measure M [deg] (after the last sample).
    pub fn chatter_measure(&self) -> T {
        self.chatter_now
    }

    /// What a restarted horizon carries over besides the runaway flag: the last rudder angle
    /// δ [deg], the last increment Δ [deg] and the chattering window (sample k in slot
    /// (k − 1) mod n), for packing a snapshot into another backend's layout.
    #[cfg_attr(
        not(feature = "gpu"),
        expect(dead_code, reason = "the GPU start record reads it")
    )]
    pub(crate) fn rudder_history(&self) -> (T, T, &[T]) {
        (self.prev_delta_deg, self.prev_increment, &self.window)
    }

    /// The step the metrics count from (0, or the snapshot of a restarted horizon).
    #[cfg_attr(
        not(feature = "gpu"),
        expect(dead_code, reason = "the GPU start record reads it")
    )]
    pub(crate) fn origin_step(&self) -> usize {
        self.origin_step
    }

    /// True for lanes that ran away at this sample (given the bounds of `c`).
    #[inline(always)]
    pub fn runs_away(c: &CostConsts<T>, s: &CostSample<T>) -> T::Mask {
        let within = s
            .y_e
            .abs()
            .le(c.runaway_track)
            .and(s.u.ge(c.surge_limits[0]))
            .and(s.u.le(c.surge_limits[1]))
            .and(s.v.abs().le(c.max_sway))
            .and(s.r.abs().le(c.max_yaw_rate))
            .and((T::one() - s.curvature * s.y_e).ge(c.min_path_scale))
            .and(s.controller_within);
        within.not()
    }

    /// True for lanes whose controller output — surfaces `sigma` and rudder-rate command
    /// `rate_cmd` — is within the controller limit (a NaN is not).
    #[inline(always)]
    pub fn controller_within(c: &CostConsts<T>, sigma: &[T; 4], rate_cmd: T) -> T::Mask {
        let limit = c.controller_limit;
        sigma[0]
            .abs()
            .le(limit)
            .and(sigma[1].abs().le(limit))
            .and(sigma[2].abs().le(limit))
            .and(sigma[3].abs().le(limit))
            .and(rate_cmd.abs().le(limit))
    }

    /// Accumulates sample `k` (1-based step index). Lanes that run away here, or did before,
    /// accumulate nothing.
    #[inline(always)]
    pub fn update(&mut self, c: &CostConsts<T>, k: usize, s: &CostSample<T>) {
        let zero = T::zero();
        let one = T::one();
        let live = self.alive.and(Self::runs_away(c, s).not());
        let keep = |new: T, old: T| T::select(live, new, old);

        // Chattering: reversals of the rudder increments, summed over the last n steps.
        let delta_deg = s.delta * T::from_f64(180.0 / std::f64::consts::PI);
        let increment = delta_deg - self.prev_delta_deg;
        let reversal = (increment * self.prev_increment).lt(zero);
        let chatter_step = T::select(reversal, increment.abs(), zero);
        let slot = (k - 1) % c.window;
        self.window[slot] = keep(chatter_step, self.window[slot]);
        let mut measure = zero;
        for &w in &self.window {
            measure += w;
        }
        self.chatter_now = keep(measure, self.chatter_now);
        let excess = (measure - c.chatter_target_deg) / c.chatter_target_deg;
        let chatter_index = if c.two_sided {
            excess
        } else {
            excess.max(zero)
        };

        let y2 = s.y_e * s.y_e;
        let rudder_nd = s.delta / c.max_rudder;
        let term_values = [
            c.weights[0] * y2,
            c.weights[1] * s.phi_e * s.phi_e,
            c.weights[2] * chatter_index * chatter_index,
            c.weights[3] * s.r * s.r,
            c.weights[4] * rudder_nd * rudder_nd,
        ];
        for (sum, value) in self.terms.iter_mut().zip(term_values) {
            sum.add(T::select(live, value, zero));
        }

        // Constraint: D_runaway before t_D, D after.
        let abs_y = s.y_e.abs();
        let bound = if k >= c.bound_from_step {
            c.track_bound
        } else {
            c.runaway_track
        };
        let over = (abs_y - bound).max(zero);
        self.violation.add(T::select(live, over, zero));
        self.bound_broken = self.bound_broken.or(live.and(over.gt(zero)));

        // Metrics.
        self.reversals += T::select(live.and(reversal), one, zero);
        self.chatter_total.add(T::select(live, chatter_step, zero));
        self.max_abs_delta = keep(self.max_abs_delta.max(delta_deg.abs()), self.max_abs_delta);
        // Metrics count samples from the origin (a horizon's first sample is 1).
        let k_rel = k - self.origin_step;
        let k_t = T::from_f64(k_rel as f64);
        let exceed = live.and(abs_y.ge(c.settle_threshold));
        self.last_exceed_step = T::select(exceed, k_t, self.last_exceed_step);
        let reset = |sum: &mut KahanSum<T>, add: T| {
            let mut kept = *sum;
            kept.add(T::select(live, add, zero));
            *sum = KahanSum {
                sum: T::select(exceed, zero, kept.sum),
                compensation: T::select(exceed, zero, kept.compensation),
            };
        };
        reset(&mut self.after_sum_y2, y2);
        reset(&mut self.after_sum_phi, s.phi_e.abs());
        self.after_max_y = T::select(
            exceed,
            zero,
            keep(self.after_max_y.max(abs_y), self.after_max_y),
        );
        if k_rel > (2 * c.steps) / 3 {
            self.last_third_sum_y2.add(T::select(live, y2, zero));
            self.last_third_max_y = keep(self.last_third_max_y.max(abs_y), self.last_third_max_y);
        }

        self.prev_delta_deg = keep(delta_deg, self.prev_delta_deg);
        self.prev_increment = keep(increment, self.prev_increment);
        self.steps_run += T::select(live, one, zero);
        self.alive = live;
    }
}

/// The raw totals of a run's cost accumulator, in `f64`: what a backend hands back so one
/// function ([`CostTotals::summary`]) turns them into J and the metrics on every backend.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CostTotals {
    /// Σ of each weighted term (not yet divided by N).
    pub term_sums: [f64; 5],
    /// Σ max(0, |y_e| − D_k) over the steps run [m].
    pub violation_sum: f64,
    /// The run ran away.
    pub runaway: bool,
    /// |y_e| > D at some sample after t_D.
    pub bound_broken: bool,
    /// Steps run.
    pub steps_run: usize,
    /// Number of rudder reversals.
    pub reversals: f64,
    /// Σ ρ_k |Δ_k| [deg].
    pub chatter_total_deg: f64,
    /// Largest |δ| [deg].
    pub max_abs_delta_deg: f64,
    /// k*, the last sample with |y_e| ≥ the settling threshold (0: none).
    pub last_exceed_step: usize,
    /// Σ y_e² after k* [m²].
    pub after_sum_y2: f64,
    /// max |y_e| after k* [m].
    pub after_max_y: f64,
    /// Σ |φ_e| after k* [rad].
    pub after_sum_abs_phi: f64,
    /// Σ y_e² over the last third [m²].
    pub last_third_sum_y2: f64,
    /// max |y_e| over the last third [m].
    pub last_third_max_y: f64,
}

impl CostTotals {
    /// J, its terms, feasibility, violation and the metrics of docs/model.md §6. `steps` is N,
    /// `runaway_track` D_runaway [m], `dt` the step [s].
    pub fn summary(&self, steps: usize, runaway_track: f64, dt: f64) -> CostSummary {
        let n = steps as f64;
        let feasible = !self.runaway && !self.bound_broken;
        let term = |i: usize| self.term_sums[i] / n;
        let terms = CostTerms {
            track: term(0),
            heading: term(1),
            chatter: term(2),
            yaw_rate: term(3),
            rudder: term(4),
        };
        let missing = (steps - self.steps_run.min(steps)) as f64;
        let violation = (self.violation_sum + missing * runaway_track) / n;
        let k_star = self.last_exceed_step.min(steps);
        let settled = feasible && k_star < steps;
        let after_count = (steps - k_star) as f64;
        let after = |v: f64| settled.then_some(v);
        let last_third_count = (steps - (2 * steps) / 3) as f64;
        let reached_end = !self.runaway;
        let minutes = self.steps_run.max(1) as f64 * dt / 60.0;
        CostSummary {
            j: terms.total(),
            terms,
            feasible,
            runaway: self.runaway,
            violation,
            steps_run: self.steps_run,
            max_rudder_deg: self.max_abs_delta_deg,
            settling_time_s: after(if k_star == 0 {
                0.0
            } else {
                (k_star + 1) as f64 * dt
            }),
            rms_ye_after_settling_m: after((self.after_sum_y2 / after_count).sqrt()),
            max_ye_after_settling_m: after(self.after_max_y),
            rms_ye_last_third_m: reached_end
                .then(|| (self.last_third_sum_y2 / last_third_count).sqrt()),
            max_ye_last_third_m: reached_end.then_some(self.last_third_max_y),
            mean_abs_phie_after_settling_deg: after(
                (self.after_sum_abs_phi / after_count).to_degrees(),
            ),
            reversals_per_min: self.reversals / minutes,
            chatter_total_deg: self.chatter_total_deg,
        }
    }
}

impl<T: Real> CostAccumulator<T> {
    /// The raw totals in `f64`, every lane value read by `value` and every flag by `flag`.
    fn totals_by(&self, value: impl Fn(T) -> f64, flag: impl Fn(T::Mask) -> bool) -> CostTotals {
        CostTotals {
            term_sums: self.terms.map(|s| value(s.value())),
            violation_sum: value(self.violation.value()),
            runaway: !flag(self.alive),
            bound_broken: flag(self.bound_broken),
            steps_run: crate::numerics::count(value(self.steps_run)),
            reversals: value(self.reversals),
            chatter_total_deg: value(self.chatter_total.value()),
            max_abs_delta_deg: value(self.max_abs_delta),
            last_exceed_step: crate::numerics::count(value(self.last_exceed_step)),
            after_sum_y2: value(self.after_sum_y2.value()),
            after_max_y: value(self.after_max_y),
            after_sum_abs_phi: value(self.after_sum_phi.value()),
            last_third_sum_y2: value(self.last_third_sum_y2.value()),
            last_third_max_y: value(self.last_third_max_y),
        }
    }
}

impl<T: Lanes> CostAccumulator<T> {
    /// The raw totals of lane `lane` in `f64` (a lockstep batch holds one run per lane).
    pub fn lane_totals(&self, lane: usize) -> CostTotals {
        self.totals_by(|v| v.lane(lane).to_f64(), |m| T::mask_lane(m, lane))
    }
}

impl<T: Scalar> CostAccumulator<T> {
    /// The accumulator in another precision, every value rounded by [`Real::from_f64`] (how an
    /// `f64` snapshot is continued in `f32`).
    pub fn cast<U: Scalar>(&self) -> CostAccumulator<U> {
        self.map(|x| U::from_f64(x.to_f64()), |alive| alive)
    }

    /// The accumulator in every lane of a lockstep batch (a snapshot continued by many
    /// candidates at once).
    pub fn splat<V: Lanes<Elem = T>>(&self) -> CostAccumulator<V> {
        self.map(|x| V::from_fn(|_| x), |m| V::mask_from_fn(|_| m))
    }

    fn map<U: Real>(&self, f: impl Fn(T) -> U, m: impl Fn(bool) -> U::Mask) -> CostAccumulator<U> {
        let k = |s: &KahanSum<T>| KahanSum {
            sum: f(s.sum),
            compensation: f(s.compensation),
        };
        CostAccumulator {
            terms: std::array::from_fn(|i| k(&self.terms[i])),
            violation: k(&self.violation),
            alive: m(self.alive),
            bound_broken: m(self.bound_broken),
            steps_run: f(self.steps_run),
            prev_delta_deg: f(self.prev_delta_deg),
            prev_increment: f(self.prev_increment),
            window: self.window.iter().map(|&w| f(w)).collect(),
            chatter_now: f(self.chatter_now),
            reversals: f(self.reversals),
            chatter_total: k(&self.chatter_total),
            max_abs_delta: f(self.max_abs_delta),
            last_exceed_step: f(self.last_exceed_step),
            after_sum_y2: k(&self.after_sum_y2),
            after_max_y: f(self.after_max_y),
            after_sum_phi: k(&self.after_sum_phi),
            last_third_sum_y2: k(&self.last_third_sum_y2),
            last_third_max_y: f(self.last_third_max_y),
            origin_step: self.origin_step,
        }
    }

    /// The raw totals in `f64`.
    pub fn totals(&self) -> CostTotals {
        self.totals_by(Scalar::to_f64, |alive| alive)
    }

    /// The summary after the run (call after the last sample, or after a runaway).
    pub fn finish(&self, c: &CostConsts<T>) -> CostSummary {
        self.totals()
            .summary(c.steps, c.runaway_track.to_f64(), c.dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn consts(window: usize, steps: usize) -> CostConsts<f64> {
        CostConsts {
            weights: [1.0, 0.0, 1.0, 0.0, 0.0],
            window,
            chatter_target_deg: 0.1,
            two_sided: false,
            max_rudder: 35f64.to_radians(),
            track_bound: 100.0,
            bound_from_step: 3,
            runaway_track: 1000.0,
            surge_limits: [1.0, 20.0],
            max_sway: 10.0,
            max_yaw_rate: 0.05,
            min_path_scale: 0.05,
            controller_limit: CONTROLLER_LIMIT,
            settle_threshold: 50.0,
            steps,
            dt: 0.5,
        }
    }

    fn sample(y_e: f64, delta_deg: f64) -> CostSample<f64> {
        CostSample {
            y_e,
            phi_e: 0.0,
            delta: delta_deg.to_radians(),
            u: 10.0,
            v: 0.0,
            r: 0.0,
            curvature: 0.0,
            controller_within: true,
        }
    }

    /// Reversals are steps whose increment changes sign; M sums their |Δ| over the last n
    /// steps (paper eqs. 23–24).
    #[test]
    fn chattering_window_counts_reversals_only() {
        let c = consts(3, 8);
        let mut acc = CostAccumulator::new(&c, 0.0, true);
        // δ: 0 → 1 → 0.5 → 1.5 → 1.5 → 1.0 → 2.0 → 3.0 → 4.0
        // Δ:    1   −0.5   1     0    −0.5   1     1     1
        // ρ:    0    1     1     0     0     1     0     0   (0 · x is not a reversal)
        let deltas = [1.0, 0.5, 1.5, 1.5, 1.0, 2.0, 3.0, 4.0];
        let want_m = [0.0, 0.5, 1.5, 1.5, 1.0, 1.0, 1.0, 1.0];
        for (k, (&d, &m)) in deltas.iter().zip(&want_m).enumerate() {
            acc.update(&c, k + 1, &sample(0.0, d));
            assert!(
                (acc.chatter_measure() - m).abs() < 1e-9,
                "k={} M={}",
                k + 1,
                acc.chatter_measure()
            );
        }
        let s = acc.finish(&c);
        assert!((s.chatter_total_deg - 2.5).abs() < 1e-9);
        assert!((s.reversals_per_min - 3.0 / (8.0 * 0.5 / 60.0)).abs() < 1e-9);
        // Excess penalty: Σ ((M − 0.1)/0.1)⁺² / N.
        let want: f64 = want_m
            .iter()
            .map(|m: &f64| ((m - 0.1) / 0.1).max(0.0).powi(2))
            .sum::<f64>()
            / 8.0;
        assert!((s.terms.chatter - want).abs() < 1e-9);
    }

    /// The track bound D applies only from t_D; before it only the runaway bound does.
    #[test]
    fn track_bound_applies_after_t_d_only() {
        let c = consts(3, 4);
        let mut acc = CostAccumulator::new(&c, 0.0, true);
        acc.update(&c, 1, &sample(500.0, 0.0));
        acc.update(&c, 2, &sample(150.0, 0.0));
        assert_eq!(acc.totals().violation_sum, 0.0);
        acc.update(&c, 3, &sample(150.0, 0.0));
        acc.update(&c, 4, &sample(20.0, 0.0));
        let s = acc.finish(&c);
        assert!(!s.feasible && !s.runaway);
        assert!((s.violation - 50.0 / 4.0).abs() < 1e-12);
        assert_eq!(
            s.settling_time_s, None,
            "infeasible runs report no settling"
        );
    }

    /// A runaway stops accumulation at once, is not counted, and is charged D_runaway for
    /// every step it did not run; a NaN state counts as a runaway.
    #[test]
    fn runaway_is_charged_and_nan_trips_it() {
        let c = consts(3, 5);
        let mut acc = CostAccumulator::new(&c, 0.0, true);
        acc.update(&c, 1, &sample(10.0, 0.0));
        acc.update(&c, 2, &sample(f64::NAN, 0.0));
        assert!(!acc.alive);
        let s = acc.finish(&c);
        assert!(s.runaway && !s.feasible);
        assert_eq!(s.steps_run, 1);
        assert!((s.j - 100.0 / 5.0).abs() < 1e-12);
        assert!((s.violation - 4.0 * 1000.0 / 5.0).abs() < 1e-9);
        assert!(s.j.is_finite() && s.rms_ye_last_third_m.is_none());
    }

    /// Settling: t_s is the time of the sample after the last one with |y_e| ≥ threshold, and
    /// the after-settling statistics use only the samples after it.
    #[test]
    fn settling_metrics_follow_the_last_exceedance() {
        let c = consts(3, 6);
        let mut acc = CostAccumulator::new(&c, 0.0, true);
        for (k, y) in [80.0, 60.0, 10.0, 55.0, 3.0, 4.0].iter().enumerate() {
            acc.update(&c, k + 1, &sample(*y, 0.0));
        }
        let s = acc.finish(&c);
        assert_eq!(s.settling_time_s, Some(5.0 * 0.5));
        assert!((s.max_ye_after_settling_m.unwrap() - 4.0).abs() < 1e-12);
        assert!((s.rms_ye_after_settling_m.unwrap() - (12.5f64).sqrt()).abs() < 1e-12);
        // Last third: samples k > ⌊2·6/3⌋ = 4.
        assert!((s.rms_ye_last_third_m.unwrap() - (12.5f64).sqrt()).abs() < 1e-12);
    }
}
