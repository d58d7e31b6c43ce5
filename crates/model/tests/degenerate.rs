//! The non-hysteretic Bouc-Wen element (gamma = 0), where k_h = 0 and z = -c_h q: checked
//! against the linear model it reduces to (gamma = eta = 0: z = A q, a spring of stiffness
//! (alpha + (1 - alpha) A) k), and against its own equations (eta > 0).

use ridelab_model::linearization::standard_moments;
use ridelab_model::{evaluate, Control, ModelKind, Params, Settings};

#[test]
fn gamma_and_eta_zero_is_the_linear_model_with_the_combined_spring() {
    for control in [Control::Passive, Control::Active] {
        for v in [1.0, 20.0, 60.0] {
            let mut p = Params::default();
            p.road.velocity = v;
            p.vehicle.quadratic_damping = 0.0;
            p.hysteresis.gamma = 0.0;
            p.hysteresis.eta = 0.0;
            let e = evaluate(&p, control, ModelKind::Nonlinear, &Settings::default())
                .expect("evaluates");
            assert!(e.report.converged(), "{control:?} V={v}: {:?}", e.report);
            assert!(e.report.iterations <= 5, "{:?}", e.report);
            let h = p.hysteresis;
            let mut lin = p;
            lin.vehicle.stiffness *= h.alpha + (1.0 - h.alpha) * h.amplitude;
            let r = evaluate(&lin, control, ModelKind::Linear, &Settings::default())
                .expect("evaluates");
            let (a, b) = (e.metrics, r.metrics);
            for (name, x, y) in [
                ("J1", a.j1, b.j1),
                ("J2", a.j2, b.j2),
                ("J3", a.j3, b.j3),
                ("J4", a.j4, b.j4),
                ("J", a.j, b.j),
            ] {
                let rel = (x - y).abs() / y.abs().max(f64::MIN_POSITIVE);
                assert!(
                    rel <= 1e-9 || (x - y).abs() <= 1e-18,
                    "{control:?} V={v} {name}: {x:e} vs {y:e}"
                );
            }
            assert_eq!(e.equivalent.k_h, 0.0);
            assert!((e.equivalent.c_h + h.amplitude).abs() <= 1e-15);
            // z = A q: its variance is A^2 times the stroke's.
            let z = e.covariance[(4, 4)];
            assert!((z - h.amplitude.powi(2) * a.j2).abs() <= 1e-9 * z);
        }
    }
}

#[test]
fn gamma_zero_fixed_point_satisfies_its_equations() {
    for n in [1.0, 2.0, 3.0] {
        for eta in [0.5, 1e2, 1e4] {
            for control in [Control::Passive, Control::Active] {
                let mut p = Params::default();
                p.hysteresis.gamma = 0.0;
                p.hysteresis.eta = eta;
                p.hysteresis.exponent = n;
                let e = evaluate(&p, control, ModelKind::Nonlinear, &Settings::default())
                    .expect("evaluates");
                let tag = format!("n={n} eta={eta} {control:?}");
                assert!(e.report.converged(), "{tag}: {:?}", e.report);
                assert!(e.report.iterations <= 20, "{tag}: {:?}", e.report);
                assert_eq!(e.equivalent.k_h, 0.0);
                // c_h = eta E[|z|^n] - A with the covariance's own sigma_z.
                let sz = e.covariance[(4, 4)].sqrt();
                let c_h =
                    eta * sz.powf(n) * standard_moments(n, 0.0).abs_z - p.hysteresis.amplitude;
                assert!(
                    (c_h - e.equivalent.c_h).abs() <= 1e-9 * p.hysteresis.amplitude,
                    "{tag}: {c_h} vs {}",
                    e.equivalent.c_h
                );
                // E[q' z] = 0: z is a function of q.
                let cross = e.covariance[(1, 4)] - e.covariance[(3, 4)];
                let scale = (e.covariance[(4, 4)] * e.covariance[(1, 1)]).sqrt();
                assert!(cross.abs() <= 1e-9 * scale, "{tag}: E[q'z] = {cross:e}");
                assert!(e.metrics.j.is_finite() && e.metrics.j > 0.0);
            }
        }
    }
}
