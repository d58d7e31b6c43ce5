//! Pure-Rust solvers for the matrix equations of stochastic optimal control, on nalgebra:
//! the continuous-time algebraic Riccati equation with a cross term ([`care`], and
//! [`care_lyap`] with the covariance of its closed loop), the Lyapunov equation
//! ([`lyap`]) and its transient form ([`lyap_transient`], [`discretize`]).
//!
//! The crate knows nothing of vehicles; it takes and returns `nalgebra::DMatrix<f64>`.
//! Each kernel is written once over the dimension and instantiated at the sizes that need
//! speed (stack storage, no allocation) and at dynamic size, with the same numbers; the
//! choice of kernel and a warm start are fields of the settings ([`Kernel`],
//! [`CareSettings::warm_start`]).
//! Every solve validates its input, returns `Err` for a problem that has no solution and a
//! report (status, residual, iterations) for one that has; it never panics on user input
//! and never returns a NaN inside an `Ok`. Non-goals: discrete-time equations, generalized
//! (descriptor) forms, sparse or large-scale problems (everything is dense, O(n^3)).

// Dense kernels index matrices by (row, column) as the algorithms in the literature do.
#![allow(clippy::needless_range_loop)]

mod care;
mod check;
mod error;
mod kernel;
mod lyap;
mod report;
mod workspace;

pub use care::{care, care_lyap, care_lyap_from, care_lyap_in, Care, CareReport, CareSettings};
pub use error::{NoStabilizingCause, SolverError};
pub use kernel::Kernel;
pub use lyap::{
    discretize, lyap, lyap_in, lyap_transient, relative_residual as lyap_relative_residual, Lyap,
    LyapReport, LyapSettings,
};
pub use nalgebra::{Complex, DMatrix};
pub use report::Status;
pub use workspace::Workspace;
