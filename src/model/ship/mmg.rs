//! MMG standard-method forces and equations of motion (Yasukawa & Yoshimura 2015).
//!
//! Symbols: u surge and v sway velocity of **midship** through the water [m/s], r yaw rate
//! [rad/s] (positive to starboard), δ rudder angle [rad] (positive turns the ship to starboard),
//! U = √(u² + v²), β = atan2(−v, u) the drift angle, v' = v/U, r' = r L/U. No x_G enters U or β
//! (docs/model.md §2; shipmmg's x_G-in-U variant is a known departure from the standard).
//!
//! Equations of motion at midship with the exact x_G coupling (docs/model.md §2.2–2.6):
//!
//! ```text
//! (m + m_x) u̇ − (m + m_y) v r − x_G m r²   = X
//! (m + m_y) v̇ + (m + m_x) u r + x_G m ṙ    = Y
//! (I_zG + x_G² m + J_z) ṙ + x_G m (v̇ + u r) = N
//! ```
//!
//! The mass matrix is constant, so its 2×2 sway–yaw block is inverted once, in `f64`, when the
//! constants are built; every backend then applies the same three precomputed entries.

use super::ShipParams;
use crate::numerics::real::{sum_of_products, Real};

/// Model constants in the working precision, derived once from [`ShipParams`] and a propeller
/// rate. Built in `f64` and converted per field, so the `f32` CPU model and the GPU shader see the
/// same rounded numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MmgConsts<T> {
    /// L_pp [m].
    pub lpp: T,
    /// ½ρ L d [kg/m]: forces are this times U² times a nondimensional force.
    pub half_rho_l_d: T,
    /// Hull derivatives R_0', X'_vv, X'_vr, X'_rr, X'_vvvv.
    pub hull_x: [T; 5],
    /// Hull derivatives Y'_v, Y'_R, Y'_vvv, Y'_vvr, Y'_vrr, Y'_rrr.
    pub hull_y: [T; 6],
    /// Hull derivatives N'_v, N'_R, N'_vvv, N'_vvr, N'_vrr, N'_rrr.
    pub hull_n: [T; 6],
    /// 1 − w_P0.
    pub one_minus_wp0: T,
    /// Wake coefficient C_1.
    pub c1: T,
    /// C_2 − 1 for β_P > 0.
    pub c2_plus_minus_one: T,
    /// C_2 − 1 for β_P ≤ 0.
    pub c2_minus_minus_one: T,
    /// x'_P.
    pub x_p_nd: T,
    /// 1/(n D_P) [s/m]: J = u (1 − w_P)/(n D_P).
    pub inv_n_dp: T,
    /// K_T polynomial k_0, k_1, k_2.
    pub kt: [T; 3],
    /// (1 − t_P) ρ n² D_P⁴ [N]: X_P = this × K_T.
    pub thrust_factor: T,
    /// l'_R.
    pub l_r_nd: T,
    /// γ_R for β_R > 0.
    pub gamma_r_plus: T,
    /// γ_R for β_R ≤ 0.
    pub gamma_r_minus: T,
    /// ε (wake ratio rudder/propeller).
    pub epsilon_r: T,
    /// κ (propeller-race factor).
    pub kappa_r: T,
    /// η = D_P/H_R.
    pub eta: T,
    /// ½ρ A_R f_α [kg/m]: F_N = this × U_R² sin α_R.
    pub rudder_factor: T,
    /// 1 − t_R.
    pub one_minus_tr: T,
    /// 1 + a_H.
    pub one_plus_ah: T,
    /// x_R + a_H x_H [m] (negative: the rudder is aft).
    pub rudder_yaw_arm: T,
    /// m + m_x [kg].
    pub m_plus_mx: T,
    /// m + m_y [kg].
    pub m_plus_my: T,
    /// x_G m [kg m].
    pub xg_m: T,
    /// Inverse of the sway–yaw mass block [[m+m_y, x_G m], [x_G m, I_zG + x_G² m + J_z]]:
    /// entries (1,1), (1,2) = (2,1), (2,2).
    pub inv_sway_yaw: [T; 3],
}

/// Forces and every intermediate quantity of the MMG force model at one state.
/// (The hot path uses only the totals; the rest is optimised away, and tests read it.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MmgForces<T> {
    /// U [m/s].
    pub speed: T,
    /// β [rad].
    pub beta: T,
    /// w_P [-].
    pub w_p: T,
    /// Advance ratio J_P [-].
    pub advance_ratio: T,
    /// K_T [-].
    pub k_t: T,
    /// Longitudinal inflow velocity to the rudder u_R [m/s].
    pub u_r: T,
    /// Lateral inflow velocity to the rudder v_R [m/s].
    pub v_r: T,
    /// Rudder normal force F_N [N].
    pub f_n: T,
    /// Hull forces X_H, Y_H [N], N_H [N m].
    pub hull: [T; 3],
    /// Propeller thrust X_P [N].
    pub x_p: T,
    /// Rudder forces X_R, Y_R [N], N_R [N m].
    pub rudder: [T; 3],
    /// Totals X, Y [N], N [N m] (hull + propeller + rudder).
    pub total: [T; 3],
}

impl<T: Real> MmgConsts<T> {
    /// Derives the constants of `ship` with the propeller at `n_rps` revolutions per second.
    pub fn new(ship: &ShipParams, n_rps: f64) -> Self {
        let c = MmgConsts::<f64>::derive(ship, n_rps);
        c.cast()
    }

    /// Converts every constant to another precision.
    pub fn cast<U: Real>(&self) -> MmgConsts<U>
    where
        T: Into<f64>,
    {
        let f = |x: T| U::from_f64(x.into());
        let fa = |a: &[T]| a.iter().map(|&x| f(x)).collect::<Vec<_>>();
        let h_x = fa(&self.hull_x);
        let h_y = fa(&self.hull_y);
        let h_n = fa(&self.hull_n);
        MmgConsts {
            lpp: f(self.lpp),
            half_rho_l_d: f(self.half_rho_l_d),
            hull_x: [h_x[0], h_x[1], h_x[2], h_x[3], h_x[4]],
            hull_y: [h_y[0], h_y[1], h_y[2], h_y[3], h_y[4], h_y[5]],
            hull_n: [h_n[0], h_n[1], h_n[2], h_n[3], h_n[4], h_n[5]],
            one_minus_wp0: f(self.one_minus_wp0),
            c1: f(self.c1),
            c2_plus_minus_one: f(self.c2_plus_minus_one),
            c2_minus_minus_one: f(self.c2_minus_minus_one),
            x_p_nd: f(self.x_p_nd),
            inv_n_dp: f(self.inv_n_dp),
            kt: [f(self.kt[0]), f(self.kt[1]), f(self.kt[2])],
            thrust_factor: f(self.thrust_factor),
            l_r_nd: f(self.l_r_nd),
            gamma_r_plus: f(self.gamma_r_plus),
            gamma_r_minus: f(self.gamma_r_minus),
            epsilon_r: f(self.epsilon_r),
            kappa_r: f(self.kappa_r),
            eta: f(self.eta),
            rudder_factor: f(self.rudder_factor),
            one_minus_tr: f(self.one_minus_tr),
            one_plus_ah: f(self.one_plus_ah),
            rudder_yaw_arm: f(self.rudder_yaw_arm),
            m_plus_mx: f(self.m_plus_mx),
            m_plus_my: f(self.m_plus_my),
            xg_m: f(self.xg_m),
            inv_sway_yaw: [
                f(self.inv_sway_yaw[0]),
                f(self.inv_sway_yaw[1]),
                f(self.inv_sway_yaw[2]),
            ],
        }
    }
}

/// The dimensional mass properties of a ship [kg, kg m²].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// m = ρ∇.
    pub mass: f64,
    /// m_x.
    pub added_mass_x: f64,
    /// m_y.
    pub added_mass_y: f64,
    /// I_zG = m (k L)².
    pub inertia_zg: f64,
    /// J_z.
    pub added_inertia_z: f64,
}

impl MassProperties {
    /// Dimensional masses from the nondimensional ship data.
    pub fn of(ship: &ShipParams) -> Self {
        let (rho, l, d) = (ship.rho, ship.lpp, ship.draft);
        let mass = ship.mass();
        MassProperties {
            mass,
            added_mass_x: ship.mx_nd * 0.5 * rho * l * l * d,
            added_mass_y: ship.my_nd * 0.5 * rho * l * l * d,
            inertia_zg: mass * (ship.gyradius_nd * l).powi(2),
            added_inertia_z: ship.jz_nd * 0.5 * rho * l.powi(4) * d,
        }
    }

    /// The full 3×3 mass matrix M of M ν̇ = F − C(ν)ν at midship (for checks against the closed form).
    pub fn matrix(&self, x_g: f64) -> nalgebra::Matrix3<f64> {
        let m = self.mass;
        nalgebra::Matrix3::new(
            m + self.added_mass_x,
            0.0,
            0.0,
            0.0,
            m + self.added_mass_y,
            x_g * m,
            0.0,
            x_g * m,
            self.inertia_zg + x_g * x_g * m + self.added_inertia_z,
        )
    }
}

impl MmgConsts<f64> {
    fn derive(ship: &ShipParams, n_rps: f64) -> Self {
        let (rho, l, d) = (ship.rho, ship.lpp, ship.draft);
        let mp = MassProperties::of(ship);
        let m = mp.mass;
        let a11 = m + mp.added_mass_y;
        let a12 = ship.x_g * m;
        let a22 = mp.inertia_zg + ship.x_g * ship.x_g * m + mp.added_inertia_z;
        let det = a11 * a22 - a12 * a12;
        MmgConsts {
            lpp: l,
            half_rho_l_d: 0.5 * rho * l * d,
            hull_x: [ship.r0_nd, ship.x_vv, ship.x_vr, ship.x_rr, ship.x_vvvv],
            hull_y: [
                ship.y_v, ship.y_r, ship.y_vvv, ship.y_vvr, ship.y_vrr, ship.y_rrr,
            ],
            hull_n: [
                ship.n_v, ship.n_r, ship.n_vvv, ship.n_vvr, ship.n_vrr, ship.n_rrr,
            ],
            one_minus_wp0: 1.0 - ship.w_p0,
            c1: ship.c1,
            c2_plus_minus_one: ship.c2_plus - 1.0,
            c2_minus_minus_one: ship.c2_minus - 1.0,
            x_p_nd: ship.x_p_nd,
            inv_n_dp: 1.0 / (n_rps * ship.prop_diameter),
            kt: [ship.kt0, ship.kt1, ship.kt2],
            thrust_factor: (1.0 - ship.t_p) * rho * n_rps * n_rps * ship.prop_diameter.powi(4),
            l_r_nd: ship.l_r_nd,
            gamma_r_plus: ship.gamma_r_plus,
            gamma_r_minus: ship.gamma_r_minus,
            epsilon_r: ship.epsilon_r,
            kappa_r: ship.kappa_r,
            eta: ship.prop_diameter / ship.rudder_span,
            rudder_factor: 0.5 * rho * ship.rudder_area * ship.f_alpha,
            one_minus_tr: 1.0 - ship.t_r,
            one_plus_ah: 1.0 + ship.a_h,
            rudder_yaw_arm: (ship.x_r_nd + ship.a_h * ship.x_h_nd) * l,
            m_plus_mx: m + mp.added_mass_x,
            m_plus_my: a11,
            xg_m: a12,
            inv_sway_yaw: [a22 / det, -a12 / det, a11 / det],
        }
    }
}

/// Smallest speed through the water used to form v' and r' [m/s]. Runs stop long before
/// (u < 0.1 U0 is a runaway), so it only keeps a dead lane's arithmetic finite.
pub const MIN_SPEED: f64 = 1e-3;
/// Smallest advance ratio in the propeller-race formula (K_T/J² is singular at J = 0).
pub const MIN_ADVANCE_RATIO: f64 = 1e-3;

/// Hull, propeller and rudder forces at midship (docs/model.md §2.2–2.6), from the
/// velocities through the water and the rudder angle.
#[inline(always)]
pub fn mmg_forces<T: Real>(c: &MmgConsts<T>, u: T, v: T, r: T, delta: T) -> MmgForces<T> {
    let zero = T::zero();
    let one = T::one();
    let speed = u.mul_add(u, v * v).sqrt().max(T::from_f64(MIN_SPEED));
    let inv_speed = one / speed;
    let beta = (-v).atan2(u);
    let v_nd = v * inv_speed;
    let r_nd = r * c.lpp * inv_speed;
    let q = c.half_rho_l_d * speed * speed;

    // Hull: the pure hydrodynamic polynomials of the standard method, Y' and N' grouped as
    // v'(a + b v'² + c r'²) + r'(d + e v'² + f r'²).
    let v2 = v_nd * v_nd;
    let r2 = r_nd * r_nd;
    let hx = c.hull_x;
    let x_h = q * sum_of_products(
        -hx[0],
        [
            (hx[1], v2),
            (hx[2], v_nd * r_nd),
            (hx[3], r2),
            (hx[4], v2 * v2),
        ],
    );
    let lateral = |h: [T; 6]| {
        let sway = sum_of_products(h[0], [(h[2], v2), (h[4], r2)]);
        let yaw = sum_of_products(h[1], [(h[3], v2), (h[5], r2)]);
        v_nd.mul_add(sway, r_nd * yaw)
    };
    let y_h = q * lateral(c.hull_y);
    let n_h = q * c.lpp * lateral(c.hull_n);

    // Propeller: wake changes with the inflow angle at the propeller, C_2 picked on its sign.
    let beta_p = (-c.x_p_nd).mul_add(r_nd, beta);
    let c2_minus_one = T::select(beta_p.gt(zero), c.c2_plus_minus_one, c.c2_minus_minus_one);
    let one_minus_wp =
        c.one_minus_wp0 * (one - (-c.c1 * beta_p.abs()).exp()).mul_add(c2_minus_one, one);
    let u_p = u * one_minus_wp;
    let advance_ratio = u_p * c.inv_n_dp;
    let k_t = c.kt[2]
        .mul_add(advance_ratio, c.kt[1])
        .mul_add(advance_ratio, c.kt[0]);
    let x_p = c.thrust_factor * k_t;

    // Rudder: inflow from the propeller race (u_R) and the flow-straightened drift (v_R).
    let beta_r = (-c.l_r_nd).mul_add(r_nd, beta);
    let gamma_r = T::select(beta_r.gt(zero), c.gamma_r_plus, c.gamma_r_minus);
    let v_r = speed * gamma_r * beta_r;
    let j_safe = advance_ratio.max(T::from_f64(MIN_ADVANCE_RATIO));
    let race_inflow =
        (T::from_f64(8.0 / std::f64::consts::PI) * k_t / (j_safe * j_safe) + one).sqrt();
    let race = c.kappa_r.mul_add(race_inflow - one, one);
    let u_r = c.epsilon_r * u_p * (c.eta * race).mul_add(race, one - c.eta).sqrt();
    // α_R = δ − θ with (cos θ, sin θ) = (u_R, v_R)/U_R, so U_R² sin α_R = U_R (u_R sin δ −
    // v_R cos δ): the same force without an atan2 and a second sin_cos (both sides vanish where
    // U_R = 0). `MmgForces::rudder_inflow_angle` gives α_R itself.
    let (sin_delta, cos_delta) = delta.sin_cos();
    let rudder_speed = u_r.mul_add(u_r, v_r * v_r).sqrt();
    let f_n = c.rudder_factor * rudder_speed * u_r.mul_add(sin_delta, -(v_r * cos_delta));
    let x_r = -c.one_minus_tr * f_n * sin_delta;
    let y_r = -c.one_plus_ah * f_n * cos_delta;
    let n_r = -c.rudder_yaw_arm * f_n * cos_delta;

    MmgForces {
        speed,
        beta,
        w_p: one - one_minus_wp,
        advance_ratio,
        k_t,
        u_r,
        v_r,
        f_n,
        hull: [x_h, y_h, n_h],
        x_p,
        rudder: [x_r, y_r, n_r],
        total: [x_h + x_p + x_r, y_h + y_r, n_h + n_r],
    }
}

impl<T: Real> MmgForces<T> {
    /// The effective rudder inflow angle α_R = δ − atan2(v_R, u_R) [rad] at rudder angle
    /// `delta` (the force is formed without it, see [`mmg_forces`]).
    pub fn rudder_inflow_angle(&self, delta: T) -> T {
        delta - self.v_r.atan2(self.u_r)
    }
}

/// Solves the equations of motion for (u̇, v̇, ṙ) given the total external force (X, Y, N).
#[inline(always)]
pub fn accelerations<T: Real>(c: &MmgConsts<T>, u: T, v: T, r: T, force: [T; 3]) -> [T; 3] {
    let du = sum_of_products(force[0], [(c.m_plus_my, v * r), (c.xg_m, r * r)]) / c.m_plus_mx;
    let ur = u * r;
    let b_sway = (-c.m_plus_mx).mul_add(ur, force[1]);
    let b_yaw = (-c.xg_m).mul_add(ur, force[2]);
    let [i11, i12, i22] = c.inv_sway_yaw;
    [
        du,
        i11.mul_add(b_sway, i12 * b_yaw),
        i12.mul_add(b_sway, i22 * b_yaw),
    ]
}

/// Self-propulsion propeller rate [rps]: X = 0 in calm water at (u0, v = r = δ = 0), by
/// bisection in `f64` (X grows monotonically with n there).
pub fn self_propulsion_rps(ship: &ShipParams, u0: f64) -> crate::numerics::error::Result<f64> {
    let surge_force = |n: f64| {
        let c = MmgConsts::<f64>::derive(ship, n);
        mmg_forces(&c, u0, 0.0, 0.0, 0.0).total[0]
    };
    let (mut lo, mut hi) = (1e-3, 100.0);
    if !(surge_force(lo) < 0.0 && surge_force(hi) > 0.0) {
        return Err(crate::numerics::error::Error::Invalid(format!(
            "no self-propulsion propeller rate in [{lo}, {hi}] rps for {} at {:.2} kn: the \
             thrust (ship.kt0, ship.kt1, ship.kt2, ship.prop_diameter, ship.t_p, ship.w_p0) \
             cannot balance the resistance (ship.r0_nd, with ship.rho, ship.lpp, ship.draft)",
            ship.name,
            u0 / crate::numerics::units::KNOT,
        )));
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if surge_force(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo <= f64::EPSILON * hi {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}
