//! The search box and its repairs (docs/model.md §7): out-of-bounds mutant genes are resampled between
//! the parent's value and the violated bound, then an ordered pair `x_a ≤ x_b` is restored by
//! swapping the two genes.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::rng::uniform;
use crate::numerics::error::{Error, Result};

/// A box `lower ≤ x ≤ upper` (inclusive, per gene) and an optional ordered pair of genes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// Lower bound of each gene.
    pub lower: Vec<f64>,
    /// Upper bound of each gene, > lower.
    pub upper: Vec<f64>,
    /// `Some((a, b))`: every genome must have `x[a] ≤ x[b]`, repaired by swapping. Needs
    /// `lower[a] ≤ lower[b]` and `upper[a] ≤ upper[b]`, so the swap stays inside the box.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ordered: Option<(usize, usize)>,
}

impl Bounds {
    /// A checked box.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>, ordered: Option<(usize, usize)>) -> Result<Self> {
        let b = Bounds {
            lower,
            upper,
            ordered,
        };
        b.validate()?;
        Ok(b)
    }

    /// Number of genes.
    pub fn genes(&self) -> usize {
        self.lower.len()
    }

    /// Checks the box: same lengths, at least one gene, finite, lower < upper, and an ordered
    /// pair whose swap cannot leave the box.
    pub fn validate(&self) -> Result<()> {
        let d = self.lower.len();
        if d == 0 || self.upper.len() != d {
            return Err(Error::Invalid(format!(
                "DE bounds need one lower and one upper value per gene (got {} lower, {} upper)",
                d,
                self.upper.len()
            )));
        }
        for i in 0..d {
            if !self.lower[i].is_finite() {
                return Err(Error::field(
                    format!("bounds.lower[{i}]"),
                    self.lower[i],
                    "a finite number",
                ));
            }
            if !(self.upper[i].is_finite() && self.upper[i] > self.lower[i]) {
                return Err(Error::field(
                    format!("bounds.upper[{i}]"),
                    self.upper[i],
                    format!("a finite number > bounds.lower[{i}] = {}", self.lower[i]),
                ));
            }
        }
        if let Some((a, b)) = self.ordered {
            if a >= d || b >= d || a == b {
                return Err(Error::field(
                    "bounds.ordered",
                    format!("({a}, {b})"),
                    format!("two different gene indices below {d}"),
                ));
            }
            if self.lower[a] > self.lower[b] || self.upper[a] > self.upper[b] {
                return Err(Error::field(
                    "bounds.ordered",
                    format!("({a}, {b})"),
                    format!(
                        "a pair with lower[{a}] <= lower[{b}] and upper[{a}] <= upper[{b}] so the \
                         swap repair stays inside the box (have [{}, {}] and [{}, {}])",
                        self.lower[a], self.upper[a], self.lower[b], self.upper[b]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// True when `x` has one value per gene, lies in the box and satisfies the ordered pair.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.genes()
            && x.iter()
                .zip(self.lower.iter().zip(&self.upper))
                .all(|(v, (lo, hi))| *v >= *lo && *v <= *hi)
            && self.ordered.is_none_or(|(a, b)| x[a] <= x[b])
    }

    /// Checks a user-given genome (a baseline or a warm-start row) named `field` in errors.
    pub fn check_genome(&self, field: &str, x: &[f64]) -> Result<()> {
        if x.len() != self.genes() {
            return Err(Error::field(
                field,
                format!("{} genes", x.len()),
                format!("exactly {} genes", self.genes()),
            ));
        }
        for (j, v) in x.iter().enumerate() {
            let (lo, hi) = (self.lower[j], self.upper[j]);
            if !(*v >= lo && *v <= hi) {
                return Err(Error::field(
                    format!("{field}[{j}]"),
                    v,
                    format!("[{lo}, {hi}] (the DE bounds of gene {j})"),
                ));
            }
        }
        if let Some((a, b)) = self.ordered {
            if x[a] > x[b] {
                return Err(Error::field(
                    format!("{field}[{a}]"),
                    x[a],
                    format!("<= {field}[{b}] = {} (genes {a} <= {b})", x[b]),
                ));
            }
        }
        Ok(())
    }

    /// Resamples every gene of `trial` outside the box uniformly between `parent`'s value and
    /// the violated bound. Bounce-back of this kind keeps the search near the edge the mutant
    /// aimed at without piling members on the bound itself, as clamping would. `parent` must be
    /// inside the box. A NaN gene (only from overflowing differences of huge bounds) counts as
    /// below the lower bound. Draws one uniform per repaired gene, in gene order.
    pub(super) fn resample_outside(&self, trial: &mut [f64], parent: &[f64], rng: &mut ChaCha8Rng) {
        for (j, t) in trial.iter_mut().enumerate() {
            let (lo, hi) = (self.lower[j], self.upper[j]);
            if *t > hi {
                *t = lerp(hi, parent[j], uniform(rng), lo, hi);
            } else if t.is_nan() || *t < lo {
                *t = lerp(lo, parent[j], uniform(rng), lo, hi);
            }
        }
    }

    /// Restores `x[a] ≤ x[b]` by swapping the two genes; inside the box by [`Bounds::validate`].
    pub(super) fn repair_order(&self, x: &mut [f64]) {
        if let Some((a, b)) = self.ordered {
            if x[a] > x[b] {
                x.swap(a, b);
            }
        }
    }

    /// `lower + t (upper − lower)` for t ∈ [0, 1) in gene `j`, kept inside the box against
    /// rounding.
    pub(super) fn at(&self, j: usize, t: f64) -> f64 {
        let (lo, hi) = (self.lower[j], self.upper[j]);
        lerp(lo, hi, t, lo, hi)
    }
}

/// `from + t (to − from)`, clamped to `[lo, hi]` so rounding can never leave the box.
fn lerp(from: f64, to: f64, t: f64, lo: f64, hi: f64) -> f64 {
    (from + t * (to - from)).clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn unit(d: usize, ordered: Option<(usize, usize)>) -> Bounds {
        Bounds::new(vec![0.0; d], vec![1.0; d], ordered).unwrap()
    }

    /// A gene above the box lands between the parent and the upper bound, one below between the
    /// lower bound and the parent; genes inside are untouched and draw nothing.
    #[test]
    fn resampling_lands_between_parent_and_violated_bound() {
        let b = Bounds::new(vec![-1.0, 0.0, 10.0], vec![1.0, 5.0, 20.0], None).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let parent = [0.5, 2.0, 12.0];
            let mut t = [3.0, -7.0, 15.0];
            b.resample_outside(&mut t, &parent, &mut rng);
            assert!((0.5..=1.0).contains(&t[0]), "{t:?}");
            assert!((0.0..=2.0).contains(&t[1]), "{t:?}");
            assert_eq!(t[2], 15.0);
        }
        let mut r1 = ChaCha8Rng::seed_from_u64(1);
        let r2 = r1.clone();
        let mut inside = [0.0, 1.0, 10.0];
        b.resample_outside(&mut inside, &[0.0, 1.0, 10.0], &mut r1);
        assert_eq!(r1.get_word_pos(), r2.get_word_pos());
    }

    /// The resampled value is uniform between parent and bound: its mean is the midpoint.
    #[test]
    fn resampling_is_uniform() {
        let b = unit(1, None);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 20_000;
        let mean = (0..n)
            .map(|_| {
                let mut t = [1.5];
                b.resample_outside(&mut t, &[0.2], &mut rng);
                t[0]
            })
            .sum::<f64>()
            / f64::from(n);
        assert!((mean - 0.6).abs() < 0.01, "mean {mean}");
    }

    #[test]
    fn nan_and_infinite_genes_are_resampled() {
        let b = unit(3, None);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut t = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        b.resample_outside(&mut t, &[0.5, 0.5, 0.5], &mut rng);
        assert!(b.contains(&t), "{t:?}");
    }

    #[test]
    fn order_repair_swaps_only_a_violated_pair() {
        let b = unit(5, Some((3, 1)));
        let mut x = [0.0, 0.2, 0.0, 0.9, 0.0];
        b.repair_order(&mut x);
        assert_eq!(x, [0.0, 0.9, 0.0, 0.2, 0.0]);
        b.repair_order(&mut x);
        assert_eq!(x, [0.0, 0.9, 0.0, 0.2, 0.0]);
        assert!(b.contains(&x));
    }

    /// With lo_a ≤ lo_b and hi_a ≤ hi_b the swap of an in-box pair stays in the box.
    #[test]
    fn swap_stays_inside_a_valid_box() {
        let b = Bounds::new(vec![0.0, 1.0], vec![2.0, 3.0], Some((0, 1))).unwrap();
        let mut x = [1.8, 1.2];
        b.repair_order(&mut x);
        assert!(b.contains(&x), "{x:?}");
    }

    #[test]
    fn bad_boxes_are_refused() {
        assert!(Bounds::new(vec![], vec![], None).is_err());
        assert!(Bounds::new(vec![0.0], vec![1.0, 2.0], None).is_err());
        assert!(Bounds::new(vec![1.0], vec![1.0], None).is_err());
        assert!(Bounds::new(vec![f64::NAN], vec![1.0], None).is_err());
        assert!(Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0], Some((0, 2))).is_err());
        assert!(Bounds::new(vec![0.0, 0.0], vec![1.0, 1.0], Some((1, 1))).is_err());
        let err = Bounds::new(vec![0.0, 0.0], vec![2.0, 1.0], Some((0, 1))).unwrap_err();
        assert!(matches!(err, Error::Field { ref field, .. } if field == "bounds.ordered"));
    }

    #[test]
    fn genome_checks_name_the_field() {
        let b = unit(2, Some((0, 1)));
        let e = b.check_genome("g", &[0.5]).unwrap_err();
        assert!(matches!(e, Error::Field { ref field, .. } if field == "g"));
        let e = b.check_genome("g", &[0.5, 1.5]).unwrap_err();
        assert!(matches!(e, Error::Field { ref field, .. } if field == "g[1]"));
        let e = b.check_genome("g", &[0.7, 0.5]).unwrap_err();
        assert!(matches!(e, Error::Field { ref field, .. } if field == "g[0]"));
        b.check_genome("g", &[0.5, 0.7]).unwrap();
    }
}
