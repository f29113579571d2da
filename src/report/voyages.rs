//! The report of `adapt --voyages`: `voyages.json` (every voyage, every controller, the
//! statistics and the paired differences), `voyages.csv` (one row per voyage and controller)
//! and the printed table (docs/model.md §8.8).

use std::path::Path;

use crate::experiment::voyages::{VoyagesReport, CONTROLLERS};
use crate::numerics::error::{Error, Result};
use crate::numerics::fs::write_atomic;
use crate::report::csv::write_table;
use crate::report::plot::{write_paired, PairedAbout, PairedRuns, VOYAGES};

/// Where each controller stands in a voyage's runs ([`CONTROLLERS`] order).
const DEPARTURE: usize = 1;
const ORACLE: usize = 2;
const ADAPTIVE: usize = 3;

/// The columns of `voyages.csv`.
const HEADER: [&str; 10] = [
    "voyage",
    "controller",
    "J",
    "feasible",
    "rms_ye_last_third_m",
    "max_ye_last_third_m",
    "max_rudder_deg",
    "chatter_total_deg",
    "reversals_per_min",
    "gain_changes",
];

/// `report` as `voyages.json` holds it.
pub fn voyages_json(report: &VoyagesReport) -> Result<String> {
    serde_json::to_string_pretty(report)
        .map_err(|e| Error::Runtime(format!("cannot encode JSON: {e}")))
}

/// Writes `voyages.json` and `voyages.csv` into `dir`; returns the JSON.
pub fn write_voyages_files(dir: &Path, report: &VoyagesReport) -> Result<String> {
    let json = voyages_json(report)?;
    write_atomic(&dir.join("voyages.json"), json.as_bytes())?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    let rows = report.record.outcomes.iter().flat_map(|o| {
        o.runs.iter().map(move |r| {
            let c = &r.cost;
            [
                o.index.to_string(),
                r.label.to_string(),
                c.j.to_string(),
                c.feasible.to_string(),
                opt(c.rms_ye_last_third_m),
                opt(c.max_ye_last_third_m),
                c.max_rudder_deg.to_string(),
                c.chatter_total_deg.to_string(),
                c.reversals_per_min.to_string(),
                o.gain_changes.to_string(),
            ]
        })
    });
    write_table(&dir.join("voyages.csv"), HEADER, rows)?;
    Ok(json)
}

/// Writes `voyages.png` and `voyages.svg`: the adaptive J against the departure-tuned and the
/// oracle gains' on every voyage, and the sorted paired differences (the report's first two
/// pairs).
pub fn write_voyages_figure(dir: &Path, scenario: &str, report: &VoyagesReport) -> Result<()> {
    let j = |c: usize| -> Vec<f64> {
        report
            .record
            .outcomes
            .iter()
            .map(|o| o.runs[c].cost.j)
            .collect()
    };
    let adaptive = j(ADAPTIVE);
    let fixed: Vec<(usize, Vec<f64>)> = [DEPARTURE, ORACLE].iter().map(|&c| (c, j(c))).collect();
    let pairs: Vec<PairedRuns<'_>> = fixed
        .iter()
        .map(|(c, fixed_j)| {
            let paired = report
                .paired
                .iter()
                .find(|p| p.controller == CONTROLLERS[ADAPTIVE] && p.versus == CONTROLLERS[*c])
                .ok_or_else(|| {
                    Error::Runtime(format!(
                        "the report has no paired differences against {}",
                        CONTROLLERS[*c]
                    ))
                })?;
            Ok(PairedRuns {
                versus: CONTROLLERS[*c],
                versus_j: fixed_j,
                subject_j: &adaptive,
                mean: paired.mean,
                ci95: paired.ci95,
                wins: paired.wins,
            })
        })
        .collect::<Result<_>>()?;
    let about = PairedAbout {
        stem: VOYAGES,
        scenario,
        subject: "adaptive",
        others: "fixed",
        runs: "voyages",
    };
    write_paired(dir, &about, &pairs)
}

/// The printed table: each controller over the voyages, then the paired differences.
pub fn voyages_table(dir: &Path, scenario: &str, report: &VoyagesReport) -> String {
    let n = report.record.outcomes.len();
    let mut text = format!(
        "{scenario}: {n} voyages (departure seas from [ensemble], sea changes from [voyages], \
         seed {}{})\n",
        report.record.voyages.seed,
        if report.interrupted {
            "; interrupted, the finished voyages only"
        } else {
            ""
        }
    );
    text.push_str(&format!(
        "{:<30} {:>9} {:>9} {:>12} {:>9} {:>13} {:>10} {:>9}\n",
        "controller",
        "mean J",
        "median J",
        "worst-10% J",
        "feasible",
        "median RMS ye",
        "mean M deg",
        "rev/min"
    ));
    for c in &report.controllers {
        text.push_str(&format!(
            "{:<30} {:>9.3} {:>9.3} {:>12.3} {:>9.3} {:>13.2} {:>10.3} {:>9.2}\n",
            c.label,
            c.j.mean,
            c.j.median,
            c.j.worst_decile_mean,
            c.feasible_fraction,
            c.rms_ye_last_third_m.median,
            c.mean_chatter_deg,
            c.mean_reversals_per_min
        ));
    }
    text.push_str(&super::paired_lines(&report.paired, n));
    text.push_str(&format!(
        "re-tunes' horizons on {}\n",
        report.record.backend
    ));
    text.push_str(&format!("run folder: {}\n", dir.display()));
    text
}
