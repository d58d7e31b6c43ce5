//! The best passive suspension against independent checks: a golden-section search of its
//! own (no argmin) for a linear case, a grid around the optimum, the limit of the
//! constrained design found by bisection.

use ridelab_model::{evaluate, Control, ModelKind, Params, Settings as ModelSettings};
use ridelab_optimize::{
    optimize_passive, Limit, Metric, Objective, OptimizeError, PassiveProblem, Settings, Status,
    Variable,
};

fn passive(p: &Params, model: ModelKind) -> ridelab_model::Evaluation {
    let e = evaluate(p, Control::Passive, model, &ModelSettings::default()).expect("evaluates");
    assert!(e.report.converged());
    e
}

fn with(key: &str, value: f64, model: ModelKind, base: &Params) -> ridelab_model::Evaluation {
    let mut p = *base;
    p.set(key, value).expect("in range");
    passive(&p, model)
}

/// The minimum of a unimodal `f` on `[lo, hi]` by golden-section search in `ln x`, to a
/// relative width of `tol`.
fn golden(f: impl Fn(f64) -> f64, lo: f64, hi: f64, tol: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c.exp()), f(d.exp()));
    while b - a > tol {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c.exp());
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d.exp());
        }
    }
    ((a + b) / 2.0).exp()
}

#[test]
fn the_optimal_damping_of_the_linear_model_matches_a_golden_section_search() {
    let base = Params::default();
    let problem = PassiveProblem {
        base,
        model: ModelKind::Linear,
        variables: vec![Variable::decade("vehicle.damping", &base).unwrap()],
        objective: Objective::J,
        limits: vec![],
    };
    let o = optimize_passive(&problem, &Settings::default()).expect("optimizes");
    assert_eq!(o.report.status, Status::Converged);
    let j = |c: f64| {
        with("vehicle.damping", c, ModelKind::Linear, &base)
            .metrics
            .j
    };
    let c_star = golden(j, 139.8, 13980.0, 1e-9);
    let c = o.optimum[0].1;
    // J is flat at its minimum: J's tolerance 1e-10 resolves c to about sqrt(1e-10).
    assert!((c / c_star - 1.0).abs() < 1e-4, "{c} vs {c_star}");
    assert!((o.objective / j(c_star) - 1.0).abs() < 1e-9);
    assert!(o.at_bounds.is_empty());
    assert!(o.report.iterations < 100, "{:?}", o.report);
}

#[test]
fn a_grid_around_the_default_optimum_finds_nothing_better() {
    let base = Params::default();
    let problem = PassiveProblem::new(base).unwrap();
    let o = optimize_passive(&problem, &Settings::default()).expect("optimizes");
    assert_eq!(o.report.status, Status::Converged, "{:?}", o.report);
    assert!(o.objective < o.base_objective);
    assert!(o.evaluation.report.converged());
    // Both at their optimum by the search's own measure, J of the optimum's evaluation.
    assert!((o.objective - o.evaluation.metrics.j).abs() == 0.0);
    let (c, k) = (o.optimum[0].1, o.optimum[1].1);
    // Steps of 0.1 % and 1 % in each direction, clipped to the bounds.
    let steps = [-1e-2, -1e-3, 0.0, 1e-3, 1e-2];
    for dc in steps {
        for dk in steps {
            let mut p = base;
            p.vehicle.damping = (c * (1.0 + dc)).clamp(139.8, 13980.0);
            p.vehicle.stiffness = (k * (1.0 + dk)).clamp(3600.0, 360e3);
            let j = passive(&p, ModelKind::Nonlinear).metrics.j;
            assert!(
                j >= o.objective * (1.0 - 1e-9),
                "{dc} {dk}: {j} < {}",
                o.objective
            );
        }
    }
    // A softer spring lowers J until the bound (the stroke weight is too small to stop it).
    assert_eq!(o.at_bounds, vec!["vehicle.stiffness"]);
    assert!(o.report.evaluations < 200, "{:?}", o.report);
}

#[test]
fn a_stroke_limit_is_met_at_the_damping_a_bisection_finds() {
    // The RMS acceleration of the linear model is unimodal in c (its minimum near
    // 1800 N s/m) and the stroke falls with c: a limit below the free optimum's stroke
    // binds, and the optimum is the damping at which the stroke equals the limit.
    let base = Params::default();
    let mut problem = PassiveProblem {
        base,
        model: ModelKind::Linear,
        variables: vec![Variable::decade("vehicle.damping", &base).unwrap()],
        objective: Objective::RmsAcceleration,
        limits: vec![],
    };
    let free = optimize_passive(&problem, &Settings::default()).expect("optimizes");
    let limit = 0.6 * free.evaluation.metrics.rms_stroke();
    problem.limits = vec![Limit {
        metric: Metric::RmsStroke,
        value: limit,
    }];
    let o = optimize_passive(&problem, &Settings::default()).expect("optimizes");
    assert_eq!(o.report.status, Status::Converged, "{:?}", o.report);
    let l = o.limits[0];
    assert!(l.active && l.multiplier > 0.0, "{l:?}");
    assert!(
        (l.value / limit - 1.0).abs() < 1e-5,
        "{} vs {limit}",
        l.value
    );
    // Bisection on c for stroke(c) = limit (stroke falls with c).
    let stroke = |c: f64| {
        with("vehicle.damping", c, ModelKind::Linear, &base)
            .metrics
            .rms_stroke()
    };
    let (mut lo, mut hi) = (139.8_f64, 13980.0_f64);
    for _ in 0..80 {
        let mid = (lo * hi).sqrt();
        if stroke(mid) > limit {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let c = o.optimum[0].1;
    assert!((c / lo - 1.0).abs() < 1e-4, "{c} vs {lo}");
    assert!(o.objective > free.objective);

    // A loose limit is inactive and changes nothing.
    problem.limits[0].value = 10.0 * free.evaluation.metrics.rms_stroke();
    let loose = optimize_passive(&problem, &Settings::default()).expect("optimizes");
    assert!(!loose.limits[0].active);
    assert!((loose.objective / free.objective - 1.0).abs() < 1e-9);
}

#[test]
fn bad_problems_are_errors_that_name_their_input() {
    assert!(matches!(
        Variable::new("vehicle.damping", 100.0, 10.0),
        Err(OptimizeError::InvalidBounds { .. })
    ));
    assert!(matches!(
        Variable::new("vehicle.damping", 0.0, 10.0),
        Err(OptimizeError::InvalidBounds { .. })
    ));
    assert!(matches!(
        Variable::new("hysteresis.alpha", 0.1, 2.0),
        Err(OptimizeError::InvalidBounds { .. })
    ));
    assert!(matches!(
        Variable::new("vehicle.mass", 1.0, 10.0),
        Err(OptimizeError::Model(
            ridelab_model::ModelError::UnknownKey { .. }
        ))
    ));
    let mut p = PassiveProblem::new(Params::default()).unwrap();
    p.limits = vec![Limit {
        metric: Metric::RmsStroke,
        value: -1.0,
    }];
    assert!(matches!(
        optimize_passive(&p, &Settings::default()),
        Err(OptimizeError::InvalidLimit { .. })
    ));
    p.limits.clear();
    p.variables.push(p.variables[0]);
    assert!(matches!(
        optimize_passive(&p, &Settings::default()),
        Err(OptimizeError::InvalidKey { .. })
    ));
    // A decade of alpha stops at its closed end.
    let a = Variable::decade("hysteresis.alpha", &Params::default()).unwrap();
    assert_eq!((a.lower, a.upper), (0.02, 1.0));
}

#[test]
fn an_iteration_limit_is_a_status_not_convergence() {
    let p = PassiveProblem::new(Params::default()).unwrap();
    let s = Settings {
        max_iterations: 3,
        ..Settings::default()
    };
    let o = optimize_passive(&p, &s).expect("optimizes");
    assert_eq!(o.report.status, Status::MaxIterations);
    assert_eq!(o.report.iterations, 3);
    assert!(o.evaluation.report.converged());
}
