//! End-to-end tests of `ridelab simulate`: the JSON contract and bad input.

use std::process::Command;

fn ridelab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ridelab"))
        .arg("simulate")
        .args(args)
        .output()
        .expect("ridelab runs")
}

#[test]
fn json_has_the_contract_keys_all_finite() {
    for road in ["exact", "fft", "shinozuka"] {
        let out = ridelab(&[
            "--json",
            "--samples",
            "8",
            "--duration",
            "3",
            "--burn-in",
            "1",
            "--road",
            road,
            "--control",
            "passive",
            "--velocity",
            "15",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let metrics = [
            "rms_acceleration",
            "rms_stroke",
            "rms_tyre_deflection",
            "rms_control_force",
        ];
        for key in [
            "velocity", "duration", "burn_in", "dt", "road_rms", "seconds",
        ]
        .iter()
        .chain(&metrics)
        {
            assert!(
                v[key].as_f64().is_some_and(f64::is_finite),
                "{key}: {}",
                v[key]
            );
        }
        for key in metrics.iter().chain(&["road_rms"]) {
            assert!(
                v["ci95"][key].as_f64().is_some_and(f64::is_finite),
                "ci95.{key}"
            );
        }
        for key in &metrics {
            assert!(
                v["el"][key].as_f64().is_some_and(f64::is_finite),
                "el.{key}"
            );
            assert!(v["relative_difference"][key]
                .as_f64()
                .is_some_and(f64::is_finite));
        }
        assert_eq!(v["velocity"], 15.0);
        assert_eq!(v["generator"], road);
        assert_eq!(v["control"], "passive");
        assert_eq!(v["model"], "nonlinear");
        assert_eq!(v["samples"], 8);
        assert_eq!(v["seed"], 0);
        assert_eq!(v["sample_steps"], 8 * 300);
        assert_eq!(v["rms_control_force"], 0.0);
    }
}

#[test]
fn bad_input_is_one_line_naming_it() {
    let cases: [(&[&str], &str); 8] = [
        (&["--dt", "0"], "dt"),
        (&["--dt", "0.05"], "wheel-hop"),
        (&["--samples", "1"], "samples"),
        (&["--duration", "5", "--burn-in", "10"], "duration"),
        (&["--duration", "inf"], "duration"),
        (&["--burn-in", "nan"], "burn-in"),
        (&["--road", "pink"], "generator"),
        (&["--set", "road.velocity=-1"], "road.velocity"),
    ];
    for (args, what) in cases {
        let out = ridelab(args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: {err}");
        assert!(out.stdout.is_empty());
    }
}
