//! The `ridelab` command line: argument parsing, progress and I/O; nothing numerical.

/// `println!` that ignores a closed stdout (e.g. `ridelab check STUDY | head`): the work
/// is done either way, and a broken pipe must not become a panic.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `eprintln!` that ignores a closed stderr (e.g. `ridelab run STUDY 2>&1 | true`).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

mod eval;
mod figures;
mod keys;
mod optimize;
mod outdir;
mod run;
mod simulate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Exit code of bad input or a failed solve.
pub const EXIT_ERROR: u8 = 1;
/// Exit code of a result whose iteration did not converge (printed, but not a fixed point).
pub const EXIT_NOT_CONVERGED: u8 = 3;

/// Stochastic design of vehicle suspensions: equivalent linearization, optimal control and
/// design-space studies of a quarter car with non-linear passive elements.
#[derive(Debug, Parser)]
#[command(name = "ridelab", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate one design point by the covariance method.
    Eval(eval::EvalArgs),
    /// Run a study: evaluate its points in parallel, write results.csv, the Pareto
    /// tables, figures (SVG, PNG), index.html and manifest.json.
    Run(run::RunArgs),
    /// Validate a study file without running it and print its plan.
    Check(run::CheckArgs),
    /// Merge the shard directories of a study run with `--shard I/N` into what the
    /// unsharded run writes.
    Merge(run::MergeArgs),
    /// Simulate one design point by Monte Carlo (the full non-linear model on a random road)
    /// and compare it with its equivalent linearization.
    Simulate(simulate::SimulateArgs),
    /// List every parameter key with its unit, default, valid range and meaning.
    Keys(keys::KeysArgs),
    /// Find the best passive suspension: minimize J (or the RMS acceleration under limits)
    /// over parameters within bounds.
    OptimizePassive(optimize::OptimizePassiveArgs),
    /// Fit the Bouc-Wen spring to a measured force-deflection record (CSV).
    FitHysteresis(optimize::FitHysteresisArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(args) => eval::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Check(args) => run::check(&args),
        Command::Merge(args) => run::merge(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Keys(args) => keys::run(&args),
        Command::OptimizePassive(args) => optimize::optimize(&args),
        Command::FitHysteresis(args) => optimize::fit(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            say!("error: {}", message(&e));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

/// Base parameters and settings of a study file.
fn study_base(
    path: &std::path::Path,
) -> anyhow::Result<(ridelab_model::Params, ridelab_model::Settings)> {
    let loaded = run::load(path)?;
    Ok((loaded.study.base, loaded.study.settings))
}

/// The error and its causes on one line. Library errors already include their source in
/// their own message, so a cause whose text is already there is not repeated.
fn message(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}
