//! Compiling a validated scenario into what the simulation layer runs: [`SimParams`] in the
//! working precision (every constant built in f64 and rounded once) and the [`Voyage`] of
//! stretches between changes of the sea (docs/model.md §1, §5, §6, §8).

use crate::model::control::SteeringConsts;
use crate::model::cost::{ChatterPenalty, CostConsts, CONTROLLER_LIMIT};
use crate::model::env::{Disturbances, EnvConsts};
use crate::model::ship::MmgConsts;
use crate::numerics::error::Result;
use crate::numerics::real::Real;
use crate::numerics::{count, KNOT};
use crate::sim::voyage::Voyage;
use crate::sim::{SimParams, State};

use super::Scenario;

impl<T: Real> SimParams<T> {
    /// Converts a validated scenario (its initial sea).
    pub fn new(sc: &Scenario) -> Result<Self> {
        Self::with_sea(sc, &sc.spec.disturbances())
    }

    /// Converts a validated scenario with the sea `sea` in place of its own.
    pub fn with_sea(sc: &Scenario, sea: &Disturbances) -> Result<Self> {
        let f = T::from_f64;
        let s = &sc.spec;
        let dt = s.simulation.dt_s;
        let steps = sc.steps();
        let u0 = sc.initial_speed();
        let cost = &s.cost;
        let max_rudder = s.steering.max_angle_deg.to_radians();
        Ok(SimParams {
            ship: MmgConsts::new(&sc.ship, sc.propeller_rps),
            env: EnvConsts::new(sea, &sc.ship),
            legs: s.path.legs()?,
            steering: SteeringConsts {
                max_angle: f(max_rudder),
                max_rate: f(s.steering.max_rate_degs.to_radians()),
            },
            epsilon: f(s.controller.epsilon),
            cost: CostConsts {
                weights: cost.lambda.map(f),
                window: cost.chatter_window_steps,
                chatter_target_deg: f(cost.chatter_target_deg),
                two_sided: cost.chatter_penalty == ChatterPenalty::TwoSided,
                max_rudder: f(max_rudder),
                track_bound: f(cost.track_bound_m),
                bound_from_step: count((cost.track_bound_after_s / dt - 1e-9).ceil().max(0.0)),
                runaway_track: f(cost.runaway_track_m),
                surge_limits: [f(0.1 * u0), f(2.0 * u0)],
                max_sway: f(u0),
                max_yaw_rate: f(cost.runaway_yaw_rate_degs.to_radians()),
                min_path_scale: f(0.05),
                controller_limit: f(CONTROLLER_LIMIT),
                settle_threshold: f(cost.settle_threshold_m),
                steps,
                dt,
            },
            dt: f(dt),
            steps,
            initial: State {
                x: f(s.initial.x_m),
                y: f(s.initial.y_m),
                psi: f(s.initial.heading_deg.to_radians()),
                u: f(s.initial.speed_kn * KNOT),
                v: f(s.initial.sway_ms),
                r: f(s.initial.yaw_rate_degs.to_radians()),
                delta: f(s.initial.rudder_deg.to_radians()),
                integ: T::zero(),
            },
        })
    }
}

impl<T: Real> Voyage<T> {
    /// The voyage of a validated scenario (one stretch when its sea never changes).
    pub fn new(sc: &Scenario) -> Result<Self> {
        let segments = sc
            .spec
            .sea_schedule()
            .into_iter()
            .map(|(step, sea)| Ok((step, SimParams::with_sea(sc, &sea)?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Voyage::from_segments(segments))
    }
}
