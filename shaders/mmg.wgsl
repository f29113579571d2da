// Twin of src/model/ship/mmg.rs: MMG standard-method forces at midship and the x_G-coupled equations
// of motion (Yasukawa & Yoshimura 2015). Symbols and units as in the Rust module doc; every
// expression keeps the Rust operand order, and fuses (`fma`) where the Rust `mul_add` does, so
// both round the same way on a device that fuses `fma` (`GpuDevice::fuses_fma`).

struct MmgForces {
    speed: f32,
    beta: f32,
    w_p: f32,
    advance_ratio: f32,
    k_t: f32,
    u_r: f32,
    v_r: f32,
    f_n: f32,
    hull: vec3<f32>,
    x_p: f32,
    rudder: vec3<f32>,
    total: vec3<f32>,
}

// Twin of `mmg_forces`: hull, propeller and rudder forces from the velocities through the
// water (u, v, r) and the rudder angle δ.
fn mmg_forces(c: MmgParams, u: f32, v: f32, r: f32, delta: f32) -> MmgForces {
    let speed = max(sqrt(fma(u, u, v * v)), c.min_speed);
    let inv_speed = 1.0 / speed;
    let beta = real_atan2(-v, u);
    let v_nd = v * inv_speed;
    let r_nd = r * c.lpp * inv_speed;
    let q = c.half_rho_l_d * speed * speed;

    let v2 = v_nd * v_nd;
    let r2 = r_nd * r_nd;
    let x_h = q * fma(c.x_vvvv, v2 * v2, fma(c.x_rr, r2, fma(c.x_vr, v_nd * r_nd, fma(c.x_vv, v2, -c.r0_nd))));
    let y_sway = fma(c.y_vrr, r2, fma(c.y_vvv, v2, c.y_v));
    let y_yaw = fma(c.y_rrr, r2, fma(c.y_vvr, v2, c.y_r));
    let y_h = q * fma(v_nd, y_sway, r_nd * y_yaw);
    let n_sway = fma(c.n_vrr, r2, fma(c.n_vvv, v2, c.n_v));
    let n_yaw = fma(c.n_rrr, r2, fma(c.n_vvr, v2, c.n_r));
    let n_h = q * c.lpp * fma(v_nd, n_sway, r_nd * n_yaw);

    let beta_p = fma(-c.x_p_nd, r_nd, beta);
    let c2_minus_one = select(c.c2_minus_minus_one, c.c2_plus_minus_one, beta_p > 0.0);
    let one_minus_wp = c.one_minus_wp0 * fma(1.0 - exp(-c.c1 * abs(beta_p)), c2_minus_one, 1.0);
    let u_p = u * one_minus_wp;
    let advance_ratio = u_p * c.inv_n_dp;
    let k_t = fma(fma(c.kt2, advance_ratio, c.kt1), advance_ratio, c.kt0);
    let x_p = c.thrust_factor * k_t;

    let beta_r = fma(-c.l_r_nd, r_nd, beta);
    let gamma_r = select(c.gamma_r_minus, c.gamma_r_plus, beta_r > 0.0);
    let v_r = speed * gamma_r * beta_r;
    let j_safe = max(advance_ratio, c.min_advance_ratio);
    let race_inflow = sqrt(EIGHT_OVER_PI * k_t / (j_safe * j_safe) + 1.0);
    let race = fma(c.kappa_r, race_inflow - 1.0, 1.0);
    let u_r = c.epsilon_r * u_p * sqrt(fma(c.eta * race, race, 1.0 - c.eta));
    // U_R² sin α_R = U_R (u_R sin δ − v_R cos δ): no atan2 and no second sin/cos.
    let sc_delta = real_sin_cos(delta);
    let sin_delta = sc_delta.x;
    let cos_delta = sc_delta.y;
    let rudder_speed = sqrt(fma(u_r, u_r, v_r * v_r));
    let f_n = c.rudder_factor * rudder_speed * fma(u_r, sin_delta, -(v_r * cos_delta));
    let x_r = -c.one_minus_tr * f_n * sin_delta;
    let y_r = -c.one_plus_ah * f_n * cos_delta;
    let n_r = -c.rudder_yaw_arm * f_n * cos_delta;

    return MmgForces(
        speed,
        beta,
        1.0 - one_minus_wp,
        advance_ratio,
        k_t,
        u_r,
        v_r,
        f_n,
        vec3<f32>(x_h, y_h, n_h),
        x_p,
        vec3<f32>(x_r, y_r, n_r),
        vec3<f32>(x_h + x_p + x_r, y_h + y_r, n_h + n_r),
    );
}

// Twin of `accelerations`: (u̇, v̇, ṙ) from the total force (X, Y, N) with the precomputed
// inverse of the constant sway–yaw mass block.
fn accelerations(c: MmgParams, u: f32, v: f32, r: f32, force: vec3<f32>) -> vec3<f32> {
    let du = fma(c.xg_m, r * r, fma(c.m_plus_my, v * r, force.x)) / c.m_plus_mx;
    let ur = u * r;
    let b_sway = fma(-c.m_plus_mx, ur, force.y);
    let b_yaw = fma(-c.xg_m, ur, force.z);
    return vec3<f32>(
        du,
        fma(c.inv_sway_yaw_11, b_sway, c.inv_sway_yaw_12 * b_yaw),
        fma(c.inv_sway_yaw_12, b_sway, c.inv_sway_yaw_22 * b_yaw),
    );
}
