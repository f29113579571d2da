//! The optimiser's draws from its ChaCha8 stream, written out here rather than taken from
//! `rand`'s distributions so the sequence of draws (and so every result) is fixed by this file
//! alone, whatever `rand` version a build resolves.

use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::numerics::error::{Error, Result};

/// A uniform f64 in [0, 1) from the top 53 bits of one 64-bit word.
#[inline]
pub(super) fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    (rng.next_u64() >> 11) as f64 * SCALE
}

/// A uniform index in `0..n` (n ≥ 1), unbiased: Lemire's multiply-and-reject (ACM TOMACS
/// 2019), one 64-bit word per try, retried with probability < n / 2⁶⁴.
#[inline]
pub(super) fn index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    let n = n as u64;
    loop {
        let m = u128::from(rng.next_u64()) * u128::from(n);
        #[expect(
            clippy::cast_possible_truncation,
            reason = "the low and high halves of a 128-bit product; the high half is < n"
        )]
        let (low, high) = (m as u64, (m >> 64) as usize);
        // Reject the 2⁶⁴ mod n lowest products, which would favour small indices.
        if low >= n || low >= n.wrapping_neg() % n {
            return high;
        }
    }
}

/// A uniform index in `0..n` that is none of `exclude`, by rejection: O(1) expected draws
/// while `exclude.len()` is small against n (at n = 4 with three excluded: 4 tries), and the
/// population is never shuffled, so the cost per candidate does not grow with n.
#[inline]
pub(super) fn distinct(rng: &mut ChaCha8Rng, n: usize, exclude: &[usize]) -> usize {
    loop {
        let r = index(rng, n);
        if !exclude.contains(&r) {
            return r;
        }
    }
}

/// Where a ChaCha8 stream stands: enough to continue it exactly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 32-byte key, as 64 hex digits.
    pub seed: String,
    /// The stream number.
    pub stream: u64,
    /// 32-bit words consumed so far.
    pub word_pos: u128,
}

impl RngState {
    /// The state of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let seed = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        RngState {
            seed,
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    /// A generator at this state.
    pub fn restore(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        let bad = || {
            Error::Invalid(format!(
                "checkpoint RNG seed `{}` is not 64 hex digits",
                self.seed
            ))
        };
        if self.seed.len() != 64 || !self.seed.is_ascii() {
            return Err(bad());
        }
        let mut key = [0u8; 32];
        for (k, pair) in key.iter_mut().zip(self.seed.as_bytes().chunks_exact(2)) {
            let text = std::str::from_utf8(pair).map_err(|_| bad())?;
            *k = u8::from_str_radix(text, 16).map_err(|_| bad())?;
        }
        let mut rng = ChaCha8Rng::from_seed(key);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        Ok(rng)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    #[test]
    fn uniform_is_in_unit_interval() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..10_000 {
            let u = uniform(&mut rng);
            assert!((0.0..1.0).contains(&u));
        }
    }

    /// Each of 7 indices comes up 1/7 of the time (±5 σ of a binomial count).
    #[test]
    fn index_is_uniform() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let n = 7;
        let draws = 70_000;
        let mut counts = [0u32; 7];
        for _ in 0..draws {
            counts[index(&mut rng, n)] += 1;
        }
        let expect = f64::from(draws) / 7.0;
        let sigma = (expect * (1.0 - 1.0 / 7.0)).sqrt();
        for c in counts {
            assert!((f64::from(c) - expect).abs() < 5.0 * sigma, "{counts:?}");
        }
        assert_eq!(index(&mut rng, 1), 0);
    }

    #[test]
    fn distinct_avoids_the_excluded() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let r = distinct(&mut rng, 4, &[0, 2, 3]);
            assert_eq!(r, 1);
        }
    }

    #[test]
    fn state_round_trips_mid_stream() {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        rng.set_stream(5);
        for _ in 0..13 {
            rng.next_u32();
        }
        let mut back = RngState::of(&rng).restore().unwrap();
        for _ in 0..100 {
            assert_eq!(rng.next_u64(), back.next_u64());
        }
        let bad = RngState {
            seed: "zz".repeat(32),
            stream: 0,
            word_pos: 0,
        };
        assert!(bad.restore().is_err());
    }
}
