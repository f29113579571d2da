// Twin of src/model/cost.rs: the cost J, feasibility, violation and the metrics' raw totals (docs/model.md §6),
// accumulated per lane after every step. The update is branch-free on lane values exactly as
// the Rust one is, so a lane that runs away at a sample updates its sums the same way (Kahan
// adds of zero included) and then stops.

struct KahanSum {
    sum: f32,
    compensation: f32,
}

struct CostSample {
    y_e: f32,
    phi_e: f32,
    delta: f32,
    u: f32,
    v: f32,
    r: f32,
    curvature: f32,
    controller_within: bool,
}

// The chattering window lives here, in the lane's private (function) memory, laid out as the
// start record's (slot j in component j % 4 of vector j / 4).
struct CostAccumulator {
    terms: array<KahanSum, 5>,
    violation: KahanSum,
    alive: bool,
    bound_broken: bool,
    steps_run: u32,
    prev_delta_deg: f32,
    prev_increment: f32,
    window: array<vec4<f32>, MAX_CHATTER_WINDOW / 4u>,
    chatter_now: f32,
    // The Kahan compensation of M where CHATTER_SUM keeps it as a running sum (0 otherwise).
    chatter_compensation: f32,
    reversals: u32,
    chatter_total: KahanSum,
    max_abs_delta: f32,
    last_exceed_step: u32,
    after_sum_y2: KahanSum,
    after_max_y: f32,
    after_sum_phi: KahanSum,
    last_third_sum_y2: KahanSum,
    last_third_max_y: f32,
    origin_step: u32,
}

// 1.0, read from `Params.opaque_one` when a lane starts, so no compiler can fold it.
var<private> opaque_one: f32;

// Twin of `KahanSum::add` (by value: the sum with x added). The summation order is the CPU's,
// step by step, so the f32 sums over 10⁴ steps agree with the CPU f32 path to the last bits.
// The product with `opaque_one` (exact: it is 1.0) hides from the driver's optimiser that
// (t − s) − y is zero in real arithmetic: Mesa folds it (naga's SPIR-V marks no operation
// exact), which silently turns the sum into a plain f32 sum, 10× further from the CPU's.
fn kahan_sum_add(s: KahanSum, x: f32) -> KahanSum {
    let y = x - s.compensation;
    let t = (s.sum + y) * opaque_one;
    return KahanSum(t, (t - s.sum) - y);
}

// Twin of `CostAccumulator::restart_at`, applied to a lane's start record: every sum and metric
// starts at zero (WGSL zero-initialises them), while the rudder history (window, last angle and
// increment, M), the runaway flag and the origin step come from the record. The record of a
// fresh run (`Run::start`: δ_0 in degrees, no increment, an empty window, origin 0) makes this
// `CostAccumulator::new`, so fresh runs and horizons share this one path.
fn cost_accumulator_restart_at(start: StartState) -> CostAccumulator {
    var acc: CostAccumulator;
    acc.alive = start.alive != 0u;
    acc.bound_broken = false;
    acc.prev_delta_deg = start.prev_delta_deg;
    acc.prev_increment = start.prev_increment;
    acc.window = start.window;
    acc.chatter_now = start.chatter_now;
    acc.origin_step = start.origin_step;
    return acc;
}

// Twin of `CostAccumulator::runs_away`: divergence found by magnitude at a step end.
fn cost_accumulator_runs_away(c: CostParams, s: CostSample) -> bool {
    let within = abs(s.y_e) <= c.runaway_track
        && s.u >= c.surge_lo
        && s.u <= c.surge_hi
        && abs(s.v) <= c.max_sway
        && abs(s.r) <= c.max_yaw_rate
        && (1.0 - s.curvature * s.y_e) >= c.min_path_scale
        && s.controller_within;
    return !within;
}

// Twin of `CostAccumulator::controller_within`: the controller's surfaces and rudder-rate
// command within the controller limit, by magnitude.
fn cost_accumulator_controller_within(c: CostParams, sigma: vec4<f32>, rate_cmd: f32) -> bool {
    let limit = c.controller_limit;
    return abs(sigma.x) <= limit
        && abs(sigma.y) <= limit
        && abs(sigma.z) <= limit
        && abs(sigma.w) <= limit
        && abs(rate_cmd) <= limit;
}

// Twin of the `reset` closure in `CostAccumulator::update`: add (if live), then zero the sum
// and its compensation where `exceed` restarts the after-settling window.
fn kahan_sum_add_or_reset(s: KahanSum, add: f32, live: bool, exceed: bool) -> KahanSum {
    let kept = kahan_sum_add(s, select(0.0, add, live));
    return KahanSum(select(kept.sum, 0.0, exceed), select(kept.compensation, 0.0, exceed));
}

// Twin of `CostAccumulator::update`: accumulates sample `k` (1-based absolute step index: the
// window slot and the bound's t_D use it as it is, the metrics count from the origin).
fn cost_accumulator_update(acc: ptr<function, CostAccumulator>, c: CostParams, k: u32, s: CostSample) {
    let live = (*acc).alive && !cost_accumulator_runs_away(c, s);

    let delta_deg = s.delta * RAD_TO_DEG;
    let increment = delta_deg - (*acc).prev_delta_deg;
    let reversal = increment * (*acc).prev_increment < 0.0;
    let chatter_step = select(0.0, abs(increment), reversal);
    let slot = (k - 1u) % c.window;
    let old = (*acc).window[slot / 4u][slot % 4u];
    let written = select(old, chatter_step, live);
    (*acc).window[slot / 4u][slot % 4u] = written;
    // M, the window's sum, formed as CHATTER_SUM says (docs/gpu.md §The chattering window).
    // Full and blocks add the entries in index order from zero exactly as the CPU adds them.
    // Entries at and past `c.window` are never written and stay 0, and x + 0 = x (M ≥ 0 has no
    // −0 to lose), so full's MAX_CHATTER_WINDOW entries and blocks' whole 8-entry blocks that
    // cover the window give the CPU's sum bit for bit. The sum is written out instead of looped
    // because lavapipe (llvmpipe) caps the loop iterations of one invocation at 65535 in total,
    // inner loops included: a 50-step inner loop would end a run after ~1260 steps.
    var measure = 0.0;
    if (CHATTER_SUM == CHATTER_SUM_RUNNING) {
        // M carried from step to step with its Kahan compensation: the entry in, the entry
        // out. Equal to the window's sum up to rounding, not bit for bit.
        var running = kahan_sum_add(KahanSum((*acc).chatter_now, (*acc).chatter_compensation), written);
        running = kahan_sum_add(running, -old);
        measure = running.sum;
        (*acc).chatter_compensation = select((*acc).chatter_compensation, running.compensation, live);
    } else {
        const_assert MAX_CHATTER_WINDOW == 128u;
        let all = CHATTER_SUM == CHATTER_SUM_FULL;
        measure = measure + (*acc).window[0].x + (*acc).window[0].y + (*acc).window[0].z + (*acc).window[0].w + (*acc).window[1].x + (*acc).window[1].y + (*acc).window[1].z + (*acc).window[1].w;
        if (all || c.window > 8u) { measure = measure + (*acc).window[2].x + (*acc).window[2].y + (*acc).window[2].z + (*acc).window[2].w + (*acc).window[3].x + (*acc).window[3].y + (*acc).window[3].z + (*acc).window[3].w; }
        if (all || c.window > 16u) { measure = measure + (*acc).window[4].x + (*acc).window[4].y + (*acc).window[4].z + (*acc).window[4].w + (*acc).window[5].x + (*acc).window[5].y + (*acc).window[5].z + (*acc).window[5].w; }
        if (all || c.window > 24u) { measure = measure + (*acc).window[6].x + (*acc).window[6].y + (*acc).window[6].z + (*acc).window[6].w + (*acc).window[7].x + (*acc).window[7].y + (*acc).window[7].z + (*acc).window[7].w; }
        if (all || c.window > 32u) { measure = measure + (*acc).window[8].x + (*acc).window[8].y + (*acc).window[8].z + (*acc).window[8].w + (*acc).window[9].x + (*acc).window[9].y + (*acc).window[9].z + (*acc).window[9].w; }
        if (all || c.window > 40u) { measure = measure + (*acc).window[10].x + (*acc).window[10].y + (*acc).window[10].z + (*acc).window[10].w + (*acc).window[11].x + (*acc).window[11].y + (*acc).window[11].z + (*acc).window[11].w; }
        if (all || c.window > 48u) { measure = measure + (*acc).window[12].x + (*acc).window[12].y + (*acc).window[12].z + (*acc).window[12].w + (*acc).window[13].x + (*acc).window[13].y + (*acc).window[13].z + (*acc).window[13].w; }
        if (all || c.window > 56u) { measure = measure + (*acc).window[14].x + (*acc).window[14].y + (*acc).window[14].z + (*acc).window[14].w + (*acc).window[15].x + (*acc).window[15].y + (*acc).window[15].z + (*acc).window[15].w; }
        if (all || c.window > 64u) { measure = measure + (*acc).window[16].x + (*acc).window[16].y + (*acc).window[16].z + (*acc).window[16].w + (*acc).window[17].x + (*acc).window[17].y + (*acc).window[17].z + (*acc).window[17].w; }
        if (all || c.window > 72u) { measure = measure + (*acc).window[18].x + (*acc).window[18].y + (*acc).window[18].z + (*acc).window[18].w + (*acc).window[19].x + (*acc).window[19].y + (*acc).window[19].z + (*acc).window[19].w; }
        if (all || c.window > 80u) { measure = measure + (*acc).window[20].x + (*acc).window[20].y + (*acc).window[20].z + (*acc).window[20].w + (*acc).window[21].x + (*acc).window[21].y + (*acc).window[21].z + (*acc).window[21].w; }
        if (all || c.window > 88u) { measure = measure + (*acc).window[22].x + (*acc).window[22].y + (*acc).window[22].z + (*acc).window[22].w + (*acc).window[23].x + (*acc).window[23].y + (*acc).window[23].z + (*acc).window[23].w; }
        if (all || c.window > 96u) { measure = measure + (*acc).window[24].x + (*acc).window[24].y + (*acc).window[24].z + (*acc).window[24].w + (*acc).window[25].x + (*acc).window[25].y + (*acc).window[25].z + (*acc).window[25].w; }
        if (all || c.window > 104u) { measure = measure + (*acc).window[26].x + (*acc).window[26].y + (*acc).window[26].z + (*acc).window[26].w + (*acc).window[27].x + (*acc).window[27].y + (*acc).window[27].z + (*acc).window[27].w; }
        if (all || c.window > 112u) { measure = measure + (*acc).window[28].x + (*acc).window[28].y + (*acc).window[28].z + (*acc).window[28].w + (*acc).window[29].x + (*acc).window[29].y + (*acc).window[29].z + (*acc).window[29].w; }
        if (all || c.window > 120u) { measure = measure + (*acc).window[30].x + (*acc).window[30].y + (*acc).window[30].z + (*acc).window[30].w + (*acc).window[31].x + (*acc).window[31].y + (*acc).window[31].z + (*acc).window[31].w; }
    }
    (*acc).chatter_now = select((*acc).chatter_now, measure, live);
    let excess = (measure - c.chatter_target_deg) / c.chatter_target_deg;
    let chatter_index = select(max(excess, 0.0), excess, c.two_sided != 0u);

    let y2 = s.y_e * s.y_e;
    let rudder_nd = s.delta / c.max_rudder;
    (*acc).terms[0] = kahan_sum_add((*acc).terms[0], select(0.0, c.w_track * y2, live));
    (*acc).terms[1] = kahan_sum_add((*acc).terms[1], select(0.0, c.w_heading * s.phi_e * s.phi_e, live));
    (*acc).terms[2] = kahan_sum_add((*acc).terms[2], select(0.0, c.w_chatter * chatter_index * chatter_index, live));
    (*acc).terms[3] = kahan_sum_add((*acc).terms[3], select(0.0, c.w_yaw_rate * s.r * s.r, live));
    (*acc).terms[4] = kahan_sum_add((*acc).terms[4], select(0.0, c.w_rudder * rudder_nd * rudder_nd, live));

    let abs_y = abs(s.y_e);
    let bound = select(c.runaway_track, c.track_bound, k >= c.bound_from_step);
    let over = max(abs_y - bound, 0.0);
    (*acc).violation = kahan_sum_add((*acc).violation, select(0.0, over, live));
    (*acc).bound_broken = (*acc).bound_broken || (live && over > 0.0);

    (*acc).reversals += select(0u, 1u, live && reversal);
    (*acc).chatter_total = kahan_sum_add((*acc).chatter_total, select(0.0, chatter_step, live));
    (*acc).max_abs_delta = select((*acc).max_abs_delta, max((*acc).max_abs_delta, abs(delta_deg)), live);
    let k_rel = k - (*acc).origin_step;
    let exceed = live && abs_y >= c.settle_threshold;
    (*acc).last_exceed_step = select((*acc).last_exceed_step, k_rel, exceed);
    (*acc).after_sum_y2 = kahan_sum_add_or_reset((*acc).after_sum_y2, y2, live, exceed);
    (*acc).after_sum_phi = kahan_sum_add_or_reset((*acc).after_sum_phi, abs(s.phi_e), live, exceed);
    (*acc).after_max_y = select(
        select((*acc).after_max_y, max((*acc).after_max_y, abs_y), live),
        0.0,
        exceed,
    );
    if (k_rel > c.last_third_after) {
        (*acc).last_third_sum_y2 = kahan_sum_add((*acc).last_third_sum_y2, select(0.0, y2, live));
        (*acc).last_third_max_y = select((*acc).last_third_max_y, max((*acc).last_third_max_y, abs_y), live);
    }

    (*acc).prev_delta_deg = select((*acc).prev_delta_deg, delta_deg, live);
    (*acc).prev_increment = select((*acc).prev_increment, increment, live);
    (*acc).steps_run += select(0u, 1u, live);
    (*acc).alive = live;
}

// Twin of `CostAccumulator::totals`: the raw totals the host turns into J and the metrics with
// the same `CostTotals::summary` as every backend.
fn cost_accumulator_totals(acc: CostAccumulator) -> LaneResult {
    return LaneResult(
        acc.terms[0].sum,
        acc.terms[1].sum,
        acc.terms[2].sum,
        acc.terms[3].sum,
        acc.terms[4].sum,
        acc.violation.sum,
        select(0u, 1u, !acc.alive),
        select(0u, 1u, acc.bound_broken),
        acc.steps_run,
        acc.reversals,
        acc.chatter_total.sum,
        acc.max_abs_delta,
        acc.last_exceed_step,
        acc.after_sum_y2.sum,
        acc.after_max_y,
        acc.after_sum_phi.sum,
        acc.last_third_sum_y2.sum,
        acc.last_third_max_y,
        0u,
        0u,
    );
}
