//! Renders one figure of each kind, as PNG and SVG, and an HTML report holding them, into
//! the directory given as the first argument (the system temporary directory otherwise):
//! `cargo run --release -p ridelab-report --example gallery -- /tmp/gallery`. It is the
//! quickest way to look at what the crate draws after changing it.

use std::error::Error;
use std::path::PathBuf;

use ridelab_report::{
    render_html, render_page_svg, render_png, render_svg, Figure, LinePlot, Marked, Page,
    PageFigure, ParallelPlot, ScatterPlot, Section, Series, Style, Table, Tip,
};

/// A deterministic stream of uniform numbers in [0, 1), so that the gallery is the same on
/// every run without a dependency on a random number crate.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Transmissibility of a single-degree-of-freedom oscillator at frequency ratio `r`.
fn transmissibility(r: f64, zeta: f64) -> f64 {
    let num = 1.0 + (2.0 * zeta * r).powi(2);
    let den = (1.0 - r * r).powi(2) + (2.0 * zeta * r).powi(2);
    (num / den).sqrt()
}

fn line_plot() -> Figure {
    let natural = 1.2;
    let series = [0.1, 0.25, 0.5, 1.0]
        .iter()
        .map(|&zeta| Series {
            name: format!("ζ = {zeta}"),
            points: (0..=300)
                .map(|i| {
                    let f = 0.1 * 10f64.powf(f64::from(i) / 100.0);
                    (f, transmissibility(f / natural, zeta))
                })
                .collect(),
            style: Style::Line,
            errors: Vec::new(),
            ..Default::default()
        })
        .collect();
    Figure::Line(LinePlot {
        title: "Body transmissibility".into(),
        x_label: "frequency [Hz]".into(),
        y_label: "|z_body / z_road| [-]".into(),
        series,
        log_x: true,
        log_y: true,
        ..Default::default()
    })
}

fn scatter_plot() -> Figure {
    let mut rng = Lcg(7);
    let mut points = Vec::new();
    for _ in 0..400 {
        let a = 0.6 + 1.4 * rng.next();
        let s = 0.012 / a + 0.004 + 0.01 * rng.next().powi(2);
        let tyre = 1.5 + 2.0 * rng.next() + 0.8 * a;
        points.push((a, s * 1000.0, Some(tyre)));
    }
    let mut front: Vec<(f64, f64)> = points
        .iter()
        .filter(|(a, s, _)| {
            !points
                .iter()
                .any(|(b, t, _)| b <= a && t <= s && (b < a || t < s))
        })
        .map(|&(a, s, _)| (a, s))
        .collect();
    front.sort_by(|p, q| p.0.total_cmp(&q.0));
    Figure::Scatter(ScatterPlot {
        title: "Comfort against suspension stroke".into(),
        x_label: "RMS body acceleration [m/s²]".into(),
        y_label: "RMS suspension stroke [mm]".into(),
        colour_label: Some("RMS tyre deflection [mm]".into()),
        points,
        front,
        marked: vec![
            Marked {
                name: "passive".into(),
                x: 1.45,
                y: 16.5,
                tip: Tip::new("passive"),
            },
            Marked {
                name: "LQR".into(),
                x: 0.95,
                y: 13.0,
                tip: Tip::new("LQR"),
            },
            Marked {
                name: "skyhook".into(),
                x: 1.9,
                y: 11.2,
                tip: Tip::new("skyhook"),
            },
        ],
        log_x: false,
        log_y: false,
        ..Default::default()
    })
}

fn parallel_plot() -> Figure {
    let mut rng = Lcg(11);
    let mut lines = Vec::new();
    let mut colour = Vec::new();
    for _ in 0..120 {
        let k = 15_000.0 + 25_000.0 * rng.next();
        let c = 800.0 + 2_500.0 * rng.next();
        let w = 10f64.powf(-2.0 + 4.0 * rng.next());
        let acc = 0.5 + k / 40_000.0 + 0.3 * rng.next();
        lines.push(vec![k, c, w, acc]);
        colour.push(acc);
    }
    Figure::Parallel(ParallelPlot {
        title: "Designs by comfort".into(),
        axes: vec![
            "spring stiffness [N/m]".into(),
            "damping [Ns/m]".into(),
            "weight on stroke [-]".into(),
            "RMS acceleration [m/s²]".into(),
        ],
        lines,
        colour,
        colour_label: "RMS acceleration [m/s²]".into(),
        ..Default::default()
    })
}

fn main() -> Result<(), Box<dyn Error>> {
    let dir = std::env::args_os()
        .nth(1)
        .map_or_else(std::env::temp_dir, PathBuf::from);
    std::fs::create_dir_all(&dir)?;
    let figures = [
        ("line", line_plot()),
        ("scatter", scatter_plot()),
        ("parallel", parallel_plot()),
    ];
    let mut section_figures = Vec::new();
    for (name, figure) in &figures {
        std::fs::write(
            dir.join(format!("{name}.png")),
            render_png(figure, 900, 560)?,
        )?;
        let svg = render_svg(figure, 900, 560)?;
        std::fs::write(dir.join(format!("{name}.svg")), &svg)?;
        section_figures.push(PageFigure {
            caption: figure.title().to_string(),
            svg: render_page_svg(figure, 900, 560)?,
            files: vec![
                ("SVG".into(), format!("{name}.svg")),
                ("PNG".into(), format!("{name}.png")),
            ],
        });
    }
    let page = Page {
        title: "ridelab gallery <sample>".into(),
        intro: "One figure of each kind.\n\nAll text is escaped: <b>not bold</b> & so on.".into(),
        sections: vec![
            Section {
                heading: "Figures".into(),
                text: "Line, scatter and parallel-coordinates plots.".into(),
                figures: section_figures,
                table: None,
            },
            Section {
                heading: "Designs".into(),
                text: String::new(),
                figures: Vec::new(),
                table: Some(Table {
                    columns: vec!["design".into(), "RMS acceleration [m/s²]".into()],
                    rows: vec![
                        vec!["passive".into(), "1.45".into()],
                        vec!["LQR".into(), "0.95".into()],
                    ],
                    ..Table::default()
                }),
            },
        ],
    };
    std::fs::write(dir.join("report.html"), render_html(&page))?;
    println!("wrote the gallery to {}", dir.display());
    Ok(())
}
