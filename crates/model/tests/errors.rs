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
    // The weights are out of scale (control is cheap against them), which is the reason
    // given; the failed solve it explains travels with it, naming its stage.
    let mut p = Params::default();
    p.set("weights.rho3", 1e300).unwrap();
    let res = run(&p, Control::Active, &Settings::default());
    let Err(ModelError::OutOfScale {
        key: "weights.rho3",
        failed: Some(failed),
        ..
    }) = &res
    else {
        panic!("expected OutOfScale naming weights.rho3, got {res:?}");
    };
    assert!(
        matches!(&**failed, ModelError::Solver { stage, iteration: 1, .. } if stage.contains("Riccati")),
        "{failed:?}"
    );
    let message = res.unwrap_err().to_string();
    assert!(
        message.contains("`weights.rho3`") && message.contains("Riccati"),
        "{message}"
    );
}

#[test]
fn coefficients_that_leave_the_numbers_are_divergence() {
    // c1 = 1e308 on a road of 100 m RMS: c_eq = 2 sqrt(2/pi) c1 sigma_q' overflows at the
    // start. The message names the parameter that sets c_eq.
    let mut p = Params::default();
    p.set("vehicle.quadratic_damping", 1e308).unwrap();
    p.set("road.variance", 1e4).unwrap();
    let res = run(&p, Control::Passive, &Settings::default());
    assert!(
        matches!(res, Err(ModelError::Diverged { iteration: 0, what: "c_eq", value }) if !value.is_finite()),
        "{res:?}"
    );
    assert!(
        res.unwrap_err()
            .to_string()
            .contains("vehicle.quadratic_damping"),
        "names the parameter"
    );
}
