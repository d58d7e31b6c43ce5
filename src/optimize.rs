//! `ridelab optimize-passive` (the best passive suspension within bounds) and `ridelab
//! fit-hysteresis` (the Bouc-Wen spring of a measured force-deflection record): argument
//! parsing and output; the numerics are ridelab-optimize's.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use ridelab_model::{ModelKind, Params, Settings as ModelSettings};
use ridelab_optimize::{
    fit_hysteresis, optimize_passive, read_record, FitProblem, FitResult, FitSettings, Limit,
    Metric, Objective, OptimizeError, PassiveOptimum, PassiveProblem, Report, Settings, Status,
    Variable,
};
use ridelab_report::{render_png, render_svg, Figure, LinePlot, Series, Style};
use serde_json::{json, Map, Value};

use crate::eval::{apply_assignment, ModelArg};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ObjectiveArg {
    /// The passive J = rho1 J1 + rho2 J2 + rho3 J3.
    #[value(name = "J")]
    J,
    /// The RMS sprung-mass acceleration.
    #[value(name = "rms_acceleration")]
    RmsAcceleration,
    /// The ISO 2631-1 Wk-weighted RMS acceleration.
    #[value(name = "rms_weighted_acceleration")]
    RmsWeightedAcceleration,
    /// The RMS dynamic tyre load over the static wheel load.
    #[value(name = "dynamic_load_ratio")]
    DynamicLoadRatio,
}

#[derive(Debug, Args)]
pub struct OptimizePassiveArgs {
    /// Take the base parameters (and solver settings) from a study file.
    #[arg(long, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Set a base parameter, e.g. `--set road.velocity=30` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Vary a parameter within bounds, e.g. `--vary vehicle.damping=500:5000` (repeatable;
    /// searched in log space, so 0 < LO < HI). Default: vehicle.damping and
    /// vehicle.stiffness within a decade of their base values.
    #[arg(long = "vary", value_name = "KEY=LO:HI")]
    pub vary: Vec<String>,
    #[arg(long, value_enum, default_value = "J")]
    pub objective: ObjectiveArg,
    /// Limit a response, e.g. `--limit rms_stroke=0.01` (SI: rms_stroke [m],
    /// rms_tyre_deflection [m], rms_weighted_acceleration [m/s^2], dynamic_load_ratio [-],
    /// lift_off_probability [-], which limits the load ratio Phi(-1 / ratio) equals;
    /// repeatable), met by an augmented Lagrangian.
    #[arg(long = "limit", value_name = "METRIC=VALUE")]
    pub limit: Vec<String>,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub model: ModelArg,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct FitHysteresisArgs {
    /// The record: a CSV file with the header `time,deflection,force` (s, m, N).
    #[arg(value_name = "DATA.csv")]
    pub data: PathBuf,
    /// Pin a parameter of the spring, e.g. `--fix hysteresis.n=1` (repeatable; keys
    /// vehicle.stiffness, hysteresis.alpha, A, gamma, eta, n). hysteresis.A is always
    /// pinned (default: its base value), as the force alone does not determine it.
    #[arg(long = "fix", value_name = "KEY=VALUE")]
    pub fix: Vec<String>,
    /// Take the base parameters from a study file.
    #[arg(long, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Write a figure of the measured and fitted loops (loop.svg, loop.png) to DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn base(study: &Option<PathBuf>) -> Result<(Params, ModelSettings)> {
    match study {
        Some(path) => crate::study_base(path),
        None => Ok((Params::default(), ModelSettings::default())),
    }
}

/// `KEY=VALUE` with a finite VALUE.
fn key_value<'a>(flag: &str, text: &'a str, example: &str) -> Result<(&'a str, f64)> {
    let Some((key, value)) = text.split_once('=') else {
        bail!("`{flag} {text}`: expected {example}");
    };
    let v: f64 = value
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("`{flag} {text}`: `{}` is not a finite number", value.trim()))?;
    Ok((key.trim(), v))
}

fn variable(text: &str) -> Result<Variable> {
    let example = "KEY=LO:HI, e.g. vehicle.damping=500:5000";
    let Some((key, range)) = text.split_once('=') else {
        bail!("`--vary {text}`: expected {example}");
    };
    let Some((lo, hi)) = range.split_once(':') else {
        bail!("`--vary {text}`: expected {example}");
    };
    let number = |s: &str| -> Result<f64> {
        s.trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .with_context(|| format!("`--vary {text}`: `{}` is not a finite number", s.trim()))
    };
    Ok(Variable::new(key.trim(), number(lo)?, number(hi)?)?)
}

fn status_code(report: &Report, what: &str) -> ExitCode {
    if report.status == Status::Converged {
        ExitCode::SUCCESS
    } else {
        say!(
            "warning: the {what} did not converge ({}): {}; the result is the best point found",
            report.status.name(),
            report.termination
        );
        ExitCode::from(crate::EXIT_NOT_CONVERGED)
    }
}

pub fn optimize(args: &OptimizePassiveArgs) -> Result<ExitCode> {
    let (mut params, evaluation) = base(&args.study)?;
    for a in &args.set {
        apply_assignment(&mut params, a)?;
    }
    let mut problem = PassiveProblem::new(params).or_else(|e| match e {
        // A base value of 0 has no default decade; --vary may still give bounds.
        OptimizeError::InvalidBounds { .. } if !args.vary.is_empty() => Ok(PassiveProblem {
            base: params,
            model: ModelKind::Nonlinear,
            variables: vec![],
            objective: Objective::J,
            limits: vec![],
        }),
        e => Err(e),
    })?;
    if !args.vary.is_empty() {
        problem.variables = args
            .vary
            .iter()
            .map(|v| variable(v))
            .collect::<Result<_>>()?;
    }
    problem.model = match args.model {
        ModelArg::Linear => ModelKind::Linear,
        ModelArg::Nonlinear => ModelKind::Nonlinear,
    };
    problem.objective = match args.objective {
        ObjectiveArg::J => Objective::J,
        ObjectiveArg::RmsAcceleration => Objective::RmsAcceleration,
        ObjectiveArg::RmsWeightedAcceleration => Objective::RmsWeightedAcceleration,
        ObjectiveArg::DynamicLoadRatio => Objective::DynamicLoadRatio,
    };
    for l in &args.limit {
        let (name, value) = key_value("--limit", l, "METRIC=VALUE, e.g. rms_stroke=0.01")?;
        // A lift-off probability is a load ratio (Phi(-1 / ratio)), which is what the
        // augmented Lagrangian limits: it is smooth where the probability spans decades.
        let (name, value) = if name == "lift_off_probability" {
            let ratio = ridelab_model::iso::load_ratio_of_lift_off(value).with_context(|| {
                format!("`--limit {l}`: expected a lift-off probability in (0, 0.5)")
            })?;
            ("dynamic_load_ratio", ratio)
        } else {
            (name, value)
        };
        let Some(metric) = Metric::from_name(name) else {
            bail!(
                "`--limit {l}`: `{name}` is not a metric that can be limited (expected one of: {})",
                Metric::ALL.map(Metric::name).join(", ")
            );
        };
        problem.limits.push(Limit { metric, value });
    }
    let settings = Settings {
        evaluation,
        ..Settings::default()
    };
    let o = optimize_passive(&problem, &settings)?;
    if args.json {
        out!(
            "{}",
            serde_json::to_string_pretty(&passive_json(&problem, &o))?
        );
    } else {
        out!("{}", passive_table(&problem, &o).trim_end());
    }
    Ok(status_code(&o.report, "optimization"))
}

/// The JSON object of `optimize-passive --json`.
fn passive_json(problem: &PassiveProblem, o: &PassiveOptimum) -> Value {
    let mut optimum = Map::new();
    let mut bounds = Map::new();
    for ((key, value), v) in o.optimum.iter().zip(&problem.variables) {
        optimum.insert((*key).into(), json!(value));
        bounds.insert((*key).into(), json!([v.lower, v.upper]));
    }
    let limits: Vec<Value> = o
        .limits
        .iter()
        .map(|l| {
            json!({
                "metric": l.limit.metric.name(),
                "limit": l.limit.value,
                "value": l.value,
                "multiplier": l.multiplier,
                "active": l.active,
            })
        })
        .collect();
    json!({
        "optimum": optimum,
        "bounds": bounds,
        "at_bounds": o.at_bounds,
        "objective": problem.objective.name(),
        "objective_value": o.objective,
        "base_objective_value": o.base_objective,
        "limits": limits,
        "metrics": crate::eval::to_json(&o.evaluation),
        "status": o.report.status.name(),
        "iterations": o.report.iterations,
        "evaluations": o.report.evaluations,
        "termination": o.report.termination,
    })
}

fn passive_table(problem: &PassiveProblem, o: &PassiveOptimum) -> String {
    let mut s = format!(
        "ridelab optimize-passive: minimize {} of the passive {} model\n\n",
        problem.objective.name(),
        problem.model.name()
    );
    for ((key, value), v) in o.optimum.iter().zip(&problem.variables) {
        let base = problem.base.get(key).unwrap_or(f64::NAN);
        let mark = if o.at_bounds.contains(key) {
            "  (at a bound)"
        } else {
            ""
        };
        s.push_str(&format!(
            "  {key:<28} {value:>14.6e}  (base {base:.6e}, bounds {:e}..{:e}){mark}\n",
            v.lower, v.upper
        ));
    }
    s.push_str(&format!(
        "\n  {:<28} {:>14.6e}  (base {:.6e})\n",
        problem.objective.name(),
        o.objective,
        o.base_objective
    ));
    let m = &o.evaluation.metrics;
    for (name, v) in [
        ("rms_acceleration", m.rms_acceleration()),
        ("rms_stroke", m.rms_stroke()),
        ("rms_tyre_deflection", m.rms_tyre_deflection()),
        ("J", m.j),
    ] {
        if name == problem.objective.name() {
            continue;
        }
        s.push_str(&format!("  {name:<28} {v:>14.6e}\n"));
    }
    for l in &o.limits {
        s.push_str(&format!(
            "  limit {:<22} {:>14.6e}  <= {:e}, {} (multiplier {:.3e})\n",
            l.limit.metric.name(),
            l.value,
            l.limit.value,
            if l.active { "active" } else { "inactive" },
            l.multiplier
        ));
    }
    s.push_str(&format!(
        "\n  {} iterations, {} evaluations, {}: {}\n",
        o.report.iterations,
        o.report.evaluations,
        o.report.status.name(),
        o.report.termination
    ));
    s
}

pub fn fit(args: &FitHysteresisArgs) -> Result<ExitCode> {
    let (params, _) = base(&args.study)?;
    let path = &args.data;
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot open the record {}", path.display()))?;
    let record = read_record(std::io::BufReader::new(file)).map_err(|e| match e {
        OptimizeError::Record { line: 0, message } => {
            anyhow::anyhow!("{}: {message}", path.display())
        }
        e => anyhow::anyhow!("{}: {e}", path.display()),
    })?;
    let mut fixed = Vec::new();
    for f in &args.fix {
        let (key, value) = key_value("--fix", f, "KEY=VALUE, e.g. hysteresis.n=1")?;
        let Some(p) = ridelab_model::parameter(key) else {
            bail!("`--fix {f}`: unknown parameter key `{key}`");
        };
        fixed.push((p.key, value));
    }
    let problem = FitProblem {
        record,
        base: params,
        fixed,
    };
    let fit = fit_hysteresis(&problem, &FitSettings::default())?;
    if let Some(dir) = &args.out {
        write_figure(dir, &problem, &fit)?;
    }
    if args.json {
        out!("{}", serde_json::to_string_pretty(&fit_json(&fit))?);
    } else {
        out!("{}", fit_table(&fit).trim_end());
        say!("note: {}", fit.note);
    }
    Ok(status_code(&fit.report, "fit"))
}

fn pairs(values: &[(&'static str, f64)]) -> Value {
    Value::Object(
        values
            .iter()
            .map(|(k, v)| ((*k).to_string(), json!(v)))
            .collect(),
    )
}

/// The JSON object of `fit-hysteresis --json`.
fn fit_json(fit: &FitResult) -> Value {
    json!({
        "parameters": pairs(&fit.parameters),
        "fixed": pairs(&fit.fixed),
        "identifiable": pairs(&fit.combinations),
        "rms_residual": fit.rms_residual,
        "status": fit.report.status.name(),
        "iterations": fit.report.iterations,
        "evaluations": fit.report.evaluations,
        "termination": fit.report.termination,
        "note": fit.note,
    })
}

fn fit_table(fit: &FitResult) -> String {
    let mut s = String::from("ridelab fit-hysteresis: Bouc-Wen spring of the record\n\n");
    for (key, value) in &fit.parameters {
        let unit = ridelab_model::parameter(key).map_or("", |p| p.unit);
        let how = if fit.fixed.iter().any(|(k, _)| k == key) {
            "fixed"
        } else {
            "fitted"
        };
        s.push_str(&format!("  {key:<20} {value:>14.6e}  {unit:<6} {how}\n"));
    }
    s.push_str("\n  identifiable combinations\n");
    for (name, value) in &fit.combinations {
        s.push_str(&format!("  {name:<20} {value:>14.6e}\n"));
    }
    s.push_str(&format!(
        "\n  RMS residual {:.6e} N; {} iterations, {} evaluations, {}: {}\n",
        fit.rms_residual,
        fit.report.iterations,
        fit.report.evaluations,
        fit.report.status.name(),
        fit.report.termination
    ));
    s
}

/// loop.svg and loop.png in `dir`: measured force against deflection, and the fit.
fn write_figure(dir: &std::path::Path, problem: &FitProblem, fit: &FitResult) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let q = &problem.record.deflection;
    let plot = LinePlot {
        title: format!(
            "Spring force: measured and fitted (RMS residual {:.3e} N)",
            fit.rms_residual
        ),
        x_label: "Deflection q [m]".into(),
        y_label: "Spring force [N]".into(),
        series: vec![
            Series {
                name: "measured".into(),
                points: q
                    .iter()
                    .copied()
                    .zip(problem.record.force.iter().copied())
                    .collect(),
                style: Style::Markers,
                ..Series::default()
            },
            Series {
                name: "fitted".into(),
                points: q
                    .iter()
                    .copied()
                    .zip(fit.fitted_force.iter().copied())
                    .collect(),
                style: Style::Line,
                ..Series::default()
            },
        ],
        ..LinePlot::default()
    };
    let figure = Figure::from(plot);
    let (w, h) = crate::run::SVG_SIZE;
    let svg = render_svg(&figure, w, h)?;
    let (w, h) = crate::run::PNG_SIZE;
    let png = render_png(&figure, w, h)?;
    crate::outdir::write_atomic(dir, "loop.svg", svg.as_bytes())?;
    crate::outdir::write_atomic(dir, "loop.png", &png)?;
    Ok(())
}
