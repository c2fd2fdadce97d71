//! `flexstage demo`: the virtual stage and the controller in one process, over the in-process
//! bus, in simulated time.
//!
//! Both sides run their production code paths — the same [`StageNode`] that `flexstage sim`
//! runs and the same [`Controller`] that `flexstage run` runs — and exchange byte-identical
//! frames through [`InProcessBus`] endpoints. A [`ManualClock`] is the only clock: per cycle k
//! the loop sets it to k·T, the controller sends SYNC, the node samples and answers, the
//! controller computes and sends its commands, and the node stores them for SYNC k+1.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use axis_control::{Coefficient, Num, PlantEstimate, bound_violations};
use can_driver::{BusConfig, InProcessBus, ManualClock};
use indicatif::{ProgressBar, ProgressStyle};

use crate::output_dir::OutputDir;
use crate::run_output::RunOutput;
use manipulator::planner::Plan;
use manipulator::runtime::{BusLayout, Controller, RuntimeConfig, prepare};
use manipulator::stage::{PlanarStage, actuator_attribute_pos};
use virtual_stage::{NodeConfig, PhysicsModel, StageNode};

/// The shipped plan the demo runs by default.
const DEFAULT_PLAN: &str = include_str!("../../../models/plans/quintic_50um.toml");

/// Arguments of `flexstage demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Plan file (TOML); default: the embedded models/plans/quintic_50um.toml.
    #[arg(long, value_name = "PLAN.toml")]
    pub plan: Option<PathBuf>,
    /// Stage description (URDF); default: the embedded 3-PRR stage.
    #[arg(long, value_name = "URDF")]
    pub stage: Option<PathBuf>,
    /// Control loop rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 2000.0, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub rate: f64,
    /// Stage physics: `coupled` (each PEA on the rapier mechanism) or `uncoupled` (per-axis
    /// PEAs); default coupled, or the `--stage-config` file's model.
    #[arg(long, value_name = "MODEL", value_parser = super::sim::parse_model)]
    pub physics: Option<PhysicsModel>,
    /// The stage the virtual node simulates, when it differs from the description the
    /// controller plans and tunes with (`--stage`): a robustness test against model error.
    #[arg(long, value_name = "URDF")]
    pub sim_stage: Option<PathBuf>,
    /// Virtual stage configuration (the TOML of `flexstage sim --config`: sensor, hysteresis,
    /// physics, faults). Default: the node defaults with an 8 × 4 rapier solver.
    #[arg(long, value_name = "FILE")]
    pub stage_config: Option<PathBuf>,
    /// Arbitration bit rate the bus-load check assumes, bit/s (the in-process bus carries the
    /// frames without one; at the defaults the packed layout fits three axes up to 2971 Hz).
    #[arg(long, value_name = "BPS", default_value_t = 1e6, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub bitrate: f64,
    /// CAN FD data bit rate the bus-load check assumes for the packed layout, bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 5e6, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub fd_data_bitrate: f64,
    /// Law tuning.
    #[command(flatten)]
    pub law: super::law::LawArgs,
    /// Output directory (replaced as a whole when the run ends; see --force).
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    pub out: PathBuf,
    /// Replace --out even if it is a non-empty directory flexstage did not write (or another
    /// command's output): everything in it is deleted.
    #[arg(long)]
    pub force: bool,
    /// Refuse to run (exit non-zero, write nothing) when a drive constant of `--sim-stage` lies
    /// outside the bounds (12) the controller derives from `--stage` and `--uncertainty`;
    /// without it that is a warning.
    #[arg(long, requires = "sim_stage")]
    pub strict: bool,
}

/// Each drive constant (m, b, k of eq. (8)) of the simulated stage outside the bounds (12) the
/// controller derives from the stage it tunes with, one line each, in the words of `reproduce`:
/// `--sim-stage FILE:LINE:COL: axis `act_1`: k = … differs from its estimate …`.
fn sim_stage_outside_bounds(
    stage: &PlanarStage,
    sim_stage: &PlanarStage,
    config: &RuntimeConfig,
    sim_path: &Path,
) -> Vec<String> {
    let text = std::fs::read_to_string(sim_path).unwrap_or_default();
    let mut lines = Vec::new();
    for (i, leg) in stage.legs.iter().enumerate() {
        let Some(sim) = sim_stage
            .legs
            .iter()
            .find(|s| s.actuator == leg.actuator)
            .or_else(|| sim_stage.legs.get(i))
        else {
            continue;
        };
        let law = config.law.law_config(&leg.drive);
        let plant = PlantEstimate {
            m: sim.drive.m_v_s2_per_m,
            b: sim.drive.b_v_s_per_m,
            k: sim.drive.k_v_per_m,
        };
        for v in bound_violations(&plant, &law.estimate, &law.bounds).iter() {
            let attribute = match v.coefficient {
                Coefficient::M => "m_v_s2_per_m",
                Coefficient::B => "b_v_s_per_m",
                Coefficient::K => "k_v_per_m",
            };
            let at = actuator_attribute_pos(&text, &sim.actuator, attribute)
                .map_or_else(String::new, |p| format!(":{}:{}", p.line, p.column));
            lines.push(format!(
                "--sim-stage {}{at}: axis `{}` {attribute}: {v}",
                sim_path.display(),
                sim.actuator
            ));
        }
    }
    lines
}

/// How the bounds follow from `--uncertainty`, for the warning's heading.
fn bounds_origin(config: &RuntimeConfig) -> String {
    let l = &config.law;
    if l.dm_fraction == l.db_fraction && l.db_fraction == l.dk_fraction {
        format!(
            "the --stage constants ± {} % (--uncertainty {})",
            Num::new(100.0 * l.dm_fraction),
            Num::new(l.dm_fraction)
        )
    } else {
        "the --stage constants".into()
    }
}

/// Simulated seconds allowed for the bus bring-up before the demo gives up.
const STARTUP_LIMIT_S: f64 = 10.0;

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    // Refused before anything is planned or simulated.
    let out = OutputDir::check(&args.out, "demo", args.force)?;
    let stage = super::load_stage("--stage", args.stage.as_deref())?;
    let sim_stage = match &args.sim_stage {
        Some(p) => super::load_stage("--sim-stage", Some(p))?,
        None => stage.clone(),
    };
    let plan = match &args.plan {
        Some(p) => Plan::from_file(p)?,
        None => Plan::from_toml_str(DEFAULT_PLAN).context("the embedded plan")?,
    };
    super::check_fd_bitrates(args.bitrate, args.fd_data_bitrate)?;
    let mut config = RuntimeConfig {
        rate_hz: args.rate,
        bitrate_bps: args.bitrate,
        layout: BusLayout::Fd {
            data_bitrate_bps: args.fd_data_bitrate,
        },
        log_iface: "inproc0".into(),
        ..RuntimeConfig::default()
    };
    args.law.apply(&mut config);
    if let Some(path) = &args.sim_stage {
        let lines = sim_stage_outside_bounds(&stage, &sim_stage, &config, path);
        let heading = format!(
            "the simulated stage lies outside the bounds (12) around {} that the law is designed \
             and checked for, so its robustness does not cover it",
            bounds_origin(&config)
        );
        super::reproduce::bounds_check(&heading, &lines, args.strict)?;
    }
    let prep = prepare(&plan, &stage, &config).context("refused before motion")?;

    let clock = ManualClock::new();
    let bus = InProcessBus::new(BusConfig::default(), clock.clone())
        .context("creating the in-process bus")?;
    let mut node_cfg = match &args.stage_config {
        Some(path) => super::sim::read_node_config(path)?,
        None => {
            let mut c = NodeConfig::default();
            // 8 substeps x 4 PGS iterations: 5x cheaper than the mechanism's 32 x 8 default,
            // with axis positions within 0.01 nm of it (measured on this stage).
            c.physics.solver_substeps = 8;
            c.physics.pgs_iterations = 4;
            c
        }
    };
    node_cfg.loop_rate_hz = args.rate;
    if let Some(model) = args.physics {
        node_cfg.physics.model = model;
    }
    let mut node = StageNode::for_stage(bus.endpoint(), &sim_stage, node_cfg)
        .context("building the virtual stage")?;
    let (output, streams) = RunOutput::open(&out)?;
    let mut ctl = Controller::new(prep, bus.endpoint(), streams)?;
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let started = Instant::now();

    // Bring-up: heartbeat, configuration, NMT start, enable — in simulated time.
    let mut t = Duration::ZERO;
    while !ctl.poll_startup()? {
        node.poll(t)?;
        t += period;
        clock.set(t);
        if t.as_secs_f64() > STARTUP_LIMIT_S {
            bail!("the virtual stage did not come up within {STARTUP_LIMIT_S} s of simulated time");
        }
    }

    let bar = ProgressBar::new(ctl.total_cycles());
    bar.set_style(
        ProgressStyle::with_template("demo {bar:40} {pos}/{len} cycles ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = t;
    let mut k: u32 = 0;
    while ctl.is_running() {
        let now = t0 + period * k;
        clock.set(now);
        ctl.begin_cycle()?;
        node.poll(now)?;
        ctl.finish_cycle()?;
        node.poll(now)?;
        k += 1;
        if k.is_multiple_of(256) {
            bar.set_position(ctl.cycle());
        }
    }
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let simulated_s = (t0 + period * k).as_secs_f64();
    let record = ctl.finish()?;
    output.commit(&record)?;
    let summary = record.summary;
    print!("{}", summary.table());
    println!(
        "simulated {simulated_s:.3} s in {wall_s:.3} s of wall time: {:.2}x real time ({} physics)",
        simulated_s / wall_s,
        node.physics().name()
    );
    println!("wrote {}", args.out.display());
    if !summary.completed {
        bail!("the run stopped early: {}", summary.stop_reason);
    }
    Ok(())
}
