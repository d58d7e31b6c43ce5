//! The PNG drawing backend: plotters' bitmap backend with its text drawing replaced.
//!
//! Plotters' ab_glyph text path places each glyph at the pen position without the glyph's
//! left side bearing, so narrow glyphs such as "1" drift and labels read "81 5.7"; it also
//! rasterizes at a larger em than the SVG backend asks the viewer for. This backend lays out
//! text the way the SVG backend describes it: the em is the style size / 1.24, the anchor
//! offsets are those of `dy` in SVG (0.76 em below the top, half an x-height for the centre
//! and the bottom), and each glyph sits at its exact outline bounds. Everything else is
//! passed through unchanged.

use std::sync::OnceLock;

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use plotters::prelude::*;

use crate::glyph::{Annotate, Annotation};
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// Ratio of plotters' text size to the em of the rendered font; the SVG backend divides by
/// the same number when it writes `font-size`.
const SIZE_PER_EM: f64 = 1.24;
/// Baseline below the anchor for top-anchored text, in em (SVG `dy="0.76em"`).
const TOP_BASELINE: f64 = 0.76;
/// Half the x-height of DejaVu Sans (1118/2048 em), the SVG `0.5ex` of centred and
/// bottom-anchored text.
const HALF_X_HEIGHT: f64 = 0.273;

struct Faces {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

/// The error type of the wrapped bitmap backend.
type BitmapError = <BitMapBackend<'static> as DrawingBackend>::ErrorType;

fn faces() -> Result<&'static Faces, DrawingErrorKind<BitmapError>> {
    static FACES: OnceLock<Result<Faces, ab_glyph::InvalidFont>> = OnceLock::new();
    let faces = FACES.get_or_init(|| {
        Ok(Faces {
            regular: FontRef::try_from_slice(dejavu::sans::regular())?,
            bold: FontRef::try_from_slice(dejavu::sans::bold())?,
        })
    });
    faces
        .as_ref()
        .map_err(|e| DrawingErrorKind::FontError(Box::new(*e)))
}

/// A bitmap backend over an RGB buffer, with correct text.
pub(crate) struct Raster<'a> {
    inner: BitMapBackend<'a>,
}

impl<'a> Raster<'a> {
    pub(crate) fn with_buffer(buffer: &'a mut [u8], size: (u32, u32)) -> Self {
        Raster {
            inner: BitMapBackend::with_buffer(buffer, size),
        }
    }
}

/// A PNG has no tooltips or links: what an annotation groups is drawn as it is.
impl Annotate for Raster<'_> {
    fn begin(&mut self, _: &Annotation) {}
    fn end(&mut self, _: &Annotation) {}
}

impl DrawingBackend for Raster<'_> {
    type ErrorType = BitmapError;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let colour = style.color();
        if colour.alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let faces = faces()?;
        let font = match style.style() {
            FontStyle::Bold => &faces.bold,
            _ => &faces.regular,
        };
        let em = style.size() / SIZE_PER_EM;
        let units_per_em = font.units_per_em().unwrap_or(2048.0);
        let scale = PxScale::from((em * f64::from(font.height_unscaled() / units_per_em)) as f32);
        let scaled = font.as_scaled(scale);

        // Lay the glyphs out on a baseline at y = 0, starting at x = 0.
        let mut glyphs = Vec::with_capacity(text.len());
        let mut caret = 0.0f32;
        let mut previous = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(previous) = previous {
                caret += scaled.kern(previous, id);
            }
            glyphs.push(id.with_scale_and_position(scale, point(caret, 0.0)));
            caret += scaled.h_advance(id);
            previous = Some(id);
        }
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0.0,
            HPos::Center => -f64::from(caret) / 2.0,
            HPos::Right => -f64::from(caret),
        };
        let dy = em
            * match anchor.v_pos {
                VPos::Top => TOP_BASELINE,
                VPos::Center => HALF_X_HEIGHT,
                VPos::Bottom => -HALF_X_HEIGHT,
            };
        let transform = style.transform();
        let (width, height) = self.get_size();
        let mut failure = None;
        for glyph in glyphs {
            let Some(outline) = scaled.outline_glyph(glyph) else {
                continue; // A space or a glyph without an outline draws nothing.
            };
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                if failure.is_some() || coverage <= 0.0 {
                    return;
                }
                let u = (f64::from(bounds.min.x) + f64::from(gx) + dx).round() as i32;
                let v = (f64::from(bounds.min.y) + f64::from(gy) + dy).round() as i32;
                let (u, v) = transform.transform(u, v);
                let (x, y) = (pos.0 + u, pos.1 + v);
                if x < 0 || y < 0 || x >= width as i32 || y >= height as i32 {
                    return;
                }
                let pixel = BackendColor {
                    alpha: colour.alpha * f64::from(coverage.min(1.0)),
                    rgb: colour.rgb,
                };
                if let Err(e) = self.inner.draw_pixel((x, y), pixel) {
                    failure = Some(e);
                }
            });
            if let Some(e) = failure.take() {
                return Err(e);
            }
        }
        Ok(())
    }
}
