//! Convergence over the study ranges of the issue (V 1-60 m/s, alpha 0.05-1, gamma and eta
//! 0-1e4 1/m, A 0.5-3, n 1-3, c1 0-1e4) and how a point that does not converge says why.

use ridelab_model::{
    evaluate, evaluate_from, Control, ModelKind, Params, Settings, Status, WarmStart, NEAR,
    NEAR_PREDICTED,
};

#[test]
fn an_unconverged_point_names_the_coefficient_and_its_parameters() {
    let settings = Settings {
        max_iterations: 2,
        ..Settings::default()
    };
    let e = evaluate(
        &Params::default(),
        Control::Passive,
        ModelKind::Nonlinear,
        &settings,
    )
    .expect("evaluates");
    assert_eq!(e.report.status, Status::MaxIterations);
    let what = e.report.unsettled.expect("names a coefficient");
    assert!(["c_eq", "c_h", "k_h"].contains(&what), "{what}");
    let reason = e.report.reason().expect("a reason");
    assert!(reason.starts_with(what), "{reason}");
    assert!(
        reason.contains("vehicle.") || reason.contains("hysteresis."),
        "{reason}"
    );
    // A converged point has neither.
    let e = evaluate(
        &Params::default(),
        Control::Passive,
        ModelKind::Nonlinear,
        &Settings::default(),
    )
    .expect("evaluates");
    assert!(e.report.converged());
    assert_eq!(e.report.unsettled, None);
    assert_eq!(e.report.reason(), None);
}

#[test]
fn the_study_ranges_converge_but_for_nearly_non_hysteretic_loops() {
    let mut failures = Vec::new();
    let mut count = 0;
    for v in [1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 60.0] {
        for alpha in [0.05, 0.2, 0.5, 1.0] {
            for (gamma, eta) in [
                (0.0, 0.0),
                (0.5, 0.5),
                (1e2, 1e2),
                (1e4, 1e4),
                (1e4, 0.0),
                (0.0, 1e4),
            ] {
                for a in [0.5, 1.5, 3.0] {
                    for n in [1.0, 2.0, 3.0] {
                        for c1 in [0.0, 1e3, 1e4] {
                            let mut p = Params::default();
                            p.road.velocity = v;
                            p.hysteresis.alpha = alpha;
                            p.hysteresis.gamma = gamma;
                            p.hysteresis.eta = eta;
                            p.hysteresis.amplitude = a;
                            p.hysteresis.exponent = n;
                            p.vehicle.quadratic_damping = c1;
                            for control in [Control::Passive, Control::Active] {
                                count += 1;
                                let tag = format!(
                                    "V={v} alpha={alpha} gamma={gamma} eta={eta} A={a} n={n} \
                                     c1={c1} {control:?}"
                                );
                                let r = evaluate(
                                    &p,
                                    control,
                                    ModelKind::Nonlinear,
                                    &Settings::default(),
                                );
                                match r {
                                    Ok(e) if e.report.converged() => {
                                        let m = e.metrics;
                                        assert!(
                                            m.j.is_finite()
                                                && m.j1 > 0.0
                                                && m.j2 > 0.0
                                                && m.j3 > 0.0,
                                            "{tag}: {m:?}"
                                        );
                                        assert!(e.covariance.iter().all(|x| x.is_finite()));
                                    }
                                    Ok(e) => failures.push((
                                        tag,
                                        e.report.unsettled,
                                        e.report.reason().expect("a reason"),
                                    )),
                                    Err(err) => panic!("{tag}: {err}"),
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    println!("{} of {count} points did not converge", failures.len());
    for f in failures.iter().take(10) {
        println!("{}: {}", f.0, f.2);
    }
    // What remains are loops so weakly hysteretic (n = 3 at low speed: gamma sigma_z^3 ~
    // 1e-10) that k_h ~ 1e-8 is set by a mode at ~1e-9 1/s: the covariance that determines
    // it is conditioned ~1e11, and its relative change stalls near 1e-7. They say so.
    assert!(failures.len() <= 40, "{} points failed", failures.len());
    for (tag, what, reason) in &failures {
        assert!(
            tag.contains("n=3") && !tag.contains("gamma=10000"),
            "{tag}: {reason}"
        );
        assert_eq!(*what, Some("k_h"), "{tag}: {reason}");
    }
}

/// The result is an exact fixed point, however the iteration got there (acceleration,
/// inexact Riccati solves in early passes): its gain and Riccati solution are those of a
/// cold, general-path solve of the final system, its covariance that of the final closed
/// loop, and its coefficients reproduce themselves to the tolerance.
#[test]
fn the_result_is_an_exact_fixed_point() {
    use rand_chacha::rand_core::{Rng, SeedableRng};
    use ridelab_solver::{care, lyap, CareSettings, Kernel, LyapSettings};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let mut uniform =
        |lo: f64, hi: f64| lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
    for _ in 0..40 {
        let mut p = Params::default();
        p.road.velocity = uniform(2.0, 60.0);
        p.hysteresis.alpha = uniform(0.05, 0.9);
        p.hysteresis.gamma = 10f64.powf(uniform(-1.0, 3.0));
        p.hysteresis.eta = 10f64.powf(uniform(-1.0, 3.0));
        p.hysteresis.amplitude = uniform(0.5, 3.0);
        p.vehicle.quadratic_damping = uniform(0.0, 1e4);
        let tag = format!("{p:?}");
        let e = converged_fixed_point(&p, &tag);
        let s = &e.system;
        let sol = care(
            &s.f,
            &s.g,
            &s.a,
            &s.b,
            Some(&s.n),
            &CareSettings {
                kernel: Kernel::Dynamic,
                ..CareSettings::default()
            },
        )
        .expect("solvable");
        let k_scale = sol.k.amax();
        for (i, &k) in e.gain.iter().enumerate() {
            assert!(
                (k - sol.k[(0, i)]).abs() <= 1e-9 * k_scale,
                "{tag}: K[{i}] {k} vs {}",
                sol.k[(0, i)]
            );
        }
        let x = e.riccati.as_ref().expect("active");
        assert!((x - &sol.x).amax() <= 1e-9 * sol.x.amax(), "{tag}: S");
        let cov = lyap(
            &e.closed_loop(),
            &s.noise(),
            &LyapSettings {
                kernel: Kernel::Dynamic,
                ..LyapSettings::default()
            },
        )
        .expect("stable")
        .p;
        assert!(
            (&cov - &e.covariance).amax() <= 1e-9 * cov.amax(),
            "{tag}: covariance"
        );
    }
}

/// Two points of the hysteresis study far from dissipative (eta = 1e4, gamma = 1e3), whose
/// iterations take 189 and 59 passes: with the Newton steps' Lyapunov solves unrefined
/// above the direct kernel's refinement threshold, neither converged within 200 passes.
#[test]
fn strongly_non_dissipative_hysteresis_converges_to_an_exact_fixed_point() {
    for alpha in [0.05, 0.2] {
        let mut p = Params::default();
        p.hysteresis.alpha = alpha;
        p.hysteresis.gamma = 1e3;
        p.hysteresis.eta = 1e4;
        p.hysteresis.amplitude = 0.5;
        converged_fixed_point(&p, &format!("alpha = {alpha}"));
    }
}

/// The active non-linear evaluation of `p`, checked converged and a fixed point: the
/// equivalent coefficients of its covariance are its own, to 1e-10 relative.
fn converged_fixed_point(p: &Params, tag: &str) -> ridelab_model::Evaluation {
    use ridelab_model::linearization::equivalent;
    use ridelab_model::moments;
    let e = evaluate(
        p,
        Control::Active,
        ModelKind::Nonlinear,
        &Settings::default(),
    )
    .expect("evaluates");
    assert!(e.report.converged(), "{tag}: {:?}", e.report);
    let next = equivalent(&p.vehicle, &p.hysteresis, &moments(&e.covariance));
    for (what, a, b) in [
        ("c_eq", e.equivalent.c_eq, next.c_eq),
        ("c_h", e.equivalent.c_h, next.c_h),
        ("k_h", e.equivalent.k_h, next.k_h),
    ] {
        assert!(
            (a - b).abs() <= 1e-10 * a.abs().max(b.abs()),
            "{tag}: {what} {a} vs {b}"
        );
    }
    e
}

/// The bits of an evaluation's results (its metrics, coefficients and iteration count).
fn bits(e: &ridelab_model::Evaluation) -> Vec<u64> {
    e.named_values()
        .iter()
        .map(|(_, v)| v.map_or(u64::MAX, f64::to_bits))
        .chain([e.report.iterations as u64])
        .collect()
}

/// Asserts that two evaluations' results agree to `tolerance` relative (the lift-off
/// probability, a Gaussian tail that magnifies its argument's changes, to 1e-6).
fn agree(
    warm: &ridelab_model::Evaluation,
    cold: &ridelab_model::Evaluation,
    tolerance: f64,
    context: &str,
) {
    for ((name, a), (_, b)) in warm.named_values().iter().zip(cold.named_values()) {
        if let (Some(a), Some(b)) = (a, b) {
            let tolerance = if *name == "lift_off_probability" {
                1e-6
            } else {
                tolerance
            };
            assert!(
                (a - b).abs() <= tolerance * a.abs().max(b.abs()),
                "{context}{name}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn a_warm_start_from_a_near_design_agrees_with_the_cold_start_and_others_are_ignored() {
    let s = Settings::default();
    let (active, nonlinear) = (Control::Active, ModelKind::Nonlinear);
    let at = |rho2: f64, eta: f64| {
        let mut p = Params::default();
        p.weights.rho2 = rho2;
        p.hysteresis.eta = eta;
        p
    };
    let from = |p: &Params| WarmStart::of(&evaluate(p, active, nonlinear, &s).unwrap()).unwrap();
    // rho2 20% up from its neighbour: the same fixed point to the tolerance, in fewer passes.
    let (p, q) = (at(1e3, 0.5), at(1.2e3, 0.5));
    let cold = evaluate(&q, active, nonlinear, &s).unwrap();
    let warm = evaluate_from(&q, active, nonlinear, &s, Some(&from(&p))).unwrap();
    assert!(warm.report.converged());
    agree(&warm, &cold, 1e-9, "");
    assert!(warm.report.iterations < cold.report.iterations);
    // Predicted from two and from four neighbours (rho2 in geometric progression): the
    // same again.
    let r = at(1.44e3, 0.5);
    let next = WarmStart::predicted(&[from(&p), from(&q)], &r).unwrap();
    let warm = evaluate_from(&r, active, nonlinear, &s, Some(&next)).unwrap();
    let cold = evaluate(&r, active, nonlinear, &s).unwrap();
    assert!((warm.metrics.j - cold.metrics.j).abs() <= 1e-9 * cold.metrics.j);
    let rho2 = |k: i32| 1e3 * 1.2f64.powi(k);
    let history: Vec<WarmStart> = (0..4).map(|k| from(&at(rho2(k), 0.5))).collect();
    let t = at(rho2(4), 0.5);
    let next = WarmStart::predicted(&history, &t).unwrap();
    let warm = evaluate_from(&t, active, nonlinear, &s, Some(&next)).unwrap();
    let cold = evaluate(&t, active, nonlinear, &s).unwrap();
    assert!(warm.report.converged());
    assert!((warm.metrics.j - cold.metrics.j).abs() <= 1e-9 * cold.metrics.j);
    assert!(warm.report.iterations < cold.report.iterations);
    // Starts that are ignored, so that the result is the cold start's bit for bit: a design
    // more than NEAR away, another control, and a Bouc-Wen element that is not dissipative.
    let far = at(1e3 * (1.0 + 2.0 * NEAR), 0.5);
    let ignored = [
        (far, active, from(&p)),
        (q, Control::Passive, from(&p)),
        (at(1.2e3, 100.0), active, from(&at(1e3, 100.0))),
    ];
    for (point, control, start) in ignored {
        let warm = evaluate_from(&point, control, nonlinear, &s, Some(&start)).unwrap();
        let cold = evaluate(&point, control, nonlinear, &s).unwrap();
        assert_eq!(bits(&warm), bits(&cold));
    }
}

/// The first points of the throughput study's rows of rho2 (rho3 over four decades in 25
/// geometric steps, 32% apart: farther than `NEAR`): a start extrapolated from four of
/// them or more (within `NEAR_PREDICTED`) is taken and reaches the cold start's fixed
/// point in fewer passes; one from fewer of them is ignored.
#[test]
fn a_start_predicted_from_four_designs_a_coarse_step_apart_is_taken_and_agrees() {
    let s = Settings::default();
    let (active, nonlinear) = (Control::Active, ModelKind::Nonlinear);
    let at = |k: i32| {
        let mut p = Params::default();
        p.road.velocity = 20.0;
        p.weights.rho2 = 10.0;
        p.weights.rho3 = 1e2 * 1e4f64.powf(f64::from(k) / 24.0);
        p
    };
    let step = 1.0 - at(0).weights.rho3 / at(1).weights.rho3;
    assert!(NEAR < step && step <= NEAR_PREDICTED, "{step}");
    let fixed = |k: i32| WarmStart::of(&evaluate(&at(k), active, nonlinear, &s).unwrap()).unwrap();
    let history: Vec<WarmStart> = (9..14).map(fixed).collect();
    let next = at(14);
    let cold = evaluate(&next, active, nonlinear, &s).unwrap();
    for k in [4, 5] {
        let start = WarmStart::predicted(&history[5 - k..], &next).unwrap();
        let warm = evaluate_from(&next, active, nonlinear, &s, Some(&start)).unwrap();
        assert!(warm.report.converged());
        agree(&warm, &cold, 3e-10, &format!("from {k} designs, "));
        assert!(
            warm.report.iterations < cold.report.iterations,
            "from {k} designs: {} passes, cold {}",
            warm.report.iterations,
            cold.report.iterations
        );
    }
    for k in [1, 2, 3] {
        let start = WarmStart::predicted(&history[5 - k..], &next).unwrap();
        let warm = evaluate_from(&next, active, nonlinear, &s, Some(&start)).unwrap();
        assert_eq!(bits(&warm), bits(&cold), "from {k} designs");
    }
}

/// Along a block of the throughput study's sweep (rho2 over four decades in 40 geometric
/// steps, rho3 = 1e4, 20 m/s), each point continued from the ones before it (predicted
/// coefficients and Riccati solution, and the acceleration seeded with the last point's
/// secants) reaches the cold start's fixed point to the iteration's tolerance (two starts
/// agree to about twice it), in 2.6 passes a point where the cold start takes five: the
/// seeded first step brings most points down to two passes (without it: 3.0 a point).
#[test]
fn a_sweep_continued_point_by_point_agrees_with_its_cold_starts_in_fewer_passes() {
    let s = Settings::default();
    let (active, nonlinear) = (Control::Active, ModelKind::Nonlinear);
    let mut history: Vec<WarmStart> = Vec::new();
    let (mut warm_passes, mut cold_passes) = (0, 0);
    for k in 0..40 {
        let mut p = Params::default();
        p.road.velocity = 20.0;
        p.weights.rho3 = 1e4;
        p.weights.rho2 = 10.0 * 1e4f64.powf(f64::from(k) / 39.0);
        let start = WarmStart::predicted(&history, &p);
        let warm = evaluate_from(&p, active, nonlinear, &s, start.as_ref()).unwrap();
        let cold = evaluate(&p, active, nonlinear, &s).unwrap();
        assert!(warm.report.converged() && cold.report.converged());
        agree(&warm, &cold, 3e-10, &format!("point {k}, "));
        warm_passes += warm.report.iterations;
        cold_passes += cold.report.iterations;
        if history.len() == 8 {
            history.remove(0);
        }
        history.push(WarmStart::of(&warm).unwrap());
    }
    let mean = warm_passes as f64 / 40.0;
    assert!(
        mean <= 2.75,
        "{mean} passes a point continued, {cold_passes} cold"
    );
    assert!(cold_passes >= 4 * 40, "{cold_passes}");
}
