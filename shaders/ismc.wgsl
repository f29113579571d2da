// Twin of src/model/control/ismc.rs: the iterative sliding-mode controller and the steering gear
// (docs/model.md §4, paper eqs. 10, 15, 17, 18 with tanh). Gains k0..k5 in the Rust units.

alias Gains = array<f32, 6>;

struct IsmcOutput {
    sigma: vec4<f32>,
    sigma_dot: vec3<f32>,
    rudder_rate_cmd: f32,
    integrator_rate: f32,
}

// Twin of `ismc_rudder_rate`: the control law at path errors `e`, their rates, yaw
// acceleration ṙ and integrator state I.
fn ismc_rudder_rate(
    k: Gains,
    epsilon: f32,
    e: PathErrors,
    rates: ErrorRates,
    yaw_acc: f32,
    integ: f32,
) -> IsmcOutput {
    let th_y = real_tanh(k[0] * e.y_e);
    let sigma1 = fma(k[1], th_y, rates.y_e_dot);
    let sigma1_dot = fma(k[0] * k[1] * fma(-th_y, th_y, 1.0), rates.y_e_dot, rates.y_e_ddot);
    let th1 = real_tanh(sigma1);
    let sigma2 = fma(k[2], integ, e.phi_e);
    let sigma2_dot = fma(k[2], th1, rates.phi_e_dot);
    let th2 = real_tanh(sigma2);
    let sigma3 = fma(k[3], th2, sigma2_dot);
    let sigma2_ddot = fma(k[2] * fma(-th1, th1, 1.0), sigma1_dot, yaw_acc - rates.phi_r_ddot);
    let sigma3_dot = fma(k[3] * fma(-th2, th2, 1.0), sigma2_dot, sigma2_ddot);
    let sigma4 = fma(k[4], real_tanh(sigma3), sigma3_dot);
    let rudder_rate_cmd = fma(-k[5], sigma4, -(epsilon * real_tanh(sigma4)));
    return IsmcOutput(
        vec4<f32>(sigma1, sigma2, sigma3, sigma4),
        vec3<f32>(sigma1_dot, sigma2_dot, sigma3_dot),
        rudder_rate_cmd,
        th1,
    );
}

// Twin of `steering_gear`: the command clamped to ±δ̇_max, and zero at a stop when it would
// push further.
fn steering_gear(s: SteeringParams, delta: f32, rate_cmd: f32) -> f32 {
    let rate = min(max(rate_cmd, -s.max_rate), s.max_rate);
    let at_stbd_stop = delta >= s.max_angle && rate > 0.0;
    let at_port_stop = delta <= -s.max_angle && rate < 0.0;
    return select(rate, 0.0, at_stbd_stop || at_port_stop);
}
