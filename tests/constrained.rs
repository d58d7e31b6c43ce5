//! End-to-end tests of `ridelab eval --control constrained`: the JSON contract, agreement
//! with the LQR design whose own variances are the limits (`eval --json` of that design is
//! the independent side), and bad input.

use std::process::Command;

use serde_json::Value;

fn ridelab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ridelab"))
        .arg("eval")
        .args(args)
        .output()
        .expect("ridelab runs")
}

fn json(args: &[&str]) -> Value {
    let out = ridelab(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key}: {v}"))
}

#[test]
fn limits_at_an_lqr_designs_own_rms_values_give_back_its_weights() {
    let lqr = json(&[
        "--json",
        "--set",
        "weights.rho2=2000",
        "--set",
        "weights.rho3=20000",
    ]);
    let (stroke, tyre) = (f(&lqr, "rms_stroke"), f(&lqr, "rms_tyre_deflection"));
    let limit_stroke = format!("rms_stroke={stroke:e}");
    let limit_tyre = format!("rms_tyre_deflection={tyre:e}");
    let c = json(&[
        "--json",
        "--control",
        "constrained",
        "--limit",
        &limit_stroke,
        "--limit",
        &limit_tyre,
    ]);
    // Every key of `eval --json` is there.
    for key in lqr.as_object().unwrap().keys() {
        assert!(c.get(key).is_some(), "missing {key}");
    }
    assert_eq!(c["control"], "constrained");
    let m = &c["multipliers"];
    assert!((f(m, "rho2") / 2000.0 - 1.0).abs() <= 1e-4, "{m}");
    assert!((f(m, "rho3") / 20000.0 - 1.0).abs() <= 1e-4, "{m}");
    assert!(m.get("rho_u").is_none(), "no force limit, no rho_u: {m}");
    for (name, value) in [("rms_stroke", stroke), ("rms_tyre_deflection", tyre)] {
        let l = &c["limits"][name];
        assert_eq!(f(l, "value"), value);
        assert!((f(l, "achieved") / value - 1.0).abs() <= 1e-8, "{l}");
        assert_eq!(l["active"], true);
    }
    // The objective is the LQR design's rho1 J1 + rho4 J4 (paper weights rho1 = 1, rho4 = 1e-6).
    let objective = f(&lqr, "J1") + 1e-6 * f(&lqr, "J4");
    assert!((f(&c, "objective") / objective - 1.0).abs() <= 1e-6);
    assert!((f(&c, "rms_acceleration") / f(&lqr, "rms_acceleration") - 1.0).abs() <= 1e-6);
}

#[test]
fn bad_input_and_infeasible_limits_exit_non_zero_with_one_line() {
    for (args, needle) in [
        (
            vec!["--limit", "rms_stroke=0.0025"],
            "needs `--control constrained`",
        ),
        (vec!["--control", "constrained"], "at least one `--limit"),
        (
            vec!["--control", "constrained", "--limit", "rms_speed=1"],
            "rms_speed",
        ),
        (
            vec!["--control", "constrained", "--limit", "rms_stroke=0"],
            "rms_stroke",
        ),
        (
            vec!["--control", "constrained", "--limit", "rms_stroke"],
            "METRIC=VALUE",
        ),
        (
            vec![
                "--control",
                "constrained",
                "--limit",
                "rms_tyre_deflection=1e-6",
            ],
            "infeasible",
        ),
    ] {
        let out = ridelab(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            out.stdout.is_empty(),
            "{args:?}: nothing printed as a result"
        );
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn dual_and_sdp_agree() {
    let run = |method: &str| {
        json(&[
            "--json",
            "--control",
            "constrained",
            "--limit",
            "rms_stroke=0.0025",
            "--limit",
            "rms_tyre_deflection=0.0013",
            "--limit",
            "rms_control_force=70",
            "--method",
            method,
        ])
    };
    let (d, p) = (run("dual"), run("sdp"));
    assert_eq!(d["method"], "dual");
    assert_eq!(p["method"], "sdp");
    assert!((f(&d, "objective") / f(&p, "objective") - 1.0).abs() <= 1e-6);
    for q in ["rms_stroke", "rms_tyre_deflection", "rms_control_force"] {
        let (a, b) = (f(&d, q), f(&p, q));
        assert!((a / b - 1.0).abs() <= 1e-6, "{q}: {a} vs {b}");
    }
    // The multipliers on the scale of the problem (objective over limit squared).
    let scale = f(&d, "objective") / (0.0025 * 0.0025);
    let (a, b) = (f(&d["multipliers"], "rho2"), f(&p["multipliers"], "rho2"));
    assert!((a - b).abs() <= 1e-4 * a.max(scale), "rho2: {a} vs {b}");
}

#[test]
fn no_lqr_design_rides_better_than_the_constrained_optimum_at_its_own_limits() {
    // Every LQR design is a feasible controller for limits at its own RMS stroke and tyre
    // deflection, so the least RMS acceleration under those limits (rho4 = 0) is at most
    // its own.
    for (rho2, rho3, rho4) in [(1e2, 1e3, 1e-6), (3e3, 3e4, 1e-6), (1e4, 1e5, 1e-7)] {
        let lqr = json(&[
            "--json",
            "--set",
            &format!("weights.rho2={rho2}"),
            "--set",
            &format!("weights.rho3={rho3}"),
            "--set",
            &format!("weights.rho4={rho4}"),
        ]);
        let best = json(&[
            "--json",
            "--control",
            "constrained",
            "--set",
            "weights.rho4=0",
            "--limit",
            &format!("rms_stroke={:e}", f(&lqr, "rms_stroke")),
            "--limit",
            &format!("rms_tyre_deflection={:e}", f(&lqr, "rms_tyre_deflection")),
        ]);
        assert!(
            f(&best, "rms_acceleration") <= f(&lqr, "rms_acceleration") * (1.0 + 1e-9),
            "rho2 {rho2}, rho3 {rho3}: {} > {}",
            f(&best, "rms_acceleration"),
            f(&lqr, "rms_acceleration")
        );
    }
}
