//! Validated configuration built from raw flags ([`crate::app::cli`]) and files, before any work
//! runs. Every error names the flag or file field and its allowed range.

use crate::app::cli::ScenarioArgs;
use crate::numerics::error::{Error, Result};
use crate::scenario::load_ship;
use crate::scenario::{load_scenario, validate_gains, Scenario};

/// The built-in scenario of every command but `adapt`.
pub const DEFAULT_SCENARIO: &str = "paper-circle";

/// Loads the scenario named by the flags, applies `--ship`, `--duration` and `--dt`, and
/// validates the result.
pub fn scenario_from_args(args: &ScenarioArgs) -> Result<Scenario> {
    scenario_or(args, DEFAULT_SCENARIO)
}

/// As [`scenario_from_args`], with `default` when `--scenario` is absent.
pub fn scenario_or(args: &ScenarioArgs, default: &str) -> Result<Scenario> {
    let (mut spec, base) = load_scenario(args.scenario.as_deref().unwrap_or(default))?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && (10.0..=1e5).contains(&d)) {
            return Err(Error::field("--duration", d, "[10, 100000] s"));
        }
        spec.simulation.duration_s = d;
        // Keep t_D inside a shortened run rather than rejecting the shorter run.
        spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(d);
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
    Scenario::resolve(spec, ship, base.as_deref())
}

/// Parses `--gains k0,k1,k2,k3,k4,k5`.
pub fn parse_gains(text: &str) -> Result<[f64; 6]> {
    parse_gains_flag("--gains", text)
}

/// Parses six comma-separated gains given with `flag`.
pub fn parse_gains_flag(flag: &str, text: &str) -> Result<[f64; 6]> {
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
    validate_gains(flag, &k)?;
    Ok(k)
}
