//! The look shared by all figures: the embedded font, text sizes that scale with the image,
//! the categorical palette and the colour scale. Keeping it in one place is what makes the
//! figures of one report look like a set.

use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use crate::ReportError;

/// The family name under which the embedded font is registered with plotters, which lays
/// text out with it; the SVG backend names DejaVu Sans itself ([`crate::svg::FONT_FAMILY`]).
pub(crate) const FONT: &str = "sans-serif";

/// Image size at which the base text sizes below are used; other sizes scale them.
const REFERENCE_SIDE: f64 = 500.0;

/// Categorical colours for series: the Tableau 10 palette, chosen to stay distinguishable
/// for the common colour-vision deficiencies and on white paper.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Colour of values that have no colour (a point without a colour value).
pub(crate) const MISSING: RGBColor = RGBColor(170, 170, 170);
/// Colour of frames, fronts and text.
pub(crate) const INK: RGBColor = RGBColor(30, 30, 30);

/// Registers DejaVu Sans (regular and bold) with plotters' ab_glyph text renderer, once
/// per process. Both backends need it: the bitmap backend to draw glyphs, the SVG backend
/// to measure text for layout.
pub(crate) fn ensure_font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<Result<(), ReportError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| ReportError::Font {
                    name: "DejaVu Sans",
                })?;
            plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).map_err(
                |_| ReportError::Font {
                    name: "DejaVu Sans Bold",
                },
            )
        })
        .clone()
}

/// Text sizes and strokes for one image size, and what the image is for.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Theme {
    scale: f64,
    /// Whether the title is drawn: a page's heading says it, a standalone file must.
    pub(crate) title: bool,
    /// Whether markers paired with a table row link to it (only a page has the rows).
    pub(crate) links: bool,
}

impl Theme {
    pub(crate) fn new(width: u32, height: u32) -> Self {
        let side = f64::from(width.min(height));
        Theme {
            scale: (side / REFERENCE_SIDE).clamp(0.7, 3.0),
            title: true,
            links: false,
        }
    }

    /// The theme of a figure inlined in an HTML page: no title, links to the page's rows.
    pub(crate) fn for_page(self) -> Self {
        Theme {
            title: false,
            links: true,
            ..self
        }
    }

    /// A length in pixels at this image's scale.
    pub(crate) fn px(&self, base: f64) -> i32 {
        (base * self.scale).round() as i32
    }

    /// Like [`px`](Self::px), for plotters' unsigned sizes.
    pub(crate) fn upx(&self, base: f64) -> u32 {
        self.px(base).max(1) as u32
    }

    pub(crate) fn title(&self) -> TextStyle<'static> {
        (FONT, 20.0 * self.scale, FontStyle::Bold)
            .into_font()
            .color(&INK)
    }

    pub(crate) fn axis_label(&self) -> TextStyle<'static> {
        (FONT, 15.0 * self.scale).into_font().color(&INK)
    }

    pub(crate) fn tick(&self) -> TextStyle<'static> {
        (FONT, 12.5 * self.scale).into_font().color(&INK)
    }

    /// Regular text of `base` points at this image's scale.
    pub(crate) fn text(&self, base: f64) -> TextStyle<'static> {
        (FONT, base * self.scale).into_font().color(&INK)
    }

    pub(crate) fn stroke(&self, base: f64) -> u32 {
        self.upx(base)
    }
}

/// The `i`-th categorical colour, cycling through the palette.
pub(crate) fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The colour of `v` on the viridis scale from `lo` to `hi` (clamped), perceptually uniform
/// and readable in grey.
pub(crate) fn colour_scale(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    // The colour map interpolates between its stops by index and must not see a NaN.
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    };
    ViridisRGB::get_color(t)
}
