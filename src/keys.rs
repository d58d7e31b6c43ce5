//! `ridelab keys`: every parameter key with its unit, default, valid range and meaning, as
//! an aligned table or a JSON array, printed from the model's key table
//! (`ridelab_model::PARAMETERS`), so that it cannot disagree with what the parser accepts.

use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use ridelab_model::PARAMETERS;
use ridelab_study::format_number;
use serde_json::{json, Value};

#[derive(Debug, Args)]
pub struct KeysArgs {
    /// Print a JSON array of objects with `key`, `unit`, `default`, `range` and
    /// `description` instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &KeysArgs) -> Result<ExitCode> {
    if args.json {
        out!("{}", serde_json::to_string_pretty(&to_json())?);
    } else {
        out!("{}", table().trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

/// The JSON array of `ridelab keys --json`, in table order.
fn to_json() -> Value {
    PARAMETERS
        .iter()
        .map(|p| {
            json!({
                "key": p.key,
                "unit": p.unit,
                "default": p.default,
                "range": p.range.to_string(),
                "description": p.description,
            })
        })
        .collect()
}

/// The keys as a table with aligned columns, and how to use them.
fn table() -> String {
    let header = ["key", "unit", "default", "valid range", "description"].map(String::from);
    let rows: Vec<[String; 5]> = PARAMETERS
        .iter()
        .map(|p| {
            [
                p.key.to_string(),
                p.unit.to_string(),
                format_number(p.default),
                p.range.to_string(),
                p.description.to_string(),
            ]
        })
        .collect();
    let mut widths = [0; 5];
    for row in std::iter::once(&header).chain(&rows) {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |row: &[String; 5]| {
        let cells: Vec<String> = row
            .iter()
            .zip(widths)
            .map(|(cell, w)| format!("{cell:<w$}"))
            .collect();
        format!("{}\n", cells.join("  ").trim_end())
    };
    let mut s = line(&header);
    for row in &rows {
        s.push_str(&line(row));
    }
    s.push_str(
        "\nUnits are SI (`-`: dimensionless), and values must be finite. Set a key with\n\
         `ridelab eval --set KEY=VALUE`, or in a study file under its group's table:\n\
         vehicle.sprung_mass is `sprung_mass = ...` under [base.vehicle].\n",
    );
    s
}
