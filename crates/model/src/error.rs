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
    #[error("invalid value {} for `{key}`: expected {expected}", number(*value))]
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
    /// The equivalent-linear system of a pass has an unstable mode (a Lyapunov equation
    /// with an unstable matrix, or an unstable mode the control cannot reach), so there is
    /// no stationary response to iterate on. `hint` says which coefficient and which
    /// parameters make it so.
    #[error(
        "the equivalent-linear system is unstable at iteration {iteration} (c_eq = {c_eq:.6e}, \
         c_h = {c_h:.6e}, k_h = {k_h:.6e}): {hint} ({stage}: {source})"
    )]
    Unstable {
        stage: &'static str,
        iteration: usize,
        c_eq: f64,
        c_h: f64,
        k_h: f64,
        hint: String,
        /// Boxed: this variant would otherwise make every `Result` of the crate large.
        source: Box<SolverError>,
    },
    /// The equivalent coefficients left the finite numbers (the iteration diverged).
    #[error(
        "equivalent linearization diverged at iteration {iteration}: {what} = {value} (set by \
         {})",
        crate::evaluate::keys_of(what)
    )]
    Diverged {
        iteration: usize,
        what: &'static str,
        value: f64,
    },
    /// A frequency response asked for where the closed loop has an undamped mode: `j w I -
    /// (F - G K)` is singular at `frequency` Hz.
    #[error(
        "the frequency response is singular at {frequency} Hz: the closed loop has an undamped \
         mode there"
    )]
    SingularResponse { frequency: f64 },
    /// A limit of the constrained design that is not a metric it can limit or not a
    /// positive RMS value.
    #[error("invalid limit {name} = {}: expected {expected}", number(*value))]
    InvalidLimit {
        name: String,
        value: f64,
        expected: &'static str,
    },
    /// No stabilizing controller meets the limits: the multipliers of `limits` grow without
    /// bound while the limits stay violated.
    #[error(
        "infeasible: no stabilizing controller meets {limits} (at iteration {iteration} of \
         equivalent linearization)"
    )]
    Infeasible { limits: String, iteration: usize },
    /// The multipliers of the constrained design were not found.
    #[error(
        "the constrained design did not converge at iteration {iteration}: KKT residual \
         {residual:e}"
    )]
    DualNotConverged { iteration: usize, residual: f64 },
    /// The SDP of the constrained design (method `sdp`) ended without a solution or an
    /// infeasibility certificate.
    #[error("the constrained design's SDP failed at iteration {iteration}: {reason}")]
    SdpFailed { iteration: usize, reason: String },
    /// A setting out of its range.
    #[error("invalid setting {name} = {value}: expected {expected}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The parameters leave the scales double precision resolves: `quantity` (a
    /// dimensionless group of them, an absolute scale, or a rate of the equivalent system)
    /// is `ratio`, outside `[lo, hi]` (the ranges of [`crate::scale`]) for the reason `why`.
    /// `key` is the parameter that moves it out the most, `set_by` every one it depends on.
    /// When a pass's failed solve is explained so, `failed` is the error it replaces.
    #[error(
        "invalid value {} for `{key}`: {quantity} is {ratio:.3e}, expected within [{}, {}]: \
         {why} (set by {set_by}){}",
        number(*value),
        number(*lo),
        number(*hi),
        failed.as_ref().map_or_else(String::new, |e| format!("; {e}"))
    )]
    OutOfScale {
        key: &'static str,
        value: f64,
        quantity: &'static str,
        ratio: f64,
        lo: f64,
        hi: f64,
        why: &'static str,
        set_by: String,
        /// Boxed: this variant would otherwise make every `Result` of the crate large.
        #[source]
        failed: Option<Box<ModelError>>,
    },
}

/// A parameter value as a user would write it: plain between 1e-4 and 1e6, else with an
/// exponent (`1e155`, not 156 digits), in the shortest form that reads back exactly.
pub(crate) fn number(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
