//! The plotters plumbing every figure shares: the embedded font, writing the SVG and the
//! supersampled PNG, the title and legend frame, axes with consistent tick labels, and curves
//! with gaps. The figures say what to draw; this is how it is drawn, once for every figure.

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::prepare::finite;
use super::style::{
    Dash, Glyph, LegendEntry, Marker, Pen, Theme, DESC_PT, FONT, GRID, LEGEND_PT, SIZE,
    SMALL_DESC_PT, SMALL_TICK_PT, SUPERSAMPLE, TICK_PT, TITLE_PT,
};
use crate::numerics::error::{Error, Result};

/// A drawing failure, as text (plotters' error type depends on the backend).
pub(super) struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

pub(super) type Drawn<T = ()> = std::result::Result<T, DrawError>;

/// A figure with its data prepared; drawn once per output.
pub(super) trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, th: Theme) -> Drawn;
}

/// Registers the embedded font once per process.
fn ensure_font() -> Result<()> {
    static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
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
pub(super) fn write_figure(dir: &Path, name: &str, fig: &impl Figure) -> Result<()> {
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
pub(super) fn frame<DB: DrawingBackend>(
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
pub(super) fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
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
        Marker::LegSwitch => {
            let r = th.pxi(5);
            let diamond = EmptyElement::at(at)
                + Polygon::new(vec![(0, -r), (r, 0), (0, r), (-r, 0)], BLACK.filled());
            area.draw(&diamond)?;
        }
        Marker::Dot(color) => {
            area.draw(&Circle::new(at.clone(), th.px(5), color.filled()))?;
            area.draw(&Circle::new(at, th.px(5), WHITE.stroke_width(th.px(1))))?;
        }
    }
    Ok(())
}

/// How one chart's axes are labelled.
pub(super) struct AxesSpec<'s> {
    pub(super) x_desc: &'s str,
    pub(super) y_desc: &'s str,
    /// False for the upper panels of a stack: the shared time axis is labelled once, below.
    pub(super) x_labels: bool,
    /// Smaller fonts and label areas for a grid of small panels.
    pub(super) compact: bool,
    pub(super) y_log: bool,
    /// Generations: no tick between two integers.
    pub(super) x_integer: bool,
    /// The same tick spacing on both axes (an equal-scale map).
    pub(super) same_step: bool,
}

impl<'s> AxesSpec<'s> {
    /// Axes titled `x_desc` and `y_desc`, with x labels, full size, linear, continuous x and
    /// each axis its own tick step: what most panels use, the rest set apart with `..`.
    pub(super) fn new(x_desc: &'s str, y_desc: &'s str) -> Self {
        AxesSpec {
            x_desc,
            y_desc,
            x_labels: true,
            compact: false,
            y_log: false,
            x_integer: false,
            same_step: false,
        }
    }

    fn left(&self, th: Theme) -> u32 {
        th.px(if self.compact { 74 } else { 86 })
    }
    pub(super) fn bottom(&self, th: Theme) -> u32 {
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
    pub(super) fn plot_px(&self, th: Theme, dim: (u32, u32)) -> (u32, u32) {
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
pub(super) fn axes<'a, DB, X, Y>(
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
pub(super) fn draw_curve<DB, X, Y>(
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
pub(super) fn draw_hline<DB, X, Y>(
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
pub(super) fn fmt_plain(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    s.replace('-', "\u{2212}")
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
}
