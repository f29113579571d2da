//! One struct per report figure with its prepared data, and its layout (panels, scales, extra
//! lines) as a `Figure` impl. A figure is drawn once per output, so the PNG and the SVG cannot
//! disagree.

use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::prepare::Curve;
use super::render::{axes, draw_curve, draw_hline, draw_marker, frame, AxesSpec, Drawn, Figure};
use super::style::{LegendEntry, Marker, Theme, LIMIT_PEN, REFERENCE_PEN, ZERO_PEN};

pub(super) struct FitnessFigure {
    pub(super) title: String,
    pub(super) legend: Vec<LegendEntry>,
    pub(super) curves: Vec<Curve>,
    pub(super) x_range: Range<f64>,
    pub(super) y_range: Range<f64>,
    pub(super) log: bool,
}

impl Figure for FitnessFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec {
            y_log: self.log,
            x_integer: true,
            ..AxesSpec::new("Generation", "Cost J")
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

pub(super) struct TrajectoryFigure {
    pub(super) title: String,
    pub(super) legend: Vec<LegendEntry>,
    pub(super) reference: Vec<(f64, f64)>,
    pub(super) waypoints: Vec<(f64, f64)>,
    /// Where a polyline switching ahead of its waypoints takes its next leg.
    pub(super) switches: Vec<(f64, f64)>,
    pub(super) curves: Vec<Curve>,
    pub(super) starts: Vec<(f64, f64)>,
    pub(super) east: Range<f64>,
    pub(super) north: Range<f64>,
}

impl Figure for TrajectoryFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec {
            same_step: true,
            ..AxesSpec::new("East y [m]", "North x [m]")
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
        for w in &self.switches {
            draw_marker(chart.plotting_area(), th, Marker::LegSwitch, *w)?;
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
pub(super) struct Panel {
    pub(super) y_range: Range<f64>,
    pub(super) y_desc: &'static str,
    pub(super) curves: Vec<Curve>,
    /// A reference line at y = 0 (errors, rudder); gains are never near it.
    pub(super) zero_line: bool,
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

pub(super) struct ErrorsFigure {
    pub(super) title: String,
    pub(super) legend: Vec<LegendEntry>,
    pub(super) t: Range<f64>,
    pub(super) top: Panel,
    pub(super) bottom: Panel,
}

impl Figure for ErrorsFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = |x_labels| AxesSpec {
            x_labels,
            ..AxesSpec::new("Time t [s]", "")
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

pub(super) struct RudderFigure {
    pub(super) title: String,
    pub(super) legend: Vec<LegendEntry>,
    pub(super) t: Range<f64>,
    pub(super) panel: Panel,
    pub(super) max_rudder_deg: f64,
}

impl Figure for RudderFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let spec = AxesSpec::new("Time t [s]", "");
        let limit = self.max_rudder_deg;
        self.panel.draw(&body, th, &self.t, spec, |chart| {
            draw_hline(chart, th, LIMIT_PEN, &self.t, limit)?;
            draw_hline(chart, th, LIMIT_PEN, &self.t, -limit)
        })
    }
}

pub(super) struct GainsFigure {
    pub(super) title: String,
    pub(super) integer_x: bool,
    pub(super) legend: Vec<LegendEntry>,
    pub(super) x_desc: &'static str,
    pub(super) x_range: Range<f64>,
    pub(super) panels: Vec<Panel>,
}

impl Figure for GainsFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let (w, h) = body.dim_in_pixel();
        let spec = |x_labels| AxesSpec {
            x_labels,
            compact: true,
            x_integer: self.integer_x,
            ..AxesSpec::new(self.x_desc, "")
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

/// One controller's J against others' over the same runs: on the left each run as a dot (the
/// other's J across, the subject's up, on equal ranges: below the diagonal the subject did
/// better), on the right each comparison's differences sorted, with their mean.
pub(super) struct PairedRunsFigure {
    pub(super) title: String,
    pub(super) legend: Vec<LegendEntry>,
    /// Axis titles: the left panel's x and y, the right panel's x and y.
    pub(super) descs: [String; 4],
    /// One dot series per other controller.
    pub(super) dots: Vec<(Marker, Vec<(f64, f64)>)>,
    /// The J range both axes of the left panel show (the longer widened to an equal scale).
    pub(super) j_range: Range<f64>,
    /// Subject − other against rank, one curve per other controller.
    pub(super) sorted: Vec<Curve>,
    /// Each comparison's mean difference, drawn across the right panel in its pen.
    pub(super) means: Vec<(super::style::Pen, f64)>,
    pub(super) rank_range: Range<f64>,
    pub(super) difference_range: Range<f64>,
}

impl Figure for PairedRunsFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn {
        let body = frame(root, th, &self.title, &self.legend)?;
        let (w, _) = body.dim_in_pixel();
        let (left, right) = body.split_horizontally(w / 2);
        let spec = |x_desc, y_desc, x_integer| AxesSpec {
            x_integer,
            ..AxesSpec::new(x_desc, y_desc)
        };
        let [left_x, left_y, right_x, right_y] = &self.descs;
        // A J is as long across as up, so the diagonal is at 45° and distances from it compare.
        let left_spec = spec(left_x, left_y, false);
        let (jx, jy) = equal_scale(
            &self.j_range,
            &self.j_range,
            left_spec.plot_px(th, left.dim_in_pixel()),
        );
        let (lo, hi) = (jx.start.max(jy.start), jx.end.min(jy.end));
        let mut chart = axes(&left, th, &left_spec, jx, jy)?;
        draw_curve(&mut chart, th, ZERO_PEN, &[(lo, lo), (hi, hi)])?;
        for (marker, points) in &self.dots {
            for p in points {
                draw_marker(chart.plotting_area(), th, *marker, *p)?;
            }
        }
        let ranks = self.rank_range.clone();
        let mut chart = axes(
            &right,
            th,
            &spec(right_x, right_y, true),
            ranks.clone(),
            self.difference_range.clone(),
        )?;
        draw_hline(&mut chart, th, ZERO_PEN, &ranks, 0.0)?;
        for c in &self.sorted {
            draw_curve(&mut chart, th, c.pen, &c.points)?;
        }
        for &(pen, mean) in &self.means {
            draw_hline(&mut chart, th, pen, &ranks, mean)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_scale_makes_square_pixels() {
        let (x, y) = equal_scale(&(0.0..100.0), &(0.0..100.0), (800, 400));
        let per_x = (x.end - x.start) / 800.0;
        let per_y = (y.end - y.start) / 400.0;
        assert!((per_x - per_y).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 100.0 && y.start <= 0.0 && y.end >= 100.0);
    }
}
