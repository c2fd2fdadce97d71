//! `flexstage demo`: the virtual stage and the controller in one process, over the in-process
//! bus, in simulated time ([`crate::cosim`]); writes the run's output directory and plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use axis_control::{Coefficient, Num, PlantEstimate, bound_violations};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cosim::{CoSim, CoSimConfig, coarse_solver_node_config};
use crate::output_dir::OutputDir;
use crate::run_output::RunOutput;
use manipulator::planner::Plan;
use manipulator::runtime::{BusLayout, RuntimeConfig};
use manipulator::stage::{PlanarStage, actuator_attribute_pos};
use virtual_stage::{NodeConfig, PhysicsModel};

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
    /// physics, faults). Default: the node defaults with an 8 × 4 rapier solver. Its
    /// `packed_readings` is set either way: the demo's bus is the packed CAN FD layout.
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

/// The co-simulation `args` ask for: the stages, the plan, the controller's rate, bit rates and
/// law tuning, and the node's configuration. Refuses (or warns about, without `--strict`) a
/// `--sim-stage` outside the bounds (12) the controller derives from `--stage`.
fn cosim_config(args: &DemoArgs) -> Result<CoSimConfig> {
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
    let mut config = CoSimConfig::new(stage, plan);
    config.sim_stage = sim_stage;
    config.controller.rate_hz = args.rate;
    config.controller.bitrate_bps = args.bitrate;
    config.controller.layout = BusLayout::Fd {
        data_bitrate_bps: args.fd_data_bitrate,
    };
    args.law.apply(&mut config.controller);
    if let Some(path) = &args.sim_stage {
        check_sim_stage_bounds(&config, path, args.strict)?;
    }
    config.node = node_config(args)?;
    // The node sends its readings in the layout the controller's bus-load check counts: one
    // packed CAN FD frame per SYNC, not a classical TPDO per axis.
    config.node.packed_readings = true;
    Ok(config)
}

/// The `--sim-stage` bounds check: a warning per drive constant outside the bounds (12), or
/// with `strict` a refusal.
fn check_sim_stage_bounds(config: &CoSimConfig, sim_path: &Path, strict: bool) -> Result<()> {
    let lines = sim_stage_outside_bounds(
        &config.stage,
        &config.sim_stage,
        &config.controller,
        sim_path,
    );
    let heading = format!(
        "the simulated stage lies outside the bounds (12) around {} that the law is designed \
         and checked for, so its robustness does not cover it",
        bounds_origin(&config.controller)
    );
    super::reproduce::bounds_check(&heading, &lines, strict)
}

/// The virtual node's configuration: the `--stage-config` file or the
/// [`coarse_solver_node_config`], with `--physics` over it.
fn node_config(args: &DemoArgs) -> Result<NodeConfig> {
    let mut config = match &args.stage_config {
        Some(path) => super::sim::read_node_config(path)?,
        None => coarse_solver_node_config(),
    };
    if let Some(model) = args.physics {
        config.physics.model = model;
    }
    Ok(config)
}

/// The progress bar of the loop, `total` cycles long.
fn progress_bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("demo {bar:40} {pos}/{len} cycles ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    // Refused before anything is planned or simulated.
    let out = OutputDir::check(&args.out, "demo", args.force)?;
    let cosim = CoSim::new(cosim_config(args)?)?;
    let (output, streams) = RunOutput::open(&out)?;
    let bar = progress_bar(cosim.total_cycles());
    let started = Instant::now();
    let run = cosim.run(streams, |cycle| bar.set_position(cycle))?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    output.commit(&run.record)?;
    let summary = &run.record.summary;
    print!("{}", summary.table());
    println!(
        "simulated {:.3} s in {wall_s:.3} s of wall time: {:.2}x real time ({} physics)",
        run.simulated_s,
        run.simulated_s / wall_s,
        run.physics
    );
    println!("wrote {}", args.out.display());
    if !summary.completed {
        bail!("the run stopped early: {}", summary.stop_reason);
    }
    Ok(())
}
