//! The variance-constrained design against LQR designs whose own variances are the limits:
//! by strong duality the constrained optimum is then that LQR design, its multipliers are
//! the design's rho2 and rho3, and its objective is the design's rho1 J1 + rho4 J4.

use ridelab_model::constrained::Limits;
use ridelab_model::{
    evaluate, evaluate_constrained, Control, ModelError, ModelKind, Params, Settings,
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
            let c = evaluate_constrained(&Params::default(), model, &limits, &s).unwrap();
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
    let c = evaluate_constrained(&Params::default(), ModelKind::Nonlinear, &limits, &s).unwrap();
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
    let c = evaluate_constrained(&Params::default(), ModelKind::Nonlinear, &limits, &s).unwrap();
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
    let res = evaluate_constrained(
        &Params::default(),
        ModelKind::Linear,
        &limits,
        &Settings::default(),
    );
    match res {
        Err(e @ ModelError::Infeasible { .. }) => {
            let msg = e.to_string();
            assert!(msg.starts_with("infeasible"), "{msg}");
            assert!(msg.contains("rms_"), "{msg}");
        }
        other => panic!("{other:?}"),
    }
}
