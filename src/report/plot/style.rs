//! The look every figure shares, in one place: palette, dash patterns, pens, sizes and fonts,
//! so the five figures stay consistent with one another and a change of style is one edit.

use plotters::prelude::*;

/// Okabe–Ito palette (dark blue first: the first series is usually the one the text is about).
pub(super) const PALETTE: [RGBColor; 6] = [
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
pub(super) const BEST_DASHES: [Dash; 3] = [Dash::Solid, Dash::Dashed(12, 6), Dash::Dashed(22, 6)];

/// A wide light band under the tracks: a track that follows the path exactly stays visible on
/// top of it, and the path stays visible around it.
pub(super) const REFERENCE_PEN: Pen = Pen {
    color: RGBColor(175, 175, 175),
    width: 7,
    dash: Dash::Solid,
};
pub(super) const LIMIT_PEN: Pen = Pen {
    color: RGBColor(0, 0, 0),
    width: 1,
    dash: Dash::Dashed(8, 5),
};
pub(super) const ZERO_PEN: Pen = Pen {
    color: RGBColor(120, 120, 120),
    width: 1,
    dash: Dash::Solid,
};
pub(super) const GRID: RGBColor = RGBColor(222, 222, 222);

/// The figure size [px] of both outputs.
pub(super) const SIZE: (u32, u32) = (1200, 800);
/// The PNG is drawn this many times larger, then averaged down (anti-aliasing).
pub(super) const SUPERSAMPLE: u32 = 2;

/// Font sizes at output scale [px].
pub(super) const TITLE_PT: u32 = 26;
pub(super) const LEGEND_PT: u32 = 18;
pub(super) const DESC_PT: u32 = 20;
pub(super) const TICK_PT: u32 = 17;
pub(super) const SMALL_DESC_PT: u32 = 16;
pub(super) const SMALL_TICK_PT: u32 = 14;

/// The registered name of the embedded font: plotters' `FontFamily::SansSerif` looks it up.
pub(super) const FONT: &str = "sans-serif";

#[derive(Debug, Clone, Copy)]
pub(super) enum Dash {
    Solid,
    /// Dash and gap lengths at output scale [px].
    Dashed(u32, u32),
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Pen {
    pub(super) color: RGBColor,
    /// Stroke width at output scale [px].
    pub(super) width: u32,
    pub(super) dash: Dash,
}

pub(super) fn series_pen(i: usize) -> Pen {
    Pen {
        color: PALETTE[i % PALETTE.len()],
        width: 2,
        dash: DASHES[i % DASHES.len()],
    }
}

/// Sizes for one rendering: the SVG is drawn at scale 1, the PNG at [`SUPERSAMPLE`].
#[derive(Debug, Clone, Copy)]
pub(super) struct Theme {
    pub(super) scale: u32,
    /// Drawn by plotters' own rasteriser (not an SVG viewer).
    pub(super) bitmap: bool,
}

impl Theme {
    pub(super) fn px(self, v: u32) -> u32 {
        v * self.scale
    }
    pub(super) fn pxi(self, v: u32) -> i32 {
        i32::try_from(self.px(v)).unwrap_or(i32::MAX)
    }
    pub(super) fn font(self, size: u32) -> TextStyle<'static> {
        TextStyle::from((FONT, f64::from(self.px(size))).into_font())
    }
    /// How far to move vertically centred text down [px]. Plotters' ab_glyph path centres the
    /// font's whole line box, which puts digits and capitals about a fifth of the font size
    /// above the tick or legend line they label; SVG viewers centre on the x-height already.
    pub(super) fn text_shift(self, size: u32) -> i32 {
        if self.bitmap {
            i32::try_from(self.px(size) / 5).unwrap_or(0)
        } else {
            0
        }
    }
    pub(super) fn style(self, pen: Pen) -> ShapeStyle {
        ShapeStyle {
            color: pen.color.to_rgba(),
            filled: false,
            stroke_width: self.px(pen.width),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Marker {
    Start,
    Waypoint,
    /// Where a polyline takes its next leg ahead of the waypoint.
    LegSwitch,
    /// One observation of a scatter, in its series' colour.
    Dot(RGBColor),
}

#[derive(Debug, Clone)]
pub(super) enum Glyph {
    Line(Pen),
    Marker(Marker),
}

#[derive(Debug, Clone)]
pub(super) struct LegendEntry {
    pub(super) label: String,
    pub(super) glyph: Glyph,
}

impl LegendEntry {
    pub(super) fn line(label: String, pen: Pen) -> Self {
        LegendEntry {
            label,
            glyph: Glyph::Line(pen),
        }
    }
    pub(super) fn marker(label: String, marker: Marker) -> Self {
        LegendEntry {
            label,
            glyph: Glyph::Marker(marker),
        }
    }
}
