//! The ISO outputs against independent computations: the weighted acceleration against the
//! frequency-domain integral of |Wk|^2 times the acceleration PSD (the model's response
//! code, no Lyapunov equation), the load ratio and lift-off probability against their
//! definitions at the reference values of docs/model.md section 11.

use ridelab_model::iso::{normal_cdf, wk_magnitude, GRAVITY};
use ridelab_model::response::psd;
use ridelab_model::{evaluate, Control, ModelKind, Params, Settings};

/// `integral f(x) dx` over [lo, hi] in Hz by Simpson's rule on a logarithmic grid.
fn log_integral(lo: f64, hi: f64, n: usize, values: &[f64], freqs: &[f64]) -> f64 {
    assert_eq!(values.len(), n + 1);
    let h = (hi / lo).ln() / n as f64;
    let mut s = 0.0;
    for (i, (&v, &f)) in values.iter().zip(freqs).enumerate() {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        s += w * v * f; // dx = f d(ln f)
    }
    s * h / 3.0
}

#[test]
fn the_weighted_acceleration_is_the_integral_of_the_weighted_psd() {
    let (lo, hi, n): (f64, f64, usize) = (1e-3, 1e4, 40_000);
    let freqs: Vec<f64> = (0..=n)
        .map(|i| lo * (hi / lo).powf(i as f64 / n as f64))
        .collect();
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        for control in [Control::Passive, Control::Active] {
            let mut p = Params::default();
            p.set("road.velocity", 20.0).unwrap();
            let e = evaluate(&p, control, model, &Settings::default()).unwrap();
            let spectrum = psd(&e, &freqs).unwrap();
            let raw: Vec<f64> = spectrum.iter().map(|s| s.acceleration).collect();
            let weighted: Vec<f64> = spectrum
                .iter()
                .map(|s| s.acceleration * wk_magnitude(s.frequency).powi(2))
                .collect();
            // The quadrature recovers the unweighted variance J1 (a check of itself) ...
            let j1 = log_integral(lo, hi, n, &raw, &freqs);
            assert!(
                (j1 / e.metrics.j1 - 1.0).abs() < 1e-4,
                "{model:?} {control:?}: J1"
            );
            // ... and the weighted one.
            let jw = log_integral(lo, hi, n, &weighted, &freqs);
            let got = e.iso.weighted_acceleration_variance;
            assert!(
                (jw / got - 1.0).abs() < 1e-6,
                "{model:?} {control:?}: {jw} by quadrature, {got} by the Lyapunov equation"
            );
            // Wk attenuates: the weighted value is below the raw one here.
            assert!(got < e.metrics.j1);
        }
    }
}

#[test]
fn load_ratio_and_lift_off_follow_their_definitions() {
    let mut p = Params::default();
    p.set("road.velocity", 20.0).unwrap();
    let e = evaluate(
        &p,
        Control::Active,
        ModelKind::Nonlinear,
        &Settings::default(),
    )
    .unwrap();
    // docs/model.md section 11: RMS tyre deflection 1.2547 mm, M + m = 1100 kg,
    // k_t = 360 kN/m.
    let ratio = 360e3 * 1.2547e-3 / (1100.0 * GRAVITY);
    assert!((e.iso.dynamic_load_ratio / ratio - 1.0).abs() < 5e-5);
    let lift = normal_cdf(-1.0 / e.iso.dynamic_load_ratio);
    assert_eq!(e.iso.lift_off_probability, lift);
    // A rough road at high speed: a load ratio near 1/2 lifts the tyre off about 2.3% of
    // the time (Phi(-2)).
    assert!((normal_cdf(-2.0) - 0.022_750_131_948_179).abs() < 1e-15);
}

#[test]
fn the_block_solution_equals_the_augmented_lyapunov_equation() {
    use ridelab_model::iso::{weighted_variance, weighted_variance_by_lyapunov};
    for (v, rho3, alpha) in [
        (5.0, 1e4, 0.2),
        (20.0, 1e2, 0.2),
        (40.0, 1e6, 0.5),
        (20.0, 1e4, 1.0),
    ] {
        for control in [Control::Passive, Control::Active] {
            let mut p = Params::default();
            p.set("road.velocity", v).unwrap();
            p.set("weights.rho3", rho3).unwrap();
            p.set("hysteresis.alpha", alpha).unwrap();
            let e = evaluate(&p, control, ModelKind::Nonlinear, &Settings::default()).unwrap();
            let closed = e.closed_loop();
            let m = e.params.vehicle.sprung_mass;
            let acc: Vec<f64> = (0..6).map(|i| e.system.f_row[i] - e.gain[i] / m).collect();
            if alpha == 1.0 {
                // z is decoupled with k_h = 1: a stable mode, both methods apply.
                assert_eq!(e.gain[4], 0.0);
            }
            let blocks = weighted_variance(&closed, &e.covariance, &acc).unwrap();
            let whole = weighted_variance_by_lyapunov(&closed, &e.system.noise(), &acc).unwrap();
            assert!(
                (blocks / whole - 1.0).abs() < 1e-9,
                "V {v}: {blocks} vs {whole}"
            );
        }
    }
}
