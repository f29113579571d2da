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

/// Candidates whose donors are drawn together before their trials are built (see
/// [`build_trials`]): 32 × 3 donor rows stay well inside L1.
const BLOCK: usize = 32;

/// What is drawn for one candidate before its trial is built.
#[derive(Debug, Clone, Copy)]
struct Draw {
    f: f64,
    cr: f64,
    donors: [usize; 3],
}

/// jDE's parameter update (jDE only) and the donors of target `i`, by rejection sampling.
fn draw(
    strategy: Strategy,
    f_cr: [f64; 2],
    old: &Frozen<'_>,
    i: usize,
    rng: &mut ChaCha8Rng,
) -> Draw {
    let [f, cr] = match strategy {
        Strategy::Jde => jde_control(old.control[i], rng),
        _ => f_cr,
    };
    let n = old.len();
    let r1 = distinct(rng, n, &[i]);
    let r2 = distinct(rng, n, &[i, r1]);
    let r3 = if strategy.donors() == 3 {
        distinct(rng, n, &[i, r1, r2])
    } else {
        r2
    };
    Draw {
        f,
        cr,
        donors: [r1, r2, r3],
    }
}

/// Mutation, binomial crossover and repairs of target `i` from its drawn donors.
fn build(
    strategy: Strategy,
    dr: &Draw,
    old: &Frozen<'_>,
    i: usize,
    bounds: &Bounds,
    rng: &mut ChaCha8Rng,
    trial: &mut [f64],
) {
    let f = dr.f;
    let target = old.row(i);
    let [r1, r2, r3] = dr.donors;
    match strategy {
        Strategy::Rand1Bin | Strategy::Jde => {
            let (a, b, c) = (old.row(r1), old.row(r2), old.row(r3));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = a[j] + f * (b[j] - c[j]);
            }
        }
        Strategy::Best1Bin => {
            let (best, b, c) = (old.row(old.best), old.row(r1), old.row(r2));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = best[j] + f * (b[j] - c[j]);
            }
        }
        Strategy::CurrentToBest1Bin => {
            let (best, b, c) = (old.row(old.best), old.row(r1), old.row(r2));
            for (j, t) in trial.iter_mut().enumerate() {
                *t = target[j] + f * (best[j] - target[j]) + f * (b[j] - c[j]);
            }
        }
    }
    let j_rand = index(rng, old.genes);
    for (j, t) in trial.iter_mut().enumerate() {
        let from_mutant = uniform(rng) < dr.cr || j == j_rand;
        if !from_mutant {
            *t = target[j];
        }
    }
    bounds.resample_outside(trial, target, rng);
    bounds.repair_order(trial);
}

/// Builds every trial (row-major into `trials`) from the frozen population and, for jDE,
/// records the [F, CR] each used in `used` (jDE keeps them with the member when the trial
/// wins; `used` is empty for the other strategies).
///
/// Candidates go in blocks of [`BLOCK`]. For each block, first every candidate's draws in
/// index order — jDE's four uniforms, then its donors — and then every candidate's trial in
/// index order — `j_rand`, one crossover uniform per gene, one uniform per out-of-bounds gene.
/// Drawing a block's donors first lets their rows be fetched from memory all at once, which
/// keeps the cost per candidate flat once the population outgrows the caches.
pub(super) fn build_trials(
    strategy: Strategy,
    f_cr: [f64; 2],
    old: &Frozen<'_>,
    bounds: &Bounds,
    rng: &mut ChaCha8Rng,
    trials: &mut [f64],
    used: &mut [[f64; 2]],
) {
    let d = old.genes;
    let mut draws = [Draw {
        f: 0.0,
        cr: 0.0,
        donors: [0; 3],
    }; BLOCK];
    for (b, block) in trials.chunks_mut(BLOCK * d).enumerate() {
        let first = b * BLOCK;
        let rows = block.len() / d;
        // Touching each donor row's first and last gene issues the loads early and
        // independently of one another; the sum only keeps them from being optimised away.
        let mut touch = 0.0;
        for (k, slot) in draws.iter_mut().take(rows).enumerate() {
            *slot = draw(strategy, f_cr, old, first + k, rng);
            for r in slot.donors {
                touch += old.x[r * d] + old.x[r * d + d - 1];
            }
        }
        std::hint::black_box(touch);
        for (k, trial) in block.chunks_exact_mut(d).enumerate() {
            let i = first + k;
            build(strategy, &draws[k], old, i, bounds, rng, trial);
            if let Some(u) = used.get_mut(i) {
                *u = [draws[k].f, draws[k].cr];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn population(n: usize, d: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(123);
        (0..n * d).map(|_| uniform(&mut rng)).collect()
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
        let mut t = vec![0.0; 10 * d];
        build_trials(
            Strategy::Rand1Bin,
            [0.5, 0.0],
            &old,
            &b,
            &mut rng,
            &mut t,
            &mut [],
        );
        for (i, trial) in t.chunks_exact(d).enumerate() {
            let changed = trial.iter().zip(old.row(i)).filter(|(a, b)| a != b).count();
            assert_eq!(changed, 1, "member {i}");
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
            let mut all = vec![0.0; 4 * d];
            build_trials(
                Strategy::Best1Bin,
                [1.0, 1.0],
                &old,
                &b,
                &mut rng,
                &mut all,
                &mut [],
            );
            let t = &all[..d];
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
