//! Maps what a study's figures draw ([`ridelab_study::Collected`]) onto the report crate's
//! figures and page. Which rows a figure shows, how curves are grouped, the thinning and
//! the Pareto fronts are decided in `ridelab-study`; this is only the translation: the
//! units a reader sees (stroke and tyre deflection in mm; the data stay SI), tooltips
//! and table cells in engineering notation with units, the links between a Pareto
//! table's rows and its figure's markers, and captions that say what a figure does not.

use anyhow::Result;
use ridelab_report::{
    coinciding, format_column, format_value, render_page_svg, render_svg, Figure, Gap, LinePlot,
    Marked, Page, PageFigure, ParallelPlot, ScatterPlot, Section, Series, Style, Table, Tip,
};
use ridelab_study::{
    column_header, column_label, describe_value, display_label, display_scale, format_number, thin,
    Case, CaseCounts, Collected, CurveStyle, Design, Drawn, FigureData, FigureKind, Row, Study,
};

/// Most rows of a Pareto table on the page (pareto-<figure>.csv has them all).
const TABLE_ROWS: usize = 25;

/// The quantities a figure's axes show, by column name, where they are columns of
/// results.csv: `(x, y, colour)`.
fn quantities(kind: &FigureKind) -> (Option<&str>, Option<&str>, Option<&str>) {
    match kind {
        FigureKind::Line { x, y, .. } => (Some(x), Some(y), None),
        FigureKind::Pareto { objectives, .. } => (
            objectives.first().map(String::as_str),
            objectives.get(1).map(String::as_str),
            objectives.get(2).map(String::as_str),
        ),
        FigureKind::Frontier { .. } => (Some("rms_stroke"), Some("rms_acceleration"), None),
        _ => (None, None, None),
    }
}

/// The factor to the shown unit and the label of an axis showing column `name` (or the
/// collector's label for an axis that is not a column).
fn shown(name: Option<&str>, label: &str) -> (f64, String) {
    match name {
        Some(n) if display_scale(n) != 1.0 => (display_scale(n), display_label(n)),
        _ => (1.0, label.to_string()),
    }
}

/// `a_rms = 0.1427 m/s²`: a result with its short name, in its shown unit.
fn quantity(name: &str, si: f64) -> String {
    let header = column_header(name);
    let value = format_value(si * display_scale(name));
    match header.rsplit_once(" [") {
        Some((short, unit)) => {
            let unit = unit.trim_end_matches(']');
            if unit == "–" {
                format!("{short} = {value}")
            } else {
                format!("{short} = {value} {unit}")
            }
        }
        None => format!("{header} = {value}"),
    }
}

/// The tooltip of a design: its case and point, the swept keys and the given results,
/// with units, one per line.
fn design_tip(study: &Study, design: &Design, results: &[(&str, f64)]) -> String {
    let keys = study.swept_keys();
    let mut lines = vec![format!(
        "{}, point {} of results.csv",
        design.case.name(),
        design.point
    )];
    lines.push(
        keys.iter()
            .zip(&design.swept)
            .map(|(k, v)| describe_value(k, *v))
            .collect::<Vec<_>>()
            .join(", "),
    );
    lines.extend(results.iter().map(|(n, v)| quantity(n, *v)));
    lines.join("\n")
}

/// The link key of a design of figure `figure`: unique within a page.
fn link_key(study: &Study, figure: &str, point: usize, case: Case) -> String {
    let c = study.cases.iter().position(|k| *k == case).unwrap_or(0);
    format!("{figure}-{point}-{c}")
}

/// The rows of a Pareto figure's table: up to [`TABLE_ROWS`] of its front, by increasing
/// first objective.
fn table_rows<'a>(study: &Study, data: &'a FigureData) -> Vec<&'a Row> {
    let (Some(front), FigureKind::Pareto { objectives, .. }) = (&data.front, &data.spec.kind)
    else {
        return Vec::new();
    };
    let keys = study.swept_keys();
    let mut sorted: Vec<&Row> = front.iter().collect();
    sorted.sort_by(|a, c| {
        let x = |r: &Row| r.get(&keys, &objectives[0]).unwrap_or(f64::NAN);
        x(a).total_cmp(&x(c)).then(a.point.cmp(&c.point))
    });
    thin(sorted.len(), TABLE_ROWS).map(|i| sorted[i]).collect()
}

/// The report crate's figure of one figure's data, in the units a reader sees.
pub fn figure(study: &Study, data: &FigureData) -> Figure {
    let title = data.spec.title.clone();
    let (xq, yq, cq) = quantities(&data.spec.kind);
    match &data.drawn {
        Drawn::Line {
            x_label,
            y_label,
            series,
            log_x,
            log_y,
        } => {
            let (sx, x_label) = shown(xq, x_label);
            let (sy, y_label) = shown(yq, y_label);
            let series: Vec<Series> = series
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let (colour, dash) = data.looks.get(i).copied().unwrap_or((i, 0));
                    Series {
                        name: c.name.clone(),
                        points: c.points.iter().map(|&(x, y)| (x * sx, y * sy)).collect(),
                        style: match c.style {
                            CurveStyle::Line => Style::Line,
                            CurveStyle::Markers => Style::Markers,
                            CurveStyle::LineMarkers => Style::LineMarkers,
                        },
                        errors: c.errors.iter().map(|e| e * sy).collect(),
                        colour: (!data.looks.is_empty()).then_some(colour),
                        dash,
                    }
                })
                .collect();
            let gaps = data
                .gaps
                .iter()
                .filter_map(|g| {
                    let s = series.iter().position(|s| s.name == g.curve)?;
                    Some(Gap {
                        series: s,
                        x: g.x * sx,
                        reason: g.reason.clone(),
                    })
                })
                .collect();
            LinePlot {
                title,
                x_label,
                y_label,
                series,
                log_x: *log_x,
                log_y: *log_y,
                gaps,
            }
            .into()
        }
        Drawn::Scatter {
            x_label,
            y_label,
            colour_label,
            points,
            front,
            marked,
            log_x,
            log_y,
            designs,
            marked_designs,
        } => {
            let (sx, x_label) = shown(xq, x_label);
            let (sy, y_label) = shown(yq, y_label);
            let (sc, colour_label) = match colour_label {
                Some(l) => {
                    let (s, l) = shown(cq, l);
                    (s, Some(l))
                }
                None => (1.0, None),
            };
            let objectives: Vec<&str> = [xq, yq, cq].into_iter().flatten().collect();
            let in_table: Vec<String> = table_rows(study, data)
                .iter()
                .map(|r| link_key(study, &data.spec.name, r.point, r.case))
                .collect();
            // A design drawn twice (in the thinned cloud and on the front) links once.
            let mut linked: Vec<&str> = Vec::new();
            let mut tips = Vec::with_capacity(points.len());
            for (i, &(x, y, c)) in points.iter().enumerate().rev() {
                let Some(d) = designs.get(i) else {
                    tips.push(Tip::default());
                    continue;
                };
                let values = [x, y, c.unwrap_or(f64::NAN)];
                let results: Vec<(&str, f64)> = objectives.iter().copied().zip(values).collect();
                let key = link_key(study, &data.spec.name, d.point, d.case);
                let link =
                    (in_table.contains(&key) && !linked.contains(&key.as_str())).then_some(key);
                if let Some(k) = &link {
                    linked.push(in_table.iter().find(|t| *t == k).map_or("", String::as_str));
                }
                tips.push(Tip {
                    text: design_tip(study, d, &results),
                    link,
                });
            }
            tips.reverse();
            let marked = marked
                .iter()
                .enumerate()
                .map(|(i, (name, x, y))| Marked {
                    name: name.clone(),
                    x: x * sx,
                    y: y * sy,
                    tip: Tip::new(marked_designs.get(i).map_or_else(
                        || name.clone(),
                        |d| {
                            let results: Vec<(&str, f64)> =
                                objectives.iter().copied().zip([*x, *y]).collect();
                            design_tip(study, d, &results)
                        },
                    )),
                })
                .collect();
            ScatterPlot {
                title,
                x_label,
                y_label,
                colour_label,
                points: points
                    .iter()
                    .map(|&(x, y, c)| (x * sx, y * sy, c.map(|c| c * sc)))
                    .collect(),
                tips,
                front: front.iter().map(|&(x, y)| (x * sx, y * sy)).collect(),
                marked,
                log_x: *log_x,
                log_y: *log_y,
            }
            .into()
        }
        Drawn::Parallel {
            axes,
            log,
            lines,
            colour,
            colour_label,
            designs,
            pareto,
            ..
        } => {
            let FigureKind::Parallel {
                columns,
                colour: colour_column,
                ..
            } = &data.spec.kind
            else {
                unreachable!("parallel data come from a parallel figure")
            };
            let scales: Vec<f64> = columns.iter().map(|c| display_scale(c)).collect();
            let sc = colour_column.as_deref().map_or(1.0, display_scale);
            let tips = lines
                .iter()
                .zip(designs)
                .map(|(line, d)| {
                    let results: Vec<(&str, f64)> = columns
                        .iter()
                        .zip(line)
                        .filter(|(c, _)| !study.swept_keys().contains(&c.as_str()))
                        .map(|(c, v)| (c.as_str(), *v))
                        .collect();
                    Tip::new(design_tip(study, d, &results))
                })
                .collect();
            // Short names (`a_rms [m/s²]`) fit between the axes; the caption and the
            // tooltips give the long ones.
            let _ = axes;
            ParallelPlot {
                title,
                axes: columns.iter().map(|c| column_header(c)).collect(),
                log: log.clone(),
                lines: lines
                    .iter()
                    .map(|l| l.iter().zip(&scales).map(|(v, s)| v * s).collect())
                    .collect(),
                colour: colour.iter().map(|c| c * sc).collect(),
                colour_label: match colour_column {
                    Some(c) if sc != 1.0 => display_label(c),
                    _ => colour_label.clone(),
                },
                highlight: if pareto.iter().any(|p| *p) {
                    pareto.clone()
                } else {
                    Vec::new()
                },
                tips,
            }
            .into()
        }
    }
}

/// What a figure's caption says beyond the figure: what is plotted against what, at which
/// values of the keys it holds fixed, what it leaves out and why.
fn caption(study: &Study, data: &FigureData, figure: &Figure) -> String {
    let mut parts: Vec<String> = Vec::new();
    let filter_of = |filter: &[(String, f64)]| {
        filter
            .iter()
            .map(|(k, v)| describe_value(k, *v))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let cases_of = |cases: &[Case]| cases.iter().map(Case::name).collect::<Vec<_>>().join(", ");
    match (&data.spec.kind, figure) {
        (
            FigureKind::Line {
                cases, filter, x, ..
            },
            Figure::Line(p),
        ) => {
            let mut s = format!("{} against {}", p.y_label, p.x_label);
            if p.log_x && study.log_swept(x) {
                s.push_str(" (log axis: swept over decades)");
            }
            if !filter.is_empty() {
                s.push_str(&format!(", at {}", filter_of(filter)));
            }
            s.push_str(&format!("; cases: {}", cases_of(cases)));
            let groups = data.looks.iter().map(|l| l.0).max().unwrap_or(0) + 1;
            if data.looks.iter().any(|l| l.1 > 0) {
                s.push_str(&format!(
                    "; {groups} colours for the other swept values, a dash pattern per case"
                ));
            }
            parts.push(s);
            for group in coinciding(p) {
                let names: Vec<&str> = group.iter().map(|&i| p.series[i].name.as_str()).collect();
                parts.push(format!(
                    "the curves of {} coincide (within 0.3% of the axis): they are drawn on top \
                     of each other",
                    names.join("; ")
                ));
            }
        }
        (
            FigureKind::Pareto {
                cases,
                filter,
                objectives,
                ..
            },
            _,
        ) => {
            let label = |o: &str| display_label(o);
            let mut s = format!(
                "{} against {}",
                label(&objectives[1]),
                label(&objectives[0])
            );
            if let Some(c) = objectives.get(2) {
                s.push_str(&format!(", colour {}", label(c)));
            }
            if !filter.is_empty() {
                s.push_str(&format!(", at {}", filter_of(filter)));
            }
            s.push_str(&format!(" ({})", cases_of(cases)));
            parts.push(s);
            parts.push(
                "each marker's tooltip gives its design; the markers of the designs in the \
                 table below link to their rows, which link back"
                    .into(),
            );
        }
        (FigureKind::Parallel { cases, filter, .. }, Figure::Parallel(p)) => {
            let mut s = format!("one line per design ({})", cases_of(cases));
            if !filter.is_empty() {
                s.push_str(&format!(", at {}", filter_of(filter)));
            }
            parts.push(s);
            if let FigureKind::Parallel { columns, .. } = &data.spec.kind {
                parts.push(format!(
                    "the axes, left to right: {}",
                    columns
                        .iter()
                        .map(|c| format!("{} ({})", column_header(c), display_label(c)))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            let strong = p.highlight.iter().filter(|h| **h).count();
            if let (true, Drawn::Parallel { pareto_columns, .. }) = (strong > 0, &data.drawn) {
                parts.push(format!(
                    "the {strong} of {} designs that are Pareto-optimal in {} (no other design \
                     drawn is at least as good in all and better in one) are drawn strong, the \
                     others faded",
                    p.lines.len(),
                    pareto_columns
                        .iter()
                        .map(|c| column_header(c))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            let logs: Vec<&str> = p
                .axes
                .iter()
                .zip(&p.log)
                .filter(|(_, l)| **l)
                .map(|(a, _)| a.as_str())
                .collect();
            if !logs.is_empty() {
                parts.push(format!(
                    "logarithmic axes for the keys swept over decades: {}",
                    logs.join(", ")
                ));
            }
            parts.push("each line's tooltip gives its design".into());
        }
        _ => {}
    }
    if !data.note.is_empty() {
        parts.push(data.note.clone());
    }
    let left = data.left_out;
    let total = left.failed + left.not_converged;
    if total > 0 {
        let plural = |n: usize| if n == 1 { "" } else { "s" };
        let mut s = format!("{total} evaluation{} of the figure's rows ", plural(total));
        s.push_str(&match (left.not_converged, left.failed) {
            (_, 0) => "did not converge".to_string(),
            (0, _) => "failed".to_string(),
            (n, f) => format!("did not converge ({n}) or failed ({f})"),
        });
        s.push_str(&format!(
            " and {} left out (results.csv has {}, with converged = 0 and the error)",
            if total == 1 { "is" } else { "are" },
            if total == 1 { "it" } else { "them" }
        ));
        if !data.gaps.is_empty() {
            s.push_str(
                "; a × on the x axis marks where a curve lacks a point, its tooltip says why",
            );
        }
        parts.push(s);
    }
    // Sentences, each from a capital letter.
    let sentences: Vec<String> = parts
        .iter()
        .map(|p| {
            let mut chars = p.chars();
            match chars.next() {
                Some(c) => c.to_uppercase().chain(chars).collect(),
                None => String::new(),
            }
        })
        .collect();
    let mut text = sentences.join(". ");
    if !text.is_empty() && !text.ends_with('.') {
        text.push('.');
    }
    text
}

/// The files of figure `data` beside the page.
fn files(data: &FigureData) -> Vec<(String, String)> {
    let name = &data.spec.name;
    let mut files = vec![
        ("SVG".to_string(), format!("{name}.svg")),
        ("PNG".to_string(), format!("{name}.png")),
        ("data drawn (CSV)".to_string(), format!("{name}.data.csv")),
    ];
    if data.front.is_some() {
        files.push(("the whole front (CSV)".into(), format!("pareto-{name}.csv")));
    }
    files
}

/// A table of rows of results.csv: a linked point column, the case and swept keys that
/// differ between rows (those that do not go into the caption), and `results` in their
/// shown units, each column in one notation.
fn rows_table(
    study: &Study,
    rows: &[&Row],
    results: &[&str],
    links: Option<&str>,
    caption: &str,
) -> Table {
    let keys = study.swept_keys();
    let mut shared: Vec<String> = Vec::new();
    let mut columns: Vec<String> = vec!["point".into()];
    let mut cells: Vec<Vec<String>> = rows.iter().map(|r| vec![r.point.to_string()]).collect();
    let same_case = rows.windows(2).all(|w| w[0].case == w[1].case);
    if same_case {
        if let Some(r) = rows.first() {
            shared.push(r.case.name());
        }
    } else {
        columns.push("case".into());
        for (c, r) in cells.iter_mut().zip(rows) {
            c.push(r.case.name());
        }
    }
    let mut column = |name: &str, values: Vec<f64>, shared: &mut Vec<String>| {
        let constant = values
            .windows(2)
            .all(|w| w[0] == w[1] || (w[0].is_nan() && w[1].is_nan()));
        if constant && keys.contains(&name) && !values.is_empty() {
            shared.push(describe_value(name, values[0]));
            return;
        }
        columns.push(column_header(name));
        let scale = display_scale(name);
        let shown: Vec<f64> = values.iter().map(|v| v * scale).collect();
        for (c, text) in cells.iter_mut().zip(format_column(&shown)) {
            c.push(text);
        }
    };
    for (i, k) in keys.iter().enumerate() {
        column(k, rows.iter().map(|r| r.swept[i]).collect(), &mut shared);
    }
    for name in results {
        column(
            name,
            rows.iter()
                .map(|r| r.get(&keys, name).unwrap_or(f64::NAN))
                .collect(),
            &mut shared,
        );
    }
    let mut text = String::new();
    if !shared.is_empty() {
        text.push_str(&format!("All rows listed: {}. ", shared.join(", ")));
    }
    text.push_str(caption);
    Table {
        caption: text,
        columns,
        links: match links {
            Some(figure) => rows
                .iter()
                .map(|r| Some(link_key(study, figure, r.point, r.case)))
                .collect(),
            None => Vec::new(),
        },
        rows: cells,
    }
}

/// Provenance shown at the top of the report (deterministic: no clock time).
pub struct Provenance<'a> {
    pub version: &'a str,
    pub sha256: &'a str,
    pub points: usize,
}

/// The HTML page: provenance, the plan, a convergence table, then each figure with its
/// caption and files (and, for a Pareto figure, the front's first rows, linked to the
/// figure's markers). `svgs` are the figures' page SVGs ([`page_svgs`]).
pub fn page(
    study: &Study,
    collected: &Collected,
    figures: &[Figure],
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
        collected.total().evaluations,
        study.settings.tolerance
    ));
    let mut sections = Vec::new();
    if !collected.verdicts.is_empty() {
        let rows = collected
            .verdicts
            .iter()
            .map(|v| {
                vec![
                    v.claim.text.clone(),
                    v.outcome().to_string(),
                    format!("{} of {}", v.holds, v.of),
                    v.text.clone(),
                ]
            })
            .collect();
        sections.push(Section {
            heading: "Findings".into(),
            text: "Each claim of the study file checked against this run's results; the \
                   verdicts and their numbers are computed, not written by hand."
                .into(),
            figures: Vec::new(),
            table: Some(Table {
                columns: ["claim", "verdict", "where it holds", "evidence"]
                    .map(String::from)
                    .to_vec(),
                rows,
                ..Table::default()
            }),
        });
    }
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
            vec![a.key.to_string(), column_label(a.key), desc]
        })
        .collect();
    let mut conv_rows = Vec::new();
    for c in &collected.counts {
        let CaseCounts {
            case,
            evaluations,
            converged,
            failed,
        } = *c;
        conv_rows.push(vec![
            case.name(),
            evaluations.to_string(),
            converged.to_string(),
            c.not_converged().to_string(),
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
            columns: vec!["key".into(), "quantity".into(), "values".into()],
            rows: plan_rows,
            ..Table::default()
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
            ..Table::default()
        }),
    });
    if let (Some(mc), Some(settings)) = (&collected.monte_carlo, &study.monte_carlo) {
        sections.push(monte_carlo_section(study, settings, mc));
    }
    for ((data, figure), svg) in collected.figures.iter().zip(figures).zip(svgs) {
        let (table, text) = match (&data.front, &data.spec.kind) {
            (Some(front), FigureKind::Pareto { objectives, .. }) => {
                let rows = table_rows(study, data);
                let results: Vec<&str> = objectives.iter().map(String::as_str).collect();
                let caption = format!(
                    "{} of the {} designs on the front, by increasing {}; a point links to its \
                     marker in the figure. pareto-{}.csv lists them all, in SI units.",
                    rows.len(),
                    front.len(),
                    column_header(&objectives[0]),
                    data.spec.name
                );
                let table = rows_table(study, &rows, &results, Some(&data.spec.name), &caption);
                let text = format!("{} designs on the front.", front.len());
                (Some(table), text)
            }
            _ => (None, String::new()),
        };
        sections.push(Section {
            heading: data.spec.title.clone(),
            text,
            figures: vec![PageFigure {
                svg: svg.clone(),
                caption: caption(study, data, figure),
                files: files(data),
            }],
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

/// The SVG file of each figure.
pub fn svgs(figures: &[Figure], width: u32, height: u32) -> Result<Vec<String>> {
    figures
        .iter()
        .map(|f| Ok(render_svg(f, width, height)?))
        .collect()
}

/// The SVG of each figure for the page: no title (the section's heading), markers linked
/// to their table rows.
pub fn page_svgs(figures: &[Figure], width: u32, height: u32) -> Result<Vec<String>> {
    figures
        .iter()
        .map(|f| Ok(render_page_svg(f, width, height)?))
        .collect()
}

/// The report's comparison of equivalent linearization with Monte Carlo: what was
/// simulated and how, the agreement over all simulated rows, and a table of the first ones.
fn monte_carlo_section(
    study: &Study,
    m: &ridelab_study::MonteCarlo,
    mc: &ridelab_study::McSummary,
) -> Section {
    use ridelab_study::{MAX_MC_ROWS, MC_METRICS};
    let s = &m.settings;
    let mut text = format!(
        "Monte Carlo simulation of the full non-linear equations (fourth-order Runge-Kutta, \
         dt = {} s, {} sample functions of {} s each, the first {} s left out, road generator \
         `{}`, samples starting from the equivalent-linear stationary covariance) of {} for \
         {}: {} rows simulated{}.",
        format_number(s.dt),
        s.samples,
        format_number(s.duration),
        format_number(s.burn_in),
        s.generator.name(),
        if m.every == 1 {
            "every point".to_string()
        } else {
            format!(
                "one point in {} of the plan (points 0, {}, ...)",
                m.every, m.every
            )
        },
        m.cases
            .iter()
            .map(Case::name)
            .collect::<Vec<_>>()
            .join(", "),
        mc.simulated,
        if mc.failed > 0 {
            format!(
                " ({} more failed; results.csv gives why in mc_error)",
                mc.failed
            )
        } else {
            String::new()
        }
    );
    text.push_str("\n\n");
    let parts: Vec<String> = MC_METRICS
        .iter()
        .enumerate()
        .filter(|&(i, _)| mc.compared[i] > 0)
        .map(|(i, name)| {
            format!(
                "{name}: largest difference {:.2}%, equivalent linearization inside the 95% \
                 confidence interval of Monte Carlo in {} of {} rows",
                100.0 * mc.largest_difference[i],
                mc.within_ci[i],
                mc.compared[i]
            )
        })
        .collect();
    if parts.is_empty() {
        text.push_str("No simulated row to compare.");
    } else {
        text.push_str("Monte Carlo against equivalent linearization, over all simulated rows: ");
        text.push_str(&parts.join("; "));
        text.push('.');
    }
    if mc.simulated > mc.rows.len() {
        text.push_str(&format!(
            " The table lists the first {} rows; results.csv has them all (columns mc_*).",
            MAX_MC_ROWS
        ));
    }
    let keys = study.swept_keys();
    let mut columns = vec!["point".to_string(), "case".to_string()];
    let mut cells: Vec<Vec<String>> = mc
        .rows
        .iter()
        .map(|r| vec![r.point.to_string(), r.case.name()])
        .collect();
    let mut shared: Vec<String> = Vec::new();
    for (i, k) in keys.iter().enumerate() {
        let values: Vec<f64> = mc.rows.iter().map(|r| r.swept[i]).collect();
        if values.windows(2).all(|w| w[0] == w[1]) && !values.is_empty() {
            shared.push(describe_value(k, values[0]));
            continue;
        }
        columns.push(column_header(k));
        for (c, text) in cells.iter_mut().zip(format_column(&values)) {
            c.push(text);
        }
    }
    for (m, name) in MC_METRICS.iter().enumerate() {
        let header = column_header(name);
        let (short, unit) = header.rsplit_once(" [").unwrap_or((&header, "–]"));
        columns.push(format!("{short} EL [{unit}"));
        columns.push(format!("{short} MC ± 95% CI [{unit}"));
        let scale = display_scale(name);
        let el: Vec<f64> = mc.rows.iter().map(|r| r.el[m] * scale).collect();
        let sim: Vec<f64> = mc.rows.iter().map(|r| r.mc[m] * scale).collect();
        // EL and MC in one notation, so that they compare digit by digit.
        let both = format_column(&[el.clone(), sim.clone()].concat());
        let (el_text, mc_text) = both.split_at(el.len());
        for (r, c) in cells.iter_mut().enumerate() {
            c.push(el_text[r].clone());
            c.push(format!(
                "{} ± {}",
                mc_text[r],
                format_value(mc.rows[r].ci95[m] * scale)
            ));
        }
    }
    let table_caption = if shared.is_empty() {
        String::new()
    } else {
        format!("All rows listed: {}.", shared.join(", "))
    };
    Section {
        heading: "Equivalent linearization against Monte Carlo".into(),
        text,
        figures: Vec::new(),
        table: Some(Table {
            caption: table_caption,
            columns,
            rows: cells,
            links: Vec::new(),
        }),
    }
}
