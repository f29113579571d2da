//! Disturbances: wind, waves and a uniform current (docs/model.md §5). All are deterministic functions
//! of time and state, so every backend reproduces the same run.
//!
//! Conventions: wind and waves are given by the direction they **come from**, the current by
//! the direction it **flows towards**, all clockwise from north in degrees at the interface.
//!
//! - Wind (Fossen's simplified coefficients, docs/model.md §5.3): relative wind from the
//!   ship's velocity **over ground**; X = ½ρ_a V_rw² C_X A_F, Y = ½ρ_a V_rw² C_Y A_L,
//!   N = ½ρ_a V_rw² C_N A_L L with C_X = −c_x cos γ, C_Y = c_y sin γ, C_N = c_n sin 2γ and
//!   γ = −atan2(v_rw, u_rw). They are evaluated without forming γ (V² cos γ = V u_rw,
//!   V² sin γ = −V v_rw), which is exact and has no atan2(0, 0).
//! - Waves: first-order Froude–Krylov force of a regular wave (docs/model.md §5.4) with the
//!   phase θ = ω t − k (x cos μ + y sin μ) at midship (μ the direction the waves travel
//!   towards), so the encounter frequency follows the ship's speed and heading; plus the
//!   second-order mean drift of §5(b). ζ_a = h/2, deep water k = ω²/g.
//! - Current: uniform and constant; the hydrodynamic forces use the velocity through the water
//!   and the current is added to the ground track (docs/model.md §5.2).

use serde::{Deserialize, Serialize};

use crate::model::ship::ShipParams;
use crate::numerics::error::{Error, Result};
use crate::numerics::real::{sum_of_products, wrap_angle, Real};

/// Standard gravity [m/s²].
pub const GRAVITY: f64 = 9.80665;
/// Default air density [kg/m³].
pub const AIR_DENSITY: f64 = 1.225;

/// Wind: a uniform, steady true wind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// True wind speed [m/s] (paper: 15).
    pub speed_ms: f64,
    /// Direction the wind comes from, clockwise from north [deg] (paper: 140).
    pub from_deg: f64,
    /// Fossen's coefficients (c_x, c_y, c_n) [-]; default (0.90, 0.95, 0.20).
    #[serde(
        default = "default_wind_coefficients",
        deserialize_with = "crate::numerics::exact::array"
    )]
    pub coefficients: [f64; 3],
    /// Air density ρ_a [kg/m³]; default 1.225.
    #[serde(default = "default_air_density")]
    pub air_density: f64,
}

fn default_wind_coefficients() -> [f64; 3] {
    [0.90, 0.95, 0.20]
}
fn default_air_density() -> f64 {
    AIR_DENSITY
}

/// Uniform, constant current.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Current {
    /// Current speed V_c [m/s] (paper: 2.5).
    pub speed_ms: f64,
    /// Direction the current flows towards β_c, clockwise from north [deg] (paper: 160).
    pub towards_deg: f64,
}

/// Unit of a wave frequency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FrequencyUnit {
    /// Radians per second.
    #[serde(rename = "rad/s")]
    RadPerSecond,
    /// Hertz (cycles per second).
    #[serde(rename = "Hz")]
    Hertz,
}

/// A frequency that carries its unit (`{ value = 0.6, unit = "rad/s" }`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frequency {
    /// The number.
    pub value: f64,
    /// Its unit.
    pub unit: FrequencyUnit,
}

impl std::fmt::Display for Frequency {
    /// As written, with the angular value when it was given in hertz (`1 Hz (6.2832 rad/s)`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let value = crate::numerics::error::short_form(self.value.to_string());
        match self.unit {
            FrequencyUnit::RadPerSecond => write!(f, "{value} rad/s"),
            FrequencyUnit::Hertz => write!(f, "{value} Hz ({:.4} rad/s)", self.rad_per_s()),
        }
    }
}

impl Frequency {
    /// Angular frequency [rad/s].
    pub fn rad_per_s(&self) -> f64 {
        match self.unit {
            FrequencyUnit::RadPerSecond => self.value,
            FrequencyUnit::Hertz => std::f64::consts::TAU * self.value,
        }
    }
}

/// A regular long-crested wave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waves {
    /// Wave height h [m] (amplitude ζ_a = h/2; paper: 4).
    pub height_m: f64,
    /// Wave frequency ω (paper: "0.6", taken as 0.6 rad/s, λ ≈ 171 m; see docs/model.md §5).
    pub frequency: Frequency,
    /// Direction the waves come from [deg]; default: the wind's direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_deg: Option<f64>,
    /// Include the first-order (oscillating) force; default true.
    #[serde(default = "yes")]
    pub first_order: bool,
    /// Include the second-order mean drift force; default true.
    #[serde(default = "yes")]
    pub drift: bool,
}

fn yes() -> bool {
    true
}

/// The three disturbances of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbances {
    /// Wind.
    pub wind: Wind,
    /// Current.
    pub current: Current,
    /// Waves.
    pub waves: Waves,
}

impl Disturbances {
    /// No wind, no current, no waves.
    pub fn calm() -> Self {
        Disturbances {
            wind: Wind {
                speed_ms: 0.0,
                from_deg: 0.0,
                coefficients: default_wind_coefficients(),
                air_density: AIR_DENSITY,
            },
            current: Current {
                speed_ms: 0.0,
                towards_deg: 0.0,
            },
            waves: Waves {
                height_m: 0.0,
                frequency: Frequency {
                    value: 0.6,
                    unit: FrequencyUnit::RadPerSecond,
                },
                from_deg: None,
                first_order: true,
                drift: true,
            },
        }
    }

    /// The paper's sea (§4 of the paper): wind 15 m/s from 140°, current 2.5 m/s towards 160°,
    /// waves 4 m at 0.6 rad/s from the wind's direction.
    pub fn paper() -> Self {
        let mut d = Self::calm();
        d.wind.speed_ms = 15.0;
        d.wind.from_deg = 140.0;
        d.current.speed_ms = 2.5;
        d.current.towards_deg = 160.0;
        d.waves.height_m = 4.0;
        d
    }

    /// Checks ranges; `prefix` is the dotted path of this table in the scenario file.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let check = |field: &str, v: f64, lo: f64, hi: f64| -> Result<()> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(Error::field(
                    format!("{prefix}{field}"),
                    v,
                    format!("[{lo}, {hi}]"),
                ))
            }
        };
        check("wind.speed_ms", self.wind.speed_ms, 0.0, 60.0)?;
        check("wind.from_deg", self.wind.from_deg, -360.0, 360.0)?;
        check("wind.air_density", self.wind.air_density, 0.5, 2.0)?;
        for (i, &c) in self.wind.coefficients.iter().enumerate() {
            check(&format!("wind.coefficients[{i}]"), c, 0.0, 5.0)?;
        }
        check("current.speed_ms", self.current.speed_ms, 0.0, 5.0)?;
        check(
            "current.towards_deg",
            self.current.towards_deg,
            -360.0,
            360.0,
        )?;
        check("waves.height_m", self.waves.height_m, 0.0, 20.0)?;
        if let Some(from) = self.waves.from_deg {
            check("waves.from_deg", from, -360.0, 360.0)?;
        }
        let omega = self.waves.frequency.rad_per_s();
        if !(omega.is_finite() && (0.1..=5.0).contains(&omega)) {
            return Err(Error::field(
                format!("{prefix}waves.frequency"),
                self.waves.frequency,
                "an angular frequency in [0.1, 5] rad/s (0.0159 to 0.796 Hz)",
            ));
        }
        Ok(())
    }

    /// The direction the waves come from [deg] (default: the wind's).
    pub fn wave_from_deg(&self) -> f64 {
        self.waves.from_deg.unwrap_or(self.wind.from_deg)
    }
}

/// Disturbance constants in the working precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvConsts<T> {
    /// Current velocity over ground, north and east components [m/s].
    pub current: [T; 2],
    /// Wind velocity over ground (the direction it blows towards), north and east [m/s].
    pub wind: [T; 2],
    /// Wind force factors: X = f₀ V u_rw, Y = f₁ V v_rw, N = f₂ u_rw v_rw [kg/m, kg/m, kg].
    pub wind_factors: [T; 3],
    /// Wave angular frequency ω [rad/s].
    pub wave_omega: T,
    /// Wave-number vector k (cos μ, sin μ) [1/m].
    pub wave_number: [T; 2],
    /// Direction of wave travel (cos μ, sin μ).
    pub wave_dir: [T; 2],
    /// (k L/2, k B/2) [-]: b = k L/2 cos χ, c = k B/2 sin χ.
    pub wave_half_kl_kb: [T; 2],
    /// First-order factors: X = f₀ sin b sinc c sin θ, Y = f₁ sinc b sin c sin θ,
    /// N = [f₂ sin b g(c) − f₃ sin c g(b)] cos θ with g(z) = (z cos z − sin z)/z².
    pub wave_first: [T; 4],
    /// Mean drift: X = f₀ cos(μ−ψ), Y = f₁ sin(μ−ψ), N = f₂ sin(μ−ψ) [N, N, N m].
    pub wave_drift: [T; 3],
}

/// Below this |z| the wave terms sin z/z and (z cos z − sin z)/z² use their Taylor series.
pub const TAYLOR_LIMIT: f64 = 0.1;

impl<T: Real> EnvConsts<T> {
    /// Converts every constant to another precision (each by [`Real::from_f64`]).
    pub fn cast<U: Real>(&self) -> EnvConsts<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        EnvConsts {
            current: self.current.map(f),
            wind: self.wind.map(f),
            wind_factors: self.wind_factors.map(f),
            wave_omega: f(self.wave_omega),
            wave_number: self.wave_number.map(f),
            wave_dir: self.wave_dir.map(f),
            wave_half_kl_kb: self.wave_half_kl_kb.map(f),
            wave_first: self.wave_first.map(f),
            wave_drift: self.wave_drift.map(f),
        }
    }

    /// Derives the constants for `ship` in the sea `dist`.
    pub fn new(dist: &Disturbances, ship: &ShipParams) -> Self {
        let f = T::from_f64;
        let (cur_s, cur_c) = dist.current.towards_deg.to_radians().sin_cos();
        let vc = dist.current.speed_ms;
        // Blowing towards = coming from + 180°.
        let (w_s, w_c) = (dist.wind.from_deg.to_radians() + std::f64::consts::PI).sin_cos();
        let vw = dist.wind.speed_ms;
        let half_rho_a = 0.5 * dist.wind.air_density;
        let [cx, cy, cn] = dist.wind.coefficients;

        let omega = dist.waves.frequency.rad_per_s();
        let k = omega * omega / GRAVITY;
        let zeta = 0.5 * dist.waves.height_m;
        let mu = dist.wave_from_deg().to_radians() + std::f64::consts::PI;
        let (mu_s, mu_c) = mu.sin_cos();
        let (l, b, d, rho) = (ship.lpp, ship.breadth, ship.draft, ship.rho);
        let a = rho * GRAVITY * (1.0 - (-k * d).exp()) / (k * k);
        let first = if dist.waves.first_order { 1.0 } else { 0.0 };
        let s_amp = k * zeta * first;
        let lam_over_l = std::f64::consts::TAU / k / l;
        let poly =
            |c: [f64; 4]| c[0] + lam_over_l * (c[1] + lam_over_l * (c[2] + lam_over_l * c[3]));
        let c_xw = poly([0.05, -0.20, 0.75, -0.51]);
        let c_yw = poly([0.46, 6.83, -15.65, 8.44]);
        let c_nw = poly([-0.11, 0.68, -0.79, 0.21]);
        let drift = if dist.waves.drift {
            0.5 * rho * l * zeta * zeta
        } else {
            0.0
        };

        EnvConsts {
            current: [f(vc * cur_c), f(vc * cur_s)],
            wind: [f(vw * w_c), f(vw * w_s)],
            wind_factors: [
                f(-cx * half_rho_a * ship.wind_area_front),
                f(-cy * half_rho_a * ship.wind_area_lateral),
                f(-2.0 * cn * half_rho_a * ship.wind_area_lateral * l),
            ],
            wave_omega: f(omega),
            wave_number: [f(k * mu_c), f(k * mu_s)],
            wave_dir: [f(mu_c), f(mu_s)],
            wave_half_kl_kb: [f(0.5 * k * l), f(0.5 * k * b)],
            wave_first: [
                f(2.0 * a * b * s_amp),
                f(-2.0 * a * l * s_amp),
                f(a * s_amp * b * b),
                f(a * s_amp * l * l),
            ],
            wave_drift: [f(drift * c_xw), f(drift * c_yw), f(drift * l * c_nw)],
        }
    }
}

/// The two shape functions of the first-order wave force, sin z / z and
/// (z cos z − sin z)/z², each with its Taylor series near 0, sharing one division.
#[inline(always)]
fn wave_shapes<T: Real>(z: T, sin_z: T, cos_z: T) -> (T, T) {
    let f = T::from_f64;
    let small = z.abs().lt(f(TAYLOR_LIMIT));
    let z2 = z * z;
    let inv_z = T::one() / T::select(small, T::one(), z);
    let sinc_series = z2
        .mul_add(f(1.0 / 120.0), f(-1.0 / 6.0))
        .mul_add(z2, T::one());
    let moment_series = z * z2
        .mul_add(f(-1.0 / 840.0), f(1.0 / 30.0))
        .mul_add(z2, f(-1.0 / 3.0));
    (
        T::select(small, sinc_series, sin_z * inv_z),
        T::select(
            small,
            moment_series,
            z.mul_add(cos_z, -sin_z) * inv_z * inv_z,
        ),
    )
}

/// Current velocity in body axes (u_c, v_c) [m/s] for heading (cos ψ, sin ψ).
#[inline(always)]
pub fn current_body<T: Real>(env: &EnvConsts<T>, cos_psi: T, sin_psi: T) -> [T; 2] {
    let [cn, ce] = env.current;
    [cn * cos_psi + ce * sin_psi, ce * cos_psi - cn * sin_psi]
}

/// Wind force and moment [N, N, N m] on a ship moving at (u, v) through the water, heading
/// (cos ψ, sin ψ).
#[inline(always)]
pub fn wind_forces<T: Real>(env: &EnvConsts<T>, u: T, v: T, cos_psi: T, sin_psi: T) -> [T; 3] {
    // Ship over ground minus air over ground, in body axes.
    let rel_n = env.current[0] - env.wind[0];
    let rel_e = env.current[1] - env.wind[1];
    let u_rw = sum_of_products(u, [(rel_n, cos_psi), (rel_e, sin_psi)]);
    let v_rw = sum_of_products(v, [(rel_e, cos_psi), (-rel_n, sin_psi)]);
    let v_rel = u_rw.mul_add(u_rw, v_rw * v_rw).sqrt();
    let [fx, fy, fn_] = env.wind_factors;
    [fx * v_rel * u_rw, fy * v_rel * v_rw, fn_ * u_rw * v_rw]
}

/// Wave force and moment [N, N, N m] on a ship at midship position (x, y) with heading
/// (cos ψ, sin ψ) at time t: first-order Froude–Krylov plus mean drift.
#[inline(always)]
pub fn wave_forces<T: Real>(
    env: &EnvConsts<T>,
    x: T,
    y: T,
    cos_psi: T,
    sin_psi: T,
    t: T,
) -> [T; 3] {
    let [mu_c, mu_s] = env.wave_dir;
    // Encounter angle χ = ψ − μ (0 = following seas).
    let cos_chi = cos_psi.mul_add(mu_c, sin_psi * mu_s);
    let sin_chi = sin_psi.mul_add(mu_c, -(cos_psi * mu_s));
    let b = env.wave_half_kl_kb[0] * cos_chi;
    let c = env.wave_half_kl_kb[1] * sin_chi;
    let (sin_b, cos_b) = b.sin_cos();
    let (sin_c, cos_c) = c.sin_cos();
    let (sinc_b, moment_b) = wave_shapes(b, sin_b, cos_b);
    let (sinc_c, moment_c) = wave_shapes(c, sin_c, cos_c);
    // Reduced before sin/cos so f32 keeps its accuracy late in a run.
    let [k_n, k_e] = env.wave_number;
    let theta = wrap_angle(env.wave_omega.mul_add(t, -k_n.mul_add(x, k_e * y)));
    let (sin_theta, cos_theta) = theta.sin_cos();
    let [f0, f1, f2, f3] = env.wave_first;
    let x1 = f0 * sin_b * sinc_c * sin_theta;
    let y1 = f1 * sinc_b * sin_c * sin_theta;
    let n1 = (f2 * sin_b).mul_add(moment_c, -(f3 * sin_c * moment_b)) * cos_theta;
    // sin(μ − ψ) = −sin χ: the drift pushes the ship the way the waves travel.
    let [d0, d1, d2] = env.wave_drift;
    [
        d0.mul_add(cos_chi, x1),
        (-d1).mul_add(sin_chi, y1),
        (-d2).mul_add(sin_chi, n1),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taylor_branches_join_the_closed_forms() {
        for &z in &[0.0999_f64, 0.1001, -0.0999, -0.1001] {
            let (s, c) = z.sin_cos();
            let (sinc, g) = wave_shapes(z, s, c);
            assert!((sinc - s / z).abs() < 1e-9);
            let exact = (z * c - s) / (z * z);
            assert!((g - exact).abs() < 1e-9, "z={z}: {g} vs {exact}");
        }
        assert_eq!(wave_shapes(0.0_f64, 0.0, 1.0), (1.0, 0.0));
    }
}
