//! End-to-end tests of `ridelab eval`: the JSON contract, bad input and exit codes.

mod common;

use std::process::Command;

use common::json;

fn ridelab(args: &[&str]) -> std::process::Output {
    common::ridelab(args, None)
}

#[test]
fn json_has_the_contract_keys_and_the_reference_values() {
    let v = json(&["eval", "--json"]);
    for key in [
        "velocity",
        "control",
        "model",
        "rms_acceleration",
        "rms_stroke",
        "rms_tyre_deflection",
        "rms_control_force",
        "J1",
        "J2",
        "J3",
        "J4",
        "J",
        "gain",
        "equivalent",
        "iterations",
        "converged",
        "covariance",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["control"], "active");
    assert_eq!(v["model"], "nonlinear");
    assert_eq!(v["velocity"], 20.0);
    assert_eq!(v["converged"], true);
    // The deciding pass's solves: converged, at rounding level.
    assert_eq!(v["solver"]["status"], "converged");
    let residual = v["solver"]["residual"].as_f64().expect("number");
    assert!((0.0..1e-12).contains(&residual), "{residual}");
    // docs/model.md section 11, active non-linear.
    let acc = v["rms_acceleration"].as_f64().expect("number");
    assert!((acc - 0.14273).abs() < 5e-6, "{acc}");
    let gain = v["gain"].as_array().expect("gain array");
    assert_eq!(gain.len(), 6);
    assert!((gain[4].as_f64().expect("number") + 16082.3).abs() < 0.05);
    let cov = v["covariance"].as_array().expect("covariance");
    assert_eq!(cov.len(), 6);
    assert!(cov.iter().all(|r| r.as_array().map(Vec::len) == Some(6)));
    for k in ["c_eq", "c_h", "k_h"] {
        assert!(v["equivalent"][k].is_number(), "equivalent.{k}");
    }
}

#[test]
fn velocity_set_and_cases_are_applied() {
    let a = json(&[
        "eval",
        "--json",
        "--velocity",
        "10",
        "--control",
        "passive",
        "--model",
        "linear",
    ]);
    let b = json(&[
        "eval",
        "--json",
        "--set",
        "road.velocity=10",
        "--control",
        "passive",
        "--model",
        "linear",
    ]);
    assert_eq!(a, b);
    assert_eq!(a["velocity"], 10.0);
    assert_eq!(a["rms_control_force"], 0.0);
    assert!(
        a["equivalent"]["k_h"].is_null(),
        "linear model has no hysteretic coefficients"
    );
    let heavier = json(&["eval", "--json", "--set", "vehicle.sprung_mass=1500"]);
    assert_ne!(
        heavier["rms_acceleration"],
        json(&["eval", "--json"])["rms_acceleration"]
    );
}

#[test]
fn bad_input_is_one_line_naming_key_value_and_expectation() {
    let cases: [(&[&str], &[&str]); 7] = [
        (
            &["eval", "--set", "vehicle.sprung_mass=-5"],
            &["vehicle.sprung_mass", "-5", "> 0"],
        ),
        (
            &["eval", "--set", "hysteresis.alpha=1.5"],
            &["hysteresis.alpha", "1.5", "[0, 1]"],
        ),
        (
            &["eval", "--set", "hysteresis.n=0.5"],
            &["hysteresis.n", "0.5", ">= 1"],
        ),
        (
            &["eval", "--set", "nope.key=1"],
            &["nope.key", "expected one of"],
        ),
        (
            &["eval", "--set", "road.velocity=fast"],
            &["road.velocity", "fast", "number"],
        ),
        (
            &["eval", "--set", "vehicle.damping"],
            &["vehicle.damping", "KEY=VALUE"],
        ),
        (
            &["eval", "--set", "weights.rho1=0", "--set", "weights.rho4=0"],
            &["weights.rho4", "0", "active control"],
        ),
    ];
    for (args, words) in cases {
        let out = ridelab(args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        for w in words {
            assert!(err.contains(w), "{args:?}: `{w}` not in {err}");
        }
    }
}

#[test]
fn passive_control_needs_no_control_weight() {
    let v = json(&[
        "eval",
        "--json",
        "--control",
        "passive",
        "--set",
        "weights.rho1=0",
        "--set",
        "weights.rho4=0",
    ]);
    assert_eq!(v["converged"], true);
}

#[test]
fn non_convergence_prints_the_result_and_exits_3() {
    let out = ridelab(&["eval", "--json", "--max-iterations", "2"]);
    assert_eq!(out.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON result");
    assert_eq!(v["converged"], false);
    assert_eq!(v["iterations"], 2);
    assert!(String::from_utf8_lossy(&out.stderr).contains("did not converge"));
    let bad = ridelab(&["eval", "--tolerance", "-1"]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tolerance"));
}

/// `ridelab` with `args`, killed (and the test failed) if it has not exited within
/// `seconds`.
fn ridelab_within(args: &[&str], seconds: u64) -> std::process::Output {
    use std::time::{Duration, Instant};
    let mut child = Command::new(env!("CARGO_BIN_EXE_ridelab"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("ridelab starts");
    let deadline = Instant::now() + Duration::from_secs(seconds);
    while child
        .try_wait()
        .expect("ridelab can be waited on")
        .is_none()
    {
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "`ridelab {}` did not exit within {seconds} s",
                args.join(" ")
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("ridelab's output")
}

#[test]
fn extreme_scales_are_refused_in_time_naming_the_parameter() {
    // `ridelab eval --velocity 1e155` never returned (issue 9).
    let cases: [(&[&str], &str, &str); 4] = [
        (&["eval", "--velocity", "1e155"], "road.velocity", "1e155"),
        (
            &[
                "eval",
                "--set",
                "road.roughness=1e200",
                "--control",
                "passive",
            ],
            "road.roughness",
            "1e200",
        ),
        (
            &[
                "eval",
                "--set",
                "vehicle.sprung_mass=1e308",
                "--model",
                "linear",
            ],
            "vehicle.sprung_mass",
            "1e308",
        ),
        (
            &["eval", "--set", "hysteresis.n=1000"],
            "hysteresis.n",
            "1000",
        ),
    ];
    for (args, key, value) in cases {
        let out = ridelab_within(args, 20);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        for w in [&format!("`{key}`"), value, "expected within"] {
            assert!(err.contains(w), "{args:?}: `{w}` not in {err}");
        }
    }
}

#[test]
fn a_loose_tolerance_converges_in_time() {
    // `ridelab eval --tolerance 1e-3` never returned: the confirming pass was inexact again.
    let out = ridelab_within(&["eval", "--json", "--tolerance", "1e-3"], 20);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON result");
    assert_eq!(v["converged"], true);
}

#[test]
fn an_iso_8608_class_sets_the_road_variance() {
    // The linear model's RMS values scale with sigma, and each class has 4 times the PSD
    // of the one before: class B doubles class A's RMS values exactly.
    let run = |class: &str| {
        json(&[
            "eval",
            "--json",
            "--model",
            "linear",
            "--control",
            "passive",
            "--road-class",
            class,
        ])
    };
    let (a, b) = (run("A"), run("b"));
    for key in [
        "rms_acceleration",
        "rms_stroke",
        "rms_tyre_deflection",
        "rms_weighted_acceleration",
    ] {
        let ratio = b[key].as_f64().unwrap() / a[key].as_f64().unwrap();
        assert!((ratio - 2.0).abs() < 1e-9, "{key}: {ratio}");
    }
    // Class A at the paper's roughness: sigma^2 = pi^2 16e-6 0.01 / 0.15 (docs/model.md).
    let paper = json(&[
        "eval",
        "--json",
        "--model",
        "linear",
        "--control",
        "passive",
    ]);
    let sigma2 = std::f64::consts::PI.powi(2) * 16e-6 * 0.01 / 0.15;
    let ratio = a["rms_stroke"].as_f64().unwrap() / paper["rms_stroke"].as_f64().unwrap();
    assert!((ratio - (sigma2 / 9e-6).sqrt()).abs() < 1e-9, "{ratio}");
    for (args, needle) in [
        (vec!["eval", "--road-class", "J"], "ISO 8608 class"),
        (
            vec!["eval", "--road-class", "C", "--set", "road.variance=1e-5"],
            "not both",
        ),
    ] {
        let out = ridelab(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// `--comfort iso2631` designs the frequency-shaped controller: its JSON says so and
/// carries the filter's gain, and its J is the weighted index it minimizes, below the
/// value of that index for the paper's LQR.
#[test]
fn comfort_iso2631_designs_the_frequency_shaped_controller() {
    let raw = json(&["eval", "--json"]);
    let shaped = json(&["eval", "--comfort", "iso2631", "--json"]);
    assert_eq!(raw["comfort"], "raw");
    assert_eq!(shaped["comfort"], "iso2631");
    assert!(raw.get("filter_gain").is_none());
    assert_eq!(shaped["filter_gain"].as_array().unwrap().len(), 8);
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
    // rho1 = 1, rho2 = 1e3, rho3 = 1e4, rho4 = 1e-6 (the defaults).
    let index = |v: &serde_json::Value| {
        f(v, "rms_weighted_acceleration").powi(2)
            + 1e3 * f(v, "J2")
            + 1e4 * f(v, "J3")
            + 1e-6 * f(v, "J4")
    };
    assert!((f(&shaped, "J") / index(&shaped) - 1.0).abs() < 1e-12);
    assert!(f(&shaped, "J") < index(&raw));
    let same = json(&["eval", "--set", "weights.comfort=iso2631", "--json"]);
    assert_eq!(same["J"], shaped["J"]);
    let out = ridelab(&["eval", "--comfort", "smooth"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`weights.comfort`: `smooth`"), "{err}");
}

/// Road-holding limits as engineers state them: a dynamic load ratio (or lift-off
/// probability) is the tyre-deflection limit k_t sigma_t / ((M + m) g) it corresponds to;
/// at a design's own ratio the limit comes back active and met.
#[test]
fn load_ratio_and_lift_off_limits_are_tyre_deflection_limits() {
    let lqr = json(&["eval", "--json"]);
    let ratio = lqr["dynamic_load_ratio"].as_f64().unwrap();
    let stroke = lqr["rms_stroke"].as_f64().unwrap();
    let tyre = lqr["rms_tyre_deflection"].as_f64().unwrap();
    // The design under the stroke limit and one road-holding limit, and its tyre limit.
    let design = |key: &str, value: f64| {
        let c = json(&[
            "eval",
            "--control",
            "constrained",
            "--limit",
            &format!("rms_stroke={stroke:e}"),
            "--limit",
            &format!("{key}={value:e}"),
            "--json",
        ]);
        let tyre_limit = c["limits"]["rms_tyre_deflection"]["value"]
            .as_f64()
            .unwrap();
        (c, tyre_limit)
    };
    let (c, tyre_limit) = design("dynamic_load_ratio", ratio);
    assert!((tyre_limit / tyre - 1.0).abs() < 1e-12);
    assert!((c["dynamic_load_ratio"].as_f64().unwrap() / ratio - 1.0).abs() < 1e-5);
    let p = lqr["lift_off_probability"].as_f64().unwrap();
    let (_, tyre_limit) = design("lift_off_probability", p);
    assert!((tyre_limit / tyre - 1.0).abs() < 1e-9);
    let out = ridelab(&[
        "eval",
        "--control",
        "constrained",
        "--limit",
        "rms_weighted_acceleration=0.1",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("optimize-passive"));
}
