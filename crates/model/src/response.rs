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
    pub covariance: DMatrix<f64>,
}

/// The default initial covariance: the vehicle at rest on a stationary road, i.e. zero
/// but for the road state's variance sigma^2.
pub fn at_rest_on_stationary_road(e: &Evaluation) -> DMatrix<f64> {
    let mut p0 = DMatrix::zeros(STATES, STATES);
    p0[(state::H, state::H)] = e.params.road.variance;
    p0
}

/// `P(t)` under the stationary gains from `p0` (default: [`at_rest_on_stationary_road`]).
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
    let closed = e.closed_loop();
    let ps = lyap_transient(&closed, &e.system.noise(), p0, times).map_err(|source| {
        ModelError::Solver {
            stage: "transient Lyapunov equation",
            iteration: e.report.iterations,
            source,
        }
    })?;
    Ok(times
        .iter()
        .zip(ps)
        .map(|(&time, p)| {
            let m = crate::evaluate::metrics(&e.system, &e.params, &e.gain, &p);
            TransientPoint {
                time,
                rms_acceleration: m.rms_acceleration(),
                rms_stroke: m.rms_stroke(),
                rms_tyre_deflection: m.rms_tyre_deflection(),
                rms_control_force: m.rms_control_force(),
                covariance: p,
            }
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
    /// m^2/Hz.
    pub stroke: f64,
    /// m^2/Hz.
    pub tyre_deflection: f64,
}

/// The one-sided PSDs `G(f) = 2 |H(j 2 pi f)|^2 Q_w` of the closed loop's outputs, whose
/// integrals over `f` in `[0, inf)` are the variances J1, J2 and J3. (The white noise `W`
/// of intensity `Q_w` has the two-sided PSD `Q_w / 2 pi` per rad/s.)
///
/// # Errors
///
/// [`ModelError::SingularResponse`] at a frequency where `j w I - (F - G K)` is singular
/// (the closed loop has an undamped mode there, which a converged evaluation never has).
pub fn psd(e: &Evaluation, frequencies_hz: &[f64]) -> Result<Vec<PsdPoint>, ModelError> {
    let closed = e.closed_loop();
    let m = e.params.vehicle.sprung_mass;
    let acc: Vec<f64> = (0..STATES)
        .map(|i| e.system.f_row[i] - e.gain[i] / m)
        .collect();
    let outputs = [
        acc.as_slice(),
        e.system.e_q.as_slice(),
        e.system.e_t.as_slice(),
    ];
    frequencies_hz
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            // (j w I - A_c) x = D, D = e_h.
            let mut lhs = DMatrix::<Complex<f64>>::from_fn(STATES, STATES, |r, c| {
                Complex::new(-closed[(r, c)], 0.0)
            });
            for i in 0..STATES {
                lhs[(i, i)] += Complex::new(0.0, w);
            }
            let mut rhs = DMatrix::<Complex<f64>>::zeros(STATES, 1);
            rhs[(state::H, 0)] = Complex::new(1.0, 0.0);
            let x = lhs
                .lu()
                .solve(&rhs)
                .filter(|x| x.iter().all(|v| v.re.is_finite() && v.im.is_finite()))
                .ok_or(ModelError::SingularResponse { frequency: f })?;
            let g = |c: &[f64]| -> f64 {
                let h: Complex<f64> = (0..STATES).map(|i| x[(i, 0)] * c[i]).sum();
                2.0 * h.norm_sqr() * e.system.q_w
            };
            Ok(PsdPoint {
                frequency: f,
                acceleration: g(outputs[0]),
                stroke: g(outputs[1]),
                tyre_deflection: g(outputs[2]),
            })
        })
        .collect()
}
