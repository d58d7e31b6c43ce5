//! Line plots: curves over a common x axis, linear or logarithmic on either axis. Curves
//! may share a colour (a group) and a dash pattern (a case); markers carry tooltips with
//! their values; points a curve lacks are marked on the x axis; curves that lie on top of
//! each other say so in the legend.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::axis::{format_value, Axis, Scale};
use crate::chart::{
    cartesian, draw_legend, drawing_error, legend_capacity, legend_corner, more_entries, no_data,
    titled,
};
use crate::glyph::{Annotate, Annotation, Glyph};
use crate::theme::{palette, Theme};
use crate::{LinePlot, ReportError, Series, Style};

/// Two curves coincide when they have the same x values and their y values differ by at
/// most this fraction of the span of all y values (in plot space): less than a line's
/// width at the usual sizes.
const COINCIDE_FRACTION: f64 = 0.003;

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
fn bars(series: &Series, xs: Scale, ys: Scale) -> Vec<(f64, f64, f64)> {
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

/// The groups of curves of `plot` that lie on top of each other (see
/// [`COINCIDE_FRACTION`]), each in series order; curves that coincide with none are in no
/// group. A caption can then say so, as the legend does.
pub fn coinciding(plot: &LinePlot) -> Vec<Vec<usize>> {
    let (xs, ys) = (Scale::from_log(plot.log_x), Scale::from_log(plot.log_y));
    let shown: Vec<Vec<(f64, f64)>> = plot
        .series
        .iter()
        .map(|s| runs(&s.points, xs, ys).concat())
        .collect();
    let (lo, hi) = shown
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let tolerance = COINCIDE_FRACTION * (hi - lo).max(0.0);
    let same = |a: &[(f64, f64)], b: &[(f64, f64)]| {
        a.len() >= 2
            && a.len() == b.len()
            && a.iter().zip(b).all(|(p, q)| {
                (p.0 - q.0).abs() <= 1e-12 * p.0.abs().max(q.0.abs())
                    && (p.1 - q.1).abs() <= tolerance
            })
    };
    let mut group_of: Vec<Option<usize>> = vec![None; shown.len()];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for j in 0..shown.len() {
        if group_of[j].is_some() {
            continue;
        }
        for i in 0..j {
            if same(&shown[i], &shown[j]) {
                let g = match group_of[i] {
                    Some(g) => g,
                    None => {
                        groups.push(vec![i]);
                        group_of[i] = Some(groups.len() - 1);
                        groups.len() - 1
                    }
                };
                groups[g].push(j);
                group_of[j] = Some(g);
                break;
            }
        }
    }
    groups
}

/// The on and off lengths of dash pattern `dash` at scale 1 (0: solid).
fn dash_pattern(dash: usize) -> Option<(f64, f64)> {
    const PATTERNS: [(f64, f64); 4] = [(9.0, 5.0), (3.0, 3.5), (14.0, 4.0), (6.0, 2.5)];
    (dash > 0).then(|| PATTERNS[(dash - 1) % PATTERNS.len()])
}

/// A legend sample of a line `2 half` long, dashed as `pattern` (in pixels).
fn legend_line(
    mut glyph: Glyph<(i32, i32)>,
    half: i32,
    pattern: Option<(i32, i32)>,
    style: ShapeStyle,
) -> Glyph<(i32, i32)> {
    match pattern {
        None => glyph.line((0, 0), (2 * half, 0), style),
        Some((on, off)) => {
            // From just after the marker at the start.
            let mut x = off;
            while x < 2 * half {
                glyph = glyph.line((x, 0), ((x + on).min(2 * half), 0), style);
                x += on + off;
            }
            glyph
        }
    }
}

pub(crate) fn draw<DB: DrawingBackend + Annotate>(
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
    let gaps: Vec<(usize, f64, &str)> = plot
        .gaps
        .iter()
        .filter(|g| g.series < plot.series.len())
        .filter_map(|g| Some((g.series, xs.forward(g.x)?, g.reason.as_str())))
        .collect();
    let visible = || series_runs.iter().flatten().flatten();
    let bar_ends = || {
        series_bars
            .iter()
            .flatten()
            .flat_map(|&(_, lo, hi)| [lo, hi])
    };
    let x = Axis::fit_plot_space(
        "x",
        xs,
        visible().map(|p| p.0).chain(gaps.iter().map(|g| g.1)),
        true,
    )?;
    let y = Axis::fit_plot_space("y", ys, visible().map(|p| p.1).chain(bar_ends()), true)?;

    let area = titled(root, &plot.title, theme)?;
    let mut chart = cartesian(&area, theme, &x, &y, &plot.x_label, &plot.y_label)?;
    let width = theme.stroke(2.0);
    let radius = theme.px(3.5);
    let named = plot.series.iter().filter(|s| !s.name.is_empty()).count();
    let with_legend = (plot.series.len() > 1 || !gaps.is_empty()) && named > 0;
    // Entries beyond what the plot's height holds are summed up in one last entry.
    let capacity = legend_capacity(&chart, theme).saturating_sub(usize::from(!gaps.is_empty()));
    let listed = if named > capacity {
        capacity.saturating_sub(1)
    } else {
        named
    };
    let mut labelled = 0;
    let mut coincides = vec![false; plot.series.len()];
    for group in coinciding(plot) {
        for i in group {
            coincides[i] = true;
        }
    }
    let value_of = |axis: &Axis, t: f64| match axis.scale {
        Scale::Linear => t,
        Scale::Log => 10f64.powf(t),
    };

    for (i, (series, runs)) in plot.series.iter().zip(&series_runs).enumerate() {
        let colour = palette(series.colour.unwrap_or(i));
        let line = matches!(series.style, Style::Line | Style::LineMarkers);
        let markers = matches!(series.style, Style::Markers | Style::LineMarkers);
        let pattern = dash_pattern(series.dash).map(|(on, off)| (theme.px(on), theme.px(off)));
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
        let style = colour.stroke_width(width);
        for run in runs {
            if line && run.len() > 1 {
                match pattern {
                    None => chart
                        .draw_series(LineSeries::new(run.iter().copied(), style))
                        .map(|_| ()),
                    Some((on, off)) => chart
                        .draw_series(DashedLineSeries::new(run.iter().copied(), on, off, style))
                        .map(|_| ()),
                }
                .map_err(drawing_error)?;
            }
            // A lone point of a line series would otherwise be invisible.
            if markers || run.len() == 1 {
                chart
                    .draw_series(run.iter().map(|&p| {
                        let mut tip = String::new();
                        if !series.name.is_empty() {
                            tip.push_str(&series.name);
                            tip.push('\n');
                        }
                        tip.push_str(&format!(
                            "{} = {}\n{} = {}",
                            plot.x_label,
                            format_value(value_of(&x, p.0)),
                            plot.y_label,
                            format_value(value_of(&y, p.1))
                        ));
                        Glyph::at(p)
                            .circle((0, 0), radius, colour.filled())
                            .annotated(Annotation {
                                title: tip,
                                ..Annotation::default()
                            })
                    }))
                    .map_err(drawing_error)?;
            }
        }
        if with_legend && !series.name.is_empty() && labelled < listed {
            labelled += 1;
            let half = theme.px(10.0);
            let label = if coincides[i] {
                format!("{} (coincides)", series.name)
            } else {
                series.name.clone()
            };
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(drawing_error)?
                .label(label)
                .legend(move |(lx, ly)| {
                    let mut glyph = Glyph::at((lx, ly));
                    if line {
                        glyph = legend_line(glyph, half, pattern, style);
                    }
                    // A dashed sample keeps its marker at its start, clear of the dashes
                    // that tell it from a solid one.
                    if markers {
                        let at = if pattern.is_some() && line { 0 } else { half };
                        glyph = glyph.circle((at, 0), radius, colour.filled());
                    }
                    glyph
                });
        }
    }

    // Points a curve lacks: a cross on the x axis in its colour, stacked where several
    // curves lack the same x, with the reason as its tooltip.
    let arm = theme.px(5.0);
    let mut stacked: Vec<(f64, i32)> = Vec::new();
    for &(s, gx, reason) in &gaps {
        let colour = palette(plot.series[s].colour.unwrap_or(s));
        let level = stacked
            .iter()
            .filter(|(x0, _)| (x0 - gx).abs() <= 1e-9 * (x.hi - x.lo))
            .count() as i32;
        stacked.push((gx, level));
        let dy = -(arm + 2) - level * (2 * arm + 2);
        let style = colour.stroke_width(theme.stroke(2.0));
        let title = format!(
            "{}{}no result at {} = {}: {reason}",
            plot.series[s].name,
            if plot.series[s].name.is_empty() {
                ""
            } else {
                ": "
            },
            plot.x_label,
            format_value(value_of(&x, gx))
        );
        chart
            .draw_series(std::iter::once(
                Glyph::at((gx, y.lo))
                    .line((-arm, dy - arm), (arm, dy + arm), style)
                    .line((-arm, dy + arm), (arm, dy - arm), style)
                    .annotated(Annotation {
                        title,
                        ..Annotation::default()
                    }),
            ))
            .map_err(drawing_error)?;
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
    if with_legend && !gaps.is_empty() {
        let style = crate::theme::INK.stroke_width(theme.stroke(2.0));
        let half = theme.px(10.0);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(drawing_error)?
            .label("no result there (failed or not converged)")
            .legend(move |(lx, ly)| {
                Glyph::at((lx + half, ly))
                    .line((-arm, -arm), (arm, arm), style)
                    .line((-arm, arm), (arm, -arm), style)
            });
    }
    if with_legend {
        let corner = legend_corner(visible().map(|&(px, py)| (x.fraction(px), y.fraction(py))));
        draw_legend(&mut chart, theme, corner)?;
    }
    Ok(())
}
