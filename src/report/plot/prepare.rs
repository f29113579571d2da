//! From the caller's series to drawable curves and axis ranges. Kept apart from drawing so that
//! data problems (NaN or infinite samples, empty series, far more points than pixels) are
//! settled, or reported as errors, before plotters sees anything.

use std::ops::Range;

use super::data::Series;
use super::style::{series_pen, LegendEntry, Pen};
use crate::model::path::{Leg, PathSpec};
use crate::numerics::error::{Error, Result};

/// Most points drawn per time series: about two per pixel column of the plot, which is what
/// min/max thinning needs to keep the envelope.
pub(super) const MAX_TIME_POINTS: usize = 2400;
/// Most points drawn per ship track: a few pixels apart at report size.
pub(super) const MAX_XY_POINTS: usize = 4000;

pub(super) const GAIN_LABELS: [&str; 6] = [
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
pub(super) struct Curve {
    pub(super) points: Points,
    pub(super) pen: Pen,
}

impl Curve {
    pub(super) fn new(points: Vec<(f64, f64)>, pen: Pen) -> Self {
        Curve { points, pen }
    }
}

/// Finite extent of some values.
#[derive(Debug, Clone, Copy)]
pub(super) struct DataRange {
    pub(super) lo: f64,
    pub(super) hi: f64,
}

pub(super) fn finite(p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

pub(super) fn has_finite(points: &[(f64, f64)]) -> bool {
    points.iter().any(|p| finite(*p))
}

/// The x and y extents of all finite points, or `None` when there is none.
pub(super) fn bounds_of<'p>(
    sets: impl IntoIterator<Item = &'p [(f64, f64)]>,
) -> Option<(DataRange, DataRange)> {
    let mut out: Option<(DataRange, DataRange)> = None;
    for &(x, y) in sets.into_iter().flatten() {
        if !(x.is_finite() && y.is_finite()) {
            continue;
        }
        out = Some(match out {
            None => (DataRange { lo: x, hi: x }, DataRange { lo: y, hi: y }),
            Some((bx, by)) => (
                DataRange {
                    lo: bx.lo.min(x),
                    hi: bx.hi.max(x),
                },
                DataRange {
                    lo: by.lo.min(y),
                    hi: by.hi.max(y),
                },
            ),
        });
    }
    out
}

/// `b` widened by `frac` of its span on each side; a single value gets a visible range.
pub(super) fn padded(b: DataRange, frac: f64) -> Range<f64> {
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
pub(super) fn exact_span(b: DataRange) -> Range<f64> {
    if b.hi > b.lo {
        b.lo..b.hi
    } else {
        (b.lo - 1.0)..(b.hi + 1.0)
    }
}

/// Error axes keep zero in view: "how far from zero" is what the reader looks for.
pub(super) fn include_zero(b: DataRange) -> DataRange {
    DataRange {
        lo: b.lo.min(0.0),
        hi: b.hi.max(0.0),
    }
}

pub(super) fn no_data(figure: &str, no_series: bool) -> Error {
    if no_series {
        Error::Runtime(format!("{figure} figure: no series given"))
    } else {
        Error::Runtime(format!(
            "{figure} figure: nothing to draw (every series is empty or has only NaN/infinite samples)"
        ))
    }
}

pub(super) fn with_no_data(label: String, points: &[(f64, f64)]) -> String {
    if has_finite(points) {
        label
    } else {
        format!("{label} (no data)")
    }
}

/// One curve per run of `value` against t, thinned for drawing.
pub(super) fn time_curves(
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

pub(super) fn series_legend(series: &[Series<'_>], curves: &[Curve]) -> Vec<LegendEntry> {
    series
        .iter()
        .zip(curves)
        .map(|(s, c)| LegendEntry::line(with_no_data(s.label.into(), &c.points), c.pen))
        .collect()
}

/// Keeps at most about `max` points of a time series: per bucket of consecutive samples the
/// minimum and the maximum of y, in their original order, so oscillations keep their envelope.
/// Non-finite samples stay where they are (they mark gaps).
pub(super) fn min_max_decimate(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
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
pub(super) fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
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

/// Where a polyline that switches ahead of its waypoints (`switch_ahead_m` > 0) takes its next
/// leg, in (east, north): the end of each leg but the last as the simulator switches it (its
/// length already shortened by that distance). Empty otherwise.
pub(super) fn leg_switches(path: &PathSpec) -> Result<Points> {
    match path {
        PathSpec::Polyline { switch_ahead_m, .. } if *switch_ahead_m > 0.0 => {}
        _ => return Ok(Vec::new()),
    }
    let legs = path.legs::<f64>()?;
    let switching = legs.split_last().map_or(&[][..], |(_, before)| before);
    Ok(switching
        .iter()
        .filter_map(|leg| match *leg {
            Leg::Line {
                origin,
                tangent,
                length,
            } => Some((
                origin[1] + length * tangent[1],
                origin[0] + length * tangent[0],
            )),
            Leg::Arc { .. } => None,
        })
        .collect())
}

/// The reference path in (east, north) and the polyline's waypoints.
pub(super) fn reference_path(
    path: &PathSpec,
    tracks: &[Vec<(f64, f64)>],
) -> Result<(Points, Points)> {
    // Validates the path the same way the simulator does.
    path.legs::<f64>()?;
    let track_points = || tracks.iter().flatten().copied().filter(|p| finite(*p));
    // Along-track extent of the tracks on the line through `p` (north, east) heading `h` [rad].
    let along = |p: [f64; 2], h: f64| -> Option<DataRange> {
        let (s, c) = h.sin_cos();
        track_points()
            .map(|(e, n)| (n - p[0]) * c + (e - p[1]) * s)
            .fold(None, |b, d| {
                Some(
                    b.map_or(DataRange { lo: d, hi: d }, |b: DataRange| DataRange {
                        lo: b.lo.min(d),
                        hi: b.hi.max(d),
                    }),
                )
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
            let b = along(*point_m, h).unwrap_or(DataRange { lo: 0.0, hi: 0.0 });
            let pad = (0.05 * (b.hi - b.lo)).max(50.0);
            (
                vec![at(*point_m, h, b.lo - pad), at(*point_m, h, b.hi + pad)],
                Vec::new(),
            )
        }
        PathSpec::Polyline { waypoints_m, .. } => {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_switches_lie_on_each_switching_leg_its_distance_before_the_end() {
        let path = |switch_ahead_m| PathSpec::Polyline {
            waypoints_m: vec![[0.0, 0.0], [1000.0, 0.0], [1000.0, 400.0], [700.0, 800.0]],
            switch_ahead_m,
        };
        assert!(leg_switches(&path(0.0)).unwrap().is_empty());
        // (east, north): 100 m south of the first corner, 100 m west of the second.
        let at = leg_switches(&path(100.0)).unwrap();
        assert_eq!(at.len(), 2);
        for (got, want) in at.iter().zip([(0.0, 900.0), (300.0, 1000.0)]) {
            assert!(
                (got.0 - want.0).abs() < 1e-9 && (got.1 - want.1).abs() < 1e-9,
                "{at:?}"
            );
        }
        assert!(leg_switches(&PathSpec::paper_circle()).unwrap().is_empty());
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
}
