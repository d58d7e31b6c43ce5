//! The error type of the model crate.

use ridelab_solver::SolverError;

/// Why a design point cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A key that is not a parameter.
    #[error("unknown parameter key `{key}` (expected one of: {})", crate::KEYS.join(", "))]
    UnknownKey { key: String },
    /// A parameter value out of its range.
    #[error("invalid value {value} for `{key}`: expected {expected}")]
    InvalidParameter {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A Riccati or Lyapunov solve failed; `stage` says which and where in the iteration.
    #[error("{stage} failed at iteration {iteration}: {source}")]
    Solver {
        stage: &'static str,
        iteration: usize,
        source: SolverError,
    },
    /// The equivalent coefficients left the finite numbers (the iteration diverged).
    #[error("equivalent linearization diverged at iteration {iteration}: {what} = {value}")]
    Diverged {
        iteration: usize,
        what: &'static str,
        value: f64,
    },
    /// A setting out of its range.
    #[error("invalid setting {name} = {value}: expected {expected}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}
