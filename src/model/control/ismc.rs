//! Iterative sliding-mode controller, rudder as the only steering input (docs/model.md §4; paper eqs.
//! 10, 15, 17, 18, with `tanh` wherever the paper prints `tan`).
//!
//! ```text
//! σ1 = k1 tanh(k0 y_e) + ẏ_e                                  [m/s]
//! σ2 = φ_e + k2 I,            İ = tanh(σ1), I(0) = 0          [rad]
//! σ3 = k3 tanh(σ2) + σ̇2,      σ̇2 = φ̇_e + k2 tanh(σ1)           [rad/s]
//! σ4 = k4 tanh(σ3) + σ̇3,      σ̇3 = k3 sech²(σ2) σ̇2 + σ̈2        [rad/s²]
//!      σ̈2 = ṙ − φ̈_r + k2 sech²(σ1) σ̇1,   σ̇1 = k0 k1 sech²(k0 y_e) ẏ_e + ÿ_e
//! δ̇_c = −k5 σ4 − ε tanh(σ4)
//! ```
//!
//! Gains and units: k0 [1/m], k1 [m/s], k2 [rad/s] (the largest heading rate the guidance asks
//! for), k3 [1/s], k4 [1/s²], k5 [s], with k3 ≤ k4. The accelerations u̇, v̇, ṙ are the model's
//! at the current state (the controller is given measured accelerations, paper eq. 18).
//! sech² x is formed as 1 − tanh² x.

use serde::{Deserialize, Serialize};

use crate::model::path::{ErrorRates, PathErrors};
use crate::numerics::real::{Mask, Real};

/// The gains the ISMC needs ordered, k3 ≤ k4 (docs/model.md §4): the pair a search over its
/// gains must keep ordered.
pub const ORDERED_GAINS: (usize, usize) = (3, 4);

/// The largest gain any run accepts, each in its own unit (docs/model.md §4). The control law
/// multiplies up to five gains with the path errors' rates, so with every gain at most 1e4 and
/// the state inside its runaway bounds each product stays below ~1e22 — far from `f32`'s
/// overflow at 3.4e38 — and divergence is found by magnitude (the controller limit of the
/// cost), never as an infinity or NaN. The default DE box's largest gain is 200 (k5).
pub const MAX_GAIN: f64 = 1e4;

/// Names of the six gains, in genome order.
pub const GAIN_NAMES: [&str; 6] = ["k0", "k1", "k2", "k3", "k4", "k5"];

/// Controller gains k0..k5 in the working precision, as the loop uses them (units in the
/// module doc).
pub type GainVector<T> = [T; 6];

/// The ISMC's gains k0..k5 as files, reports and users give them (f64, units in the module
/// doc). Serialised as the plain array `[k0, k1, k2, k3, k4, k5]`; it derefs to that array, so
/// the loop takes `&gains` where it takes a [`GainVector<f64>`]. DE sees plain rows of genes
/// and turns them into gains at its edge.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Gains(#[serde(deserialize_with = "crate::numerics::exact::array")] pub [f64; 6]);

impl Gains {
    /// The gains of a genome of exactly six genes; `None` for another length.
    pub fn from_genome(genome: &[f64]) -> Option<Self> {
        <[f64; 6]>::try_from(genome).ok().map(Gains)
    }

    /// The gains as a genome: the plain row of genes DE and the batch evaluators see.
    pub fn as_genome(&self) -> &[f64] {
        &self.0
    }

    /// k0: the slope of the cross-track guidance [1/m].
    pub fn k0(&self) -> f64 {
        self.0[0]
    }
    /// k1: the cross-track approach speed [m/s].
    pub fn k1(&self) -> f64 {
        self.0[1]
    }
    /// k2: the integral gain of the heading surface, the largest heading rate asked for
    /// [rad/s].
    pub fn k2(&self) -> f64 {
        self.0[2]
    }
    /// k3: the heading surface's gain [1/s] (k3 ≤ k4).
    pub fn k3(&self) -> f64 {
        self.0[3]
    }
    /// k4: the rate surface's gain [1/s²].
    pub fn k4(&self) -> f64 {
        self.0[4]
    }
    /// k5: the reaching-law gain [s].
    pub fn k5(&self) -> f64 {
        self.0[5]
    }
}

impl std::ops::Deref for Gains {
    type Target = [f64; 6];
    fn deref(&self) -> &[f64; 6] {
        &self.0
    }
}

impl From<[f64; 6]> for Gains {
    fn from(k: [f64; 6]) -> Self {
        Gains(k)
    }
}

/// What the controller computes at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsmcOutput<T> {
    /// Sliding surfaces σ1 [m/s], σ2 [rad], σ3 [rad/s], σ4 [rad/s²].
    pub sigma: [T; 4],
    /// σ̇1 [m/s²], σ̇2 [rad/s], σ̇3 [rad/s²].
    pub sigma_dot: [T; 3],
    /// Commanded rudder rate δ̇_c [rad/s], before the steering-gear limits.
    pub rudder_rate_cmd: T,
    /// İ = tanh(σ1) [-].
    pub integrator_rate: T,
}

/// The control law at one state: path errors `e`, their rates `rates`, yaw acceleration
/// `yaw_acc` (ṙ) and the integrator state `integ` (I).
#[inline(always)]
pub fn ismc_rudder_rate<T: Real>(
    k: &GainVector<T>,
    epsilon: T,
    e: &PathErrors<T>,
    rates: &ErrorRates<T>,
    yaw_acc: T,
    integ: T,
) -> IsmcOutput<T> {
    let one = T::one();
    // sech² x = 1 − tanh² x.
    let sech2 = |th: T| (-th).mul_add(th, one);
    let th_y = (k[0] * e.y_e).tanh();
    let sigma1 = k[1].mul_add(th_y, rates.y_e_dot);
    let sigma1_dot = (k[0] * k[1] * sech2(th_y)).mul_add(rates.y_e_dot, rates.y_e_ddot);
    let th1 = sigma1.tanh();
    let sigma2 = k[2].mul_add(integ, e.phi_e);
    let sigma2_dot = k[2].mul_add(th1, rates.phi_e_dot);
    let th2 = sigma2.tanh();
    let sigma3 = k[3].mul_add(th2, sigma2_dot);
    let sigma2_ddot = (k[2] * sech2(th1)).mul_add(sigma1_dot, yaw_acc - rates.phi_r_ddot);
    let sigma3_dot = (k[3] * sech2(th2)).mul_add(sigma2_dot, sigma2_ddot);
    let sigma4 = k[4].mul_add(sigma3.tanh(), sigma3_dot);
    let rudder_rate_cmd = (-k[5]).mul_add(sigma4, -(epsilon * sigma4.tanh()));
    IsmcOutput {
        sigma: [sigma1, sigma2, sigma3, sigma4],
        sigma_dot: [sigma1_dot, sigma2_dot, sigma3_dot],
        rudder_rate_cmd,
        integrator_rate: th1,
    }
}

/// Steering-gear limits in the working precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringConsts<T> {
    /// Largest rudder angle δ_max [rad] (35°).
    pub max_angle: T,
    /// Largest rudder rate δ̇_max [rad/s] (2.32°/s, the SOLAS minimum).
    pub max_rate: T,
}

/// The rudder rate the gear delivers (docs/model.md §2): the command clamped to ±δ̇_max, and zero when
/// the rudder is at a stop and the command would push it further.
#[inline(always)]
pub fn steering_gear<T: Real>(s: &SteeringConsts<T>, delta: T, rate_cmd: T) -> T {
    let zero = T::zero();
    let rate = rate_cmd.clamp_to(-s.max_rate, s.max_rate);
    let at_stbd_stop = delta.ge(s.max_angle).and(rate.gt(zero));
    let at_port_stop = delta.le(-s.max_angle).and(rate.lt(zero));
    T::select(at_stbd_stop.or(at_port_stop), zero, rate)
}
