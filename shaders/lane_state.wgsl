// A lane's whole run state between the dispatches of a run split in time (docs/gpu.md §Runs
// split in time): what `simulate` holds in registers, stored bit for bit, so a lane continued in
// the next dispatch runs exactly the operations it would have run in one. GPU-only: the CPU
// runs never stop mid-run. The host only sizes this buffer (LANE_STATE_BYTES, checked against
// naga by the layout test) and never reads it.

struct LaneState {
    state: State,
    step: u32,
    leg: u32,
    sc: u32,
    alive: u32,
    bound_broken: u32,
    steps_run: u32,
    reversals: u32,
    last_exceed_step: u32,
    origin_step: u32,
    prev_delta_deg: f32,
    prev_increment: f32,
    chatter_now: f32,
    max_abs_delta: f32,
    after_max_y: f32,
    last_third_max_y: f32,
    chatter_compensation: f32,
    terms: array<KahanSum, 5>,
    violation: KahanSum,
    chatter_total: KahanSum,
    after_sum_y2: KahanSum,
    after_sum_phi: KahanSum,
    last_third_sum_y2: KahanSum,
    window: array<vec4<f32>, MAX_CHATTER_WINDOW / 4u>,
}

fn lane_state_of(state: State, step: u32, leg: u32, sc: u32, acc: CostAccumulator) -> LaneState {
    return LaneState(
        state,
        step,
        leg,
        sc,
        select(0u, 1u, acc.alive),
        select(0u, 1u, acc.bound_broken),
        acc.steps_run,
        acc.reversals,
        acc.last_exceed_step,
        acc.origin_step,
        acc.prev_delta_deg,
        acc.prev_increment,
        acc.chatter_now,
        acc.max_abs_delta,
        acc.after_max_y,
        acc.last_third_max_y,
        acc.chatter_compensation,
        acc.terms,
        acc.violation,
        acc.chatter_total,
        acc.after_sum_y2,
        acc.after_sum_phi,
        acc.last_third_sum_y2,
        acc.window,
    );
}

fn cost_accumulator_of(s: LaneState) -> CostAccumulator {
    var acc: CostAccumulator;
    acc.terms = s.terms;
    acc.violation = s.violation;
    acc.alive = s.alive != 0u;
    acc.bound_broken = s.bound_broken != 0u;
    acc.steps_run = s.steps_run;
    acc.prev_delta_deg = s.prev_delta_deg;
    acc.prev_increment = s.prev_increment;
    acc.window = s.window;
    acc.chatter_now = s.chatter_now;
    acc.chatter_compensation = s.chatter_compensation;
    acc.reversals = s.reversals;
    acc.chatter_total = s.chatter_total;
    acc.max_abs_delta = s.max_abs_delta;
    acc.last_exceed_step = s.last_exceed_step;
    acc.after_sum_y2 = s.after_sum_y2;
    acc.after_max_y = s.after_max_y;
    acc.after_sum_phi = s.after_sum_phi;
    acc.last_third_sum_y2 = s.last_third_sum_y2;
    acc.last_third_max_y = s.last_third_max_y;
    acc.origin_step = s.origin_step;
    return acc;
}
