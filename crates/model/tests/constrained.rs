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

/// Both methods at `limits`, which they must agree on to 1e-6 (relative): the objective,
/// the four RMS values, the gain (in the norm of [`gain_difference`]) and the multipliers
/// (relative to the larger of their value and 1e-3 of their natural scale, the objective
/// over the limit squared: a multiplier far below its scale barely moves the design, and
/// is fixed only to the KKT tolerance over its small influence). Both iterate to the same
/// fixed point: each pass of `sdp` is the KKT point near the SDP's solution, accepted only
/// when the SDP's own design is within its accuracy of it (`ridelab_model::sdp`'s check:
/// Lagrangian and objective to 1e-6, limited variances, gain and multipliers to 1e-3), so
/// every pass of every case here also checks the SDP itself against the KKT point.
/// Returns the largest relative differences (objective, RMS values, gain, multipliers).
fn agree(params: &Params, model: ModelKind, limits: &Limits, tag: &str) -> [f64; 4] {
    let s = Settings::default();
    let d = evaluate_constrained(params, model, limits, Method::Dual, &s)
        .unwrap_or_else(|e| panic!("{tag}: dual: {e}"));
    let c = evaluate_constrained(params, model, limits, Method::Sdp, &s)
        .unwrap_or_else(|e| panic!("{tag}: sdp: {e}"));
    assert!(d.evaluation.report.converged(), "{tag}: dual");
    assert!(
        c.evaluation.report.converged(),
        "{tag}: sdp {:?}",
        c.evaluation.report
    );
    assert_eq!(c.method, Method::Sdp);
    // The polished passes move the coefficients as the dual method's do.
    let (nc, nd) = (
        c.evaluation.report.iterations,
        d.evaluation.report.iterations,
    );
    assert!(nc <= nd + 2, "{tag}: {nc} passes (dual: {nd})");
    let (a, b) = (&c.evaluation.metrics, &d.evaluation.metrics);
    let rms = [
        rel(a.rms_stroke(), b.rms_stroke()),
        rel(a.rms_tyre_deflection(), b.rms_tyre_deflection()),
        rel(a.rms_acceleration(), b.rms_acceleration()),
        if b.j4 > 0.0 {
            rel(a.rms_control_force(), b.rms_control_force())
        } else {
            a.j4
        },
    ];
    let lim = limits.values();
    let (ms, md) = (c.multipliers, d.multipliers);
    let mut multipliers = 0.0_f64;
    for (i, (x, y)) in [(ms.rho2, md.rho2), (ms.rho3, md.rho3), (ms.rho_u, md.rho_u)]
        .into_iter()
        .enumerate()
    {
        if y == 0.0 {
            assert_eq!(x, 0.0, "{tag}: an inactive limit's multiplier {i}");
        }
        let scale = lim[i].map_or(0.0, |v| d.objective / (v * v));
        if y > 0.0 {
            multipliers = multipliers.max((x - y).abs() / y.max(1e-3 * scale));
        }
    }
    let errors = [
        rel(c.objective, d.objective),
        rms.iter().fold(0.0_f64, |m, &v| m.max(v)),
        gain_difference(&c.evaluation, &d.evaluation),
        multipliers,
    ];
    for (what, e) in ["objective", "RMS values", "gain", "multipliers"]
        .iter()
        .zip(errors)
    {
        assert!(
            e <= 1e-6,
            "{tag}: {what} {errors:?} (sdp {ms:?}, dual {md:?})"
        );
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

/// The paper report's frontier pair that the dual search once failed (rho4 = 0, V = 20 m/s,
/// tyre deflection <= 1.4 mm, stroke <= 1.5 mm): the tyre limit is met with room to spare,
/// so its multiplier is zero, while the stroke's cannot be (with rho4 = 0 the design
/// without a stroke weight does not exist: cheap control). The design must be the one of
/// the stroke limit alone, and the SDP must agree.
#[test]
fn the_frontier_pair_with_a_loose_tyre_limit_at_rho4_zero_is_solved() {
    let s = Settings::default();
    let mut p = Params::default();
    p.set("weights.rho4", 0.0).unwrap();
    p.set("road.velocity", 20.0).unwrap();
    let limits = Limits {
        stroke: Some(1.5e-3),
        tyre_deflection: Some(1.4e-3),
        control_force: None,
    };
    let c = evaluate_constrained(&p, ModelKind::Nonlinear, &limits, Method::Dual, &s).unwrap();
    assert!(c.evaluation.report.converged(), "{:?}", c.evaluation.report);
    assert!(c.evaluation.report.iterations <= 10);
    assert_eq!(c.multipliers.rho3, 0.0, "{:?}", c.multipliers);
    assert!(c.multipliers.rho2 > 0.0);
    let m = &c.evaluation.metrics;
    assert!(
        rel(m.j2, 1.5e-3 * 1.5e-3) <= 1e-8,
        "the stroke limit is met"
    );
    assert!(m.rms_tyre_deflection() < 1.4e-3, "the tyre limit holds");
    let alone = Limits {
        tyre_deflection: None,
        ..limits
    };
    let a = evaluate_constrained(&p, ModelKind::Nonlinear, &alone, Method::Dual, &s).unwrap();
    assert!(a.evaluation.report.converged());
    assert!(
        rel(c.objective, a.objective) <= 1e-9,
        "{} {}",
        c.objective,
        a.objective
    );
    assert!(rel(c.multipliers.rho2, a.multipliers.rho2) <= 1e-6);
    let errors = agree(&p, ModelKind::Nonlinear, &limits, "frontier pair");
    eprintln!("frontier pair: {errors:?}");
}

/// Across a grid of limit pairs at rho4 = 0 (the least RMS acceleration), the paper
/// report's frontier pairs among them, with both limits active, one, and the tyre limit
/// loose: the dual search solves each, every limit holds, and the SDP agrees to 1e-6.
#[test]
fn sdp_agrees_with_dual_across_limit_pairs_at_rho4_zero() {
    let mut p = Params::default();
    p.set("weights.rho4", 0.0).unwrap();
    p.set("road.velocity", 20.0).unwrap();
    let mut worst = [0.0_f64; 4];
    for tyre in [1.1e-3, 1.25e-3, 1.4e-3, 2e-3] {
        for stroke in [1.5e-3, 2e-3, 2.5e-3, 3e-3, 4e-3, 5e-3, 8e-3] {
            let limits = Limits {
                stroke: Some(stroke),
                tyre_deflection: Some(tyre),
                control_force: None,
            };
            let tag = format!("tyre {tyre}, stroke {stroke}");
            let errors = agree(&p, ModelKind::Nonlinear, &limits, &tag);
            for (w, e) in worst.iter_mut().zip(errors) {
                *w = w.max(e);
            }
        }
    }
    eprintln!("rho4 = 0 grid, largest differences: {worst:?}");
}

/// Three active limits at rho4 = 0 on a more hysteretic spring (gamma = 5, eta = 1 1/m,
/// 30 m/s), found by a random search over limits: from the paper's weights the stroke and
/// tyre limits bind first, the force limit then joins with a multiplier far below its
/// scale, and the dual search once cycled between active sets (a joining multiplier started
/// at its scale, three decades off). Every limit binds at the answer, and the SDP agrees.
#[test]
fn three_active_limits_at_rho4_zero_are_solved() {
    let mut p = Params::default();
    for (key, value) in [
        ("weights.rho4", 0.0),
        ("road.velocity", 30.0),
        ("hysteresis.gamma", 5.0),
        ("hysteresis.eta", 1.0),
    ] {
        p.set(key, value).unwrap();
    }
    let limits = Limits {
        stroke: Some(4.51e-3),
        tyre_deflection: Some(1.7745e-3),
        control_force: Some(190.86),
    };
    let c = evaluate_constrained(
        &p,
        ModelKind::Nonlinear,
        &limits,
        Method::Dual,
        &Settings::default(),
    )
    .unwrap();
    assert!(c.evaluation.report.converged());
    let m = c.multipliers;
    assert!(m.rho2 > 0.0 && m.rho3 > 0.0 && m.rho_u > 0.0, "{m:?}");
    let a = &c.evaluation.metrics;
    for (achieved, limit) in [(a.j2, 4.51e-3_f64), (a.j3, 1.7745e-3), (a.j4, 190.86)] {
        assert!(rel(achieved, limit * limit) <= 1e-8, "{achieved} {limit}");
    }
    let errors = agree(&p, ModelKind::Nonlinear, &limits, "three active limits");
    eprintln!("three active limits: {errors:?}");
}

/// At 5 m/s the variances of a design carry relative errors of about 1e-11, so Newton's
/// method stalls just above its tolerance of 1e-11 (found by a random search: 2.7e-11 on the
/// linear model at rho4 = 0); a stall at that rounding level is converged, and the SDP
/// agrees.
#[test]
fn a_slow_roads_rounding_level_stall_is_converged() {
    let mut p = Params::default();
    p.set("weights.rho4", 0.0).unwrap();
    p.set("road.velocity", 5.0).unwrap();
    let limits = Limits {
        stroke: Some(5.4716402370282415e-3),
        tyre_deflection: Some(1.691320130087279e-3),
        control_force: None,
    };
    let errors = agree(&p, ModelKind::Linear, &limits, "5 m/s");
    eprintln!("5 m/s: {errors:?}");
}
