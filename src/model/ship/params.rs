//! Ship data as users write it (TOML ship files and the built-in presets).
//!
//! Every field is in SI units at full scale unless its name ends in `_nd` (nondimensional in the
//! MMG system of Yasukawa & Yoshimura 2015: forces by ½ρL d U², moments by ½ρL² d U², masses by
//! ½ρL² d, yaw inertia by ½ρL⁴ d, lengths in β_P, β_R and x_H, x_R by L). The hull derivatives
//! are the "pure" hydrodynamic parts of the MMG standard method (the added-mass Coriolis terms
//! are written in the equations of motion). `docs/ship-file.md` lists every field with its unit.

use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};

/// One ship: particulars, hull, propeller and rudder coefficients of the MMG standard method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShipParams {
    /// Display name.
    pub name: String,
    /// Where the data come from and what is estimated (printed with every report).
    #[serde(default)]
    pub note: String,
    /// Water density ρ [kg/m³]; 1025 for sea water.
    pub rho: f64,
    /// Length between perpendiculars L_pp [m].
    pub lpp: f64,
    /// Moulded breadth B [m].
    pub breadth: f64,
    /// Mean draft d [m].
    pub draft: f64,
    /// Displacement volume ∇ [m³]; the mass is m = ρ∇.
    pub displacement: f64,
    /// Longitudinal centre of gravity from midship x_G [m], positive forward.
    pub x_g: f64,
    /// Yaw radius of gyration about the CG over L_pp [-]; I_zG = m (k L)². Typically 0.25.
    pub gyradius_nd: f64,
    /// Surge added mass m_x' [-].
    pub mx_nd: f64,
    /// Sway added mass m_y' [-].
    pub my_nd: f64,
    /// Yaw added moment of inertia J_z' [-].
    pub jz_nd: f64,

    /// Straight-running resistance coefficient R_0' [-].
    pub r0_nd: f64,
    /// Surge hull derivative X'_vv [-].
    pub x_vv: f64,
    /// Surge hull derivative X'_vr [-].
    pub x_vr: f64,
    /// Surge hull derivative X'_rr [-].
    pub x_rr: f64,
    /// Surge hull derivative X'_vvvv [-].
    pub x_vvvv: f64,
    /// Sway hull derivative Y'_v [-].
    pub y_v: f64,
    /// Sway hull derivative Y'_R [-].
    pub y_r: f64,
    /// Sway hull derivative Y'_vvv [-].
    pub y_vvv: f64,
    /// Sway hull derivative Y'_vvr [-].
    pub y_vvr: f64,
    /// Sway hull derivative Y'_vrr [-].
    pub y_vrr: f64,
    /// Sway hull derivative Y'_rrr [-].
    pub y_rrr: f64,
    /// Yaw hull derivative N'_v [-].
    pub n_v: f64,
    /// Yaw hull derivative N'_R [-].
    pub n_r: f64,
    /// Yaw hull derivative N'_vvv [-].
    pub n_vvv: f64,
    /// Yaw hull derivative N'_vvr [-].
    pub n_vvr: f64,
    /// Yaw hull derivative N'_vrr [-].
    pub n_vrr: f64,
    /// Yaw hull derivative N'_rrr [-].
    pub n_rrr: f64,

    /// Propeller diameter D_P [m].
    pub prop_diameter: f64,
    /// Thrust deduction factor t_P [-].
    pub t_p: f64,
    /// Effective wake fraction in straight running w_P0 [-].
    pub w_p0: f64,
    /// Longitudinal propeller position over L_pp x'_P [-] (about −0.48).
    pub x_p_nd: f64,
    /// Open-water thrust coefficient K_T = kt0 + kt1 J + kt2 J²: constant term [-].
    pub kt0: f64,
    /// K_T linear term [-].
    pub kt1: f64,
    /// K_T quadratic term [-].
    pub kt2: f64,
    /// Wake change coefficient C_1 [-] in (1 − w_P) = (1 − w_P0)[1 + (1 − e^{−C_1|β_P|})(C_2 − 1)].
    pub c1: f64,
    /// Wake change coefficient C_2 for β_P > 0 [-]; 1 means a constant wake.
    pub c2_plus: f64,
    /// Wake change coefficient C_2 for β_P ≤ 0 [-].
    pub c2_minus: f64,

    /// Rudder span H_R [m] (η = D_P/H_R).
    pub rudder_span: f64,
    /// Movable rudder area A_R [m²].
    pub rudder_area: f64,
    /// Steering resistance deduction t_R [-].
    pub t_r: f64,
    /// Rudder-force increase factor a_H [-].
    pub a_h: f64,
    /// Position of the additional lateral force over L_pp x'_H [-].
    pub x_h_nd: f64,
    /// Rudder position over L_pp x'_R [-] (−0.5).
    pub x_r_nd: f64,
    /// Flow-straightening coefficient γ_R for β_R > 0 [-].
    pub gamma_r_plus: f64,
    /// Flow-straightening coefficient γ_R for β_R ≤ 0 [-].
    pub gamma_r_minus: f64,
    /// Effective longitudinal rudder position over L_pp l'_R [-].
    pub l_r_nd: f64,
    /// Ratio of the wake at the rudder to that at the propeller ε [-].
    pub epsilon_r: f64,
    /// Propeller-race acceleration factor κ [-].
    pub kappa_r: f64,
    /// Rudder lift-gradient coefficient f_α [-].
    pub f_alpha: f64,

    /// Frontal projected wind area A_F [m²].
    pub wind_area_front: f64,
    /// Lateral projected wind area A_L [m²].
    pub wind_area_lateral: f64,

    /// Approach speed of the standard manoeuvres [kn].
    pub trial_speed_kn: f64,
    /// Rudder rate of the standard manoeuvres [°/s].
    pub trial_rudder_rate_degs: f64,
}

impl ShipParams {
    /// Mass m = ρ∇ [kg].
    pub fn mass(&self) -> f64 {
        self.rho * self.displacement
    }

    /// Checks that every field is finite and physically meaningful.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("rho", self.rho),
            ("lpp", self.lpp),
            ("breadth", self.breadth),
            ("draft", self.draft),
            ("displacement", self.displacement),
            ("gyradius_nd", self.gyradius_nd),
            ("prop_diameter", self.prop_diameter),
            ("rudder_span", self.rudder_span),
            ("rudder_area", self.rudder_area),
            ("f_alpha", self.f_alpha),
            ("epsilon_r", self.epsilon_r),
            ("trial_speed_kn", self.trial_speed_kn),
            ("trial_rudder_rate_degs", self.trial_rudder_rate_degs),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::field(
                    format!("ship.{field}"),
                    value,
                    "a finite number > 0",
                ));
            }
        }
        let nonneg = [
            ("mx_nd", self.mx_nd),
            ("my_nd", self.my_nd),
            ("jz_nd", self.jz_nd),
            ("wind_area_front", self.wind_area_front),
            ("wind_area_lateral", self.wind_area_lateral),
            ("c1", self.c1),
            ("c2_plus", self.c2_plus),
            ("c2_minus", self.c2_minus),
            ("kappa_r", self.kappa_r),
            ("gamma_r_plus", self.gamma_r_plus),
            ("gamma_r_minus", self.gamma_r_minus),
        ];
        for (field, value) in nonneg {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::field(
                    format!("ship.{field}"),
                    value,
                    "a finite number >= 0",
                ));
            }
        }
        let fractions = [("t_p", self.t_p), ("w_p0", self.w_p0), ("t_r", self.t_r)];
        for (field, value) in fractions {
            if !(value.is_finite() && (0.0..1.0).contains(&value)) {
                return Err(Error::field(format!("ship.{field}"), value, "[0, 1)"));
            }
        }
        let finite = [
            ("x_g", self.x_g),
            ("r0_nd", self.r0_nd),
            ("x_vv", self.x_vv),
            ("x_vr", self.x_vr),
            ("x_rr", self.x_rr),
            ("x_vvvv", self.x_vvvv),
            ("y_v", self.y_v),
            ("y_r", self.y_r),
            ("y_vvv", self.y_vvv),
            ("y_vvr", self.y_vvr),
            ("y_vrr", self.y_vrr),
            ("y_rrr", self.y_rrr),
            ("n_v", self.n_v),
            ("n_r", self.n_r),
            ("n_vvv", self.n_vvv),
            ("n_vvr", self.n_vvr),
            ("n_vrr", self.n_vrr),
            ("n_rrr", self.n_rrr),
            ("x_p_nd", self.x_p_nd),
            ("kt0", self.kt0),
            ("kt1", self.kt1),
            ("kt2", self.kt2),
            ("a_h", self.a_h),
            ("x_h_nd", self.x_h_nd),
            ("x_r_nd", self.x_r_nd),
            ("l_r_nd", self.l_r_nd),
        ];
        for (field, value) in finite {
            if !value.is_finite() {
                return Err(Error::field(
                    format!("ship.{field}"),
                    value,
                    "a finite number",
                ));
            }
        }
        if self.x_g.abs() > 0.5 * self.lpp {
            return Err(Error::field(
                "ship.x_g",
                self.x_g,
                format!("within ±L_pp/2 = ±{}", 0.5 * self.lpp),
            ));
        }
        if self.kt0 <= 0.0 {
            return Err(Error::field(
                "ship.kt0",
                self.kt0,
                "> 0 (the propeller must give thrust at J = 0)",
            ));
        }
        Ok(())
    }
}
