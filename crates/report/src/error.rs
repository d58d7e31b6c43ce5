//! The one error type of the report crate. Figures with no finite data are not errors (they
//! render as empty but valid plots); errors are for input whose shape cannot be drawn at all
//! and for failures of the drawing or encoding machinery.

/// Errors of [`render_svg`](crate::render_svg) and [`render_png`](crate::render_png).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The requested image size is outside the supported range.
    #[error("invalid figure size {width}x{height}: expected each side in {min}..={max} pixels")]
    InvalidSize {
        width: u32,
        height: u32,
        min: u32,
        max: u32,
    },
    /// One row of a table-like input has the wrong number of values.
    #[error("dimension mismatch: {field}[{index}] has {len} values, expected {expected}")]
    DimensionMismatch {
        field: &'static str,
        index: usize,
        len: usize,
        expected: usize,
    },
    /// A per-line input has a different length from the lines it describes.
    #[error("length mismatch: {field} has {len} values, expected {expected}")]
    LengthMismatch {
        field: &'static str,
        len: usize,
        expected: usize,
    },
    /// A parallel-coordinates plot was given no axes.
    #[error("a parallel-coordinates plot needs at least one axis, got none")]
    NoAxes,
    /// The finite data on an axis span more than an `f64` can hold (`hi - lo` overflows).
    #[error("the data on the {axis} axis span {lo:e} to {hi:e}, a range too large to draw")]
    RangeOverflow {
        axis: &'static str,
        lo: f64,
        hi: f64,
    },
    /// The embedded font could not be parsed; this is a build defect, not a user error.
    #[error("the embedded font {name} could not be loaded")]
    Font { name: &'static str },
    /// The plotting backend failed.
    #[error("drawing failed: {0}")]
    Drawing(String),
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}
