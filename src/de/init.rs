//! Sampling of the initial population: uniform, Latin hypercube (McKay, Beckman & Conover 1979)
//! and Sobol (Sobol' 1967; direction numbers of Joe & Kuo 2008, `new-joe-kuo-6.21201`) with a
//! random digital shift (each coordinate's 32 bits XORed with a random word per dimension,
//! which keeps the digital-net structure and makes the points depend on the seed).

use rand::RngCore;
use rand_chacha::ChaCha8Rng;

use super::bounds::Bounds;
use super::rng::{index, uniform};
use super::settings::Init;

/// Most genes the built-in Sobol table covers.
pub const SOBOL_MAX_GENES: usize = 16;

/// Bits of every Sobol coordinate.
const SOBOL_BITS: usize = 32;

/// Joe & Kuo (2008) dimensions 2..=16: (degree s, coefficients a, initial m_1..m_s).
/// Dimension 1 is van der Corput's (all m_k = 1).
const JOE_KUO: [(u32, u32, &[u32]); SOBOL_MAX_GENES - 1] = [
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
    (5, 11, &[1, 1, 5, 1, 1]),
    (5, 13, &[1, 1, 1, 3, 11]),
    (5, 14, &[1, 3, 5, 5, 31]),
    (6, 1, &[1, 3, 3, 9, 7, 49]),
    (6, 13, &[1, 1, 1, 15, 21, 21]),
    (6, 16, &[1, 3, 1, 13, 27, 49]),
];

/// Appends `rows` sampled genomes to the flat `out`, each with its ordered pair repaired.
/// The draws, in order: random, one uniform per gene row by row; lhs, per gene a Fisher–Yates
/// shuffle of the strata then one jitter per row; sobol, one 32-bit word per gene for the shift.
/// Sobol beyond [`SOBOL_MAX_GENES`] genes is refused earlier, by the optimiser.
pub(super) fn sample(
    init: Init,
    bounds: &Bounds,
    rows: usize,
    rng: &mut ChaCha8Rng,
    out: &mut Vec<f64>,
) {
    let d = bounds.genes();
    let start = out.len();
    out.resize(start + rows * d, 0.0);
    let block = &mut out[start..];
    match init {
        Init::Random => {
            for row in block.chunks_exact_mut(d) {
                for (j, g) in row.iter_mut().enumerate() {
                    *g = bounds.at(j, uniform(rng));
                }
            }
        }
        Init::Lhs => {
            let mut strata: Vec<usize> = Vec::with_capacity(rows);
            for j in 0..d {
                strata.clear();
                strata.extend(0..rows);
                for k in (1..rows).rev() {
                    strata.swap(k, index(rng, k + 1));
                }
                let n = rows as f64;
                for (row, &s) in block.chunks_exact_mut(d).zip(&strata) {
                    row[j] = bounds.at(j, (s as f64 + uniform(rng)) / n);
                }
            }
        }
        Init::Sobol => {
            let directions = sobol_directions(d);
            let shifts: Vec<u32> = (0..d).map(|_| rng.next_u32()).collect();
            for (k, row) in block.chunks_exact_mut(d).enumerate() {
                for (j, g) in row.iter_mut().enumerate() {
                    let x = sobol_point(&directions[j], k as u64) ^ shifts[j];
                    *g = bounds.at(j, f64::from(x) / 4_294_967_296.0);
                }
            }
        }
    }
    for row in block.chunks_exact_mut(d) {
        bounds.repair_order(row);
    }
}

/// Direction numbers v_{j,1..32} (as 32-bit integers) of the first `d` ≤ 16 dimensions.
fn sobol_directions(d: usize) -> Vec<[u32; SOBOL_BITS]> {
    let mut all = Vec::with_capacity(d);
    let mut first = [0u32; SOBOL_BITS];
    for (k, v) in first.iter_mut().enumerate() {
        *v = 1 << (SOBOL_BITS - 1 - k);
    }
    all.push(first);
    for &(s, a, m) in JOE_KUO.iter().take(d.saturating_sub(1)) {
        let s = s as usize;
        let mut v = [0u32; SOBOL_BITS];
        for k in 0..s {
            v[k] = m[k] << (SOBOL_BITS - 1 - k);
        }
        // v_k = v_{k−s} ⊕ (v_{k−s} >> s) ⊕ Σ_{l<s} a_l v_{k−l}, the recurrence of the primitive
        // polynomial x^s + a_1 x^{s−1} + … + a_{s−1} x + 1 (Bratley & Fox 1988).
        for k in s..SOBOL_BITS {
            let mut x = v[k - s] ^ (v[k - s] >> s);
            for l in 1..s {
                if (a >> (s - 1 - l)) & 1 == 1 {
                    x ^= v[k - l];
                }
            }
            v[k] = x;
        }
        all.push(v);
    }
    all
}

/// The k-th point (natural order, k < 2³²) of one Sobol coordinate: the XOR of the direction
/// numbers of k's set bits.
fn sobol_point(v: &[u32; SOBOL_BITS], k: u64) -> u32 {
    v.iter()
        .enumerate()
        .filter(|(b, _)| (k >> b) & 1 == 1)
        .fold(0, |x, (_, vb)| x ^ vb)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    /// The unscrambled 3-D Sobol points in Gray-code order (as printed by Joe & Kuo's generator
    /// and SciPy's `Sobol(3, scramble=False)`): point i of that order is natural point i ⊕ i/2.
    #[test]
    fn sobol_matches_published_points() {
        let want = [
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.5],
            [0.75, 0.25, 0.25],
            [0.25, 0.75, 0.75],
            [0.375, 0.375, 0.625],
            [0.875, 0.875, 0.125],
            [0.625, 0.125, 0.875],
            [0.125, 0.625, 0.375],
        ];
        let v = sobol_directions(3);
        for (i, w) in want.iter().enumerate() {
            let k = (i ^ (i >> 1)) as u64;
            for j in 0..3 {
                let got = f64::from(sobol_point(&v[j], k)) / 4_294_967_296.0;
                assert_eq!(got, w[j], "point {i} dim {j}");
            }
        }
    }

    /// Every direction number m_k = v_k / 2^(32−k) is odd and below 2^k, which is what makes
    /// each coordinate of the first 2^m points hit every interval [l/2^m, (l+1)/2^m) once.
    #[test]
    fn sobol_directions_are_valid() {
        for (j, v) in sobol_directions(SOBOL_MAX_GENES).iter().enumerate() {
            for (k, vk) in v.iter().enumerate() {
                let m = vk >> (SOBOL_BITS - 1 - k);
                assert_eq!(m & 1, 1, "dim {j} m_{k}");
                assert_eq!(
                    vk & ((1u32 << (SOBOL_BITS - 1 - k)) - 1),
                    0,
                    "dim {j} v_{k}"
                );
            }
        }
    }

    #[expect(
        clippy::cast_possible_truncation,
        reason = "a stratum index of a value in [0, 1)"
    )]
    fn strata_hit_once(points: &[f64], d: usize, n: usize) -> bool {
        (0..d).all(|j| {
            let mut hit = vec![false; n];
            for row in points.chunks_exact(d) {
                let s = ((row[j] * n as f64).floor() as usize).min(n - 1);
                if hit[s] {
                    return false;
                }
                hit[s] = true;
            }
            true
        })
    }

    #[test]
    fn lhs_and_shifted_sobol_fill_every_stratum_once() {
        let d = SOBOL_MAX_GENES;
        let b = Bounds::new(vec![0.0; d], vec![1.0; d], None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (init, n) in [(Init::Lhs, 37), (Init::Sobol, 64)] {
            let mut x = Vec::new();
            sample(init, &b, n, &mut rng, &mut x);
            assert_eq!(x.len(), n * d);
            assert!(strata_hit_once(&x, d, n), "{init}");
        }
        let mut x = Vec::new();
        sample(Init::Random, &b, 64, &mut rng, &mut x);
        assert!(!strata_hit_once(&x, d, 64));
    }

    #[test]
    fn samples_lie_in_the_box_with_the_pair_ordered() {
        let b = Bounds::new(vec![-3.0, 0.0, 1.0], vec![-1.0, 2.0, 5.0], Some((1, 2))).unwrap();
        for init in Init::ALL {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut x = vec![9.0; 3];
            sample(init, &b, 50, &mut rng, &mut x);
            assert_eq!(&x[..3], &[9.0; 3], "rows already there are kept");
            for row in x[3..].chunks_exact(3) {
                assert!(b.contains(row), "{init}: {row:?}");
            }
        }
    }
}
