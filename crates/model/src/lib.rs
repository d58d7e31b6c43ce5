//! The quarter car of Narayanan & Senthil (1998) by the covariance method: validated
//! parameters, the equivalent-linear state space, equivalent linearization of the
//! quadratic damper and the Bouc-Wen spring, the stochastic optimal controller, the
//! stationary and transient covariance, frequency responses and the hysteresis loop.
//!
//! `../shared/spec/MODEL.md` is the specification; section numbers in the docs refer to it.
//! Non-goals: simulation (Monte Carlo lives in `ridelab-sim`), file formats, I/O.

mod error;
mod evaluate;
pub mod hysteresis;
pub mod linearization;
mod params;
pub mod response;
pub mod scale;
pub mod system;

pub use error::ModelError;
pub use evaluate::{
    evaluate, metrics, moments, Evaluation, IterationReport, Metrics, Settings, Status,
};
pub use linearization::{Equivalent, Moments};
pub use params::{Control, Hysteresis, ModelKind, Params, Road, Vehicle, Weights, KEYS};
pub use scale::check_scales;
pub use system::{System, STATES};
