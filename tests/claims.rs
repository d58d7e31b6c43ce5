//! End-to-end tests of `[[claim]]`: verdicts computed from the results (against the
//! crossover of docs/model.md section 11, found independently by `ridelab eval`), and bad
//! claims named.

mod common;

use std::fs;

use common::s;

const STUDY: &str = r#"
name = "claims"
cases = ["passive nonlinear", "active nonlinear"]
[base.road]
velocity = 20.0
[sweep]
mode = "grid"
[[sweep.axis]]
key = "weights.rho3"
values = [300.0, 1000.0, 2000.0, 3000.0, 8000.0, 20000.0, 60000.0]
[[claim]]
text = "Active control worsens road holding"
metric = "rms_tyre_deflection"
expect = "higher"
compare = ["active nonlinear", "passive nonlinear"]
[[claim]]
text = "Active control improves ride comfort"
metric = "rms_acceleration"
expect = "lower"
compare = ["active nonlinear", "passive nonlinear"]
"#;

fn ridelab(args: &[&str]) -> std::process::Output {
    common::ridelab(args, None)
}

/// RMS tyre deflection of `eval --json` at V = 20 m/s and the given rho3.
fn tyre(control: &str, rho3: f64) -> f64 {
    let out = ridelab(&[
        "eval",
        "--json",
        "--velocity",
        "20",
        "--control",
        control,
        "--set",
        &format!("weights.rho3={rho3}"),
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["rms_tyre_deflection"].as_f64().unwrap()
}

#[test]
fn verdicts_state_where_a_claim_holds_with_the_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("claims.toml");
    fs::write(&path, STUDY).unwrap();
    let out_dir = tmp.path().join("out");
    let out = ridelab(&["run", s(&path), "--out", s(&out_dir)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let html = fs::read_to_string(out_dir.join("index.html")).unwrap();
    let findings = &html[html.find("Findings").expect("a Findings section")..];

    // The independent side: where active control has the larger tyre deflection.
    let rho3 = [300.0, 1000.0, 2000.0, 3000.0, 8000.0, 20000.0, 60000.0];
    let worse: Vec<f64> = rho3
        .iter()
        .copied()
        .filter(|&r| tyre("active", r) > tyre("passive", r))
        .collect();
    assert!(
        !worse.is_empty() && worse.len() < rho3.len(),
        "a crossover in the sweep"
    );
    let (lo, hi) = (worse[0], worse[worse.len() - 1]);
    let expected = format!(
        "holds at {} of 7 points (weights.rho3 from {lo} to {hi})",
        worse.len()
    );
    assert!(findings.contains(&expected), "{expected}\n{findings}");
    assert!(findings.contains("holds in part"));
    assert!(findings.contains("holds at all 7 points: rms_acceleration is"));
}

#[test]
fn bad_claims_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    for (from, to, needle) in [
        ("expect = \"higher\"", "expect = \"bigger\"", "claim.expect"),
        (
            "metric = \"rms_tyre_deflection\"",
            "metric = \"tyre\"",
            "claim.metric",
        ),
        (
            "compare = [\"active nonlinear\", \"passive nonlinear\"]\n[[claim]]",
            "compare = [\"active linear\", \"passive nonlinear\"]\n[[claim]]",
            "claim.compare",
        ),
        (
            "expect = \"higher\"",
            "expect = \"agrees\"",
            "does not apply",
        ),
        (
            "text = \"Active control worsens road holding\"",
            "text = \"\"",
            "claim.text",
        ),
    ] {
        let text = STUDY.replacen(from, to, 1);
        assert_ne!(text, STUDY, "{from}");
        let path = tmp.path().join("bad.toml");
        fs::write(&path, text).unwrap();
        let out = ridelab(&["check", s(&path)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{to}: {err}");
        assert!(err.contains(needle), "{to}: {err}");
    }
}

#[test]
fn bad_frontiers_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let base = "\n[[figure]]\nkind = \"frontier\"\nname = \"f\"\n";
    for (extra, needle) in [
        ("tyres = [1.3e-3]", "needs `strokes`"),
        ("strokes = [2e-3]", "needs `tyres`"),
        ("strokes = [-2e-3]\ntyres = [1.3e-3]", "`strokes`"),
        (
            "strokes = [2e-3]\ntyres = [1.3e-3]\nmodel = \"cubic\"",
            "figure `model`",
        ),
        (
            "strokes = [2e-3]\ntyres = [1.3e-3]\nroad = \"exact\"",
            "road",
        ),
    ] {
        let path = tmp.path().join("bad.toml");
        fs::write(&path, format!("{STUDY}{base}{extra}\n")).unwrap();
        let out = ridelab(&["check", s(&path)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra}: {err}");
        assert!(err.contains(needle), "{extra}: {err}");
    }
}
