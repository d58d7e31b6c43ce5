//! The model's errors, each provoked through `evaluate` and matched by variant.

use ridelab_model::{evaluate, Control, ModelError, ModelKind, Params, Settings};

fn run(p: &Params, control: Control, settings: &Settings) -> Result<(), ModelError> {
    evaluate(p, control, ModelKind::Nonlinear, settings).map(|_| ())
}

#[test]
fn unknown_keys_and_values_out_of_range() {
    let mut p = Params::default();
    assert!(
        matches!(p.set("vehicle.mass", 1.0), Err(ModelError::UnknownKey { key }) if key == "vehicle.mass")
    );
    assert!(matches!(
        p.set("hysteresis.alpha", 1.5),
        Err(ModelError::InvalidParameter { key: "hysteresis.alpha", value, .. }) if value == 1.5
    ));
    assert!(matches!(
        p.set("vehicle.sprung_mass", f64::NAN),
        Err(ModelError::InvalidParameter {
            key: "vehicle.sprung_mass",
            ..
        })
    ));
    // A struct built by hand is validated by evaluate.
    p.hysteresis.exponent = 0.5;
    assert!(matches!(
        run(&p, Control::Passive, &Settings::default()),
        Err(ModelError::InvalidParameter {
            key: "hysteresis.n",
            ..
        })
    ));
}

#[test]
fn active_control_needs_a_control_weight() {
    let mut p = Params::default();
    p.weights.rho1 = 0.0;
    p.weights.rho4 = 0.0;
    assert!(matches!(
        run(&p, Control::Active, &Settings::default()),
        Err(ModelError::InvalidParameter {
            key: "weights.rho4",
            ..
        })
    ));
    // Passive control does not need one.
    assert!(run(&p, Control::Passive, &Settings::default()).is_ok());
}

#[test]
fn invalid_settings() {
    let p = Params::default();
    for (settings, name) in [
        (
            Settings {
                tolerance: 0.0,
                ..Settings::default()
            },
            "tolerance",
        ),
        (
            Settings {
                tolerance: f64::NAN,
                ..Settings::default()
            },
            "tolerance",
        ),
        (
            Settings {
                max_iterations: 0,
                ..Settings::default()
            },
            "max_iterations",
        ),
        (
            Settings {
                relaxation: 1.5,
                ..Settings::default()
            },
            "relaxation",
        ),
    ] {
        let res = run(&p, Control::Active, &settings);
        assert!(
            matches!(res, Err(ModelError::InvalidSetting { name: n, .. }) if n == name),
            "{res:?}"
        );
    }
}

#[test]
fn a_failed_solve_names_its_stage() {
    // A road-holding weight of 1e300: the Riccati equation's data overflow its residual.
    let mut p = Params::default();
    p.set("weights.rho3", 1e300).unwrap();
    let res = run(&p, Control::Active, &Settings::default());
    assert!(
        matches!(res, Err(ModelError::Solver { stage, iteration: 1, .. }) if stage.contains("Riccati")),
        "{res:?}"
    );
}

#[test]
fn coefficients_that_leave_the_numbers_are_divergence() {
    // n = 1e6 is a valid exponent, but its Bouc-Wen moments overflow at the start.
    let mut p = Params::default();
    p.set("hysteresis.n", 1e6).unwrap();
    let res = run(&p, Control::Passive, &Settings::default());
    assert!(
        matches!(res, Err(ModelError::Diverged { iteration: 0, value, .. }) if !value.is_finite()),
        "{res:?}"
    );
}
