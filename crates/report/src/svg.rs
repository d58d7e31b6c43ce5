//! The SVG drawing backend: plotters' drawing calls written as SVG elements, with what
//! plotters' own SVG backend cannot write: groups that carry a tooltip (`<title>`), an `id`
//! and an in-page link (`<a href="#...">`) around a marker, and one font family, DejaVu
//! Sans (the face the PNGs are rasterized from and the HTML page embeds), named once on
//! the root element instead of a generic `sans-serif` on every text.
//!
//! Coordinates are whole pixels, as plotters gives them; numbers are written with Rust's
//! shortest round-trip formatting, so the same drawing gives the same bytes.

use std::fmt::Write as _;

use plotters::prelude::*;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform,
};

use crate::glyph::{Annotate, Annotation};

/// The `font-family` of every text: the embedded face first, a generic fallback for a
/// standalone file opened where DejaVu Sans is not installed.
pub(crate) const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

/// Ratio of plotters' text size to the em of the rendered font, as in plotters' own SVG
/// backend (and in [`crate::raster`], which lays PNG text out the same way).
const SIZE_PER_EM: f64 = 1.24;

/// An SVG document being drawn into a string; [`DrawingBackend::present`] closes it.
pub(crate) struct Svg<'a> {
    out: &'a mut String,
    size: (u32, u32),
    /// Elements opened by [`Annotate::begin`] and not closed yet, innermost last.
    open: Vec<&'static str>,
    finished: bool,
}

/// Errors of this backend: none happen (it writes to a `String`), but the trait needs a type.
#[derive(Debug)]
pub(crate) struct Never;

impl std::fmt::Display for Never {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("unreachable SVG backend error")
    }
}

impl std::error::Error for Never {}

/// The fill, or the stroke and its width, of a shape.
fn paint<S: BackendStyle>(style: &S, fill: bool) -> String {
    let c = colour(style.color());
    if fill {
        format!("fill=\"{c}\"")
    } else {
        format!(
            "fill=\"none\" stroke=\"{c}\" stroke-width=\"{}\"",
            style.stroke_width()
        )
    }
}

fn colour(c: BackendColor) -> String {
    let (r, g, b) = c.rgb;
    format!("#{r:02X}{g:02X}{b:02X}")
}

/// ` opacity="…"` for a translucent colour, nothing for an opaque one.
fn opacity(c: BackendColor) -> String {
    if c.alpha >= 1.0 {
        String::new()
    } else {
        format!(" opacity=\"{}\"", c.alpha)
    }
}

fn points(path: impl IntoIterator<Item = BackendCoord>) -> String {
    let mut s = String::new();
    for (i, (x, y)) in path.into_iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{x},{y}");
    }
    s
}

/// Escapes text and attribute values.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

impl<'a> Svg<'a> {
    pub(crate) fn new(out: &'a mut String, size: (u32, u32)) -> Self {
        let (w, h) = size;
        out.clear();
        let _ = writeln!(
            out,
            "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
             xmlns=\"http://www.w3.org/2000/svg\" font-family=\"{FONT_FAMILY}\">"
        );
        Svg {
            out,
            size,
            open: Vec::new(),
            finished: false,
        }
    }

    fn finish(&mut self) {
        if !self.finished {
            while let Some(tag) = self.open.pop() {
                let _ = writeln!(self.out, "</{tag}>");
            }
            self.out.push_str("</svg>\n");
            self.finished = true;
        }
    }
}

impl Annotate for Svg<'_> {
    fn begin(&mut self, annotation: &Annotation) {
        if let Some(href) = &annotation.href {
            let _ = writeln!(self.out, "<a href=\"{}\">", escape(href));
            self.open.push("a");
        }
        match &annotation.id {
            Some(id) => {
                let _ = writeln!(self.out, "<g id=\"{}\">", escape(id));
            }
            None => self.out.push_str("<g>\n"),
        }
        self.open.push("g");
        if !annotation.title.is_empty() {
            let _ = writeln!(self.out, "<title>{}</title>", escape(&annotation.title));
        }
    }

    fn end(&mut self, annotation: &Annotation) {
        let depth = 1 + usize::from(annotation.href.is_some());
        for _ in 0..depth {
            if let Some(tag) = self.open.pop() {
                let _ = writeln!(self.out, "</{tag}>");
            }
        }
    }
}

impl DrawingBackend for Svg<'_> {
    type ErrorType = Never;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Never>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Never>> {
        self.finish();
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Never>> {
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.out,
                "<rect x=\"{x}\" y=\"{y}\" width=\"1\" height=\"1\" fill=\"{}\"{}/>",
                colour(c),
                opacity(c)
            );
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.out,
                "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"{}\"{}/>",
                from.0,
                from.1,
                to.0,
                to.1,
                colour(c),
                style.stroke_width(),
                opacity(c)
            );
        }
        Ok(())
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let paint = paint(style, fill);
            let _ = writeln!(
                self.out,
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {paint}{}/>",
                upper_left.0,
                upper_left.1,
                bottom_right.0 - upper_left.0,
                bottom_right.1 - upper_left.1,
                opacity(c)
            );
        }
        Ok(())
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.out,
                "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"{}\"{} points=\"{}\"/>",
                colour(c),
                style.stroke_width(),
                opacity(c),
                points(path)
            );
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        (x, y): BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let paint = paint(style, fill);
            let _ = writeln!(
                self.out,
                "<circle cx=\"{x}\" cy=\"{y}\" r=\"{radius}\" {paint}{}/>",
                opacity(c)
            );
        }
        Ok(())
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha > 0.0 {
            let _ = writeln!(
                self.out,
                "<polygon fill=\"{}\"{} points=\"{}\"/>",
                colour(c),
                opacity(c),
                points(path)
            );
        }
        Ok(())
    }

    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        (x, y): BackendCoord,
    ) -> Result<(), DrawingErrorKind<Never>> {
        let c = style.color();
        if c.alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let anchor = match style.anchor().h_pos {
            HPos::Left => "",
            HPos::Center => " text-anchor=\"middle\"",
            HPos::Right => " text-anchor=\"end\"",
        };
        // The baseline offsets plotters' SVG backend uses (and crate::raster copies).
        let dy = match style.anchor().v_pos {
            VPos::Top => "0.76em",
            VPos::Center => "0.5ex",
            VPos::Bottom => "-0.5ex",
        };
        let weight = match style.style() {
            FontStyle::Bold => " font-weight=\"bold\"",
            _ => "",
        };
        let rotate = match style.transform() {
            FontTransform::Rotate90 => format!(" transform=\"rotate(90, {x}, {y})\""),
            FontTransform::Rotate180 => format!(" transform=\"rotate(180, {x}, {y})\""),
            FontTransform::Rotate270 => format!(" transform=\"rotate(270, {x}, {y})\""),
            _ => String::new(),
        };
        let fill = format!(" fill=\"{}\"", colour(c));
        let _ = writeln!(
            self.out,
            "<text x=\"{x}\" y=\"{y}\" dy=\"{dy}\" font-size=\"{}\"{anchor}{weight}{fill}{}{rotate}>{}</text>",
            style.size() / SIZE_PER_EM,
            opacity(c),
            escape(text)
        );
        Ok(())
    }
}
