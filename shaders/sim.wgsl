// Twin of src/sim/mod.rs: the closed loop (plant, path errors, ISMC, steering gear) and one
// classical RK4 step on the full state (x, y, ψ, u, v, r, δ, I) (docs/model.md §2).
//
// The sim-level functions take the scenario index `sc` rather than a copy of `Params`, so each
// constant is read from the params buffer where it is used (every lane of a scenario reads the
// same address: a broadcast load) instead of occupying registers for the whole run.

struct State {
    x: f32,
    y: f32,
    psi: f32,
    u: f32,
    v: f32,
    r: f32,
    delta: f32,
    integ: f32,
}

struct PlantRates {
    position: vec2<f32>,
    acc: vec3<f32>,
    heading: vec2<f32>,
}

struct ClosedLoop {
    rate: State,
    errors: PathErrors,
    control: IsmcOutput,
    acc: vec3<f32>,
}

// Twin of `State::add_scaled`: s + h·d.
fn state_add_scaled(s: State, d: State, h: f32) -> State {
    return State(
        fma(h, d.x, s.x),
        fma(h, d.y, s.y),
        fma(h, d.psi, s.psi),
        fma(h, d.u, s.u),
        fma(h, d.v, s.v),
        fma(h, d.r, s.r),
        fma(h, d.delta, s.delta),
        fma(h, d.integ, s.integ),
    );
}

// Twin of `State::rk4_combine` on the middle stages' sum: s + dt/6 (k1 + 2 middle + k4), where
// middle = k2 + k3 (the CPU's `b + c`), each component fma(w, fma(2, middle, k1 + k4), s).
fn state_rk4_combine(s: State, k1: State, middle: State, k4: State, dt: f32) -> State {
    let w = dt / 6.0;
    return State(
        fma(w, fma(2.0, middle.x, k1.x + k4.x), s.x),
        fma(w, fma(2.0, middle.y, k1.y + k4.y), s.y),
        fma(w, fma(2.0, middle.psi, k1.psi + k4.psi), s.psi),
        fma(w, fma(2.0, middle.u, k1.u + k4.u), s.u),
        fma(w, fma(2.0, middle.v, k1.v + k4.v), s.v),
        fma(w, fma(2.0, middle.r, k1.r + k4.r), s.r),
        fma(w, fma(2.0, middle.delta, k1.delta + k4.delta), s.delta),
        fma(w, fma(2.0, middle.integ, k1.integ + k4.integ), s.integ),
    );
}

// k2 + k3, component by component: the middle stages' sum of `State::rk4_combine`.
fn state_middle_sum(k2: State, k3: State) -> State {
    return State(
        k2.x + k3.x,
        k2.y + k3.y,
        k2.psi + k3.psi,
        k2.u + k3.u,
        k2.v + k3.v,
        k2.r + k3.r,
        k2.delta + k3.delta,
        k2.integ + k3.integ,
    );
}

// Twin of `plant_rates`: MMG, wind and wave forces, the coupled equations of motion and the
// ground track with the current added.
fn plant_rates(ship: MmgParams, env: EnvParams, s: State, delta: f32, t: f32) -> PlantRates {
    let sc_psi = real_sin_cos(s.psi);
    let sin_psi = sc_psi.x;
    let cos_psi = sc_psi.y;
    let hydro = mmg_forces(ship, s.u, s.v, s.r, delta).total;
    let wind = wind_forces(env, s.u, s.v, cos_psi, sin_psi);
    let wave = wave_forces(env, s.x, s.y, cos_psi, sin_psi, t);
    let force = hydro + wind + wave;
    let acc = accelerations(ship, s.u, s.v, s.r, force);
    return PlantRates(
        vec2<f32>(
            fma(-s.v, sin_psi, fma(s.u, cos_psi, env.current_n)),
            fma(s.v, cos_psi, fma(s.u, sin_psi, env.current_e)),
        ),
        acc,
        vec2<f32>(cos_psi, sin_psi),
    );
}

// Twin of `closed_loop_rhs`: the state derivative at one RK4 stage, with the controller
// evaluated from that stage's state.
fn closed_loop_rhs(sc: u32, leg: Leg, gains: Gains, s: State, t: f32) -> ClosedLoop {
    let plant = plant_rates(params[sc].ship, params[sc].env, s, s.delta, t);
    let cos_psi = plant.heading.x;
    let sin_psi = plant.heading.y;
    let errors = path_errors(leg, params[sc].min_radius, s.x, s.y, cos_psi, sin_psi);
    let current = vec2<f32>(params[sc].env.current_n, params[sc].env.current_e);
    let rates = error_rates(errors, vec3<f32>(s.u, s.v, s.r), plant.acc, current);
    let steering = params[sc].steering;
    let control = ismc_rudder_rate(gains, steering.epsilon, errors, rates, plant.acc.z, s.integ);
    let delta_dot = steering_gear(steering, s.delta, control.rudder_rate_cmd);
    let rate = State(
        plant.position.x,
        plant.position.y,
        s.r,
        plant.acc.x,
        plant.acc.y,
        plant.acc.z,
        delta_dot,
        control.integrator_rate,
    );
    return ClosedLoop(rate, errors, control, plant.acc);
}

// GPU only: the leg a use works on, the copy the step holds or (LEG_LOADS_AT_USE) a fresh read
// of its slot in `legs`, which leaves the held copy unused, so the driver need not keep its
// nine values live through the four stages (docs/gpu.md §Live registers).
fn leg_in_use(slot: u32, held: Leg) -> Leg {
    if (LEG_LOADS == LEG_LOADS_AT_USE) {
        return legs[slot];
    }
    return held;
}

// Twin of `Step`: the stepped state and whether the controller at the start state stayed
// within the controller limit.
struct Step {
    state: State,
    controller_within: bool,
}

// Twin of `rk4_step`: one step from index k (t_k = f32(k)·dt, never accumulated), stage times
// t_k, t_k + dt/2, t_k + dt, then the rudder clamp; the leg is `leg_in_use(leg_slot, leg)`.
fn rk4_step(sc: u32, leg_slot: u32, leg: Leg, gains: Gains, s: State, k: u32) -> Step {
    let dt = params[sc].dt;
    let half = dt * 0.5;
    let t0 = f32(k) * dt;
    let first = closed_loop_rhs(sc, leg_in_use(leg_slot, leg), gains, s, t0);
    let controller_within = cost_accumulator_controller_within(
        params[sc].cost,
        first.control.sigma,
        first.control.rudder_rate_cmd,
    );
    let k1 = first.rate;
    let k2 = closed_loop_rhs(sc, leg_in_use(leg_slot, leg), gains, state_add_scaled(s, k1, half), t0 + half).rate;
    let k3 = closed_loop_rhs(sc, leg_in_use(leg_slot, leg), gains, state_add_scaled(s, k2, half), t0 + half).rate;
    let last = state_add_scaled(s, k3, dt);
    // RK4_SUMS only moves the same adds (the same bits): formed before the last stage, k2 + k3
    // holds 8 values through it instead of k2 and k3's 16 (docs/gpu.md §Live registers).
    var middle: State;
    if (RK4_SUMS == RK4_SUMS_EARLY) {
        middle = state_middle_sum(k2, k3);
    }
    let k4 = closed_loop_rhs(sc, leg_in_use(leg_slot, leg), gains, last, t0 + dt).rate;
    if (RK4_SUMS != RK4_SUMS_EARLY) {
        middle = state_middle_sum(k2, k3);
    }
    var next = state_rk4_combine(s, k1, middle, k4, dt);
    let max_angle = params[sc].steering.max_angle;
    next.delta = min(max(next.delta, -max_angle), max_angle);
    return Step(next, controller_within);
}
