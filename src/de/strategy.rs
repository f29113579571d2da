//! Building one trial vector: (jDE parameter update,) mutation, binomial crossover, bound
//! repair and the ordered-pair swap — all from the frozen old population.

use rand_chacha::ChaCha8Rng;

use super::bounds::Bounds;
use super::rng::{distinct, index, uniform};
use super::settings::Strategy;

/// jDE's τ1: probability that a member's F is redrawn (Brest et al. 2006).
pub const JDE_TAU_F: f64 = 0.1;
/// jDE's τ2: probability that a member's CR is redrawn (Brest et al. 2006).
pub const JDE_TAU_CR: f64 = 0.1;
/// jDE's F_l: smallest F.
pub const JDE_F_MIN: f64 = 0.1;
/// jDE's F_l + F_u: F is redrawn uniformly in [F_l, F_l + F_u) = [0.1, 1.0).
pub const JDE_F_MAX: f64 = 1.0;

/// The old population, read-only while a generation's trials are built.
pub(super) struct Frozen<'a> {
    /// Members, row-major.
    pub x: &'a [f64],
    /// Genes per member.
    pub genes: usize,
    /// Index of the best member (Deb's rules).
    pub best: usize,
    /// jDE's [F, CR] per member (empty for the other strategies).
    pub control: &'a [[f64; 2]],
}

impl Frozen<'_> {
    fn row(&self, k: usize) -> &[f64] {
        &self.x[k * self.genes..(k + 1) * self.genes]
    }

    fn len(&self) -> usize {
        self.x.len() / self.genes
    }
}

/// jDE's update of one member's [F, CR] (Brest et al. 2006, eqs. 8–9): four uniforms, always
/// drawn, so the number of draws does not depend on their values.
fn jde_control(old: [f64; 2], rng: &mut ChaCha8Rng) -> [f64; 2] {
    let (r1, r2, r3, r4) = (uniform(rng), uniform(rng), uniform(rng), uniform(rng));
    let f = if r2 < JDE_TAU_F {
        JDE_F_MIN + r1 * (JDE_F_MAX - JDE_F_MIN)
    } else {
        old[0]
    };
    let cr = if r4 < JDE_TAU_CR { r3 } else { old[1] };
    [f, cr]
}

/// Writes the trial for target `i` into `trial` and returns the [F, CR] it used (jDE keeps
/// them with the member when the trial wins). Draws, in order: jDE's four uniforms, the donor
/// indices (rejection sampling), `j_rand`, one crossover uniform per gene, then one uniform per
/// out-of-bounds gene.
pub(super) fn build_trial(
    strategy: Strategy,
    f_cr: [f64; 2],
    old: &Frozen<'_>,
    i: usize,
    bounds: &Bounds,
    rng: &mut ChaCha8Rng,
    trial: &mut [f64],
) -> [f64; 2] {
    let [f, cr] = match strategy {
        Strategy::Jde => jde_control(old.control[i], rng),
        _ => f_cr,
    };
    let n = old.len();
    let target = old.row(i);
    match strategy {
        Strategy::Rand1Bin | Strategy::Jde => {
            let r1 = distinct(rng, n, &[i]);
            let r2 = distinct(rng, n, &[i, r1]);
            let r3 = distinct(rng, n, &[i, r1, r2]);
            let (a, b, c) = (old.row(r1), old.row(r2), old.row(r3));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = a[j] + f * (b[j] - c[j]);
            }
        }
        Strategy::Best1Bin => {
            let r1 = distinct(rng, n, &[i]);
            let r2 = distinct(rng, n, &[i, r1]);
            let (best, b, c) = (old.row(old.best), old.row(r1), old.row(r2));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = best[j] + f * (b[j] - c[j]);
            }
        }
        Strategy::CurrentToBest1Bin => {
            let r1 = distinct(rng, n, &[i]);
            let r2 = distinct(rng, n, &[i, r1]);
            let (best, b, c) = (old.row(old.best), old.row(r1), old.row(r2));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = target[j] + f * (best[j] - target[j]) + f * (b[j] - c[j]);
            }
        }
    }
    let j_rand = index(rng, old.genes);
    for (j, t) in trial.iter_mut().enumerate() {
        let from_mutant = uniform(rng) < cr || j == j_rand;
        if !from_mutant {
            *t = target[j];
        }
    }
    bounds.resample_outside(trial, target, rng);
    bounds.repair_order(trial);
    [f, cr]
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn population(n: usize, d: usize) -> Vec<f64> {
        (0..n * d).map(|k| (k % 97) as f64 / 97.0).collect()
    }

    /// With CR = 0 the trial differs from its target in exactly the j_rand gene.
    #[test]
    fn crossover_keeps_one_mutant_gene_at_cr_zero() {
        let d = 6;
        let x = population(10, d);
        let old = Frozen {
            x: &x,
            genes: d,
            best: 0,
            control: &[],
        };
        let b = Bounds::new(vec![-10.0; d], vec![10.0; d], None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for i in 0..10 {
            let mut t = vec![0.0; d];
            build_trial(
                Strategy::Rand1Bin,
                [0.5, 0.0],
                &old,
                i,
                &b,
                &mut rng,
                &mut t,
            );
            let changed = t.iter().zip(old.row(i)).filter(|(a, b)| a != b).count();
            assert!(changed <= 1, "{changed} genes changed");
        }
    }

    /// With CR = 1, F = 1 and best/1 the trial is exactly x_best + x_r1 − x_r2 for some
    /// distinct r1, r2 ≠ i.
    #[test]
    fn best1_mutant_is_best_plus_a_difference() {
        let d = 2;
        let x = vec![0.0, 0.0, 1.0, 1.0, 3.0, 5.0, 7.0, 11.0];
        let old = Frozen {
            x: &x,
            genes: d,
            best: 1,
            control: &[],
        };
        let b = Bounds::new(vec![-100.0; d], vec![100.0; d], None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for _ in 0..50 {
            let mut t = vec![0.0; d];
            build_trial(
                Strategy::Best1Bin,
                [1.0, 1.0],
                &old,
                0,
                &b,
                &mut rng,
                &mut t,
            );
            let ok = (1..4).any(|r1| {
                (1..4).any(|r2| {
                    r1 != r2 && (0..d).all(|j| t[j] == x[2 + j] + x[r1 * 2 + j] - x[r2 * 2 + j])
                })
            });
            assert!(ok, "{t:?}");
        }
    }

    /// jDE redraws F with probability 0.1 into [0.1, 1.0) and CR with probability 0.1 into
    /// [0, 1); otherwise both are kept.
    #[test]
    fn jde_control_update_follows_brest() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let n = 20_000;
        let (mut f_new, mut cr_new) = (0, 0);
        for _ in 0..n {
            let [f, cr] = jde_control([0.5, 0.9], &mut rng);
            if f != 0.5 {
                f_new += 1;
                assert!((JDE_F_MIN..JDE_F_MAX).contains(&f));
            }
            if cr != 0.9 {
                cr_new += 1;
                assert!((0.0..1.0).contains(&cr));
            }
        }
        for k in [f_new, cr_new] {
            let p = f64::from(k) / f64::from(n);
            assert!((p - 0.1).abs() < 0.01, "redraw rate {p}");
        }
    }
}
