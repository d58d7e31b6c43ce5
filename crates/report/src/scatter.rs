//! Scatter plots of designs in two objectives, the third as colour: the view of a Pareto
//! study. The front is drawn over the cloud, reference designs as large labelled markers.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{Axis, Scale};
use crate::chart::{
    cartesian, colour_axis, colour_bar, colour_bar_width, draw_legend, drawing_error,
    legend_corner, no_data, text_size, titled,
};
use crate::glyph::{Annotate, Annotation, Glyph};
use crate::html::{marker_id, row_id};
use crate::theme::{colour_scale, palette, Theme, INK, MISSING};
use crate::{ReportError, ScatterPlot, Tip};

/// Colours of the marked designs: saturated hues that the viridis cloud does not contain.
const MARK_COLOURS: [RGBColor; 5] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
];

/// Marker outlines of the marked designs, as unit polygons (y down, as on screen).
fn mark_shape(i: usize) -> &'static [(f64, f64)] {
    const TRIANGLE: [(f64, f64); 3] = [(0.0, -1.15), (1.0, 0.6), (-1.0, 0.6)];
    const SQUARE: [(f64, f64); 4] = [(-0.85, -0.85), (0.85, -0.85), (0.85, 0.85), (-0.85, 0.85)];
    const DIAMOND: [(f64, f64); 4] = [(0.0, -1.2), (1.0, 0.0), (0.0, 1.2), (-1.0, 0.0)];
    const DOWN: [(f64, f64); 3] = [(0.0, 1.15), (1.0, -0.6), (-1.0, -0.6)];
    const PENTAGON: [(f64, f64); 5] = [
        (0.0, -1.0),
        (0.95, -0.31),
        (0.59, 0.81),
        (-0.59, 0.81),
        (-0.95, -0.31),
    ];
    match i % 5 {
        0 => &TRIANGLE,
        1 => &SQUARE,
        2 => &DIAMOND,
        3 => &DOWN,
        _ => &PENTAGON,
    }
}

fn polygon(shape: &[(f64, f64)], radius: i32, at: (i32, i32)) -> Vec<(i32, i32)> {
    let r = f64::from(radius);
    shape
        .iter()
        .map(|&(x, y)| (at.0 + (x * r).round() as i32, at.1 + (y * r).round() as i32))
        .collect()
}

/// The annotation of a marker with `tip`: its tooltip, and on a page its link to the
/// table row it pairs with (and the id the row links to).
pub(crate) fn annotation(tip: Option<&Tip>, theme: &Theme) -> Annotation {
    let Some(tip) = tip else {
        return Annotation::default();
    };
    Annotation {
        title: tip.text.clone(),
        id: tip.link.as_deref().map(marker_id),
        href: tip
            .link
            .as_deref()
            .filter(|_| theme.links)
            .map(|l| format!("#{}", row_id(l))),
    }
}

/// A point both axes show: its plot-space position, its colour value and its tip.
type Shown<'a> = ((f64, f64), Option<f64>, Option<&'a Tip>);

pub(crate) fn draw<DB: DrawingBackend + Annotate>(
    root: &DrawingArea<DB, Shift>,
    plot: &ScatterPlot,
    theme: &Theme,
) -> Result<(), ReportError> {
    let (xs, ys) = (Scale::from_log(plot.log_x), Scale::from_log(plot.log_y));
    let show = |x: f64, y: f64| Some((xs.forward(x)?, ys.forward(y)?));
    let points: Vec<Shown> = plot
        .points
        .iter()
        .enumerate()
        .filter_map(|(i, &(x, y, c))| {
            Some((show(x, y)?, c.filter(|c| c.is_finite()), plot.tips.get(i)))
        })
        .collect();
    let mut front: Vec<(f64, f64)> = plot.front.iter().filter_map(|&(x, y)| show(x, y)).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let marked: Vec<(&str, (f64, f64), &Tip)> = plot
        .marked
        .iter()
        .filter_map(|m| Some((m.name.as_str(), show(m.x, m.y)?, &m.tip)))
        .collect();

    let all = || {
        points
            .iter()
            .map(|(p, _, _)| *p)
            .chain(front.iter().copied())
            .chain(marked.iter().map(|(_, p, _)| *p))
    };
    let x = Axis::fit_plot_space("x", xs, all().map(|p| p.0), true)?;
    let y = Axis::fit_plot_space("y", ys, all().map(|p| p.1), true)?;
    let colours: Vec<f64> = points.iter().filter_map(|(_, c, _)| *c).collect();
    let colour = if colours.is_empty() {
        None
    } else {
        Some(colour_axis(colours.iter().copied())?)
    };
    let colour_label = plot.colour_label.as_deref().unwrap_or("");

    let area = titled(root, &plot.title, theme)?;
    let (main, bar_area) = match &colour {
        Some(scale) => {
            let bar_w = colour_bar_width(&area, theme, scale, colour_label);
            let (w, _) = area.dim_in_pixel();
            let (main, bar) = area.split_horizontally(w.saturating_sub(bar_w));
            (main, Some(bar))
        }
        None => (area.clone(), None),
    };
    let mut chart = cartesian(&main, theme, &x, &y, &plot.x_label, &plot.y_label)?;

    let radius = theme.px(4.0);
    let outline = INK.mix(0.45).stroke_width(1);
    let single = palette(0);
    let fill = |c: Option<f64>| match (&colour, c) {
        (Some(scale), Some(c)) => colour_scale(c, scale.lo, scale.hi),
        (Some(_), None) => MISSING,
        (None, _) => single,
    };
    // Points without a colour go first, so that the informative ones stay on top.
    let ordered = points
        .iter()
        .filter(|(_, c, _)| c.is_none())
        .chain(points.iter().filter(|(_, c, _)| c.is_some()));
    chart
        .draw_series(ordered.map(|&(p, c, tip)| {
            Glyph::at(p)
                .circle((0, 0), radius, fill(c).filled())
                .circle((0, 0), radius, outline)
                .annotated(annotation(tip, theme))
        }))
        .map_err(drawing_error)?;

    let series_count =
        usize::from(!points.is_empty()) + usize::from(!front.is_empty()) + marked.len();
    let with_legend = series_count > 1;
    if with_legend && !points.is_empty() {
        let sample = colour
            .as_ref()
            .map_or(single, |s| colour_scale(0.5 * (s.lo + s.hi), s.lo, s.hi));
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(drawing_error)?
            .label("designs")
            .legend(move |(lx, ly)| {
                Glyph::at((lx + radius * 2, ly))
                    .circle((0, 0), radius, sample.filled())
                    .circle((0, 0), radius, outline)
            });
    }

    let front_width = theme.stroke(2.0);
    if !front.is_empty() {
        let series = chart
            .draw_series(LineSeries::new(
                front.iter().copied(),
                INK.stroke_width(front_width),
            ))
            .map_err(drawing_error)?;
        if with_legend {
            let half = theme.px(10.0);
            series.label("Pareto front").legend(move |(lx, ly)| {
                PathElement::new(
                    vec![(lx, ly), (lx + 2 * half, ly)],
                    INK.stroke_width(front_width),
                )
            });
        }
    }

    let mark_r = theme.px(9.0);
    let gap = theme.px(4.0);
    let label_style = theme.tick();
    for (i, &(name, p, tip)) in marked.iter().enumerate() {
        let colour = MARK_COLOURS[i % MARK_COLOURS.len()];
        let shape = mark_shape(i);
        // Names of designs near the right edge go to the left of their marker.
        let left = x.fraction(p.0) > 0.75;
        let (anchor, dx) = if left {
            (HPos::Right, -(mark_r + gap))
        } else {
            (HPos::Left, mark_r + gap)
        };
        let text_style = label_style.pos(Pos::new(anchor, VPos::Bottom));
        let marker = Glyph::at(p)
            .polygon(
                polygon(shape, mark_r, (0, 0)),
                colour.filled(),
                INK.stroke_width(1),
            )
            .annotated(annotation(Some(tip), theme));
        let series = chart
            .draw_series(std::iter::once(marker))
            .map_err(drawing_error)?;
        if with_legend {
            let r = theme.px(7.0);
            let offset = r + theme.px(2.0);
            series.label(name).legend(move |(lx, ly)| {
                Glyph::at((lx + offset, ly)).polygon(
                    polygon(shape, r, (0, 0)),
                    colour.filled(),
                    INK.stroke_width(1),
                )
            });
        }
        // The name goes in a series of its own, after the marker's legend entry is made, on
        // a translucent white box that keeps it legible over a dense cloud.
        let (tw, th) = text_size(&main, name, &label_style);
        let (tw, th) = (tw as i32, th as i32);
        let x0 = if left { dx - tw } else { dx };
        let halo = Rectangle::new(
            [(x0 - 2, -gap - th - 1), (x0 + tw + 2, -gap + 3)],
            WHITE.mix(0.75).filled(),
        );
        chart
            .draw_series(std::iter::once(
                EmptyElement::at(p) + halo + Text::new(name.to_string(), (dx, -gap), text_style),
            ))
            .map_err(drawing_error)?;
    }

    if all().next().is_none() {
        no_data(
            &mut chart,
            theme,
            ((x.lo + x.hi) / 2.0, (y.lo + y.hi) / 2.0),
        )?;
    }
    if with_legend {
        let corner = legend_corner(all().map(|(px, py)| (x.fraction(px), y.fraction(py))));
        draw_legend(&mut chart, theme, corner)?;
    }
    if let (Some(scale), Some(bar_area)) = (&colour, &bar_area) {
        let (_, rows) = chart.plotting_area().get_pixel_range();
        colour_bar(bar_area, theme, scale, colour_label, rows)?;
    }
    Ok(())
}
