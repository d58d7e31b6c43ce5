//! Responses of the equivalent-linear closed loop at its fixed point: the transient
//! covariance `P(t)` from a given `P(0)`, and the power spectral densities of the
//! sprung-mass acceleration, the stroke and the tyre deflection.

use nalgebra::{Complex, DMatrix};
use ridelab_solver::lyap_transient;

use crate::evaluate::Evaluation;
use crate::system::{state, STATES};
use crate::ModelError;

/// The RMS outputs at one time of a transient.
#[derive(Debug, Clone, PartialEq)]
pub struct TransientPoint {
    pub time: f64,
    pub rms_acceleration: f64,
    pub rms_stroke: f64,
    pub rms_tyre_deflection: f64,
    pub rms_control_force: f64,
    /// ISO 2631-1 Wk-weighted, m/s^2.
    pub rms_weighted_acceleration: f64,
    /// The covariance of the loop of [`Evaluation::weighted_loop`]: the six vehicle states,
    /// then the Wk filter's eight.
    pub covariance: DMatrix<f64>,
}

/// The default initial covariance: the vehicle at rest (and the Wk filter's states at
/// zero) on a stationary road, i.e. zero but for the road state's variance sigma^2.
pub fn at_rest_on_stationary_road(e: &Evaluation) -> DMatrix<f64> {
    let n = STATES + crate::iso::FILTER_STATES;
    let mut p0 = DMatrix::zeros(n, n);
    p0[(state::H, state::H)] = e.params.road.variance;
    p0
}

/// The vehicle at rest driving onto a rough road from a smooth one: every state, the
/// road's too, zero (the response to white noise switched on at t = 0).
pub fn at_rest_on_smooth_road(_: &Evaluation) -> DMatrix<f64> {
    let n = STATES + crate::iso::FILTER_STATES;
    DMatrix::zeros(n, n)
}

/// `P(t)` of the loop of [`Evaluation::weighted_loop`] under the stationary gains from
/// `p0` (default: [`at_rest_on_stationary_road`]; of the loop's order, 14).
///
/// # Errors
///
/// An invalid time grid or initial covariance (shape, symmetry, finiteness).
pub fn transient(
    e: &Evaluation,
    p0: Option<&DMatrix<f64>>,
    times: &[f64],
) -> Result<Vec<TransientPoint>, ModelError> {
    let default_p0;
    let p0 = match p0 {
        Some(p) => p,
        None => {
            default_p0 = at_rest_on_stationary_road(e);
            &default_p0
        }
    };
    let l = e.weighted_loop();
    let ps = lyap_transient(&l.a, &l.noise, p0, times).map_err(|source| ModelError::Solver {
        stage: "transient Lyapunov equation",
        iteration: e.report.iterations,
        source,
    })?;
    let rms = |v: &[f64], p: &DMatrix<f64>| crate::evaluate::quadratic(v, p).sqrt();
    Ok(times
        .iter()
        .zip(ps)
        .map(|(&time, p)| TransientPoint {
            time,
            rms_acceleration: rms(&l.acceleration, &p),
            rms_stroke: rms(&l.stroke, &p),
            rms_tyre_deflection: rms(&l.tyre_deflection, &p),
            rms_control_force: rms(&l.control, &p),
            rms_weighted_acceleration: rms(&l.weighted_acceleration, &p),
            covariance: p,
        })
        .collect())
}

/// One-sided power spectral densities at one frequency, per Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsdPoint {
    /// Hz.
    pub frequency: f64,
    /// (m/s^2)^2/Hz.
    pub acceleration: f64,
    /// ISO 2631-1 Wk-weighted acceleration, (m/s^2)^2/Hz.
    pub weighted_acceleration: f64,
    /// m^2/Hz.
    pub stroke: f64,
    /// m^2/Hz.
    pub tyre_deflection: f64,
    /// N^2/Hz.
    pub control_force: f64,
}

/// The one-sided PSDs `G(f) = 2 |H(j 2 pi f)|^2 Q_w` of the closed loop's outputs (of
/// [`Evaluation::weighted_loop`]), whose integrals over `f` in `[0, inf)` are the
/// variances J1, E[a_w^2], J2, J3 and J4. (The white noise `W` of intensity `Q_w` has the
/// two-sided PSD `Q_w / 2 pi` per rad/s.)
///
/// # Errors
///
/// [`ModelError::SingularResponse`] at a frequency where `j w I - A` is singular (the
/// closed loop has an undamped mode there, which a converged evaluation never has but at
/// f = 0 for the unexcited mode z + c_h q of gamma = 0).
pub fn psd(e: &Evaluation, frequencies_hz: &[f64]) -> Result<Vec<PsdPoint>, ModelError> {
    let l = e.weighted_loop();
    let n = l.a.nrows();
    let q_w = l.noise[(state::H, state::H)];
    frequencies_hz
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            // (j w I - A) x = D, D = e_h.
            let mut lhs =
                DMatrix::<Complex<f64>>::from_fn(n, n, |r, c| Complex::new(-l.a[(r, c)], 0.0));
            for i in 0..n {
                lhs[(i, i)] += Complex::new(0.0, w);
            }
            let mut rhs = DMatrix::<Complex<f64>>::zeros(n, 1);
            rhs[(state::H, 0)] = Complex::new(1.0, 0.0);
            let x = lhs
                .lu()
                .solve(&rhs)
                .filter(|x| x.iter().all(|v| v.re.is_finite() && v.im.is_finite()))
                .ok_or(ModelError::SingularResponse { frequency: f })?;
            let g = |c: &[f64]| -> f64 {
                let h: Complex<f64> = (0..n).map(|i| x[(i, 0)] * c[i]).sum();
                2.0 * h.norm_sqr() * q_w
            };
            Ok(PsdPoint {
                frequency: f,
                acceleration: g(&l.acceleration),
                weighted_acceleration: g(&l.weighted_acceleration),
                stroke: g(&l.stroke),
                tyre_deflection: g(&l.tyre_deflection),
                control_force: g(&l.control),
            })
        })
        .collect()
}
