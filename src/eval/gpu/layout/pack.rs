//! Filling the buffer structs from the CPU's `f32` parameters and runs: renaming, `usize → u32`
//! and the checks that refuse what the kernel cannot run, kept apart from the layouts so those
//! stay a plain mirror of the shader.

use super::buffers::{
    CostParams, EnvParams, LaneResult, Leg, MmgParams, Params, StartState, SteeringParams, LEG_ARC,
    LEG_LINE, MAX_CHATTER_WINDOW, MAX_LEGS, NO_SEGMENT_END,
};
use crate::eval::gpu::GpuError;
use crate::model::path::{self, Leg as PathLeg};
use crate::sim::{Run, SimParams};

fn to_u32(what: &str, n: usize) -> Result<u32, GpuError> {
    u32::try_from(n).map_err(|_| GpuError::Unsupported(format!("{what} = {n} does not fit a u32")))
}

/// Packs the start of `run` into the GPU layout. The run's cost must start where the run
/// stands (a fresh run, or one from [`Run::horizon`]): the kernel restarts every sum, so a run
/// that has already accumulated samples is refused rather than silently cut.
///
/// Like [`pack_params`] this copies `f32` values and renames them; an `f64` snapshot is first
/// rounded with [`Run::cast`].
pub fn pack_start(run: &Run<f32>) -> Result<StartState, GpuError> {
    let done = run.cost.totals().steps_run;
    if done != 0 {
        return Err(GpuError::Input(format!(
            "a lane cannot start from a run at step {} whose cost already holds {done} samples: \
             restart its cost there first (Run::horizon)",
            run.step
        )));
    }
    let (prev_delta_deg, prev_increment, history) = run.cost.rudder_history();
    if history.len() > MAX_CHATTER_WINDOW {
        return Err(GpuError::Unsupported(format!(
            "cost.chatter_window_steps = {}: the GPU backend takes 1 to {MAX_CHATTER_WINDOW}",
            history.len()
        )));
    }
    let mut window = [0.0; MAX_CHATTER_WINDOW];
    window[..history.len()].copy_from_slice(history);
    let s = &run.state;
    Ok(StartState {
        x: s.x,
        y: s.y,
        psi: s.psi,
        u: s.u,
        v: s.v,
        r: s.r,
        delta: s.delta,
        integ: s.integ,
        step: to_u32("the start step", run.step)?,
        leg: to_u32("the active leg", run.leg)?,
        origin_step: to_u32("the cost's origin step", run.cost.origin_step())?,
        alive: u32::from(run.cost.alive),
        prev_delta_deg,
        prev_increment,
        chatter_now: run.cost.chatter_measure(),
        bumpless_k2: run.bumpless_k2.unwrap_or(0.0),
        window,
    })
}

/// The blocks of a voyage whose sea changes (docs/model.md §8), to be uploaded from block `first_block`
/// on: one block per stretch, each naming the step it ends at and the block after it, with the
/// stretch's legs (the same path each time). A voyage without changes is one block, as
/// [`pack_params`] packs it. Lanes start in the first block and switch between steps, where the
/// CPU's `Voyage::advance` switches.
pub fn pack_voyage(
    voyage: &crate::sim::voyage::Voyage<f32>,
    first_block: usize,
) -> Result<(Vec<Params>, Vec<Leg>), GpuError> {
    let segments = voyage.segments();
    let mut blocks = Vec::with_capacity(segments.len());
    let mut legs = Vec::with_capacity(segments.len() * MAX_LEGS);
    let start = Run::start(voyage.first());
    for (i, (_, p)) in segments.iter().enumerate() {
        let (mut block, block_legs) = pack_params_from(p, &start)?;
        if let Some((end, _)) = segments.get(i + 1) {
            block.segment_end = to_u32("the step of a sea change", *end)?;
            block.next_segment = to_u32("the voyage's block index", first_block + i + 1)?;
        }
        blocks.push(block);
        legs.extend(block_legs);
    }
    Ok((blocks, legs))
}

/// Packs one scenario's `f32` parameters into the GPU layout, with its lanes starting at t = 0
/// ([`Run::start`]): the params struct and its `MAX_LEGS` rows of the legs table (unused rows
/// zero).
///
/// This copies `f32` values that [`SimParams::new`] already converted with
/// [`crate::numerics::real::Real::from_f64`], so the shader sees bit for bit the constants of the CPU
/// `f32` path; the only work here is renaming and `usize → u32`.
pub fn pack_params(p: &SimParams<f32>) -> Result<(Params, Vec<Leg>), GpuError> {
    pack_params_from(p, &Run::start(p))
}

/// Packs a receding horizon (docs/model.md §8): lanes continue `run` for `horizon_steps` steps under
/// `p`, their cost restarted at the snapshot — the parameters and start that
/// [`Run::horizon`] makes for the CPU.
pub fn pack_horizon(
    p: &SimParams<f32>,
    run: &Run<f32>,
    horizon_steps: usize,
) -> Result<(Params, Vec<Leg>), GpuError> {
    let (params, start) = run.horizon(p, horizon_steps);
    pack_params_from(&params, &start)
}

/// Packs `p` with its lanes starting from `start` (a run whose cost starts where it stands).
pub fn pack_params_from(
    p: &SimParams<f32>,
    start: &Run<f32>,
) -> Result<(Params, Vec<Leg>), GpuError> {
    use crate::model::ship::mmg::{MIN_ADVANCE_RATIO, MIN_SPEED};
    let f = <f32 as crate::numerics::real::Real>::from_f64;
    if p.legs.is_empty() || p.legs.len() > MAX_LEGS {
        return Err(GpuError::Unsupported(format!(
            "a path of {} legs: the GPU backend takes 1 to {MAX_LEGS}",
            p.legs.len()
        )));
    }
    let c = &p.cost;
    if c.window == 0 || c.window > MAX_CHATTER_WINDOW {
        return Err(GpuError::Unsupported(format!(
            "cost.chatter_window_steps = {}: the GPU backend takes 1 to {MAX_CHATTER_WINDOW}",
            c.window
        )));
    }
    let s = &p.ship;
    let e = &p.env;
    let ship = MmgParams {
        lpp: s.lpp,
        half_rho_l_d: s.half_rho_l_d,
        r0_nd: s.hull_x[0],
        x_vv: s.hull_x[1],
        x_vr: s.hull_x[2],
        x_rr: s.hull_x[3],
        x_vvvv: s.hull_x[4],
        y_v: s.hull_y[0],
        y_r: s.hull_y[1],
        y_vvv: s.hull_y[2],
        y_vvr: s.hull_y[3],
        y_vrr: s.hull_y[4],
        y_rrr: s.hull_y[5],
        n_v: s.hull_n[0],
        n_r: s.hull_n[1],
        n_vvv: s.hull_n[2],
        n_vvr: s.hull_n[3],
        n_vrr: s.hull_n[4],
        n_rrr: s.hull_n[5],
        one_minus_wp0: s.one_minus_wp0,
        c1: s.c1,
        c2_plus_minus_one: s.c2_plus_minus_one,
        c2_minus_minus_one: s.c2_minus_minus_one,
        x_p_nd: s.x_p_nd,
        inv_n_dp: s.inv_n_dp,
        kt0: s.kt[0],
        kt1: s.kt[1],
        kt2: s.kt[2],
        thrust_factor: s.thrust_factor,
        l_r_nd: s.l_r_nd,
        gamma_r_plus: s.gamma_r_plus,
        gamma_r_minus: s.gamma_r_minus,
        epsilon_r: s.epsilon_r,
        kappa_r: s.kappa_r,
        eta: s.eta,
        rudder_factor: s.rudder_factor,
        one_minus_tr: s.one_minus_tr,
        one_plus_ah: s.one_plus_ah,
        rudder_yaw_arm: s.rudder_yaw_arm,
        m_plus_mx: s.m_plus_mx,
        m_plus_my: s.m_plus_my,
        xg_m: s.xg_m,
        inv_sway_yaw_11: s.inv_sway_yaw[0],
        inv_sway_yaw_12: s.inv_sway_yaw[1],
        inv_sway_yaw_22: s.inv_sway_yaw[2],
        min_speed: f(MIN_SPEED),
        min_advance_ratio: f(MIN_ADVANCE_RATIO),
        pad0: 0.0,
    };
    let env = EnvParams {
        current_n: e.current[0],
        current_e: e.current[1],
        wind_n: e.wind[0],
        wind_e: e.wind[1],
        wind_fx: e.wind_factors[0],
        wind_fy: e.wind_factors[1],
        wind_fn: e.wind_factors[2],
        wave_omega: e.wave_omega,
        wave_k_n: e.wave_number[0],
        wave_k_e: e.wave_number[1],
        wave_dir_c: e.wave_dir[0],
        wave_dir_s: e.wave_dir[1],
        wave_half_kl: e.wave_half_kl_kb[0],
        wave_half_kb: e.wave_half_kl_kb[1],
        wave_first_x: e.wave_first[0],
        wave_first_y: e.wave_first[1],
        wave_first_n_b: e.wave_first[2],
        wave_first_n_c: e.wave_first[3],
        drift_x: e.wave_drift[0],
        drift_y: e.wave_drift[1],
        drift_n: e.wave_drift[2],
        taylor_limit: f(crate::model::env::TAYLOR_LIMIT),
        pad0: 0.0,
        pad1: 0.0,
    };
    let cost = CostParams {
        w_track: c.weights[0],
        w_heading: c.weights[1],
        w_chatter: c.weights[2],
        w_yaw_rate: c.weights[3],
        w_rudder: c.weights[4],
        window: to_u32("cost.chatter_window_steps", c.window)?,
        chatter_target_deg: c.chatter_target_deg,
        two_sided: u32::from(c.two_sided),
        max_rudder: c.max_rudder,
        track_bound: c.track_bound,
        bound_from_step: to_u32("the first step after t_D", c.bound_from_step)?,
        runaway_track: c.runaway_track,
        surge_lo: c.surge_limits[0],
        surge_hi: c.surge_limits[1],
        max_sway: c.max_sway,
        max_yaw_rate: c.max_yaw_rate,
        min_path_scale: c.min_path_scale,
        controller_limit: c.controller_limit,
        settle_threshold: c.settle_threshold,
        steps: to_u32("the number of steps", c.steps)?,
        last_third_after: to_u32("the last third's start", (2 * c.steps) / 3)?,
        pad0: 0.0,
        pad1: 0.0,
        pad2: 0.0,
    };
    if start.leg >= p.legs.len() {
        return Err(GpuError::Input(format!(
            "the start's active leg {} is not one of the path's {} legs",
            start.leg,
            p.legs.len()
        )));
    }
    if start.step > p.steps {
        return Err(GpuError::Input(format!(
            "the start step {} is past the run's last step {}",
            start.step, p.steps
        )));
    }
    if start.cost.rudder_history().2.len() != c.window {
        return Err(GpuError::Input(format!(
            "the start's chattering window holds {} steps, the cost's {}",
            start.cost.rudder_history().2.len(),
            c.window
        )));
    }
    let params = Params {
        ship,
        env,
        steering: SteeringParams {
            max_angle: p.steering.max_angle,
            max_rate: p.steering.max_rate,
            epsilon: p.epsilon,
            pad0: 0.0,
        },
        cost,
        start: pack_start(start)?,
        dt: p.dt,
        steps: to_u32("the number of steps", p.steps)?,
        leg_count: to_u32("the number of legs", p.legs.len())?,
        min_radius: f(path::MIN_RADIUS),
        opaque_one: 1.0,
        segment_end: NO_SEGMENT_END,
        next_segment: 0,
        pad0: 0.0,
    };
    let mut legs = vec![Leg::default(); MAX_LEGS];
    for (row, leg) in legs.iter_mut().zip(&p.legs) {
        *row = match *leg {
            PathLeg::Line {
                origin,
                tangent,
                length,
            } => Leg {
                kind: LEG_LINE,
                px: origin[0],
                py: origin[1],
                tx: tangent[0],
                ty: tangent[1],
                length,
                ..Leg::default()
            },
            PathLeg::Arc {
                center,
                radius,
                turn_sign,
                curvature,
            } => Leg {
                kind: LEG_ARC,
                px: center[0],
                py: center[1],
                radius,
                turn_sign,
                curvature,
                ..Leg::default()
            },
        };
    }
    Ok((params, legs))
}

/// One lane's raw totals in `f64`, ready for [`crate::model::cost::CostTotals::summary`] (the same
/// function every backend uses).
pub fn totals_of(r: &LaneResult) -> crate::model::cost::CostTotals {
    let f = f64::from;
    crate::model::cost::CostTotals {
        term_sums: [
            f(r.track_sum),
            f(r.heading_sum),
            f(r.chatter_sum),
            f(r.yaw_rate_sum),
            f(r.rudder_sum),
        ],
        violation_sum: f(r.violation_sum),
        runaway: r.runaway != 0,
        bound_broken: r.bound_broken != 0,
        steps_run: r.steps_run as usize,
        reversals: f64::from(r.reversals),
        chatter_total_deg: f(r.chatter_total_deg),
        max_abs_delta_deg: f(r.max_abs_delta_deg),
        last_exceed_step: r.last_exceed_step as usize,
        after_sum_y2: f(r.after_sum_y2),
        after_max_y: f(r.after_max_y),
        after_sum_abs_phi: f(r.after_sum_abs_phi),
        last_third_sum_y2: f(r.last_third_sum_y2),
        last_third_max_y: f(r.last_third_max_y),
    }
}
