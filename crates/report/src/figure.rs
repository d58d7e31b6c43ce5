//! The plain input types of the figures. They carry data and labels only; every decision
//! about layout, colours and ticks is made by the renderer, so that all figures of a report
//! look alike. Units belong in the label text, e.g. `"RMS acceleration [m/s²]"`.

/// How the points of a [`Series`] are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Style {
    /// A line through the points in the order given.
    #[default]
    Line,
    /// A marker at each point, unconnected.
    Markers,
    /// A line through the points and a marker at each.
    LineMarkers,
}

/// What a marker says when pointed at, and the table row it pairs with.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tip {
    /// The tooltip (an SVG `<title>`): e.g. the design's swept keys and objectives with
    /// their units, one per line. Empty for none.
    pub text: String,
    /// The key of a table row of the page that shows the same design
    /// ([`Table::links`](crate::Table::links)): on the page the marker and the row link
    /// to each other. Keys are unique within a page.
    pub link: Option<String>,
}

impl Tip {
    pub fn new(text: impl Into<String>) -> Self {
        Tip {
            text: text.into(),
            link: None,
        }
    }
}

/// One named curve of a [`LinePlot`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// The legend entry; a series with an empty name has none.
    pub name: String,
    /// `(x, y)` points, drawn in the order given. Points with a NaN or infinite coordinate
    /// (or a non-positive one on a log axis) are skipped, and a line is broken there.
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// Half-widths of vertical error bars, one per point (e.g. a 95% confidence interval),
    /// drawn from `y - e` to `y + e`; empty for none. A bar that is not finite and
    /// positive is not drawn.
    pub errors: Vec<f64>,
    /// The palette colour, so that curves of one group share it (e.g. one colour per
    /// speed); `None`: the series' own position in the plot.
    pub colour: Option<usize>,
    /// The dash pattern, so that curves of one case share it: 0 solid, 1, 2, ... dashes.
    pub dash: usize,
}

/// A point that a curve of a [`LinePlot`] lacks, and why: e.g. an evaluation that failed
/// or did not converge. It is marked on the x axis in the curve's colour.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Gap {
    /// The index of the curve in [`LinePlot::series`].
    pub series: usize,
    pub x: f64,
    /// Why, for the marker's tooltip.
    pub reason: String,
}

/// Curves over a common x axis, e.g. a frequency response or a sweep of one parameter.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub log_x: bool,
    pub log_y: bool,
    /// Points the curves lack; see [`Gap`].
    pub gaps: Vec<Gap>,
}

/// A reference design of a [`ScatterPlot`], drawn as a large labelled marker.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Marked {
    pub name: String,
    pub x: f64,
    pub y: f64,
    pub tip: Tip,
}

/// A cloud of designs in two objectives, the third objective as colour, with the
/// non-dominated front and a few reference designs marked.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScatterPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The name of the colour scale (with units); shown beside the colour bar.
    pub colour_label: Option<String>,
    /// `(x, y, colour)`. Points without a finite colour value are drawn grey; when no point
    /// has one, all points share one colour and no colour bar is drawn.
    pub points: Vec<(f64, f64, Option<f64>)>,
    /// One tip per point (or none at all): its tooltip and the table row it pairs with.
    pub tips: Vec<Tip>,
    /// The front, drawn as a line joining its points in order of increasing x.
    pub front: Vec<(f64, f64)>,
    /// Reference designs, e.g. the passive suspension: each drawn as a large distinct
    /// marker with its name beside it and a legend entry.
    pub marked: Vec<Marked>,
    pub log_x: bool,
    pub log_y: bool,
}

/// Parallel coordinates: one vertical axis per design variable or objective, one polyline
/// per design. Each axis is scaled to its own finite minimum and maximum (logarithmically
/// where [`log`](Self::log) says so), with ticks between its labelled ends.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParallelPlot {
    pub title: String,
    /// The axis names, left to right (with units).
    pub axes: Vec<String>,
    /// Per axis, whether it is logarithmic (values that are not positive are then not
    /// shown); empty: all linear.
    pub log: Vec<bool>,
    /// One row per design, one value per axis. A non-finite value breaks the polyline.
    pub lines: Vec<Vec<f64>>,
    /// One colour value per line, or empty for a single colour and no colour bar.
    pub colour: Vec<f64>,
    /// The name of the colour scale (with units).
    pub colour_label: String,
    /// Per line, whether it is one of the designs to see (e.g. the Pareto-optimal ones):
    /// those are drawn strong and on top, the others faded. Empty: all alike.
    pub highlight: Vec<bool>,
    /// One tooltip per line (or none at all).
    pub tips: Vec<Tip>,
}

/// Any figure the crate draws. More kinds may come, hence `non_exhaustive`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Figure {
    Line(LinePlot),
    Scatter(ScatterPlot),
    Parallel(ParallelPlot),
}

impl Figure {
    /// The figure's title, e.g. for an HTML caption.
    pub fn title(&self) -> &str {
        match self {
            Figure::Line(p) => &p.title,
            Figure::Scatter(p) => &p.title,
            Figure::Parallel(p) => &p.title,
        }
    }
}

impl From<LinePlot> for Figure {
    fn from(plot: LinePlot) -> Self {
        Figure::Line(plot)
    }
}

impl From<ScatterPlot> for Figure {
    fn from(plot: ScatterPlot) -> Self {
        Figure::Scatter(plot)
    }
}

impl From<ParallelPlot> for Figure {
    fn from(plot: ParallelPlot) -> Self {
        Figure::Parallel(plot)
    }
}
