//! Pure-Rust solvers for the matrix equations of stochastic optimal control, on nalgebra:
//! the continuous-time algebraic Riccati equation with a cross term ([`care`]), the
//! Lyapunov equation ([`lyap`]) and its transient form ([`lyap_transient`]).
//!
//! The crate knows nothing of vehicles; it takes and returns `nalgebra::DMatrix<f64>`. At
//! order 6 with one input (the quarter car's shape) the same algorithms run on stack
//! arrays without allocation, falling back to the general path whenever they cannot
//! finish cleanly; [`Kernel::Dynamic`] forces the general path.
//! Every solve validates its input, returns `Err` for a problem that has no solution and a
//! report (status, residual, iterations) for one that has; it never panics on user input
//! and never returns a NaN inside an `Ok`. Non-goals: discrete-time equations, generalized
//! (descriptor) forms, sparse or large-scale problems (everything is dense, O(n^3)).

// Dense kernels index matrices by (row, column) as the algorithms in the literature do.
#![allow(clippy::needless_range_loop)]

mod care;
mod check;
mod direct;
mod error;
mod fixed;
mod lyap;
mod schur;

pub use care::{care, care_lyap_with, care_with, care_with_kernel, Care, CareReport, CareSettings};
pub use error::{NoStabilizingCause, SolverError};
pub use lyap::{
    discretize, lyap, lyap_transient, lyap_with, lyap_with_kernel,
    relative_residual as lyap_relative_residual, Kernel, Lyap, LyapReport, LyapSettings, Status,
};
pub use nalgebra::{Complex, DMatrix};
