//! End-to-end tests of a study with a `[monte_carlo]` section: the mc_* columns, their
//! agreement with equivalent linearization (the independent side), determinism across
//! thread counts, shards and their merge, resume, the report's section, and bad input.

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use common::{files, ridelab, s};

const STUDY: &str = r#"
name = "mc"
cases = ["passive nonlinear", "active nonlinear", "active linear"]
[sweep]
mode = "grid"
[[sweep.axis]]
key = "road.velocity"
from = 10.0
to = 30.0
steps = 5
[monte_carlo]
samples = 64
duration = 30.0
burn_in = 2.0
road = "exact"
seed = 11
every = 2
cases = ["passive nonlinear", "active nonlinear"]
[[figure]]
kind = "line"
name = "acc"
x = "road.velocity"
y = "rms_acceleration"
"#;

fn ok(args: &[&str], threads: Option<usize>) {
    let out = ridelab(args, threads);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// results.csv as maps from column name to cell.
fn rows(dir: &Path) -> Vec<BTreeMap<String, String>> {
    let text = fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            header
                .iter()
                .cloned()
                .zip(rec.unwrap().iter().map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn simulated_rows_agree_with_equivalent_linearization_and_run_the_same_everywhere() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("mc.toml");
    fs::write(&study, STUDY).unwrap();
    let one = tmp.path().join("one");
    let two = tmp.path().join("two");
    ok(&["run", s(&study), "--out", s(&one)], Some(1));
    ok(&["run", s(&study), "--out", s(&two)], Some(2));
    assert_eq!(files(&one), files(&two), "thread count changed a byte");

    let table = rows(&one);
    assert_eq!(table.len(), 15);
    let mut simulated = 0;
    for r in &table {
        let point: usize = r["point"].parse().unwrap();
        let covered = point % 2 == 0 && r["model"] == "nonlinear";
        assert_eq!(!r["mc_rms_acceleration"].is_empty(), covered, "{r:?}");
        assert!(r["mc_error"].is_empty());
        if !covered {
            continue;
        }
        simulated += 1;
        for q in ["rms_acceleration", "rms_stroke", "rms_tyre_deflection"] {
            let el: f64 = r[q].parse().unwrap();
            let mc: f64 = r[&format!("mc_{q}")].parse().unwrap();
            let ci: f64 = r[&format!("mc_{q}_ci95")].parse().unwrap();
            assert!(ci > 0.0 && ci < 0.05 * mc, "{q}: ci {ci} of {mc}");
            // docs/model.md section 10: EL is within about 1% of simulation at the paper's
            // values; the estimate has its sampling error on top.
            assert!(
                (mc - el).abs() <= 0.01 * el + 3.0 * ci,
                "{q} at point {point} ({}): MC {mc} ± {ci}, EL {el}",
                r["control"]
            );
        }
        for q in ["rms_acceleration", "rms_stroke", "rms_tyre_deflection"] {
            let el: f64 = r[q].parse().unwrap();
            let mc: f64 = r[&format!("mc_{q}")].parse().unwrap();
            let rel: f64 = r[&format!("mc_rel_{q}")].parse().unwrap();
            assert_eq!(rel, mc / el - 1.0, "{q}");
        }
        // Passive: no control force, no relative error of it.
        if r["control"] == "passive" {
            assert!(r["mc_rel_rms_control_force"].is_empty());
        }
        let road: f64 = r["mc_road_rms"].parse().unwrap();
        let road_ci: f64 = r["mc_road_rms_ci95"].parse().unwrap();
        assert!(
            (road - 3e-3).abs() <= 3.0 * road_ci,
            "road {road} ± {road_ci}"
        );
    }
    assert_eq!(simulated, 6);
    let html = fs::read_to_string(one.join("index.html")).unwrap();
    assert!(html.contains("Equivalent linearization against Monte Carlo"));
    assert!(
        html.contains("6 rows simulated"),
        "the section counts the rows"
    );

    // Two shards merged: the same bytes as the whole run. Shards take whole blocks of 40
    // points, so this takes the sweep in 41 steps (simulated every tenth point).
    let wide = tmp.path().join("wide.toml");
    fs::write(
        &wide,
        STUDY
            .replace("steps = 5", "steps = 41")
            .replace("every = 2", "every = 10"),
    )
    .unwrap();
    let whole = tmp.path().join("whole");
    ok(&["run", s(&wide), "--out", s(&whole)], None);
    let mut shards = Vec::new();
    for i in 1..=2 {
        let dir = tmp.path().join(format!("s{i}"));
        ok(
            &[
                "run",
                s(&wide),
                "--shard",
                &format!("{i}/2"),
                "--out",
                s(&dir),
            ],
            None,
        );
        shards.push(dir);
    }
    let merged = tmp.path().join("merged");
    ok(
        &["merge", s(&shards[1]), s(&shards[0]), "--out", s(&merged)],
        None,
    );
    assert_eq!(files(&whole), files(&merged), "merge changed a byte");

    // A resumed run of a finished one reads its rows back bit for bit.
    ok(&["run", s(&study), "--out", s(&one), "--resume"], None);
    assert_eq!(files(&one), files(&two), "resume changed a byte");
}

#[test]
fn bad_monte_carlo_sections_name_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    for (edit, needle) in [
        (("road = \"exact\"", "road = \"pink\""), "monte_carlo.road"),
        (("samples = 64", "samples = 1"), "monte_carlo.samples"),
        (("burn_in = 2.0", "burn_in = 30.0"), "monte_carlo.burn_in"),
        (("every = 2", "every = 0"), "monte_carlo.every"),
        (("seed = 11", "seed = 11\nwarmup = 3"), "warmup"),
        (
            (
                "cases = [\"passive nonlinear\", \"active nonlinear\"]",
                "cases = [\"passive linear\"]",
            ),
            "monte_carlo.cases",
        ),
        (
            ("burn_in = 2.0", "burn_in = 2.0\ndt = 0.0"),
            "monte_carlo.dt",
        ),
    ] {
        let text = STUDY.replacen(edit.0, edit.1, 1);
        assert_ne!(text, STUDY, "{edit:?}");
        let path = tmp.path().join("bad.toml");
        fs::write(&path, &text).unwrap();
        let out = ridelab(&["check", s(&path)], None);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{edit:?}: {err}");
        assert!(err.contains(needle), "{edit:?}: {err}");
    }
}

#[test]
fn a_step_too_large_for_a_point_is_that_rows_mc_error() {
    // Whether dt resolves the wheel-hop mode depends on the point's closed loop: the rows
    // keep their equivalent-linear results and say why they were not simulated.
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("mc.toml");
    fs::write(
        &study,
        STUDY.replacen("burn_in = 2.0", "burn_in = 2.0\ndt = 0.05", 1),
    )
    .unwrap();
    let out = tmp.path().join("out");
    ok(&["run", s(&study), "--out", s(&out)], None);
    for r in rows(&out) {
        let covered = r["point"].parse::<usize>().unwrap() % 2 == 0 && r["model"] == "nonlinear";
        assert!(r["error"].is_empty());
        assert!(!r["rms_acceleration"].is_empty());
        assert!(r["mc_rms_acceleration"].is_empty());
        assert_eq!(r["mc_error"].contains("dt"), covered, "{r:?}");
    }
    let html = fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("more failed"), "the report says so");
}

#[test]
fn bad_road_figures_name_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let fig = "\n[[figure]]\nkind = \"road-std\"\nname = \"f5\"\n";
    for (extra, needle) in [
        ("road = \"pink\"", "figure `road`"),
        ("samples = 1", "figure `samples`"),
        ("velocities = [-1.0]", "`velocities`"),
        ("amplitudes = [1.0]", "amplitudes"),
    ] {
        let text = format!("{STUDY}{fig}{extra}\n");
        let path = tmp.path().join("bad.toml");
        fs::write(&path, &text).unwrap();
        let out = ridelab(&["check", s(&path)], None);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra}: {err}");
        assert!(err.contains(needle), "{extra}: {err}");
    }
}
