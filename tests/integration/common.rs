//! Shared test helpers.

use detune::scenario::{Scenario, ScenarioSpec};

/// Asserts |got − want| ≤ abs + rel·|want|, printing both values and the relative error.
#[macro_export]
macro_rules! assert_close {
    ($got:expr, $want:expr, $rel:expr, $abs:expr) => {{
        let (got, want): (f64, f64) = ($got as f64, $want as f64);
        let err = (got - want).abs();
        let tol = ($abs as f64) + ($rel as f64) * want.abs();
        assert!(
            err <= tol,
            "{} = {got:.12e}, want {} = {want:.12e}: |error| {err:.3e} (relative {:.3e}) > tolerance {tol:.3e}",
            stringify!($got),
            stringify!($want),
            err / want.abs().max(f64::MIN_POSITIVE),
        );
    }};
    ($got:expr, $want:expr, $rel:expr, $abs:expr, $($ctx:tt)+) => {{
        let (got, want): (f64, f64) = ($got as f64, $want as f64);
        let err = (got - want).abs();
        let tol = ($abs as f64) + ($rel as f64) * want.abs();
        assert!(
            err <= tol,
            "{}: got {got:.12e}, want {want:.12e}: |error| {err:.3e} (relative {:.3e}) > tolerance {tol:.3e}",
            format!($($ctx)+),
            err / want.abs().max(f64::MIN_POSITIVE),
        );
    }};
}

/// A built-in scenario, resolved, with an optional shorter duration.
pub fn builtin(name: &str, duration_s: Option<f64>) -> Scenario {
    let mut spec = ScenarioSpec::builtin(name).expect("built-in scenario");
    if let Some(d) = duration_s {
        spec.simulation.duration_s = d;
        spec.cost.track_bound_after_s = spec.cost.track_bound_after_s.min(d);
    }
    Scenario::resolve(spec, None, None).expect("valid scenario")
}

/// A small seeded generator for test inputs (SplitMix64), so tests need no RNG crate setup.
pub struct TestRng(pub u64);

impl TestRng {
    /// Next value in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A gain vector uniform in the scenario's DE box, with k3 ≤ k4 repaired by swapping.
    pub fn gains_in(&mut self, lower: &[f64; 6], upper: &[f64; 6]) -> [f64; 6] {
        let mut k = [0.0; 6];
        for i in 0..6 {
            k[i] = lower[i] + self.next_f64() * (upper[i] - lower[i]);
        }
        if k[3] > k[4] {
            k.swap(3, 4);
        }
        k
    }
}
