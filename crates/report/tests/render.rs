//! End-to-end checks of the public API: every figure renders to SVG and PNG, the PNG
//! decodes to the requested size with text on it, output is byte-identical across runs,
//! bad data are skipped rather than fatal, and the HTML report is self-contained.

use proptest::prelude::*;
use ridelab_report::{
    render_html, render_page_svg, render_png, render_svg, Figure, Gap, LinePlot, Marked, Page,
    PageFigure, ParallelPlot, ReportError, ScatterPlot, Section, Series, Style, Table, Tip,
};

fn mark(name: &str, x: f64, y: f64) -> Marked {
    Marked {
        name: name.into(),
        x,
        y,
        tip: Tip::new(format!("{name} design")),
    }
}

const W: u32 = 640;
const H: u32 = 400;

fn line() -> Figure {
    Figure::Line(LinePlot {
        title: "Transmissibility".into(),
        x_label: "frequency [Hz]".into(),
        y_label: "gain [-]".into(),
        series: vec![
            Series {
                name: "passive".into(),
                points: (1..50)
                    .map(|i| (f64::from(i) * 0.2, 1.0 / f64::from(i)))
                    .collect(),
                style: Style::Line,
                errors: Vec::new(),
                ..Default::default()
            },
            Series {
                name: "active".into(),
                points: (1..50)
                    .map(|i| (f64::from(i) * 0.2, 0.5 / f64::from(i)))
                    .collect(),
                style: Style::LineMarkers,
                errors: Vec::new(),
                ..Default::default()
            },
        ],
        log_x: true,
        log_y: true,
        ..Default::default()
    })
}

fn scatter() -> Figure {
    Figure::Scatter(ScatterPlot {
        title: "Pareto front".into(),
        x_label: "RMS acceleration [m/s²]".into(),
        y_label: "RMS stroke [mm]".into(),
        colour_label: Some("RMS tyre deflection [mm]".into()),
        points: (0..60)
            .map(|i| {
                let a = 0.5 + f64::from(i) / 40.0;
                (a, 10.0 / a + f64::from(i % 7), Some(f64::from(i % 5)))
            })
            .collect(),
        front: vec![(0.5, 20.0), (1.0, 10.0), (2.0, 5.0)],
        marked: vec![mark("passive", 1.2, 12.0), mark("LQR", 0.8, 9.0)],
        log_x: false,
        log_y: false,
        ..Default::default()
    })
}

fn parallel() -> Figure {
    Figure::Parallel(ParallelPlot {
        title: "Design variables".into(),
        axes: vec![
            "stiffness [N/m]".into(),
            "damping [Ns/m]".into(),
            "cost [-]".into(),
        ],
        lines: (0..30)
            .map(|i| {
                let i = f64::from(i);
                vec![10_000.0 + 500.0 * i, 3_000.0 - 50.0 * i, (i * 0.37).sin()]
            })
            .collect(),
        colour: (0..30).map(f64::from).collect(),
        colour_label: "cost [-]".into(),
        ..Default::default()
    })
}

fn all() -> [Figure; 3] {
    [line(), scatter(), parallel()]
}

/// Decodes a PNG and returns (width, height, RGB bytes).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("buffer size")];
    let info = reader.next_frame(&mut buf).expect("PNG frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Pixels darker than mid-grey within rows `rows` of an RGB image of width `w`.
fn dark_pixels(rgb: &[u8], w: u32, rows: std::ops::Range<u32>) -> usize {
    let row = w as usize * 3;
    rgb[rows.start as usize * row..rows.end as usize * row]
        .chunks(3)
        .filter(|p| p.iter().map(|&c| u32::from(c)).sum::<u32>() < 3 * 100)
        .count()
}

#[test]
fn svg_is_a_document_with_title_and_labels() {
    for figure in all() {
        let svg = render_svg(&figure, W, H).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains(&format!("viewBox=\"0 0 {W} {H}\"")));
        assert!(svg.contains(figure.title()), "title of {}", figure.title());
        let labels: Vec<String> = match &figure {
            Figure::Line(p) => vec![p.x_label.clone(), p.y_label.clone(), "passive".into()],
            Figure::Scatter(p) => vec![
                p.x_label.clone(),
                p.y_label.clone(),
                "RMS tyre deflection [mm]".into(),
                "Pareto front".into(),
                "LQR".into(),
            ],
            Figure::Parallel(p) => p.axes.clone(),
            _ => unreachable!(),
        };
        for label in labels {
            assert!(
                svg.contains(&label),
                "{label} missing from {}",
                figure.title()
            );
        }
    }
}

#[test]
fn svg_escapes_text() {
    let figure = Figure::Line(LinePlot {
        title: "a < b & c > d".into(),
        ..Default::default()
    });
    let svg = render_svg(&figure, W, H).unwrap();
    assert!(svg.contains("a &lt; b &amp; c &gt; d"));
    assert!(!svg.contains("a < b"));
}

#[test]
fn png_decodes_to_the_requested_size_with_text() {
    for figure in all() {
        let bytes = render_png(&figure, W, H).unwrap();
        let (w, h, rgb) = decode(&bytes);
        assert_eq!((w, h), (W, H));
        // The title is dark text on white across the top rows; a font that failed to
        // load would leave them blank.
        let title = dark_pixels(&rgb, w, 0..30);
        assert!(
            title > 100,
            "{}: {title} dark pixels in the title rows",
            figure.title()
        );
        let whole = dark_pixels(&rgb, w, 0..h);
        assert!(whole > 1000, "{}: {whole} dark pixels", figure.title());
    }
}

#[test]
fn png_honours_other_sizes() {
    let bytes = render_png(&scatter(), 1200, 300).unwrap();
    let (w, h, _) = decode(&bytes);
    assert_eq!((w, h), (1200, 300));
}

#[test]
fn output_is_deterministic() {
    for figure in all() {
        assert_eq!(
            render_svg(&figure, W, H).unwrap(),
            render_svg(&figure, W, H).unwrap()
        );
        assert_eq!(
            render_png(&figure, W, H).unwrap(),
            render_png(&figure, W, H).unwrap()
        );
    }
}

#[test]
fn non_finite_values_are_skipped() {
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let mut points: Vec<(f64, f64)> = vec![(1.0, 1.0), (2.0, 4.0), (3.0, 9.0)];
    for &b in &bad {
        points.push((b, 1.0));
        points.push((1.5, b));
    }
    points.push((4.0, 16.0));
    let line = Figure::Line(LinePlot {
        title: "bad values".into(),
        series: vec![Series {
            name: "s".into(),
            points: points.clone(),
            style: Style::LineMarkers,
            errors: Vec::new(),
            ..Default::default()
        }],
        ..Default::default()
    });
    let scatter = Figure::Scatter(ScatterPlot {
        title: "bad values".into(),
        points: points
            .iter()
            .zip(bad.iter().cycle())
            .map(|(&(x, y), &c)| (x, y, Some(c)))
            .chain([(2.5, 3.0, None), (2.6, 3.1, Some(1.0))])
            .collect(),
        front: points.clone(),
        marked: vec![mark("nan", f64::NAN, 1.0), mark("ok", 2.0, 2.0)],
        ..Default::default()
    });
    let parallel = Figure::Parallel(ParallelPlot {
        title: "bad values".into(),
        axes: vec!["a".into(), "b".into(), "c".into()],
        lines: vec![
            vec![1.0, f64::NAN, 3.0],
            vec![f64::INFINITY, 2.0, 1.0],
            vec![2.0, 3.0, f64::NAN],
            vec![0.0, 1.0, 2.0],
        ],
        colour: vec![f64::NAN, 1.0, 2.0, f64::INFINITY],
        colour_label: "c".into(),
        ..Default::default()
    });
    for figure in [line, scatter, parallel] {
        let svg = render_svg(&figure, W, H).unwrap();
        assert!(
            !svg.contains("NaN"),
            "a NaN reached the SVG of {:?}",
            figure
        );
        render_png(&figure, W, H).unwrap();
    }
}

#[test]
fn log_axes_skip_non_positive_values() {
    let figure = Figure::Line(LinePlot {
        title: "log".into(),
        series: vec![Series {
            name: "s".into(),
            points: vec![
                (-1.0, 1.0),
                (0.0, 1.0),
                (1.0, 0.0),
                (1.0, 1.0),
                (1000.0, 0.01),
            ],
            style: Style::Line,
            errors: Vec::new(),
            ..Default::default()
        }],
        log_x: true,
        log_y: true,
        ..Default::default()
    });
    let svg = render_svg(&figure, W, H).unwrap();
    assert!(
        svg.contains(">1000</text>") || svg.contains(">100</text>"),
        "{svg}"
    );
}

#[test]
fn empty_input_gives_an_empty_but_valid_figure() {
    let empties = [
        Figure::Line(LinePlot::default()),
        Figure::Line(LinePlot {
            title: "no points".into(),
            series: vec![Series::default(), Series::default()],
            ..Default::default()
        }),
        Figure::Scatter(ScatterPlot::default()),
        Figure::Parallel(ParallelPlot {
            axes: vec!["only".into()],
            ..Default::default()
        }),
    ];
    for figure in empties {
        let svg = render_svg(&figure, W, H).unwrap();
        assert!(svg.contains("no data"), "{figure:?}");
        let (w, h, _) = decode(&render_png(&figure, W, H).unwrap());
        assert_eq!((w, h), (W, H));
    }
}

#[test]
fn malformed_parallel_plots_are_errors() {
    let err = render_svg(&Figure::Parallel(ParallelPlot::default()), W, H).unwrap_err();
    assert_eq!(err, ReportError::NoAxes);
    let ragged = ParallelPlot {
        axes: vec!["a".into(), "b".into()],
        lines: vec![vec![1.0, 2.0], vec![1.0]],
        ..Default::default()
    };
    let err = render_png(&Figure::Parallel(ragged.clone()), W, H).unwrap_err();
    assert_eq!(
        err,
        ReportError::DimensionMismatch {
            field: "lines",
            index: 1,
            len: 1,
            expected: 2
        }
    );
    let colours = ParallelPlot {
        lines: vec![vec![1.0, 2.0]],
        colour: vec![1.0, 2.0],
        ..ragged
    };
    let err = render_svg(&Figure::Parallel(colours), W, H).unwrap_err();
    assert_eq!(
        err,
        ReportError::LengthMismatch {
            field: "colour",
            len: 2,
            expected: 1
        }
    );
}

#[test]
fn unrepresentable_range_is_an_error() {
    let figure = Figure::Line(LinePlot {
        series: vec![Series {
            points: vec![(0.0, -f64::MAX), (1.0, f64::MAX)],
            ..Default::default()
        }],
        ..Default::default()
    });
    let err = render_svg(&figure, W, H).unwrap_err();
    assert!(
        matches!(err, ReportError::RangeOverflow { axis: "y", .. }),
        "{err}"
    );
}

#[test]
fn long_text_and_many_series_fit_the_smallest_image() {
    let long = "a very long label that is much wider than the figure itself [m/s²] ".repeat(4);
    let figure = Figure::Line(LinePlot {
        title: long.clone(),
        x_label: long.clone(),
        y_label: long.clone(),
        series: (0..25)
            .map(|i| Series {
                name: format!("series {i}"),
                points: vec![(0.0, f64::from(i)), (1.0, f64::from(i) * 2.0)],
                style: Style::Markers,
                errors: Vec::new(),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    });
    let parallel = Figure::Parallel(ParallelPlot {
        title: long.clone(),
        axes: (0..12).map(|i| format!("{long} {i}")).collect(),
        lines: vec![(0..12).map(f64::from).collect()],
        colour: vec![1.0],
        colour_label: long.clone(),
        ..Default::default()
    });
    for f in [&figure, &parallel] {
        let png = render_png(f, 200, 200).unwrap();
        // A PNG of the size asked for: the IHDR chunk's width and height.
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 200);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 200);
        // Every text anchor of the SVG lies inside the image, and the long label was
        // shortened rather than drawn whole.
        let svg = render_svg(f, 200, 200).unwrap();
        for text in svg.split("<text ").skip(1) {
            for coordinate in ["x=\"", "y=\""] {
                let start = text.find(coordinate).unwrap() + coordinate.len();
                let end = start + text[start..].find('"').unwrap();
                let v: f64 = text[start..end].parse().unwrap();
                assert!(
                    (0.0..=200.0).contains(&v),
                    "{coordinate}{v} outside: {text}"
                );
            }
        }
        // (Tooltips may say it whole: they are not drawn.)
        assert!(
            !svg.split("<text ").skip(1).any(|t| t
                .split("</text>")
                .next()
                .unwrap()
                .contains(long.trim())),
            "a label drawn whole"
        );
    }
    // The 25 series do not all fit a legend 200 px high: the last entry sums up the rest;
    // at 900 x 1800 every series has its own entry.
    let small = render_svg(&figure, 200, 200).unwrap();
    assert!(
        small.contains("… and ") && small.contains(" more"),
        "no summary entry"
    );
    let large = render_svg(&figure, 900, 1800).unwrap();
    assert!(large.contains("series 24") && !large.contains("… and "));
}

#[test]
fn html_is_self_contained_and_escaped() {
    let figures: Vec<PageFigure> = all()
        .iter()
        .map(|f| PageFigure {
            caption: format!("{} <caption>", f.title()),
            svg: render_page_svg(f, W, H).unwrap(),
            files: vec![("PNG".into(), "a b.png".into())],
        })
        .collect();
    let page = Page {
        title: "Study <1> & co".into(),
        intro: "First <b>paragraph</b>.\n\nSecond one.".into(),
        sections: vec![
            Section {
                heading: "Figures".into(),
                text: "x < y".into(),
                figures: figures.clone(),
                table: None,
            },
            Section {
                heading: "Table".into(),
                text: String::new(),
                figures: vec![PageFigure {
                    caption: "bad".into(),
                    svg: "<svg><script>alert(1)</script></svg>".into(),
                    files: Vec::new(),
                }],
                table: Some(Table {
                    columns: vec!["design".into(), "value <unit>".into()],
                    rows: vec![vec!["<passive>".into(), "1.5".into()]],
                    ..Table::default()
                }),
            },
        ],
    };
    let html = render_html(&page);
    assert!(html.starts_with("<!DOCTYPE html>"));
    for figure in &figures {
        // Inlined whole, with a width range on its root element.
        let body = &figure.svg[figure.svg.find(' ').unwrap()..];
        assert!(html.contains(body.trim()), "figure not inlined");
    }
    assert!(html.contains("<a href=\"a b.png\">PNG</a>"));
    for escaped in [
        "Study &lt;1&gt; &amp; co",
        "First &lt;b&gt;paragraph&lt;/b&gt;.",
        "x &lt; y",
        "&lt;caption&gt;",
        "value &lt;unit&gt;",
        "&lt;passive&gt;",
    ] {
        assert!(html.contains(escaped), "{escaped}");
    }
    assert!(!html.contains("<b>") && !html.contains("<passive>"));
    assert!(!html.to_ascii_lowercase().contains("<script"));
    assert!(!html.contains("<link") && !html.contains("src="));
    // The only URLs are the SVG namespace names, which nothing fetches.
    let urls = html.matches("://").count();
    let namespaces = html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count();
    assert_eq!(urls, namespaces);
    assert_eq!(namespaces, figures.len());
    assert!(html.contains("Figure omitted"));
}

/// Arbitrary coordinates, including the awkward ones.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e3..1e3f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(0.0),
        1 => -1e300..1e300f64,
        1 => 1e-300..1e-290f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_data_never_panic(
        xy in proptest::collection::vec((coordinate(), coordinate(), coordinate()), 0..12),
        log_x in any::<bool>(),
        log_y in any::<bool>(),
        width in 200u32..500,
        height in 200u32..500,
    ) {
        let points: Vec<(f64, f64)> = xy.iter().map(|&(x, y, _)| (x, y)).collect();
        let figures = [
            Figure::Line(LinePlot {
                title: "t".into(),
                series: vec![Series { name: "a".into(), points: points.clone(), style: Style::LineMarkers, errors: Vec::new(), ..Default::default() }],
                log_x,
                log_y,
                ..Default::default()
            }),
            Figure::Scatter(ScatterPlot {
                title: "t".into(),
                colour_label: Some("c".into()),
                points: xy.iter().map(|&(x, y, c)| (x, y, Some(c))).collect(),
                front: points.clone(),
                marked: points.iter().take(2).map(|&(x, y)| mark("m", x, y)).collect(),
                log_x,
                log_y,
                ..Default::default()
            }),
            Figure::Parallel(ParallelPlot {
                title: "t".into(),
                axes: vec!["a".into(), "b".into(), "c".into()],
                lines: xy.iter().map(|&(a, b, c)| vec![a, b, c]).collect(),
                colour: xy.iter().map(|&(a, _, _)| a).collect(),
                colour_label: "a".into(),
                ..Default::default()
            }),
        ];
        for figure in figures {
            // Ranges wider than f64 can hold are the one data error; nothing may panic.
            match render_svg(&figure, width, height) {
                Ok(svg) => prop_assert!(svg.starts_with("<svg")),
                Err(e) => prop_assert!(matches!(e, ReportError::RangeOverflow { .. }), "{e}"),
            }
            match render_png(&figure, width, height) {
                Ok(png) => prop_assert_eq!(decode(&png).0, width),
                Err(e) => prop_assert!(matches!(e, ReportError::RangeOverflow { .. }), "{e}"),
            }
        }
    }
}

/// A line plot of two curves of one group in two cases (one dashed), a point the first
/// lacks, and a third curve on top of the first.
fn grouped_line() -> LinePlot {
    let curve = |name: &str, k: f64, colour: usize, dash: usize| Series {
        name: name.into(),
        points: (1..6).map(|i| (f64::from(i), k * f64::from(i))).collect(),
        style: Style::LineMarkers,
        colour: Some(colour),
        dash,
        ..Default::default()
    };
    LinePlot {
        title: "groups".into(),
        x_label: "speed V [m/s]".into(),
        y_label: "stroke [mm]".into(),
        series: vec![
            curve("passive, V = 10 m/s", 1.0, 0, 0),
            curve("active, V = 10 m/s", 2.0, 0, 1),
            curve("passive, copy", 1.0, 1, 0),
        ],
        gaps: vec![Gap {
            series: 0,
            x: 6.0,
            reason: "did not converge".into(),
        }],
        ..Default::default()
    }
}

#[test]
fn curves_share_colours_by_group_dash_by_case_and_say_when_they_coincide() {
    let plot = grouped_line();
    assert_eq!(ridelab_report::coinciding(&plot), vec![vec![0, 2]]);
    let svg = render_svg(&Figure::Line(plot.clone()), W, H).unwrap();
    // Group colour 0 for both cases (palette blue), the active one dashed: many short
    // segments of that colour rather than one polyline.
    let blue = "stroke=\"#1F77B4\"";
    assert!(svg.matches(blue).count() > 6, "dashes drawn as segments");
    assert!(svg.contains("passive, V = 10 m/s (coincides)"));
    assert!(svg.contains("passive, copy (coincides)"));
    assert!(!svg.contains("active, V = 10 m/s (coincides)"));
    // The lacking point: a cross with its reason, and a legend entry for such crosses.
    assert!(svg.contains(
        "<title>passive, V = 10 m/s: no result at speed V [m/s] = 6: did not converge</title>"
    ));
    assert!(svg.contains("no result there (failed or not converged)"));
    // Each marker tells its values.
    assert!(svg.contains("<title>active, V = 10 m/s\nspeed V [m/s] = 3\nstroke [mm] = 6</title>"));
    let shifted = LinePlot {
        series: vec![plot.series[0].clone(), {
            let mut s = plot.series[2].clone();
            s.points.iter_mut().for_each(|p| p.1 += 0.5);
            s
        }],
        ..plot
    };
    assert!(ridelab_report::coinciding(&shifted).is_empty());
}

#[test]
fn scatter_markers_carry_their_design_and_link_to_table_rows_on_a_page() {
    let plot = ScatterPlot {
        title: "front".into(),
        x_label: "a_rms [m/s²]".into(),
        y_label: "stroke [mm]".into(),
        points: vec![(1.0, 2.0, None), (2.0, 1.0, None)],
        tips: vec![
            Tip {
                text: "design 7: ρ3 = 1000".into(),
                link: Some("f-7-1".into()),
            },
            Tip::new("design 8"),
        ],
        marked: vec![mark("passive", 1.5, 1.5)],
        ..Default::default()
    };
    let figure = Figure::Scatter(plot);
    let page = render_page_svg(&figure, W, H).unwrap();
    assert!(page.contains(
        "<a href=\"#row-f-7-1\">\n<g id=\"mark-f-7-1\">\n<title>design 7: ρ3 = 1000</title>"
    ));
    assert!(page.contains("<g>\n<title>design 8</title>"));
    assert!(page.contains("<title>passive design</title>"));
    // The page's figure has no title (the page's heading has it); the file has.
    assert!(!page.contains(">front</text>"));
    let file = render_svg(&figure, W, H).unwrap();
    assert!(file.contains(">front</text>"));
    assert!(file.contains("<g id=\"mark-f-7-1\">") && !file.contains("href"));
    // The PNG ignores what it cannot show.
    render_png(&figure, W, H).unwrap();

    // The table row of the same key links back, and the page inlines the links.
    let html = render_html(&Page {
        title: "p".into(),
        sections: vec![Section {
            heading: "s".into(),
            figures: vec![PageFigure {
                svg: page.clone(),
                ..Default::default()
            }],
            table: Some(Table {
                columns: vec!["point".into()],
                rows: vec![vec!["7".into()], vec!["8".into()]],
                links: vec![Some("f-7-1".into()), None],
                ..Default::default()
            }),
            ..Default::default()
        }],
        ..Default::default()
    });
    assert!(html.contains(
        "<tr id=\"row-f-7-1\"><td class=\"num\"><a href=\"#mark-f-7-1\" title=\"show in the figure\">7</a></td></tr>"
    ));
    assert!(html.contains("<tr><td class=\"num\">8</td></tr>"));
    assert!(
        html.contains("<a href=\"#row-f-7-1\">"),
        "the marker's link survives inlining"
    );
}

#[test]
fn page_figures_keep_their_text_readable_and_tables_scroll_in_a_box() {
    let svg = render_page_svg(&line(), 900, 600).unwrap();
    let smallest = svg
        .match_indices(" font-size=\"")
        .map(|(i, m)| {
            let rest = &svg[i + m.len()..];
            rest[..rest.find('"').unwrap()].parse::<f64>().unwrap()
        })
        .fold(f64::INFINITY, f64::min);
    let html = render_html(&Page {
        sections: vec![Section {
            figures: vec![PageFigure {
                svg,
                ..Default::default()
            }],
            ..Default::default()
        }],
        ..Default::default()
    });
    // The figure is never narrower than keeps its smallest text at MIN_TEXT_PX.
    let min_width = (900.0 * ridelab_report::MIN_TEXT_PX / smallest).ceil();
    assert!(html.contains(&format!(
        "<svg style=\"max-width:900px;min-width:{min_width}px\""
    )));
    assert!(smallest * min_width / 900.0 >= 9.0);
    assert!(html.contains(".plot{overflow-x:auto}") && html.contains(".table-box{overflow-x:auto"));
    // One face, embedded once: the page and its figures name it.
    assert_eq!(html.matches("@font-face").count(), 2);
    assert!(html.contains("font-family:\"DejaVu Sans\""));
    assert!(html.contains("font-family=\"DejaVu Sans, sans-serif\""));
}

#[test]
fn parallel_axes_can_be_logarithmic_and_designs_highlighted() {
    let plot = ParallelPlot {
        title: "p".into(),
        axes: vec!["γ [1/m]".into(), "a [m/s²]".into()],
        log: vec![true, false],
        lines: vec![
            vec![0.5, 1.0],
            vec![10.0, 2.0],
            vec![100.0, 3.0],
            vec![1e4, 4.0],
        ],
        highlight: vec![true, false, false, false],
        tips: (0..4).map(|i| Tip::new(format!("design {i}"))).collect(),
        ..Default::default()
    };
    let svg = render_svg(&Figure::Parallel(plot.clone()), W, H).unwrap();
    // Decade ticks between the ends 0.5 and 10⁴, in one style.
    for label in [">0.5</text>", ">10000</text>", ">10</text>", ">100</text>"] {
        assert!(svg.contains(label), "{label}");
    }
    assert!(svg.contains("<title>design 3</title>"));
    // The highlighted design is drawn last (on top), the others faded.
    let last = svg.rfind("<title>design").unwrap();
    assert!(svg[last..].starts_with("<title>design 0</title>"));
    assert!(svg.contains("stroke=\"#969696\" stroke-width=\"1\" opacity=\"0.1\""));
    let bad = ParallelPlot {
        log: vec![true],
        ..plot
    };
    assert!(matches!(
        render_svg(&Figure::Parallel(bad), W, H),
        Err(ReportError::LengthMismatch { field: "log", .. })
    ));
}
