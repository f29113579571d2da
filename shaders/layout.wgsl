// Buffer structs and shared constants of the detune kernel.
//
// Every struct here has a #[repr(C)] twin of the same name in src/eval/gpu/layout/buffers.rs, with the same
// members in the same order; the test `gpu::layout::layout_matches_wgsl` compares names, offsets and
// sizes with naga, and the constants below with their Rust values (bit for bit for the floats).
// Only 4-byte scalars, so the WGSL storage layout is the C layout; every struct is padded to a
// multiple of 16 bytes. No physical constant lives in WGSL: the model's numbers arrive in
// `Params`, packed per scenario from the CPU's f32 `SimParams` and the run its lanes start from.
//
// The shader files are concatenated by src/eval/gpu/kernel.rs in this order: layout, real, mmg, env,
// path, ismc, cost, sim, lane_state (with lane_state_bound or lane_state_unbound), evaluate. Each
// file but lane_state* is the twin of the Rust module with the same stem and each function the
// twin of the Rust function with the same name; a Rust method `Type::method` becomes
// `type_method`. The lane_state files hold what only the GPU needs: a run's state between the
// dispatches of a run split in time.

const MAX_LEGS: u32 = 64u;
const MAX_CHATTER_WINDOW: u32 = 128u;
// Pipeline-overridable (DETUNE_GPU_WORKGROUP_SIZE); the default is the Rust WORKGROUP_SIZE.
override WORKGROUP_SIZE: u32 = 64u;
// How the cost forms the chattering measure M each step (DETUNE_GPU_WINDOW, the Rust
// `ChatterSum`; pipeline-overridable so one build compares them): the whole window, its
// 8-entry blocks that hold the window (the default), or a running sum.
const CHATTER_SUM_FULL: u32 = 0u;
const CHATTER_SUM_BLOCKS: u32 = 1u;
const CHATTER_SUM_RUNNING: u32 = 2u;
override CHATTER_SUM: u32 = 1u;
// When the RK4 step adds its middle stages, k2 + k3 (DETUNE_GPU_RK4, the Rust `Rk4Sums`): in
// the final combination (the default) or as soon as k3 is known. The same adds either way.
const RK4_SUMS_END: u32 = 0u;
const RK4_SUMS_EARLY: u32 = 1u;
override RK4_SUMS: u32 = 0u;
// Where each use of the active leg gets it (DETUNE_GPU_LEG, the Rust `LegLoads`): from the copy
// the step loads once and holds, or read from the legs buffer at each use (the default), so no
// copy stays live through the step. The same values either way.
const LEG_LOADS_HELD: u32 = 0u;
const LEG_LOADS_AT_USE: u32 = 1u;
override LEG_LOADS: u32 = 1u;
const LEG_LINE: u32 = 0u;
const LEG_ARC: u32 = 1u;

// Mathematical constants, each the f32 rounding of the f64 value that the Rust code converts
// with `Real::from_f64` (compared bit for bit by the layout test).
const PI: f32 = 3.141592653589793;
const TAU: f32 = 6.283185307179586;
const RAD_TO_DEG: f32 = 57.29577951308232;
const EIGHT_OVER_PI: f32 = 2.5464790894703255;
const ONE_SIXTH: f32 = 0.16666666666666666;
const ONE_120TH: f32 = 0.008333333333333333;
const ONE_THIRD: f32 = 0.3333333333333333;
const ONE_30TH: f32 = 0.03333333333333333;
const ONE_840TH: f32 = 0.0011904761904761906;
// |x| beyond which f32 tanh(x) rounds to ±1 exactly (it does from |x| ≈ 9.01). Some GPU
// drivers evaluate tanh through exp and return NaN for |x| ≳ 44; clamping here changes no
// result of a correct tanh.
const TANH_SATURATION: f32 = 15.0;

struct MmgParams {
    lpp: f32,
    half_rho_l_d: f32,
    r0_nd: f32,
    x_vv: f32,
    x_vr: f32,
    x_rr: f32,
    x_vvvv: f32,
    y_v: f32,
    y_r: f32,
    y_vvv: f32,
    y_vvr: f32,
    y_vrr: f32,
    y_rrr: f32,
    n_v: f32,
    n_r: f32,
    n_vvv: f32,
    n_vvr: f32,
    n_vrr: f32,
    n_rrr: f32,
    one_minus_wp0: f32,
    c1: f32,
    c2_plus_minus_one: f32,
    c2_minus_minus_one: f32,
    x_p_nd: f32,
    inv_n_dp: f32,
    kt0: f32,
    kt1: f32,
    kt2: f32,
    thrust_factor: f32,
    l_r_nd: f32,
    gamma_r_plus: f32,
    gamma_r_minus: f32,
    epsilon_r: f32,
    kappa_r: f32,
    eta: f32,
    rudder_factor: f32,
    one_minus_tr: f32,
    one_plus_ah: f32,
    rudder_yaw_arm: f32,
    m_plus_mx: f32,
    m_plus_my: f32,
    xg_m: f32,
    inv_sway_yaw_11: f32,
    inv_sway_yaw_12: f32,
    inv_sway_yaw_22: f32,
    min_speed: f32,
    min_advance_ratio: f32,
    pad0: f32,
}

struct EnvParams {
    current_n: f32,
    current_e: f32,
    wind_n: f32,
    wind_e: f32,
    wind_fx: f32,
    wind_fy: f32,
    wind_fn: f32,
    wave_omega: f32,
    wave_k_n: f32,
    wave_k_e: f32,
    wave_dir_c: f32,
    wave_dir_s: f32,
    wave_half_kl: f32,
    wave_half_kb: f32,
    wave_first_x: f32,
    wave_first_y: f32,
    wave_first_n_b: f32,
    wave_first_n_c: f32,
    drift_x: f32,
    drift_y: f32,
    drift_n: f32,
    taylor_limit: f32,
    pad0: f32,
    pad1: f32,
}

struct SteeringParams {
    max_angle: f32,
    max_rate: f32,
    epsilon: f32,
    pad0: f32,
}

struct CostParams {
    w_track: f32,
    w_heading: f32,
    w_chatter: f32,
    w_yaw_rate: f32,
    w_rudder: f32,
    window: u32,
    chatter_target_deg: f32,
    two_sided: u32,
    max_rudder: f32,
    track_bound: f32,
    bound_from_step: u32,
    runaway_track: f32,
    surge_lo: f32,
    surge_hi: f32,
    max_sway: f32,
    max_yaw_rate: f32,
    min_path_scale: f32,
    controller_limit: f32,
    settle_threshold: f32,
    steps: u32,
    last_third_after: u32,
    pad0: f32,
    pad1: f32,
    pad2: f32,
}

// Where a lane starts: a fresh run (step 0) or a snapshot whose cost restarts there.
struct StartState {
    x: f32,
    y: f32,
    psi: f32,
    u: f32,
    v: f32,
    r: f32,
    delta: f32,
    integ: f32,
    step: u32,
    leg: u32,
    origin_step: u32,
    alive: u32,
    prev_delta_deg: f32,
    prev_increment: f32,
    chatter_now: f32,
    // The k2 the integrator was accumulated under (a bumpless switch); 0: none.
    bumpless_k2: f32,
    // Slot j is component j % 4 of vector j / 4: the bytes of the Rust [f32; N], in a form a
    // uniform buffer can hold too (its arrays need a 16-byte stride).
    window: array<vec4<f32>, MAX_CHATTER_WINDOW / 4u>,
}

struct Params {
    ship: MmgParams,
    env: EnvParams,
    steering: SteeringParams,
    cost: CostParams,
    start: StartState,
    dt: f32,
    steps: u32,
    leg_count: u32,
    min_radius: f32,
    opaque_one: f32,
    segment_end: u32,
    next_segment: u32,
    pad0: f32,
}

struct Leg {
    kind: u32,
    px: f32,
    py: f32,
    tx: f32,
    ty: f32,
    length: f32,
    radius: f32,
    turn_sign: f32,
    curvature: f32,
    pad0: f32,
    pad1: f32,
    pad2: f32,
}

struct Genome {
    k0: f32,
    k1: f32,
    k2: f32,
    k3: f32,
    k4: f32,
    k5: f32,
    scenario: u32,
    pad0: u32,
}

struct LaneResult {
    track_sum: f32,
    heading_sum: f32,
    chatter_sum: f32,
    yaw_rate_sum: f32,
    rudder_sum: f32,
    violation_sum: f32,
    runaway: u32,
    bound_broken: u32,
    steps_run: u32,
    reversals: u32,
    chatter_total_deg: f32,
    max_abs_delta_deg: f32,
    last_exceed_step: u32,
    after_sum_y2: f32,
    after_max_y: f32,
    after_sum_abs_phi: f32,
    last_third_sum_y2: f32,
    last_third_max_y: f32,
    pad0: u32,
    pad1: u32,
}

struct DispatchInfo {
    lane_offset: u32,
    lane_count: u32,
    record_lanes: u32,
    record_steps: u32,
    steps_end: u32,
    resume: u32,
    store: u32,
    pad0: u32,
}

struct TraceRecord {
    x: f32,
    y: f32,
    psi: f32,
    u: f32,
    v: f32,
    r: f32,
    delta: f32,
    integ: f32,
    y_e: f32,
    phi_e: f32,
    sigma1: f32,
    sigma2: f32,
    sigma3: f32,
    sigma4: f32,
    chatter: f32,
    valid: u32,
}

// The bindings of group 0 (numbers in src/eval/gpu/kernel.rs `binding`). Binding 0, `params`, is
// declared by the host after this file: a uniform array when the scenarios fit one (the
// constants then sit in the constant cache), a storage array otherwise (`ParamsMemory`).
// MAX_LEGS rows per scenario: scenario s uses rows s·MAX_LEGS .. s·MAX_LEGS + leg_count.
@group(0) @binding(1) var<storage, read> legs: array<Leg>;
@group(0) @binding(2) var<storage, read> genomes: array<Genome>;
@group(0) @binding(3) var<storage, read_write> results: array<LaneResult>;
@group(0) @binding(4) var<uniform> info: DispatchInfo;
// (record_steps + 1) rows per recorded lane; a one-row placeholder when recording is off.
@group(0) @binding(5) var<storage, read_write> trace: array<TraceRecord>;
