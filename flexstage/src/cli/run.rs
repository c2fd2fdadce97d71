//! `flexstage run`: the controller runtime over SocketCAN, in real time.
//!
//! Before motion it plans and checks the plan, the bus load at `--bitrate` and each axis's
//! sampled law at `--rate`; then it finds the stage node, configures and enables it, and runs
//! one sliding-mode loop per axis, paced on the monotonic clock. Ctrl-C stops safely.
//!
//! Outputs in `--out DIR`: `summary.json`, `trace.csv`, `candump.log` (replay with
//! `canplayer -I candump.log`), `tool_path.png`, `axis_error.png`. They are written also when
//! the run stops early; the command then exits with an error naming the reason. `--out` is
//! checked before anything else ([`crate::output_dir`]) and replaced as a whole at the end.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use anyhow::{Context, Result, bail};
use can_driver::{CollisionPolicy, NodeId, SocketCanTransport, Transport};
use indicatif::{ProgressBar, ProgressStyle};

use crate::output_dir::OutputDir;
use crate::run_output::RunOutput;
use manipulator::planner::Plan;
use manipulator::runtime::{
    BusLayout, Controller, RealtimeConfig, RunState, RuntimeConfig, StopReason, prepare,
    run_realtime,
};

use super::positive_f64;

/// Arguments of `flexstage run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// CAN interface (e.g. vcan0).
    #[arg(long, value_name = "IFACE")]
    pub iface: String,
    /// Plan file (TOML), see models/plans/.
    #[arg(value_name = "PLAN.toml")]
    pub plan: PathBuf,
    /// Stage description (URDF); default: the embedded models/stages/flexstage_3prr.urdf.
    #[arg(long, value_name = "URDF")]
    pub stage: Option<PathBuf>,
    /// Control loop rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 2000.0, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub rate: f64,
    /// Arbitration bit rate of the bus, bit/s (vcan has none; the load check uses this).
    #[arg(long, value_name = "BPS", default_value_t = 1e6, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub bitrate: f64,
    /// CAN FD data bit rate of the packed layout, bit/s (the interface must be CAN FD
    /// capable: `ip link set vcan0 mtu 72`).
    #[arg(long, value_name = "BPS", default_value_t = 5e6, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub fd_data_bitrate: f64,
    /// Classical CAN: one frame per axis and direction. At 1 Mbit/s this carries three axes
    /// up to about 1.2 kHz; pair it with `--rate 1000 --jerk-psd 1 --target-hz 250`.
    #[arg(long, conflicts_with = "fd_data_bitrate")]
    pub classical: bool,
    /// Law tuning.
    #[command(flatten)]
    pub law: super::law::LawArgs,
    /// Node id of the stage, 1..=63 (its fifth and sixth PDOs and packed frames use the ids
    /// of node id + 64).
    #[arg(long, default_value_t = 1, value_parser = super::whole::<u8>(1, 63), allow_hyphen_values = true)]
    pub node: u8,
    /// Consecutive missed readings of an axis ridden through (command held); one more stops.
    /// At most 126: a reading's 8-bit cycle number tells apart 127 cycles ahead.
    #[arg(long, default_value_t = 5, value_parser = super::whole::<u32>(0, u64::from(manipulator::runtime::MAX_CONSECUTIVE_MISSED)), allow_hyphen_values = true)]
    pub max_missed: u32,
    /// Largest tolerated tracking error of any axis, µm.
    #[arg(long, value_name = "UM", default_value_t = 5.0, value_parser = positive_f64(), allow_hyphen_values = true)]
    pub max_error_um: f64,
    /// What a frame on one of the controller's own ids (NMT, SYNC, its heartbeat, the
    /// node's SDO request and command channels) from another sender does: `stop` stops the
    /// run safely and names the id and the cycle (during the bring-up: refuses the start);
    /// `alarm` counts it and goes on.
    #[arg(long, value_name = "POLICY", default_value_t = CollisionPolicy::SafeStop)]
    pub on_id_collision: CollisionPolicy,
    /// Output directory (replaced as a whole when the run ends; see --force).
    #[arg(long, value_name = "DIR", default_value = "out/run")]
    pub out: PathBuf,
    /// Replace --out even if it is a non-empty directory flexstage did not write (or another
    /// command's output): everything in it is deleted.
    #[arg(long)]
    pub force: bool,
}

/// The runtime configuration `args` ask for (the node id checked, the layout from
/// `--classical`).
fn runtime_config(args: &RunArgs) -> Result<RuntimeConfig> {
    let node = NodeId::new(args.node)
        .with_context(|| format!("node id {} is outside 1..=63", args.node))?;
    let mut config = RuntimeConfig {
        rate_hz: args.rate,
        bitrate_bps: args.bitrate,
        layout: if args.classical {
            BusLayout::Classical
        } else {
            BusLayout::Fd {
                data_bitrate_bps: args.fd_data_bitrate,
            }
        },
        node,
        max_consecutive_missed: args.max_missed,
        max_tracking_error_m: args.max_error_um * 1e-6,
        log_iface: args.iface.clone(),
        on_id_collision: args.on_id_collision,
        ..RuntimeConfig::default()
    };
    args.law.apply(&mut config);
    Ok(config)
}

/// Opens `--iface`; refuses a classical interface for the packed (CAN FD) layout.
fn open_transport(args: &RunArgs) -> Result<SocketCanTransport> {
    let transport =
        SocketCanTransport::open(&args.iface).with_context(|| format!("opening {}", args.iface))?;
    if !args.classical && !transport.supports_fd() {
        bail!(
            "{} is classical CAN; the packed layout needs CAN FD (`{}`), \
             or run with --classical --rate 1000 --jerk-psd 1 --target-hz 250",
            args.iface,
            can_driver::errors::fd_hint(&args.iface)
        );
    }
    Ok(transport)
}

/// The progress bar of the loop, `total` cycles long.
fn progress_bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("run {bar:40} {pos}/{len} cycles ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// The command's result from how the run ended: success only for a completed run.
fn outcome(state: RunState) -> Result<()> {
    match state {
        RunState::Stopped(StopReason::Completed) => Ok(()),
        RunState::Stopped(reason) => bail!("run stopped safely: {reason}"),
        RunState::Running | RunState::Starting => bail!("run ended before its last cycle"),
    }
}

/// Runs `flexstage run`.
pub fn run(args: &RunArgs) -> Result<()> {
    // Refused before the plan is checked and before anything moves.
    let out = OutputDir::check(&args.out, "run", args.force)?;
    if !args.classical {
        super::check_fd_bitrates(args.bitrate, args.fd_data_bitrate)?;
    }
    let stage = super::load_stage("--stage", args.stage.as_deref())?;
    let plan = Plan::from_file(&args.plan)?;
    let config = runtime_config(args)?;
    let prep = prepare(&plan, &stage, &config)
        .with_context(|| format!("refused before motion: {}", args.plan.display()))?;
    println!(
        "preflight: {} cycles at {} Hz, bus load {:.1} %, worst law spectral radius {:.4}",
        prep.total_cycles(),
        config.rate_hz,
        prep.bus.load * 100.0,
        prep.stability_radius.iter().fold(0.0f64, |a, b| a.max(*b))
    );
    let transport = open_transport(args)?;
    let (output, streams) = RunOutput::open(&out)?;
    let mut ctl = Controller::new(prep, transport, streams)?;
    let flag = ctl.stop_handle();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;

    let bar = progress_bar(ctl.total_cycles());
    let result = run_realtime(&mut ctl, &RealtimeConfig::default(), |k| {
        if k % 64 == 0 {
            bar.set_position(k);
        }
    });
    bar.finish_and_clear();
    let state = ctl.state().clone();
    let record = ctl.finish().context("writing the record")?;
    output.commit(&record).context("writing the record")?;
    print!("{}", record.summary.table());
    println!("results in {}", args.out.display());
    let report = result?;
    if report.overruns > 0 {
        println!(
            "pacing: {} cycles started more than one period late (worst {:.1} µs)",
            report.overruns,
            report.max_start_delay_s * 1e6
        );
    }
    outcome(state)
}
