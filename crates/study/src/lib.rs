//! Study files and what they drive: a TOML study (base parameters, solver settings,
//! sweep axes combined as a grid, zipped or sampled, cases, figures) parsed into a
//! validated [`Study`]; the [`Plan`] of points it expands to; evaluation of the points by
//! blocks in parallel, with results independent of the thread and shard count; the
//! results.csv format, written and read back bit for bit; and Pareto fronts of two or
//! three objectives.
//!
//! Only this crate knows TOML. Non-goals: file system access (the CLI reads and writes the
//! files), progress display, rendering figures (ridelab-report).

pub mod checkpoint;
mod collect;
mod drawn_csv;
mod error;
mod manifest;
mod ordered;
pub mod pareto;
mod results;
mod spec;
mod study;

pub use collect::{
    thin, CaseCounts, Collected, Collector, Curve, CurveStyle, Design, Drawn, FigureData, Gap,
    LeftOut, McRow, McSummary, MAX_DRAWN, MAX_MC_ROWS, MC_METRICS,
};
pub use drawn_csv::figure_data_csv;
pub use error::{Location, StudyError};
pub use manifest::{Manifest, ShardTag, VERSION};
pub use ordered::map_in_order;
pub use results::{
    column_header, column_label, describe_value, display_label, display_scale, evaluate_block,
    evaluate_point, evaluate_points, format_number, header, is_metric, read_rows, record,
    shorten_values, write_rows, write_table, Row, MC_COLUMNS, METRICS,
};
pub use spec::parse;
pub use study::{
    same_value, Axis, AxisValues, Case, Claim, Expect, FigureKind, FigureSpec, Mode, MonteCarlo,
    Plan, Shard, ShardSetError, Study, Sweep, DEFAULT_BLOCK, GRID_BLOCK, GRID_MIN_BLOCKS,
    LOG_LIST_RATIO, MAX_EVALUATIONS,
};
