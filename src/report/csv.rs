//! Every CSV file a run folder holds, written through the `csv` crate: the time series of a
//! closed-loop run (`trajectory.csv`), of a manoeuvre, the DE history (`history.csv`) and the
//! gains of every re-tune (`gains.csv`). Numbers are formatted here, column by column, with the
//! precisions the files have always had, so their digits stay comparable across versions.

use std::path::Path;

use crate::de::GenerationStats;
use crate::experiment::adapt::RetuneRecord;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::sim::maneuver::ManeuverSeries;
use crate::sim::{Trajectory, TrajectoryRow};

/// Columns of `trajectory.csv`: time, position, heading, velocities, rudder, path errors,
/// sliding surfaces, chattering and the gains in force.
pub const TRAJECTORY_HEADER: [&str; 21] = [
    "t_s",
    "x_m",
    "y_m",
    "psi_deg",
    "u_ms",
    "v_ms",
    "r_degs",
    "delta_deg",
    "ye_m",
    "phie_deg",
    "sigma1_ms",
    "sigma2_rad",
    "sigma3_rads",
    "sigma4_rads2",
    "M_deg",
    "k0",
    "k1",
    "k2",
    "k3",
    "k4",
    "k5",
];

/// Columns of a manoeuvre's time series.
pub const MANEUVER_HEADER: [&str; 8] = [
    "t_s",
    "x_m",
    "y_m",
    "psi_deg",
    "u_ms",
    "v_ms",
    "r_degs",
    "delta_deg",
];

/// Columns of `history.csv`: one row per generation.
pub const HISTORY_HEADER: [&str; 16] = [
    "generation",
    "best_J",
    "mean_feasible_J",
    "feasible",
    "population",
    "best_feasible",
    "k0",
    "k1",
    "k2",
    "k3",
    "k4",
    "k5",
    "evaluations",
    "trials_s",
    "evaluate_s",
    "select_s",
];

/// Columns of `gains.csv`: one row per re-tune.
pub const GAINS_HEADER: [&str; 12] = [
    "t_s",
    "k0",
    "k1",
    "k2",
    "k3",
    "k4",
    "k5",
    "horizon_J",
    "horizon_feasible",
    "horizon_violation_m",
    "wall_s",
    "real_time_factor",
];

/// The CSV text of `header` and `rows`.
pub fn table<const N: usize>(
    header: [&str; N],
    rows: impl IntoIterator<Item = [String; N]>,
) -> Result<Vec<u8>> {
    let encode = |e: csv::Error| Error::Runtime(format!("cannot encode CSV: {e}"));
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).map_err(encode)?;
    for row in rows {
        w.write_record(&row).map_err(encode)?;
    }
    w.into_inner()
        .map_err(|e| Error::Runtime(format!("cannot encode CSV: {e}")))
}

/// Writes `header` and `rows` to `path` atomically.
pub fn write_table<const N: usize>(
    path: &Path,
    header: [&str; N],
    rows: impl IntoIterator<Item = [String; N]>,
) -> Result<()> {
    write_atomic(path, &table(header, rows)?)
}

/// How `trajectory.csv` writes each column of [`TRAJECTORY_HEADER`]: digits after the point,
/// in exponent form or not.
const TRAJECTORY_FORMAT: [(usize, bool); 21] = [
    (2, false),
    (3, false),
    (3, false),
    (5, false),
    (6, false),
    (6, false),
    (6, false),
    (5, false),
    (4, false),
    (5, false),
    (6, true),
    (6, true),
    (6, true),
    (6, true),
    (5, false),
    (6, true),
    (6, true),
    (6, true),
    (6, true),
    (6, true),
    (6, true),
];

/// One sample's values in the order and units of [`TRAJECTORY_HEADER`], at full precision.
pub fn trajectory_values(r: &TrajectoryRow) -> [f64; 21] {
    [
        r.t,
        r.x,
        r.y,
        r.psi_deg,
        r.u,
        r.v,
        r.r_degs,
        r.delta_deg,
        r.y_e,
        r.phi_e_deg,
        r.sigma[0],
        r.sigma[1],
        r.sigma[2],
        r.sigma[3],
        r.chatter_deg,
        r.gains[0],
        r.gains[1],
        r.gains[2],
        r.gains[3],
        r.gains[4],
        r.gains[5],
    ]
}

/// A closed-loop time series as named columns (the columns of `trajectory.csv`, at full
/// precision): what a front end hands to its own arrays.
pub fn trajectory_columns(t: &Trajectory) -> Vec<(&'static str, Vec<f64>)> {
    TRAJECTORY_HEADER
        .iter()
        .enumerate()
        .map(|(c, &name)| {
            (
                name,
                t.rows.iter().map(|r| trajectory_values(r)[c]).collect(),
            )
        })
        .collect()
}

/// The rows of a closed-loop time series.
pub fn trajectory_rows(t: &Trajectory) -> impl Iterator<Item = [String; 21]> + '_ {
    t.rows.iter().map(|r| {
        let values = trajectory_values(r);
        std::array::from_fn(|c| match TRAJECTORY_FORMAT[c] {
            (digits, true) => format!("{:.digits$e}", values[c]),
            (digits, false) => format!("{:.digits$}", values[c]),
        })
    })
}

/// Writes a closed-loop time series as `dir/name`.
pub fn write_trajectory(dir: &Path, name: &str, t: &Trajectory) -> Result<()> {
    write_table(&dir.join(name), TRAJECTORY_HEADER, trajectory_rows(t))
}

/// The rows of a manoeuvre's time series, every `stride`-th sample and the last.
pub fn maneuver_rows(
    series: &ManeuverSeries,
    stride: usize,
) -> impl Iterator<Item = [String; 8]> + '_ {
    let stride = stride.max(1);
    let last = series.samples.len().saturating_sub(1);
    series
        .samples
        .iter()
        .enumerate()
        .filter(move |(i, _)| i % stride == 0 || *i == last)
        .map(|(_, s)| {
            [
                format!("{:.3}", s.t),
                format!("{:.3}", s.x),
                format!("{:.3}", s.y),
                format!("{:.5}", s.psi.to_degrees()),
                format!("{:.6}", s.u),
                format!("{:.6}", s.v),
                format!("{:.6}", s.r.to_degrees()),
                format!("{:.5}", s.delta.to_degrees()),
            ]
        })
}

/// The rows of `history.csv`.
pub fn history_rows(history: &[GenerationStats]) -> impl Iterator<Item = [String; 16]> + '_ {
    history.iter().map(|h| {
        let g = &h.best_genome;
        let gene = |i: usize| g.get(i).map_or(String::new(), |x| format!("{x:.6e}"));
        [
            h.generation.to_string(),
            format!("{:.9e}", h.best_j),
            h.mean_feasible_j
                .map_or(String::new(), |m| format!("{m:.9e}")),
            h.feasible.to_string(),
            h.population.to_string(),
            h.best_feasible.to_string(),
            gene(0),
            gene(1),
            gene(2),
            gene(3),
            gene(4),
            gene(5),
            h.evaluations.to_string(),
            format!("{:.6}", h.timing.trials_s),
            format!("{:.6}", h.timing.evaluate_s),
            format!("{:.6}", h.timing.select_s),
        ]
    })
}

/// The rows of `gains.csv`.
pub fn gains_rows(retunes: &[RetuneRecord]) -> impl Iterator<Item = [String; 12]> + '_ {
    retunes.iter().map(|r| {
        let g = r.gains;
        [
            format!("{:.2}", r.t_s),
            format!("{:.6e}", g[0]),
            format!("{:.6e}", g[1]),
            format!("{:.6e}", g[2]),
            format!("{:.6e}", g[3]),
            format!("{:.6e}", g[4]),
            format!("{:.6e}", g[5]),
            format!("{:.9e}", r.horizon_j),
            r.horizon_feasible.to_string(),
            format!("{:.6e}", r.horizon_violation_m),
            format!("{:.4}", r.wall_s),
            format!("{:.2}", r.real_time_factor),
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::maneuver::ManeuverSample;

    /// A stride keeps every stride-th sample and always the last one.
    #[test]
    fn maneuver_rows_keep_every_stride_and_the_last() {
        let sample = |t: f64| ManeuverSample {
            t,
            x: 0.0,
            y: 0.0,
            psi: 0.0,
            u: 1.0,
            v: 0.0,
            r: 0.0,
            delta: 0.0,
        };
        let series = ManeuverSeries {
            samples: (0..5).map(|k| sample(f64::from(k))).collect(),
        };
        let text =
            String::from_utf8(table(MANEUVER_HEADER, maneuver_rows(&series, 3)).unwrap()).unwrap();
        let times: Vec<&str> = text.lines().skip(1).map(|l| &l[..5]).collect();
        assert_eq!(
            text.lines().next(),
            Some(MANEUVER_HEADER.join(",").as_str())
        );
        assert_eq!(times, ["0.000", "3.000", "4.000"]);
    }
}
