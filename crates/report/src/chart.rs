//! Building blocks shared by the figures: the Cartesian frame with its mesh and labels,
//! the colour bar, the legend placement and the "no data" note.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::axis::{Axis, Scale};
use crate::theme::{colour_scale, Theme, INK};
use crate::ReportError;

/// The coordinates of every Cartesian figure: plot space on both axes, with the ticks and
/// labels computed in [`crate::axis`].
pub(crate) type Coord = Cartesian2d<Axis, Axis>;

/// Turns any plotters error into ours; the backends' errors carry no data worth keeping
/// beyond their message.
pub(crate) fn drawing_error<E: std::fmt::Display>(e: E) -> ReportError {
    ReportError::Drawing(e.to_string())
}

/// The pixel size of `text` in `style`, or a rough estimate should measuring fail (it only
/// fails for a font that is not registered, which [`crate::theme::ensure_font`] rules out).
pub(crate) fn text_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
) -> (u32, u32) {
    area.estimate_text_size(text, style).unwrap_or_else(|_| {
        let size = style.font.get_size();
        (
            (size * 0.6 * text.chars().count() as f64) as u32,
            size as u32,
        )
    })
}

/// `text`, cut short with an ellipsis if it is wider than `max_width` pixels in `style`:
/// a label that runs off the image is worse than a shortened one.
pub(crate) fn fit_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
    max_width: u32,
) -> String {
    if text_size(area, text, style).0 <= max_width {
        return text.to_string();
    }
    let chars: Vec<char> = text.chars().collect();
    let shortened = |n: usize| {
        let mut s: String = chars[..n].iter().collect::<String>().trim_end().to_string();
        s.push('…');
        s
    };
    // The longest prefix that fits, by bisection on its length in characters.
    let (mut fits, mut fails) = (0, chars.len());
    while fails - fits > 1 {
        let mid = (fits + fails) / 2;
        if text_size(area, &shortened(mid), style).0 <= max_width {
            fits = mid;
        } else {
            fails = mid;
        }
    }
    shortened(fits)
}

/// `text` in at most two lines of at most `max_width` pixels in `style`: one line if it
/// fits, else split at the space that balances the two lines best. A line that still does
/// not fit is shortened with an ellipsis, but a trailing unit in brackets (`[m/s²]`) is
/// kept whole: a label may lose words, never its unit.
pub(crate) fn wrap_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
    max_width: u32,
) -> Vec<String> {
    let width = |s: &str| text_size(area, s, style).0;
    if width(text) <= max_width || !text.contains(' ') {
        return vec![shorten(area, text, style, max_width)];
    }
    // A number and its unit ("20 m/s", "0.5 1/m") stay on one line where another split
    // exists.
    let keeps_unit = |i: usize| {
        let before = text[..i].ends_with(|c: char| c.is_ascii_digit());
        let after = text[i + 1..].starts_with(|c: char| c.is_lowercase() || c == '1' || c == '[');
        !(before && after)
    };
    let spaces: Vec<usize> = text.match_indices(' ').map(|(i, _)| i).collect();
    let preferred: Vec<usize> = spaces.iter().copied().filter(|&i| keeps_unit(i)).collect();
    let candidates = if preferred.is_empty() {
        &spaces
    } else {
        &preferred
    };
    let (first, second) = candidates
        .iter()
        .map(|&i| (text[..i].trim_end(), text[i + 1..].trim_start()))
        .min_by_key(|(a, b)| width(a).max(width(b)))
        .unwrap_or((text, ""));
    [first, second]
        .iter()
        .filter(|l| !l.is_empty())
        .map(|l| shorten(area, l, style, max_width))
        .collect()
}

/// `text` shortened to `max_width` with an ellipsis before its trailing `[unit]`, if any.
fn shorten<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    style: &TextStyle,
    max_width: u32,
) -> String {
    if text_size(area, text, style).0 <= max_width {
        return text.to_string();
    }
    match text.rfind(" [").filter(|_| text.ends_with(']')) {
        Some(i) => {
            let unit = &text[i..];
            let room = max_width.saturating_sub(text_size(area, unit, style).0);
            format!("{}{unit}", fit_text(area, &text[..i], style, room))
        }
        None => fit_text(area, text, style, max_width),
    }
}

/// Draws the title across the top of `root` (in up to two lines) and returns the area
/// below it; the area itself when the theme has no title (a page's heading says it).
pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    theme: &Theme,
) -> Result<DrawingArea<DB, Shift>, ReportError> {
    if title.trim().is_empty() || !theme.title {
        return Ok(root.clone());
    }
    let style = theme.title();
    let (width, _) = root.dim_in_pixel();
    let lines = wrap_text(root, title, &style, width.saturating_sub(theme.upx(20.0)));
    let line_h = text_size(root, "Xg", &style).1 as i32;
    let gap = theme.px(8.0);
    let centred = style.pos(Pos::new(HPos::Center, VPos::Top));
    for (k, line) in lines.iter().enumerate() {
        root.draw_text(
            line,
            &centred,
            (
                (width / 2) as i32,
                gap + k as i32 * (line_h + theme.px(2.0)),
            ),
        )
        .map_err(drawing_error)?;
    }
    let used = gap + lines.len() as i32 * (line_h + theme.px(2.0)) + gap;
    Ok(root.split_vertically(used).1)
}

/// Builds a Cartesian chart over two fitted axes and draws its frame, grid, tick labels and
/// axis labels. The label areas are sized from the actual tick label text, so long labels
/// are never clipped and short ones waste no space; an axis label too long for its side
/// is set on two lines.
pub(crate) fn cartesian<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    theme: &Theme,
    x: &Axis,
    y: &Axis,
    x_label: &str,
    y_label: &str,
) -> Result<ChartContext<'a, DB, Coord>, ReportError> {
    let tick = theme.tick();
    let desc = theme.axis_label();
    let widest_y = y
        .ticks
        .iter()
        .map(|(_, label)| text_size(area, label, &tick).0)
        .max()
        .unwrap_or(0);
    let tick_h = text_size(area, "0", &tick).1;
    let desc_h = text_size(area, "Xg", &desc).1;
    let gap = theme.upx(8.0);
    let mark = theme.px(5.0);

    let (width, height) = area.dim_in_pixel();
    let (margin, margin_right) = (theme.upx(12.0), theme.upx(20.0));
    // Axis labels are centred on the plotting area, so that is the room they have; the
    // room depends on the label areas, which depend on the lines: one line is assumed to
    // find the room, which two lines barely change.
    let lines_of = |label: &str, room: u32| {
        if label.trim().is_empty() {
            Vec::new()
        } else {
            wrap_text(area, label, &desc, room)
        }
    };
    let y_one = widest_y + 2 * gap + desc_h + gap;
    let x_one = tick_h + 2 * gap + desc_h + gap;
    let x_lines = lines_of(x_label, width.saturating_sub(y_one + margin + margin_right));
    let y_lines = lines_of(y_label, height.saturating_sub(x_one + 2 * margin));
    let block = |lines: &[String]| {
        if lines.is_empty() {
            0
        } else {
            lines.len() as u32 * desc_h + gap
        }
    };
    let y_area = widest_y + 2 * gap + block(&y_lines);
    let x_area = tick_h + 2 * gap + block(&x_lines);
    let mut chart = ChartBuilder::on(area)
        .margin(margin)
        .margin_right(margin_right)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x.clone(), y.clone())
        .map_err(drawing_error)?;

    chart
        .configure_mesh()
        .label_style(tick.clone())
        .axis_style(INK.stroke_width(1))
        .bold_line_style(RGBColor(210, 210, 210).stroke_width(1))
        .light_line_style(RGBColor(238, 238, 238).stroke_width(1))
        .set_all_tick_mark_size(mark)
        .draw()
        .map_err(drawing_error)?;

    // The axis labels, drawn here rather than by the mesh, which has one line only.
    let (base_x, base_y) = area.get_base_pixel();
    let (cols, rows) = chart.plotting_area().get_pixel_range();
    let centre_x = (cols.start + cols.end) / 2 - base_x;
    let centre_y = (rows.start + rows.end) / 2 - base_y;
    let line = desc_h as i32;
    let x_top = rows.end - base_y + gap as i32 + tick_h as i32 + gap as i32;
    let style = desc.pos(Pos::new(HPos::Center, VPos::Top));
    for (k, text) in x_lines.iter().enumerate() {
        area.draw_text(text, &style, (centre_x, x_top + k as i32 * line))
            .map_err(drawing_error)?;
    }
    // Rotated a quarter turn counter-clockwise, a line's top faces left: the first line
    // is the leftmost.
    let y_left = cols.start - base_x - (y_area as i32) + (gap as i32) / 2;
    let rotated = desc
        .transform(FontTransform::Rotate270)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (k, text) in y_lines.iter().enumerate() {
        area.draw_text(text, &rotated, (y_left.max(0) + k as i32 * line, centre_y))
            .map_err(drawing_error)?;
    }
    Ok(chart)
}

/// The legend corner that covers the fewest of the given points (as fractions 0..1 of the
/// plot width and height, y up), preferring the upper right on ties.
pub(crate) fn legend_corner(points: impl Iterator<Item = (f64, f64)>) -> SeriesLabelPosition {
    // The legend box takes roughly this fraction of the plot in each direction.
    const EXTENT: f64 = 0.4;
    let mut counts = [0usize; 4];
    for (fx, fy) in points {
        let right = fx > 1.0 - EXTENT;
        let left = fx < EXTENT;
        let upper = fy > 1.0 - EXTENT;
        let lower = fy < EXTENT;
        counts[0] += usize::from(right && upper);
        counts[1] += usize::from(left && upper);
        counts[2] += usize::from(right && lower);
        counts[3] += usize::from(left && lower);
    }
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best].clone()
}

/// Line height of plotters' multi-line legend text, in font sizes.
const LEGEND_LINE_HEIGHT: f64 = 1.25;

/// How many legend entries fit the height of `chart`'s plotting area in the box
/// [`draw_legend`] draws (at least one).
pub(crate) fn legend_capacity<DB: DrawingBackend>(
    chart: &ChartContext<'_, DB, Coord>,
    theme: &Theme,
) -> usize {
    let (_, height) = chart.plotting_area().dim_in_pixel();
    let usable = f64::from(height) - 4.0 * f64::from(theme.px(10.0));
    let row = LEGEND_LINE_HEIGHT * theme.tick().font.get_size();
    ((usable / row).floor() as usize).max(1)
}

/// The legend entry that stands for the series left out: "… and 12 more".
pub(crate) fn more_entries(left_out: usize) -> String {
    format!("… and {left_out} more")
}

/// Draws the series labels of `chart` in a framed box at `corner`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coord>,
    theme: &Theme,
    corner: SeriesLabelPosition,
) -> Result<(), ReportError> {
    chart
        .configure_series_labels()
        .position(corner)
        .margin(theme.px(10.0))
        .legend_area_size(theme.px(28.0))
        .label_font(theme.tick())
        .background_style(WHITE.mix(0.9))
        .border_style(INK.mix(0.5))
        .draw()
        .map_err(drawing_error)
}

/// Writes "no data" in the middle of the chart, so that an empty figure says why it is.
pub(crate) fn no_data<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Coord>,
    theme: &Theme,
    centre: (f64, f64),
) -> Result<(), ReportError> {
    let grey = INK.mix(0.6);
    let style = theme
        .text(16.0)
        .color(&grey)
        .pos(Pos::new(HPos::Center, VPos::Center));
    chart
        .draw_series(std::iter::once(Text::new("no data", centre, style)))
        .map_err(drawing_error)?;
    Ok(())
}

/// The width the colour bar needs beside a plot, from its tick labels.
pub(crate) fn colour_bar_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    theme: &Theme,
    scale: &Axis,
    label: &str,
) -> u32 {
    let widest = scale
        .ticks
        .iter()
        .map(|(_, l)| text_size(area, l, &theme.tick()).0)
        .max()
        .unwrap_or(0);
    let desc = if label.trim().is_empty() {
        0
    } else {
        text_size(area, "Xg", &theme.axis_label()).1 + theme.upx(8.0)
    };
    theme.upx(10.0) + theme.upx(18.0) + widest + theme.upx(16.0) + desc + theme.upx(8.0)
}

/// Draws a vertical viridis colour bar for `scale` in `area`, its ends level with the
/// plotting rows `rows` (absolute pixel rows of the neighbouring plot) so the two line up.
pub(crate) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    theme: &Theme,
    scale: &Axis,
    label: &str,
    rows: Range<i32>,
) -> Result<(), ReportError> {
    /// Bands that make up the gradient: enough that no step between them is visible.
    const BANDS: usize = 128;
    let (_, own_rows) = area.get_pixel_range();
    let top = (rows.start - own_rows.start).max(0);
    let bottom = (own_rows.end - rows.end).max(0);
    let widest = scale
        .ticks
        .iter()
        .map(|(_, l)| text_size(area, l, &theme.tick()).0)
        .max()
        .unwrap_or(0);
    let desc = if label.trim().is_empty() {
        0
    } else {
        text_size(area, "Xg", &theme.axis_label()).1 + theme.upx(8.0)
    };
    let label = shorten(
        area,
        label,
        &theme.axis_label(),
        (rows.end - rows.start).max(0) as u32,
    );
    let mut bar = ChartBuilder::on(area)
        .margin_left(theme.px(10.0))
        .margin_right(theme.px(8.0))
        .margin_top(top)
        .margin_bottom(bottom)
        .set_label_area_size(LabelAreaPosition::Right, widest + theme.upx(16.0) + desc)
        .build_cartesian_2d(Axis::bare(0.0, 1.0), scale.clone())
        .map_err(drawing_error)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .label_style(theme.tick())
        .axis_desc_style(theme.axis_label())
        .axis_style(INK.stroke_width(1))
        .set_all_tick_mark_size(theme.px(5.0))
        .draw()
        .map_err(drawing_error)?;
    let (lo, hi) = (scale.lo, scale.hi);
    let band = (hi - lo) / BANDS as f64;
    bar.draw_series((0..BANDS).map(|i| {
        let v0 = lo + band * i as f64;
        let colour = colour_scale(v0 + 0.5 * band, lo, hi);
        // Each band reaches into the next one, which overdraws it: bands that merely met
        // could leave a white row where both edges round away from each other.
        Rectangle::new(
            [(0.0, v0), (1.0, (v0 + 2.0 * band).min(hi))],
            colour.filled(),
        )
    }))
    .map_err(drawing_error)?;
    bar.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        INK.stroke_width(1),
    )))
    .map_err(drawing_error)?;
    Ok(())
}

/// Fits the colour scale to the finite colour values: linear, exactly their range.
pub(crate) fn colour_axis(values: impl IntoIterator<Item = f64>) -> Result<Axis, ReportError> {
    Axis::fit("colour", Scale::Linear, values, false)
}
