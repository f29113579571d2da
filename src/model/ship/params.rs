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

    /// The nondimensional coefficients under the 10× rule of [`ShipParams::validate`], each
    /// with its field name (x_G enters as x_G / L_pp).
    fn coefficients(&self) -> [(&'static str, f64); 35] {
        [
            ("x_g", self.x_g / self.lpp),
            ("mx_nd", self.mx_nd),
            ("my_nd", self.my_nd),
            ("jz_nd", self.jz_nd),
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
            ("kt0", self.kt0),
            ("kt1", self.kt1),
            ("kt2", self.kt2),
            ("c1", self.c1),
            ("c2_plus", self.c2_plus),
            ("c2_minus", self.c2_minus),
            ("a_h", self.a_h),
            ("x_h_nd", self.x_h_nd),
            ("gamma_r_plus", self.gamma_r_plus),
            ("gamma_r_minus", self.gamma_r_minus),
            ("l_r_nd", self.l_r_nd),
            ("epsilon_r", self.epsilon_r),
            ("kappa_r", self.kappa_r),
            ("f_alpha", self.f_alpha),
        ]
    }

    /// Checks every field against its range (the rules and their sources are in
    /// docs/ship-file.md §Ranges):
    /// - particulars: ρ in [950, 1100] kg/m³, L_pp in [1, 500] m, B, d, D_P, H_R, A_R, A_F and
    ///   A_L as fractions of the lengths they scale with, ∇ by its block coefficient;
    /// - every nondimensional coefficient within 10× the largest magnitude of the same
    ///   coefficient among the reference hulls (KVLCC2 and KCS, the presets' published sets),
    ///   and at least ±0.1, with the sign rules the model needs (added masses, C_1, C_2, γ_R, κ
    ///   ≥ 0; K_T's constant term, ε, f_α > 0; t_P, w_P0, t_R in [0, 1); the propeller and rudder
    ///   aft of midship);
    /// - the trial speed and rudder rate in the ranges of the scenario's own speed and rate.
    ///
    /// Within these ranges the model's forces stay finite and far from overflow for any state
    /// inside the runaway bounds, so a run diverges by magnitude, never into NaN.
    pub fn validate(&self) -> Result<()> {
        let within = |field: &str, value: f64, lo: f64, hi: f64, rule: &str| -> Result<()> {
            if value.is_finite() && value >= lo && value <= hi {
                Ok(())
            } else {
                Err(Error::field(
                    format!("ship.{field}"),
                    value,
                    format!("[{}, {}] {rule}", round4(lo), round4(hi)),
                ))
            }
        };
        // The lengths others are scaled by come first, so a bad one is named itself.
        within("rho", self.rho, 950.0, 1100.0, "kg/m3")?;
        within("lpp", self.lpp, 1.0, 500.0, "m")?;
        let (l, b) = (self.lpp, self.breadth);
        within("breadth", b, 0.05 * l, 0.5 * l, "m (0.05 to 0.5 lpp)")?;
        within(
            "draft",
            self.draft,
            0.005 * l,
            0.2 * l,
            "m (0.005 to 0.2 lpp)",
        )?;
        let d = self.draft;
        let block = l * b * d;
        within(
            "displacement",
            self.displacement,
            0.3 * block,
            block,
            "m3 (a block coefficient displacement / (lpp breadth draft) of 0.3 to 1)",
        )?;
        within("gyradius_nd", self.gyradius_nd, 0.1, 0.5, "(k_zz / lpp)")?;
        within(
            "prop_diameter",
            self.prop_diameter,
            0.05 * d,
            1.5 * d,
            "m (0.05 to 1.5 draft)",
        )?;
        within(
            "rudder_span",
            self.rudder_span,
            0.05 * d,
            1.5 * d,
            "m (0.05 to 1.5 draft)",
        )?;
        within(
            "rudder_area",
            self.rudder_area,
            0.001 * l * d,
            0.1 * l * d,
            "m2 (0.001 to 0.1 lpp draft)",
        )?;
        within(
            "wind_area_front",
            self.wind_area_front,
            0.0,
            0.5 * b * l,
            "m2 (up to breadth lpp / 2)",
        )?;
        within(
            "wind_area_lateral",
            self.wind_area_lateral,
            0.0,
            0.5 * l * l,
            "m2 (up to lpp^2 / 2)",
        )?;
        for (field, value) in [("t_p", self.t_p), ("w_p0", self.w_p0), ("t_r", self.t_r)] {
            if !(value.is_finite() && (0.0..1.0).contains(&value)) {
                return Err(Error::field(format!("ship.{field}"), value, "[0, 1)"));
            }
        }
        within("x_p_nd", self.x_p_nd, -1.0, 0.0, "(aft of midship, in lpp)")?;
        within("x_r_nd", self.x_r_nd, -1.0, 0.0, "(aft of midship, in lpp)")?;

        let references = [super::presets::kvlcc2(), super::presets::container5446()];
        let reference_sets = references.map(|r| r.coefficients());
        let must_be_positive = ["kt0", "epsilon_r", "f_alpha"];
        let must_be_nonnegative = [
            "mx_nd",
            "my_nd",
            "jz_nd",
            "c1",
            "c2_plus",
            "c2_minus",
            "gamma_r_plus",
            "gamma_r_minus",
            "kappa_r",
        ];
        for (i, (field, value)) in self.coefficients().into_iter().enumerate() {
            let largest = reference_sets
                .iter()
                .map(|set| set[i].1.abs())
                .fold(0.0, f64::max);
            let bound = (10.0 * largest).max(0.1);
            let lo = if must_be_positive.contains(&field) || must_be_nonnegative.contains(&field) {
                0.0
            } else {
                -bound
            };
            let rule = "(10x the largest magnitude of the reference hulls KVLCC2 and KCS)";
            if field == "x_g" {
                within(field, self.x_g, -bound * l, bound * l, &format!("m {rule}"))?;
                continue;
            }
            within(field, value, lo, bound, rule)?;
            if must_be_positive.contains(&field) && value <= 0.0 {
                return Err(Error::field(format!("ship.{field}"), value, "a number > 0"));
            }
        }
        within("trial_speed_kn", self.trial_speed_kn, 1.0, 40.0, "kn")?;
        within(
            "trial_rudder_rate_degs",
            self.trial_rudder_rate_degs,
            0.1,
            20.0,
            "deg/s",
        )?;
        Ok(())
    }
}

/// A bound as a message shows it: four significant digits.
fn round4(x: f64) -> f64 {
    format!("{x:.3e}").parse().unwrap_or(x)
}
