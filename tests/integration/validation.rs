//! Validation of the MMG model and the standard manoeuvres against the independent reference
//! implementation (`tests/data/scripts/mmg_ref.py`; numbers in `tests/data/`, see its README).
//!
//! KVLCC2 is the validation notes in tests/data/README.md (case A): full scale, w_P0 = 0.35, x_P' = −0.48, 15.5 kn, self-propelled,
//! rudder ramp 1.76 °/s, RK4 dt = 0.05 s. The container preset is checked against the KCS numbers
//! through Froude similarity.

use detune::model::ship::{accelerations, mmg_forces, presets, self_propulsion_rps, MmgConsts};
use detune::numerics::KNOT;
use detune::sim::maneuver::{self, TurningOptions, ZigzagOptions};

use crate::common::{json_f64, read_csv, read_json};

const CASE_A: &str = "A_mmg2015_full_wP0_035";

fn kvlcc2_u0() -> f64 {
    15.5 * KNOT
}

/// Self-propulsion: the propeller rate that makes the surge force vanish in straight running
/// (X_H + X_P = 0 at v = r = δ = 0) is 1.7785106 rps for KVLCC2 at 15.5 kn (the validation notes in tests/data/README.md (§2.1)),
/// and the bisection lands on the reference's root to round-off.
#[test]
fn kvlcc2_self_propulsion_rate_at_15_5_kn() {
    let ship = presets::kvlcc2();
    let n = self_propulsion_rps(&ship, kvlcc2_u0()).unwrap();
    assert_close!(n, 1.7785106, 1e-6, 0.0, "n_P [rps]");
    let (_, rows) = read_csv("force_check_kvlcc2_full.csv");
    assert_close!(
        n,
        rows[0][4],
        1e-12,
        0.0,
        "n_P against the reference's bisection"
    );
}

/// Every intermediate quantity of the force model and the x_G-coupled equations of motion at
/// six states (straight, +10° rudder, drifting turns both ways at ±35°, a different rpm)
/// equals the reference to |Δ| ≤ 1e-9·|ref| + 1e-12·max|column| (the validation notes in tests/data/README.md (§6): some
/// entries are round-off residues or exact zeros).
#[test]
fn kvlcc2_force_check_every_intermediate_quantity() {
    let ship = presets::kvlcc2();
    let (header, rows) = read_csv("force_check_kvlcc2_full.csv");
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let names = [
        "U", "beta", "w_P", "J", "K_T", "u_R", "v_R", "alpha_R", "F_N", "X_H", "Y_H", "N_H", "X_P",
        "X_R", "Y_R", "N_R", "X", "Y", "N", "du", "dv", "dr",
    ];
    let computed: Vec<Vec<f64>> = rows
        .iter()
        .map(|row| {
            let (u, v, r) = (row[col("u")], row[col("v_m")], row[col("r")]);
            let delta = row[col("delta_deg")].to_radians();
            let c = MmgConsts::<f64>::new(&ship, row[col("n_rps")]);
            let f = mmg_forces(&c, u, v, r, delta);
            let acc = accelerations(&c, u, v, r, f.total);
            vec![
                f.speed,
                f.beta,
                f.w_p,
                f.advance_ratio,
                f.k_t,
                f.u_r,
                f.v_r,
                f.rudder_inflow_angle(delta),
                f.f_n,
                f.hull[0],
                f.hull[1],
                f.hull[2],
                f.x_p,
                f.rudder[0],
                f.rudder[1],
                f.rudder[2],
                f.total[0],
                f.total[1],
                f.total[2],
                acc[0],
                acc[1],
                acc[2],
            ]
        })
        .collect();
    for (j, name) in names.iter().enumerate() {
        let c = col(name);
        let scale = rows.iter().map(|r| r[c].abs()).fold(0.0, f64::max);
        for (i, row) in rows.iter().enumerate() {
            assert_close!(
                computed[i][j],
                row[c],
                1e-9,
                1e-12 * scale,
                "row {} column {name}",
                i + 1
            );
        }
    }
    // The sign convention the rest of the program relies on: +10° rudder pushes the stern to
    // port (Y_R < 0) and turns the bow to starboard (N_R > 0).
    assert!(computed[1][14] < 0.0 && computed[1][15] > 0.0);
}

/// One turning measure against case A of `results_reference_turning.json`.
fn check_turning(case: &str, side: &str, got: &maneuver::TurningResult) {
    let refs = read_json("results_reference_turning.json");
    let want = |k: &str| json_f64(&refs, &[case, side, k]);
    let what = |k: &str| format!("{case} {side} {k}");
    eprintln!(
        "{case} {side}: advance {:.4} (ref {:.4}), transfer {:.4} ({:.4}), TD {:.4} ({:.4}), \
         steady D {:.4} ({:.4}) m",
        got.advance_m,
        want("advance_m"),
        got.transfer_m,
        want("transfer_m"),
        got.tactical_diameter_m,
        want("tactical_m"),
        got.steady_diameter_m,
        want("steady_diam_kin_m")
    );
    // Acceptance tolerances of the validation notes in tests/data/README.md (§2.3.)
    assert_close!(
        got.advance_m,
        want("advance_m"),
        0.0,
        0.5,
        "{}",
        what("advance")
    );
    assert_close!(
        got.transfer_m,
        want("transfer_m"),
        0.0,
        0.5,
        "{}",
        what("transfer")
    );
    assert_close!(
        got.tactical_diameter_m,
        want("tactical_m"),
        0.0,
        0.5,
        "{}",
        what("tactical diameter")
    );
    assert_close!(
        got.steady_diameter_m,
        want("steady_diam_kin_m"),
        0.0,
        1.0,
        "{}",
        what("steady diameter")
    );
    // The same model, integrator and measures: the secondary values agree as closely.
    assert_close!(got.t90_s, want("t90_s"), 0.0, 0.01, "{}", what("t90"));
    assert_close!(got.t180_s, want("t180_s"), 0.0, 0.01, "{}", what("t180"));
    assert_close!(
        got.speed_loss_pct,
        want("speed_loss_pct"),
        0.0,
        0.01,
        "{}",
        what("loss")
    );
    assert_close!(
        got.steady_speed_ms,
        want("steady_U_ms"),
        0.0,
        1e-4,
        "{}",
        what("U_s")
    );
    assert_close!(
        got.steady_yaw_rate_degs,
        want("steady_r_degps"),
        0.0,
        1e-5,
        "{}",
        what("r_s")
    );
    assert_close!(
        got.steady_drift_deg,
        want("steady_drift_deg"),
        0.0,
        1e-3,
        "{}",
        what("drift")
    );
    assert_close!(
        got.propeller_rps,
        json_f64(&refs, &[case, "n_rps"]),
        1e-12,
        0.0,
        "{}",
        what("n_P")
    );
}

/// The ±35° turning circles of KVLCC2 (a course-unstable tanker turning about three ship
/// lengths in advance and tactical diameter, losing ~62 % of its speed in the steady turn)
/// reproduce the reference: advance, transfer and tactical diameter within 0.5 m, steady
/// diameter within 1 m (the validation notes in tests/data/README.md (§2.2), case A, dt = 0.05 s).
#[test]
fn kvlcc2_turning_circles_case_a() {
    let ship = presets::kvlcc2();
    let opts = TurningOptions::for_ship(&ship);
    assert_eq!(
        (opts.speed_kn, opts.rudder_rate_degs, opts.dt_s),
        (15.5, 1.76, 0.05)
    );
    for (rudder, side) in [(35.0, "turn_+35"), (-35.0, "turn_-35")] {
        let got = maneuver::turning(&ship, &opts.clone().with_rudder(rudder)).unwrap();
        check_turning(CASE_A, side, &got);
    }
}

/// The turning indices are converged in dt (RK4 at 0.1 and 0.5 s give the same circle to a
/// few mm, the validation notes in tests/data/README.md (§2.3)), and the model answers the reference's sensitivity variants the
/// same way: the model-scale wake w_P0 = 0.40 at full scale (case B: less thrust per rps,
/// 1.7502 rps, a wider turn) and the SOLAS rudder rate 65/28 °/s (case C: a shorter advance).
#[test]
fn kvlcc2_turning_dt_and_sensitivity_cases() {
    let kvlcc2 = presets::kvlcc2();
    let mut wake40 = presets::kvlcc2();
    wake40.w_p0 = 0.40;
    let cases = [
        ("A_dt0.1", &kvlcc2, 0.1, 1.76),
        ("A_dt0.5", &kvlcc2, 0.5, 1.76),
        ("B_mmg2015_full_wP0_040", &wake40, 0.05, 1.76),
        ("C_rate_2p32", &kvlcc2, 0.05, 65.0 / 28.0),
    ];
    for (case, ship, dt, rate) in cases {
        for (rudder, side) in [(35.0, "turn_+35"), (-35.0, "turn_-35")] {
            let mut opts = TurningOptions::for_ship(ship).with_rudder(rudder);
            opts.dt_s = dt;
            opts.rudder_rate_degs = rate;
            let got = maneuver::turning(ship, &opts).unwrap();
            check_turning(case, side, &got);
        }
    }
}

/// The 1 s time series of both case-A turning circles (u, v_m, r, midship x0, y0, ψ, δ) is
/// reproduced to one unit of each column's last printed decimal: the same RK4, dt and rudder
/// ramp give the same trajectory, not just the same summary (the validation notes in tests/data/README.md (§6)).
#[test]
fn kvlcc2_turning_time_series_case_a() {
    let ship = presets::kvlcc2();
    for (rudder, file) in [
        (35.0, "ts_kvlcc2_full_turn_+35.csv"),
        (-35.0, "ts_kvlcc2_full_turn_-35.csv"),
    ] {
        let opts = TurningOptions::for_ship(&ship).with_rudder(rudder);
        let run = maneuver::turning_run::<f64>(&ship, &opts).unwrap();
        let (header, rows) = read_csv(file);
        assert_eq!(
            header,
            [
                "t_s",
                "u_ms",
                "v_ms",
                "r_rads",
                "x_m",
                "y_m",
                "psi_deg",
                "delta_deg"
            ]
        );
        let every = 20; // 1 s at dt = 0.05 s
        let ours: Vec<_> = run.series.samples.iter().step_by(every).collect();
        assert_eq!(ours.len(), rows.len(), "{file}: number of 1 s samples");
        let mut worst = [0.0_f64; 8];
        for (s, row) in ours.iter().zip(&rows) {
            let got = [
                s.t,
                s.u,
                s.v,
                s.r,
                s.x,
                s.y,
                s.psi.to_degrees(),
                s.delta.to_degrees(),
            ];
            let unit = [1e-2, 1e-6, 1e-6, 1e-8, 1e-3, 1e-3, 1e-5, 1e-5];
            for c in 0..8 {
                worst[c] = worst[c].max((got[c] - row[c]).abs() / unit[c]);
                assert_close!(
                    got[c],
                    row[c],
                    0.0,
                    unit[c],
                    "{file} t = {} column {}",
                    row[0],
                    header[c]
                );
            }
        }
        eprintln!("{file}: largest |Δ| in units of the last printed decimal: {worst:.3?}");
    }
}

/// Zig-zag 10/10 and 20/20, starboard and port first: the same switching rule (reverse at the
/// step end where side·ψ ≥ ψ_A) at the same dt gives the reference's overshoots within 1e-9°
/// (they differ by 8e-11° at most)
/// and the same reversal and peak step ends. KVLCC2 is course-unstable, so its second
/// overshoots are large (14° at 10/10 to starboard first).
#[test]
fn kvlcc2_zigzag_against_reference() {
    let ship = presets::kvlcc2();
    let refs = read_json("zigzag_kvlcc2_reference.json");
    for (case, a) in [
        ("+10/10", 10.0),
        ("-10/10", -10.0),
        ("+20/20", 20.0),
        ("-20/20", -20.0),
    ] {
        let got = maneuver::zigzag(&ship, &ZigzagOptions::for_ship(&ship, a)).unwrap();
        let want = |k: &str| json_f64(&refs, &["cases", case, k]);
        eprintln!(
            "zig-zag {case}: overshoots {:.5} / {:.5} deg (ref {:.5} / {:.5}), reversals {:?} s",
            got.first_overshoot_deg,
            got.second_overshoot_deg,
            want("first_overshoot_deg"),
            want("second_overshoot_deg"),
            got.reversals_s
        );
        let pairs = [
            (got.first_overshoot_deg, "first_overshoot_deg", 1e-9),
            (got.second_overshoot_deg, "second_overshoot_deg", 1e-9),
            (
                got.first_reversal_s,
                "t_first_execute_to_psi_threshold_s",
                1e-6,
            ),
            (got.second_reversal_s, "t_second_reversal_s", 1e-6),
            (got.third_reversal_s, "t_third_reversal_s", 1e-6),
            (got.first_peak_s, "t_first_overshoot_peak_s", 1e-6),
            (got.second_peak_s, "t_second_overshoot_peak_s", 1e-6),
            (got.first_check_yaw_s, "time_to_check_yaw_1_s", 1e-6),
            (got.second_check_yaw_s, "time_to_check_yaw_2_s", 1e-6),
        ];
        let largest = pairs
            .iter()
            .map(|(g, k, _)| (g - want(k)).abs())
            .fold(0.0, f64::max);
        eprintln!("zig-zag {case}: largest |difference| from the reference {largest:.2e}");
        for (g, k, tol) in pairs {
            assert_close!(g, want(k), 0.0, tol, "zig-zag {case} {k}");
        }
        let switches = refs["cases"][case]["switches_s"].as_array().unwrap();
        assert_eq!(got.reversals_s.len(), switches.len(), "{case}: reversals");
        for (g, w) in got.reversals_s.iter().zip(switches) {
            assert_close!(
                *g,
                w.as_f64().unwrap(),
                0.0,
                1e-6,
                "zig-zag {case} reversal"
            );
        }
    }
}

/// Froude similarity: `container5446` is KCS geometrically scaled by s = 267/230 with every
/// nondimensional coefficient unchanged, so at the Froude-equivalent speed U·√s with the rudder
/// rate scaled by 1/√s (the same rudder travel per ship length) it must sail the KCS turning
/// circles in ship lengths (the validation notes in tests/data/README.md (§5), `results_kcs_turning.json`), to 1e-5
/// (a few times the measured 2.2e-6), with the propeller at the KCS rate times 1/√s. The KCS runs are at Fn 0.26
/// (12.348 m/s = 24.003 kn, "24 kn" in the tables).
#[test]
fn container5446_is_kcs_by_froude_similarity() {
    let ship = presets::container5446();
    let refs = read_json("results_kcs_turning.json");
    let sqrt_s = (presets::CONTAINER5446_LPP / presets::KCS_LPP).sqrt();
    let u_kcs = json_f64(&refs, &["U0_ms"]);
    for (rate, rate_key) in [(2.32, "2.32"), (5.0, "5.0")] {
        for (rudder, side) in [(35.0, "+35"), (-35.0, "-35")] {
            let key = format!("turn_{side}_rate{rate_key}");
            let want = |k: &str| json_f64(&refs, &[&key, k]);
            let mut opts = TurningOptions::for_ship(&ship).with_rudder(rudder);
            opts.speed_kn = u_kcs * sqrt_s / KNOT;
            opts.rudder_rate_degs = rate / sqrt_s;
            let got = maneuver::turning(&ship, &opts).unwrap();
            eprintln!(
                "{key}: AD {:.5} (KCS {:.5}), TR {:.5} ({:.5}), TD {:.5} ({:.5}), D_s {:.5} \
                 ({:.5}) L, loss {:.4} ({:.4}) %",
                got.advance_l,
                want("advance_L"),
                got.transfer_l,
                want("transfer_L"),
                got.tactical_diameter_l,
                want("tactical_L"),
                got.steady_diameter_l,
                want("steady_diam_L"),
                got.speed_loss_pct,
                want("speed_loss_pct")
            );
            let largest = [
                (got.advance_l, "advance_L"),
                (got.transfer_l, "transfer_L"),
                (got.tactical_diameter_l, "tactical_L"),
                (got.steady_diameter_l, "steady_diam_L"),
                (got.speed_loss_pct, "speed_loss_pct"),
            ]
            .iter()
            .map(|(g, k)| (g - want(k)).abs())
            .fold(0.0, f64::max);
            eprintln!("{key}: largest |difference| from KCS {largest:.2e}");
            // A few times the measured 2.2e-6: the two differ only by rounding in the scaling.
            let half_unit = 1e-5;
            assert_close!(
                got.advance_l,
                want("advance_L"),
                0.0,
                half_unit,
                "{key} AD/L"
            );
            assert_close!(
                got.transfer_l,
                want("transfer_L"),
                0.0,
                half_unit,
                "{key} TR/L"
            );
            assert_close!(
                got.tactical_diameter_l,
                want("tactical_L"),
                0.0,
                half_unit,
                "{key} TD/L"
            );
            assert_close!(
                got.steady_diameter_l,
                want("steady_diam_L"),
                0.0,
                half_unit,
                "{key} D_s/L"
            );
            assert_close!(
                got.speed_loss_pct,
                want("speed_loss_pct"),
                0.0,
                half_unit,
                "{key} speed loss"
            );
            assert_close!(
                got.propeller_rps * sqrt_s,
                json_f64(&refs, &["n_sp_rps"]),
                1e-9,
                0.0,
                "{key} n_P·√s"
            );
        }
    }
}

/// The `f32` model (the GPU's precision) sails the KVLCC2 turning circles within the same
/// acceptance tolerances, so a GPU/CPU difference larger than that is a bug, not precision.
#[test]
fn kvlcc2_turning_in_f32_within_acceptance() {
    let ship = presets::kvlcc2();
    for (rudder, side) in [(35.0, "turn_+35"), (-35.0, "turn_-35")] {
        let opts = TurningOptions::for_ship(&ship).with_rudder(rudder);
        let got = maneuver::turning_run::<f32>(&ship, &opts).unwrap().result;
        let refs = read_json("results_reference_turning.json");
        let want = |k: &str| json_f64(&refs, &[CASE_A, side, k]);
        eprintln!(
            "f32 {side}: advance {:.4}, TD {:.4}, steady D {:.4} m",
            got.advance_m, got.tactical_diameter_m, got.steady_diameter_m
        );
        assert_close!(
            got.advance_m,
            want("advance_m"),
            0.0,
            0.5,
            "f32 {side} advance"
        );
        assert_close!(
            got.tactical_diameter_m,
            want("tactical_m"),
            0.0,
            0.5,
            "f32 {side} TD"
        );
        assert_close!(
            got.steady_diameter_m,
            want("steady_diam_kin_m"),
            0.0,
            1.0,
            "f32 {side} steady D"
        );
    }
}
