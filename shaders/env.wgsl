// Twin of src/model/env.rs: wind, first-order and mean-drift wave forces (docs/model.md §5). Conventions and
// units as in the Rust module doc.

// Twin of `wave_shapes`: (sin z / z, (z cos z − sin z)/z²), each with its Taylor series for
// |z| < limit, sharing one division.
fn wave_shapes(z: f32, sin_z: f32, cos_z: f32, limit: f32) -> vec2<f32> {
    let small = abs(z) < limit;
    let z2 = z * z;
    let inv_z = 1.0 / select(z, 1.0, small);
    let sinc_series = fma(fma(z2, ONE_120TH, -ONE_SIXTH), z2, 1.0);
    let moment_series = z * fma(fma(z2, -ONE_840TH, ONE_30TH), z2, -ONE_THIRD);
    return vec2<f32>(
        select(sin_z * inv_z, sinc_series, small),
        select(fma(z, cos_z, -sin_z) * inv_z * inv_z, moment_series, small),
    );
}

// Twin of `wind_forces`: relative wind from the ship's velocity over ground, formed without γ.
fn wind_forces(e: EnvParams, u: f32, v: f32, cos_psi: f32, sin_psi: f32) -> vec3<f32> {
    let rel_n = e.current_n - e.wind_n;
    let rel_e = e.current_e - e.wind_e;
    let u_rw = fma(rel_e, sin_psi, fma(rel_n, cos_psi, u));
    let v_rw = fma(-rel_n, sin_psi, fma(rel_e, cos_psi, v));
    let v_rel = sqrt(fma(u_rw, u_rw, v_rw * v_rw));
    return vec3<f32>(e.wind_fx * v_rel * u_rw, e.wind_fy * v_rel * v_rw, e.wind_fn * u_rw * v_rw);
}

// Twin of `wave_forces`: first-order Froude–Krylov force with the phase at midship, plus the
// mean drift, at time t.
fn wave_forces(e: EnvParams, x: f32, y: f32, cos_psi: f32, sin_psi: f32, t: f32) -> vec3<f32> {
    let cos_chi = fma(cos_psi, e.wave_dir_c, sin_psi * e.wave_dir_s);
    let sin_chi = fma(sin_psi, e.wave_dir_c, -(cos_psi * e.wave_dir_s));
    let b = e.wave_half_kl * cos_chi;
    let c = e.wave_half_kb * sin_chi;
    let sc_b = real_sin_cos(b);
    let sc_c = real_sin_cos(c);
    let sin_b = sc_b.x;
    let cos_b = sc_b.y;
    let sin_c = sc_c.x;
    let cos_c = sc_c.y;
    let theta = wrap_angle(fma(e.wave_omega, t, -fma(e.wave_k_n, x, e.wave_k_e * y)));
    let sc_theta = real_sin_cos(theta);
    let sin_theta = sc_theta.x;
    let cos_theta = sc_theta.y;
    let shapes_b = wave_shapes(b, sin_b, cos_b, e.taylor_limit);
    let shapes_c = wave_shapes(c, sin_c, cos_c, e.taylor_limit);
    let x1 = e.wave_first_x * sin_b * shapes_c.x * sin_theta;
    let y1 = e.wave_first_y * shapes_b.x * sin_c * sin_theta;
    let n1 = fma(e.wave_first_n_b * sin_b, shapes_c.y, -(e.wave_first_n_c * sin_c * shapes_b.y)) * cos_theta;
    return vec3<f32>(fma(e.drift_x, cos_chi, x1), fma(-e.drift_y, sin_chi, y1), fma(-e.drift_n, sin_chi, n1));
}
