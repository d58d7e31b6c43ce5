//! The entry points that turn a [`Figure`] into an image: SVG text (a standalone file, or
//! the form an HTML page inlines) and PNG bytes. All go through the same drawing code, so
//! a figure looks the same in every format.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::chart::drawing_error;
use crate::glyph::Annotate;
use crate::raster::Raster;
use crate::svg::Svg;
use crate::theme::{ensure_font, Theme};
use crate::{line, parallel, scatter, Figure, ReportError};

/// The smallest image side accepted, in pixels: below it the label areas leave no room to
/// plot.
pub const MIN_SIDE: u32 = 200;
/// The largest image side accepted, in pixels; it bounds the PNG buffer at about 190 MiB.
pub const MAX_SIDE: u32 = 8000;

fn check_size(width: u32, height: u32) -> Result<(), ReportError> {
    let ok = |side: u32| (MIN_SIDE..=MAX_SIDE).contains(&side);
    if ok(width) && ok(height) {
        Ok(())
    } else {
        Err(ReportError::InvalidSize {
            width,
            height,
            min: MIN_SIDE,
            max: MAX_SIDE,
        })
    }
}

fn draw<DB: DrawingBackend + Annotate>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
    theme: &Theme,
) -> Result<(), ReportError> {
    root.fill(&WHITE).map_err(drawing_error)?;
    match figure {
        Figure::Line(plot) => line::draw(root, plot, theme)?,
        Figure::Scatter(plot) => scatter::draw(root, plot, theme)?,
        Figure::Parallel(plot) => parallel::draw(root, plot, theme)?,
    }
    root.present().map_err(drawing_error)
}

/// Renders `figure` as a standalone SVG document of `width` x `height` pixels (it scales,
/// having a `viewBox`), with its title. Text is written as `<text>` elements in DejaVu
/// Sans (falling back to the viewer's sans-serif where it is not installed), laid out with
/// the metrics of the embedded DejaVu Sans. Markers carry their tooltips (`<title>`); the
/// links to a page's table rows are left out, there being no page.
///
/// The output depends on the input only: the same figure gives the same bytes.
pub fn render_svg(figure: &Figure, width: u32, height: u32) -> Result<String, ReportError> {
    render(figure, Theme::new(width, height), width, height)
}

/// Renders `figure` as an SVG for an HTML page made by [`render_html`](crate::render_html):
/// as [`render_svg`], but without the title (the page's heading says it) and with the
/// markers that pair with a table row (see [`Tip::link`](crate::Tip::link)) linked to it.
pub fn render_page_svg(figure: &Figure, width: u32, height: u32) -> Result<String, ReportError> {
    render(figure, Theme::new(width, height).for_page(), width, height)
}

fn render(figure: &Figure, theme: Theme, width: u32, height: u32) -> Result<String, ReportError> {
    check_size(width, height)?;
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = Svg::new(&mut svg, (width, height)).into_drawing_area();
        draw(&root, figure, &theme)?;
    }
    Ok(svg)
}

/// Renders `figure` as an 8-bit RGB PNG of `width` x `height` pixels and returns the
/// encoded file. Text is rasterized from the embedded DejaVu Sans, so no system font is
/// needed, and placed as the SVG places it.
///
/// The output depends on the input only: the same figure gives the same bytes.
pub fn render_png(figure: &Figure, width: u32, height: u32) -> Result<Vec<u8>, ReportError> {
    check_size(width, height)?;
    ensure_font()?;
    let theme = Theme::new(width, height);
    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    {
        let root = Raster::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root, figure, &theme)?;
    }
    encode_png(&pixels, width, height)
}

fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, ReportError> {
    let encode = |e: png::EncodingError| ReportError::Encode(e.to_string());
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        // fdeflate's PNG-tuned mode: a figure in a fifth of the default's instructions
        // (which were a quarter of a 4000-point study's), for files 1.3-1.5 times larger.
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header().map_err(encode)?;
        writer.write_image_data(rgb).map_err(encode)?;
        writer.finish().map_err(encode)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LinePlot;

    #[test]
    fn sizes_outside_the_range_are_rejected() {
        let figure = Figure::Line(LinePlot::default());
        for (w, h) in [(0, 400), (400, 10), (MAX_SIDE + 1, 400)] {
            let err = render_svg(&figure, w, h).unwrap_err();
            assert!(
                matches!(err, ReportError::InvalidSize { width, height, .. } if (width, height) == (w, h))
            );
            let err = render_png(&figure, w, h).unwrap_err();
            assert!(matches!(err, ReportError::InvalidSize { .. }));
        }
    }
}
