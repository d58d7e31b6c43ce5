//! Every evaluation returns: within its iteration limit whatever the tolerance, and within
//! a time bound for any finite parameters, however extreme (random magnitudes from 1e-300
//! to 1e300 for every key, in all four cases); an `Ok` is finite throughout, and an input
//! whose scale double precision cannot resolve is refused with a message that names the
//! parameter (the cases of issue 9, each a named regression test).

use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use ridelab_model::{evaluate, Control, Evaluation, ModelError, ModelKind, Params, Settings};

const CASES: [(Control, ModelKind); 4] = [
    (Control::Active, ModelKind::Nonlinear),
    (Control::Passive, ModelKind::Nonlinear),
    (Control::Active, ModelKind::Linear),
    (Control::Passive, ModelKind::Linear),
];

/// `evaluate` on its own thread, waiting at most `seconds`: an evaluation that does not
/// return in time (or panics) fails the test instead of hanging it.
fn bounded(
    p: Params,
    control: Control,
    model: ModelKind,
    settings: Settings,
    seconds: u64,
) -> Result<Result<Evaluation, ModelError>, String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(evaluate(&p, control, model, &settings));
    });
    match rx.recv_timeout(Duration::from_secs(seconds)) {
        Ok(res) => Ok(res),
        Err(RecvTimeoutError::Timeout) => Err(format!(
            "{control:?} {model:?} did not return within {seconds} s: {p:?}"
        )),
        Err(RecvTimeoutError::Disconnected) => {
            Err(format!("{control:?} {model:?} panicked: {p:?}"))
        }
    }
}

#[test]
fn the_iteration_limit_holds_for_any_tolerance() {
    // A tolerance above the change at which the Riccati equation is solved exactly (1e-7)
    // used to be met by inexact passes only, each asking for a confirming pass that was
    // inexact again: `ridelab eval --tolerance 1e-3` never returned.
    for tolerance in [0.5, 1e-2, 1e-3, 1e-5, 1e-8, 1e-10] {
        for max_iterations in [1, 2, 3, 200] {
            for (control, model) in CASES {
                let settings = Settings {
                    tolerance,
                    max_iterations,
                    ..Settings::default()
                };
                let e = bounded(Params::default(), control, model, settings, 10)
                    .unwrap()
                    .expect("the paper's point evaluates");
                let tag = format!("{control:?} {model:?} tol {tolerance} max {max_iterations}");
                assert!(
                    e.report.iterations <= max_iterations,
                    "{tag}: {:?}",
                    e.report
                );
                if e.report.converged() {
                    assert!(e.report.last_change() <= tolerance, "{tag}: {:?}", e.report);
                }
            }
        }
    }
    // With room for the confirming pass, a loose tolerance converges, close to the tight
    // fixed point (docs/model.md section 11: rms acceleration 0.14273).
    let settings = Settings {
        tolerance: 1e-3,
        ..Settings::default()
    };
    let e = bounded(
        Params::default(),
        Control::Active,
        ModelKind::Nonlinear,
        settings,
        10,
    )
    .unwrap()
    .expect("evaluates");
    assert!(e.report.converged(), "{:?}", e.report);
    assert!(e.report.iterations <= 5, "{:?}", e.report);
    assert!((e.metrics.rms_acceleration() - 0.14273).abs() <= 1e-3 * 0.14273);
}

/// Every number an `Ok` carries is finite.
fn assert_finite(e: &Evaluation, tag: &str) {
    let m = &e.metrics;
    let mut numbers = vec![m.j1, m.j2, m.j3, m.j4, m.j];
    numbers.extend(e.gain);
    numbers.extend(e.covariance.iter());
    numbers.extend(e.riccati.iter().flat_map(|s| s.iter().copied()));
    numbers.extend([e.equivalent.c_eq, e.equivalent.c_h, e.equivalent.k_h]);
    numbers.extend(e.system.f.iter().chain(e.system.a.iter()));
    numbers.extend(e.report.history.iter());
    numbers.extend(e.named_values().iter().filter_map(|(_, v)| *v));
    assert!(
        numbers.iter().all(|v| v.is_finite()),
        "{tag}: an Ok with a non-finite number: {e:?}"
    );
}

mod random {
    use super::*;
    use proptest::prelude::*;
    use ridelab_model::KEYS;

    /// The clamp that keeps a drawn value of `key` in the range its own check admits: the
    /// share alpha in [0, 1], the exponent n >= 1 (values outside are refused by the
    /// parameters' checks, a path the other tests cover; negative values of the other keys
    /// are drawn now and then and take it).
    fn clamp(key: &'static str, v: f64) -> f64 {
        match key {
            "hysteresis.alpha" => v.min(1.0),
            "hysteresis.n" => v.max(1.0),
            _ => v,
        }
    }

    /// An extreme value of `key`: a magnitude from 1e-300 to 1e300, zero, or a negative one.
    fn extreme(key: &'static str) -> impl Strategy<Value = f64> {
        let (lo, hi) = match key {
            "hysteresis.alpha" => (-300.0, 0.0),
            "hysteresis.n" => (0.0, 300.0),
            _ => (-300.0, 300.0),
        };
        prop_oneof![
            8 => (lo..hi).prop_map(move |e| clamp(key, 10f64.powf(e))),
            1 => Just(clamp(key, 0.0)),
            1 => (0.0..300.0f64).prop_map(move |e| clamp(key, -(10f64.powf(e)))),
        ]
    }

    /// The paper's value of `key` or one within a factor of 10 of it.
    fn normal(key: &'static str) -> impl Strategy<Value = f64> {
        let paper = Params::default().get(key).expect("a key");
        prop_oneof![
            2 => Just(paper),
            3 => (-1.0..1.0f64).prop_map(move |e| clamp(key, paper * 10f64.powf(e))),
        ]
    }

    /// The paper's value of `key` times up to 1e4 either way: inside the validated scales
    /// and across their edges, where the solvers work hardest.
    fn wide(key: &'static str) -> impl Strategy<Value = f64> {
        let paper = Params::default().get(key).expect("a key");
        (-4.0..4.0f64).prop_map(move |e| clamp(key, paper * 10f64.powf(e)))
    }

    /// Either every key normal or extreme at random (most such points are refused before
    /// any solve), or normal values but for up to three extreme keys, or every key within
    /// four decades of the paper's value, which take the solvers to their limits.
    fn params() -> impl Strategy<Value = Params> {
        let wide = || KEYS.iter().map(|&k| wide(k)).collect::<Vec<_>>();
        let normal = || KEYS.iter().map(|&k| normal(k)).collect::<Vec<_>>();
        let extreme = || KEYS.iter().map(|&k| extreme(k)).collect::<Vec<_>>();
        let which = proptest::collection::vec(any::<bool>(), KEYS.len());
        let few = proptest::collection::vec(0..KEYS.len(), 0..=3);
        prop_oneof![
            1 => (normal(), extreme(), which).prop_map(|(n, e, which)| {
                let values: Vec<f64> =
                    (0..KEYS.len()).map(|i| if which[i] { e[i] } else { n[i] }).collect();
                build(&values)
            }),
            1 => (normal(), extreme(), few).prop_map(|(mut values, e, few)| {
                for i in few {
                    values[i] = e[i];
                }
                build(&values)
            }),
            1 => wide().prop_map(|values| build(&values)),
        ]
    }

    fn build(values: &[f64]) -> Params {
        let mut p = Params::default();
        for (key, &v) in KEYS.iter().zip(values) {
            // Out-of-range values are set on the struct: `evaluate` validates them.
            if p.set(key, v).is_err() {
                set_unchecked(&mut p, key, v);
            }
        }
        p
    }

    fn set_unchecked(p: &mut Params, key: &str, v: f64) {
        match key {
            "vehicle.sprung_mass" => p.vehicle.sprung_mass = v,
            "vehicle.unsprung_mass" => p.vehicle.unsprung_mass = v,
            "vehicle.stiffness" => p.vehicle.stiffness = v,
            "vehicle.damping" => p.vehicle.damping = v,
            "vehicle.quadratic_damping" => p.vehicle.quadratic_damping = v,
            "vehicle.tyre_stiffness" => p.vehicle.tyre_stiffness = v,
            "hysteresis.alpha" => p.hysteresis.alpha = v,
            "hysteresis.gamma" => p.hysteresis.gamma = v,
            "hysteresis.eta" => p.hysteresis.eta = v,
            "hysteresis.A" => p.hysteresis.amplitude = v,
            "hysteresis.n" => p.hysteresis.exponent = v,
            "road.roughness" => p.road.roughness = v,
            "road.variance" => p.road.variance = v,
            "road.velocity" => p.road.velocity = v,
            "weights.rho1" => p.weights.rho1 = v,
            "weights.rho2" => p.weights.rho2 = v,
            "weights.rho3" => p.weights.rho3 = v,
            "weights.rho4" => p.weights.rho4 = v,
            _ => unreachable!("{key} is not a key"),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        #[test]
        fn finite_parameters_return_in_time_and_finite(p in params()) {
            for (control, model) in CASES {
                let res = match bounded(p, control, model, Settings::default(), 10) {
                    Ok(res) => res,
                    Err(hung_or_panicked) => return Err(TestCaseError::fail(hung_or_panicked)),
                };
                let tag = format!("{control:?} {model:?} {p:?}");
                match res {
                    Ok(e) => assert_finite(&e, &tag),
                    Err(err) => {
                        let message = err.to_string();
                        prop_assert!(!message.contains("NaN"), "{tag}: {message}");
                    }
                }
            }
        }
    }
}

/// `evaluate` in all four cases, each within 10 s.
fn four(p: &Params) -> Vec<(Control, ModelKind, Result<Evaluation, ModelError>)> {
    CASES
        .iter()
        .map(|&(control, model)| {
            let res = bounded(*p, control, model, Settings::default(), 10).unwrap();
            (control, model, res)
        })
        .collect()
}

/// Every case is refused as `OutOfScale` naming `key` with `value`, and says so.
fn refused_naming(p: &Params, key: &str, value: f64) {
    for (control, model, res) in four(p) {
        let tag = format!("{control:?} {model:?}");
        match &res {
            Err(
                err @ ModelError::OutOfScale {
                    key: k, value: v, ..
                },
            ) => {
                assert_eq!((*k, *v), (key, value), "{tag}: {err}");
                let message = err.to_string();
                assert!(message.contains(&format!("`{key}`")), "{tag}: {message}");
                assert!(message.contains("expected within"), "{tag}: {message}");
            }
            other => panic!("{tag}: expected OutOfScale naming {key}, got {other:?}"),
        }
    }
}

fn with(key: &str, value: f64) -> Params {
    let mut p = Params::default();
    p.set(key, value).expect("a valid value");
    p
}

#[test]
fn velocity_1e155_is_refused_naming_the_velocity() {
    // `ridelab eval --velocity 1e155` spun for ever in the Riccati solver's diagnosis.
    refused_naming(&with("road.velocity", 1e155), "road.velocity", 1e155);
}

#[test]
fn roughness_1e200_is_refused_naming_the_roughness() {
    refused_naming(&with("road.roughness", 1e200), "road.roughness", 1e200);
}

#[test]
fn sprung_mass_1e308_is_refused_naming_the_mass() {
    // Was "the Schur decomposition of an 6x6 matrix did not converge" or "A is not stable".
    refused_naming(
        &with("vehicle.sprung_mass", 1e308),
        "vehicle.sprung_mass",
        1e308,
    );
    // A light body: m / M = 1e303.
    refused_naming(
        &with("vehicle.sprung_mass", 1e-300),
        "vehicle.sprung_mass",
        1e-300,
    );
}

#[test]
fn stiffness_1e_300_is_refused_naming_the_stiffness() {
    refused_naming(
        &with("vehicle.stiffness", 1e-300),
        "vehicle.stiffness",
        1e-300,
    );
}

#[test]
fn velocity_1e_15_is_refused_naming_the_velocity() {
    // Blamed the hysteresis parameters ("k_h <= 0 ... set by hysteresis.gamma, ...").
    refused_naming(&with("road.velocity", 1e-15), "road.velocity", 1e-15);
}

#[test]
fn exponent_1000_is_refused_naming_the_exponent() {
    // Gave "equivalent linearization diverged at iteration 0: c_h = NaN". The linear model
    // has no Bouc-Wen element, and n does not matter to it.
    let p = with("hysteresis.n", 1000.0);
    for (control, model, res) in four(&p) {
        let tag = format!("{control:?} {model:?}");
        match (model, &res) {
            (ModelKind::Nonlinear, Err(err @ ModelError::OutOfScale { key, value, .. })) => {
                assert_eq!((*key, *value), ("hysteresis.n", 1000.0), "{tag}: {err}");
                assert!(err.to_string().contains("`hysteresis.n`"), "{tag}: {err}");
            }
            (ModelKind::Linear, Ok(e)) => {
                assert!(e.report.converged(), "{tag}: {:?}", e.report);
                assert_finite(e, &tag);
                let reference = evaluate(&Params::default(), control, model, &Settings::default())
                    .expect("the paper's point");
                assert_eq!(e.metrics, reference.metrics, "{tag}");
            }
            _ => panic!("{tag}: {res:?}"),
        }
    }
    // n = 20 is inside the quadrature's validated range, but at the paper's amplitudes
    // (sigma_z = 6 mm) sigma_z^19 makes k_h = 1e-34 1/s: refused when the pass fails, by
    // the hysteretic rate, still naming n.
    let p = with("hysteresis.n", 20.0);
    for (control, model, res) in four(&p) {
        let tag = format!("{control:?} {model:?}");
        match (model, &res) {
            (ModelKind::Nonlinear, Err(ModelError::OutOfScale { key, quantity, .. })) => {
                assert_eq!(*key, "hysteresis.n", "{tag}");
                assert!(quantity.contains("k_h"), "{tag}: {quantity}");
            }
            (ModelKind::Linear, Ok(e)) => assert!(e.report.converged(), "{tag}"),
            _ => panic!("{tag}: {res:?}"),
        }
    }
}

#[test]
fn a_zero_ride_weight_beside_an_overflowing_damper_gives_no_nan() {
    // Found by the property test: rho1 = 0 and c1 = 1.15e264 (c_eq = 1.5e263) made
    // 0 * (f f')  = 0 * inf = NaN in the Riccati weights ("Q[(1, 1)] = NaN"). Now the point is
    // refused for its damping, and nothing in the message is NaN.
    let mut p = with("vehicle.quadratic_damping", 1.151_169_718_837_729_2e264);
    p.set("weights.rho1", 0.0).expect("valid");
    let res = bounded(
        p,
        Control::Active,
        ModelKind::Nonlinear,
        Settings::default(),
        10,
    )
    .unwrap();
    let Err(err @ ModelError::OutOfScale { key, .. }) = &res else {
        panic!("expected OutOfScale, got {res:?}");
    };
    assert_eq!(*key, "vehicle.quadratic_damping");
    assert!(!err.to_string().contains("NaN"), "{err}");
}

#[test]
fn the_ranges_admit_their_edges() {
    // From the paper's point, one parameter at a time just inside each validated range
    // (ridelab_model::scale): every case evaluates, so the ranges refuse nothing the
    // solvers handle along these lines. The bounds of each group in the parameter:
    // m / M = 1e-6 and 1e2, kt / k = 1e-2 and 1e6, c / (2 sqrt(k M)) = 1e-8 and 1e3,
    // a V / sqrt(k / M) = 1e-6 and 1e6.
    let omega = (36e3_f64 / 1000.0).sqrt();
    let zeta_c = 2.0 * (36e3_f64 * 1000.0).sqrt();
    let edges = [
        ("vehicle.unsprung_mass", 1.001e-3),
        ("vehicle.unsprung_mass", 0.999e5),
        ("vehicle.tyre_stiffness", 1.001 * 360.0),
        ("vehicle.tyre_stiffness", 0.999 * 3.6e10),
        ("vehicle.damping", 1.001e-8 * zeta_c),
        ("vehicle.damping", 0.999e3 * zeta_c),
        ("road.velocity", 1.001e-6 * omega / 0.15),
        ("road.velocity", 0.999e6 * omega / 0.15),
    ];
    for (key, value) in edges {
        for (control, model, res) in four(&with(key, value)) {
            match res {
                Ok(e) => assert_finite(&e, key),
                Err(err) => panic!("{key} = {value:e}, {control:?} {model:?}: {err}"),
            }
        }
    }
    // The linear model is proportional to the road variance: its range is the numbers'.
    for value in [1.001e-100, 0.999e100] {
        for control in [Control::Active, Control::Passive] {
            let e = evaluate(
                &with("road.variance", value),
                control,
                ModelKind::Linear,
                &Settings::default(),
            )
            .expect("evaluates");
            let reference = evaluate(
                &Params::default(),
                control,
                ModelKind::Linear,
                &Settings::default(),
            )
            .expect("evaluates");
            let scaled = reference.metrics.j2 * value / 9e-6;
            assert!(
                (e.metrics.j2 - scaled).abs() <= 1e-9 * scaled,
                "{control:?} sigma^2 = {value:e}: J2 {} vs {scaled}",
                e.metrics.j2
            );
        }
    }
}

#[test]
fn a_quadratic_damper_of_1e233_at_gamma_0_is_refused_without_a_nan() {
    // Found by the property test: with gamma = 0 (z = -c_h q eliminated), weights that
    // overflowed to inf became NaN in the projection onto five states, and the message
    // quoted the solver's "Q = NaN".
    let mut p = with("hysteresis.gamma", 0.0);
    p.set("vehicle.quadratic_damping", 1.169_385_981_675_297_5e233)
        .expect("a valid value");
    for (control, model, res) in four(&p) {
        let tag = format!("{control:?} {model:?}");
        if let Err(err) = &res {
            let message = err.to_string();
            assert!(!message.contains("NaN"), "{tag}: {message}");
            assert!(
                matches!(err, ModelError::OutOfScale { key, .. } if *key == "vehicle.quadratic_damping"),
                "{tag}: {message}"
            );
        }
    }
}
