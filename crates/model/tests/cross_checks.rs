//! Checks of the covariance method that do not depend on docs/model.md's reference values: the
//! Riccati value, transfer functions of the 2-DOF system derived from its equations of
//! motion, frequency-domain integrals and the transient. Convergence over the study ranges
//! is in tests/convergence.rs.

use std::f64::consts::PI;

use nalgebra::Complex;
use ridelab_model::response::{psd, transient};
use ridelab_model::{evaluate, Control, ModelKind, Params, Settings};

fn eval(p: &Params, c: Control, m: ModelKind) -> ridelab_model::Evaluation {
    let e = evaluate(p, c, m, &Settings::default()).expect("evaluates");
    assert!(e.report.converged(), "{:?}", e.report);
    e
}

#[test]
fn cost_equals_riccati_value_at_the_fixed_point() {
    // For u = -K x optimal, J = trace(S D Q_w D') (the Riccati value of the linear system
    // the iteration converged to).
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        for v in [5.0, 20.0, 40.0] {
            let mut p = Params::default();
            p.road.velocity = v;
            let e = eval(&p, Control::Active, model);
            let s = e.riccati.as_ref().expect("active has S");
            let value = (s * e.system.noise()).trace();
            let rel = (value - e.metrics.j).abs() / e.metrics.j;
            assert!(
                rel < 1e-9,
                "{model:?} V={v}: J {} vs trace {value} ({rel:e})",
                e.metrics.j
            );
        }
    }
}

/// Polynomial in s with real coefficients, lowest power first, evaluated at s.
fn poly(c: &[f64], s: Complex<f64>) -> Complex<f64> {
    c.iter()
        .rev()
        .fold(Complex::new(0.0, 0.0), |acc, &a| acc * s + a)
}

/// (1/2pi) int_{-inf}^{inf} f(w) dw for an even, smooth, integrable f, with w = tan(t)
/// and composite Gauss-Legendre on t in (0, pi/2).
fn spectral_integral(f: impl Fn(f64) -> f64) -> f64 {
    // 5-point Gauss-Legendre.
    let x = [
        0.0,
        0.538_469_310_105_683,
        -0.538_469_310_105_683,
        0.906_179_845_938_664,
        -0.906_179_845_938_664,
    ];
    let w = [
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
        0.236_926_885_056_189,
    ];
    let panels = 4000;
    let h = 0.5 * PI / panels as f64;
    let mut sum = 0.0;
    for i in 0..panels {
        let mid = (i as f64 + 0.5) * h;
        for (xk, wk) in x.iter().zip(w) {
            let t = mid + 0.5 * h * xk;
            let om = t.tan();
            let jac = 1.0 + om * om;
            sum += 0.5 * h * wk * f(om) * jac;
        }
    }
    // Both halves of the real line, divided by 2 pi.
    2.0 * sum / (2.0 * PI)
}

#[test]
fn linear_passive_matches_transfer_functions_of_the_equations_of_motion() {
    // M y1'' + c (y1' - y2') + k (y1 - y2) = 0,
    // m y2'' - c (y1' - y2') - k (y1 - y2) + kt (y2 - h) = 0, h' + aV h = W.
    // Delta(s) = M m s^4 + c (M + m) s^3 + (k (M + m) + kt M) s^2 + c kt s + k kt,
    // y1/h = kt (c s + k) / Delta, q/h = -kt M s^2 / Delta,
    // (y2 - h)/h = (kt (M s^2 + c s + k) - Delta) / Delta.
    let p = Params::default();
    let v = p.vehicle;
    let (bm, m, k, c, kt) = (
        v.sprung_mass,
        v.unsprung_mass,
        v.stiffness,
        v.damping,
        v.tyre_stiffness,
    );
    let delta = [k * kt, c * kt, k * (bm + m) + kt * bm, c * (bm + m), bm * m];
    let acc = [0.0, 0.0, k * kt, c * kt];
    let stroke = [0.0, 0.0, -kt * bm];
    let tyre_num = [
        kt * k - delta[0],
        kt * c - delta[1],
        kt * bm - delta[2],
        -delta[3],
        -delta[4],
    ];
    for vel in [2.0, 10.0, 20.0, 40.0] {
        let mut pv = p;
        pv.road.velocity = vel;
        let e = eval(&pv, Control::Passive, ModelKind::Linear);
        let av = pv.road.roughness * vel;
        let q_w = 2.0 * pv.road.variance * av;
        let var = |num: &[f64]| {
            spectral_integral(|om| {
                let s = Complex::new(0.0, om);
                let t = poly(num, s) / (poly(&delta, s) * (s + av));
                t.norm_sqr() * q_w
            })
        };
        let pairs = [
            ("J1", var(&acc), e.metrics.j1),
            ("J2", var(&stroke), e.metrics.j2),
            ("J3", var(&tyre_num), e.metrics.j3),
        ];
        for (name, tf, cov) in pairs {
            let rel = (tf - cov).abs() / cov;
            assert!(
                rel < 1e-8,
                "V={vel} {name}: transfer function {tf:e} vs covariance {cov:e}"
            );
        }
    }
}

#[test]
fn psd_integrals_equal_the_covariance() {
    for (control, model) in [
        (Control::Passive, ModelKind::Linear),
        (Control::Passive, ModelKind::Nonlinear),
        (Control::Active, ModelKind::Nonlinear),
    ] {
        let e = eval(&Params::default(), control, model);
        // int_0^inf G(f) df with f = tan(t) / (2 pi): reuse the spectral integral, which
        // returns (1/2pi) int over the whole line of an even function.
        let integral = |pick: fn(&ridelab_model::response::PsdPoint) -> f64| {
            // G(f) df = G(w / 2pi) dw / 2pi; (1/2pi) int_R (G/2) dw = int_0^inf G(f) df.
            spectral_integral(|om| {
                let pt = psd(&e, &[om.abs() / (2.0 * PI)]).unwrap()[0];
                0.5 * pick(&pt)
            })
        };
        let checks = [
            ("J1", integral(|p| p.acceleration), e.metrics.j1),
            ("J2", integral(|p| p.stroke), e.metrics.j2),
            ("J3", integral(|p| p.tyre_deflection), e.metrics.j3),
        ];
        for (name, got, want) in checks {
            let rel = (got - want).abs() / want;
            assert!(
                rel < 1e-8,
                "{control:?} {model:?} {name}: {got:e} vs {want:e}"
            );
        }
    }
}

#[test]
fn transient_covariance_tends_to_the_stationary_one() {
    let e = eval(&Params::default(), Control::Active, ModelKind::Nonlinear);
    // The slowest closed-loop mode is the hysteretic one, k_h ~ 0.03 1/s: by t = 2000 s
    // the transient is gone to rounding level.
    let times: Vec<f64> = (0..=200).map(|i| 10.0 * i as f64).collect();
    let pts = transient(&e, None, &times).expect("transient");
    // At rest only the road state has variance; the stroke is zero (the acceleration is
    // not: the active force reacts to the road state from the start).
    assert_eq!(pts[0].rms_stroke, 0.0, "vehicle starts at rest");
    let last = pts.last().expect("points");
    // The loop carries the Wk filter's states after the vehicle's six.
    let vehicle = last.covariance.view((0, 0), (6, 6));
    let rel = (vehicle - &e.covariance).norm() / e.covariance.norm();
    assert!(rel < 1e-9, "P(2000 s) vs stationary: {rel:e}");
    assert!((last.rms_acceleration - e.metrics.rms_acceleration()).abs() < 1e-9);
}

#[test]
fn a_singular_frequency_response_is_an_error_not_zero() {
    let mut e = evaluate(
        &Params::default(),
        Control::Passive,
        ModelKind::Linear,
        &Settings::default(),
    )
    .unwrap();
    // A closed loop with a mode at 0 (the body's position row removed): j w I - F is
    // singular at w = 0 and regular elsewhere.
    for c in 0..e.system.f.ncols() {
        e.system.f[(0, c)] = 0.0;
    }
    let err = psd(&e, &[0.0]).unwrap_err();
    assert!(
        matches!(err, ridelab_model::ModelError::SingularResponse { frequency } if frequency == 0.0),
        "{err}"
    );
    assert!(psd(&e, &[1.0]).is_ok());
}

#[test]
fn the_report_carries_the_deciding_solves_residual() {
    for control in [Control::Passive, Control::Active] {
        for model in [ModelKind::Linear, ModelKind::Nonlinear] {
            let e = evaluate(&Params::default(), control, model, &Settings::default()).unwrap();
            assert_eq!(e.report.status, ridelab_model::Status::Converged);
            assert_eq!(e.report.solver.status, ridelab_solver::Status::Converged);
            // The covariance's own residual, recomputed: the report's is at least it (an
            // active pass reports the worse of its Riccati and Lyapunov residuals).
            let w = ridelab_model::System::noise_of(&e.params);
            let own = ridelab_solver::lyap_relative_residual(&e.closed_loop(), &e.covariance, &w);
            assert!(own <= 1e-13, "{control:?} {model:?}: {own:e}");
            assert!(
                e.report.solver.residual >= 0.5 * own && e.report.solver.residual <= 1e-12,
                "{control:?} {model:?}: reported {:e}, recomputed {own:e}",
                e.report.solver.residual
            );
        }
    }
}
