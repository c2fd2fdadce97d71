//! `flexstage`: controller for piezo-driven parallel flexure stages on a CAN bus.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use flexstage::cli;

/// flexstage: robust sliding-mode control of piezo flexure stages over CAN.
#[derive(Debug, Parser)]
#[command(name = "flexstage", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The virtual stage and the controller in one process, in simulated time (no hardware).
    Demo(cli::demo::DemoArgs),
    /// Reproduce the seed paper's one-axis simulation (Liaw et al. 2005, Section VI).
    Reproduce(cli::reproduce::ReproduceArgs),
    /// Plan a multi-axis tool-space trajectory and map it to checked axis references.
    Plan(cli::plan::PlanArgs),
    /// Run a plan on a stage over CAN: one sliding-mode loop per axis.
    Run(cli::run::RunArgs),
    /// Run the virtual stage node: a simulated stage that speaks the protocol on IFACE.
    Sim(cli::sim::SimArgs),
    /// Decode live CAN traffic into meaning; flags sequence gaps and error frames.
    Monitor(cli::can::MonitorArgs),
    /// Worst-case bus load of a cycle layout (with bit stuffing), and whether it fits.
    BusLoad(cli::can::BusLoadArgs),
    /// Read or write an object of a node by CiA 301 SDO (`sdo --iface vcan0 --node 1 read 0x1018:02`).
    Sdo(cli::sdo::SdoArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Reproduce(a) => cli::reproduce::run_cmd(a),
        Command::Plan(a) => cli::plan::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Sim(a) => cli::sim::run(a),
        Command::Monitor(a) => cli::can::monitor(a),
        Command::BusLoad(a) => cli::can::bus_load_cmd(a),
        Command::Sdo(a) => cli::sdo::sdo(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each once: some errors already print their source in their own
/// message, so a cause whose text is already shown is not repeated.
fn chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}
