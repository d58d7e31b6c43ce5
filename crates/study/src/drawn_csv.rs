//! `<figure>.data.csv`: the data one figure draws, in SI units like results.csv, so that a
//! reader of the report can take the numbers behind any figure. A line figure's curves in
//! long form (a row per point: curve, x, y, the 95% half-width of a Monte Carlo estimate;
//! a row per point a curve lacks, with why); a Pareto or parallel figure's designs, each
//! with its point and case in results.csv, its swept values and what the figure shows.

use crate::collect::{Design, Drawn, FigureData};
use crate::results::format_number;
use crate::study::{FigureKind, Study};

/// A CSV field, quoted when it must be.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn number(v: f64) -> String {
    if v.is_finite() {
        format_number(v)
    } else {
        String::new()
    }
}

fn line(out: &mut String, cells: &[String]) {
    let cells: Vec<String> = cells.iter().map(|c| field(c)).collect();
    out.push_str(&cells.join(","));
    out.push('\n');
}

/// The columns naming a design, and their cells for `d`.
fn design_cells(study: &Study, d: &Design) -> Vec<String> {
    let mut cells = vec![
        d.point.to_string(),
        d.case.control.name().to_string(),
        d.case.model.name().to_string(),
    ];
    cells.extend(d.swept.iter().map(|v| number(*v)));
    cells.extend(std::iter::repeat_n(
        String::new(),
        study.sweep.axes.len().saturating_sub(d.swept.len()),
    ));
    cells
}

fn design_header(study: &Study) -> Vec<String> {
    let mut h = vec!["point".to_string(), "control".into(), "model".into()];
    h.extend(study.swept_keys().iter().map(|k| k.to_string()));
    h
}

/// The data figure `data` of `study` draws, as CSV (see the module documentation).
pub fn figure_data_csv(study: &Study, data: &FigureData) -> Vec<u8> {
    let mut out = String::new();
    match (&data.drawn, &data.spec.kind) {
        (
            Drawn::Line {
                x_label,
                y_label,
                series,
                ..
            },
            kind,
        ) => {
            let (x, y) = match kind {
                FigureKind::Line { x, y, .. } => (x.clone(), y.clone()),
                FigureKind::Frontier { .. } => ("rms_stroke".into(), "rms_acceleration".into()),
                _ => (x_label.clone(), y_label.clone()),
            };
            line(
                &mut out,
                &["curve".into(), x, y, "ci95".into(), "lacks".into()],
            );
            for s in series {
                for (i, &(px, py)) in s.points.iter().enumerate() {
                    let e = s.errors.get(i).copied().map_or(String::new(), number);
                    line(
                        &mut out,
                        &[s.name.clone(), number(px), number(py), e, String::new()],
                    );
                }
            }
            for g in &data.gaps {
                line(
                    &mut out,
                    &[
                        g.curve.clone(),
                        number(g.x),
                        String::new(),
                        String::new(),
                        g.reason.clone(),
                    ],
                );
            }
        }
        (
            Drawn::Scatter {
                points,
                designs,
                marked,
                marked_designs,
                ..
            },
            FigureKind::Pareto { objectives, .. },
        ) => {
            let mut h = design_header(study);
            h.extend(objectives.iter().cloned());
            h.push("drawn as".into());
            line(&mut out, &h);
            let mut seen = std::collections::BTreeSet::new();
            for (d, &(x, y, c)) in designs.iter().zip(points) {
                // A design drawn both in the thinned cloud and on the front is one row.
                if !seen.insert((d.point, d.case.name())) {
                    continue;
                }
                let mut cells = design_cells(study, d);
                cells.extend([number(x), number(y)]);
                if objectives.len() == 3 {
                    cells.push(c.map_or(String::new(), number));
                }
                cells.push("design".into());
                line(&mut out, &cells);
            }
            for (d, (name, x, y)) in marked_designs.iter().zip(marked) {
                let mut cells = design_cells(study, d);
                cells.extend([number(*x), number(*y)]);
                if objectives.len() == 3 {
                    cells.push(String::new());
                }
                cells.push(format!("marked: {name}"));
                line(&mut out, &cells);
            }
        }
        (
            Drawn::Parallel {
                lines,
                colour,
                designs,
                pareto,
                ..
            },
            FigureKind::Parallel {
                columns,
                colour: colour_column,
                ..
            },
        ) => {
            let mut h = design_header(study);
            h.extend(columns.iter().map(|c| format!("axis: {c}")));
            if let Some(c) = colour_column {
                h.push(format!("colour: {c}"));
            }
            h.push("pareto_optimal".into());
            line(&mut out, &h);
            for (i, (d, l)) in designs.iter().zip(lines).enumerate() {
                let mut cells = design_cells(study, d);
                cells.extend(l.iter().map(|v| number(*v)));
                if colour_column.is_some() {
                    cells.push(colour.get(i).copied().map_or(String::new(), number));
                }
                cells.push(
                    if pareto.get(i).copied().unwrap_or(false) {
                        "1"
                    } else {
                        "0"
                    }
                    .into(),
                );
                line(&mut out, &cells);
            }
        }
        (Drawn::Scatter { .. } | Drawn::Parallel { .. }, _) => {}
    }
    out.into_bytes()
}
