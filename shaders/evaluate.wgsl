// Twin of src/eval/cpu.rs and of `simulate`/`Run::advance` in src/sim/mod.rs: the entry point.
// One invocation integrates one ship with its controller over the whole run and writes the raw
// cost totals of its lane; a DE generation is one dispatch (or a few, when the host splits a
// batch larger than one dispatch can hold).

// Twin of `Run::emit`: writes the sample after step `step`, with the controller re-evaluated at
// that state as the CPU's recording sink does. A lane's trace starts at its start record: row
// `row` = step − start step (row 0 the start state, which a CPU run resumed from a snapshot
// does not emit again because it has already recorded it).
fn run_emit(sc: u32, lane: u32, gains: Gains, leg: Leg, s: State, step: u32, row: u32, chatter: f32) {
    let t = f32(step) * params[sc].dt;
    let out = closed_loop_rhs(sc, leg, gains, s, t);
    let index = lane * (info.record_steps + 1u) + row;
    trace[index] = TraceRecord(
        s.x,
        s.y,
        s.psi,
        s.u,
        s.v,
        s.r,
        s.delta,
        s.integ,
        out.errors.y_e,
        out.errors.phi_e,
        out.control.sigma.x,
        out.control.sigma.y,
        out.control.sigma.z,
        out.control.sigma.w,
        chatter,
        1u,
    );
}

// Twin of `simulate` with `Run::advance` from the scenario's start record to its last step:
// `Run::start` and the whole run for a fresh scenario, a snapshot and its horizon for a re-tune
// (the CPU's `Run::horizon`). The fields of the CPU's `Run` (state, active leg, step, cost) are
// separate locals here.
//
// Divergence rule: a lane whose state runs away at a step end (magnitude bounds of
// `cost_accumulator_runs_away`, never NaN tests) is charged that sample exactly as the CPU
// charges it and then leaves the loop, as the CPU's `while step < end && alive` does. Leaving
// is a divergent `break`: the lane waits at the loop exit, which costs its warp nothing (the
// warp runs as long as its slowest live lane either way), and a warp whose lanes are all dead
// leaves at once instead of spinning through the remaining steps. A dead lane's state is never
// integrated again, so it cannot grow into inf or NaN.
fn simulate(lane: u32, slot: u32, g: Genome) -> LaneResult {
    // The params block in force; a voyage whose sea changes moves to its next block between
    // steps (the CPU's `Voyage::advance`). Every block of a voyage holds the same ship, cost,
    // path and step count, so only the sea differs.
    var sc = g.scenario;
    let gains = Gains(g.k0, g.k1, g.k2, g.k3, g.k4, g.k5);
    opaque_one = params[sc].opaque_one;
    let first = params[sc].start.step;
    let base = sc * MAX_LEGS;
    // Uniform across the dispatch and false unless a test asks for a trace: one compare per step.
    let recording = lane < info.record_lanes;
    var state: State;
    var leg_index: u32;
    var step: u32;
    var cost: CostAccumulator;
    if (info.resume != 0u) {
        // A run split in time: continue exactly where the previous dispatch stored the lane.
        let saved = lane_state_load(slot);
        state = saved.state;
        leg_index = saved.leg;
        step = saved.step;
        sc = saved.sc;
        cost = cost_accumulator_of(saved);
    } else {
        // Read member by member, so the 512-byte window is copied once into the accumulator
        // instead of a copy of the whole record living through the loop.
        state = State(
            params[sc].start.x,
            params[sc].start.y,
            params[sc].start.psi,
            params[sc].start.u,
            params[sc].start.v,
            params[sc].start.r,
            params[sc].start.delta,
            params[sc].start.integ,
        );
        // A bumpless switch: the integrator rescaled so that σ2 = φ_e + k2 I does not jump
        // (the CPU's `Run::switch_gains`, the same f32 operations).
        let bumpless_k2 = params[sc].start.bumpless_k2;
        if (bumpless_k2 > 0.0) {
            state.integ = state.integ * (bumpless_k2 / g.k2);
        }
        leg_index = params[sc].start.leg;
        step = first;
        cost = cost_accumulator_restart_at(params[sc].start);
        if (recording) {
            run_emit(sc, lane, gains, legs[base + leg_index], state, step, 0u, cost.chatter_now);
        }
    }
    let steps = params[g.scenario].steps;
    loop {
        if (step >= steps || !cost.alive || step - first >= info.steps_end) {
            break;
        }
        // Uniform across a voyage's lanes: the change step is the same for all of them.
        loop {
            if (step < params[sc].segment_end) {
                break;
            }
            sc = params[sc].next_segment;
        }
        let leg_slot = base + leg_index;
        let leg = legs[leg_slot];
        let stepped = rk4_step(sc, leg_slot, leg, gains, state, step);
        state = stepped.state;
        step += 1u;
        let sc_psi = real_sin_cos(state.psi);
        let e = path_errors(
            leg_in_use(leg_slot, leg),
            params[sc].min_radius,
            state.x,
            state.y,
            sc_psi.y,
            sc_psi.x,
        );
        cost_accumulator_update(
            &cost,
            params[sc].cost,
            step,
            CostSample(
                e.y_e,
                e.phi_e,
                state.delta,
                state.u,
                state.v,
                state.r,
                e.curvature,
                stepped.controller_within,
            ),
        );
        if (recording && cost.alive && step - first <= info.record_steps) {
            run_emit(sc, lane, gains, leg_in_use(leg_slot, leg), state, step, step - first, cost.chatter_now);
        }
        leg_index = next_leg(leg_in_use(leg_slot, leg), leg_index, params[sc].leg_count, e.along);
    }
    if (info.store != 0u) {
        lane_state_store(slot, lane_state_of(state, step, leg_index, sc, cost));
    }
    return cost_accumulator_totals(cost);
}

// Twin of `Evaluator::evaluate` for one lane of the dispatch.
@compute @workgroup_size(WORKGROUP_SIZE)
fn evaluate(@builtin(global_invocation_id) id: vec3<u32>) {
    let lane = id.x;
    // Only the last workgroup has lanes past the end; they exit before any work.
    if (lane >= info.lane_count) {
        return;
    }
    results[lane] = simulate(info.lane_offset + lane, lane, genomes[lane]);
}
