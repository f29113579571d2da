//! Voyage ensembles (docs/model.md §8.8): voyages whose sea at departure is drawn from the
//! `[ensemble]` distributions and whose sea then changes in ways nobody knew at departure, drawn
//! from the `[voyages]` table: how many changes, when, and how large (each uniform on its
//! range). Seeded, so a voyage reproduces from its seed and index.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::ensemble::EnsembleSpec;
use super::{DisturbanceChange, Scenario};
use crate::numerics::error::{Error, Result};

/// The `[voyages]` table: how each voyage's sea changes after departure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoyagesSpec {
    /// Number of voyages N (`--voyages`); 0: one voyage, the scenario's own.
    pub count: usize,
    /// Seed of the draws, the departure seas' and the changes' (`--voyage-seed`).
    pub seed: u64,
    /// Changes per voyage, an integer range.
    pub changes: [usize; 2],
    /// When each change happens, as a fraction of the run's length (rounded to the step,
    /// sorted, at least one step apart).
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub at_fraction: [f64; 2],
    /// Wind veer at a change: added to the direction it comes from [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wind_veer_deg: [f64; 2],
    /// Factor on the wind speed at a change.
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wind_speed_factor: [f64; 2],
    /// Factor on the current speed at a change.
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub current_speed_factor: [f64; 2],
    /// Turn of the current at a change: added to the direction it flows towards [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub current_turn_deg: [f64; 2],
    /// Factor on the wave height at a change.
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wave_height_factor: [f64; 2],
    /// Turn of the waves at a change, on top of the wind's veer (the sea follows the wind)
    /// [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wave_turn_deg: [f64; 2],
}

impl Default for VoyagesSpec {
    /// One or two changes between 20 % and 80 % of the run (300 s and 1 200 s of the paper's
    /// 1 500 s); at each, the wind veers by up to ±90° and
    /// its speed changes by a factor 0.6–1.6, the current turns by up to ±90° and its speed by
    /// 0.5–2, the waves follow the wind within ±20° and their height changes by 0.6–1.6.
    fn default() -> Self {
        VoyagesSpec {
            count: 0,
            seed: 0,
            changes: [1, 2],
            at_fraction: [0.2, 0.8],
            wind_veer_deg: [-90.0, 90.0],
            wind_speed_factor: [0.6, 1.6],
            current_speed_factor: [0.5, 2.0],
            current_turn_deg: [-90.0, 90.0],
            wave_height_factor: [0.6, 1.6],
            wave_turn_deg: [-20.0, 20.0],
        }
    }
}

impl VoyagesSpec {
    /// Checks the count and every range.
    pub fn validate(&self) -> Result<()> {
        if !(1..=1024).contains(&self.count) {
            return Err(Error::field("--voyages", self.count, "1 to 1024 voyages"));
        }
        let [lo, hi] = self.changes;
        if !(lo <= hi && hi <= 8) {
            return Err(Error::field(
                "voyages.changes",
                format!("[{lo}, {hi}]"),
                "a range lo <= hi within [0, 8]",
            ));
        }
        let ranges = [
            ("at_fraction", self.at_fraction, 0.0, 1.0),
            ("wind_veer_deg", self.wind_veer_deg, -180.0, 180.0),
            ("wind_speed_factor", self.wind_speed_factor, 0.0, 10.0),
            ("current_speed_factor", self.current_speed_factor, 0.0, 10.0),
            ("current_turn_deg", self.current_turn_deg, -180.0, 180.0),
            ("wave_height_factor", self.wave_height_factor, 0.0, 10.0),
            ("wave_turn_deg", self.wave_turn_deg, -180.0, 180.0),
        ];
        for (name, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= min && hi <= max) {
                return Err(Error::field(
                    format!("voyages.{name}"),
                    format!("[{lo}, {hi}]"),
                    format!("a range lo <= hi within [{min}, {max}]"),
                ));
            }
        }
        Ok(())
    }

    /// Draws the voyages around `base`: voyage i departs in member i of `departure`'s seas and
    /// then meets this table's changes, both drawn from `self.seed` (the changes in a generator
    /// of their own, one stream per voyage). Voyage i does not depend on how many are drawn.
    pub fn draw(&self, base: &Scenario, departure: &EnsembleSpec) -> Result<Vec<Scenario>> {
        self.validate()?;
        let seas = departure.draw(base, self.count, self.seed)?;
        let dt = base.spec.simulation.dt_s;
        let end = base.run_length_s();
        seas.into_iter()
            .enumerate()
            .map(|(i, mut sc)| {
                // Voyage by voyage, so the first voyages do not depend on the count.
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x766f_7961_6765);
                rng.set_stream(i as u64);
                let mut uniform = |[lo, hi]: [f64; 2]| lo + (hi - lo) * rng.random::<f64>();
                let [lo, hi] = self.changes;
                #[allow(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "a draw in [0, hi - lo + 1), floored"
                )]
                let n = lo + (((hi - lo + 1) as f64 * uniform([0.0, 1.0])) as usize).min(hi - lo);
                // Inside the run: from the first step to one step before its end.
                let mut times: Vec<f64> = (0..n)
                    .map(|_| {
                        ((uniform(self.at_fraction) * end / dt).round() * dt).clamp(dt, end - dt)
                    })
                    .collect();
                times.sort_by(f64::total_cmp);
                for k in 1..times.len() {
                    times[k] = times[k].max(times[k - 1] + dt);
                }
                let mut sea = sc.spec.disturbances();
                sc.spec.changes = times
                    .into_iter()
                    .map(|at_s| {
                        let veer = uniform(self.wind_veer_deg);
                        sea.wind.from_deg = in_circle(sea.wind.from_deg + veer);
                        sea.wind.speed_ms =
                            (sea.wind.speed_ms * uniform(self.wind_speed_factor)).min(60.0);
                        sea.current.speed_ms =
                            (sea.current.speed_ms * uniform(self.current_speed_factor)).min(5.0);
                        sea.current.towards_deg =
                            in_circle(sea.current.towards_deg + uniform(self.current_turn_deg));
                        sea.waves.height_m =
                            (sea.waves.height_m * uniform(self.wave_height_factor)).min(20.0);
                        let waves_from = sea.waves.from_deg.unwrap_or(sea.wind.from_deg - veer);
                        sea.waves.from_deg =
                            Some(in_circle(waves_from + veer + uniform(self.wave_turn_deg)));
                        DisturbanceChange {
                            at_s,
                            wind: Some(sea.wind.clone()),
                            current: Some(sea.current.clone()),
                            waves: Some(sea.waves.clone()),
                        }
                    })
                    .collect();
                sc.spec.name = format!("{} [voyage {i}]", base.spec.name);
                super::validate_spec(&sc.spec)?;
                Ok(sc)
            })
            .collect()
    }
}

/// An angle brought back into (−360, 360) [deg], unchanged when inside.
fn in_circle(deg: f64) -> f64 {
    if deg >= 360.0 {
        deg - 360.0
    } else if deg <= -360.0 {
        deg + 360.0
    } else {
        deg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_stay_inside_the_scenario_range() {
        assert_eq!(in_circle(370.0), 10.0);
        assert_eq!(in_circle(-400.0), -40.0);
        assert_eq!(in_circle(200.0), 200.0);
    }
}
