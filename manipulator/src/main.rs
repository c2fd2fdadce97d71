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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Reproduce(a) => cli::reproduce::run_cmd(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
