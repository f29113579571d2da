//! Report figures in the style of the source paper's Figs. 4–8.
//!
//! | file            | paper  | content                                                        |
//! |-----------------|--------|----------------------------------------------------------------|
//! | `fitness.*`     | Fig. 4 | best (and mean) cost J per DE generation                       |
//! | `trajectory.*`  | Fig. 5 | reference path and ship tracks, east y [m] right, north x [m] up |
//! | `errors.*`      | Fig. 6 | cross-track error y_e [m] and heading error φ_e [deg] vs t [s] |
//! | `rudder.*`      | Fig. 7 | rudder angle δ [deg] vs t [s] with the ±δ_max limits           |
//! | `gains.*`       | Fig. 8 | k0..k5 vs DE generation (offline) or vs t [s] (online)         |
//! | `voyages.*`     | —      | adaptive vs fixed J per voyage; sorted paired differences      |
//! | `robust.*`      | —      | robust-tuned vs other J per fresh sea; the same two panels     |
//!
//! Every function takes a list of labelled series so that the hand-tuned baseline and the
//! DE-tuned controller are overlaid in one figure. Series `i` gets colour `i` of the Okabe–Ito
//! palette (distinguishable with the common colour-vision deficiencies) and dash pattern `i`
//! (solid, dashed, dotted, long-dashed), so the curves stay apart in greyscale print too.
//!
//! Each figure is written as `<dir>/<name>.png` (1200 × 800 px, anti-aliased by drawing at
//! twice the size and averaging 2 × 2 blocks: plotters' bitmap lines are not anti-aliased) and
//! `<dir>/<name>.svg` (same layout, vector). Text uses DejaVu Sans, embedded in the binary
//! (`assets/DejaVuSans.ttf`), so no system font library is needed.
//!
//! Data problems never panic: NaN or infinite samples leave gaps in a curve, an empty series is
//! listed in the legend as "(no data)", and a figure with nothing finite to draw is an
//! [`Error::Runtime`]. Long series are thinned before drawing (time series keep the minimum and
//! maximum of each bucket, so rudder chattering keeps its envelope).
//!
//! This module holds the entry points, one `write_*` per figure, which prepare the caller's
//! series and hand them to a figure. The parts live in submodules so that each can be read on
//! its own: `data` (what callers pass in), `prepare` (from series to curves and ranges),
//! `style` (palette, pens, sizes, fonts), `render` (the plotters plumbing: files, frame, axes,
//! ticks, curves) and `figures` (the layout of each figure).

mod data;
mod figures;
mod prepare;
mod render;
mod style;

use std::path::Path;

use crate::model::path::PathSpec;
use crate::numerics::error::{Error, Result};

pub use data::{
    FitnessPoint, FitnessSeries, GainAxis, GainPoint, GainSeries, PairedAbout, PairedRuns, Series,
};
use figures::{
    ErrorsFigure, FitnessFigure, GainsFigure, PairedRunsFigure, Panel, RudderFigure,
    TrajectoryFigure,
};
use prepare::{
    bounds_of, exact_span, finite, has_finite, include_zero, leg_switches, min_max_decimate,
    no_data, padded, reference_path, series_legend, thin, time_curves, with_no_data, Curve,
    DataRange, GAIN_LABELS, MAX_TIME_POINTS, MAX_XY_POINTS,
};
use render::{fmt_plain, write_figure};
use style::{
    series_pen, Dash, LegendEntry, Marker, Pen, BEST_DASHES, LIMIT_PEN, PALETTE, REFERENCE_PEN,
};

/// File stem of the fitness figure (Fig. 4).
pub const FITNESS: &str = "fitness";
/// File stem of the trajectory figure (Fig. 5).
pub const TRAJECTORY: &str = "trajectory";
/// File stem of the tracking-error figure (Fig. 6).
pub const ERRORS: &str = "errors";
/// File stem of the rudder figure (Fig. 7).
pub const RUDDER: &str = "rudder";
/// File stem of the gains figure (Fig. 8).
pub const GAINS: &str = "gains";
/// File stem of the voyages figure (`adapt --voyages`).
pub const VOYAGES: &str = "voyages";
/// File stem of a robust tune's out-of-sample figure.
pub const ROBUST: &str = "robust";

/// Writes `fitness.png` / `fitness.svg` (Fig. 4): best J per generation as a solid line, mean J
/// dotted in the same colour. The J axis is logarithmic when every drawn value is positive and
/// they span more than a decade.
pub fn write_fitness(dir: &Path, scenario: &str, runs: &[FitnessSeries<'_>]) -> Result<()> {
    let mut curves = Vec::new();
    let mut legend = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let best: Vec<_> = run
            .points
            .iter()
            .map(|p| (p.generation as f64, p.best_j))
            .collect();
        let mean: Vec<_> = run
            .points
            .iter()
            .map(|p| (p.generation as f64, p.mean_j))
            .collect();
        let best_pen = Pen {
            color,
            width: 3,
            dash: BEST_DASHES[i % BEST_DASHES.len()],
        };
        let mean_pen = Pen {
            color,
            width: 2,
            dash: Dash::Dashed(2, 5),
        };
        let prefix = if run.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", run.label)
        };
        legend.push(LegendEntry::line(
            with_no_data(format!("{prefix}best J"), &best),
            best_pen,
        ));
        if has_finite(&mean) {
            legend.push(LegendEntry::line(format!("{prefix}mean J"), mean_pen));
            curves.push(Curve::new(mean, mean_pen));
        }
        curves.push(Curve::new(best, best_pen));
    }
    let (x, y) = bounds_of(curves.iter().map(|c| c.points.as_slice()))
        .ok_or_else(|| no_data(FITNESS, runs.is_empty()))?;
    let log = y.lo > 0.0 && y.hi / y.lo > 10.0;
    let y_range = if log {
        let pad = (y.hi / y.lo).powf(0.04);
        (y.lo / pad)..(y.hi * pad)
    } else {
        padded(y, 0.05)
    };
    let fig = FitnessFigure {
        title: format!("DE fitness per generation — {scenario}"),
        legend,
        curves,
        x_range: exact_span(x),
        y_range,
        log,
    };
    write_figure(dir, FITNESS, &fig)
}

/// Writes `trajectory.png` / `trajectory.svg` (Fig. 5): the reference path (wide grey) and each
/// ship track in the horizontal plane, east y [m] to the right and north x [m] up, both axes to
/// the same scale, with each track's start point marked. A line path is drawn over the stretch
/// the tracks span; a polyline's last leg is extended the way the path errors extend it.
pub fn write_trajectory(
    dir: &Path,
    scenario: &str,
    path: &PathSpec,
    series: &[Series<'_>],
) -> Result<()> {
    let tracks: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            thin(
                s.traj.rows.iter().map(|r| (r.y, r.x)).collect(),
                MAX_XY_POINTS,
            )
        })
        .collect();
    if !tracks.iter().any(|t| has_finite(t)) {
        return Err(no_data(TRAJECTORY, series.is_empty()));
    }
    let (reference, waypoints) = reference_path(path, &tracks)?;
    let switches = leg_switches(path)?;
    let starts: Vec<(f64, f64)> = tracks
        .iter()
        .filter_map(|t| t.iter().copied().find(|p| finite(*p)))
        .collect();

    let mut legend = vec![LegendEntry::line("Reference path".into(), REFERENCE_PEN)];
    if !waypoints.is_empty() {
        legend.push(LegendEntry::marker("Waypoints".into(), Marker::Waypoint));
    }
    if let PathSpec::Polyline { switch_ahead_m, .. } = path {
        if !switches.is_empty() {
            legend.push(LegendEntry::marker(
                format!("Leg switches ({switch_ahead_m} m ahead)"),
                Marker::LegSwitch,
            ));
        }
    }
    let mut curves = Vec::new();
    for (i, (s, t)) in series.iter().zip(tracks).enumerate() {
        let pen = series_pen(i);
        legend.push(LegendEntry::line(with_no_data(s.label.into(), &t), pen));
        curves.push(Curve::new(t, pen));
    }
    legend.push(LegendEntry::marker("Start".into(), Marker::Start));

    let all = curves
        .iter()
        .map(|c| c.points.as_slice())
        .chain([reference.as_slice(), waypoints.as_slice()]);
    let (east, north) = bounds_of(all).ok_or_else(|| no_data(TRAJECTORY, false))?;
    let fig = TrajectoryFigure {
        title: format!("Trajectory tracking — {scenario}"),
        legend,
        reference,
        waypoints,
        switches,
        curves,
        starts,
        east: padded(east, 0.04),
        north: padded(north, 0.04),
    };
    write_figure(dir, TRAJECTORY, &fig)
}

/// Writes `errors.png` / `errors.svg` (Fig. 6): cross-track error y_e [m] (top) and heading
/// error φ_e [deg] (bottom) against time t [s], the panels sharing the time axis.
pub fn write_errors(dir: &Path, scenario: &str, series: &[Series<'_>]) -> Result<()> {
    let y_e = time_curves(series, |r| r.y_e);
    let phi_e = time_curves(series, |r| r.phi_e_deg);
    let (t, _) = bounds_of(y_e.iter().chain(&phi_e).map(|c| c.points.as_slice()))
        .ok_or_else(|| no_data(ERRORS, series.is_empty()))?;
    // One error may be all NaN while the other is not; its panel then shows a default range.
    let value_bounds = |curves: &[Curve]| {
        bounds_of(curves.iter().map(|c| c.points.as_slice()))
            .map_or(DataRange { lo: -1.0, hi: 1.0 }, |b| b.1)
    };
    let (ye_b, phi_b) = (value_bounds(&y_e), value_bounds(&phi_e));
    let fig = ErrorsFigure {
        title: format!("Path-tracking errors — {scenario}"),
        legend: series_legend(series, &y_e),
        t: exact_span(t),
        top: Panel {
            y_range: padded(include_zero(ye_b), 0.06),
            y_desc: "Cross-track error yₑ [m]",
            curves: y_e,
            zero_line: true,
        },
        bottom: Panel {
            y_range: padded(include_zero(phi_b), 0.06),
            y_desc: "Heading error φₑ [deg]",
            curves: phi_e,
            zero_line: true,
        },
    };
    write_figure(dir, ERRORS, &fig)
}

/// Writes `rudder.png` / `rudder.svg` (Fig. 7): rudder angle δ [deg] against time t [s], with the
/// limits ±`max_rudder_deg` dashed.
pub fn write_rudder(
    dir: &Path,
    scenario: &str,
    series: &[Series<'_>],
    max_rudder_deg: f64,
) -> Result<()> {
    if !(max_rudder_deg.is_finite() && max_rudder_deg > 0.0 && max_rudder_deg <= 90.0) {
        return Err(Error::Runtime(format!(
            "rudder figure: max_rudder_deg = {max_rudder_deg} must be in (0, 90] deg"
        )));
    }
    let delta = time_curves(series, |r| r.delta_deg);
    let (t, d) = bounds_of(delta.iter().map(|c| c.points.as_slice()))
        .ok_or_else(|| no_data(RUDDER, series.is_empty()))?;
    let d = DataRange {
        lo: d.lo.min(-max_rudder_deg),
        hi: d.hi.max(max_rudder_deg),
    };
    let mut legend = series_legend(series, &delta);
    legend.push(LegendEntry::line(
        format!("±δₘₐₓ = {}°", fmt_plain(max_rudder_deg)),
        LIMIT_PEN,
    ));
    let fig = RudderFigure {
        title: format!("Rudder angle — {scenario}"),
        legend,
        t: exact_span(t),
        panel: Panel {
            y_range: padded(d, 0.08),
            y_desc: "Rudder angle δ [deg]",
            curves: delta,
            zero_line: true,
        },
        max_rudder_deg,
    };
    write_figure(dir, RUDDER, &fig)
}

/// Writes `gains.png` / `gains.svg` (Fig. 8): k0..k5 in six panels (they span five decades, so
/// each gets its own axis and unit) against the DE generation or time.
pub fn write_gains(
    dir: &Path,
    scenario: &str,
    axis: GainAxis,
    series: &[GainSeries<'_>],
) -> Result<()> {
    let panels: Vec<Panel> = (0..6)
        .map(|k| {
            let curves: Vec<Curve> = series
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    let pts = s.points.iter().map(|p| (p.x, p.gains[k])).collect();
                    Curve::new(min_max_decimate(pts, MAX_TIME_POINTS), series_pen(i))
                })
                .collect();
            let y = bounds_of(curves.iter().map(|c| c.points.as_slice()))
                .map_or(DataRange { lo: 0.0, hi: 1.0 }, |b| b.1);
            Panel {
                y_range: padded(y, 0.08),
                y_desc: GAIN_LABELS[k],
                curves,
                zero_line: false,
            }
        })
        .collect();
    let x = bounds_of(
        panels
            .iter()
            .flat_map(|p| p.curves.iter().map(|c| c.points.as_slice())),
    )
    .ok_or_else(|| no_data(GAINS, series.is_empty()))?
    .0;
    let legend = series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let any = panels.iter().any(|p| has_finite(&p.curves[i].points));
            let label = if any {
                s.label.to_string()
            } else {
                format!("{} (no data)", s.label)
            };
            LegendEntry::line(label, series_pen(i))
        })
        .collect();
    let (what, x_desc) = match axis {
        GainAxis::Generation => ("generation", "Generation"),
        GainAxis::Time => ("time", "Time t [s]"),
    };
    let fig = GainsFigure {
        title: format!("ISMC gains k₀…k₅ vs {what} — {scenario}"),
        integer_x: axis == GainAxis::Generation,
        legend,
        x_desc,
        x_range: exact_span(x),
        panels,
    };
    write_figure(dir, GAINS, &fig)
}

/// Writes `<stem>.png` / `<stem>.svg` of `about`: the subject's J against each other
/// controller of `pairs` over the same runs (`voyages.png` for `adapt --voyages`, `robust.png`
/// for a robust tune's fresh seas). Left, one dot per run (the other's J across, the subject's
/// up, equal ranges: below the diagonal the subject did better); right, each comparison's
/// differences subject − other in ascending order, with their mean dashed, so both how many
/// runs favour the subject and how heavy the tail is can be seen. Pair `i` takes palette
/// colour `i + 1`.
pub fn write_paired(dir: &Path, about: &PairedAbout<'_>, pairs: &[PairedRuns<'_>]) -> Result<()> {
    let stem = about.stem;
    let mut dots = Vec::new();
    let mut sorted = Vec::new();
    let mut means = Vec::new();
    let mut legend = Vec::new();
    let mut runs = 0;
    for (i, p) in pairs.iter().enumerate() {
        let color = PALETTE[(i + 1) % PALETTE.len()];
        let points: Vec<(f64, f64)> = p
            .versus_j
            .iter()
            .zip(p.subject_j)
            .map(|(&v, &s)| (v, s))
            .filter(|&q| finite(q))
            .collect();
        let mut differences: Vec<f64> = points.iter().map(|(v, s)| s - v).collect();
        differences.sort_by(f64::total_cmp);
        runs = runs.max(points.len());
        let line = Pen {
            color,
            width: 2,
            dash: Dash::Solid,
        };
        legend.push(LegendEntry::marker(
            with_no_data(
                format!(
                    "vs {}: mean {:+.1}, 95 % CI [{:+.1}, {:+.1}], {} lower on {} of {}",
                    p.versus,
                    p.mean,
                    p.ci95[0],
                    p.ci95[1],
                    about.subject,
                    p.wins,
                    points.len()
                ),
                &points,
            ),
            Marker::Dot(color),
        ));
        sorted.push(Curve::new(
            (1..)
                .zip(&differences)
                .map(|(k, &d)| (f64::from(k), d))
                .collect(),
            line,
        ));
        if p.mean.is_finite() {
            let dashed = Pen {
                dash: Dash::Dashed(12, 6),
                ..line
            };
            means.push((dashed, p.mean));
        }
        dots.push((Marker::Dot(color), points));
    }
    let (jx, jy) = bounds_of(dots.iter().map(|(_, points)| points.as_slice()))
        .ok_or_else(|| no_data(stem, pairs.is_empty()))?;
    let j = DataRange {
        lo: jx.lo.min(jy.lo),
        hi: jx.hi.max(jy.hi),
    };
    let (ranks, d) = bounds_of(sorted.iter().map(|c| c.points.as_slice()))
        .ok_or_else(|| no_data(stem, pairs.is_empty()))?;
    let PairedAbout {
        subject, others, ..
    } = *about;
    let fig = PairedRunsFigure {
        title: format!(
            "{} against {others} gains over {runs} {} — {}",
            capitalised(subject),
            about.runs,
            about.scenario
        ),
        legend,
        descs: [
            format!("J of the {others} gains"),
            format!("J of the {subject} gains"),
            format!("{}, ordered by the difference", capitalised(about.runs)),
            format!("J {subject} − J {others}"),
        ],
        dots,
        j_range: padded(j, 0.04),
        sorted,
        means,
        rank_range: (ranks.lo - 0.5)..(ranks.hi + 0.5),
        difference_range: padded(include_zero(d), 0.05),
    };
    write_figure(dir, stem, &fig)
}

/// `text` with its first letter upper case, for a title or an axis.
fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

/// Writes the three figures of one or more closed-loop runs: trajectory, errors and rudder.
pub fn write_run_figures(
    dir: &Path,
    scenario_name: &str,
    path: &PathSpec,
    series: &[Series<'_>],
    max_rudder_deg: f64,
) -> Result<()> {
    write_trajectory(dir, scenario_name, path, series)?;
    write_errors(dir, scenario_name, series)?;
    write_rudder(dir, scenario_name, series, max_rudder_deg)
}
