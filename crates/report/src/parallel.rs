//! Parallel-coordinates plots: one vertical axis per variable, each scaled to its own
//! finite range (logarithmic where asked), one polyline per design coloured by a chosen
//! objective. It shows at once which regions of the design space the good designs come
//! from; highlighted designs (the Pareto-optimal ones) are drawn strong over the faded
//! rest, which is otherwise a tangle.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{format_styled, needs_power, Axis, Scale};
use crate::chart::{
    colour_axis, colour_bar, colour_bar_width, drawing_error, text_size, titled, wrap_text,
};
use crate::glyph::{Annotate, AnnotatedPath, Annotation};
use crate::theme::{colour_scale, palette, Theme, INK, MISSING};
use crate::{ParallelPlot, ReportError};

/// Axis names are shrunk at most to this fraction of their size to fit between the axes;
/// below it they are set on two staggered rows instead.
const MIN_NAME_SHRINK: f64 = 0.7;
/// Opacity of the polylines, by how many there are: lower for many, so that dense regions
/// show as dense rather than as one solid band.
fn opacity(lines: usize) -> f64 {
    match lines {
        0..=20 => 0.9,
        21..=200 => 0.6,
        _ => 0.3,
    }
}

/// Colour and opacity of the lines that are not highlighted when some are: light enough
/// that hundreds of them on top of each other stay grey.
const FADED: RGBColor = RGBColor(150, 150, 150);
const FADED_OPACITY: f64 = 0.1;

/// The plot-space minimum and maximum of column `j` on `scale`, if it has a value the
/// scale can show.
fn column_range(lines: &[Vec<f64>], j: usize, scale: Scale) -> Option<(f64, f64)> {
    lines
        .iter()
        .filter_map(|line| scale.forward(line[j]))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `v` (in plot space) as a fraction of its axis range; the middle for a constant axis.
fn normalise(v: Option<f64>, range: Option<(f64, f64)>) -> Option<f64> {
    let (lo, hi) = range?;
    let v = v?;
    let span = hi - lo;
    Some(if span == 0.0 {
        0.5
    } else if span.is_finite() {
        (v - lo) / span
    } else {
        // A range wider than f64::MAX overflows; halving everything first does not.
        (v / 2.0 - lo / 2.0) / (hi / 2.0 - lo / 2.0)
    })
}

fn validate(plot: &ParallelPlot) -> Result<(), ReportError> {
    let n = plot.axes.len();
    if n == 0 {
        return Err(ReportError::NoAxes);
    }
    if let Some((index, line)) = plot.lines.iter().enumerate().find(|(_, l)| l.len() != n) {
        return Err(ReportError::DimensionMismatch {
            field: "lines",
            index,
            len: line.len(),
            expected: n,
        });
    }
    for (field, len) in [
        ("colour", plot.colour.len()),
        ("highlight", plot.highlight.len()),
        ("tips", plot.tips.len()),
    ] {
        if len != 0 && len != plot.lines.len() {
            return Err(ReportError::LengthMismatch {
                field,
                len,
                expected: plot.lines.len(),
            });
        }
    }
    if !plot.log.is_empty() && plot.log.len() != n {
        return Err(ReportError::LengthMismatch {
            field: "log",
            len: plot.log.len(),
            expected: n,
        });
    }
    Ok(())
}

pub(crate) fn draw<DB: DrawingBackend + Annotate>(
    root: &DrawingArea<DB, Shift>,
    plot: &ParallelPlot,
    theme: &Theme,
) -> Result<(), ReportError> {
    validate(plot)?;
    let n = plot.axes.len();
    let scales: Vec<Scale> = (0..n)
        .map(|j| Scale::from_log(plot.log.get(j).copied().unwrap_or(false)))
        .collect();
    let ranges: Vec<Option<(f64, f64)>> = (0..n)
        .map(|j| column_range(&plot.lines, j, scales[j]))
        .collect();
    // The ticks between the labelled ends, and one label style per axis for both.
    let mut inner_ticks: Vec<Vec<(f64, String)>> = Vec::with_capacity(n);
    let mut ends: Vec<(String, String)> = Vec::with_capacity(n);
    for j in 0..n {
        let Some((lo, hi)) = ranges[j] else {
            inner_ticks.push(Vec::new());
            ends.push(("–".to_string(), "–".to_string()));
            continue;
        };
        let value = |t: f64| match scales[j] {
            Scale::Linear => t,
            Scale::Log => 10f64.powf(t),
        };
        let axis = Axis::fit_plot_space("parallel", scales[j], [lo, hi], false)?;
        let span = hi - lo;
        // Ticks too close to a labelled end would collide with its label.
        let kept: Vec<f64> = axis
            .ticks
            .iter()
            .map(|(t, _)| *t)
            .filter(|t| span > 0.0 && (t - lo) / span > 0.12 && (hi - t) / span > 0.12)
            .collect();
        // One label style for the axis: powers of ten for all as soon as one needs them.
        let power = [lo, hi].iter().chain(&kept).any(|&t| needs_power(value(t)));
        let inner: Vec<(f64, String)> = kept
            .iter()
            .map(|&t| (t, format_styled(value(t), power)))
            .collect();
        inner_ticks.push(inner);
        ends.push((
            format_styled(value(lo), power),
            format_styled(value(hi), power),
        ));
    }
    let finite_colours: Vec<f64> = plot
        .colour
        .iter()
        .copied()
        .filter(|c| c.is_finite())
        .collect();
    let colour: Option<Axis> = if finite_colours.is_empty() {
        None
    } else {
        Some(colour_axis(finite_colours)?)
    };

    let area = titled(root, &plot.title, theme)?;
    let (main, bar_area) = match &colour {
        Some(scale) => {
            let bar_w = colour_bar_width(&area, theme, scale, &plot.colour_label);
            let (w, _) = area.dim_in_pixel();
            let (main, bar) = area.split_horizontally(w.saturating_sub(bar_w));
            (main, Some(bar))
        }
        None => (area.clone(), None),
    };

    // Lay out in pixels first: the end labels and names must fit inside the plotting area,
    // because nothing outside it is drawn.
    let tick = theme.tick();
    let gap = theme.px(6.0);
    let margin = theme.px(12.0);
    let widest_end = ends
        .iter()
        .flat_map(|(lo, hi)| [lo, hi])
        .map(|l| text_size(&main, l, &tick).0)
        .max()
        .unwrap_or(0) as i32;
    let (w, h) = main.dim_in_pixel();
    let inner_w = f64::from((w as i32 - 2 * margin).max(1));
    let name_width = |name: &str, size: f64| f64::from(text_size(&main, name, &theme.text(size)).0);
    // The outer axes stand far enough in that their centred labels stay inside.
    let side_for = |size: f64| {
        let first = name_width(&plot.axes[0], size);
        let last = name_width(&plot.axes[n - 1], size);
        (0.5 * first.max(last)).max(f64::from(widest_end) / 2.0) + f64::from(gap)
    };
    let spacing_for = |size: f64| {
        if n > 1 {
            ((inner_w - 2.0 * side_for(size)) / (n - 1) as f64).max(1.0)
        } else {
            inner_w
        }
    };
    let fits = |size: f64| {
        n == 1
            || plot
                .axes
                .iter()
                .all(|a| name_width(a, size) <= 0.95 * spacing_for(size))
    };

    let base_size = 15.0;
    let mut name_size = base_size;
    while !fits(name_size) && name_size > base_size * MIN_NAME_SHRINK {
        name_size -= 0.5;
    }
    let stagger = !fits(name_size);
    let side = side_for(name_size).min(inner_w / 3.0);
    let spacing = spacing_for(name_size);
    let name_style = theme.text(name_size).pos(Pos::new(HPos::Center, VPos::Top));
    // Names that do not fit even so are shortened, to their share of the width (two
    // spacings when staggered, the whole plot for a single axis).
    let room = if n == 1 {
        inner_w
    } else if stagger {
        2.0 * spacing
    } else {
        spacing
    };
    let names: Vec<String> = plot
        .axes
        .iter()
        .map(|a| {
            wrap_text(&main, a, &name_style, (0.95 * room) as u32)
                .into_iter()
                .next()
                .unwrap_or_default()
        })
        .collect();
    let tick_h = text_size(&main, "0", &tick).1 as i32;
    let name_h = text_size(&main, "Xg", &theme.text(name_size)).1 as i32;
    let rows = if stagger { 2 } else { 1 };
    let below = gap + tick_h + gap + rows * (name_h + gap);
    let above = gap + tick_h + gap;
    let axis_px = f64::from((h as i32 - 2 * margin - below - above).max(10));
    let y_lo = -f64::from(below) / axis_px;
    let y_hi = 1.0 + f64::from(above) / axis_px;
    let (x_lo, x_hi) = if n > 1 {
        (-side / spacing, (n - 1) as f64 + side / spacing)
    } else {
        (-0.5, 0.5)
    };

    let mut chart = ChartBuilder::on(&main)
        .margin(margin)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(drawing_error)?;

    let highlighted = plot.highlight.iter().filter(|h| **h).count();
    let alpha = opacity(if highlighted > 0 {
        highlighted
    } else {
        plot.lines.len()
    });
    let width = theme.stroke(1.5);
    let strong = theme.stroke(2.2);
    let faded = FADED.mix(FADED_OPACITY).stroke_width(theme.stroke(1.0));
    // The faded designs first, so that the highlighted ones lie on top.
    let order = (0..plot.lines.len())
        .filter(|&i| highlighted > 0 && !plot.highlight[i])
        .chain((0..plot.lines.len()).filter(|&i| highlighted == 0 || plot.highlight[i]));
    for i in order {
        let line = &plot.lines[i];
        let base = match (&colour, plot.colour.get(i)) {
            (Some(scale), Some(c)) if c.is_finite() => colour_scale(*c, scale.lo, scale.hi),
            (Some(_), _) => MISSING,
            (None, _) => palette(0),
        };
        let style = if highlighted == 0 {
            base.mix(alpha).stroke_width(width)
        } else if plot.highlight[i] {
            base.mix(alpha.max(0.6)).stroke_width(strong)
        } else {
            faded
        };
        // A value that cannot be shown breaks the polyline, as in the line plot.
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        for (j, &v) in line.iter().enumerate() {
            match normalise(scales[j].forward(v), ranges[j]) {
                Some(t) => run.push((j as f64, t)),
                None if !run.is_empty() => runs.push(std::mem::take(&mut run)),
                None => {}
            }
        }
        runs.push(run);
        let title = plot.tips.get(i).map(|t| t.text.clone()).unwrap_or_default();
        for run in runs.into_iter().filter(|r| r.len() > 1) {
            chart
                .draw_series(std::iter::once(AnnotatedPath {
                    points: run,
                    style,
                    annotation: Annotation {
                        title: title.clone(),
                        ..Annotation::default()
                    },
                }))
                .map_err(drawing_error)?;
        }
    }

    // Ticks inside each axis's range, labelled to its right on a white halo that keeps
    // them legible over the lines.
    let mark = theme.px(4.0);
    let right = tick.pos(Pos::new(HPos::Left, VPos::Center));
    let halo = WHITE.mix(0.8).filled();
    for (j, ticks) in inner_ticks.iter().enumerate() {
        let Some(range) = ranges[j] else { continue };
        for (t, label) in ticks {
            let Some(f) = normalise(Some(*t), Some(range)) else {
                continue;
            };
            let (tw, th) = text_size(&main, label, &tick);
            let (tw, th) = (tw as i32, th as i32);
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((j as f64, f))
                        + Rectangle::new(
                            [(mark + 1, -th / 2 - 1), (mark + 3 + tw, th / 2 + 1)],
                            halo,
                        )
                        + PathElement::new(vec![(-mark, 0), (mark, 0)], INK.stroke_width(1))
                        + Text::new(label.clone(), (mark + 2, 0), right.clone()),
                ))
                .map_err(drawing_error)?;
        }
    }

    chart
        .draw_series((0..n).map(|j| {
            PathElement::new(
                vec![(j as f64, 0.0), (j as f64, 1.0)],
                INK.stroke_width(theme.stroke(1.5)),
            )
        }))
        .map_err(drawing_error)?;
    let top = tick.pos(Pos::new(HPos::Center, VPos::Bottom));
    let bottom = tick.pos(Pos::new(HPos::Center, VPos::Top));
    chart
        .draw_series(ends.iter().enumerate().map(|(j, (lo, _))| {
            EmptyElement::at((j as f64, 0.0)) + Text::new(lo.clone(), (0, gap), bottom.clone())
        }))
        .map_err(drawing_error)?;
    chart
        .draw_series(ends.iter().enumerate().map(|(j, (_, hi))| {
            EmptyElement::at((j as f64, 1.0)) + Text::new(hi.clone(), (0, -gap), top.clone())
        }))
        .map_err(drawing_error)?;
    chart
        .draw_series(names.iter().enumerate().map(|(j, name)| {
            let row = if stagger { (j % 2) as i32 } else { 0 };
            let dy = gap + tick_h + gap + row * (name_h + gap);
            EmptyElement::at((j as f64, 0.0)) + Text::new(name.clone(), (0, dy), name_style.clone())
        }))
        .map_err(drawing_error)?;
    if plot.lines.is_empty() {
        let grey = INK.mix(0.6);
        let style = theme
            .text(16.0)
            .color(&grey)
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart
            .draw_series(std::iter::once(Text::new(
                "no data",
                ((x_lo + x_hi) / 2.0, 0.5),
                style,
            )))
            .map_err(drawing_error)?;
    }

    if let (Some(scale), Some(bar_area)) = (&colour, &bar_area) {
        let top = chart.backend_coord(&(0.0, 1.0)).1;
        let bottom = chart.backend_coord(&(0.0, 0.0)).1;
        colour_bar(bar_area, theme, scale, &plot.colour_label, top..bottom)?;
    }
    Ok(())
}
