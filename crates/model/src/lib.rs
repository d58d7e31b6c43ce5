//! The quarter car of Narayanan & Senthil (1998) by the covariance method: validated
//! parameters, the equivalent-linear state space, equivalent linearization of the
//! quadratic damper and the Bouc-Wen spring, the stochastic optimal controller, the
//! stationary and transient covariance, frequency responses and the hysteresis loop.
//!
//! The model is documented in the repository's `docs/model.md` (symbols, units, equations,
//! the corrections to the printed paper, reference values); section numbers in the docs
//! refer to it. Every parameter key is defined once, in [`PARAMETERS`].
//! Non-goals: simulation (Monte Carlo lives in `ridelab-sim`), file formats, I/O.

mod anderson;
pub mod constrained;
mod error;
mod evaluate;
pub mod hysteresis;
pub mod iso;
pub mod linearization;
mod params;
pub mod response;
pub mod road;
pub mod scale;
mod sdp;
pub mod system;

pub use error::ModelError;
pub use evaluate::{
    evaluate, evaluate_constrained, evaluate_from, evaluate_from_in, metrics, moments,
    ConstrainedEvaluation, Deviation, Evaluation, Iso, IterationReport, Metrics, Settings, Status,
    WarmStart, CROSS_ORDER, NEAR, NEAR_PREDICTED, PREDICTION_ORDER,
};
pub use linearization::{Equivalent, Moments};
pub use params::{
    parameter, Comfort, Control, Hysteresis, ModelKind, Parameter, Params, Road, ValidRange,
    Vehicle, Weights, KEYS, PARAMETERS,
};
pub use scale::check_scales;
pub use system::{System, STATES};
