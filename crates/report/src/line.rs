//! Line plots: curves over a common x axis, linear or logarithmic on either axis.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::axis::{Axis, Scale};
use crate::chart::{
    cartesian, draw_legend, drawing_error, legend_capacity, legend_corner, more_entries, no_data,
    titled,
};
use crate::glyph::Glyph;
use crate::theme::{palette, Theme};
use crate::{LinePlot, ReportError, Style};

/// The plot-space runs of a series: consecutive points that both axes can show. A point
/// either axis cannot show ends a run, so a line never bridges missing data.
fn runs(points: &[(f64, f64)], xs: Scale, ys: Scale) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut current = Vec::new();
    for &(x, y) in points {
        match (xs.forward(x), ys.forward(y)) {
            (Some(x), Some(y)) => current.push((x, y)),
            _ if !current.is_empty() => runs.push(std::mem::take(&mut current)),
            _ => {}
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// The plot-space error bars `(x, y - e, y + e)` of a series: points both axes show whose
/// half-width is finite and positive; on a log axis a bar that would reach zero or below
/// ends at the point.
fn bars(series: &crate::Series, xs: Scale, ys: Scale) -> Vec<(f64, f64, f64)> {
    series
        .points
        .iter()
        .zip(&series.errors)
        .filter(|(_, e)| e.is_finite() && **e > 0.0)
        .filter_map(|(&(x, y), &e)| {
            let (px, py) = (xs.forward(x)?, ys.forward(y)?);
            let lo = ys.forward(y - e).unwrap_or(py);
            let hi = ys.forward(y + e)?;
            Some((px, lo, hi))
        })
        .collect()
}

pub(crate) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &LinePlot,
    theme: &Theme,
) -> Result<(), ReportError> {
    let (xs, ys) = (Scale::from_log(plot.log_x), Scale::from_log(plot.log_y));
    let series_runs: Vec<Vec<Vec<(f64, f64)>>> = plot
        .series
        .iter()
        .map(|s| runs(&s.points, xs, ys))
        .collect();
    let series_bars: Vec<Vec<(f64, f64, f64)>> =
        plot.series.iter().map(|s| bars(s, xs, ys)).collect();
    let visible = || series_runs.iter().flatten().flatten();
    let bar_ends = || {
        series_bars
            .iter()
            .flatten()
            .flat_map(|&(_, lo, hi)| [lo, hi])
    };
    let x = Axis::fit_plot_space("x", xs, visible().map(|p| p.0), true)?;
    let y = Axis::fit_plot_space("y", ys, visible().map(|p| p.1).chain(bar_ends()), true)?;

    let area = titled(root, &plot.title, theme)?;
    let mut chart = cartesian(&area, theme, &x, &y, &plot.x_label, &plot.y_label)?;
    let width = theme.stroke(2.0);
    let radius = theme.px(3.5);
    let named = plot.series.iter().filter(|s| !s.name.is_empty()).count();
    let with_legend = plot.series.len() > 1 && named > 0;
    // Entries beyond what the plot's height holds are summed up in one last entry.
    let capacity = legend_capacity(&chart, theme);
    let listed = if named > capacity {
        capacity - 1
    } else {
        named
    };
    let mut labelled = 0;

    for (i, (series, runs)) in plot.series.iter().zip(&series_runs).enumerate() {
        let colour = palette(i);
        let line = matches!(series.style, Style::Line | Style::LineMarkers);
        let markers = matches!(series.style, Style::Markers | Style::LineMarkers);
        // Error bars: a vertical stroke with short caps.
        let cap = theme.px(4.0);
        for &(bx, lo, hi) in &series_bars[i] {
            let style = colour.stroke_width(theme.stroke(1.2));
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(bx, lo), (bx, hi)],
                    style,
                )))
                .map_err(drawing_error)?;
            for end in [lo, hi] {
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at((bx, end))
                            + PathElement::new(vec![(-cap, 0), (cap, 0)], style),
                    ))
                    .map_err(drawing_error)?;
            }
        }
        for run in runs {
            if line && run.len() > 1 {
                chart
                    .draw_series(LineSeries::new(
                        run.iter().copied(),
                        colour.stroke_width(width),
                    ))
                    .map_err(drawing_error)?;
            }
            // A lone point of a line series would otherwise be invisible.
            if markers || run.len() == 1 {
                chart
                    .draw_series(run.iter().map(|&p| Circle::new(p, radius, colour.filled())))
                    .map_err(drawing_error)?;
            }
        }
        if with_legend && !series.name.is_empty() && labelled < listed {
            labelled += 1;
            let half = theme.px(10.0);
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(drawing_error)?
                .label(series.name.as_str())
                .legend(move |(lx, ly)| {
                    let mut glyph = Glyph::at((lx, ly));
                    if line {
                        glyph = glyph.line((0, 0), (2 * half, 0), colour.stroke_width(width));
                    }
                    if markers {
                        glyph = glyph.circle((half, 0), radius, colour.filled());
                    }
                    glyph
                });
        }
    }

    if visible().next().is_none() {
        no_data(
            &mut chart,
            theme,
            ((x.lo + x.hi) / 2.0, (y.lo + y.hi) / 2.0),
        )?;
    }
    if with_legend && listed < named {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(drawing_error)?
            .label(more_entries(named - listed));
    }
    if with_legend {
        let corner = legend_corner(visible().map(|&(px, py)| (x.fraction(px), y.fraction(py))));
        draw_legend(&mut chart, theme, corner)?;
    }
    Ok(())
}
