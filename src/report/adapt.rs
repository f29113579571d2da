//! The report of `detune adapt`: `summary.json`, `gains.csv` (the gains at every re-tune),
//! the trajectories, the figures (the gains drawn as steps in time, the paper's Fig. 8) and the
//! printed table of the four controllers (docs/model.md §8, §9).

use std::path::Path;

use serde::Serialize;

use crate::experiment::adapt::{
    AdaptComparison, AdaptSettings, RetuneRecord, Showing, Switch, SWITCH_WINDOW_S,
};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::report::csv::{gains_rows, write_table, write_trajectory, GAINS_HEADER};
use crate::report::figures::write_runs;
use crate::report::plot::{write_gains, GainAxis, GainPoint, GainSeries, Series};
use crate::scenario::Scenario;

/// `summary.json` of an adapt run.
#[derive(Debug, Serialize)]
pub struct AdaptSummary<'a> {
    scenario: &'a str,
    /// The evaluator of the horizons (`cpu-f64 horizon (2 threads)`, `gpu horizon (...)`).
    backend: &'a str,
    first_change_s: Option<f64>,
    settings: &'a AdaptSettings,
    departure_gains: Gains,
    oracle_gains: Gains,
    baseline_gains: Gains,
    runs: &'a [Showing],
    retunes: &'a [RetuneRecord],
    /// Re-tunes after the first that changed the gains in force.
    gain_changes: usize,
    /// The rudder's transient after each later re-tune.
    switches: &'a [Switch],
    mean_real_time_factor: f64,
    min_real_time_factor: f64,
    /// Set when a signal ended the voyage early: the time reached [s]; the adaptive run's
    /// figures then cover the voyage up to there only.
    #[serde(skip_serializing_if = "Option::is_none")]
    interrupted_at_s: Option<f64>,
}

/// The summary of `c` as `summary.json` holds it (what `adapt --json` prints and Python's
/// `detune.adapt` returns).
pub fn adapt_summary_json(
    sc: &Scenario,
    settings: &AdaptSettings,
    c: &AdaptComparison,
) -> Result<String> {
    let result = &c.adaptive;
    let rtf: Vec<f64> = result.retunes.iter().map(|r| r.real_time_factor).collect();
    let summary = AdaptSummary {
        scenario: &sc.spec.name,
        backend: &result.backend,
        first_change_s: c.first_change_s,
        settings,
        departure_gains: c.departure_gains,
        oracle_gains: c.oracle_gains,
        baseline_gains: c.baseline_gains,
        runs: &c.runs,
        retunes: &result.retunes,
        gain_changes: c.switches.iter().filter(|s| s.gains_changed).count(),
        switches: &c.switches,
        mean_real_time_factor: mean_rtf(&rtf),
        min_real_time_factor: rtf.iter().copied().fold(f64::INFINITY, f64::min),
        interrupted_at_s: result.interrupted_at_s,
    };
    serde_json::to_string_pretty(&summary).map_err(|e| Error::Runtime(e.to_string()))
}

/// Writes the data files of `c` into `dir` (`summary.json`, `gains.csv`, the four
/// trajectories) and returns the summary's JSON.
pub fn write_adapt_files(
    dir: &Path,
    sc: &Scenario,
    settings: &AdaptSettings,
    c: &AdaptComparison,
) -> Result<String> {
    let result = &c.adaptive;
    let json = adapt_summary_json(sc, settings, c)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    write_table(
        &dir.join("gains.csv"),
        GAINS_HEADER,
        gains_rows(&result.retunes),
    )?;
    write_trajectory(dir, "trajectory.csv", &result.trajectory)?;
    write_trajectory(dir, "baseline_trajectory.csv", &c.baseline_trajectory)?;
    write_trajectory(dir, "departure_trajectory.csv", &c.departure_trajectory)?;
    write_trajectory(dir, "oracle_trajectory.csv", &c.oracle_trajectory)?;
    Ok(json)
}

fn mean_rtf(rtf: &[f64]) -> f64 {
    rtf.iter().sum::<f64>() / rtf.len().max(1) as f64
}

/// The figures of an adapt run: the four voyages overlaid, and the gains over time.
pub fn write_adapt_figures(dir: &Path, sc: &Scenario, c: &AdaptComparison) -> Result<()> {
    let result = &c.adaptive;
    write_runs(
        dir,
        sc,
        &[
            Series {
                label: "fixed baseline",
                traj: &c.baseline_trajectory,
            },
            Series {
                label: "departure-tuned",
                traj: &c.departure_trajectory,
            },
            Series {
                label: "oracle offline-tuned",
                traj: &c.oracle_trajectory,
            },
            Series {
                label: "adaptive",
                traj: &result.trajectory,
            },
        ],
    )?;
    let end = sc.run_length_s();
    // The gains hold from one re-tune to the next: draw them as steps.
    let adaptive: Vec<GainPoint> = result
        .retunes
        .iter()
        .enumerate()
        .flat_map(|(i, r)| {
            let until = result.retunes.get(i + 1).map_or(end, |next| next.t_s);
            [
                GainPoint {
                    x: r.t_s,
                    gains: r.gains,
                },
                GainPoint {
                    x: until,
                    gains: r.gains,
                },
            ]
        })
        .collect();
    let constant = |g: Gains| {
        vec![
            GainPoint { x: 0.0, gains: g },
            GainPoint { x: end, gains: g },
        ]
    };
    let (departure_pts, oracle_pts, base_pts) = (
        constant(c.departure_gains),
        constant(c.oracle_gains),
        constant(c.baseline_gains),
    );
    write_gains(
        dir,
        &sc.spec.name,
        GainAxis::Time,
        &[
            GainSeries {
                label: "adaptive (at each re-tune)",
                points: &adaptive,
            },
            GainSeries {
                label: "departure-tuned",
                points: &departure_pts,
            },
            GainSeries {
                label: "oracle offline-tuned",
                points: &oracle_pts,
            },
            GainSeries {
                label: "baseline",
                points: &base_pts,
            },
        ],
    )
}

/// How often the re-tunes changed the gains, and the rudder's response when they did.
fn switch_line(switches: &[Switch]) -> String {
    let changed: Vec<&Switch> = switches.iter().filter(|s| s.gains_changed).collect();
    let mut line = format!(
        "gains changed at {} of {} later re-tunes",
        changed.len(),
        switches.len()
    );
    if !changed.is_empty() {
        let peak = |f: fn(&Switch) -> f64| changed.iter().map(|s| f(s)).fold(0.0, f64::max);
        let mean = |f: fn(&Switch) -> f64| {
            changed.iter().map(|s| f(s)).sum::<f64>() / changed.len() as f64
        };
        line.push_str(&format!(
            "; within {SWITCH_WINDOW_S} s of a change: peak |rudder rate| mean {:.2}, worst {:.2} \
             deg/s; |rudder change| mean {:.2}, worst {:.2} deg",
            mean(|s| s.peak_rudder_rate_degs),
            peak(|s| s.peak_rudder_rate_degs),
            mean(|s| s.max_rudder_change_deg),
            peak(|s| s.max_rudder_change_deg),
        ));
    }
    line.push('\n');
    line
}

/// The printed table: one column per controller.
pub fn adapt_table(dir: &Path, sc: &Scenario, c: &AdaptComparison) -> String {
    let result = &c.adaptive;
    let change = c.first_change_s;
    let rtf: Vec<f64> = result.retunes.iter().map(|r| r.real_time_factor).collect();
    let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    let mut text = format!(
        "{} ({} s, dt {} s; {})\n{:<32}",
        sc.spec.name,
        sc.run_length_s(),
        sc.spec.simulation.dt_s,
        change.map_or("no sea change".into(), |c| format!("sea change at {c} s")),
        ""
    );
    for r in &c.runs {
        text.push_str(&format!(" {:>22}", r.label));
    }
    text.push('\n');
    type Cell = Box<dyn Fn(&Showing) -> String>;
    let mut rows: Vec<(&str, Cell)> = vec![
        ("J", Box::new(|r: &Showing| format!("{:.4}", r.cost.j))),
        (
            "feasible",
            Box::new(|r: &Showing| r.cost.feasible.to_string()),
        ),
        (
            "RMS |y_e| last third [m]",
            Box::new(move |r: &Showing| opt(r.cost.rms_ye_last_third_m)),
        ),
        (
            "max |y_e| last third [m]",
            Box::new(move |r: &Showing| opt(r.cost.max_ye_last_third_m)),
        ),
    ];
    // Without a sea change these would be n/a in every column.
    if change.is_some() {
        rows.push((
            "settling after change [s]",
            Box::new(move |r: &Showing| opt(r.settling_after_change_s)),
        ));
        rows.push((
            "RMS |y_e| after change [m]",
            Box::new(move |r: &Showing| opt(r.rms_ye_after_change_m)),
        ));
    }
    rows.extend::<[(&str, Cell); 3]>([
        (
            "max |rudder| [deg]",
            Box::new(|r: &Showing| format!("{:.2}", r.cost.max_rudder_deg)),
        ),
        (
            "rudder reversals [1/min]",
            Box::new(|r: &Showing| format!("{:.2}", r.cost.reversals_per_min)),
        ),
        (
            "chattering sum M [deg]",
            Box::new(|r: &Showing| format!("{:.3}", r.cost.chatter_total_deg)),
        ),
    ]);
    for (name, f) in rows.iter() {
        text.push_str(&format!("{name:<32}"));
        for r in &c.runs {
            text.push_str(&format!(" {:>22}", f(r)));
        }
        text.push('\n');
    }
    text.push_str("tuned on: ");
    let models: Vec<String> = c
        .runs
        .iter()
        .map(|r| format!("{}: {}", r.label, r.model))
        .collect();
    text.push_str(&models.join("; "));
    text.push('\n');
    text.push_str(&switch_line(&c.switches));
    text.push_str(&format!(
        "{} re-tunes, real-time factor mean {:.0}, worst {:.0} (horizons on {})\nrun folder: {}\n",
        result.retunes.len(),
        mean_rtf(&rtf),
        rtf.iter().copied().fold(f64::INFINITY, f64::min),
        result.backend,
        dir.display()
    ));
    text
}
