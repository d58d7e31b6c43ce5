//! Points whose equivalent-linear system is unstable are refused with the coefficients and
//! the parameters that make them so, and the instability is real.

use ridelab_model::{
    evaluate, Control, Equivalent, ModelError, ModelKind, Params, Settings, System,
};

#[test]
fn eta_far_above_gamma_is_an_unstable_system_named_as_such() {
    let mut p = Params::default();
    p.set("hysteresis.alpha", 0.05).unwrap();
    p.set("hysteresis.gamma", 0.5).unwrap();
    p.set("hysteresis.eta", 1e4).unwrap();
    let err = evaluate(
        &p,
        Control::Passive,
        ModelKind::Nonlinear,
        &Settings::default(),
    )
    .unwrap_err();
    let ModelError::Unstable {
        c_eq,
        c_h,
        k_h,
        hint,
        ..
    } = &err
    else {
        panic!("expected Unstable, got {err:?}");
    };
    assert!(
        hint.contains("hysteresis.eta") && hint.contains("hysteresis.gamma"),
        "{hint}"
    );
    assert!(err.to_string().contains("unstable"), "{err}");
    // Independently: the state matrix with these coefficients has an eigenvalue in the
    // right half-plane (nalgebra's own eigenvalues, not ridelab's Schur).
    let sys = System::new(
        &p,
        &Equivalent {
            c_eq: *c_eq,
            c_h: *c_h,
            k_h: *k_h,
        },
    );
    let eig = sys.f.complex_eigenvalues();
    assert!(eig.iter().any(|l| l.re >= 0.0), "{eig:?}");
}
