//! Robust tuning over disturbance ensembles (docs/model.md §5, §8): a controller tuned for one draw of
//! the sea is fragile, so each candidate is scored over N seas drawn from stated distributions
//! and the cost is an aggregate over them.
//!
//! Draws come from a seeded `ChaCha8Rng` on the host, in a fixed order (member by member:
//! wind speed, wind direction, current speed, current direction, wave height, wave frequency,
//! wave direction offset), so an ensemble is reproducible from its seed and the same for every
//! backend. Aggregation ([`Aggregate::combine`]) runs on the host over the members in index
//! order, whichever backend scored them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::cost::{CostSummary, CostTerms};
use crate::model::env::{Frequency, FrequencyUnit};
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;

/// How the members' results are combined into one cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Statistic {
    /// Mean J over the members.
    Mean,
    /// The largest J.
    Worst,
    /// The mean of the worst 10 % of J (at least one member): the worst decile.
    WorstDecile,
}

/// The aggregate cost of a candidate over an ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Aggregate {
    /// Statistic of J; default the mean.
    pub statistic: Statistic,
    /// A candidate is feasible when at least this fraction of members is; default 1 (all).
    pub min_feasible_fraction: f64,
}

impl Default for Aggregate {
    fn default() -> Self {
        Aggregate {
            statistic: Statistic::Mean,
            min_feasible_fraction: 1.0,
        }
    }
}

fn worst_decile(sorted_desc: &[f64]) -> f64 {
    let n = crate::numerics::count((sorted_desc.len() as f64 * 0.1).ceil().max(1.0));
    sorted_desc[..n].iter().sum::<f64>() / n as f64
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

fn mean_opt(xs: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let v: Vec<f64> = xs.collect::<Option<Vec<f64>>>()?;
    (!v.is_empty()).then(|| mean(v.into_iter()))
}

impl Aggregate {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_feasible_fraction > 0.0 && self.min_feasible_fraction <= 1.0) {
            return Err(Error::field(
                "ensemble.min_feasible_fraction",
                self.min_feasible_fraction,
                "(0, 1]",
            ));
        }
        Ok(())
    }

    /// One candidate's members (in member order) combined: J by the statistic, terms and
    /// metrics averaged (a metric is reported only when every member has it), feasible when
    /// the fraction of feasible members reaches the threshold, violation the members' mean
    /// (0 when feasible, so Deb's rules see a consistent pair).
    pub fn combine(&self, members: &[CostSummary]) -> CostSummary {
        let js: Vec<f64> = members.iter().map(|m| m.j).collect();
        let mut sorted = js.clone();
        sorted.sort_by(|a, b| b.total_cmp(a));
        let j = match self.statistic {
            Statistic::Mean => mean(js.iter().copied()),
            Statistic::Worst => sorted[0],
            Statistic::WorstDecile => worst_decile(&sorted),
        };
        let n = members.len() as f64;
        let feasible_fraction = members.iter().filter(|m| m.feasible).count() as f64 / n;
        let feasible = feasible_fraction + 1e-12 >= self.min_feasible_fraction;
        let term = |f: fn(&CostTerms) -> f64| mean(members.iter().map(|m| f(&m.terms)));
        CostSummary {
            j,
            terms: CostTerms {
                track: term(|t| t.track),
                heading: term(|t| t.heading),
                chatter: term(|t| t.chatter),
                yaw_rate: term(|t| t.yaw_rate),
                rudder: term(|t| t.rudder),
            },
            feasible,
            runaway: members.iter().any(|m| m.runaway),
            violation: if feasible {
                0.0
            } else {
                mean(members.iter().map(|m| m.violation))
            },
            steps_run: members.iter().map(|m| m.steps_run).min().unwrap_or(0),
            max_rudder_deg: members.iter().map(|m| m.max_rudder_deg).fold(0.0, f64::max),
            settling_time_s: mean_opt(members.iter().map(|m| m.settling_time_s)),
            rms_ye_after_settling_m: mean_opt(members.iter().map(|m| m.rms_ye_after_settling_m)),
            max_ye_after_settling_m: mean_opt(members.iter().map(|m| m.max_ye_after_settling_m)),
            rms_ye_last_third_m: mean_opt(members.iter().map(|m| m.rms_ye_last_third_m)),
            max_ye_last_third_m: mean_opt(members.iter().map(|m| m.max_ye_last_third_m)),
            mean_abs_phie_after_settling_deg: mean_opt(
                members.iter().map(|m| m.mean_abs_phie_after_settling_deg),
            ),
            reversals_per_min: mean(members.iter().map(|m| m.reversals_per_min)),
            chatter_total_deg: mean(members.iter().map(|m| m.chatter_total_deg)),
        }
    }
}

/// Distributions of the sea (uniform on each closed range) and the aggregate: the `[ensemble]`
/// table of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnsembleSpec {
    /// Number of members N (`--ensemble`); 0: no ensemble.
    pub members: usize,
    /// Seed of the draws (`--ensemble-seed`).
    pub seed: u64,
    /// Wind speed [m/s].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wind_speed_ms: [f64; 2],
    /// Direction the wind comes from [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wind_from_deg: [f64; 2],
    /// Current speed [m/s].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub current_speed_ms: [f64; 2],
    /// Direction the current flows towards [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub current_towards_deg: [f64; 2],
    /// Wave height [m].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wave_height_m: [f64; 2],
    /// Wave frequency [rad/s].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wave_frequency_rad_s: [f64; 2],
    /// Wave direction relative to the wind's [deg].
    #[serde(deserialize_with = "crate::numerics::exact::array")]
    pub wave_offset_deg: [f64; 2],
    /// How members combine.
    pub aggregate: Aggregate,
}

impl Default for EnsembleSpec {
    /// Around the paper's sea: wind 10–20 m/s from 95–185°, current 1.5–3.5 m/s towards
    /// 115–205°, waves 2–5 m at 0.5–0.7 rad/s within ±20° of the wind.
    fn default() -> Self {
        EnsembleSpec {
            members: 0,
            seed: 0,
            wind_speed_ms: [10.0, 20.0],
            wind_from_deg: [95.0, 185.0],
            current_speed_ms: [1.5, 3.5],
            current_towards_deg: [115.0, 205.0],
            wave_height_m: [2.0, 5.0],
            wave_frequency_rad_s: [0.5, 0.7],
            wave_offset_deg: [-20.0, 20.0],
            aggregate: Aggregate::default(),
        }
    }
}

impl EnsembleSpec {
    /// Checks every range (lo ≤ hi, inside the scenario limits).
    pub fn validate(&self) -> Result<()> {
        if self.members > 4096 {
            return Err(Error::field(
                "ensemble.members",
                self.members,
                "0 to 4096 members",
            ));
        }
        let ranges = [
            ("wind_speed_ms", self.wind_speed_ms, 0.0, 60.0),
            ("wind_from_deg", self.wind_from_deg, -360.0, 360.0),
            ("current_speed_ms", self.current_speed_ms, 0.0, 5.0),
            (
                "current_towards_deg",
                self.current_towards_deg,
                -360.0,
                360.0,
            ),
            ("wave_height_m", self.wave_height_m, 0.0, 20.0),
            ("wave_frequency_rad_s", self.wave_frequency_rad_s, 0.1, 5.0),
            ("wave_offset_deg", self.wave_offset_deg, -180.0, 180.0),
        ];
        for (name, [lo, hi], min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= min && hi <= max) {
                return Err(Error::field(
                    format!("ensemble.{name}"),
                    format!("[{lo}, {hi}]"),
                    format!("a range lo <= hi within [{min}, {max}]"),
                ));
            }
        }
        self.aggregate.validate()
    }

    /// Draws `members` seas for `base` (everything but the sea is the base scenario's) with
    /// seed `seed`.
    pub fn draw(&self, base: &Scenario, members: usize, seed: u64) -> Result<Vec<Scenario>> {
        self.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut uniform = |[lo, hi]: [f64; 2]| lo + (hi - lo) * rng.random::<f64>();
        (0..members)
            .map(|i| {
                let mut sc = base.clone();
                let s = &mut sc.spec;
                s.name = format!("{} [member {i}]", base.spec.name);
                s.wind.speed_ms = uniform(self.wind_speed_ms);
                s.wind.from_deg = uniform(self.wind_from_deg);
                s.current.speed_ms = uniform(self.current_speed_ms);
                s.current.towards_deg = uniform(self.current_towards_deg);
                s.waves.height_m = uniform(self.wave_height_m);
                s.waves.frequency = Frequency {
                    value: uniform(self.wave_frequency_rad_s),
                    unit: FrequencyUnit::RadPerSecond,
                };
                // Wind direction and offset may each span their whole range; their sum is
                // brought back into the field's [-360, 360] (a draw inside it is unchanged).
                let waves_from = s.wind.from_deg + uniform(self.wave_offset_deg);
                s.waves.from_deg = Some(if waves_from > 360.0 {
                    waves_from - 360.0
                } else if waves_from < -360.0 {
                    waves_from + 360.0
                } else {
                    waves_from
                });
                // The propeller stays at the base's rate: the sea does not change the engine
                // setting.
                s.changes.clear();
                crate::scenario::validate_spec(s)?;
                Ok(sc)
            })
            .collect()
    }
}

/// Distribution of a statistic over an ensemble: mean, median, 90th percentile, worst.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile (nearest rank).
    pub p90: f64,
    /// Mean of the worst 10 %.
    pub worst_decile_mean: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    /// The spread of `xs` (not empty).
    pub fn of(xs: &[f64]) -> Spread {
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        let rank =
            |q: f64| v[crate::numerics::count((q * v.len() as f64).ceil()).clamp(1, v.len()) - 1];
        let mut desc = v.clone();
        desc.reverse();
        Spread {
            mean: mean(v.iter().copied()),
            median: rank(0.5),
            p90: rank(0.9),
            worst_decile_mean: worst_decile(&desc),
            max: v[v.len() - 1],
        }
    }
}
