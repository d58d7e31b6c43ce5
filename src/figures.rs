//! Turns a study's result rows into the report crate's figures and page: which rows each
//! figure shows, how curves are grouped, the Pareto fronts and the rows on them.

use std::collections::BTreeMap;

use anyhow::Result;
use ridelab_model::hysteresis::hysteresis_loop;
use ridelab_report::{
    render_svg, Figure, LinePlot, Page, ParallelPlot, ScatterPlot, Section, Series, Style, Table,
};
use ridelab_study::{
    column_label, format_number, pareto, same_value, Case, FigureKind, FigureSpec, Mode, Row, Study,
};

/// Most designs drawn as individual markers or polylines in one figure; beyond this a
/// deterministic evenly spaced subset is drawn (the Pareto front is always drawn whole).
pub const MAX_DRAWN: usize = 20_000;

/// One rendered-ready figure, the rows on its Pareto front (if any) and a note for the
/// caption.
pub struct Built {
    pub spec: FigureSpec,
    pub figure: Figure,
    pub front: Option<Vec<Row>>,
    pub note: String,
}

fn selected<'a>(
    study: &Study,
    rows: &'a [Row],
    cases: &[Case],
    filter: &[(String, f64)],
) -> Vec<&'a Row> {
    let keys = study.swept_keys();
    rows.iter()
        .filter(|r| cases.contains(&r.case) && r.converged())
        .filter(|r| {
            filter
                .iter()
                .all(|(k, v)| r.get(&keys, k).is_some_and(|x| same_value(x, *v)))
        })
        .collect()
}

/// Every `len / max`-th index, so that at most about `max` remain.
fn thin(len: usize, max: usize) -> impl Iterator<Item = usize> {
    let step = len.div_ceil(max.max(1)).max(1);
    (0..len).step_by(step)
}

fn describe(keys: &[&str], row: &Row, skip: &[&str]) -> String {
    keys.iter()
        .zip(&row.swept)
        .filter(|(k, _)| !skip.contains(k))
        .map(|(k, v)| {
            format!(
                "{} = {}",
                k.rsplit('.').next().unwrap_or(k),
                format_number(*v)
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Builds every figure of the study from its rows (sorted by point and case).
pub fn build(study: &Study, rows: &[Row]) -> Result<Vec<Built>> {
    let keys = study.swept_keys();
    let mut out = Vec::new();
    for spec in &study.figures {
        let mut note = String::new();
        let mut front_rows = None;
        let figure: Figure = match &spec.kind {
            FigureKind::Line {
                x,
                y,
                cases,
                filter,
                log_x,
                log_y,
            } => {
                let chosen = selected(study, rows, cases, filter);
                let sampled = matches!(study.sweep.mode, Mode::LatinHypercube | Mode::Random);
                // Curves follow x along the other swept keys only on a grid: zipped keys
                // move together with x, sampled ones are all different.
                let grouped = study.sweep.mode == Mode::Grid;
                let fixed: Vec<&str> = filter.iter().map(|(k, _)| k.as_str()).collect();
                let mut groups: BTreeMap<(usize, String), Vec<(f64, f64)>> = BTreeMap::new();
                for r in &chosen {
                    let (Some(xv), Some(yv)) = (r.get(&keys, x), r.get(&keys, y)) else {
                        continue;
                    };
                    let case_index = study.cases.iter().position(|c| *c == r.case).unwrap_or(0);
                    let mut skip = fixed.clone();
                    skip.push(x.as_str());
                    let rest = if grouped {
                        describe(&keys, r, &skip)
                    } else {
                        String::new()
                    };
                    groups.entry((case_index, rest)).or_default().push((xv, yv));
                }
                let series = groups
                    .into_iter()
                    .map(|((c, rest), mut points)| {
                        points.sort_by(|a, b| a.0.total_cmp(&b.0));
                        let name = if rest.is_empty() {
                            study.cases[c].name()
                        } else {
                            format!("{}, {rest}", study.cases[c].name())
                        };
                        let style = if sampled {
                            Style::Markers
                        } else if points.len() <= 40 {
                            Style::LineMarkers
                        } else {
                            Style::Line
                        };
                        Series {
                            name,
                            points,
                            style,
                        }
                    })
                    .collect();
                LinePlot {
                    title: spec.title.clone(),
                    x_label: column_label(x),
                    y_label: column_label(y),
                    series,
                    log_x: *log_x,
                    log_y: *log_y,
                }
                .into()
            }
            FigureKind::Pareto {
                objectives,
                cases,
                mark,
                filter,
                log_x,
                log_y,
            } => {
                let chosen = selected(study, rows, cases, filter);
                let value = |r: &Row, k: usize| r.get(&keys, &objectives[k]).unwrap_or(f64::NAN);
                let on_front: Vec<usize> = if objectives.len() == 2 {
                    let pts: Vec<[f64; 2]> =
                        chosen.iter().map(|r| [value(r, 0), value(r, 1)]).collect();
                    pareto::front(&pts)
                } else {
                    let pts: Vec<[f64; 3]> = chosen
                        .iter()
                        .map(|r| [value(r, 0), value(r, 1), value(r, 2)])
                        .collect();
                    pareto::front(&pts)
                };
                let front: Vec<&Row> = on_front.iter().map(|&i| chosen[i]).collect();
                // The line: the two-objective front of the front's members, by x.
                let members: Vec<[f64; 2]> =
                    front.iter().map(|r| [value(r, 0), value(r, 1)]).collect();
                let mut line: Vec<(f64, f64)> = pareto::front(&members)
                    .into_iter()
                    .map(|i| (members[i][0], members[i][1]))
                    .collect();
                line.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
                line.dedup();
                let colour = |r: &Row| (objectives.len() == 3).then(|| value(r, 2));
                let cloud: Vec<&Row> = if objectives.len() == 3 {
                    front.clone()
                } else {
                    chosen.clone()
                };
                let mut points: Vec<(f64, f64, Option<f64>)> = thin(cloud.len(), MAX_DRAWN)
                    .map(|i| (value(cloud[i], 0), value(cloud[i], 1), colour(cloud[i])))
                    .collect();
                if cloud.len() > MAX_DRAWN {
                    note = format!("{} of {} designs drawn; ", points.len(), cloud.len());
                    points.extend(front.iter().map(|r| (value(r, 0), value(r, 1), colour(r))));
                }
                note.push_str(&format!(
                    "{} of {} designs ({}) on the front",
                    front.len(),
                    chosen.len(),
                    cases.iter().map(Case::name).collect::<Vec<_>>().join(", ")
                ));
                if objectives.len() == 3 {
                    note.push_str(&format!(
                        "; the points are the three-objective front, coloured by {}, the line its \
                         two-objective envelope",
                        objectives[2]
                    ));
                }
                let mut marked: Vec<(String, f64, f64)> = Vec::new();
                for r in selected(study, rows, mark, filter) {
                    let (x, y) = (value(r, 0), value(r, 1));
                    if marked
                        .iter()
                        .any(|(_, a, b)| same_value(*a, x) && same_value(*b, y))
                    {
                        continue;
                    }
                    if marked.len() == 8 {
                        break;
                    }
                    marked.push((r.case.name(), x, y));
                }
                front_rows = Some(front.iter().map(|r| (*r).clone()).collect());
                ScatterPlot {
                    title: spec.title.clone(),
                    x_label: column_label(&objectives[0]),
                    y_label: column_label(&objectives[1]),
                    colour_label: objectives.get(2).map(|o| column_label(o)),
                    points,
                    front: line,
                    marked,
                    log_x: *log_x,
                    log_y: *log_y,
                }
                .into()
            }
            FigureKind::Parallel {
                columns,
                colour,
                cases,
                filter,
            } => {
                let chosen = selected(study, rows, cases, filter);
                let drawn: Vec<&Row> = thin(chosen.len(), MAX_DRAWN / 4)
                    .map(|i| chosen[i])
                    .collect();
                if drawn.len() < chosen.len() {
                    note = format!("{} of {} designs drawn", drawn.len(), chosen.len());
                }
                // Keys swept on a log scale get a log axis: log10 of the value.
                let log_axis: Vec<bool> = columns
                    .iter()
                    .map(|c| {
                        study.sweep.axes.iter().any(|a| {
                            a.key == c
                                && matches!(
                                    a.values,
                                    ridelab_study::AxisValues::Range { log: true, .. }
                                        | ridelab_study::AxisValues::Bounds { log: true, .. }
                                )
                        })
                    })
                    .collect();
                ParallelPlot {
                    title: spec.title.clone(),
                    axes: columns
                        .iter()
                        .zip(&log_axis)
                        .map(|(c, &log)| {
                            if log {
                                format!("log₁₀ {}", column_label(c))
                            } else {
                                column_label(c)
                            }
                        })
                        .collect(),
                    lines: drawn
                        .iter()
                        .map(|r| {
                            columns
                                .iter()
                                .zip(&log_axis)
                                .map(|(c, &log)| {
                                    let v = r.get(&keys, c).unwrap_or(f64::NAN);
                                    if log {
                                        v.log10()
                                    } else {
                                        v
                                    }
                                })
                                .collect()
                        })
                        .collect(),
                    colour: colour.as_ref().map_or_else(Vec::new, |c| {
                        drawn
                            .iter()
                            .map(|r| r.get(&keys, c).unwrap_or(f64::NAN))
                            .collect()
                    }),
                    colour_label: colour.as_ref().map(|c| column_label(c)).unwrap_or_default(),
                }
                .into()
            }
            FigureKind::Hysteresis { amplitudes, params } => {
                let mut series = Vec::new();
                for &q0 in amplitudes {
                    let mut points: Vec<(f64, f64)> = hysteresis_loop(params, q0, 3, 2000)?
                        .into_iter()
                        .map(|p| (p.deflection, p.force / 1e3))
                        .collect();
                    // Close the steady loop: its last sample precedes the first.
                    if let Some(&first) = points.first() {
                        points.push(first);
                    }
                    series.push(Series {
                        name: format!("q0 = {} m", format_number(q0)),
                        points,
                        style: Style::Line,
                    });
                }
                let h = &params.hysteresis;
                note = format!(
                    "alpha = {}, gamma = {} 1/m^n, eta = {} 1/m^n, A = {}, n = {}, k = {} N/m",
                    format_number(h.alpha),
                    format_number(h.gamma),
                    format_number(h.eta),
                    format_number(h.amplitude),
                    format_number(h.exponent),
                    format_number(params.vehicle.stiffness)
                );
                LinePlot {
                    title: spec.title.clone(),
                    x_label: "Suspension deflection q [m]".into(),
                    y_label: "Spring force αkq + (1 − α)kz [kN]".into(),
                    series,
                    log_x: false,
                    log_y: false,
                }
                .into()
            }
        };
        out.push(Built {
            spec: spec.clone(),
            figure,
            front: front_rows,
            note,
        });
    }
    Ok(out)
}

/// Provenance shown at the top of the report (deterministic: no clock time).
pub struct Provenance<'a> {
    pub version: &'a str,
    pub sha256: &'a str,
    pub points: usize,
}

/// The HTML page: provenance, the plan, a convergence table, then each figure with its
/// caption (and, for a Pareto figure, the front's first rows).
pub fn page(
    study: &Study,
    rows: &[Row],
    built: &[Built],
    svgs: &[String],
    prov: &Provenance,
) -> Page {
    let mut intro = String::new();
    if !study.description.is_empty() {
        intro.push_str(study.description.trim());
        intro.push_str("\n\n");
    }
    intro.push_str(&format!(
        "Generated by ridelab {} from the study file of {} (SHA-256 {}), seed {}: {} points x \
         {} cases = {} evaluations by the covariance method (equivalent linearization iterated \
         to a relative change of {:e}).",
        prov.version,
        study.name,
        prov.sha256,
        study.seed,
        prov.points,
        study.cases.len(),
        rows.len(),
        study.settings.tolerance
    ));
    let mut sections = Vec::new();
    let plan_rows: Vec<Vec<String>> = study
        .sweep
        .axes
        .iter()
        .map(|a| {
            use ridelab_study::AxisValues as V;
            let desc = match &a.values {
                V::List(v) => v
                    .iter()
                    .map(|x| format_number(*x))
                    .collect::<Vec<_>>()
                    .join(", "),
                V::Range {
                    from,
                    to,
                    steps,
                    log,
                } => format!(
                    "{steps} values, {} from {} to {}",
                    if *log { "logarithmic" } else { "linear" },
                    format_number(*from),
                    format_number(*to)
                ),
                V::Bounds { from, to, log } => format!(
                    "sampled {} between {} and {}",
                    if *log { "log-uniformly" } else { "uniformly" },
                    format_number(*from),
                    format_number(*to)
                ),
            };
            vec![a.key.to_string(), desc]
        })
        .collect();
    let mut conv_rows = Vec::new();
    for case in &study.cases {
        let of_case: Vec<&Row> = rows.iter().filter(|r| r.case == *case).collect();
        let failed = of_case.iter().filter(|r| r.error.is_some()).count();
        let converged = of_case.iter().filter(|r| r.converged()).count();
        conv_rows.push(vec![
            case.name(),
            of_case.len().to_string(),
            converged.to_string(),
            (of_case.len() - converged - failed).to_string(),
            failed.to_string(),
        ]);
    }
    sections.push(Section {
        heading: "Plan".into(),
        text: format!(
            "Sweep mode {} over {} axes; cases: {}. Only converged evaluations appear in the \
             figures.",
            study.sweep.mode.name(),
            study.sweep.axes.len(),
            study
                .cases
                .iter()
                .map(Case::name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        figures: Vec::new(),
        table: Some(Table {
            columns: vec!["key".into(), "values".into()],
            rows: plan_rows,
        }),
    });
    sections.push(Section {
        heading: "Convergence".into(),
        text: String::new(),
        figures: Vec::new(),
        table: Some(Table {
            columns: [
                "case",
                "evaluations",
                "converged",
                "not converged",
                "failed",
            ]
            .map(String::from)
            .to_vec(),
            rows: conv_rows,
        }),
    });
    let keys = study.swept_keys();
    for (b, svg) in built.iter().zip(svgs) {
        let caption = if b.note.is_empty() {
            b.spec.title.clone()
        } else {
            format!("{}: {}", b.spec.title, b.note)
        };
        let table = b.front.as_ref().map(|front| {
            let FigureKind::Pareto { objectives, .. } = &b.spec.kind else {
                unreachable!("only Pareto figures have a front")
            };
            let mut columns = vec!["case".to_string()];
            columns.extend(keys.iter().map(|k| k.to_string()));
            columns.extend(objectives.iter().cloned());
            let mut sorted: Vec<&Row> = front.iter().collect();
            sorted.sort_by(|a, c| {
                let x = |r: &Row| r.get(&keys, &objectives[0]).unwrap_or(f64::NAN);
                x(a).total_cmp(&x(c)).then(a.point.cmp(&c.point))
            });
            let rows = thin(sorted.len(), 25)
                .map(|i| {
                    let r = sorted[i];
                    let mut cells = vec![r.case.name()];
                    cells.extend(r.swept.iter().map(|v| format!("{v:.4e}")));
                    cells.extend(objectives.iter().map(|o| {
                        r.get(&keys, o)
                            .map_or_else(String::new, |v| format!("{v:.4e}"))
                    }));
                    cells
                })
                .collect();
            Table { columns, rows }
        });
        let text = match &b.front {
            Some(front) => format!(
                "{} designs on the front (pareto-{}.csv lists them all; below, up to 25 of them \
                 by increasing {}).",
                front.len(),
                b.spec.name,
                match &b.spec.kind {
                    FigureKind::Pareto { objectives, .. } => objectives[0].as_str(),
                    _ => "",
                }
            ),
            None => String::new(),
        };
        sections.push(Section {
            heading: b.spec.title.clone(),
            text,
            figures: vec![(caption, svg.clone())],
            table,
        });
    }
    Page {
        title: if study.title.is_empty() {
            study.name.clone()
        } else {
            study.title.clone()
        },
        intro,
        sections,
    }
}

/// The SVG of each built figure.
pub fn svgs(built: &[Built], width: u32, height: u32) -> Result<Vec<String>> {
    built
        .iter()
        .map(|b| Ok(render_svg(&b.figure, width, height)?))
        .collect()
}
