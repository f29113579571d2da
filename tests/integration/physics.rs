//! Physics sanity: each test states, in its doc comment, the physical fact it checks.
//!
//! The open-loop ship (prescribed rudder, [`maneuver::open_loop_step`]) is the same plant the
//! closed loop integrates ([`plant_rates`]), so these facts hold for both.

use detune::model::env::{wave_forces, wind_forces, Disturbances, EnvConsts, GRAVITY};
use detune::model::ship::{
    accelerations, mmg_forces, presets, self_propulsion_rps, MassProperties, MmgConsts, ShipParams,
};
use detune::numerics::KNOT;
use detune::sim::maneuver::{self, open_loop_step, still_water, RudderRamp, TurningOptions};
use detune::sim::{plant_rates, State};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn both_presets() -> [ShipParams; 2] {
    [presets::kvlcc2(), presets::container5446()]
}

fn straight(u0: f64) -> State<f64> {
    State {
        x: 0.0,
        y: 0.0,
        psi: 0.0,
        u: u0,
        v: 0.0,
        r: 0.0,
        delta: 0.0,
        integ: 0.0,
    }
}

/// The ship at its trial speed with the self-propulsion propeller rate.
fn trial(ship: &ShipParams) -> (f64, MmgConsts<f64>) {
    let u0 = ship.trial_speed_kn * KNOT;
    let n = self_propulsion_rps(ship, u0).unwrap();
    (u0, MmgConsts::new(ship, n))
}

/// Runs the open-loop ship from `s` with the rudder commanded to `rudder_deg` at the ship's
/// trial rate for `steps` steps of `dt`, returning every step end.
fn run_open_loop(
    ship: &ShipParams,
    c: &MmgConsts<f64>,
    env: &EnvConsts<f64>,
    s: State<f64>,
    rudder_deg: f64,
    dt: f64,
    steps: usize,
) -> Vec<State<f64>> {
    let mut rudder = RudderRamp::new(ship.trial_rudder_rate_degs.to_radians(), 0.0);
    rudder.command = rudder_deg.to_radians();
    let mut out = vec![s];
    let mut s = s;
    for k in 0..steps {
        s = open_loop_step(c, env, &s, &mut rudder, k, dt);
        out.push(s);
    }
    out
}

/// Straight running at the self-propulsion point is an equilibrium: with δ = 0 and v = r = 0
/// the hull and rudder give no side force or yaw moment, thrust balances resistance, and the
/// x_G coupling (x_G m r², x_G m ṙ, x_G m u r) vanishes with r, so even a ship whose centre of
/// gravity is off midship (KVLCC2 +11.2 m, container5446 −3.95 m) keeps its speed and heading
/// for 600 s.
#[test]
fn straight_run_at_self_propulsion_keeps_speed_and_heading() {
    for ship in both_presets() {
        assert!(ship.x_g != 0.0);
        let (u0, c) = trial(&ship);
        let dt = 0.1;
        let run = run_open_loop(&ship, &c, &still_water(&ship), straight(u0), 0.0, dt, 6000);
        for (k, s) in run.iter().enumerate() {
            let t = k as f64 * dt;
            assert_close!(s.u, u0, 1e-12, 0.0, "{} u at t = {t}", ship.name);
            assert_close!(s.x, u0 * t, 1e-12, 1e-9, "{} x at t = {t}", ship.name);
            for (v, what) in [(s.psi, "psi"), (s.v, "v"), (s.r, "r"), (s.y, "y")] {
                assert_close!(v, 0.0, 0.0, 1e-15, "{} {what} at t = {t}", ship.name);
            }
        }
    }
}

/// Still air is not calm for a moving ship: with no wind it meets a head wind of its own speed,
/// X_air = −c_x ½ρ_a A_F u², which the hydrodynamic self-propulsion rate (X_H + X_P = 0) does
/// not balance, so in [`Disturbances::calm`] the ship decelerates at X_air/(m + m_x) with no
/// side force or yaw moment. (The standard manoeuvres leave air resistance out, as the MMG
/// method does: [`still_water`].)
#[test]
fn still_air_drags_a_moving_ship() {
    let calm = Disturbances::calm();
    for ship in both_presets() {
        let (u0, c) = trial(&ship);
        let env = EnvConsts::<f64>::new(&calm, &ship);
        let p = plant_rates(&c, &env, &straight(u0), 0.0, 0.0);
        let mp = MassProperties::of(&ship);
        let drag = -calm.wind.coefficients[0]
            * 0.5
            * calm.wind.air_density
            * ship.wind_area_front
            * u0
            * u0;
        assert!(p.acc[0] < 0.0);
        assert_close!(
            p.acc[0],
            drag / (mp.mass + mp.added_mass_x),
            1e-9,
            0.0,
            "u̇ in still air"
        );
        assert_close!(p.acc[1], 0.0, 0.0, 1e-15, "v̇ in still air");
        assert_close!(p.acc[2], 0.0, 0.0, 1e-15, "ṙ in still air");
        let run = run_open_loop(&ship, &c, &env, straight(u0), 0.0, 0.1, 6000);
        let end = run[run.len() - 1];
        eprintln!(
            "{}: still air, 600 s at the hydrodynamic self-propulsion rate: u {:.4} -> {:.4} m/s \
             ({:+.3} %)",
            ship.name,
            u0,
            end.u,
            100.0 * (end.u / u0 - 1.0)
        );
        assert!(end.u < u0);
    }
}

/// Rudder sign (docs/model.md §1): δ > 0 turns the ship to starboard. From a straight run, a +10° ramp
/// makes the yaw rate positive from the first step on and the heading grows to starboard;
/// −10° does the opposite. (The lateral position first moves the other way — the stern is
/// pushed out — so the test is on r and ψ.)
#[test]
fn rudder_to_starboard_turns_to_starboard() {
    for ship in both_presets() {
        let (u0, c) = trial(&ship);
        for rudder in [10.0, -10.0] {
            let sign = rudder / 10.0;
            let run = run_open_loop(
                &ship,
                &c,
                &still_water(&ship),
                straight(u0),
                rudder,
                0.05,
                1200,
            );
            for (k, s) in run.iter().enumerate().skip(1) {
                assert!(
                    sign * s.r > 0.0,
                    "{} δ = {rudder}°: r = {} at t = {}",
                    ship.name,
                    s.r,
                    k as f64 * 0.05
                );
            }
            let end = run[run.len() - 1];
            assert!(
                sign * end.psi > 5f64.to_radians(),
                "{}: ψ(60 s) = {}",
                ship.name,
                end.psi
            );
            assert_close!(
                end.delta,
                rudder.to_radians(),
                1e-15,
                0.0,
                "δ holds at the command"
            );
        }
    }
}

/// Port/starboard mirror symmetry: the MMG model is odd in (v, r, δ) except where a
/// coefficient is picked by the sign of an inflow angle (γ_R on β_R, C_2 on β_P). With
/// γ_R⁺ = γ_R⁻ and C_2⁺ = C_2⁻ the −35° turn is the +35° turn reflected in the approach line
/// to round-off: same advance, transfer, tactical and steady diameter, y, ψ, v, r, δ negated.
#[test]
fn symmetric_ship_turns_mirror_each_other() {
    let mut tanker = presets::kvlcc2();
    tanker.gamma_r_plus = 0.5 * (tanker.gamma_r_plus + tanker.gamma_r_minus);
    tanker.gamma_r_minus = tanker.gamma_r_plus;
    tanker.c2_plus = 0.5 * (tanker.c2_plus + tanker.c2_minus);
    tanker.c2_minus = tanker.c2_plus;
    let mut boxship = presets::container5446();
    boxship.gamma_r_plus = 0.5 * (boxship.gamma_r_plus + boxship.gamma_r_minus);
    boxship.gamma_r_minus = boxship.gamma_r_plus;
    assert_eq!(boxship.c2_plus, boxship.c2_minus);
    for ship in [tanker, boxship] {
        let opts = TurningOptions::for_ship(&ship);
        let stbd = maneuver::turning_run::<f64>(&ship, &opts.clone().with_rudder(35.0)).unwrap();
        let port = maneuver::turning_run::<f64>(&ship, &opts.with_rudder(-35.0)).unwrap();
        let (a, b) = (&stbd.result, &port.result);
        let name = &ship.name;
        for (g, w, what) in [
            (b.advance_m, a.advance_m, "advance"),
            (b.transfer_m, a.transfer_m, "transfer"),
            (
                b.tactical_diameter_m,
                a.tactical_diameter_m,
                "tactical diameter",
            ),
            (b.steady_diameter_m, a.steady_diameter_m, "steady diameter"),
            (b.speed_loss_pct, a.speed_loss_pct, "speed loss"),
            (b.t90_s, a.t90_s, "t90"),
        ] {
            assert_close!(g, w, 1e-12, 0.0, "{name}: port vs starboard {what}");
        }
        assert_eq!(stbd.series.samples.len(), port.series.samples.len());
        for (s, p) in stbd.series.samples.iter().zip(&port.series.samples) {
            let t = s.t;
            assert_close!(p.x, s.x, 1e-12, 1e-9, "{name} x at {t}");
            assert_close!(p.y, -s.y, 1e-12, 1e-9, "{name} y mirrored at {t}");
            assert_close!(p.psi, -s.psi, 1e-12, 1e-15, "{name} ψ mirrored at {t}");
            assert_close!(p.u, s.u, 1e-12, 0.0, "{name} u at {t}");
            assert_close!(p.v, -s.v, 1e-12, 1e-15, "{name} v mirrored at {t}");
            assert_close!(p.r, -s.r, 1e-12, 1e-15, "{name} r mirrored at {t}");
            assert_close!(p.delta, -s.delta, 0.0, 0.0, "{name} δ mirrored at {t}");
        }
    }
}

/// The presets are not symmetric, as real single-screw ships are not: γ_R and C_2 differ with
/// the sign of the inflow angle. KVLCC2 turns a little wider to port in tactical diameter
/// (+2.9 m) but tighter in its steady circle (−15 m), as the reference table shows
/// (the validation notes in tests/data/README.md (§2.2)); the KCS-based container ship turns markedly tighter to port
/// (TD 3.348 L against 3.575 L, the validation notes in tests/data/README.md (§5)), here at the Froude-equivalent of that run.
#[test]
fn preset_turning_asymmetry_matches_the_references() {
    let kvlcc2 = presets::kvlcc2();
    let opts = TurningOptions::for_ship(&kvlcc2);
    let stbd = maneuver::turning(&kvlcc2, &opts.clone().with_rudder(35.0)).unwrap();
    let port = maneuver::turning(&kvlcc2, &opts.with_rudder(-35.0)).unwrap();
    // Reference: the validation notes in tests/data/README.md (§2.2) (results_reference_turning.json, case A).
    let (td_s, td_p, ds_s, ds_p) = (961.8426, 964.7452, 719.4404, 704.2829);
    assert_close!(
        port.tactical_diameter_m - stbd.tactical_diameter_m,
        td_p - td_s,
        0.0,
        0.01,
        "KVLCC2 TD(port) − TD(stbd) [m]"
    );
    assert_close!(
        port.steady_diameter_m - stbd.steady_diameter_m,
        ds_p - ds_s,
        0.0,
        0.01,
        "KVLCC2 D_s(port) − D_s(stbd) [m]"
    );

    let boxship = presets::container5446();
    let sqrt_s = (presets::CONTAINER5446_LPP / presets::KCS_LPP).sqrt();
    let mut opts = TurningOptions::for_ship(&boxship);
    opts.speed_kn = 0.26 * (GRAVITY * presets::KCS_LPP).sqrt() * sqrt_s / KNOT;
    opts.rudder_rate_degs = 2.32 / sqrt_s;
    let stbd = maneuver::turning(&boxship, &opts.clone().with_rudder(35.0)).unwrap();
    let port = maneuver::turning(&boxship, &opts.with_rudder(-35.0)).unwrap();
    // Reference: the validation notes in tests/data/README.md (§5) (results_kcs_turning.json, rate 2.32 deg/s).
    assert_close!(
        stbd.tactical_diameter_l - port.tactical_diameter_l,
        3.5750 - 3.3476,
        0.0,
        1e-3,
        "container5446 TD(stbd) − TD(port) [L]"
    );
    assert_close!(
        stbd.steady_diameter_l - port.steady_diameter_l,
        2.9762 - 2.7239,
        0.0,
        1e-3,
        "container5446 D_s(stbd) − D_s(port) [L]"
    );
}

/// The closed-form x_G-coupled solution used on every backend solves the rigid-body plus
/// added-mass equations of docs/model.md §2.2 exactly: M ν̇ = F − (C_RB + C_A) ν with
/// M = [[m+m_x, 0, 0], [0, m+m_y, x_G m], [0, x_G m, I_zG + x_G² m + J_z]],
/// C_RB = [[0, −m r, −m x_G r], [m r, 0, 0], [m x_G r, 0, 0]],
/// C_A = [[0, 0, −m_y v], [0, 0, m_x u], [0, 0, 0]]; checked with a general LU solve at random
/// states, with the model's forces and with arbitrary forces.
#[test]
fn closed_form_accelerations_solve_the_mass_matrix_system() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_2015);
    for ship in both_presets() {
        let (_, c) = trial(&ship);
        let mp = MassProperties::of(&ship);
        let (m, xg) = (mp.mass, ship.x_g);
        let lu = mp.matrix(xg).lu();
        for i in 0..400 {
            let u = rng.random_range(0.5..14.0);
            let v = rng.random_range(-2.5..2.5);
            let r = rng.random_range(-0.03..0.03);
            let delta = rng.random_range(-35.0_f64..35.0).to_radians();
            let force = if i % 2 == 0 {
                mmg_forces(&c, u, v, r, delta).total
            } else {
                [
                    rng.random_range(-1e7..1e7),
                    rng.random_range(-1e7..1e7),
                    rng.random_range(-1e9..1e9),
                ]
            };
            let c_rb = nalgebra::Matrix3::new(
                0.0,
                -m * r,
                -m * xg * r,
                m * r,
                0.0,
                0.0,
                m * xg * r,
                0.0,
                0.0,
            );
            let c_a = nalgebra::Matrix3::new(
                0.0,
                0.0,
                -mp.added_mass_y * v,
                0.0,
                0.0,
                mp.added_mass_x * u,
                0.0,
                0.0,
                0.0,
            );
            let nu = Vector3::new(u, v, r);
            let rhs = Vector3::from(force) - (c_rb + c_a) * nu;
            let want = lu.solve(&rhs).expect("M is positive definite");
            let got = accelerations(&c, u, v, r, force);
            let scale = want.amax();
            for j in 0..3 {
                assert_close!(
                    got[j],
                    want[j],
                    1e-10,
                    1e-12 * scale,
                    "{} state {i} (u {u}, v {v}, r {r}) component {j}",
                    ship.name
                );
            }
        }
    }
}

fn heading(psi_deg: f64) -> (f64, f64) {
    let (s, c) = psi_deg.to_radians().sin_cos();
    (c, s)
}

/// Wind (Fossen's coefficients, relative wind over ground): a head wind pushes the ship astern
/// and decelerates it more than still air does; a beam wind from starboard pushes it to port
/// (Y < 0) and one from port to starboard. For a ship at rest the forces are exactly
/// −c_x ½ρ_a A_F V² (head) and ∓c_y ½ρ_a A_L V² (beam).
#[test]
fn wind_pushes_the_way_it_blows() {
    let ship = presets::container5446();
    let (u0, c) = trial(&ship);
    let still = EnvConsts::<f64>::new(&Disturbances::calm(), &ship);
    let mut d = Disturbances::calm();
    d.wind.speed_ms = 15.0;
    let q = 0.5 * d.wind.air_density * 15.0 * 15.0;
    let [cx, cy, _] = d.wind.coefficients;
    for psi_deg in [0.0_f64, 90.0, 217.0] {
        let (cp, sp) = heading(psi_deg);
        let mut s = straight(u0);
        s.psi = psi_deg.to_radians();

        d.wind.from_deg = psi_deg; // head wind
        let env = EnvConsts::<f64>::new(&d, &ship);
        let head = plant_rates(&c, &env, &s, 0.0, 0.0).acc[0];
        let calm = plant_rates(&c, &still, &s, 0.0, 0.0).acc[0];
        assert!(
            head < calm && calm < 0.0,
            "ψ {psi_deg}: u̇ {head} vs still air {calm}"
        );
        let at_rest = wind_forces(&env, 0.0, 0.0, cp, sp);
        assert_close!(
            at_rest[0],
            -cx * q * ship.wind_area_front,
            1e-9,
            0.0,
            "head wind X"
        );
        assert_close!(at_rest[1], 0.0, 0.0, 1e-6, "head wind Y");

        for (offset, sign, side) in [(90.0, -1.0, "starboard"), (-90.0, 1.0, "port")] {
            d.wind.from_deg = psi_deg + offset;
            let env = EnvConsts::<f64>::new(&d, &ship);
            let at_rest = wind_forces(&env, 0.0, 0.0, cp, sp);
            assert_close!(
                at_rest[1],
                sign * cy * q * ship.wind_area_lateral,
                1e-9,
                0.0,
                "beam wind from {side}, ψ {psi_deg}: Y"
            );
            let moving = wind_forces(&env, u0, 0.0, cp, sp);
            assert!(
                sign * moving[1] > 0.0,
                "moving, wind from {side}: Y = {}",
                moving[1]
            );
        }
    }
}

/// Current (uniform, relative-velocity formulation): the hydrodynamic forces see only the
/// velocity through the water, so a ship at rest relative to the water drifts over ground with
/// the current, and a whole turning circle in a current is the calm-water circle carried along
/// by V_c t, with identical u, v, r, ψ.
#[test]
fn current_carries_the_ship_over_ground() {
    let ship = presets::kvlcc2();
    let (u0, c) = trial(&ship);
    let mut d = Disturbances::calm();
    d.current.speed_ms = 2.5;
    d.current.towards_deg = 160.0;
    let mut env = EnvConsts::<f64>::new(&d, &ship);
    env.wind_factors = [0.0; 3];
    let (vn, ve) = (
        2.5 * 160f64.to_radians().cos(),
        2.5 * 160f64.to_radians().sin(),
    );
    for psi_deg in [0.0_f64, 75.0, 250.0] {
        let mut at_rest = straight(0.0);
        at_rest.psi = psi_deg.to_radians();
        let p = plant_rates(&c, &env, &at_rest, 0.0, 0.0);
        assert_close!(
            p.position[0],
            vn,
            1e-12,
            0.0,
            "ẋ at rest in the water, ψ {psi_deg}"
        );
        assert_close!(
            p.position[1],
            ve,
            1e-12,
            0.0,
            "ẏ at rest in the water, ψ {psi_deg}"
        );
    }
    let dt = 0.05;
    let calm = run_open_loop(&ship, &c, &still_water(&ship), straight(u0), 35.0, dt, 6000);
    let drift = run_open_loop(&ship, &c, &env, straight(u0), 35.0, dt, 6000);
    for (k, (a, b)) in calm.iter().zip(&drift).enumerate() {
        let t = k as f64 * dt;
        assert_eq!((a.u, a.v, a.r, a.psi), (b.u, b.v, b.r, b.psi), "t = {t}");
        assert_close!(b.x - a.x, vn * t, 1e-9, 1e-9, "north drift at t = {t}");
        assert_close!(b.y - a.y, ve * t, 1e-9, 1e-9, "east drift at t = {t}");
    }
}

/// The earth-frame force of a body-frame force at heading ψ.
fn to_earth(f: [f64; 3], cp: f64, sp: f64) -> [f64; 2] {
    [f[0] * cp - f[1] * sp, f[0] * sp + f[1] * cp]
}

/// The second-order mean drift force pushes the ship the way the waves travel: for every
/// heading and wave direction its earth-frame component along the direction of travel is
/// positive (head seas push the ship astern, beam seas from starboard push it to port).
#[test]
fn wave_drift_points_the_way_the_waves_travel() {
    for ship in both_presets() {
        let mut d = Disturbances::calm();
        d.waves.height_m = 4.0;
        d.waves.first_order = false;
        for from in (0..360).step_by(30) {
            d.waves.from_deg = Some(f64::from(from));
            let env = EnvConsts::<f64>::new(&d, &ship);
            let travel = (f64::from(from) + 180.0).to_radians();
            for psi in (0..360).step_by(15) {
                let (cp, sp) = heading(f64::from(psi));
                let f = wave_forces(&env, 120.0, -40.0, cp, sp, 33.0);
                let [fn_, fe] = to_earth(f, cp, sp);
                let along = fn_ * travel.cos() + fe * travel.sin();
                assert!(
                    along > 0.0,
                    "{}: waves from {from}°, heading {psi}°: drift along travel {along} N",
                    ship.name
                );
            }
        }
        // Head seas: astern; beam seas from starboard: to port.
        d.waves.from_deg = Some(0.0);
        let env = EnvConsts::<f64>::new(&d, &ship);
        assert!(wave_forces(&env, 0.0, 0.0, 1.0, 0.0, 0.0)[0] < 0.0);
        d.waves.from_deg = Some(90.0);
        let env = EnvConsts::<f64>::new(&d, &ship);
        assert!(wave_forces(&env, 0.0, 0.0, 1.0, 0.0, 0.0)[1] < 0.0);
    }
}

/// The first-order wave force is a function of the wave phase θ = ω t − k·p only: at a fixed
/// place it repeats every wave period 2π/ω, at a fixed time every wavelength λ = 2π/k along
/// the direction of travel, and on a ship sailing a straight course at ground velocity V it
/// repeats every encounter period 2π/|ω − k·V|.
#[test]
fn first_order_wave_force_is_periodic_in_the_encounter_phase() {
    let ship = presets::container5446();
    let mut d = Disturbances::calm();
    d.waves.height_m = 4.0;
    d.waves.drift = false;
    d.waves.from_deg = Some(140.0);
    let env = EnvConsts::<f64>::new(&d, &ship);
    let omega = d.waves.frequency.rad_per_s();
    let k = omega * omega / GRAVITY;
    let mu = (140.0_f64 + 180.0).to_radians();
    let (cp, sp) = heading(25.0);
    let f = |x: f64, y: f64, t: f64| wave_forces(&env, x, y, cp, sp, t);
    let scale: [f64; 3] = (0..64).fold([0.0; 3], |acc, i| {
        let g = f(0.0, 0.0, f64::from(i) * 0.2);
        [
            acc[0].max(g[0].abs()),
            acc[1].max(g[1].abs()),
            acc[2].max(g[2].abs()),
        ]
    });
    assert!(
        scale.iter().all(|&s| s > 0.0),
        "no first-order force: {scale:?}"
    );
    let period = std::f64::consts::TAU / omega;
    let wavelength = std::f64::consts::TAU / k;
    let (vel_n, vel_e) = (10.0 * cp, 10.0 * sp);
    let encounter =
        std::f64::consts::TAU / (omega - k * (vel_n * mu.cos() + vel_e * mu.sin())).abs();
    for i in 0..40 {
        let t = 17.0 + 23.7 * f64::from(i);
        let (x, y) = (vel_n * t, vel_e * t);
        let base = f(x, y, t);
        let later = f(x, y, t + period);
        let shifted = f(x + wavelength * mu.cos(), y + wavelength * mu.sin(), t);
        let te = t + encounter;
        let sailed = f(vel_n * te, vel_e * te, te);
        for j in 0..3 {
            let tol = 1e-9 * scale[j];
            assert_close!(
                later[j],
                base[j],
                0.0,
                tol,
                "one wave period later, component {j}"
            );
            assert_close!(
                shifted[j],
                base[j],
                0.0,
                tol,
                "one wavelength on, component {j}"
            );
            assert_close!(
                sailed[j],
                base[j],
                0.0,
                tol,
                "one encounter period on, component {j}"
            );
        }
    }
    // A quarter encounter period on, the phase has moved: the force is not a constant.
    let quarter = f(
        vel_n * 0.25 * encounter,
        vel_e * 0.25 * encounter,
        0.25 * encounter,
    );
    let start = f(0.0, 0.0, 0.0);
    assert!((quarter[0] - start[0]).abs() > 1e-3 * scale[0]);
}
