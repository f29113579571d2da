//! How a batch's runs are shared out among the ranks of a cluster (docs/cluster.md): equal
//! contiguous blocks, or blocks that follow each rank's measured speed. Plain arithmetic, apart
//! from MPI, so the plain test suite checks it.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};

/// How the cluster sizes each rank's block (`--mpi-weights`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weights {
    /// Equal blocks, the first `runs % ranks` one run longer.
    #[default]
    Equal,
    /// Blocks in proportion to each rank's speed over the batches so far (equal until every
    /// rank has been timed): for ranks of unequal speed, e.g. GPU and CPU ranks in one job.
    Measured,
}

impl fmt::Display for Weights {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Weights::Equal => "equal",
            Weights::Measured => "measured",
        })
    }
}

impl FromStr for Weights {
    type Err = Error;

    fn from_str(s: &str) -> Result<Weights> {
        match s {
            "equal" => Ok(Weights::Equal),
            "measured" => Ok(Weights::Measured),
            other => Err(Error::field("--mpi-weights", other, "equal or measured")),
        }
    }
}

/// Each rank's block `[start, end)` of `runs` runs: equal blocks, the first `runs % ranks` one
/// run longer.
pub fn equal_blocks(runs: usize, ranks: usize) -> Vec<(usize, usize)> {
    let ranks = ranks.max(1);
    let (base, extra) = (runs / ranks, runs % ranks);
    let mut start = 0;
    (0..ranks)
        .map(|r| {
            let len = base + usize::from(r < extra);
            let block = (start, start + len);
            start += len;
            block
        })
        .collect()
}

/// Each rank's block of `runs` runs in proportion to `speeds` (runs per second, one per rank),
/// by largest remainders so the blocks cover the runs exactly; equal blocks when a speed is
/// not a positive finite number.
pub fn weighted_blocks(runs: usize, speeds: &[f64]) -> Vec<(usize, usize)> {
    let ranks = speeds.len().max(1);
    if speeds.is_empty() || speeds.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return equal_blocks(runs, ranks);
    }
    let total: f64 = speeds.iter().sum();
    let ideal: Vec<f64> = speeds.iter().map(|s| runs as f64 * s / total).collect();
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a non-negative share of `runs`, floored"
    )]
    let mut lens: Vec<usize> = ideal.iter().map(|x| x.floor() as usize).collect();
    let mut order: Vec<usize> = (0..ranks).collect();
    // Largest remainder first; ties to the lower rank, so the split is reproducible.
    order.sort_by(|&a, &b| {
        let (ra, rb) = (ideal[a] - ideal[a].floor(), ideal[b] - ideal[b].floor());
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    let short = runs.saturating_sub(lens.iter().sum());
    for &r in order.iter().cycle().take(short) {
        lens[r] += 1;
    }
    let mut start = 0;
    lens.iter()
        .map(|len| {
            let block = (start, start + len);
            start += len;
            block
        })
        .collect()
}

/// Each rank's speed as the cluster has seen it: runs per second over its timed blocks,
/// smoothed over batches so one noisy block does not swing the split.
#[derive(Debug, Clone, PartialEq)]
pub struct Speeds {
    speeds: Vec<f64>,
}

impl Speeds {
    /// No rank timed yet.
    pub fn new(ranks: usize) -> Speeds {
        Speeds {
            speeds: vec![0.0; ranks],
        }
    }

    /// The blocks of the next batch of `runs` runs under `weights`.
    pub fn blocks(&self, weights: Weights, runs: usize) -> Vec<(usize, usize)> {
        match weights {
            Weights::Equal => equal_blocks(runs, self.speeds.len()),
            Weights::Measured => weighted_blocks(runs, &self.speeds),
        }
    }

    /// Takes in one batch: each rank's block and the seconds it took. A rank's first timed
    /// block sets its speed; later ones move it halfway.
    pub fn record(&mut self, blocks: &[(usize, usize)], seconds: &[f64]) {
        for ((speed, (start, end)), &s) in self.speeds.iter_mut().zip(blocks).zip(seconds) {
            let runs = (end - start) as f64;
            if runs == 0.0 || !(s.is_finite() && s > 0.0) {
                continue;
            }
            let measured = runs / s;
            *speed = if *speed > 0.0 {
                0.5 * (*speed + measured)
            } else {
                measured
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens(blocks: &[(usize, usize)]) -> Vec<usize> {
        blocks.iter().map(|(s, e)| e - s).collect()
    }

    fn contiguous(blocks: &[(usize, usize)], runs: usize) -> bool {
        blocks.first().map_or(runs == 0, |b| b.0 == 0)
            && blocks.windows(2).all(|w| w[0].1 == w[1].0)
            && blocks.last().is_none_or(|b| b.1 == runs)
    }

    #[test]
    fn equal_blocks_differ_by_at_most_one_run() {
        assert_eq!(lens(&equal_blocks(10, 3)), vec![4, 3, 3]);
        assert_eq!(lens(&equal_blocks(2, 3)), vec![1, 1, 0]);
        assert!(contiguous(&equal_blocks(1023, 7), 1023));
    }

    #[test]
    fn weighted_blocks_follow_the_speeds_and_cover_every_run() {
        assert_eq!(lens(&weighted_blocks(30, &[2.0, 1.0])), vec![20, 10]);
        let b = weighted_blocks(100, &[3.0, 1.0, 1.0]);
        assert_eq!(lens(&b), vec![60, 20, 20]);
        let b = weighted_blocks(7, &[1.0, 1.0, 1.0]);
        assert_eq!(lens(&b), vec![3, 2, 2]);
        assert!(contiguous(&b, 7));
        // An untimed rank (speed 0) leaves the split equal.
        assert_eq!(lens(&weighted_blocks(9, &[5.0, 0.0, 1.0])), vec![3, 3, 3]);
    }

    #[test]
    fn measured_speeds_start_equal_then_follow_the_blocks_times() {
        let mut s = Speeds::new(2);
        assert_eq!(lens(&s.blocks(Weights::Measured, 12)), vec![6, 6]);
        s.record(&[(0, 6), (6, 12)], &[1.0, 3.0]);
        assert_eq!(lens(&s.blocks(Weights::Measured, 12)), vec![9, 3]);
        assert_eq!(lens(&s.blocks(Weights::Equal, 12)), vec![6, 6]);
        s.record(&[(0, 9), (9, 12)], &[1.0, 1.0]);
        // Halfway from 6 and 2 runs/s towards 9 and 3: 7.5 and 2.5.
        assert_eq!(lens(&s.blocks(Weights::Measured, 40)), vec![30, 10]);
    }

    #[test]
    fn weights_parse_and_name_the_flag_when_wrong() {
        assert_eq!("measured".parse::<Weights>().unwrap(), Weights::Measured);
        let e = "fast".parse::<Weights>().unwrap_err().to_string();
        assert!(
            e.contains("--mpi-weights") && e.contains("equal or measured"),
            "{e}"
        );
    }
}
