//! Deb's feasibility rules (Deb 2000, §3; docs/model.md §6): a feasible candidate beats an infeasible
//! one; of two infeasible ones the smaller violation wins; of two feasible ones the smaller J.
//! J of an infeasible run is never compared: a run that stopped early has a small partial J.

use super::Score;

/// True when `a` is strictly better than `b`.
pub fn deb_better<S: Score>(a: &S, b: &S) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.j() < b.j(),
        (false, false) => a.violation() < b.violation(),
    }
}

/// DE's selection: true when the trial replaces its parent, i.e. it is at least as good.
/// Ties go to the trial (docs/model.md §6: J(trial) ≤ J(parent)), which lets the population drift across
/// plateaus instead of freezing on them.
pub fn deb_replaces<S: Score>(trial: &S, parent: &S) -> bool {
    !deb_better(parent, trial)
}

/// One pass over the members' scores: the best member (the lowest index among equals, so ties
/// depend on nothing but the population) and the sum and count of feasible J, in index order.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Tally {
    pub(super) best: usize,
    pub(super) feasible: usize,
    pub(super) feasible_j_sum: f64,
}

impl Tally {
    /// Counts member `i`; members must be added in index order from 0.
    #[inline]
    pub(super) fn add<S: Score>(&mut self, i: usize, costs: &[S]) {
        let c = &costs[i];
        if deb_better(c, &costs[self.best]) {
            self.best = i;
        }
        if c.feasible() {
            self.feasible += 1;
            self.feasible_j_sum += c.j();
        }
    }

    /// The tally of all of `costs`.
    pub(super) fn of<S: Score>(costs: &[S]) -> Self {
        let mut t = Tally::default();
        for i in 0..costs.len() {
            t.add(i, costs);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cost(j: f64, feasible: bool, violation: f64) -> crate::de::Fitness {
        crate::de::Fitness {
            j,
            feasible,
            violation,
        }
    }

    #[test]
    fn feasible_beats_infeasible_whatever_the_j() {
        let good = cost(100.0, true, 0.0);
        let cheap_but_broken = cost(0.001, false, 0.5);
        assert!(deb_better(&good, &cheap_but_broken));
        assert!(!deb_better(&cheap_but_broken, &good));
        assert!(deb_replaces(&good, &cheap_but_broken));
        assert!(!deb_replaces(&cheap_but_broken, &good));
    }

    #[test]
    fn infeasible_pairs_compare_violation_not_j() {
        let a = cost(5.0, false, 1.0);
        let b = cost(0.1, false, 2.0);
        assert!(deb_better(&a, &b));
        assert!(deb_replaces(&a, &b));
        assert!(!deb_replaces(&b, &a));
    }

    /// J(trial) ≤ J(parent) replaces: the paper's "f = 1/J" reading would invert this.
    #[test]
    fn feasible_pairs_compare_j_and_ties_go_to_the_trial() {
        let low = cost(1.0, true, 0.0);
        let high = cost(2.0, true, 0.0);
        assert!(deb_replaces(&low, &high));
        assert!(!deb_replaces(&high, &low));
        assert!(deb_replaces(&low, &low));
        assert!(!deb_better(&low, &low));
    }

    #[test]
    fn best_index_takes_the_first_of_equals() {
        let c = [
            cost(0.0, false, 3.0),
            cost(2.0, true, 0.0),
            cost(1.0, true, 0.0),
            cost(1.0, true, 0.0),
        ];
        let t = Tally::of(&c);
        assert_eq!((t.best, t.feasible, t.feasible_j_sum), (2, 3, 4.0));
        assert_eq!(Tally::of(&c[..1]).best, 0);
    }
}
