// Twin of src/env.rs: wind, first-order and mean-drift wave forces (SPEC §5). Conventions and
// units as in the Rust module doc.

// Twin of `sinc`: sin z / z, with its Taylor series for |z| < limit.
fn sinc(z: f32, sin_z: f32, limit: f32) -> f32 {
    let small = abs(z) < limit;
    let z2 = z * z;
    let series = 1.0 - z2 * (ONE_SIXTH - z2 * ONE_120TH);
    let safe_z = select(z, 1.0, small);
    return select(sin_z / safe_z, series, small);
}

// Twin of `wave_moment_shape`: (z cos z − sin z)/z², with its Taylor series for |z| < limit.
fn wave_moment_shape(z: f32, sin_z: f32, cos_z: f32, limit: f32) -> f32 {
    let small = abs(z) < limit;
    let z2 = z * z;
    let series = z * (-ONE_THIRD + z2 * (ONE_30TH - z2 * ONE_840TH));
    let safe_z = select(z, 1.0, small);
    return select((z * cos_z - sin_z) / (safe_z * safe_z), series, small);
}

// Twin of `wind_forces`: relative wind from the ship's velocity over ground, formed without γ.
fn wind_forces(e: EnvParams, u: f32, v: f32, cos_psi: f32, sin_psi: f32) -> vec3<f32> {
    let rel_n = e.current_n - e.wind_n;
    let rel_e = e.current_e - e.wind_e;
    let u_rw = u + rel_n * cos_psi + rel_e * sin_psi;
    let v_rw = v + rel_e * cos_psi - rel_n * sin_psi;
    let v_rel = sqrt(u_rw * u_rw + v_rw * v_rw);
    return vec3<f32>(e.wind_fx * v_rel * u_rw, e.wind_fy * v_rel * v_rw, e.wind_fn * u_rw * v_rw);
}

// Twin of `wave_forces`: first-order Froude–Krylov force with the phase at midship, plus the
// mean drift, at time t.
fn wave_forces(e: EnvParams, x: f32, y: f32, cos_psi: f32, sin_psi: f32, t: f32) -> vec3<f32> {
    let cos_chi = cos_psi * e.wave_dir_c + sin_psi * e.wave_dir_s;
    let sin_chi = sin_psi * e.wave_dir_c - cos_psi * e.wave_dir_s;
    let b = e.wave_half_kl * cos_chi;
    let c = e.wave_half_kb * sin_chi;
    let sc_b = real_sin_cos(b);
    let sc_c = real_sin_cos(c);
    let sin_b = sc_b.x;
    let cos_b = sc_b.y;
    let sin_c = sc_c.x;
    let cos_c = sc_c.y;
    let theta = wrap_angle(e.wave_omega * t - (e.wave_k_n * x + e.wave_k_e * y));
    let sc_theta = real_sin_cos(theta);
    let sin_theta = sc_theta.x;
    let cos_theta = sc_theta.y;
    let lim = e.taylor_limit;
    let x1 = e.wave_first_x * sin_b * sinc(c, sin_c, lim) * sin_theta;
    let y1 = e.wave_first_y * sinc(b, sin_b, lim) * sin_c * sin_theta;
    let n1 = (e.wave_first_n_b * sin_b * wave_moment_shape(c, sin_c, cos_c, lim)
        - e.wave_first_n_c * sin_c * wave_moment_shape(b, sin_b, cos_b, lim))
        * cos_theta;
    return vec3<f32>(x1 + e.drift_x * cos_chi, y1 - e.drift_y * sin_chi, n1 - e.drift_n * sin_chi);
}
