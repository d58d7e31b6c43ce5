//! Optimization over ridelab's model parameters with argmin: the best passive suspension
//! within bounds (optionally under RMS limits), and the identification of the Bouc-Wen
//! spring from a measured force-deflection record.
//!
//! Every solver works on `Vec<f64>` (argmin-math's `vec` back end): argmin's nalgebra back
//! end stops at nalgebra 0.34 and ridelab uses 0.35, so none is pulled in. Each result
//! carries a [`Report`]: a search that stops at its iteration limit says so in its status.
//! Non-goals: file system access (the caller hands in readers), figures, the command line.

mod bounds;
mod error;
pub mod fit;
pub mod passive;

pub use error::OptimizeError;
pub use fit::{fit_hysteresis, read_record, FitProblem, FitResult, FitSettings, Record};
pub use passive::{
    optimize_passive, Limit, LimitReport, Metric, Objective, PassiveOptimum, PassiveProblem,
    Settings, Variable, AT_BOUND,
};

/// How a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// The solver's stopping test was met (and every limit, within its tolerance).
    Converged,
    /// An iteration limit was reached first: the result is the best point found.
    MaxIterations,
    /// The augmented Lagrangian ran out of outer iterations with a limit still violated.
    LimitsViolated,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::MaxIterations => "max_iterations",
            Self::LimitsViolated => "limits_violated",
        }
    }
}

/// The record of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub status: Status,
    /// Solver iterations, summed over the inner minimizations.
    pub iterations: u64,
    /// Objective evaluations (model evaluations or simulations of the record).
    pub evaluations: usize,
    /// How the solver ended, in words (argmin's termination reason, and the augmented
    /// Lagrangian's outcome).
    pub termination: String,
}
