//! Report figures in the style of the source paper's Figs. 4–8.
//!
//! | file            | paper  | content                                                        |
//! |-----------------|--------|----------------------------------------------------------------|
//! | `fitness.*`     | Fig. 4 | best (and mean) cost J per DE generation                       |
//! | `trajectory.*`  | Fig. 5 | reference path and ship tracks, east y [m] right, north x [m] up |
//! | `errors.*`      | Fig. 6 | cross-track error y_e [m] and heading error φ_e [deg] vs t [s] |
//! | `rudder.*`      | Fig. 7 | rudder angle δ [deg] vs t [s] with the ±δ_max limits           |
//! | `gains.*`       | Fig. 8 | k0..k5 vs DE generation (offline) or vs t [s] (online)         |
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

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::model::path::PathSpec;
use crate::numerics::error::{Error, Result};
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
    pub gains: [f64; 6],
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
    let starts: Vec<(f64, f64)> = tracks
        .iter()
        .filter_map(|t| t.iter().copied().find(|p| finite(*p)))
        .collect();

    let mut legend = vec![LegendEntry::line("Reference path".into(), REFERENCE_PEN)];
    if !waypoints.is_empty() {
        legend.push(LegendEntry::marker("Waypoints".into(), Marker::Waypoint));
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
            .map_or(Bounds { lo: -1.0, hi: 1.0 }, |b| b.1)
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
    let d = Bounds {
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
                .map_or(Bounds { lo: 0.0, hi: 1.0 }, |b| b.1);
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

// ---------------------------------------------------------------------------------------------
// Data preparation

/// Most points drawn per time series: about two per pixel column of the plot, which is what
/// min/max thinning needs to keep the envelope.
const MAX_TIME_POINTS: usize = 2400;
/// Most points drawn per ship track: a few pixels apart at report size.
const MAX_XY_POINTS: usize = 4000;

const GAIN_LABELS: [&str; 6] = [
    "k₀ [1/m]",
    "k₁ [m/s]",
    "k₂ [rad/s]",
    "k₃ [1/s]",
    "k₄ [1/s²]",
    "k₅ [s]",
];

/// Points in data coordinates.
type Points = Vec<(f64, f64)>;

/// A line to draw, in data coordinates; non-finite points split it into pieces.
struct Curve {
    points: Points,
    pen: Pen,
}

impl Curve {
    fn new(points: Vec<(f64, f64)>, pen: Pen) -> Self {
        Curve { points, pen }
    }
}

/// Finite extent of some values.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    lo: f64,
    hi: f64,
}

fn finite(p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

fn has_finite(points: &[(f64, f64)]) -> bool {
    points.iter().any(|p| finite(*p))
}

/// The x and y extents of all finite points, or `None` when there is none.
fn bounds_of<'p>(sets: impl IntoIterator<Item = &'p [(f64, f64)]>) -> Option<(Bounds, Bounds)> {
    let mut out: Option<(Bounds, Bounds)> = None;
    for &(x, y) in sets.into_iter().flatten() {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        out = Some(match out {
            None => (Bounds { lo: x, hi: x }, Bounds { lo: y, hi: y }),
            Some((bx, by)) => (
                Bounds {
                    lo: bx.lo.min(x),
                    hi: bx.hi.max(x),
                },
                Bounds {
                    lo: by.lo.min(y),
                    hi: by.hi.max(y),
                },
            ),
        });
    }
    out
}

/// `b` widened by `frac` of its span on each side; a single value gets a visible range.
fn padded(b: Bounds, frac: f64) -> Range<f64> {
    let span = b.hi - b.lo;
    if span > 1e-12 * b.hi.abs().max(b.lo.abs()) && span > 0.0 {
        (b.lo - frac * span)..(b.hi + frac * span)
    } else {
        let pad = if b.lo == 0.0 { 1.0 } else { 0.05 * b.lo.abs() };
        (b.lo - pad)..(b.hi + pad)
    }
}

/// A time or generation axis: exactly the recorded span, so the curves start and end at the
/// frame; ±1 around a single value.
fn exact_span(b: Bounds) -> Range<f64> {
    if b.hi > b.lo {
        b.lo..b.hi
    } else {
        (b.lo - 1.0)..(b.hi + 1.0)
    }
}

/// Error axes keep zero in view: "how far from zero" is what the reader looks for.
fn include_zero(b: Bounds) -> Bounds {
    Bounds {
        lo: b.lo.min(0.0),
        hi: b.hi.max(0.0),
    }
}

fn no_data(figure: &str, no_series: bool) -> Error {
    if no_series {
        Error::Runtime(format!("{figure} figure: no series given"))
    } else {
        Error::Runtime(format!(
            "{figure} figure: nothing to draw (every series is empty or has only NaN/infinite samples)"
        ))
    }
}

fn with_no_data(label: String, points: &[(f64, f64)]) -> String {
    if has_finite(points) {
        label
    } else {
        format!("{label} (no data)")
    }
}

/// One curve per run of `value` against t, thinned for drawing.
fn time_curves(
    series: &[Series<'_>],
    value: impl Fn(&crate::sim::TrajectoryRow) -> f64,
) -> Vec<Curve> {
    series
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let pts = s.traj.rows.iter().map(|r| (r.t, value(r))).collect();
            Curve::new(min_max_decimate(pts, MAX_TIME_POINTS), series_pen(i))
        })
        .collect()
}

fn series_legend(series: &[Series<'_>], curves: &[Curve]) -> Vec<LegendEntry> {
    series
        .iter()
        .zip(curves)
        .map(|(s, c)| LegendEntry::line(with_no_data(s.label.into(), &c.points), c.pen))
        .collect()
}

/// Keeps at most about `max` points of a time series: per bucket of consecutive samples the
/// minimum and the maximum of y, in their original order, so oscillations keep their envelope.
/// Non-finite samples stay where they are (they mark gaps).
fn min_max_decimate(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    let bucket = points.len().div_ceil(max.max(2) / 2);
    if bucket <= 2 {
        return points;
    }
    let mut out = Vec::with_capacity(max + 16);
    for chunk in points.chunks(bucket) {
        let mut lo: Option<usize> = None;
        let mut hi: Option<usize> = None;
        for (i, p) in chunk.iter().enumerate() {
            if !finite(*p) {
                // Flush what came before the gap, keep the gap, restart the bucket.
                push_extremes(&mut out, chunk, lo.take(), hi.take());
                out.push(*p);
                continue;
            }
            if lo.is_none_or(|j| p.1 < chunk[j].1) {
                lo = Some(i);
            }
            if hi.is_none_or(|j| p.1 > chunk[j].1) {
                hi = Some(i);
            }
        }
        push_extremes(&mut out, chunk, lo, hi);
    }
    if let Some(last) = points.last() {
        if out.last() != Some(last) && finite(*last) {
            out.push(*last);
        }
    }
    out
}

fn push_extremes(
    out: &mut Vec<(f64, f64)>,
    chunk: &[(f64, f64)],
    a: Option<usize>,
    b: Option<usize>,
) {
    match (a, b) {
        (Some(a), Some(b)) if a == b => out.push(chunk[a]),
        (Some(a), Some(b)) => {
            out.push(chunk[a.min(b)]);
            out.push(chunk[a.max(b)]);
        }
        _ => {}
    }
}

/// Keeps every k-th point of a plane track (and the last one), at most about `max`.
fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    let stride = points.len().div_ceil(max.max(1));
    if stride <= 1 {
        return points;
    }
    let mut out: Vec<(f64, f64)> = points
        .iter()
        .enumerate()
        .filter(|(i, p)| i % stride == 0 || !finite(**p))
        .map(|(_, p)| *p)
        .collect();
    if let Some(last) = points.last() {
        if out.last() != Some(last) {
            out.push(*last);
        }
    }
    out
}

/// The reference path in (east, north) and the polyline's waypoints.
fn reference_path(path: &PathSpec, tracks: &[Vec<(f64, f64)>]) -> Result<(Points, Points)> {
    // Validates the path the same way the simulator does.
    path.legs::<f64>()?;
    let track_points = || tracks.iter().flatten().copied().filter(|p| finite(*p));
    // Along-track extent of the tracks on the line through `p` (north, east) heading `h` [rad].
    let along = |p: [f64; 2], h: f64| -> Option<Bounds> {
        let (s, c) = h.sin_cos();
        track_points()
            .map(|(e, n)| (n - p[0]) * c + (e - p[1]) * s)
            .fold(None, |b, d| {
                Some(b.map_or(Bounds { lo: d, hi: d }, |b: Bounds| Bounds {
                    lo: b.lo.min(d),
                    hi: b.hi.max(d),
                }))
            })
    };
    let at = |p: [f64; 2], h: f64, d: f64| (p[1] + d * h.sin(), p[0] + d * h.cos());
    Ok(match path {
        PathSpec::Circle {
            center_m, radius_m, ..
        } => {
            let n = 720;
            let pts = (0..=n)
                .map(|i| {
                    let a = std::f64::consts::TAU * f64::from(i) / f64::from(n);
                    (
                        center_m[1] + radius_m * a.sin(),
                        center_m[0] + radius_m * a.cos(),
                    )
                })
                .collect();
            (pts, Vec::new())
        }
        PathSpec::Line {
            point_m,
            heading_deg,
        } => {
            let h = heading_deg.to_radians();
            let b = along(*point_m, h).unwrap_or(Bounds { lo: 0.0, hi: 0.0 });
            let pad = (0.05 * (b.hi - b.lo)).max(50.0);
            (
                vec![at(*point_m, h, b.lo - pad), at(*point_m, h, b.hi + pad)],
                Vec::new(),
            )
        }
        PathSpec::Polyline { waypoints_m } => {
            let mut pts: Vec<(f64, f64)> = waypoints_m.iter().map(|w| (w[1], w[0])).collect();
            let marks = pts.clone();
            if let [.., a, b] = waypoints_m.as_slice() {
                let h = (b[1] - a[1]).atan2(b[0] - a[0]);
                let leg = (b[0] - a[0]).hypot(b[1] - a[1]);
                if let Some(ext) = along(*a, h) {
                    if ext.hi > leg {
                        pts.push(at(*a, h, ext.hi + 0.02 * ext.hi));
                    }
                }
            }
            (pts, marks)
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Styling

/// Okabe–Ito palette (dark blue first: the first series is usually the one the text is about).
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];
/// Solid, dashed, dotted, long-dashed: what tells the series apart in greyscale.
const DASHES: [Dash; 4] = [
    Dash::Solid,
    Dash::Dashed(12, 6),
    Dash::Dashed(3, 4),
    Dash::Dashed(22, 6),
];
/// Fitness runs: the mean J is dotted, so best-J lines avoid the dotted pattern.
const BEST_DASHES: [Dash; 3] = [Dash::Solid, Dash::Dashed(12, 6), Dash::Dashed(22, 6)];

/// A wide light band under the tracks: a track that follows the path exactly stays visible on
/// top of it, and the path stays visible around it.
const REFERENCE_PEN: Pen = Pen {
    color: RGBColor(175, 175, 175),
    width: 7,
    dash: Dash::Solid,
};
const LIMIT_PEN: Pen = Pen {
    color: RGBColor(0, 0, 0),
    width: 1,
    dash: Dash::Dashed(8, 5),
};
const ZERO_PEN: Pen = Pen {
    color: RGBColor(120, 120, 120),
    width: 1,
    dash: Dash::Solid,
};
const GRID: RGBColor = RGBColor(222, 222, 222);

/// The figure size [px] of both outputs.
const SIZE: (u32, u32) = (1200, 800);
/// The PNG is drawn this many times larger, then averaged down (anti-aliasing).
const SUPERSAMPLE: u32 = 2;

/// Font sizes at output scale [px].
const TITLE_PT: u32 = 26;
const LEGEND_PT: u32 = 18;
const DESC_PT: u32 = 20;
const TICK_PT: u32 = 17;
const SMALL_DESC_PT: u32 = 16;
const SMALL_TICK_PT: u32 = 14;

/// The registered name of the embedded font: plotters' `FontFamily::SansSerif` looks it up.
const FONT: &str = "sans-serif";

#[derive(Debug, Clone, Copy)]
enum Dash {
    Solid,
    /// Dash and gap lengths at output scale [px].
    Dashed(u32, u32),
}

#[derive(Debug, Clone, Copy)]
struct Pen {
    color: RGBColor,
    /// Stroke width at output scale [px].
    width: u32,
    dash: Dash,
}

fn series_pen(i: usize) -> Pen {
    Pen {
        color: PALETTE[i % PALETTE.len()],
        width: 2,
        dash: DASHES[i % DASHES.len()],
    }
}

/// Sizes for one rendering: the SVG is drawn at scale 1, the PNG at [`SUPERSAMPLE`].
#[derive(Debug, Clone, Copy)]
struct Theme {
    scale: u32,
    /// Drawn by plotters' own rasteriser (not an SVG viewer).
    bitmap: bool,
}

impl Theme {
    fn px(self, v: u32) -> u32 {
        v * self.scale
    }
    fn pxi(self, v: u32) -> i32 {
        i32::try_from(self.px(v)).unwrap_or(i32::MAX)
    }
    fn font(self, size: u32) -> TextStyle<'static> {
        TextStyle::from((FONT, f64::from(self.px(size))).into_font())
    }
    /// How far to move vertically centred text down [px]. Plotters' ab_glyph path centres the
    /// font's whole line box, which puts digits and capitals about a fifth of the font size
    /// above the tick or legend line they label; SVG viewers centre on the x-height already.
    fn text_shift(self, size: u32) -> i32 {
        if self.bitmap {
            i32::try_from(self.px(size) / 5).unwrap_or(0)
        } else {
            0
        }
    }
    fn style(self, pen: Pen) -> ShapeStyle {
        ShapeStyle {
            color: pen.color.to_rgba(),
            filled: false,
            stroke_width: self.px(pen.width),
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Marker {
    Start,
    Waypoint,
}

#[derive(Debug, Clone)]
enum Glyph {
    Line(Pen),
    Marker(Marker),
}

#[derive(Debug, Clone)]
struct LegendEntry {
    label: String,
    glyph: Glyph,
}

impl LegendEntry {
    fn line(label: String, pen: Pen) -> Self {
        LegendEntry {
            label,
            glyph: Glyph::Line(pen),
        }
    }
    fn marker(label: String, marker: Marker) -> Self {
        LegendEntry {
            label,
            glyph: Glyph::Marker(marker),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Rendering

/// A drawing failure, as text (plotters' error type depends on the backend).
struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

type Drawn<T = ()> = std::result::Result<T, DrawError>;

/// A figure with its data prepared; drawn once per output.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn;
}

/// Registers the embedded font once per process.
fn ensure_font() -> Result<()> {
    static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::Runtime(
            "the embedded font (assets/DejaVuSans.ttf) could not be parsed".into(),
        ))
    }
}

/// Draws `fig` into `<dir>/<name>.svg` and `<dir>/<name>.png`. Both are rendered in memory
/// first, so a failed drawing leaves no half-written file behind.
fn write_figure(dir: &Path, name: &str, fig: &impl Figure) -> Result<()> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let failed = |what: &Path, e: DrawError| {
        Error::Runtime(format!(
            "{}: cannot draw the figure: {}",
            what.display(),
            e.0
        ))
    };

    let svg_path = dir.join(format!("{name}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        fig.draw(
            &root,
            Theme {
                scale: 1,
                bitmap: false,
            },
        )
        .and_then(|()| Ok(root.present()?))
        .map_err(|e| failed(&svg_path, e))?;
    }
    std::fs::write(&svg_path, svg).map_err(|e| Error::io(&svg_path, e))?;

    let png_path = dir.join(format!("{name}.png"));
    let (w, h) = SIZE;
    let big_size = (w * SUPERSAMPLE, h * SUPERSAMPLE);
    let mut big = vec![255u8; 3 * pixels(big_size)];
    {
        let root = BitMapBackend::with_buffer(&mut big, big_size).into_drawing_area();
        fig.draw(
            &root,
            Theme {
                scale: SUPERSAMPLE,
                bitmap: true,
            },
        )
        .and_then(|()| Ok(root.present()?))
        .map_err(|e| failed(&png_path, e))?;
    }
    let small = downsample(&big, SIZE, SUPERSAMPLE);
    save_png(&png_path, &small)
}

fn pixels((w, h): (u32, u32)) -> usize {
    usize::try_from(u64::from(w) * u64::from(h)).unwrap_or(usize::MAX)
}

/// Averages `s` × `s` blocks of an RGB image of `s·w` × `s·h` pixels.
fn downsample(src: &[u8], (w, h): (u32, u32), s: u32) -> Vec<u8> {
    let (w, h, s) = (w as usize, h as usize, s as usize);
    let big_w = w * s;
    let n = u32::try_from(s * s).unwrap_or(1);
    let mut out = vec![0u8; 3 * w * h];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..s {
                    let row = (y * s + dy) * big_w;
                    for dx in 0..s {
                        sum += u32::from(src[3 * (row + x * s + dx) + c]);
                    }
                }
                out[3 * (y * w + x) + c] = u8::try_from((sum + n / 2) / n).unwrap_or(u8::MAX);
            }
        }
    }
    out
}

/// Encodes an RGB buffer of [`SIZE`] as PNG (through plotters' own encoder).
fn save_png(path: &Path, rgb: &[u8]) -> Result<()> {
    let mut backend = BitMapBackend::new(path, SIZE);
    let io = |e: &dyn std::fmt::Display| Error::io(path, std::io::Error::other(e.to_string()));
    backend.blit_bitmap((0, 0), SIZE, rgb).map_err(|e| io(&e))?;
    backend.present().map_err(|e| io(&e))
}

/// Fills the canvas, draws the title and the legend strip under it, and returns the area left
/// for the charts. The legend sits outside the plots so it never hides a curve.
fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    th: Theme,
    title: &str,
    legend: &[LegendEntry],
) -> Drawn<DrawingArea<DB, Shift>> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (head, rest) = root.split_vertically(th.px(48));
    let center = Pos::new(HPos::Center, VPos::Center);
    head.draw_text(
        title,
        &th.font(TITLE_PT).pos(center),
        (
            i32::try_from(w / 2).unwrap_or(0),
            th.pxi(26) + th.text_shift(TITLE_PT),
        ),
    )?;

    let font = th.font(LEGEND_PT).pos(Pos::new(HPos::Left, VPos::Center));
    let glyph_w = th.px(44);
    let gap = th.px(8);
    let spacing = th.px(30);
    let side = th.px(40);
    let mut rows: Vec<Vec<(usize, u32)>> = vec![Vec::new()];
    let mut row_w = 0;
    for (i, e) in legend.iter().enumerate() {
        let (text_w, _) = rest.estimate_text_size(&e.label, &font)?;
        let item = glyph_w + gap + text_w;
        let needed = if row_w == 0 {
            item
        } else {
            row_w + spacing + item
        };
        if row_w > 0 && needed + 2 * side > w {
            rows.push(Vec::new());
            row_w = item;
        } else {
            row_w = needed;
        }
        if let Some(r) = rows.last_mut() {
            r.push((i, item));
        }
    }
    rows.retain(|r| !r.is_empty());
    let row_h = th.px(30);
    let strip_h = row_h * u32::try_from(rows.len()).unwrap_or(0) + th.px(6);
    let (strip, body) = rest.split_vertically(strip_h);
    for (r, row) in rows.iter().enumerate() {
        let total: u32 = row.iter().map(|(_, iw)| iw).sum::<u32>()
            + spacing * u32::try_from(row.len().saturating_sub(1)).unwrap_or(0);
        let mut x = i32::try_from(w.saturating_sub(total) / 2).unwrap_or(0);
        let y = i32::try_from(row_h * u32::try_from(r).unwrap_or(0) + row_h / 2).unwrap_or(0);
        let text_y = y + th.text_shift(LEGEND_PT);
        for &(i, item_w) in row {
            let e = &legend[i];
            draw_glyph(&strip, th, &e.glyph, (x, y), glyph_w)?;
            let tx = x + i32::try_from(glyph_w + gap).unwrap_or(0);
            strip.draw_text(&e.label, &font, (tx, text_y))?;
            x += i32::try_from(item_w + spacing).unwrap_or(0);
        }
    }
    Ok(body)
}

fn draw_glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: Theme,
    glyph: &Glyph,
    (x, y): (i32, i32),
    width: u32,
) -> Drawn {
    let x1 = x + i32::try_from(width).unwrap_or(0);
    match glyph {
        Glyph::Line(pen) => match pen.dash {
            Dash::Solid => area.draw(&PathElement::new(vec![(x, y), (x1, y)], th.style(*pen)))?,
            Dash::Dashed(on, off) => area.draw(&DashedPathElement::new(
                vec![(x, y), (x1, y)],
                th.px(on),
                th.px(off),
                th.style(*pen),
            ))?,
        },
        Glyph::Marker(m) => draw_marker(area, th, *m, ((x + x1) / 2, y))?,
    }
    Ok(())
}

/// Draws a marker centred on a pixel of `area`.
fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    th: Theme,
    marker: Marker,
    at: CT::From,
) -> Drawn
where
    CT::From: Clone,
{
    match marker {
        Marker::Start => {
            area.draw(&Circle::new(at.clone(), th.px(7), WHITE.filled()))?;
            area.draw(&Circle::new(
                at.clone(),
                th.px(7),
                BLACK.stroke_width(th.px(2)),
            ))?;
            area.draw(&Circle::new(at, th.px(3), BLACK.filled()))?;
        }
        Marker::Waypoint => {
            let r = th.pxi(5);
            let square = EmptyElement::at(at)
                + Rectangle::new([(-r, -r), (r, r)], WHITE.filled())
                + Rectangle::new([(-r, -r), (r, r)], BLACK.stroke_width(th.px(2)));
            area.draw(&square)?;
        }
    }
    Ok(())
}

/// How one chart's axes are labelled.
struct AxesSpec<'s> {
    x_desc: &'s str,
    y_desc: &'s str,
    /// False for the upper panels of a stack: the shared time axis is labelled once, below.
    x_labels: bool,
    /// Smaller fonts and label areas for a grid of small panels.
    compact: bool,
    y_log: bool,
    /// Generations: no tick between two integers.
    x_integer: bool,
    /// The same tick spacing on both axes (an equal-scale map).
    same_step: bool,
}

impl AxesSpec<'_> {
    fn left(&self, th: Theme) -> u32 {
        th.px(if self.compact { 74 } else { 86 })
    }
    fn bottom(&self, th: Theme) -> u32 {
        match (self.x_labels, self.compact) {
            (false, _) => th.px(10),
            (true, true) => th.px(52),
            (true, false) => th.px(64),
        }
    }
    fn margins(th: Theme) -> [u32; 4] {
        // top, bottom, left, right
        [th.px(8), th.px(6), th.px(10), th.px(28)]
    }
    /// The plotting area (inside the axes) of a chart built on an area of `dim` pixels.
    fn plot_px(&self, th: Theme, dim: (u32, u32)) -> (u32, u32) {
        let [t, b, l, r] = Self::margins(th);
        (
            dim.0.saturating_sub(l + r + self.left(th)),
            dim.1.saturating_sub(t + b + self.bottom(th)),
        )
    }
}

type Chart<'a, DB, X, Y> = ChartContext<
    'a,
    DB,
    Cartesian2d<<X as AsRangedCoord>::CoordDescType, <Y as AsRangedCoord>::CoordDescType>,
>;

/// The shared chart setup: margins, label areas, grid, tick labels, axis titles and the frame.
fn axes<'a, DB, X, Y>(
    area: &'a DrawingArea<DB, Shift>,
    th: Theme,
    spec: &AxesSpec<'_>,
    x: X,
    y: Y,
) -> Drawn<Chart<'a, DB, X, Y>>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let [t, b, l, r] = AxesSpec::margins(th);
    let mut chart = ChartBuilder::on(area)
        .margin_top(t)
        .margin_bottom(b)
        .margin_left(l)
        .margin_right(r)
        .x_label_area_size(spec.bottom(th))
        .y_label_area_size(spec.left(th))
        .build_cartesian_2d(x, y)?;
    let (pw, ph) = spec.plot_px(th, area.dim_in_pixel());
    // About one tick label per 100 px across (70 in small panels) and 40 px up.
    let across = th.px(if spec.compact { 70 } else { 100 });
    let mut nx = usize::try_from(pw / across).unwrap_or(3).clamp(3, 11);
    let mut ny = usize::try_from(ph / th.px(40)).unwrap_or(3).clamp(3, 11);
    let xr = chart.x_range();
    let yr = chart.y_range();
    if spec.x_integer {
        while nx > 2 && tick_step(xr.start, xr.end, nx) < 1.0 {
            nx -= 1;
        }
    }
    let mut x_step = tick_step(xr.start, xr.end, nx);
    let mut y_step = tick_step(yr.start, yr.end, ny);
    if spec.same_step {
        // Asking for exactly as many labels as the coarser step gives makes plotters pick it.
        let step = x_step.max(y_step);
        (x_step, y_step) = (step, step);
        nx = tick_count(xr.start, xr.end, step);
        ny = tick_count(yr.start, yr.end, step);
    }
    let fmt_x = |v: &f64| {
        if spec.x_labels {
            fmt_tick(*v, x_step)
        } else {
            String::new()
        }
    };
    let fmt_y = |v: &f64| {
        if spec.y_log {
            fmt_log_tick(*v)
        } else {
            fmt_tick(*v, y_step)
        }
    };
    let (desc_pt, tick_pt) = if spec.compact {
        (SMALL_DESC_PT, SMALL_TICK_PT)
    } else {
        (DESC_PT, TICK_PT)
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(nx)
        .y_labels(ny)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(th.px(1)))
        .axis_style(BLACK.stroke_width(th.px(1)))
        .set_all_tick_mark_size(th.px(5))
        .y_label_offset(th.text_shift(tick_pt))
        .label_style(th.font(tick_pt))
        .axis_desc_style(th.font(desc_pt))
        .x_label_formatter(&fmt_x)
        .y_label_formatter(&fmt_y)
        .y_desc(spec.y_desc);
    if spec.x_labels {
        mesh.x_desc(spec.x_desc);
    }
    mesh.draw()?;
    chart.plotting_area().draw(&Rectangle::new(
        [(xr.start, yr.start), (xr.end, yr.end)],
        BLACK.stroke_width(th.px(1)),
    ))?;
    Ok(chart)
}

/// Draws a curve, one piece per run of finite points; a lone point (a one-generation history,
/// a sample between two gaps) becomes a dot, since a one-point line draws nothing.
fn draw_curve<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    th: Theme,
    pen: Pen,
    points: &[(f64, f64)],
) -> Drawn
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let style = th.style(pen);
    for piece in points.split(|p| !finite(*p)).filter(|s| !s.is_empty()) {
        if let [p] = piece {
            let dot = Circle::new(*p, th.px(pen.width + 2), pen.color.filled());
            chart.draw_series(std::iter::once(dot))?;
            continue;
        }
        let pts = piece.iter().copied();
        match pen.dash {
            Dash::Solid => {
                chart.draw_series(LineSeries::new(pts, style))?;
            }
            Dash::Dashed(on, off) => {
                chart.draw_series(DashedLineSeries::new(pts, th.px(on), th.px(off), style))?;
            }
        }
    }
    Ok(())
}

/// A horizontal line across the chart at `y`.
fn draw_hline<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    th: Theme,
    pen: Pen,
    x: &Range<f64>,
    y: f64,
) -> Drawn
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    draw_curve(chart, th, pen, &[(x.start, y), (x.end, y)])
}

/// Tick spacing plotters will choose for `n` labels over `[a, b]`: the smallest 1-2-5 step that
/// gives at most `n` ticks. The label formatter needs it to print a consistent number of
/// decimals (plotters' own formatter prints "500.0" and "0.00150000").
fn tick_step(a: f64, b: f64, n: usize) -> f64 {
    let (lo, hi) = (a.min(b), a.max(b));
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return 1.0;
    }
    let mut step = 10f64.powf(span.log10().ceil() + 1.0);
    for _ in 0..64 {
        let mut smaller = None;
        for m in [0.5, 0.2, 0.1] {
            if tick_count(lo, hi, step * m) <= n {
                smaller = Some(step * m);
            }
        }
        match smaller {
            Some(s) if s < step => step = s,
            _ => break,
        }
    }
    step
}

/// Number of multiples of `step` in `[a, b]`.
fn tick_count(a: f64, b: f64, step: f64) -> usize {
    let (lo, hi) = (a.min(b), a.max(b));
    let (first, last) = ((lo / step).ceil(), (hi / step).floor());
    let mut n = 0;
    let mut k = first;
    // Counting instead of casting; capped, since only "more than the labels asked for" matters.
    while k <= last && n < 1000 {
        n += 1;
        k += 1.0;
    }
    n
}

/// A linear-axis tick label with the decimals the step needs, and a true minus sign.
fn fmt_tick(v: f64, step: f64) -> String {
    let mut decimals = 0;
    let mut s = step;
    while s < 0.999_999 && decimals < 12 {
        s *= 10.0;
        decimals += 1;
    }
    let v = if v.abs() < 1e-9 * step { 0.0 } else { v };
    format!("{v:.decimals$}").replace('-', "\u{2212}")
}

/// A log-axis tick label: plain numbers for 0.01..10⁴, else m×10ⁿ with superscripts.
fn fmt_log_tick(v: f64) -> String {
    if (1e-2..1e4).contains(&v) {
        return fmt_plain(v);
    }
    let sci = format!("{v:.2e}");
    let (mantissa, exponent) = sci.split_once('e').unwrap_or((&sci, "0"));
    let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
    let exponent: String = exponent
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            '9' => '⁹',
            other => other,
        })
        .collect();
    if mantissa == "1" {
        format!("10{exponent}")
    } else {
        format!("{mantissa}×10{exponent}")
    }
}

/// A number with up to 4 significant decimals, trailing zeros dropped.
fn fmt_plain(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    s.replace('-', "\u{2212}")
}

// ---------------------------------------------------------------------------------------------
// The figures

struct FitnessFigure {
    title: String,
    legend: Vec<LegendEntry>,
    curves: Vec<Curve>,
    x_range: Range<f64>,
    y_range: Range<f64>,
    log: bool,
}

impl Figure for FitnessFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec {
            x_desc: "Generation",
            y_desc: "Cost J",
            x_labels: true,
            compact: false,
            y_log: self.log,
            x_integer: true,
            same_step: false,
        };
        let x = self.x_range.clone();
        if self.log {
            let mut chart = axes(&body, th, &spec, x, self.y_range.clone().log_scale())?;
            for c in &self.curves {
                // Non-positive values have no place on a log axis; they become gaps.
                let pts: Vec<_> = c
                    .points
                    .iter()
                    .map(|&(g, j)| if j > 0.0 { (g, j) } else { (g, f64::NAN) })
                    .collect();
                draw_curve(&mut chart, th, c.pen, &pts)?;
            }
        } else {
            let mut chart = axes(&body, th, &spec, x, self.y_range.clone())?;
            for c in &self.curves {
                draw_curve(&mut chart, th, c.pen, &c.points)?;
            }
        }
        Ok(())
    }
}

struct TrajectoryFigure {
    title: String,
    legend: Vec<LegendEntry>,
    reference: Vec<(f64, f64)>,
    waypoints: Vec<(f64, f64)>,
    curves: Vec<Curve>,
    starts: Vec<(f64, f64)>,
    east: Range<f64>,
    north: Range<f64>,
}

impl Figure for TrajectoryFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec {
            x_desc: "East y [m]",
            y_desc: "North x [m]",
            x_labels: true,
            compact: false,
            y_log: false,
            x_integer: false,
            same_step: true,
        };
        let (east, north) = equal_scale(
            &self.east,
            &self.north,
            spec.plot_px(th, body.dim_in_pixel()),
        );
        let mut chart = axes(&body, th, &spec, east, north)?;
        draw_curve(&mut chart, th, REFERENCE_PEN, &self.reference)?;
        for w in &self.waypoints {
            draw_marker(chart.plotting_area(), th, Marker::Waypoint, *w)?;
        }
        for c in &self.curves {
            draw_curve(&mut chart, th, c.pen, &c.points)?;
        }
        for s in &self.starts {
            draw_marker(chart.plotting_area(), th, Marker::Start, *s)?;
        }
        Ok(())
    }
}

/// Widens one of the ranges so that a metre is as long on both axes of a `px` plot.
fn equal_scale(x: &Range<f64>, y: &Range<f64>, px: (u32, u32)) -> (Range<f64>, Range<f64>) {
    let (pw, ph) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let (wx, wy) = (x.end - x.start, y.end - y.start);
    let per_px = (wx / pw).max(wy / ph);
    let (cx, cy) = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
    let (hx, hy) = (per_px * pw / 2.0, per_px * ph / 2.0);
    ((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
}

/// One y-panel of a time-series figure.
struct Panel {
    y_range: Range<f64>,
    y_desc: &'static str,
    curves: Vec<Curve>,
    /// A reference line at y = 0 (errors, rudder); gains are never near it.
    zero_line: bool,
}

impl Panel {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        th: Theme,
        x: &Range<f64>,
        spec: AxesSpec<'_>,
        extra: impl FnOnce(
            &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        ) -> Drawn,
    ) -> Drawn {
        let spec = AxesSpec {
            y_desc: self.y_desc,
            ..spec
        };
        let mut chart = axes(area, th, &spec, x.clone(), self.y_range.clone())?;
        if self.zero_line && self.y_range.start < 0.0 && self.y_range.end > 0.0 {
            draw_hline(&mut chart, th, ZERO_PEN, x, 0.0)?;
        }
        extra(&mut chart)?;
        for c in &self.curves {
            draw_curve(&mut chart, th, c.pen, &c.points)?;
        }
        Ok(())
    }
}

struct ErrorsFigure {
    title: String,
    legend: Vec<LegendEntry>,
    t: Range<f64>,
    top: Panel,
    bottom: Panel,
}

impl Figure for ErrorsFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = |x_labels| AxesSpec {
            x_desc: "Time t [s]",
            y_desc: "",
            x_labels,
            compact: false,
            y_log: false,
            x_integer: false,
            same_step: false,
        };
        // Equal plot heights: the lower panel also holds the time axis labels.
        let (_, h) = body.dim_in_pixel();
        let extra = spec(true).bottom(th) - spec(false).bottom(th);
        let (upper, lower) = body.split_vertically(h.saturating_sub(extra) / 2);
        self.top
            .draw(&upper, th, &self.t, spec(false), |_| Ok(()))?;
        self.bottom
            .draw(&lower, th, &self.t, spec(true), |_| Ok(()))
    }
}

struct RudderFigure {
    title: String,
    legend: Vec<LegendEntry>,
    t: Range<f64>,
    panel: Panel,
    max_rudder_deg: f64,
}

impl Figure for RudderFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec {
            x_desc: "Time t [s]",
            y_desc: "",
            x_labels: true,
            compact: false,
            y_log: false,
            x_integer: false,
            same_step: false,
        };
        let limit = self.max_rudder_deg;
        self.panel.draw(&body, th, &self.t, spec, |chart| {
            draw_hline(chart, th, LIMIT_PEN, &self.t, limit)?;
            draw_hline(chart, th, LIMIT_PEN, &self.t, -limit)
        })
    }
}

struct GainsFigure {
    title: String,
    integer_x: bool,
    legend: Vec<LegendEntry>,
    x_desc: &'static str,
    x_range: Range<f64>,
    panels: Vec<Panel>,
}

impl Figure for GainsFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let (w, h) = body.dim_in_pixel();
        let spec = |x_labels| AxesSpec {
            x_desc: self.x_desc,
            y_desc: "",
            x_labels,
            compact: true,
            y_log: false,
            x_integer: self.integer_x,
            same_step: false,
        };
        let extra = spec(true).bottom(th) - spec(false).bottom(th);
        let (upper, lower) = body.split_vertically(h.saturating_sub(extra) / 2);
        let cols = |a: &DrawingArea<DB, Shift>| {
            let third = w / 3;
            let (c0, rest) = a.split_horizontally(third);
            let (c1, c2) = rest.split_horizontally(third);
            [c0, c1, c2]
        };
        let cells = cols(&upper).into_iter().chain(cols(&lower));
        for (k, (cell, panel)) in cells.zip(&self.panels).enumerate() {
            panel.draw(&cell, th, &self.x_range, spec(k >= 3), |_| Ok(()))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_step_matches_plotters_choice() {
        assert_eq!(tick_step(0.0, 1500.0, 11), 200.0);
        assert_eq!(tick_step(0.0, 1.0, 11), 0.1);
        assert_eq!(tick_step(-35.0, 35.0, 8), 10.0);
    }

    #[test]
    fn tick_labels_are_consistent() {
        assert_eq!(fmt_tick(500.0, 100.0), "500");
        assert_eq!(fmt_tick(0.5, 0.5), "0.5");
        assert_eq!(fmt_tick(-1e-17, 0.2), "0.0");
        assert_eq!(fmt_tick(-20.0, 10.0), "\u{2212}20");
        assert_eq!(fmt_log_tick(1e-5), "10⁻⁵");
        assert_eq!(fmt_log_tick(2e6), "2×10⁶");
        assert_eq!(fmt_log_tick(0.5), "0.5");
    }

    #[test]
    fn min_max_decimation_keeps_extremes_and_gaps() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                let t = f64::from(i);
                let y = if i == 5_000 {
                    f64::NAN
                } else {
                    (t * 0.9).sin()
                };
                (t, y)
            })
            .collect();
        let out = min_max_decimate(pts, 1000);
        assert!(out.len() <= 1100, "{}", out.len());
        assert!(out.iter().any(|p| p.1.is_nan()));
        let max = out
            .iter()
            .filter(|p| finite(**p))
            .map(|p| p.1)
            .fold(f64::MIN, f64::max);
        assert!(max > 0.999);
    }

    #[test]
    fn equal_scale_makes_square_pixels() {
        let (x, y) = equal_scale(&(0.0..100.0), &(0.0..100.0), (800, 400));
        let per_x = (x.end - x.start) / 800.0;
        let per_y = (y.end - y.start) / 400.0;
        assert!((per_x - per_y).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 100.0 && y.start <= 0.0 && y.end >= 100.0);
    }
}
