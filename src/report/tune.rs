//! The report of a tune: `summary.json` (the best and the baseline gains re-run on the f64
//! reference, the DE settings and the run's timings), `history.csv`, the printed tables, and
//! the out-of-sample table of a robust tune (docs/model.md §9).

use std::path::Path;

use serde::Serialize;

use crate::de::{DeSettings, StopReason};
use crate::experiment::robust::RobustComparison;
use crate::experiment::tune::{ReferenceRuns, Tuned};
use crate::model::control::Gains;
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::report::csv::{history_rows, write_table, write_trajectory, HISTORY_HEADER};
use crate::report::plot::{write_paired, PairedAbout, PairedRuns, ROBUST};
use crate::report::summary::RunSummary;
use crate::scenario::ensemble::EnsembleSpec;
use crate::scenario::Scenario;

/// What `summary.json` of a tune holds beyond the run summary of the best gains.
#[derive(Debug, Serialize)]
pub struct TuneSummary {
    /// The best gains re-simulated on the CPU f64 reference.
    #[serde(flatten)]
    pub best: RunSummary,
    /// J of the best gains as the tuning backend computed it.
    #[serde(rename = "backend_J")]
    pub backend_j: f64,
    /// The baseline gains on the same reference.
    pub baseline: RunSummary,
    /// DE settings.
    pub de: DeSettings,
    /// Backend and device that evaluated the generations.
    pub tuning_backend: String,
    /// Why the run ended.
    pub stop: StopReason,
    /// Generations completed.
    pub generations: usize,
    /// Evaluations.
    pub evaluations: u64,
    /// Wall time of the DE run in this process [s].
    pub wall_time_s: f64,
    /// Wall time spent in batch evaluation [s].
    pub evaluation_time_s: f64,
    /// Instance-steps per second of batch evaluation.
    pub instance_steps_per_s: f64,
    /// DE overhead (trial construction + selection) per candidate [µs].
    pub de_overhead_us_per_candidate: f64,
    /// Run folder.
    pub run_dir: String,
}

impl TuneSummary {
    /// The summary of `tuned`, its reference re-runs in `runs`, written to `dir`.
    pub fn new(
        sc: &Scenario,
        settings: &DeSettings,
        tuned: &Tuned,
        runs: &ReferenceRuns,
        dir: &Path,
    ) -> Self {
        let history = &tuned.result.history;
        let eval_time: f64 = history.iter().map(|h| h.timing.evaluate_s).sum();
        let overhead: f64 = history.iter().map(|h| h.timing.overhead_s()).sum();
        let evaluated: u64 = history.iter().map(|h| h.population as u64).sum();
        let steps = tuned.steps_per_candidate as f64;
        TuneSummary {
            best: RunSummary::new(
                sc,
                runs.best_gains,
                runs.best,
                "cpu-f64 (reference re-run of the best gains)",
            ),
            backend_j: tuned.result.best.j,
            baseline: RunSummary::new(sc, runs.baseline_gains, runs.baseline, "cpu-f64"),
            de: settings.clone(),
            tuning_backend: tuned.backend.clone(),
            stop: tuned.result.stop,
            generations: tuned.result.generations,
            evaluations: tuned.result.evaluations,
            wall_time_s: tuned.wall_s,
            evaluation_time_s: eval_time,
            instance_steps_per_s: if eval_time > 0.0 {
                evaluated as f64 * steps / eval_time
            } else {
                0.0
            },
            de_overhead_us_per_candidate: if evaluated > 0 {
                overhead / evaluated as f64 * 1e6
            } else {
                0.0
            },
            run_dir: dir.display().to_string(),
        }
    }

    /// The summary as pretty JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self)
            .map_err(|e| Error::Runtime(format!("cannot encode JSON: {e}")))
    }

    /// The printed report: the best run's table (or, for `compare`, the side-by-side table)
    /// and a line on the DE run.
    pub fn text(&self, compare: bool) -> String {
        let mut text = if compare {
            comparison_table(&self.baseline, &self.best)
        } else {
            self.best.table()
        };
        let s = &self.de;
        text.push_str(&format!(
            "\nDE {} NP {} F {} CR {} seed {}: {} generations, {} evaluations, {} ({:.1} s, {:.2e} instance-steps/s on {})\nrun folder: {}\n",
            s.strategy,
            s.pop,
            s.f,
            s.cr,
            s.seed,
            self.generations,
            self.evaluations,
            self.stop,
            self.wall_time_s,
            self.instance_steps_per_s,
            self.tuning_backend,
            self.run_dir
        ));
        text
    }
}

/// Writes a tune's data files into `dir`: `summary.json` (returned), `history.csv`,
/// `trajectory.csv` and `baseline_trajectory.csv`.
pub fn write_tune_files(
    dir: &Path,
    summary: &TuneSummary,
    tuned: &Tuned,
    runs: &ReferenceRuns,
) -> Result<String> {
    let json = summary.to_json()?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    write_table(
        &dir.join("history.csv"),
        HISTORY_HEADER,
        history_rows(&tuned.result.history),
    )?;
    write_trajectory(dir, "trajectory.csv", &runs.best_trajectory)?;
    write_trajectory(dir, "baseline_trajectory.csv", &runs.baseline_trajectory)?;
    Ok(json)
}

/// `robust.json` of a robust tune, every object's keys in alphabetical order (through a JSON
/// value, as the file has been written from the start).
pub fn robust_json(c: &RobustComparison) -> Result<String> {
    serde_json::to_value(c)
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|err| Error::Runtime(err.to_string()))
}

/// Writes `robust.png` and `robust.svg`: the robust-tuned J against the single-scenario-tuned
/// and the baseline J on every fresh sea, and the sorted paired differences.
pub fn write_robust_figure(dir: &Path, scenario: &str, c: &RobustComparison) -> Result<()> {
    let robust = c
        .results
        .first()
        .ok_or_else(|| Error::Runtime("the out-of-sample comparison has no results".into()))?;
    let pairs: Vec<PairedRuns<'_>> = c
        .results
        .iter()
        .skip(1)
        .filter_map(|other| {
            let p = c
                .paired
                .iter()
                .find(|p| p.controller == robust.label && p.versus == other.label)?;
            Some(PairedRuns {
                versus: other.label,
                versus_j: &other.member_j,
                subject_j: &robust.member_j,
                mean: p.mean,
                ci95: p.ci95,
                wins: p.wins,
            })
        })
        .collect();
    let about = PairedAbout {
        stem: ROBUST,
        scenario,
        subject: robust.label,
        others: "other",
        runs: "fresh seas",
    };
    write_paired(dir, &about, &pairs)
}

/// The printed out-of-sample table.
pub fn robust_table(c: &RobustComparison) -> String {
    let e: &EnsembleSpec = &c.ensemble;
    let mut text = format!(
        "\nout of sample: {} fresh seas (seed {}); tuned on {} (aggregate {:?}, \
         feasible when >= {:.0} % of members are)\n{:<22} {:>9} {:>9} {:>12} {:>9} {:>15} {:>15}\n",
        c.out_of_sample_members,
        c.out_of_sample_seed,
        e.members,
        e.aggregate.statistic,
        100.0 * e.aggregate.min_feasible_fraction,
        "gains",
        "mean J",
        "median J",
        "worst-10% J",
        "feasible",
        "RMS ye 1/3 med",
        "RMS ye 1/3 p90"
    );
    for r in &c.results {
        text.push_str(&format!(
            "{:<22} {:>9.3} {:>9.3} {:>12.3} {:>8.1}% {:>13.2} m {:>13.2} m\n",
            r.label,
            r.j.mean,
            r.j.median,
            r.j.worst_decile_mean,
            100.0 * r.feasible_fraction,
            r.rms_ye_last_third_m.median,
            r.rms_ye_last_third_m.p90
        ));
    }
    text.push_str(&super::paired_lines(&c.paired, c.out_of_sample_members));
    text
}

/// The paper's comparison, baseline ISMC vs DE-ISMC, one metric per row.
pub fn comparison_table(base: &RunSummary, best: &RunSummary) -> String {
    let (a, b) = (&base.cost, &best.cost);
    let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
    let rows: Vec<(&str, String, String)> = vec![
        (
            "max |rudder| [deg]",
            format!("{:.2}", a.max_rudder_deg),
            format!("{:.2}", b.max_rudder_deg),
        ),
        (
            "settling time [s]",
            opt(a.settling_time_s),
            opt(b.settling_time_s),
        ),
        (
            "RMS |y_e| after settling [m]",
            opt(a.rms_ye_after_settling_m),
            opt(b.rms_ye_after_settling_m),
        ),
        (
            "max |y_e| after settling [m]",
            opt(a.max_ye_after_settling_m),
            opt(b.max_ye_after_settling_m),
        ),
        (
            "RMS |y_e| last third [m]",
            opt(a.rms_ye_last_third_m),
            opt(b.rms_ye_last_third_m),
        ),
        (
            "max |y_e| last third [m]",
            opt(a.max_ye_last_third_m),
            opt(b.max_ye_last_third_m),
        ),
        (
            "mean |phi_e| after settling [deg]",
            opt(a.mean_abs_phie_after_settling_deg),
            opt(b.mean_abs_phie_after_settling_deg),
        ),
        (
            "rudder reversals [1/min]",
            format!("{:.2}", a.reversals_per_min),
            format!("{:.2}", b.reversals_per_min),
        ),
        (
            "chattering sum M [deg]",
            format!("{:.3}", a.chatter_total_deg),
            format!("{:.3}", b.chatter_total_deg),
        ),
        ("J", format!("{:.4}", a.j), format!("{:.4}", b.j)),
        (
            "  track (λ1 y_e²)",
            format!("{:.4}", a.terms.track),
            format!("{:.4}", b.terms.track),
        ),
        (
            "  heading (λ2 φ_e²)",
            format!("{:.4}", a.terms.heading),
            format!("{:.4}", b.terms.heading),
        ),
        (
            "  chatter (λ3 δ̃²)",
            format!("{:.4}", a.terms.chatter),
            format!("{:.4}", b.terms.chatter),
        ),
        (
            "  yaw rate (λ4 r²)",
            format!("{:.4}", a.terms.yaw_rate),
            format!("{:.4}", b.terms.yaw_rate),
        ),
        (
            "  rudder (λ5 (δ/δmax)²)",
            format!("{:.4}", a.terms.rudder),
            format!("{:.4}", b.terms.rudder),
        ),
        ("feasible", a.feasible.to_string(), b.feasible.to_string()),
    ];
    let mut s = format!(
        "{} ({}, dt {} s, {} s)\n{:<36} {:>16} {:>16}\n",
        base.scenario, base.ship, base.dt_s, base.duration_s, "", "ISMC (baseline)", "DE-ISMC"
    );
    for (name, x, y) in rows {
        s.push_str(&format!("{name:<36} {x:>16} {y:>16}\n"));
    }
    let fmt_gains = |g: &Gains| {
        g.iter()
            .map(|k| format!("{k:.4e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    s.push_str(&format!(
        "gains baseline: {}\ngains DE:       {}\n",
        fmt_gains(&base.gains),
        fmt_gains(&best.gains)
    ));
    if base.cost.terms.rudder == 0.0 && best.cost.max_rudder_deg > base.cost.max_rudder_deg {
        s.push_str(
            "note: this J has no rudder-effort term (λ5 = 0), so DE is free to use more rudder \
             to cut the approach error; rerun with --rudder-weight to trade tracking for rudder.\n",
        );
    }
    s
}
