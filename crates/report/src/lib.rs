//! Figures and reports for ridelab: line plots, Pareto scatter plots and parallel
//! coordinates rendered as SVG or PNG with `plotters`, and a self-contained HTML report.
//!
//! The crate's one job is presentation. It takes plain data types of its own ([`Figure`],
//! [`Page`]) and knows nothing of vehicles, studies or solvers; callers convert their
//! results. Text is drawn from DejaVu Sans embedded in the binary (through the `dejavu`
//! crate; the font's licence is in `LICENSE-DejaVu-fonts` beside this crate's manifest), so
//! PNG output needs no system font, fontconfig or freetype; SVGs name the same face, which
//! the HTML page embeds. Markers carry tooltips, and on a page the markers of designs that
//! a table lists link to their rows and back, without script. Output is deterministic: the
//! same input gives the same bytes.
//!
//! Data that cannot be shown (NaN, infinities, non-positive values on a log axis) are
//! skipped; a figure with nothing left to show is drawn empty with a "no data" note.
//! Errors ([`ReportError`]) are for input of the wrong shape and for image sizes outside
//! [`MIN_SIDE`]`..=`[`MAX_SIDE`].
//!
//! Non-goals: interactive plots, arbitrary styling, 3-D, animation, and reading or writing
//! files (callers decide where the bytes go).

mod axis;
mod chart;
mod error;
mod figure;
mod glyph;
mod html;
mod line;
mod parallel;
mod raster;
mod render;
mod scatter;
mod svg;
mod theme;

pub use axis::{format_column, format_value};
pub use error::ReportError;
pub use figure::{Figure, Gap, LinePlot, Marked, ParallelPlot, ScatterPlot, Series, Style, Tip};
pub use html::{
    escape_html, marker_id, render_html, row_id, Page, PageFigure, Section, Table, MIN_TEXT_PX,
};
pub use line::coinciding;
pub use render::{render_page_svg, render_png, render_svg, MAX_SIDE, MIN_SIDE};
