//! The error type of the optimize crate.

use ridelab_model::ModelError;

/// Why an optimization or a fit cannot be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptimizeError {
    /// The base point (or a point the problem needs) cannot be evaluated.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A variable's bounds: not `0 < lower < upper`, or outside the key's valid range.
    #[error("invalid bounds {lower}:{upper} for `{key}`: expected {expected}")]
    InvalidBounds {
        key: String,
        lower: f64,
        upper: f64,
        expected: &'static str,
    },
    /// A key given twice, or one the operation cannot vary or fix.
    #[error("`{key}`: {why}")]
    InvalidKey { key: String, why: &'static str },
    /// A limit that is not an RMS metric this optimization can limit, or not positive.
    #[error("invalid limit {name} = {value}: expected {expected}")]
    InvalidLimit {
        name: String,
        value: f64,
        expected: &'static str,
    },
    /// A setting out of its range.
    #[error("invalid setting {name} = {value}: expected {expected}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// No point the solver tried gave a converged evaluation.
    #[error(
        "no converged evaluation among the {evaluations} points tried (the last error: {last})"
    )]
    NoConvergedPoint { evaluations: usize, last: String },
    /// The numerical solver (argmin) stopped with an error.
    #[error("the solver failed: {message}")]
    Solver { message: String },
    /// A force-deflection record that cannot be read: `line` is 1-based, the header is line 1.
    #[error("line {line}: {message}")]
    Record { line: usize, message: String },
}
