//! Monte Carlo of the quarter car of docs/model.md (section 10): road generators, fourth-order
//! Runge-Kutta of the full non-linear equations (quadratic damper, Bouc-Wen spring with any
//! n >= 1), passive or with the equivalent-linear optimal gain, and ensemble statistics
//! (RMS values with 95% confidence intervals, a drift check, the road PSD).
//!
//! Its one job is to check equivalent linearization by simulation, point by point:
//! [`simulate_point`] evaluates a point with `ridelab-model` and simulates it with the same
//! gain, starting from the same covariance. Samples run side by side in SIMD lanes (the
//! instruction set chosen at run time), blocks of samples on rayon; the same seed gives the
//! same bits on any thread count and code path.
//!
//! Non-goals: study files, result tables and figures (`ridelab-study`), I/O, clocks.

mod error;
pub mod fft;
pub mod normal;
mod road;
mod settings;
mod simulate;
mod stats;
mod streams;
mod vector;

pub use error::SimError;
pub use road::{BLOCK, RESYNC};
pub use settings::{
    Generator, Kernel, PsdSettings, Settings, Shinozuka, Start, MAX_HARMONICS, MAX_STEPS,
};
pub use simulate::{
    simulate, simulate_point, Drift, RoadPsd, Simulation, Window, MAX_STEP_RATE, UNSUPPORTED_SHAPED,
};
pub use stats::{relative_difference, student_975, Estimate, Statistics, QUANTITIES};
