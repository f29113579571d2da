//! The figures a command writes into its run folder.

use std::path::Path;

use crate::experiment::tune::TuneResult;
use crate::model::control::Gains;
use crate::numerics::error::Result;
use crate::report::plot::{
    write_fitness, write_gains, write_run_figures, FitnessPoint, FitnessSeries, GainAxis,
    GainPoint, GainSeries, Series,
};
use crate::scenario::Scenario;
use crate::sim::Trajectory;

/// Trajectory, errors and rudder figures of one or more runs of `sc`, overlaid.
pub fn write_runs(dir: &Path, sc: &Scenario, series: &[Series<'_>]) -> Result<()> {
    write_run_figures(
        dir,
        &sc.spec.name,
        &sc.spec.path,
        series,
        sc.spec.steering.max_angle_deg,
    )
}

/// The figures of a tune: fitness per generation (Fig. 4), baseline and tuned runs overlaid
/// (Figs. 5–7), and the best gains per generation (Fig. 8, offline form).
pub fn write_tune_figures(
    dir: &Path,
    sc: &Scenario,
    result: &TuneResult,
    baseline: &Trajectory,
    tuned: &Trajectory,
) -> Result<()> {
    write_runs(
        dir,
        sc,
        &[
            Series {
                label: "ISMC (baseline gains)",
                traj: baseline,
            },
            Series {
                label: "DE-ISMC (tuned gains)",
                traj: tuned,
            },
        ],
    )?;
    let fitness: Vec<FitnessPoint> = result
        .history
        .iter()
        .map(|h| FitnessPoint {
            generation: h.generation,
            best_j: h.best_j,
            mean_j: h.mean_feasible_j.unwrap_or(f64::NAN),
        })
        .collect();
    write_fitness(
        dir,
        &sc.spec.name,
        &[FitnessSeries {
            label: "DE",
            points: &fitness,
        }],
    )?;
    let gains: Vec<GainPoint> = result
        .history
        .iter()
        .map(|h| GainPoint {
            x: h.generation as f64,
            gains: Gains(std::array::from_fn(|i| h.best_genome[i])),
        })
        .collect();
    write_gains(
        dir,
        &sc.spec.name,
        GainAxis::Generation,
        &[GainSeries {
            label: "best gains",
            points: &gains,
        }],
    )
}
