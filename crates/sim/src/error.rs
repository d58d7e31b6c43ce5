//! The error type of the simulation crate.

use ridelab_model::ModelError;

/// Why a Monte Carlo simulation cannot be run or did not give a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A setting out of its range: `name` is the setting, `value` what was given.
    #[error("invalid setting {name} = {value}: expected {expected}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The step is too large for the fastest mode of the equivalent-linear closed loop (the
    /// wheel hop): RK4 would be inaccurate or unstable.
    #[error(
        "invalid setting dt = {dt}: too large for the wheel-hop frequency {frequency:.4} rad/s \
         (the fastest mode of the closed loop): expected dt <= {limit:.6} s"
    )]
    StepTooLarge { dt: f64, frequency: f64, limit: f64 },
    /// A design the simulation cannot run.
    #[error("{0}")]
    Unsupported(&'static str),
    /// The equivalent-linear evaluation of the point (its gain and covariance) failed.
    #[error("equivalent linearization of the point failed: {0}")]
    Model(#[from] ModelError),
    /// A sample left the finite numbers: the integration diverged.
    #[error(
        "sample {sample} diverged (a state is not finite by t = {time} s): the step dt is too \
         large for the non-linear dynamics (stiff Bouc-Wen at large gamma, eta?)"
    )]
    Diverged { sample: usize, time: f64 },
}
