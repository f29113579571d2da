//! The run summary (docs/model.md §9): J, its terms, feasibility, the docs/model.md §6 metrics and the context a
//! reader needs to interpret them (scenario, ship, propeller, dt, conventions).

use serde::Serialize;

use crate::model::control::Gains;
use crate::model::cost::CostSummary;
use crate::numerics::error::{Error, Result};
use crate::scenario::Scenario;

/// Direction conventions, printed in every report (docs/model.md §1).
pub const CONVENTIONS: &str = "x north, y east, heading clockwise from north; positive rudder \
    turns to starboard; y_e > 0 when the ship is to starboard of the path; wind and waves: \
    direction they come from; current: direction it flows towards";

/// The summary of one controller run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// J, terms, feasibility, violation and metrics.
    #[serde(flatten)]
    pub cost: CostSummary,
    /// Gains k0..k5.
    pub gains: Gains,
    /// Propeller rate [rps].
    pub propeller_rps: f64,
    /// RK4 step [s].
    pub dt_s: f64,
    /// Run length [s].
    pub duration_s: f64,
    /// Scenario name.
    pub scenario: String,
    /// Ship name.
    pub ship: String,
    /// What the ship data are and what is estimated.
    pub ship_note: String,
    /// How the propeller rate was chosen.
    pub propeller: String,
    /// Wave frequency as used [rad/s] (the paper's "0.6" read as rad/s, docs/model.md §5).
    pub wave_frequency_rad_s: f64,
    /// Backend that ran it.
    pub backend: String,
    /// Direction conventions.
    pub conventions: &'static str,
}

impl RunSummary {
    /// Bundles a cost summary with its context.
    pub fn new(sc: &Scenario, gains: Gains, cost: CostSummary, backend: &str) -> Self {
        RunSummary {
            cost,
            gains,
            propeller_rps: sc.propeller_rps,
            dt_s: sc.spec.simulation.dt_s,
            duration_s: sc.run_length_s(),
            scenario: sc.spec.name.clone(),
            ship: sc.ship.name.clone(),
            ship_note: sc.ship.note.clone(),
            propeller: if sc.self_propelled {
                format!(
                    "self-propulsion at {} kn (calm water), held constant",
                    sc.spec.initial.speed_kn
                )
            } else {
                "given in the scenario, held constant".into()
            },
            wave_frequency_rad_s: sc.spec.waves.frequency.rad_per_s(),
            backend: backend.into(),
            conventions: CONVENTIONS,
        }
    }

    /// Pretty JSON text.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::Runtime(format!("cannot encode JSON: {e}")))
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let c = &self.cost;
        let opt = |v: Option<f64>, unit: &str| match v {
            Some(x) => format!("{x:.2} {unit}"),
            None => "n/a".to_string(),
        };
        let t = &c.terms;
        let mut s = String::new();
        let mut line = |k: &str, v: String| s.push_str(&format!("{k:<34} {v}\n"));
        line(
            "scenario",
            format!(
                "{} (dt {} s, {} s)",
                self.scenario, self.dt_s, self.duration_s
            ),
        );
        line("ship", self.ship.clone());
        line(
            "propeller",
            format!("{:.4} rps ({})", self.propeller_rps, self.propeller),
        );
        line(
            "gains k0..k5",
            self.gains
                .iter()
                .map(|g| format!("{g:.5}"))
                .collect::<Vec<_>>()
                .join(", "),
        );
        line("J", format!("{:.4}", c.j));
        line(
            "  terms",
            format!(
                "track {:.4}, heading {:.4}, chatter {:.4}, yaw rate {:.4}, rudder {:.4}",
                t.track, t.heading, t.chatter, t.yaw_rate, t.rudder
            ),
        );
        line(
            "feasible",
            if c.feasible {
                "yes".into()
            } else if c.runaway {
                format!(
                    "no (ran away in step {}: a state or controller bound was broken after {} \
                     steps run; violation {:.3} m)",
                    c.steps_run + 1,
                    c.steps_run,
                    c.violation
                )
            } else {
                format!("no (|y_e| > D after t_D; violation {:.3} m)", c.violation)
            },
        );
        line("max |rudder|", format!("{:.2} deg", c.max_rudder_deg));
        line("settling time (|y_e| < 50 m)", opt(c.settling_time_s, "s"));
        line(
            "RMS |y_e| after settling",
            opt(c.rms_ye_after_settling_m, "m"),
        );
        line(
            "max |y_e| after settling",
            opt(c.max_ye_after_settling_m, "m"),
        );
        line("RMS |y_e| last third", opt(c.rms_ye_last_third_m, "m"));
        line("max |y_e| last third", opt(c.max_ye_last_third_m, "m"));
        line(
            "mean |phi_e| after settling",
            opt(c.mean_abs_phie_after_settling_deg, "deg"),
        );
        line(
            "rudder reversals",
            format!("{:.2} per min", c.reversals_per_min),
        );
        line(
            "total chattering",
            format!("{:.3} deg", c.chatter_total_deg),
        );
        line("backend", self.backend.clone());
        s
    }
}
