//! The operation count of one instance-step: a counting [`Real`] ([`CountedOps`]) run through
//! the model's own code, apart because it is a number type of its own, not a measurement.

use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use serde::Serialize;

use crate::model::cost::CostAccumulator;
use crate::numerics::error::Result;
use crate::numerics::real::Real;
use crate::scenario::Scenario;
use crate::sim::{rk4_step, sample_cost, SimParams};

/// Operations of the model at the [`Real`] level (every call of the physics code), from a
/// counting [`Real`] ([`CountedOps`]); transcendental calls count once each.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct OpCounts {
    /// Additions.
    pub add: f64,
    /// Subtractions.
    pub sub: f64,
    /// Multiplications.
    pub mul: f64,
    /// Fused multiply-adds (two flops each).
    pub fma: f64,
    /// Divisions.
    pub div: f64,
    /// Negations (a sign flip, not a flop).
    pub neg: f64,
    /// Square roots.
    pub sqrt: f64,
    /// `sin_cos` calls.
    pub sin_cos: f64,
    /// `atan2` calls.
    pub atan2: f64,
    /// `exp` calls.
    pub exp: f64,
    /// `tanh` calls.
    pub tanh: f64,
    /// abs, floor, min, max (not flops).
    pub abs_floor_min_max: f64,
    /// Comparisons (not flops).
    pub compare: f64,
    /// Selects (not flops).
    pub select: f64,
}

/// Flops of one call of the SIMD transcendentals (FMA = 2), counted from `wide` 0.7's
/// `sin_cos`, `atan2` and `exp` and this crate's lane `tanh` (its `exp` included); `[f64, f32]`.
pub const FLOPS_PER_CALL: [(&str, [f64; 2]); 4] = [
    ("sin_cos", [40.0, 26.0]),
    ("atan2", [34.0, 18.0]),
    ("exp", [35.0, 23.0]),
    ("tanh", [52.0, 39.0]),
];

impl OpCounts {
    /// Arithmetic flops (add, sub, mul, div, sqrt: 1 each; fused multiply-add: 2).
    pub fn arithmetic(&self) -> f64 {
        self.add + self.sub + self.mul + 2.0 * self.fma + self.div + self.sqrt
    }

    /// Flops of one instance-step with the transcendentals expanded per [`FLOPS_PER_CALL`];
    /// `f32` picks the single-precision column.
    pub fn flops(&self, f32: bool) -> f64 {
        let col = usize::from(f32);
        let calls = [self.sin_cos, self.atan2, self.exp, self.tanh];
        self.arithmetic()
            + calls
                .iter()
                .zip(FLOPS_PER_CALL)
                .map(|(n, (_, f))| n * f[col])
                .sum::<f64>()
    }

    /// The mean of `a` over `na` steps and `b` over `nb` steps.
    fn mean(a: &OpCounts, na: usize, b: &OpCounts, nb: usize) -> OpCounts {
        let n = (na + nb).max(1) as f64;
        let (na, nb) = (na as f64, nb as f64);
        let m = |x: f64, y: f64| (x * na + y * nb) / n;
        OpCounts {
            add: m(a.add, b.add),
            sub: m(a.sub, b.sub),
            mul: m(a.mul, b.mul),
            fma: m(a.fma, b.fma),
            div: m(a.div, b.div),
            neg: m(a.neg, b.neg),
            sqrt: m(a.sqrt, b.sqrt),
            sin_cos: m(a.sin_cos, b.sin_cos),
            atan2: m(a.atan2, b.atan2),
            exp: m(a.exp, b.exp),
            tanh: m(a.tanh, b.tanh),
            abs_floor_min_max: m(a.abs_floor_min_max, b.abs_floor_min_max),
            compare: m(a.compare, b.compare),
            select: m(a.select, b.select),
        }
    }
}

thread_local! {
    static TALLY: RefCell<OpCounts> = RefCell::new(OpCounts::default());
}

#[inline(always)]
fn tally(f: impl FnOnce(&mut OpCounts)) {
    TALLY.with(|t| f(&mut t.borrow_mut()));
}

/// An `f64` that counts every [`Real`] operation done on it (per thread), to count the
/// operations of the model from its own code.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct CountedOps(pub f64);

/// One more operation of a kind.
fn bump(count: &mut f64) {
    *count += 1.0;
}

macro_rules! tally_binop {
    ($tr:ident, $f:ident, $field:ident, $op:tt) => {
        impl $tr for CountedOps {
            type Output = CountedOps;
            fn $f(self, o: CountedOps) -> CountedOps {
                tally(|c| bump(&mut c.$field));
                CountedOps(self.0 $op o.0)
            }
        }
    };
}
tally_binop!(Add, add, add, +);
tally_binop!(Sub, sub, sub, -);
tally_binop!(Mul, mul, mul, *);
tally_binop!(Div, div, div, /);

impl Neg for CountedOps {
    type Output = CountedOps;
    fn neg(self) -> CountedOps {
        tally(|c| c.neg += 1.0);
        CountedOps(-self.0)
    }
}
impl AddAssign for CountedOps {
    fn add_assign(&mut self, o: CountedOps) {
        *self = *self + o;
    }
}
impl SubAssign for CountedOps {
    fn sub_assign(&mut self, o: CountedOps) {
        *self = *self - o;
    }
}
impl MulAssign for CountedOps {
    fn mul_assign(&mut self, o: CountedOps) {
        *self = *self * o;
    }
}

impl Real for CountedOps {
    type Mask = bool;
    fn from_f64(x: f64) -> Self {
        CountedOps(x)
    }
    fn mul_add(self, a: Self, b: Self) -> Self {
        tally(|c| c.fma += 1.0);
        CountedOps(self.0.mul_add(a.0, b.0))
    }
    fn flip_sign(self) -> Self {
        -self
    }
    fn sqrt(self) -> Self {
        tally(|c| c.sqrt += 1.0);
        CountedOps(self.0.sqrt())
    }
    fn sin_cos(self) -> (Self, Self) {
        tally(|c| c.sin_cos += 1.0);
        let (s, c) = self.0.sin_cos();
        (CountedOps(s), CountedOps(c))
    }
    fn atan2(self, x: Self) -> Self {
        tally(|c| c.atan2 += 1.0);
        CountedOps(self.0.atan2(x.0))
    }
    fn exp(self) -> Self {
        tally(|c| c.exp += 1.0);
        CountedOps(self.0.exp())
    }
    fn tanh(self) -> Self {
        tally(|c| c.tanh += 1.0);
        CountedOps(self.0.tanh())
    }
    fn abs(self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.abs())
    }
    fn floor(self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.floor())
    }
    fn min(self, o: Self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.min(o.0))
    }
    fn max(self, o: Self) -> Self {
        tally(|c| c.abs_floor_min_max += 1.0);
        CountedOps(self.0.max(o.0))
    }
    fn gt(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 > o.0
    }
    fn lt(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 < o.0
    }
    fn ge(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 >= o.0
    }
    fn le(self, o: Self) -> bool {
        tally(|c| c.compare += 1.0);
        self.0 <= o.0
    }
    fn select(mask: bool, a: Self, b: Self) -> Self {
        tally(|c| c.select += 1.0);
        if mask {
            a
        } else {
            b
        }
    }
}

/// The operations of one instance-step of `scenario` (an RK4 step with the controller in every
/// stage, then the cost sample), averaged over a whole run: the cost update does a little more
/// in the last third of the run (its last-third statistics), so the counts of a step before and
/// after 2N/3 are weighted by how many steps fall on each side. The model is branch-free, so the
/// counts do not depend on the state.
pub fn count_instance_step(scenario: &Scenario) -> Result<OpCounts> {
    let p = SimParams::<CountedOps>::new(scenario)?;
    let gains = scenario.spec.controller.baseline_gains.map(CountedOps);
    let leg = &p.legs[0];
    let n = p.steps;
    let count_at = |k: usize| {
        let mut cost = CostAccumulator::new(&p.cost, p.initial.delta, true);
        TALLY.with(|t| *t.borrow_mut() = OpCounts::default());
        let s = rk4_step(&p, leg, &gains, &p.initial, k - 1);
        sample_cost(&p.cost, leg, &s.state, s.controller_within, k, &mut cost);
        TALLY.with(|t| *t.borrow())
    };
    let early_steps = (2 * n) / 3;
    let late_steps = n - early_steps;
    let early = count_at(1);
    let late = count_at(n.max(1));
    Ok(OpCounts::mean(&early, early_steps, &late, late_steps))
}
#[cfg(test)]
mod tests {
    use super::super::timing::scenario;
    use super::*;

    /// Counting through the model: every op kind the model uses shows up, and the flop total
    /// adds the transcendentals' own flops.
    #[test]
    fn op_counts_expand_transcendentals() {
        let c = count_instance_step(&scenario(100.0).unwrap()).unwrap();
        assert!(c.mul > 0.0 && c.sin_cos > 0.0 && c.select > 0.0);
        let extra: f64 = [c.sin_cos, c.atan2, c.exp, c.tanh]
            .iter()
            .zip(FLOPS_PER_CALL)
            .map(|(n, (_, f))| n * f[0])
            .sum();
        assert!((c.flops(false) - c.arithmetic() - extra).abs() < 1e-9);
        assert!(c.flops(true) < c.flops(false));
    }
}
