//! Built-in ships: `kvlcc2` (the validation hull) and `container5446` (the default).
//!
//! Sources: Yasukawa & Yoshimura (2015), "Introduction of MMG standard method for ship
//! maneuvering predictions", J Mar Sci Technol 20:37–52, Tables 1 and 3 (KVLCC2); the KCS
//! coefficient set of the public `kcs.py` (MarineAutonomy, SIMMAN 2008 data) converted to the
//! standard-method sign convention, geometrically scaled (see [`container5446`]).

use super::ShipParams;
use crate::numerics::error::{Error, Result};

/// Names of the presets, for error messages and help.
pub const PRESET_NAMES: &[&str] = &["container5446", "kvlcc2"];

/// Looks a preset up by name.
pub fn preset(name: &str) -> Result<ShipParams> {
    match name {
        "kvlcc2" => Ok(kvlcc2()),
        "container5446" => Ok(container5446()),
        _ => Err(Error::unknown("ship preset", name, PRESET_NAMES)),
    }
}

/// Full-scale KVLCC2 (L_pp 320 m), the "Yasukawa 2015" column of the MMG standard method with the
/// full-scale wake w_P0 = 0.35 and x_P' = −0.48. The validation hull: its turning circles are
/// checked against an independent implementation in the tests.
pub fn kvlcc2() -> ShipParams {
    ShipParams {
        name: "KVLCC2 (full scale)".into(),
        note: "MMG standard method, Yasukawa & Yoshimura (2015) Tables 1 and 3; w_P0 = 0.35 (full \
               scale), x_P' = -0.48; wind areas A_F 1200 m2, A_L 3600 m2 are estimates"
            .into(),
        rho: 1025.0,
        lpp: 320.0,
        breadth: 58.0,
        draft: 20.8,
        displacement: 312_600.0,
        x_g: 11.2,
        gyradius_nd: 0.25,
        mx_nd: 0.022,
        my_nd: 0.223,
        jz_nd: 0.011,
        r0_nd: 0.022,
        x_vv: -0.040,
        x_vr: 0.002,
        x_rr: 0.011,
        x_vvvv: 0.771,
        y_v: -0.315,
        y_r: 0.083,
        y_vvv: -1.607,
        y_vvr: 0.379,
        y_vrr: -0.391,
        y_rrr: 0.008,
        n_v: -0.137,
        n_r: -0.049,
        n_vvv: -0.030,
        n_vvr: -0.294,
        n_vrr: 0.055,
        n_rrr: -0.013,
        prop_diameter: 9.86,
        t_p: 0.220,
        w_p0: 0.35,
        x_p_nd: -0.48,
        kt0: 0.2931,
        kt1: -0.2753,
        kt2: -0.1385,
        c1: 2.0,
        c2_plus: 1.6,
        c2_minus: 1.1,
        rudder_span: 15.80,
        rudder_area: 112.5,
        t_r: 0.387,
        a_h: 0.312,
        x_h_nd: -0.464,
        x_r_nd: -0.5,
        gamma_r_plus: 0.640,
        gamma_r_minus: 0.395,
        l_r_nd: -0.710,
        epsilon_r: 1.09,
        kappa_r: 0.50,
        f_alpha: 2.747,
        wind_area_front: 1200.0,
        wind_area_lateral: 3600.0,
        trial_speed_kn: 15.5,
        trial_rudder_rate_degs: 1.76,
    }
}

/// The KCS length the container preset is scaled from [m].
pub const KCS_LPP: f64 = 230.0;
/// The container preset's length [m] (a post-Panamax ~5 500 TEU ship).
pub const CONTAINER5446_LPP: f64 = 267.0;

/// A stand-in for the paper's 5446 TEU container ship, whose coefficients are not published.
///
/// The KCS (KRISO 3 600 TEU) set converted to the standard-method v'-convention, geometrically
/// scaled by s = 267/230: lengths ×s, areas ×s², volume ×s³, every nondimensional coefficient
/// unchanged (Froude similarity). Constant wake (C_2⁺ = C_2⁻ = 1: KCS has no C_1/C_2 data),
/// I_zG = m(0.25 L)², ρ = 1025. Wind areas A_F 1150 m², A_L 5600 m² are estimates.
pub fn container5446() -> ShipParams {
    let s = CONTAINER5446_LPP / KCS_LPP;
    let (l, d, b) = (KCS_LPP, 10.8, 32.2);
    // Nondimensional added masses from the dimensional KCS values (per unit ρ).
    let nd_mass = 0.5 * l * l * d;
    let mx_nd = 1790.85 / nd_mass;
    let my_nd = 44_324.18 / nd_mass;
    let jz_nd = 140_067_300.0 / (0.5 * l.powi(4) * d);
    let prop_diameter = 7.9;
    let aspect = 2.164;
    ShipParams {
        name: "container5446 (KCS scaled to L_pp 267 m)".into(),
        note: "stand-in for the paper's 5446 TEU ship (no published coefficients): KCS MMG set \
               converted to the standard-method convention, geometrically scaled 267/230; \
               constant wake; wind areas A_F 1150 m2, A_L 5600 m2 are estimates"
            .into(),
        rho: 1025.0,
        lpp: l * s,
        breadth: b * s,
        draft: d * s,
        displacement: 0.651 * l * b * d * s.powi(3),
        x_g: -3.404 * s,
        gyradius_nd: 0.25,
        mx_nd,
        my_nd,
        jz_nd,
        r0_nd: 0.0167,
        x_vv: -0.0549,
        x_vr: 0.1084 - my_nd,
        x_rr: -0.0120,
        x_vvvv: -0.0417,
        y_v: -0.2252,
        y_r: 0.0398 + mx_nd,
        y_vvv: -1.7179,
        y_vvr: -0.4832,
        y_vrr: -0.8341,
        y_rrr: -0.0050,
        n_v: -0.1111,
        n_r: -0.0465,
        n_vvv: -0.1752,
        n_vvr: -0.6168,
        n_vrr: -0.0512,
        n_rrr: -0.0387,
        prop_diameter: prop_diameter * s,
        t_p: 1.0 - 0.793,
        w_p0: 1.0 - 0.645,
        x_p_nd: -0.4565,
        kt0: 0.5228,
        kt1: -0.4390,
        kt2: -0.0609,
        c1: 2.0,
        c2_plus: 1.0,
        c2_minus: 1.0,
        rudder_span: prop_diameter / 0.7979 * s,
        rudder_area: l * d / 54.86 * s * s,
        t_r: 1.0 - 0.742,
        a_h: 0.361,
        x_h_nd: -0.436,
        x_r_nd: -0.5,
        gamma_r_plus: 0.492,
        gamma_r_minus: 0.338,
        l_r_nd: -0.755,
        epsilon_r: 0.956,
        kappa_r: 0.633,
        f_alpha: 6.13 * aspect / (2.25 + aspect),
        wind_area_front: 1150.0,
        wind_area_lateral: 5600.0,
        trial_speed_kn: 20.0,
        trial_rudder_rate_degs: 2.32,
    }
}
