// Twin of src/model/path.rs: projection on the active leg, tracking errors and their rates (docs/model.md §3).

struct PathErrors {
    y_e: f32,
    phi_e: f32,
    sin_phi_e: f32,
    cos_phi_e: f32,
    tangent: vec2<f32>,
    curvature: f32,
    along: f32,
}

struct ErrorRates {
    y_e_dot: f32,
    s_dot: f32,
    phi_r_dot: f32,
    phi_e_dot: f32,
    y_e_ddot: f32,
    phi_r_ddot: f32,
}

// Twin of `path_errors`: the ship at (x, y) with heading (cos ψ, sin ψ) projected on `leg`.
// The branch follows the leg kind, which is the same for every lane of a scenario's path.
fn path_errors(leg: Leg, min_radius: f32, x: f32, y: f32, cos_psi: f32, sin_psi: f32) -> PathErrors {
    var y_e: f32;
    var tangent: vec2<f32>;
    var curvature: f32;
    var along: f32;
    if (leg.kind == LEG_ARC) {
        let dx = x - leg.px;
        let dy = y - leg.py;
        let rho = max(sqrt(fma(dx, dx, dy * dy)), min_radius);
        let inv_rho = 1.0 / rho;
        let nx = dx * inv_rho;
        let ny = dy * inv_rho;
        tangent = vec2<f32>(-leg.turn_sign * ny, leg.turn_sign * nx);
        y_e = leg.turn_sign * (leg.radius - rho);
        curvature = leg.curvature;
        along = 0.0;
    } else {
        let dx = x - leg.px;
        let dy = y - leg.py;
        y_e = fma(dy, leg.tx, -(dx * leg.ty));
        along = fma(dx, leg.tx, dy * leg.ty);
        tangent = vec2<f32>(leg.tx, leg.ty);
        curvature = 0.0;
    }
    let sin_phi_e = fma(tangent.x, sin_psi, -(tangent.y * cos_psi));
    let cos_phi_e = fma(tangent.x, cos_psi, tangent.y * sin_psi);
    // (sin φ_e, cos φ_e) is a unit vector, so atan2 never sees (0, 0).
    return PathErrors(y_e, real_atan2(sin_phi_e, cos_phi_e), sin_phi_e, cos_phi_e, tangent, curvature, along);
}

// Twin of `next_leg`: the leg after a step that ended `along` metres down leg `current_leg`.
fn next_leg(leg: Leg, current_leg: u32, leg_count: u32, along: f32) -> u32 {
    let switch_leg = leg.kind == LEG_LINE && current_leg + 1u < leg_count && along > leg.length;
    return select(current_leg, current_leg + 1u, switch_leg);
}

// Twin of `error_rates`: ẏ_e, ṡ, φ̇_r, φ̇_e, ÿ_e, φ̈_r from (u, v, r), (u̇, v̇, ṙ) and the current.
fn error_rates(e: PathErrors, vel: vec3<f32>, acc: vec3<f32>, current: vec2<f32>) -> ErrorRates {
    let u = vel.x;
    let v = vel.y;
    let r = vel.z;
    let du = acc.x;
    let dv = acc.y;
    let s = e.sin_phi_e;
    let c = e.cos_phi_e;
    let kappa = e.curvature;
    let cur_along = fma(current.x, e.tangent.x, current.y * e.tangent.y);
    let cur_across = fma(current.y, e.tangent.x, -(current.x * e.tangent.y));
    let inv_scale = 1.0 / fma(-kappa, e.y_e, 1.0);

    let across = fma(u, s, v * c);
    let along = fma(u, c, -(v * s));
    let y_e_dot = across + cur_across;
    let s_dot = (along + cur_along) * inv_scale;
    let phi_r_dot = kappa * s_dot;
    let phi_e_dot = r - phi_r_dot;
    let y_e_ddot = fma(along, phi_e_dot, fma(dv, c, fma(du, s, -(cur_along * phi_r_dot))));
    let s_ddot = fma(s_dot * kappa, y_e_dot, fma(cur_across, phi_r_dot, fma(-across, phi_e_dot, fma(-dv, s, du * c))))
        * inv_scale;
    return ErrorRates(y_e_dot, s_dot, phi_r_dot, phi_e_dot, y_e_ddot, kappa * s_ddot);
}
