//! `flexstage`: controller for piezo-driven parallel flexure stages on a CAN bus.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use manipulator::cli;

/// flexstage: robust sliding-mode control of piezo flexure stages over CAN.
#[derive(Debug, Parser)]
#[command(name = "flexstage", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce the seed paper's one-axis simulation (Liaw et al. 2005, Section VI).
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Decode live CAN traffic into meaning; flags sequence gaps and error frames.
    Monitor(cli::can::MonitorArgs),
    /// Worst-case bus load of a cycle layout (with bit stuffing), and whether it fits.
    BusLoad(cli::can::BusLoadArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Reproduce(a) => cli::reproduce::run_cmd(a),
        Command::Monitor(a) => cli::can::monitor(a),
        Command::BusLoad(a) => cli::can::bus_load_cmd(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
