//! What callers hand in: borrowed, plotters-free views of their runs and histories, so a
//! command can pass its trajectories and DE records as they are and needs no plotting types.

use crate::model::control::Gains;
use crate::sim::Trajectory;

/// One labelled closed-loop run, e.g. `Series { label: "ISMC (baseline)", traj: &baseline }`.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// Legend text.
    pub label: &'a str,
    /// The recorded run.
    pub traj: &'a Trajectory,
}

/// One DE generation of the fitness history.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitnessPoint {
    /// Generation index (0 = the initial population).
    pub generation: usize,
    /// Best cost J in the population after this generation.
    pub best_j: f64,
    /// Mean cost J of the population; NaN when not recorded (it is then not drawn).
    pub mean_j: f64,
}

/// A labelled DE fitness history (one optimiser run).
#[derive(Debug, Clone, Copy)]
pub struct FitnessSeries<'a> {
    /// Legend text (may be empty when there is one run).
    pub label: &'a str,
    /// One point per generation, in order.
    pub points: &'a [FitnessPoint],
}

/// The gains k0..k5 at one abscissa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GainPoint {
    /// Generation (offline tuning) or time t [s] (online re-tuning); see [`GainAxis`].
    pub x: f64,
    /// k0 [1/m], k1 [m/s], k2 [rad/s], k3 [1/s], k4 [1/s²], k5 [s].
    pub gains: Gains,
}

impl GainPoint {
    /// The gains in force at each sample of a run, against time t [s] (for online re-tuning).
    pub fn from_trajectory(traj: &Trajectory) -> Vec<GainPoint> {
        traj.rows
            .iter()
            .map(|r| GainPoint {
                x: r.t,
                gains: r.gains,
            })
            .collect()
    }
}

/// A labelled gain history.
#[derive(Debug, Clone, Copy)]
pub struct GainSeries<'a> {
    /// Legend text.
    pub label: &'a str,
    /// The points, in increasing `x`.
    pub points: &'a [GainPoint],
}

/// What [`GainPoint::x`] measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GainAxis {
    /// DE generation (offline tuning, best individual per generation).
    Generation,
    /// Simulation time t [s] (online re-tuning).
    Time,
}

/// One controller (the figure's subject: the adaptive gains, the robust-tuned gains) against
/// another over the same runs (voyages, seas), run by run, with the paired statistics of the
/// report.
#[derive(Debug, Clone, Copy)]
pub struct PairedRuns<'a> {
    /// The other controller's name (`departure-tuned`, `baseline`, ...).
    pub versus: &'a str,
    /// Its J on each run.
    pub versus_j: &'a [f64],
    /// The subject's J on the same runs, in the same order.
    pub subject_j: &'a [f64],
    /// Mean of subject − other.
    pub mean: f64,
    /// The 95 % bootstrap interval of the mean.
    pub ci95: [f64; 2],
    /// Runs where the subject's J is lower.
    pub wins: usize,
}

/// What a paired figure is about: its file, and the words its title, axes and legend use.
#[derive(Debug, Clone, Copy)]
pub struct PairedAbout<'a> {
    /// The file stem ([`super::VOYAGES`], [`super::ROBUST`]).
    pub stem: &'static str,
    /// The scenario's name, for the title.
    pub scenario: &'a str,
    /// The controller every pair takes (`adaptive`, `robust-tuned`).
    pub subject: &'a str,
    /// What it is compared with, as a group (`fixed`, `other`).
    pub others: &'a str,
    /// What the runs are (`voyages`, `fresh seas`).
    pub runs: &'a str,
}
