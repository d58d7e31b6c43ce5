//! End-to-end tests of `ridelab optimize-passive` and `ridelab fit-hysteresis`: the JSON
//! contracts, the figure, bad input and exit codes.

mod common;

use common::json;
use std::path::Path;

use ridelab_model::hysteresis::advance;
use ridelab_model::Params;

fn ridelab(args: &[&str]) -> std::process::Output {
    common::ridelab(args, None)
}

/// Fails with exit code 1 and one line on stderr that contains `needle`.
fn fails_naming(args: &[&str], needle: &str) {
    let out = ridelab(args);
    assert_eq!(out.status.code(), Some(1), "{args:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains(needle), "{err}");
}

#[test]
fn optimize_passive_json_has_the_optimum_and_the_metrics_of_eval() {
    let v = json(&["optimize-passive", "--json"]);
    let optimum = v["optimum"].as_object().expect("optimum object");
    let keys: Vec<&str> = optimum.keys().map(String::as_str).collect();
    assert_eq!(keys, ["vehicle.damping", "vehicle.stiffness"]);
    for key in ["iterations", "evaluations"] {
        assert!(v[key].as_u64().expect("count") > 0, "{key}");
    }
    assert_eq!(v["status"], "converged");
    assert!(v["termination"].is_string());
    let metrics = &v["metrics"];
    let eval = json(&["eval", "--json", "--control", "passive"]);
    for key in eval.as_object().expect("object").keys() {
        assert!(metrics.get(key).is_some(), "metrics lack {key}");
    }
    assert_eq!(metrics["control"], "passive");
    assert_eq!(metrics["converged"], true);
    let j = metrics["J"].as_f64().expect("J");
    assert_eq!(v["objective_value"].as_f64(), Some(j));
    assert!(j < eval["J"].as_f64().expect("J"));
    // The optimum's evaluation is the point `eval` gives for the same parameters.
    let set = |k: &str| format!("{k}={}", optimum[k].as_f64().expect("number"));
    let again = json(&[
        "eval",
        "--json",
        "--control",
        "passive",
        "--set",
        &set("vehicle.damping"),
        "--set",
        &set("vehicle.stiffness"),
    ]);
    assert_eq!(again["J"].as_f64(), Some(j));
}

#[test]
fn optimize_passive_varies_the_given_keys_under_limits() {
    let v = json(&[
        "optimize-passive",
        "--json",
        "--model",
        "linear",
        "--vary",
        "vehicle.damping=300:6000",
        "--objective",
        "rms_acceleration",
        "--limit",
        "rms_stroke=0.003",
    ]);
    let optimum = v["optimum"].as_object().expect("optimum object");
    assert_eq!(optimum.len(), 1);
    let c = optimum["vehicle.damping"].as_f64().expect("number");
    assert!((300.0..=6000.0).contains(&c));
    assert_eq!(v["objective"], "rms_acceleration");
    // Unlimited, the optimum has a stroke of 3.7 mm: the limit binds.
    let limit = &v["limits"][0];
    assert_eq!(limit["metric"], "rms_stroke");
    assert_eq!(limit["active"], true);
    let stroke = v["metrics"]["rms_stroke"].as_f64().expect("number");
    assert!((stroke / 0.003 - 1.0).abs() < 1e-5, "{stroke}");
}

#[test]
fn optimize_passive_bad_input_fails_with_one_line_naming_it() {
    fails_naming(
        &["optimize-passive", "--vary", "vehicle.damping=10:1"],
        "vehicle.damping",
    );
    fails_naming(
        &["optimize-passive", "--vary", "vehicle.mass=1:2"],
        "vehicle.mass",
    );
    fails_naming(
        &["optimize-passive", "--vary", "vehicle.damping"],
        "KEY=LO:HI",
    );
    fails_naming(&["optimize-passive", "--limit", "rms_foo=1"], "rms_foo");
    fails_naming(
        &["optimize-passive", "--limit", "rms_stroke=-1"],
        "rms_stroke",
    );
    fails_naming(
        &["optimize-passive", "--set", "vehicle.damping=x"],
        "vehicle.damping",
    );
}

/// A record of two growing cycles of the default spring with gamma = eta = 100, from
/// z = 0, written as `time,deflection,force`.
fn write_record(path: &Path) -> Params {
    let mut p = Params::default();
    p.hysteresis.gamma = 100.0;
    p.hysteresis.eta = 100.0;
    let (k, alpha) = (p.vehicle.stiffness, p.hysteresis.alpha);
    let mut text = String::from("time,deflection,force\n");
    let (mut z, mut q_prev) = (0.0, 0.0);
    for i in 0..=1200 {
        let t = i as f64 / 400.0;
        let q = 0.02 * (0.5 + t / 6.0) * (2.0 * std::f64::consts::PI * t).sin();
        z = advance(&p.hysteresis, z, q - q_prev, 64);
        q_prev = q;
        let f = alpha * k * q + (1.0 - alpha) * k * z;
        text.push_str(&format!("{t},{q},{f}\n"));
    }
    std::fs::write(path, text).expect("writes the record");
    p
}

#[test]
fn fit_hysteresis_recovers_a_synthetic_record_and_draws_its_loops() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("record.csv");
    let truth = write_record(&csv);
    let out = dir.path().join("figure");
    let v = json(&[
        "fit-hysteresis",
        csv.to_str().unwrap(),
        "--fix",
        "hysteresis.n=1",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let params = v["parameters"].as_object().expect("parameters");
    let keys: Vec<&str> = params.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "vehicle.stiffness",
            "hysteresis.alpha",
            "hysteresis.A",
            "hysteresis.gamma",
            "hysteresis.eta",
            "hysteresis.n"
        ]
    );
    for (key, want) in [
        ("vehicle.stiffness", truth.vehicle.stiffness),
        ("hysteresis.alpha", truth.hysteresis.alpha),
        ("hysteresis.gamma", 100.0),
        ("hysteresis.eta", 100.0),
    ] {
        let got = params[key].as_f64().expect("number");
        assert!((got / want - 1.0).abs() < 1e-4, "{key}: {got} vs {want}");
    }
    assert_eq!(v["fixed"]["hysteresis.A"], 1.5);
    assert_eq!(v["fixed"]["hysteresis.n"], 1.0);
    assert!(v["note"].as_str().expect("note").contains("hysteresis.A"));
    assert!(v["rms_residual"].as_f64().expect("number") < 0.1);
    for key in ["iterations", "termination", "identifiable"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let svg = std::fs::read_to_string(out.join("loop.svg")).expect("loop.svg");
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"));
    let png = std::fs::read(out.join("loop.png")).expect("loop.png");
    assert_eq!(&png[1..4], b"PNG");
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "no temporary file is left: {names:?}");
}

#[test]
fn fit_hysteresis_bad_input_fails_with_one_line_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("bad.csv");
    let mut text = String::from("time,deflection,force\n");
    for i in 0..20 {
        text.push_str(&format!("{i},0.001,10\n"));
    }
    let text = text.replacen("3,0.001,10", "3,0.001", 1);
    std::fs::write(&csv, text).unwrap();
    let path = csv.to_str().unwrap();
    fails_naming(&["fit-hysteresis", path], "line 5");
    fails_naming(&["fit-hysteresis", path, "--json"], "bad.csv");
    fails_naming(
        &["fit-hysteresis", "/nonexistent/record.csv"],
        "/nonexistent/record.csv",
    );
    let good = dir.path().join("good.csv");
    write_record(&good);
    let good = good.to_str().unwrap();
    fails_naming(
        &["fit-hysteresis", good, "--fix", "vehicle.sprung_mass=1"],
        "vehicle.sprung_mass",
    );
    fails_naming(
        &["fit-hysteresis", good, "--fix", "hysteresis.alpha=2"],
        "hysteresis.alpha",
    );
}

/// The ISO outputs as objective and limit of the best passive design: the optimum meets
/// its load-ratio limit and no corner of the bounds that meets it rides better.
#[test]
fn optimize_passive_takes_weighted_comfort_and_load_ratio() {
    let v = common::json(&[
        "optimize-passive",
        "--objective",
        "rms_weighted_acceleration",
        "--limit",
        "dynamic_load_ratio=0.045",
        "--json",
    ]);
    let m = &v["metrics"];
    let aw = m["rms_weighted_acceleration"].as_f64().unwrap();
    let ratio = m["dynamic_load_ratio"].as_f64().unwrap();
    assert!(ratio <= 0.045 * (1.0 + 1e-6), "{ratio}");
    for (c, k) in [
        ("139.8", "3600"),
        ("13980", "3600"),
        ("139.8", "360000"),
        ("13980", "360000"),
    ] {
        let e = common::json(&[
            "eval",
            "--control",
            "passive",
            "--set",
            &format!("vehicle.damping={c}"),
            "--set",
            &format!("vehicle.stiffness={k}"),
            "--json",
        ]);
        if e["dynamic_load_ratio"].as_f64().unwrap() <= 0.045 {
            assert!(e["rms_weighted_acceleration"].as_f64().unwrap() >= aw * (1.0 - 1e-6));
        }
    }
    fails_naming(
        &["optimize-passive", "--limit", "lift_off_probability=0.7"],
        "lift-off probability in (0, 0.5)",
    );
}
