//! The variance-constrained design against LQR designs whose own variances are the limits:
//! by strong duality the constrained optimum is then that LQR design, its multipliers are
//! the design's rho2 and rho3, and its objective is the design's rho1 J1 + rho4 J4. And
//! the two methods against each other: the dual search and the SDP solve the same convex
//! problem by independent means (Newton on the KKT system with Riccati designs; an
//! interior-point method on the LMI form).

use ridelab_model::constrained::{Limits, Method};
use ridelab_model::{
    evaluate, evaluate_constrained, Control, Evaluation, ModelError, ModelKind, Params, Settings,
};

fn params(rho2: f64, rho3: f64) -> Params {
    let mut p = Params::default();
    p.set("weights.rho2", rho2).unwrap();
    p.set("weights.rho3", rho3).unwrap();
    p
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// `sqrt(d P d') / sqrt(K P K')` with `d = K_a - K_b`: the gains' difference as the RMS of
/// the force difference it makes, relative to the RMS force, at `b`'s covariance.
fn gain_difference(a: &Evaluation, b: &Evaluation) -> f64 {
    let p = &b.covariance;
    let quad = |v: &[f64]| -> f64 {
        let mut s = 0.0;
        for i in 0..v.len() {
            for j in 0..v.len() {
                s += v[i] * p[(i, j)] * v[j];
            }
        }
        s
    };
    let d: Vec<f64> = a.gain.iter().zip(&b.gain).map(|(x, y)| x - y).collect();
    (quad(&d) / quad(&b.gain)).sqrt()
}

/// Both methods at `limits`, which they must agree on: objective and the limited RMS
/// values to 1e-6, the other RMS values and the gain to 1e-5 (the objective is stationary in the gain, so the SDP's gap of 1e-10
/// fixes the gain only to about its square root: 1e-6 to 3e-6 here), the multipliers to 1e-4 of the larger of their value and their natural scale (the
/// objective over the limit squared: a multiplier far below it is fixed by the SDP only to
/// the solver's accuracy on that scale).
fn agree(params: &Params, model: ModelKind, limits: &Limits, tag: &str) -> [f64; 4] {
    let s = Settings::default();
    let d = evaluate_constrained(params, model, limits, Method::Dual, &s).unwrap();
    let c = evaluate_constrained(params, model, limits, Method::Sdp, &s)
        .unwrap_or_else(|e| panic!("{tag}: {e}"));
    assert!(d.evaluation.report.converged(), "{tag}: dual");
    assert!(
        c.evaluation.report.converged(),
        "{tag}: sdp {:?}",
        c.evaluation.report
    );
    assert_eq!(c.method, Method::Sdp);
    // The SDP's gain carries an error of about 1e-6 into every pass, so the iteration to a
    // change of 1e-10 may take more passes than the dual method's; bounded all the same.
    assert!(
        c.evaluation.report.iterations <= 40,
        "{tag}: {} passes (dual: {})",
        c.evaluation.report.iterations,
        d.evaluation.report.iterations
    );
    let (a, b) = (&c.evaluation.metrics, &d.evaluation.metrics);
    let errors = [
        rel(c.objective, d.objective),
        rel(a.rms_stroke(), b.rms_stroke())
            .max(rel(a.rms_tyre_deflection(), b.rms_tyre_deflection())),
        rel(a.rms_acceleration(), b.rms_acceleration())
            .max(rel(a.rms_control_force(), b.rms_control_force())),
        gain_difference(&c.evaluation, &d.evaluation),
    ];
    assert!(errors[0] <= 1e-6, "{tag}: objective {errors:?}");
    assert!(
        errors[1] <= 1e-6,
        "{tag}: RMS stroke, tyre deflection {errors:?}"
    );
    // Acceleration and force are first order in the gain's error (the objective, their
    // weighted sum, is not): 1e-7 to 3e-6 here.
    assert!(
        errors[2] <= 1e-5,
        "{tag}: RMS acceleration, force {errors:?}"
    );
    assert!(errors[3] <= 1e-5, "{tag}: gain {errors:?}");
    let lim = limits.values();
    let (ms, md) = (c.multipliers, d.multipliers);
    for (i, (x, y)) in [(ms.rho2, md.rho2), (ms.rho3, md.rho3), (ms.rho_u, md.rho_u)]
        .into_iter()
        .enumerate()
    {
        let scale = lim[i].map_or(0.0, |v| d.objective / (v * v));
        assert!(
            (x - y).abs() <= 1e-4 * y.max(scale),
            "{tag}: multiplier {i}: sdp {x:e}, dual {y:e} (scale {scale:e})"
        );
        if y == 0.0 {
            assert_eq!(x, 0.0, "{tag}: an inactive limit's multiplier");
        }
    }
    errors
}

#[test]
fn limits_at_an_lqr_designs_own_variances_give_back_that_design() {
    let s = Settings::default();
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        for (rho2, rho3) in [(1e2, 1e4), (1e3, 1e3), (1e4, 3e4), (30.0, 1e5)] {
            let lqr = evaluate(&params(rho2, rho3), Control::Active, model, &s).unwrap();
            assert!(lqr.report.converged());
            let m = &lqr.metrics;
            let limits = Limits {
                stroke: Some(m.j2.sqrt()),
                tyre_deflection: Some(m.j3.sqrt()),
                control_force: None,
            };
            // The search starts from the paper's weights, not from the answer.
            let c =
                evaluate_constrained(&Params::default(), model, &limits, Method::Dual, &s).unwrap();
            let tag = format!(
                "{model:?} rho2 = {rho2}, rho3 = {rho3}: {:?}",
                c.multipliers
            );
            assert!(c.evaluation.report.converged(), "{tag}");
            let w = &Params::default().weights;
            let objective = w.rho1 * m.j1 + w.rho4 * m.j4;
            assert!(rel(c.objective, objective) <= 1e-6, "{tag}: objective");
            assert!(rel(c.multipliers.rho2, rho2) <= 1e-4, "{tag}: rho2");
            assert!(rel(c.multipliers.rho3, rho3) <= 1e-4, "{tag}: rho3");
            assert_eq!(c.multipliers.rho_u, 0.0);
            let achieved = &c.evaluation.metrics;
            assert!(achieved.j2 <= m.j2 * (1.0 + 1e-8), "{tag}: stroke limit");
            assert!(achieved.j3 <= m.j3 * (1.0 + 1e-8), "{tag}: tyre limit");
        }
    }
}

#[test]
fn a_loose_limit_has_a_zero_multiplier_and_every_limit_holds() {
    let s = Settings::default();
    let lqr = evaluate(&params(1e3, 1e4), Control::Active, ModelKind::Nonlinear, &s).unwrap();
    let m = &lqr.metrics;
    let limits = Limits {
        stroke: Some(10.0 * m.j2.sqrt()),
        tyre_deflection: Some(m.j3.sqrt()),
        control_force: None,
    };
    let c = evaluate_constrained(
        &Params::default(),
        ModelKind::Nonlinear,
        &limits,
        Method::Dual,
        &s,
    )
    .unwrap();
    assert_eq!(c.multipliers.rho2, 0.0, "{:?}", c.multipliers);
    assert!(c.multipliers.rho3 > 0.0);
    let a = &c.evaluation.metrics;
    assert!(a.j2.sqrt() <= 10.0 * m.j2.sqrt());
    assert!(
        rel(a.j3, m.j3) <= 1e-8,
        "the active limit is met with equality"
    );
    // Dropping the stroke weight can only lower the objective (a relaxation).
    let w = &Params::default().weights;
    assert!(c.objective <= w.rho1 * m.j1 + w.rho4 * m.j4);
}

#[test]
fn a_control_force_limit_adds_its_multiplier_to_rho4() {
    let s = Settings::default();
    let lqr = evaluate(
        &Params::default(),
        Control::Active,
        ModelKind::Nonlinear,
        &s,
    )
    .unwrap();
    let m = &lqr.metrics;
    let limits = Limits {
        stroke: Some(m.j2.sqrt()),
        tyre_deflection: Some(m.j3.sqrt()),
        control_force: Some(0.8 * m.j4.sqrt()),
    };
    let c = evaluate_constrained(
        &Params::default(),
        ModelKind::Nonlinear,
        &limits,
        Method::Dual,
        &s,
    )
    .unwrap();
    assert!(c.multipliers.rho_u > 0.0, "{:?}", c.multipliers);
    assert!(rel(c.evaluation.metrics.j4, 0.64 * m.j4) <= 1e-8);
    // A tighter feasible set costs objective.
    let w = &Params::default().weights;
    assert!(c.objective >= w.rho1 * m.j1 + w.rho4 * m.j4 * 0.64);
}

#[test]
fn limits_no_controller_meets_are_infeasible() {
    let limits = Limits {
        tyre_deflection: Some(1e-6),
        stroke: Some(1e-6),
        control_force: None,
    };
    for method in [Method::Dual, Method::Sdp] {
        for model in [ModelKind::Linear, ModelKind::Nonlinear] {
            let res = evaluate_constrained(
                &Params::default(),
                model,
                &limits,
                method,
                &Settings::default(),
            );
            match res {
                Err(e @ ModelError::Infeasible { .. }) => {
                    let msg = e.to_string();
                    assert!(msg.starts_with("infeasible"), "{msg}");
                    assert!(msg.contains("rms_"), "{msg}");
                }
                other => panic!("{method:?} {model:?}: {other:?}"),
            }
        }
    }
}

#[test]
fn sdp_agrees_with_dual_at_limits_from_lqr_designs() {
    let s = Settings::default();
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        for (rho2, rho3) in [(1e2, 1e4), (1e3, 1e3), (1e4, 3e4), (30.0, 1e5)] {
            let lqr = evaluate(&params(rho2, rho3), Control::Active, model, &s).unwrap();
            let m = &lqr.metrics;
            let limits = Limits {
                stroke: Some(m.j2.sqrt()),
                tyre_deflection: Some(m.j3.sqrt()),
                control_force: None,
            };
            let tag = format!("{model:?} rho2 = {rho2}, rho3 = {rho3}");
            let errors = agree(&Params::default(), model, &limits, &tag);
            eprintln!("{tag}: {errors:?}");
        }
    }
}

#[test]
fn sdp_agrees_with_dual_with_a_force_limit_and_a_loose_limit() {
    let s = Settings::default();
    for model in [ModelKind::Linear, ModelKind::Nonlinear] {
        let lqr = evaluate(&Params::default(), Control::Active, model, &s).unwrap();
        let m = &lqr.metrics;
        let cases = [
            (
                "force limit",
                Limits {
                    stroke: Some(m.j2.sqrt()),
                    tyre_deflection: Some(m.j3.sqrt()),
                    control_force: Some(0.8 * m.j4.sqrt()),
                },
            ),
            (
                "90 % limits",
                Limits {
                    stroke: Some(0.9 * m.j2.sqrt()),
                    tyre_deflection: Some(0.9 * m.j3.sqrt()),
                    control_force: None,
                },
            ),
            (
                "loose stroke limit",
                Limits {
                    stroke: Some(10.0 * m.j2.sqrt()),
                    tyre_deflection: Some(m.j3.sqrt()),
                    control_force: None,
                },
            ),
        ];
        for (what, limits) in cases {
            let tag = format!("{model:?} {what}");
            let errors = agree(&Params::default(), model, &limits, &tag);
            eprintln!("{tag}: {errors:?}");
        }
    }
}

/// The regimes whose design the SDP poses on five states: z decoupled (alpha = 1 with
/// quadratic damping) and z = -c_h q (gamma = 0).
#[test]
fn sdp_agrees_with_dual_on_the_reduced_regimes() {
    let s = Settings::default();
    for (key, value) in [("hysteresis.alpha", 1.0), ("hysteresis.gamma", 0.0)] {
        let mut p = Params::default();
        p.set(key, value).unwrap();
        let lqr = evaluate(&p, Control::Active, ModelKind::Nonlinear, &s).unwrap();
        let m = &lqr.metrics;
        let limits = Limits {
            stroke: Some(0.9 * m.j2.sqrt()),
            tyre_deflection: Some(0.9 * m.j3.sqrt()),
            control_force: None,
        };
        let tag = format!("{key} = {value}");
        let errors = agree(&p, ModelKind::Nonlinear, &limits, &tag);
        eprintln!("{tag}: {errors:?}");
    }
}
