//! The ISO outputs against independent computations: the weighted acceleration against the
//! frequency-domain integral of |Wk|^2 times the acceleration PSD (the model's response
//! code, no Lyapunov equation), the load ratio and lift-off probability against their
//! definitions at the reference values of docs/model.md section 11.

use ridelab_model::iso::{normal_cdf, wk_magnitude, GRAVITY};
use ridelab_model::response::psd;
use ridelab_model::{evaluate, Comfort, Control, ModelKind, Params, Settings};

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
        for (control, comfort) in [
            (Control::Passive, Comfort::Raw),
            (Control::Active, Comfort::Raw),
            (Control::Active, Comfort::Iso2631),
        ] {
            let mut p = Params::default();
            p.set("road.velocity", 20.0).unwrap();
            p.weights.comfort = comfort;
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
fn the_modal_solution_equals_the_augmented_lyapunov_equation() {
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
            let modal = weighted_variance(&closed, &e.covariance, &acc).unwrap();
            let whole = weighted_variance_by_lyapunov(&closed, &e.system.noise(), &acc).unwrap();
            assert!(
                (modal / whole - 1.0).abs() < 1e-9,
                "V {v}: {modal} vs {whole}"
            );
        }
    }
}

/// The index a frequency-shaped design minimizes, of any design:
/// `rho1 E[a_w^2] + rho2 J2 + rho3 J3 + rho4 J4`.
fn weighted_index(e: &ridelab_model::Evaluation) -> f64 {
    let w = &e.params.weights;
    w.rho1 * e.iso.weighted_acceleration_variance
        + w.rho2 * e.metrics.j2
        + w.rho3 * e.metrics.j3
        + w.rho4 * e.metrics.j4
}

fn shaped(p: &Params) -> Params {
    let mut q = *p;
    q.weights.comfort = Comfort::Iso2631;
    q
}

/// Frequency-shaped control (`weights.comfort = iso2631`): its index is no larger than
/// that of the LQR designed for raw acceleration (on the linear model the two designs
/// share the plant, so this is the optimality of the shaped design), it cuts weighted
/// comfort more and raw comfort less, and its J is the index of its own covariance.
#[test]
fn the_shaped_design_beats_the_raw_one_on_weighted_comfort() {
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        for v in [10.0, 20.0, 40.0] {
            let mut p = Params::default();
            p.set("road.velocity", v).unwrap();
            let passive = evaluate(&p, Control::Passive, model, &Settings::default()).unwrap();
            let raw = evaluate(&p, Control::Active, model, &Settings::default()).unwrap();
            let sh = evaluate(&shaped(&p), Control::Active, model, &Settings::default()).unwrap();
            assert!(sh.report.converged(), "{model:?} V {v}: {:?}", sh.report);
            assert!(sh.filter_gain.is_some() && raw.filter_gain.is_none());
            assert!(
                (sh.metrics.j / weighted_index(&sh) - 1.0).abs() < 1e-12,
                "J is the weighted index"
            );
            assert!(
                sh.metrics.j < weighted_index(&raw),
                "{model:?} V {v}: shaped {} vs raw {}",
                sh.metrics.j,
                weighted_index(&raw)
            );
            let aw = |e: &ridelab_model::Evaluation| e.iso.rms_weighted_acceleration();
            assert!(aw(&sh) < aw(&passive));
        }
    }
}

/// The shaped design on the linear model against independent computations: its cost is
/// tr(S D Q_w D') of its Riccati solution; its covariance solves the Lyapunov equation of
/// its closed loop; every small change of its gain raises the index (a Lyapunov solve of
/// the perturbed loop each, no Riccati equation): the gradient vanishes to first order.
#[test]
fn the_shaped_gain_is_a_stationary_point_of_the_weighted_index() {
    use ridelab_solver::{lyap, lyap_relative_residual, LyapSettings};
    let p = shaped(&Params::default());
    let e = evaluate(&p, Control::Active, ModelKind::Linear, &Settings::default()).unwrap();
    let l = e.weighted_loop();
    let s = e.riccati.as_ref().expect("active");
    let cost = s[(5, 5)] * l.noise[(5, 5)];
    assert!(
        (cost / e.metrics.j - 1.0).abs() < 1e-8,
        "{cost} vs {}",
        e.metrics.j
    );
    assert!(lyap_relative_residual(&l.a, &e.covariance, &l.noise) < 1e-10);

    let (a, g, out) = ridelab_model::iso::shaped_plant(
        &e.system.f,
        &e.system.g,
        e.system.f_row.as_slice(),
        1.0 / e.params.vehicle.sprung_mass,
    );
    let w = &e.params.weights;
    let index = |k: &[f64]| -> f64 {
        let kr = nalgebra::DMatrix::from_row_slice(1, 14, k);
        let closed = &a - &g * kr;
        let Ok(cov) = lyap(&closed, &l.noise, &LyapSettings::default()) else {
            return f64::INFINITY;
        };
        let cov = cov.p;
        let quad = |v: &[f64]| -> f64 {
            (0..14)
                .flat_map(|i| (0..14).map(move |j| (i, j)))
                .map(|(i, j)| v[i] * cov[(i, j)] * v[j])
                .sum()
        };
        w.rho1 * quad(&out)
            + w.rho2 * quad(&l.stroke)
            + w.rho3 * quad(&l.tyre_deflection)
            + w.rho4 * quad(k)
    };
    let k = e.full_gain();
    let j0 = index(&k);
    assert!((j0 / e.metrics.j - 1.0).abs() < 1e-9);
    // The gradient of the index along gain i over the gain change that doubles it
    // (sqrt(J / H_i) for the curvature H_i), relative to J: from central differences at
    // a step that moves the index by at most 1e-5 of itself.
    let gradient = |k: &[f64], i: usize| -> f64 {
        let j0 = index(k);
        let mut step = 1e-4 * k.iter().map(|v| v.abs()).fold(0.0, f64::max);
        loop {
            let mut plus = k.to_vec();
            let mut minus = k.to_vec();
            plus[i] += step;
            minus[i] -= step;
            let (jp, jm) = (index(&plus), index(&minus));
            let curvature = jp + jm - 2.0 * j0;
            if curvature.is_nan() || curvature > 1e-5 * j0 {
                step /= 10.0;
                continue;
            }
            // No curvature above rounding: the slope dominates (infinitely, as measured).
            return (jp - jm).abs() / (2.0 * (j0 * curvature.max(0.0)).sqrt());
        }
    };
    // z (state 4) is decoupled on the linear model: its gain is zero by structure.
    let gains: Vec<usize> = (0..14).filter(|&i| i != 4).collect();
    for &i in &gains {
        let g = gradient(&k, i);
        assert!(g < 1e-5, "gain {i}: relative gradient {g:e}");
    }
    // The check can fail: the LQR gain designed for raw acceleration (no filter gain) is
    // far from stationary for the weighted index.
    let raw = evaluate(
        &Params::default(),
        Control::Active,
        ModelKind::Linear,
        &Settings::default(),
    )
    .unwrap()
    .full_gain();
    let mut raw = raw;
    raw.resize(14, 0.0);
    let worst = gains.iter().map(|&i| gradient(&raw, i)).fold(0.0, f64::max);
    assert!(worst > 1e-2, "the raw design's relative gradient {worst:e}");
}
