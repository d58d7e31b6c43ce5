//! A small drawable made of lines, circles and polygons placed in pixels around one anchor:
//! markers, and the samples in legends. Plotters composes such shapes with `EmptyElement`,
//! but that type carries the backend in its type and so cannot be stored in a legend, which
//! needs a `'static` element while our backends borrow their output buffers.
//!
//! A glyph, or any element wrapped in [`Annotated`], can carry an [`Annotation`]: a
//! tooltip, an id and an in-page link, which the SVG backend writes as a group around the
//! shapes and the PNG backend ignores.

use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

/// What a reader learns from, and can do with, one drawn thing: a tooltip (SVG `<title>`),
/// an `id` a link can point at, and where the thing itself links to.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Annotation {
    pub(crate) title: String,
    pub(crate) id: Option<String>,
    pub(crate) href: Option<String>,
}

impl Annotation {
    pub(crate) fn is_empty(&self) -> bool {
        self.title.is_empty() && self.id.is_none() && self.href.is_none()
    }
}

/// A backend that can group what is drawn between [`begin`](Annotate::begin) and
/// [`end`](Annotate::end) under an annotation. Backends without the notion (PNG) do nothing.
pub(crate) trait Annotate {
    fn begin(&mut self, annotation: &Annotation);
    fn end(&mut self, annotation: &Annotation);
}

/// A polyline through points in the chart's coordinates `C`, with an annotation: a design
/// of a parallel-coordinates plot with its tooltip.
pub(crate) struct AnnotatedPath<C> {
    pub(crate) points: Vec<C>,
    pub(crate) style: ShapeStyle,
    pub(crate) annotation: Annotation,
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a AnnotatedPath<C> {
    type Point = &'a C;
    type IntoIter = std::slice::Iter<'a, C>;

    fn point_iter(self) -> Self::IntoIter {
        self.points.iter()
    }
}

impl<C, DB: DrawingBackend + Annotate> Drawable<DB> for AnnotatedPath<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        points: I,
        backend: &mut DB,
        _parent_dim: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let annotate = !self.annotation.is_empty();
        if annotate {
            backend.begin(&self.annotation);
        }
        backend.draw_path(points, &self.style)?;
        if annotate {
            backend.end(&self.annotation);
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
enum Part {
    Line {
        from: BackendCoord,
        to: BackendCoord,
        style: ShapeStyle,
    },
    Circle {
        centre: BackendCoord,
        radius: u32,
        style: ShapeStyle,
    },
    Polygon {
        points: Vec<BackendCoord>,
        fill: ShapeStyle,
        outline: ShapeStyle,
    },
}

/// Shapes at pixel offsets from an anchor `at` in the chart's coordinates `C`.
#[derive(Debug, Clone)]
pub(crate) struct Glyph<C> {
    at: C,
    parts: Vec<Part>,
    annotation: Annotation,
}

impl<C> Glyph<C> {
    pub(crate) fn at(at: C) -> Self {
        Glyph {
            at,
            parts: Vec::new(),
            annotation: Annotation::default(),
        }
    }

    /// The glyph with a tooltip, id and link (see [`Annotation`]).
    pub(crate) fn annotated(mut self, annotation: Annotation) -> Self {
        self.annotation = annotation;
        self
    }

    pub(crate) fn line(mut self, from: BackendCoord, to: BackendCoord, style: ShapeStyle) -> Self {
        self.parts.push(Part::Line { from, to, style });
        self
    }

    /// A circle, filled or outlined as `style` says.
    pub(crate) fn circle(mut self, centre: BackendCoord, radius: i32, style: ShapeStyle) -> Self {
        self.parts.push(Part::Circle {
            centre,
            radius: radius.max(1) as u32,
            style,
        });
        self
    }

    /// A filled polygon with an outline.
    pub(crate) fn polygon(
        mut self,
        points: Vec<BackendCoord>,
        fill: ShapeStyle,
        outline: ShapeStyle,
    ) -> Self {
        self.parts.push(Part::Polygon {
            points,
            fill,
            outline,
        });
        self
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Glyph<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;

    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend + Annotate> Drawable<DB> for Glyph<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut points: I,
        backend: &mut DB,
        _parent_dim: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = points.next() else {
            return Ok(());
        };
        let shift = |(dx, dy): BackendCoord| (x + dx, y + dy);
        let annotate = !self.annotation.is_empty();
        if annotate {
            backend.begin(&self.annotation);
        }
        for part in &self.parts {
            match part {
                Part::Line { from, to, style } => {
                    backend.draw_line(shift(*from), shift(*to), style)?;
                }
                Part::Circle {
                    centre,
                    radius,
                    style,
                } => {
                    backend.draw_circle(shift(*centre), *radius, style, style.filled)?;
                }
                Part::Polygon {
                    points,
                    fill,
                    outline,
                } => {
                    backend.fill_polygon(points.iter().map(|p| shift(*p)), fill)?;
                    let ring = points.iter().chain(points.first()).map(|p| shift(*p));
                    backend.draw_path(ring, outline)?;
                }
            }
        }
        if annotate {
            backend.end(&self.annotation);
        }
        Ok(())
    }
}
