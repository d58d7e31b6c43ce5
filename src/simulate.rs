//! `ridelab simulate`: Monte Carlo of one design point (docs/model.md section 10) against its
//! equivalent linearization, as a readable table or one JSON object. The numerics are
//! `ridelab_sim`'s; this file parses, shows progress and prints.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use ridelab_model::{Control, Evaluation, ModelKind};
use ridelab_sim::{relative_difference, simulate_point, Generator, Settings, Simulation};
use serde_json::{json, Map, Value};

use crate::eval::{ModelArg, PointArgs};

/// The controls a simulation runs: the passive suspension, or the equivalent-linear
/// optimal controller's gain of the same point.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SimControlArg {
    Passive,
    Active,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub point: PointArgs,
    #[arg(long, value_enum, default_value = "active")]
    pub control: SimControlArg,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub model: ModelArg,
    /// Independent sample functions [default: 1000, the paper's].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub samples: Option<String>,
    /// Simulated time of each sample, burn-in included, s [default: 100].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub duration: Option<String>,
    /// Time left out of the statistics at the start of each sample, s [default: 10].
    #[arg(long = "burn-in", value_name = "T0", allow_negative_numbers = true)]
    pub burn_in: Option<String>,
    /// RK4 step, s [default: 0.01, the paper's].
    #[arg(long, value_name = "DT", allow_negative_numbers = true)]
    pub dt: Option<String>,
    /// Road generator: exact, fft or shinozuka [default: shinozuka, the paper's harmonic
    /// superposition; exact and fft are about 5x faster and not band-limited].
    #[arg(long, value_name = "GENERATOR")]
    pub road: Option<String>,
    /// Seed of the random streams (sample i uses stream i) [default: 0].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub seed: Option<String>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The finite number of an option.
fn number(name: &str, value: &str) -> Result<f64> {
    value
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .with_context(|| format!("`--{name}`: `{value}` is not a finite number"))
}

/// The whole number of an option.
fn count(name: &str, value: &str) -> Result<u64> {
    value
        .trim()
        .parse()
        .with_context(|| format!("`--{name}`: `{value}` is not a whole number >= 0"))
}

fn settings(args: &SimulateArgs) -> Result<Settings> {
    let mut s = Settings::default();
    if let Some(v) = &args.samples {
        s.samples = usize::try_from(count("samples", v)?).unwrap_or(usize::MAX);
    }
    if let Some(v) = &args.duration {
        s.duration = number("duration", v)?;
    }
    if let Some(v) = &args.burn_in {
        s.burn_in = number("burn-in", v)?;
    }
    if let Some(v) = &args.dt {
        s.dt = number("dt", v)?;
    }
    if let Some(v) = &args.seed {
        s.seed = count("seed", v)?;
    }
    if let Some(v) = &args.road {
        let Some(g) = Generator::from_name(v.trim()) else {
            bail!("`--road`: unknown generator `{v}` (expected exact, fft or shinozuka)");
        };
        s.generator = g;
    }
    Ok(s)
}

pub fn run(args: &SimulateArgs) -> Result<ExitCode> {
    let (params, el_settings) = args.point.params()?;
    let control = match args.control {
        SimControlArg::Passive => Control::Passive,
        SimControlArg::Active => Control::Active,
    };
    let model = match args.model {
        ModelArg::Linear => ModelKind::Linear,
        ModelArg::Nonlinear => ModelKind::Nonlinear,
    };
    let settings = settings(args)?;
    settings.validate()?;
    let total = settings.samples as u64 * settings.steps().0;
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent}% of {human_len} sample-steps (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    });
    let progress = |n: u64| {
        if let Some(b) = &bar {
            b.inc(n);
        }
    };
    let start = Instant::now();
    let (e, sim) = simulate_point(&params, control, model, &el_settings, &settings, &progress)?;
    let seconds = start.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if args.json {
        out!(
            "{}",
            serde_json::to_string_pretty(&to_json(&e, &sim, seconds))?
        );
    } else {
        out!("{}", table(&e, &sim, seconds).trim_end());
    }
    if e.report.converged() {
        Ok(ExitCode::SUCCESS)
    } else {
        say!(
            "warning: the equivalent linearization did not converge (its gain and start \
             covariance are not a fixed point){}",
            e.report
                .reason()
                .map_or_else(String::new, |r| format!(": {r}"))
        );
        Ok(ExitCode::from(crate::EXIT_NOT_CONVERGED))
    }
}

/// The four metrics of equivalent linearization, in the order of the simulation's.
fn el_metrics(e: &Evaluation) -> [f64; 4] {
    let m = &e.metrics;
    [
        m.rms_acceleration(),
        m.rms_stroke(),
        m.rms_tyre_deflection(),
        m.rms_control_force(),
    ]
}

/// The JSON object of one simulation (the contract of `ridelab simulate --json`).
pub fn to_json(e: &Evaluation, sim: &Simulation, seconds: f64) -> Value {
    let s = &sim.settings;
    let names = ridelab_sim::QUANTITIES;
    let est = sim.statistics.all();
    let el = el_metrics(e);
    let mut o = Map::new();
    o.insert("velocity".into(), json!(e.params.road.velocity));
    o.insert("control".into(), json!(e.control.name()));
    o.insert("model".into(), json!(e.model.name()));
    o.insert("generator".into(), json!(s.generator.name()));
    o.insert("samples".into(), json!(s.samples));
    o.insert("duration".into(), json!(s.duration));
    o.insert("burn_in".into(), json!(s.burn_in));
    o.insert("dt".into(), json!(s.dt));
    o.insert("seed".into(), json!(s.seed));
    for (name, e) in names.iter().zip(&est) {
        o.insert((*name).into(), json!(e.rms));
    }
    let ci: Map<String, Value> = names
        .iter()
        .zip(&est)
        .map(|(n, e)| ((*n).to_string(), json!(e.ci95)))
        .collect();
    o.insert("ci95".into(), Value::Object(ci));
    o.insert("road_target_rms".into(), json!(sim.road_variance.sqrt()));
    let el_map: Map<String, Value> = names
        .iter()
        .zip(el)
        .map(|(n, v)| ((*n).to_string(), json!(v)))
        .collect();
    o.insert("el".into(), Value::Object(el_map));
    let rel: Map<String, Value> = names
        .iter()
        .zip(est.iter().zip(el))
        .map(|(n, (mc, el))| {
            (
                (*n).to_string(),
                relative_difference(mc.rms, el).map_or(Value::Null, |v| json!(v)),
            )
        })
        .collect();
    o.insert("relative_difference".into(), Value::Object(rel));
    o.insert("drift".into(), json!(sim.drift.largest));
    o.insert("el_converged".into(), json!(e.report.converged()));
    o.insert("sample_steps".into(), json!(sim.sample_steps));
    o.insert("seconds".into(), json!(seconds));
    Value::Object(o)
}

fn table(e: &Evaluation, sim: &Simulation, seconds: f64) -> String {
    let s = &sim.settings;
    let mut t = format!(
        "ridelab simulate: {} control, {} model, V = {} m/s, road {}\n  {} samples of {} s \
         (burn-in {} s), dt = {} s, seed {}\n\n",
        e.control.name(),
        e.model.name(),
        e.params.road.velocity,
        s.generator.name(),
        s.samples,
        s.duration,
        s.burn_in,
        s.dt,
        s.seed
    );
    t.push_str(&format!(
        "  {:<30} {:>12} {:>11} {:>12} {:>9}\n",
        "", "Monte Carlo", "± 95%", "EL", "MC/EL-1"
    ));
    let rows = [
        ("RMS sprung-mass acceleration", 1.0, "m/s^2"),
        ("RMS suspension stroke", 1e3, "mm"),
        ("RMS tyre deflection", 1e3, "mm"),
        ("RMS control force", 1.0, "N"),
    ];
    let est = sim.statistics.all();
    for ((name, scale, unit), (mc, el)) in rows.iter().zip(est.iter().zip(el_metrics(e))) {
        let rel = relative_difference(mc.rms, el)
            .map_or("-".to_string(), |r| format!("{:+.3}%", 100.0 * r));
        t.push_str(&format!(
            "  {name:<30} {:>12.6} {:>11.2e} {:>12.6} {rel:>9}  {unit}\n",
            scale * mc.rms,
            scale * mc.ci95,
            scale * el
        ));
    }
    let road = est[4];
    t.push_str(&format!(
        "  {:<30} {:>12.6} {:>11.2e} {:>12.6} {:>9}  mm (target)\n",
        "RMS road height",
        1e3 * road.rms,
        1e3 * road.ci95,
        1e3 * sim.road_variance.sqrt(),
        format!(
            "{:+.3}%",
            100.0 * (road.rms / sim.road_variance.sqrt() - 1.0)
        )
    ));
    t.push_str(&format!(
        "\n  drift between the first and last quarter: {:.2} (in 95% half-widths)\n  {} \
         sample-steps in {:.2} s ({:.1} million per second)\n",
        sim.drift.largest,
        sim.sample_steps,
        seconds,
        sim.sample_steps as f64 / seconds.max(1e-9) / 1e6
    ));
    t
}
