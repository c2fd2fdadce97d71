//! `flexstage sim`: the virtual stage node on a SocketCAN interface, in real time.
//!
//! ```text
//! flexstage sim --iface vcan0 [--stage URDF] [--config FILE] [fault and run options]
//! ```
//!
//! The node config (`--config`, TOML) is documented in [`virtual_stage::config`]; the command-line
//! fault options override it. The node runs until Ctrl-C, until `--seconds` have passed, or
//! (with `--exit-on-nmt-stop`) until an NMT stop arrives, then prints its counters.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use can_driver::{CollisionPolicy, SocketCanTransport, Transport};

use virtual_stage::{NodeConfig, PhysicsModel, StageNode, StuckSensor};

/// Arguments of `flexstage sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// CAN interface, e.g. vcan0.
    #[arg(long, value_name = "IFACE")]
    pub iface: String,
    /// Stage description (URDF with flexstage extensions); default: the shipped 3-PRR stage.
    #[arg(long, value_name = "URDF")]
    pub stage: Option<PathBuf>,
    /// Node configuration (TOML); default: the documented defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Node id, 1..=63 (overrides the config; its fifth and sixth PDOs and packed frames use
    /// the ids of node id + 64).
    #[arg(long, value_name = "ID", value_parser = super::whole::<u8>(1, 63), allow_hyphen_values = true)]
    pub node_id: Option<u8>,
    /// Physics model: coupled (rapier) or uncoupled (per-axis PEA) (overrides the config).
    #[arg(long, value_name = "MODEL", value_parser = parse_model)]
    pub physics: Option<PhysicsModel>,
    /// Rapier solver substeps of the coupled model (overrides the config; 8 with
    /// `--pgs-iterations 4` is ≈ 5× cheaper than the default 32 × 8, for real time at kHz rates).
    #[arg(long, value_name = "N", value_parser = super::at_least::<usize>(1), allow_hyphen_values = true)]
    pub solver_substeps: Option<usize>,
    /// Rapier PGS iterations per substep (overrides the config).
    #[arg(long, value_name = "N", value_parser = super::at_least::<usize>(1), allow_hyphen_values = true)]
    pub pgs_iterations: Option<usize>,
    /// Longest RK4 substep of the uncoupled model, s (overrides the config; default 5e-6,
    /// 2e-5 is 4× cheaper, for real time under emulation).
    #[arg(long, value_name = "S", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub rk4_substep: Option<f64>,
    /// Go operational at boot, without waiting for NMT start.
    #[arg(long)]
    pub start_operational: bool,
    /// Answer each SYNC with one CAN FD PACKED_READINGS frame instead of one AXIS_READING
    /// per axis, the layout `flexstage run` uses by default (overrides the config; the
    /// interface must be CAN FD capable: `ip link set vcan0 mtu 72`).
    #[arg(long)]
    pub packed_readings: bool,
    /// What a frame on one of the node's own transmit ids from another sender does (EMCY
    /// 0x8150 either way): `stop` latches every axis in Fault and ramps it to rest while an
    /// output is enabled; `alarm` only reports it (overrides the config).
    #[arg(long, value_name = "POLICY")]
    pub on_id_collision: Option<CollisionPolicy>,
    /// Probability that a reading frame is dropped, 0..=1.
    #[arg(long, value_name = "P", value_parser = super::non_negative_f64(), allow_hyphen_values = true)]
    pub drop_rate: Option<f64>,
    /// Extra delay of every reading, s.
    #[arg(long, value_name = "S", value_parser = super::non_negative_f64(), allow_hyphen_values = true)]
    pub reading_delay: Option<f64>,
    /// A stuck sensor: AXIS:CYCLE (the axis holds its reading after that cycle).
    #[arg(long, value_name = "AXIS:CYCLE", value_parser = parse_stuck, allow_hyphen_values = true)]
    pub stuck_sensor: Option<StuckSensor>,
    /// Send nothing at all from this cycle on.
    #[arg(long, value_name = "N", value_parser = super::at_least::<u64>(0), allow_hyphen_values = true)]
    pub silent_after: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub seconds: Option<f64>,
    /// Exit when an NMT stop arrives (for scripted runs).
    #[arg(long)]
    pub exit_on_nmt_stop: bool,
}

/// Parses `coupled` or `uncoupled` (for clap).
pub(crate) fn parse_model(s: &str) -> Result<PhysicsModel, String> {
    match s {
        "coupled" => Ok(PhysicsModel::Coupled),
        "uncoupled" => Ok(PhysicsModel::Uncoupled),
        _ => Err(format!("{s:?} is not a physics model (coupled, uncoupled)")),
    }
}

fn parse_stuck(s: &str) -> Result<StuckSensor, String> {
    let (a, c) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?} is not AXIS:CYCLE"))?;
    Ok(StuckSensor {
        axis: a
            .trim()
            .parse()
            .map_err(|e| format!("axis {a:?} in {s:?}: {e}"))?,
        after_cycle: c
            .trim()
            .parse()
            .map_err(|e| format!("cycle {c:?} in {s:?}: {e}"))?,
    })
}

/// Reads a node config file (TOML), naming the file in errors.
pub(crate) fn read_node_config(path: &std::path::Path) -> Result<NodeConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading node config {}", path.display()))?;
    NodeConfig::from_toml_str(&text).with_context(|| format!("node config {}", path.display()))
}

/// The node config: the file (or the defaults), then the command-line overrides, validated.
pub fn load_config(args: &SimArgs) -> Result<NodeConfig> {
    let mut config = match &args.config {
        Some(path) => read_node_config(path)?,
        None => NodeConfig::default(),
    };
    if let Some(id) = args.node_id {
        config.node_id = id;
    }
    if let Some(m) = args.physics {
        config.physics.model = m;
    }
    if let Some(n) = args.solver_substeps {
        config.physics.solver_substeps = n;
    }
    if let Some(n) = args.pgs_iterations {
        config.physics.pgs_iterations = n;
    }
    if let Some(s) = args.rk4_substep {
        config.physics.rk4_substep_s = s;
    }
    if args.start_operational {
        config.start_operational = true;
    }
    if args.packed_readings {
        config.packed_readings = true;
    }
    if let Some(p) = args.on_id_collision {
        config.on_id_collision = p;
    }
    if let Some(p) = args.drop_rate {
        config.faults.drop_rate = p;
    }
    if let Some(d) = args.reading_delay {
        config.faults.reading_delay_s = d;
    }
    if let Some(s) = args.stuck_sensor {
        config.faults.stuck_sensor = Some(s);
    }
    if let Some(n) = args.silent_after {
        config.faults.silent_after_cycles = Some(n);
    }
    // Options of the other physics model would otherwise be ignored without a word.
    let (model, unused) = match config.physics.model {
        PhysicsModel::Coupled => (
            "coupled",
            vec![("--rk4-substep", args.rk4_substep.is_some())],
        ),
        PhysicsModel::Uncoupled => (
            "uncoupled",
            vec![
                ("--solver-substeps", args.solver_substeps.is_some()),
                ("--pgs-iterations", args.pgs_iterations.is_some()),
            ],
        ),
    };
    for (option, _) in unused.iter().filter(|(_, given)| *given) {
        eprintln!(
            "warning: {option} does not apply to the {model} physics model and is ignored \
             (--solver-substeps and --pgs-iterations are for coupled, --rk4-substep for uncoupled)"
        );
    }
    config
        .validate()
        .context("node config (with command-line options)")?;
    Ok(config)
}

/// Runs `flexstage sim`.
pub fn run(args: &SimArgs) -> Result<()> {
    let config = load_config(args)?;
    let stage = super::load_stage("--stage", args.stage.as_deref())?;
    if args.iface.is_empty() {
        bail!("--iface must name a CAN interface");
    }
    let transport = SocketCanTransport::open(&args.iface)
        .with_context(|| format!("opening CAN interface {}", args.iface))?;
    if config.packed_readings && !transport.supports_fd() {
        bail!(
            "{} is classical CAN; packed readings need CAN FD (`{}`)",
            args.iface,
            can_driver::errors::fd_hint(&args.iface)
        );
    }
    let mut node = StageNode::for_stage(transport, &stage, config)
        .context("building the virtual stage node")?;
    node.set_exit_on_nmt_stop(args.exit_on_nmt_stop);

    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    if let Some(s) = args.seconds {
        let flag = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(s));
            flag.store(true, Ordering::SeqCst);
        });
    }
    eprintln!(
        "flexstage sim: node {} on {} ({} physics, {} Hz expected, watchdog {} periods); Ctrl-C stops",
        config.node_id,
        args.iface,
        node.physics().name(),
        config.loop_rate_hz,
        config.command_watchdog_periods
    );
    let started = Instant::now();
    let result = node.run_realtime(&stop);
    let stats = node.stats();
    let volts = |v: Vec<f64>| {
        v.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!(
        "flexstage sim: ran {:.3} s, final state {}, outputs [{}] V (rest [{}] V)",
        started.elapsed().as_secs_f64(),
        node.state().name(),
        volts(node.output_voltages_v()),
        volts(node.rest_voltages_v())
    );
    println!("{stats}");
    result.context("running the virtual stage node")?;
    Ok(())
}
