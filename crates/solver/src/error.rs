//! The one error type of the solver crate: every variant names its cause and the value that
//! caused it, so a caller can report it without guessing.

use std::fmt;

/// Why a Riccati equation has no stabilizing solution.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum NoStabilizingCause {
    /// A mode with non-negative real part that the input cannot reach (PBH test):
    /// `(A, B)` is not stabilizable.
    Unstabilizable { re: f64, im: f64 },
    /// The Hamiltonian has an eigenvalue on (or numerically at) the imaginary axis, which
    /// happens when a mode on the axis is not seen by `Q` (or not reached by `B`).
    ImaginaryAxisEigenvalue { re: f64, im: f64 },
    /// The computed solution does not stabilize the closed loop or does not satisfy the
    /// equation, and neither of the causes above could be identified.
    NotFound { residual: f64 },
}

impl fmt::Display for NoStabilizingCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Unstabilizable { re, im } => write!(
                f,
                "the mode at {re:e}{im:+e}i is not stabilizable: it has {} and B does not reach \
                 it",
                axis(re)
            ),
            Self::ImaginaryAxisEigenvalue { re, im } => write!(
                f,
                "the Hamiltonian has the eigenvalue {re:e}{im:+e}i on the imaginary axis"
            ),
            Self::NotFound { residual } => write!(
                f,
                "the iteration found no stabilizing solution (relative residual {residual:e})"
            ),
        }
    }
}

/// What is wrong with the real part `re` of an eigenvalue that is not (certifiably) stable:
/// the computed part can be slightly negative for a mode at rounding level of the axis.
fn axis(re: f64) -> &'static str {
    if re >= 0.0 {
        "a non-negative real part"
    } else {
        "a real part at rounding level of zero against the matrix's entries"
    }
}

/// Errors of [`care`](crate::care), [`lyap`](crate::lyap) and the transient solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolverError {
    /// A matrix has the wrong shape.
    #[error("dimension mismatch: {name} is {rows}x{cols}, expected {expected}")]
    DimensionMismatch {
        name: &'static str,
        rows: usize,
        cols: usize,
        expected: String,
    },
    /// A matrix has a NaN or infinite entry.
    #[error("non-finite input: {name}[({row}, {col})] = {value}")]
    NonFinite {
        name: &'static str,
        row: usize,
        col: usize,
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{name} is not symmetric: |{name} - {name}'| = {asymmetry:e} relative")]
    NotSymmetric { name: &'static str, asymmetry: f64 },
    /// The control weight is not symmetric positive definite.
    #[error("R is not symmetric positive definite (smallest eigenvalue {min_eigenvalue:e})")]
    RNotPositiveDefinite { min_eigenvalue: f64 },
    /// The state weight, less the cross term, is not positive semi-definite.
    #[error(
        "Q - N R^-1 N' is not positive semi-definite: smallest eigenvalue {min_eigenvalue:e} \
         is below -{tolerance:e}"
    )]
    QNotPositiveSemidefinite { min_eigenvalue: f64, tolerance: f64 },
    /// The Riccati equation has no stabilizing solution.
    #[error("no stabilizing solution: {cause}")]
    NoStabilizingSolution { cause: NoStabilizingCause },
    /// `lyap` needs a stable `A` (its solution is a stationary covariance).
    #[error("A is not stable: eigenvalue {re:e}{im:+e}i has {}", axis(*re))]
    NotStable { re: f64, im: f64 },
    /// The Lyapunov operator is singular: two eigenvalues of `A` sum to zero.
    #[error(
        "the Lyapunov equation is singular: eigenvalues {re_i:e}{im_i:+e}i and \
         {re_j:e}{im_j:+e}i of A sum to zero"
    )]
    SingularLyapunov {
        re_i: f64,
        im_i: f64,
        re_j: f64,
        im_j: f64,
    },
    /// The real Schur decomposition did not converge.
    #[error("the Schur decomposition of an {n}x{n} matrix did not converge")]
    SchurNotConverged { n: usize },
    /// A time grid for the transient solution is not valid.
    #[error("invalid time grid: {reason}")]
    InvalidTimeGrid { reason: String },
    /// A result left the range of floating-point numbers (overflow), e.g. a transient of an
    /// unstable system over a long time, or extremely scaled data.
    #[error("{what} overflowed the floating-point range")]
    Overflow { what: &'static str },
    /// A setting is out of its range.
    #[error("invalid setting {name} = {value}: expected {expected}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
}
