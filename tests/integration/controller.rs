//! The ISMC's analytic derivatives against finite differences along a simulated trajectory.

use detune::model::path::error_rates;
use detune::sim::{closed_loop_rhs, rk4_step, SimParams, State};

use crate::common::builtin;

/// Quantities whose time derivatives the controller forms analytically.
#[derive(Debug, Clone, Copy)]
struct Observed {
    y_e: f64,
    y_e_dot: f64,
    phi_r: f64,
    phi_r_dot: f64,
    sigma: [f64; 3],
}

struct Analytic {
    y_e_dot: f64,
    y_e_ddot: f64,
    phi_r_dot: f64,
    phi_r_ddot: f64,
    sigma_dot: [f64; 3],
}

fn observe(
    p: &SimParams<f64>,
    gains: &[f64; 6],
    s: &State<f64>,
    t: f64,
) -> (Observed, Analytic, State<f64>) {
    let leg = &p.legs[0];
    let out = closed_loop_rhs(p, leg, gains, s, t);
    let rates = error_rates(&out.errors, [s.u, s.v, s.r], out.acc, p.env.current);
    let phi_r = out.errors.tangent[1].atan2(out.errors.tangent[0]);
    (
        Observed {
            y_e: out.errors.y_e,
            y_e_dot: rates.y_e_dot,
            phi_r,
            phi_r_dot: rates.phi_r_dot,
            sigma: [
                out.control.sigma[0],
                out.control.sigma[1],
                out.control.sigma[2],
            ],
        },
        Analytic {
            y_e_dot: rates.y_e_dot,
            y_e_ddot: rates.y_e_ddot,
            phi_r_dot: rates.phi_r_dot,
            phi_r_ddot: rates.phi_r_ddot,
            sigma_dot: out.control.sigma_dot,
        },
        out.rate,
    )
}

fn unwrap_diff(a: f64, b: f64) -> f64 {
    let d = a - b;
    (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Along the flow, d/dt q(s, t) = ∇q·f(s, t) + ∂q/∂t; a central difference of q at
/// (s ± h f, t ± h) approximates it to O(h²). Checked for ẏ_e, ÿ_e, φ̇_r, φ̈_r and σ̇1..σ̇3
/// at many states of a baseline run in the paper's wind, waves and current, on both the
/// approach and the circle.
#[test]
fn analytic_derivatives_match_finite_differences() {
    let sc = builtin("paper-circle", Some(900.0));
    let p = SimParams::<f64>::new(&sc).unwrap();
    let gains = sc.spec.controller.baseline_gains;
    let h = 1e-3;
    let mut s = p.initial;
    let mut checked = 0;
    let mut worst = [0.0_f64; 7];
    for k in 0..p.steps {
        s = rk4_step(&p, &p.legs[0], &gains, &s, k).state;
        if k % 150 != 75 {
            continue;
        }
        let t = (k + 1) as f64 * 0.1;
        let (_, analytic, f) = observe(&p, &gains, &s, t);
        let (plus, _, _) = observe(&p, &gains, &s.add_scaled(&f, h), t + h);
        let (minus, _, _) = observe(&p, &gains, &s.add_scaled(&f, -h), t - h);
        let fd = |a: f64, b: f64| (a - b) / (2.0 * h);
        let pairs = [
            ("y_e_dot", fd(plus.y_e, minus.y_e), analytic.y_e_dot),
            (
                "y_e_ddot",
                fd(plus.y_e_dot, minus.y_e_dot),
                analytic.y_e_ddot,
            ),
            (
                "phi_r_dot",
                unwrap_diff(plus.phi_r, minus.phi_r) / (2.0 * h),
                analytic.phi_r_dot,
            ),
            (
                "phi_r_ddot",
                fd(plus.phi_r_dot, minus.phi_r_dot),
                analytic.phi_r_ddot,
            ),
            (
                "sigma1_dot",
                fd(plus.sigma[0], minus.sigma[0]),
                analytic.sigma_dot[0],
            ),
            (
                "sigma2_dot",
                fd(plus.sigma[1], minus.sigma[1]),
                analytic.sigma_dot[1],
            ),
            (
                "sigma3_dot",
                fd(plus.sigma[2], minus.sigma[2]),
                analytic.sigma_dot[2],
            ),
        ];
        for (i, (name, numeric, exact)) in pairs.into_iter().enumerate() {
            // The scale: the derivative's own size, floored so a quantity near zero is judged
            // against the size of its neighbours' variations.
            let scale = exact.abs().max(numeric.abs()).max(1e-9);
            let rel = (numeric - exact).abs() / scale;
            worst[i] = worst[i].max(rel);
            assert!(
                rel < 5e-7 || (numeric - exact).abs() < 1e-10,
                "{name} at t = {t:.1} s: finite difference {numeric:.9e}, analytic {exact:.9e} (relative {rel:.2e})"
            );
        }
        checked += 1;
    }
    assert!(checked >= 50, "only {checked} states checked");
    println!("worst relative errors (y_e', y_e'', phi_r', phi_r'', s1', s2', s3'): {worst:?}");
}
