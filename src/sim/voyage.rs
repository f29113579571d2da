//! A voyage whose sea changes at given times (docs/model.md §8: "when the disturbances change, the
//! parameters adapt"). Each stretch between changes has its own [`SimParams`] (only the
//! disturbance constants differ); one [`Run`] is carried across them, so the ship, the rudder,
//! the controller integrator and the chattering window continue exactly through a change.
//! The change time is uniform across a batch, so switching costs nothing per step.

use crate::model::control::GainVector;
use crate::model::cost::CostSummary;
use crate::numerics::real::{Real, Scalar};
use crate::sim::{Run, SimParams, Sink};

/// The stretches of a voyage: the step each starts at and its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Voyage<T> {
    segments: Vec<(usize, SimParams<T>)>,
}

impl<T: Real> Voyage<T> {
    /// A voyage of stretches in time order: the step each starts at (0 for the first) and
    /// its parameters. Built by the scenario layer (`Voyage::new`).
    pub fn from_segments(segments: Vec<(usize, SimParams<T>)>) -> Self {
        debug_assert!(segments.first().is_some_and(|(start, _)| *start == 0));
        Voyage { segments }
    }

    /// The parameters in force at t = 0 (and everything that does not change).
    pub fn first(&self) -> &SimParams<T> {
        &self.segments[0].1
    }

    /// The stretches in time order: the step each starts at (0 for the first) and its
    /// parameters.
    pub fn segments(&self) -> &[(usize, SimParams<T>)] {
        &self.segments
    }

    /// True when the sea changes along the voyage.
    pub fn changes(&self) -> bool {
        self.segments.len() > 1
    }

    /// The parameters in force for the step starting at `step`, and the step where they end.
    pub fn at(&self, step: usize) -> (&SimParams<T>, usize) {
        let i = self
            .segments
            .iter()
            .rposition(|(start, _)| *start <= step)
            .unwrap_or(0);
        let end = self.segments.get(i + 1).map_or(usize::MAX, |(s, _)| *s);
        (&self.segments[i].1, end)
    }
}

impl<T: Scalar> Voyage<T> {
    /// Advances `run` by up to `max_steps`, switching the sea where the voyage says.
    pub fn advance<S: Sink<T>>(
        &self,
        run: &mut Run<T>,
        gains: &GainVector<T>,
        max_steps: usize,
        sink: &mut S,
    ) {
        let stop = run.step.saturating_add(max_steps);
        loop {
            let (p, end) = self.at(run.step);
            if !run.going(p) || run.step >= stop {
                break;
            }
            run.advance(p, gains, end.min(stop) - run.step, sink);
        }
    }

    /// One controller over the whole voyage.
    pub fn simulate<S: Sink<T>>(&self, gains: &GainVector<T>, sink: &mut S) -> CostSummary {
        let p = self.first();
        let mut run = Run::start(p);
        self.advance(&mut run, gains, usize::MAX, sink);
        run.summary(p)
    }
}
