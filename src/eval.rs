//! `ridelab eval`: one design point, as a readable table or one JSON object.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use ridelab_model::constrained::{Limits, Method, LIMITED};
use ridelab_model::{
    evaluate, evaluate_constrained, Comfort, ConstrainedEvaluation, Control, Evaluation, ModelKind,
    Params, Settings,
};
use serde_json::{json, Map, Value};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ControlArg {
    Passive,
    /// The LQR design with the weights rho1-rho4.
    Active,
    /// The best ride comfort (rho1 E[y1''^2] + rho4 E[u^2]) under the `--limit`s.
    Constrained,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Lagrangian duality: the LQR design whose weights are the limits' multipliers
    /// (fast; default).
    Dual,
    /// The LMI form solved by clarabel's PSD cone (a check of `dual`).
    Sdp,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModelArg {
    Linear,
    Nonlinear,
}

/// The design point of `eval` and `simulate`: a study file's base, parameters set on top,
/// the speed and the road class.
#[derive(Debug, Args)]
pub struct PointArgs {
    /// Take the base parameters (and solver settings) from a study file.
    #[arg(long, value_name = "FILE")]
    pub study: Option<PathBuf>,
    /// Set a parameter, e.g. `--set vehicle.sprung_mass=1200` (repeatable). `ridelab keys`
    /// lists every key with its unit, default and valid range.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Forward speed in m/s: short for `--set road.velocity=V`.
    #[arg(long, value_name = "V", allow_negative_numbers = true)]
    pub velocity: Option<String>,
    /// ISO 8608 road class A-H: sets road.variance so that the first-order road of
    /// road.roughness matches the class's spatial PSD (docs/model.md section 4).
    #[arg(long, value_name = "CLASS")]
    pub road_class: Option<String>,
    /// The comfort measure rho1 weights: raw (E[y1''^2], the paper's) or iso2631 (the ISO
    /// 2631-1 Wk-weighted acceleration: frequency-shaped optimal control, whose controller
    /// runs the Wk filter); short for `--set weights.comfort=...`.
    #[arg(long, value_name = "MEASURE")]
    pub comfort: Option<String>,
}

impl PointArgs {
    /// The parameters and equivalent-linearization settings of the point.
    pub fn params(&self) -> Result<(Params, Settings)> {
        let (mut params, settings) = match &self.study {
            Some(path) => crate::study_base(path)?,
            None => (Params::default(), Settings::default()),
        };
        for a in &self.set {
            apply_assignment(&mut params, a)?;
        }
        if let Some(v) = &self.velocity {
            params.set("road.velocity", finite("road.velocity", v)?)?;
        }
        apply_road_class(&mut params, self.road_class.as_deref(), &self.set)?;
        if let Some(c) = &self.comfort {
            params.weights.comfort = comfort(c)?;
        }
        Ok((params, settings))
    }
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub point: PointArgs,
    #[arg(long, value_enum, default_value = "active")]
    pub control: ControlArg,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub model: ModelArg,
    /// Relative change of the equivalent coefficients at which the iteration stops.
    #[arg(long, value_name = "TOL", allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// Iteration limit of the equivalent linearization.
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<usize>,
    /// With `--control constrained`: an upper limit on an RMS value in SI units
    /// (repeatable): rms_stroke [m], rms_tyre_deflection [m], rms_control_force [N];
    /// dynamic_load_ratio [-] and lift_off_probability [-] limit the tyre deflection they
    /// correspond to (ratio = k_t sigma_t / ((M + m) g), lift-off = Phi(-1 / ratio)).
    #[arg(long = "limit", value_name = "METRIC=VALUE")]
    pub limit: Vec<String>,
    /// With `--control constrained`: how the constrained optimum is found.
    #[arg(long, value_enum)]
    pub method: Option<MethodArg>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The `--limit`s, checked against the control they need.
fn limits(args: &EvalArgs, params: &Params) -> Result<Option<Limits>> {
    let constrained = matches!(args.control, ControlArg::Constrained);
    if !constrained {
        if let Some(l) = args.limit.first() {
            bail!("`--limit {l}` needs `--control constrained`");
        }
        if args.method.is_some() {
            bail!("`--method` needs `--control constrained`");
        }
        return Ok(None);
    }
    if args.limit.is_empty() {
        bail!(
            "`--control constrained` needs at least one `--limit METRIC=VALUE` (METRIC one of \
             {})",
            LIMITED.join(", ")
        );
    }
    let mut limits = Limits::default();
    for a in &args.limit {
        let Some((name, value)) = a.split_once('=') else {
            bail!("`--limit {a}`: expected METRIC=VALUE, e.g. rms_stroke=0.0025");
        };
        let name = name.trim();
        let value = finite(name, value)?;
        match name {
            // Road holding as the engineers state it, in the tyre deflection it limits:
            // ratio = k_t sigma_t / ((M + m) g), lift-off = Phi(-1 / ratio).
            "dynamic_load_ratio" | "lift_off_probability" => {
                let ratio = if name == "lift_off_probability" {
                    ridelab_model::iso::load_ratio_of_lift_off(value).with_context(|| {
                        format!("`--limit {a}`: expected a lift-off probability in (0, 0.5)")
                    })?
                } else {
                    value
                };
                let v = &params.vehicle;
                let load = (v.sprung_mass + v.unsprung_mass) * ridelab_model::iso::GRAVITY;
                limits.set("rms_tyre_deflection", ratio * load / v.tyre_stiffness)?;
            }
            "rms_weighted_acceleration" => bail!(
                "`--limit {a}`: the constrained design limits second moments of the vehicle's \
                 state (rms_stroke, rms_tyre_deflection, rms_control_force, and through them \
                 dynamic_load_ratio and lift_off_probability); the Wk-weighted acceleration \
                 is a limit of `ridelab optimize-passive`, or an objective of \
                 `--comfort iso2631`"
            ),
            _ => limits.set(name, value)?,
        }
    }
    Ok(Some(limits))
}

/// Parses `KEY=VALUE` and applies it.
pub fn apply_assignment(params: &mut Params, assignment: &str) -> Result<()> {
    let Some((key, value)) = assignment.split_once('=') else {
        bail!("`--set {assignment}`: expected KEY=VALUE, e.g. vehicle.sprung_mass=1000");
    };
    let key = key.trim();
    if key == "weights.comfort" {
        params.weights.comfort = comfort(value)?;
        return Ok(());
    }
    params.set(key, finite(key, value)?)?;
    Ok(())
}

/// The comfort measure named `value` (`raw` or `iso2631`).
fn comfort(value: &str) -> Result<Comfort> {
    Comfort::parse(value.trim()).with_context(|| {
        format!(
            "`weights.comfort`: `{}` is not a comfort measure; expected raw (the paper's \
             E[y1''^2]) or iso2631 (ISO 2631-1 Wk-weighted)",
            value.trim()
        )
    })
}

/// Sets road.variance from an ISO 8608 class, at the parameters' roughness; giving the
/// variance too is an error.
fn apply_road_class(params: &mut Params, class: Option<&str>, sets: &[String]) -> Result<()> {
    let Some(class) = class else {
        return Ok(());
    };
    if sets.iter().any(|a| {
        a.split_once('=')
            .is_some_and(|(k, _)| k.trim() == "road.variance")
    }) {
        bail!("`--road-class {class}` sets road.variance: give one of the two, not both");
    }
    let variance = ridelab_model::road::iso_8608_variance(class, params.road.roughness)
        .with_context(|| {
            format!("`--road-class {class}`: expected an ISO 8608 class, A, B, C, D, E, F, G or H")
        })?;
    params.set("road.variance", variance)?;
    Ok(())
}

/// The finite number `value` of `key`.
fn finite(key: &str, value: &str) -> Result<f64> {
    let value = value.trim();
    value
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("`{key}`: `{value}` is not a finite number"))
}

pub fn run(args: &EvalArgs) -> Result<ExitCode> {
    let (params, mut settings) = args.point.params()?;
    if let Some(t) = args.tolerance {
        settings.tolerance = t;
    }
    if let Some(n) = args.max_iterations {
        settings.max_iterations = n;
    }
    let control = match args.control {
        ControlArg::Passive => Control::Passive,
        ControlArg::Active | ControlArg::Constrained => Control::Active,
    };
    let model = match args.model {
        ModelArg::Linear => ModelKind::Linear,
        ModelArg::Nonlinear => ModelKind::Nonlinear,
    };
    if let Some(limits) = limits(args, &params)? {
        return run_constrained(args, &params, model, &limits, &settings);
    }
    let e = evaluate(&params, control, model, &settings)?;
    if args.json {
        out!("{}", serde_json::to_string_pretty(&to_json(&e))?);
    } else {
        out!("{}", table(&e).trim_end());
    }
    if e.report.converged() {
        Ok(ExitCode::SUCCESS)
    } else {
        say!(
            "warning: the equivalent linearization did not converge in {} iterations (last \
             relative change {:e}); the result is not a fixed point{}",
            e.report.iterations,
            e.report.last_change(),
            e.report
                .reason()
                .map_or_else(String::new, |r| format!(": {r}"))
        );
        Ok(ExitCode::from(crate::EXIT_NOT_CONVERGED))
    }
}

/// `eval --control constrained`: a result only when the iteration converged (a design
/// that is not a fixed point does not meet its limits).
fn run_constrained(
    args: &EvalArgs,
    params: &Params,
    model: ModelKind,
    limits: &Limits,
    settings: &Settings,
) -> Result<ExitCode> {
    let method = match args.method {
        None | Some(MethodArg::Dual) => Method::Dual,
        Some(MethodArg::Sdp) => Method::Sdp,
    };
    let c = evaluate_constrained(params, model, limits, method, settings)?;
    let e = &c.evaluation;
    if !e.report.converged() {
        say!(
            "error: the constrained design's equivalent linearization did not converge in {} \
             iterations (last relative change {:e}): no result",
            e.report.iterations,
            e.report.last_change()
        );
        return Ok(ExitCode::from(crate::EXIT_NOT_CONVERGED));
    }
    if args.json {
        out!("{}", serde_json::to_string_pretty(&constrained_json(&c))?);
    } else {
        let mut t = table(e).replacen("active control", "constrained control", 1);
        t.push_str(&limits_table(&c));
        out!("{}", t.trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

/// `(name, limit, achieved, active)` of each limit that is set.
fn limit_rows(c: &ConstrainedEvaluation) -> Vec<(&'static str, f64, f64, bool)> {
    let m = &c.evaluation.metrics;
    let achieved = [
        m.rms_stroke(),
        m.rms_tyre_deflection(),
        m.rms_control_force(),
    ];
    let multiplier = [c.multipliers.rho2, c.multipliers.rho3, c.multipliers.rho_u];
    c.limits
        .values()
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (LIMITED[i], v, achieved[i], multiplier[i] > 0.0)))
        .collect()
}

/// The JSON of `eval --control constrained --json`: that of `eval --json`, with `control`
/// "constrained", `objective`, `limits` and `multipliers`.
fn constrained_json(c: &ConstrainedEvaluation) -> Value {
    let mut o = match to_json(&c.evaluation) {
        Value::Object(o) => o,
        _ => unreachable!("to_json returns an object"),
    };
    o.insert("control".into(), json!("constrained"));
    o.insert(
        "method".into(),
        json!(match c.method {
            Method::Dual => "dual",
            Method::Sdp => "sdp",
        }),
    );
    o.insert("objective".into(), json!(c.objective));
    let mut limits = Map::new();
    for (name, value, achieved, active) in limit_rows(c) {
        limits.insert(
            name.into(),
            json!({ "value": value, "achieved": achieved, "active": active }),
        );
    }
    o.insert("limits".into(), Value::Object(limits));
    let mut m = Map::new();
    m.insert("rho2".into(), json!(c.multipliers.rho2));
    m.insert("rho3".into(), json!(c.multipliers.rho3));
    if c.limits.control_force.is_some() {
        m.insert("rho_u".into(), json!(c.multipliers.rho_u));
    }
    o.insert("multipliers".into(), Value::Object(m));
    Value::Object(o)
}

fn limits_table(c: &ConstrainedEvaluation) -> String {
    let mut s = format!(
        "\n  constrained design: objective rho1 J1 + rho4 J4 = {:.6e}\n",
        c.objective
    );
    s.push_str(&format!(
        "  {:<22} {:>14} {:>14}  {}\n",
        "limit", "value", "achieved", "active"
    ));
    for (name, value, achieved, active) in limit_rows(c) {
        s.push_str(&format!(
            "  {name:<22} {value:>14.6e} {achieved:>14.6e}  {}\n",
            if active { "yes" } else { "no" }
        ));
    }
    s.push_str(&format!(
        "  multipliers: rho2 = {:.6e}, rho3 = {:.6e}, rho_u = {:.6e}\n",
        c.multipliers.rho2, c.multipliers.rho3, c.multipliers.rho_u
    ));
    s
}

fn number(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

/// The JSON object of one evaluation (the contract of `ridelab eval --json`).
pub fn to_json(e: &Evaluation) -> Value {
    let mut o = Map::new();
    let named = e.named_values();
    let get = |k: &str| named.iter().find(|(n, _)| *n == k).and_then(|(_, v)| *v);
    o.insert("velocity".into(), number(get("velocity")));
    o.insert("control".into(), json!(e.control.name()));
    o.insert("model".into(), json!(e.model.name()));
    for (k, v) in &named {
        if !matches!(*k, "velocity" | "c_eq" | "c_h" | "k_h") {
            o.insert((*k).into(), number(*v));
        }
    }
    o.insert("gain".into(), json!(e.gain.to_vec()));
    o.insert("comfort".into(), json!(e.params.weights.comfort.name()));
    if let Some(f) = &e.filter_gain {
        // A frequency-shaped design: u = -gain . x - filter_gain . x_f.
        o.insert("filter_gain".into(), json!(f.to_vec()));
    }
    o.insert(
        "equivalent".into(),
        json!({ "c_eq": number(get("c_eq")), "c_h": number(get("c_h")), "k_h": number(get("k_h")) }),
    );
    o.insert("iterations".into(), json!(e.report.iterations));
    o.insert("converged".into(), json!(e.report.converged()));
    o.insert("last_change".into(), json!(e.report.last_change()));
    // The solves of the pass that decided: their worst status and largest residual.
    let status = match e.report.solver.status {
        ridelab_solver::Status::Converged => "converged",
        ridelab_solver::Status::Inaccurate => "inaccurate",
        _ => "max_iterations",
    };
    o.insert(
        "solver".into(),
        json!({ "status": status, "residual": e.report.solver.residual }),
    );
    let cov: Vec<Vec<f64>> = (0..e.covariance.nrows())
        .map(|r| e.covariance.row(r).iter().copied().collect())
        .collect();
    o.insert("covariance".into(), json!(cov));
    Value::Object(o)
}

fn table(e: &Evaluation) -> String {
    let m = &e.metrics;
    let mut s = String::new();
    let p = &e.params;
    s.push_str(&format!(
        "ridelab eval: {} control, {} model, V = {} m/s\n\n",
        e.control.name(),
        e.model.name(),
        p.road.velocity
    ));
    let rms = [
        (
            "RMS sprung-mass acceleration",
            m.rms_acceleration(),
            "m/s^2",
        ),
        ("RMS suspension stroke", 1e3 * m.rms_stroke(), "mm"),
        ("RMS tyre deflection", 1e3 * m.rms_tyre_deflection(), "mm"),
        ("RMS control force", m.rms_control_force(), "N"),
        (
            "RMS weighted acceleration",
            e.iso.rms_weighted_acceleration(),
            "m/s^2",
        ),
        ("dynamic load ratio", e.iso.dynamic_load_ratio, "-"),
    ];
    for (name, v, unit) in rms {
        s.push_str(&format!("  {name:<30} {v:>14.6}  {unit}\n"));
    }
    let indices = [
        ("J1 = E[y1''^2]", m.j1, "(m/s^2)^2"),
        ("J2 = E[q^2]", m.j2, "m^2"),
        ("J3 = E[(y2-h)^2]", m.j3, "m^2"),
        ("J4 = E[u^2]", m.j4, "N^2"),
        ("J", m.j, "-"),
    ];
    for (name, v, unit) in indices {
        s.push_str(&format!("  {name:<30} {v:>14.6e}  {unit}\n"));
    }
    s.push_str("\n  equivalent coefficients\n");
    s.push_str(&format!(
        "  {:<30} {:>14.6}  N s/m\n",
        "c_eq", e.equivalent.c_eq
    ));
    if p.hysteresis.alpha < 1.0 {
        s.push_str(&format!("  {:<30} {:>14.6}  -\n", "c_h", e.equivalent.c_h));
        s.push_str(&format!(
            "  {:<30} {:>14.6}  1/s\n",
            "k_h", e.equivalent.k_h
        ));
    } else {
        s.push_str("  c_h, k_h                       (hysteresis decoupled: alpha = 1)\n");
    }
    s.push_str("\n  gain K (u = -K x, x = y1, y1', y2, y2', z, h)\n  ");
    for k in e.gain {
        s.push_str(&format!("{k:>13.6e}"));
    }
    s.push_str(&format!(
        "\n\n  iterations {}, {} (last relative change {:.2e})\n",
        e.report.iterations,
        if e.report.converged() {
            "converged"
        } else {
            "NOT CONVERGED"
        },
        e.report.last_change()
    ));
    s
}
