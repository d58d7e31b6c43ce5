//! The `ridelab` command line: argument parsing, progress and I/O; nothing numerical.

use clap::Parser;

/// Stochastic design of vehicle suspensions: equivalent linearization, optimal control and
/// design-space studies of a quarter car with non-linear passive elements.
#[derive(Debug, Parser)]
#[command(name = "ridelab", version, about, long_about = None)]
struct Cli {}

fn main() {
    let _cli = Cli::parse();
}
