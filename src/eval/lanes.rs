//! Lockstep lanes: `V::LANES` candidates of one scenario (same ship, sea, path and initial
//! state, different gains) integrated together, one SIMD lane per candidate.
//!
//! Every lane runs exactly the scalar model's operations ([`rk4_step`], [`sample_cost`]), only on
//! a vector type, so a lane's result depends on its own gains alone, never on its neighbours or
//! on its position in the chunk. Rules that differ from a scalar run:
//!
//! - **Runaway lanes are masked.** A lane that runs away stops accumulating at that sample (the
//!   cost accumulator's `live` mask, the same rule as the scalar run's early stop) and its state
//!   is frozen from the next step on, so a diverged lane never feeds inf or NaN into the vector
//!   registers. The chunk ends when no lane is alive or the last step is done.
//! - **Polylines: the leg is gathered per lane.** Lanes may be on different legs of a polyline.
//!   While all lanes share a leg the shared leg is used as is; otherwise the leg's numbers are
//!   gathered lane by lane into one vector leg (every polyline leg is a straight line, so the
//!   formula is the same for all lanes; [`LanePath`] refuses a path that mixes kinds). The
//!   switch to the next leg is decided per lane, between steps, by the scalar [`next_leg`] on
//!   the lane's own along-track distance.

use rayon::prelude::*;

use crate::eval::GENES;
use crate::model::control::GainVector;
use crate::model::cost::{CostAccumulator, CostSummary};
use crate::model::path::{next_leg, Leg};
use crate::numerics::error::Result;
use crate::numerics::real::{Lanes, Mask, Real, Scalar};
use crate::sim::voyage::Voyage;
use crate::sim::{rk4_step, sample_cost, Run, SimParams, State};

/// The widest lane count a [`LaneRun`] supports (two interleaved `f32x8`).
pub const MAX_LANES: usize = 16;

/// A lockstep run of `V::LANES` candidates.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneRun<V: Lanes> {
    /// Ship, rudder and integrator state, one lane per candidate.
    pub state: State<V>,
    /// Active path leg of each lane (the first `V::LANES` entries are used).
    pub legs: [usize; MAX_LANES],
    /// Steps done (the same for all lanes: they step in lockstep).
    pub step: usize,
    /// Cost accumulated so far, one lane per candidate.
    pub cost: CostAccumulator<V>,
    /// As [`Run::bumpless_k2`]: each lane's integrator is rescaled to its own k2 at the start.
    pub bumpless_k2: Option<V>,
}

impl<V: Lanes> LaneRun<V> {
    /// All lanes at t = 0.
    pub fn start(p: &SimParams<V>) -> Self {
        const { assert!(V::LANES <= MAX_LANES, "more lanes than a LaneRun holds") };
        LaneRun {
            state: p.initial,
            legs: [0; MAX_LANES],
            step: 0,
            cost: CostAccumulator::new(&p.cost, p.initial.delta, V::mask_from_fn(|_| true)),
            bumpless_k2: None,
        }
    }

    /// Every lane at the scalar run `run` (a snapshot each candidate continues): its state,
    /// leg, step and cost, exactly.
    pub fn splat(run: &Run<V::Elem>) -> Self {
        const { assert!(V::LANES <= MAX_LANES, "more lanes than a LaneRun holds") };
        let s = &run.state;
        let v = |x: V::Elem| V::from_fn(|_| x);
        LaneRun {
            state: State {
                x: v(s.x),
                y: v(s.y),
                psi: v(s.psi),
                u: v(s.u),
                v: v(s.v),
                r: v(s.r),
                delta: v(s.delta),
                integ: v(s.integ),
            },
            legs: [run.leg; MAX_LANES],
            step: run.step,
            cost: run.cost.splat(),
            bumpless_k2: run.bumpless_k2.map(v),
        }
    }

    /// True while some lane is alive and steps are left.
    pub fn going(&self, p: &SimParams<V>) -> bool {
        self.step < p.steps && self.cost.alive.any()
    }

    /// Runs every lane to the end of the scenario, or until no lane is alive. `path` holds the
    /// path legs in the lane precision (`p.legs` lane by lane), for the per-lane gather and leg
    /// switch.
    pub fn finish(
        &mut self,
        p: &SimParams<V>,
        path: &LanePath<'_, V::Elem>,
        gains: &GainVector<V>,
    ) {
        self.advance(p, path, gains, usize::MAX);
    }

    /// Advances up to `max_steps` steps (fewer at the end, or when no lane is alive).
    pub fn advance(
        &mut self,
        p: &SimParams<V>,
        path: &LanePath<'_, V::Elem>,
        gains: &GainVector<V>,
        max_steps: usize,
    ) {
        let single_leg = p.legs.len() == 1;
        let end = self.step.saturating_add(max_steps).min(p.steps);
        while self.step < end && self.cost.alive.any() {
            let gathered;
            let leg = if single_leg {
                &p.legs[0]
            } else if let Some(shared) = self.shared_leg() {
                &p.legs[shared]
            } else {
                gathered = gather_leg::<V>(path, &self.legs);
                &gathered
            };
            let alive = self.cost.alive;
            let stepped = rk4_step(p, leg, gains, &self.state, self.step);
            // A lane that ran away keeps the state it ran away with (the scalar run stops
            // there), so it stays finite while its neighbours go on.
            self.state = select_state(alive, &stepped.state, &self.state);
            self.step += 1;
            let within = stepped.controller_within;
            let e = sample_cost(&p.cost, leg, &self.state, within, self.step, &mut self.cost);
            if !single_leg {
                for (lane, active) in self.legs.iter_mut().take(V::LANES).enumerate() {
                    *active = next_leg(path.legs, *active, e.along.lane(lane));
                }
            }
        }
    }

    fn shared_leg(&self) -> Option<usize> {
        let first = self.legs[0];
        self.legs[..V::LANES]
            .iter()
            .all(|&l| l == first)
            .then_some(first)
    }
}

/// Steps a chunk runs between two looks at a stop request ([`crate::numerics::cancel`]): about
/// a millisecond of work, so a batch is abandoned promptly and the look costs nothing.
const STEPS_BETWEEN_STOP_CHECKS: usize = 1024;

/// Scores `genomes` (rows × 6, row-major) into `out` in chunks of `V::LANES` consecutive rows,
/// on the current rayon pool. Chunks depend only on row indices; the last one is padded by
/// repeating the batch's last row and the padding lanes are dropped. Fails with
/// [`crate::Error::Cancelled`] (and `out` is not to be used) when a stop request abandons it.
pub fn evaluate_chunks<V: Lanes>(
    p: &SimParams<V>,
    path: &LanePath<'_, V::Elem>,
    genomes: &[f64],
    out: &mut [CostSummary],
) -> Result<()> {
    evaluate_segments(
        &LaneRun::start(p),
        p,
        |_| (p, usize::MAX),
        path,
        genomes,
        out,
    )
}

/// [`evaluate_chunks`] with every candidate continuing `start` (a snapshot splatted into the
/// lanes, [`LaneRun::splat`]) under `p` until its last step: a receding horizon in lockstep.
pub fn evaluate_chunks_from<V: Lanes>(
    start: &LaneRun<V>,
    p: &SimParams<V>,
    path: &LanePath<'_, V::Elem>,
    genomes: &[f64],
    out: &mut [CostSummary],
) -> Result<()> {
    evaluate_segments(start, p, |_| (p, usize::MAX), path, genomes, out)
}

/// [`evaluate_chunks`] over a voyage whose sea changes: every chunk switches to the next
/// stretch's parameters at the same step (the change time is the same for all lanes), carrying
/// the lanes' state and cost across as the scalar [`Voyage::advance`] does.
pub fn evaluate_voyage_chunks<V: Lanes>(
    voyage: &Voyage<V>,
    path: &LanePath<'_, V::Elem>,
    genomes: &[f64],
    out: &mut [CostSummary],
) -> Result<()> {
    let first = voyage.first();
    evaluate_segments(
        &LaneRun::start(first),
        first,
        |step| voyage.at(step),
        path,
        genomes,
        out,
    )
}

/// The chunk loop: every chunk starts at `start`; `at(step)` gives the parameters in force from
/// `step` and the step where they end; the cost is summarised with the first stretch's constants
/// (they never change).
fn evaluate_segments<'p, V: Lanes>(
    start: &LaneRun<V>,
    first: &'p SimParams<V>,
    at: impl Fn(usize) -> (&'p SimParams<V>, usize) + Sync,
    path: &LanePath<'_, V::Elem>,
    genomes: &[f64],
    out: &mut [CostSummary],
) -> Result<()> {
    let rows = out.len().min(genomes.len() / GENES);
    if rows == 0 {
        return Ok(());
    }
    let row = |i: usize| -> [f64; GENES] {
        std::array::from_fn(|g| genomes[GENES * i.min(rows - 1) + g])
    };
    let c = &first.cost;
    let (steps, runaway, dt) = (c.steps, c.runaway_track.lane(0).to_f64(), c.dt);
    out[..rows]
        .par_chunks_mut(V::LANES)
        .enumerate()
        .try_for_each(|(chunk, slots)| {
            let gains = lane_gains::<V>(|l| row(chunk * V::LANES + l));
            let mut run = start.clone();
            if let Some(k) = run.bumpless_k2.take() {
                run.state.integ *= k / gains[2];
            }
            loop {
                let (p, end) = at(run.step);
                if !run.going(p) {
                    break;
                }
                crate::numerics::cancel::check()?;
                let block = end.saturating_sub(run.step).min(STEPS_BETWEEN_STOP_CHECKS);
                run.advance(p, path, &gains, block);
            }
            for (l, slot) in slots.iter_mut().enumerate() {
                *slot = run.cost.lane_totals(l).summary(steps, runaway, dt);
            }
            Ok(())
        })
}

/// Per-lane gains: lane `l` of gene `g` is `rows[l][g]`, converted to the lane precision.
pub fn lane_gains<V: Lanes>(rows: impl Fn(usize) -> [f64; 6]) -> GainVector<V> {
    let rows: Vec<[f64; 6]> = (0..V::LANES).map(rows).collect();
    std::array::from_fn(|g| V::from_fn(|l| <V::Elem as Real>::from_f64(rows[l][g])))
}

/// Lane `l` takes `a` where the mask is set, `b` elsewhere, field by field.
#[inline(always)]
fn select_state<V: Real>(mask: V::Mask, a: &State<V>, b: &State<V>) -> State<V> {
    let s = |x: V, y: V| V::select(mask, x, y);
    State {
        x: s(a.x, b.x),
        y: s(a.y, b.y),
        psi: s(a.psi, b.psi),
        u: s(a.u, b.u),
        v: s(a.v, b.v),
        r: s(a.r, b.r),
        delta: s(a.delta, b.delta),
        integ: s(a.integ, b.integ),
    }
}

/// The legs of a path that lockstep lanes can follow: one leg, or legs all of one kind (a
/// polyline's straight lines), so a leg gathered lane by lane is still one formula.
#[derive(Debug, Clone, Copy)]
pub struct LanePath<'a, E> {
    legs: &'a [Leg<E>],
}

impl<'a, E: Copy> LanePath<'a, E> {
    /// `None` for a path that mixes lines and arcs (no built-in scenario does; the CPU evaluator
    /// then uses the scalar path).
    pub fn new(legs: &'a [Leg<E>]) -> Option<Self> {
        let is_line = |l: &Leg<E>| matches!(l, Leg::Line { .. });
        let uniform = legs.iter().all(is_line) || !legs.iter().any(is_line);
        (!legs.is_empty() && uniform).then_some(LanePath { legs })
    }

    /// The legs.
    pub fn legs(&self) -> &'a [Leg<E>] {
        self.legs
    }
}

/// The five numbers of a leg: origin, tangent and length of a line; centre, radius, turn sign
/// and curvature of an arc.
fn leg_numbers<E: Copy>(leg: &Leg<E>) -> [E; 5] {
    match *leg {
        Leg::Line {
            origin,
            tangent,
            length,
        } => [origin[0], origin[1], tangent[0], tangent[1], length],
        Leg::Arc {
            center,
            radius,
            turn_sign,
            curvature,
        } => [center[0], center[1], radius, turn_sign, curvature],
    }
}

/// One vector leg whose lane `l` is `legs[active[l]]` (all legs are of one kind: [`LanePath`]).
fn gather_leg<V: Lanes>(path: &LanePath<'_, V::Elem>, active: &[usize; MAX_LANES]) -> Leg<V> {
    // Read in place (no per-step allocation): five copies of a leg's numbers per lane.
    let n: [V; 5] = std::array::from_fn(|i| V::from_fn(|l| leg_numbers(&path.legs[active[l]])[i]));
    match path.legs[active[0]] {
        Leg::Line { .. } => Leg::Line {
            origin: [n[0], n[1]],
            tangent: [n[2], n[3]],
            length: n[4],
        },
        Leg::Arc { .. } => Leg::Arc {
            center: [n[0], n[1]],
            radius: n[2],
            turn_sign: n[3],
            curvature: n[4],
        },
    }
}
