//! Paired differences of J between two controllers over the same runs (voyages, seas), with a
//! percentile bootstrap of their mean: runs differ far more between themselves than two
//! controllers differ on one run, so only the run-by-run difference tells them apart
//! (docs/model.md §8.8, §5).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// J of one controller less J of another, run by run (negative: the first is better).
#[derive(Debug, Clone, Serialize)]
pub struct Paired {
    /// The controller whose J is taken.
    pub controller: &'static str,
    /// The one it is compared with.
    pub versus: &'static str,
    /// Mean of the differences.
    pub mean: f64,
    /// Median of the differences.
    pub median: f64,
    /// 95 % bootstrap interval of the mean (percentile, 2 000 resamples of the runs).
    pub ci95: [f64; 2],
    /// Runs where `controller` has the lower J.
    pub wins: usize,
    /// Runs where it has the higher J.
    pub losses: usize,
}

/// Resamples of the bootstrap.
const RESAMPLES: usize = 2000;

/// The paired differences `d` summarised, with a percentile bootstrap of their mean seeded by
/// `seed`.
pub fn paired(controller: &'static str, versus: &'static str, d: &[f64], seed: u64) -> Paired {
    let n = d.len();
    let mean = |xs: &mut dyn Iterator<Item = f64>| xs.sum::<f64>() / n as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x626f_6f74);
    let mut means: Vec<f64> = (0..RESAMPLES)
        .map(|_| mean(&mut (0..n).map(|_| d[rng.random_range(0..n)])))
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| {
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a rank within the resamples"
        )]
        let i = ((q * RESAMPLES as f64) as usize).min(RESAMPLES - 1);
        means[i]
    };
    Paired {
        controller,
        versus,
        mean: mean(&mut d.iter().copied()),
        median: crate::numerics::stats::median_of_sorted(&crate::numerics::stats::sorted(d)),
        ci95: [at(0.025), at(0.975)],
        wins: d.iter().filter(|x| **x < 0.0).count(),
        losses: d.iter().filter(|x| **x > 0.0).count(),
    }
}
