//! End-to-end tests of `ridelab keys`: the JSON lists exactly the model's key table with the
//! defaults of `Params::default()`, and the table shows every key. Also: the key table of
//! docs/model.md section 1 is the code's, so the documentation cannot drift from it.

use std::process::Command;

use ridelab_model::{Params, KEYS, PARAMETERS};

fn ridelab(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ridelab"))
        .args(args)
        .output()
        .expect("ridelab runs")
}

fn keys_json() -> Vec<serde_json::Value> {
    let out = ridelab(&["keys", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    v.as_array().expect("a JSON array").clone()
}

#[test]
fn json_lists_the_key_table_with_the_default_parameters() {
    let entries = keys_json();
    assert_eq!(entries.len(), PARAMETERS.len());
    let defaults = Params::default();
    for (entry, p) in entries.iter().zip(&PARAMETERS) {
        let object = entry.as_object().expect("an object per key");
        let mut fields: Vec<&str> = object.keys().map(String::as_str).collect();
        fields.sort_unstable();
        assert_eq!(fields, ["default", "description", "key", "range", "unit"]);
        assert_eq!(entry["key"], p.key);
        assert_eq!(entry["unit"], p.unit);
        assert_eq!(entry["range"], p.range.to_string());
        assert_eq!(entry["description"], p.description);
        let default = entry["default"].as_f64().expect("a number");
        assert_eq!(default, defaults.get(p.key).expect("a key"), "{}", p.key);
        assert!(p.range.contains(default), "{}: default out of range", p.key);
    }
    let listed: Vec<&str> = entries.iter().filter_map(|e| e["key"].as_str()).collect();
    assert_eq!(listed, KEYS);
}

#[test]
fn json_carries_the_papers_values() {
    // Narayanan & Senthil (1998), section 10: written out here, not read from the table.
    let entries = keys_json();
    let find = |key: &str| {
        entries
            .iter()
            .find(|e| e["key"] == key)
            .unwrap_or_else(|| panic!("{key} listed"))
    };
    for (key, unit, default, range) in [
        ("vehicle.sprung_mass", "kg", 1000.0, "> 0"),
        ("vehicle.quadratic_damping", "N s^2/m^2", 1000.0, ">= 0"),
        ("vehicle.tyre_stiffness", "N/m", 360e3, "> 0"),
        ("hysteresis.alpha", "-", 0.2, "[0, 1]"),
        ("hysteresis.gamma", "1/m^n", 0.5, ">= 0"),
        ("hysteresis.n", "-", 1.0, ">= 1"),
        ("road.variance", "m^2", 9e-6, "> 0"),
        ("road.velocity", "m/s", 20.0, "> 0"),
        ("weights.rho4", "-", 1e-6, ">= 0"),
    ] {
        let e = find(key);
        assert_eq!(e["unit"], unit, "{key}");
        assert_eq!(e["default"].as_f64(), Some(default), "{key}");
        assert_eq!(e["range"], range, "{key}");
    }
}

#[test]
fn table_has_a_row_per_key_in_aligned_columns() {
    let out = ridelab(&["keys"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("UTF-8");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > PARAMETERS.len(), "{text}");
    let header = lines[0];
    assert!(header.starts_with("key "), "{header}");
    let columns: Vec<usize> = ["unit", "default", "valid range", "description"]
        .iter()
        .map(|c| header.find(c).expect("column in header"))
        .collect();
    for (line, p) in lines[1..].iter().zip(&PARAMETERS) {
        assert!(line.starts_with(&format!("{} ", p.key)), "{line}");
        // Each cell starts at its column.
        assert_eq!(
            &line[columns[0]..columns[0] + p.unit.len()],
            p.unit,
            "{line}"
        );
        let range = p.range.to_string();
        assert_eq!(&line[columns[2]..columns[2] + range.len()], range, "{line}");
        assert!(line[columns[3]..].starts_with(p.description), "{line}");
        let default: f64 = line[columns[1]..columns[2]]
            .trim()
            .parse()
            .expect("a number");
        assert_eq!(default, p.default, "{line}");
    }
    assert!(text.contains("--set KEY=VALUE"));
}

#[test]
fn eval_help_points_at_keys() {
    let out = ridelab(&["eval", "--help"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("ridelab keys"));
}

/// The rows between the `keys: begin` and `keys: end` markers of docs/model.md, as cells
/// (`\|` is a `|` inside a cell, backticks are dropped).
fn documented_keys() -> Vec<Vec<String>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/model.md");
    let text = std::fs::read_to_string(&path).expect("docs/model.md is in the repository");
    let begin = text.find("<!-- keys: begin").expect("begin marker");
    let end = text.find("<!-- keys: end").expect("end marker");
    text[begin..end]
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            l.replace("\\|", "\u{0}")
                .trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().replace('`', "").replace('\u{0}', "|"))
                .collect()
        })
        .collect()
}

#[test]
fn the_documented_key_table_is_the_codes() {
    let rows = documented_keys();
    let keys: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(keys, KEYS, "docs/model.md section 1 lists other keys");
    for (row, p) in rows.iter().zip(&PARAMETERS) {
        // key | symbol | unit | default | valid range | meaning
        assert_eq!(row.len(), 6, "{row:?}");
        assert_eq!(row[2], p.unit, "{}: unit", p.key);
        let default: f64 = row[3].parse().expect("a number");
        assert_eq!(default, p.default, "{}: default", p.key);
        assert_eq!(row[4], p.range.to_string(), "{}: range", p.key);
        assert_eq!(row[5], p.description, "{}: meaning", p.key);
    }
}
