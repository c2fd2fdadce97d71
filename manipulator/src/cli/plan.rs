//! `flexstage plan`: plan a tool-space motion, map it to axis references, check it, and write the
//! references, the tool path, a summary and plots.
//!
//! Outputs in `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `axes.csv` | `t_s`, then per axis `<axis>_x_m`, `<axis>_v_m_per_s`, `<axis>_a_m_per_s2` (x_d, ẋ_d, ẍ_d) |
//! | `tool.csv` | `t_s`, `x_m`, `y_m`, `theta_rad`, their velocities and accelerations |
//! | `summary.json` | duration, samples, limits used, `mapper_disagreement_max_m` (analytic vs rapier, always computed), loop gap, costs |
//! | `tool_path.png` | tool path in the plane (µm), and θz against time |
//! | `axes.png` | each axis's x_d against time (µm), and ẋ_d (mm/s) |
//!
//! An infeasible plan is refused before anything is written. `--out` follows the rules of
//! [`crate::output_dir`]: checked before planning, replaced as a whole when all files are
//! complete, `--force` to replace a directory flexstage did not write.
//!
//! The rapier cross-check always runs (it fills `mapper_disagreement_max_m`); it costs about
//! 0.2–0.3 ms per sample in a release build, so a 10 s plan at 10 kHz takes about 25 s.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::kinematics::{AxisVector, PlanarKinematics};
use crate::mechanism::{RapierMapper, SolverConfig};
use crate::output_dir::OutputDir;
use crate::planner::{AxisTrajectory, Plan, PlanStats, plan_motion};
use crate::plot::{Panel, si_text, write_png};

/// Which mapping produces the written axis references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MapperKind {
    /// Closed-form inverse kinematics (the primary mapping).
    Analytic,
    /// The rapier-stepped mechanism (kinematic platform, legs following); velocities are rapier's
    /// joint velocities, accelerations their central differences.
    Rapier,
}

/// Arguments of `flexstage plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Plan file (TOML), see models/plans/.
    #[arg(value_name = "PLAN.toml")]
    pub plan: PathBuf,
    /// Stage description (URDF); default: the embedded models/stages/flexstage_3prr.urdf.
    #[arg(long, value_name = "URDF")]
    pub stage: Option<PathBuf>,
    /// Sample rate of the axis references, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 10_000.0, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub rate: f64,
    /// Mapping used for the written axis references.
    #[arg(long, value_enum, default_value = "analytic")]
    pub mapper: MapperKind,
    /// Output directory (replaced as a whole; see --force).
    #[arg(long, value_name = "DIR", default_value = "out/plan")]
    pub out: PathBuf,
    /// Replace --out even if it is a non-empty directory flexstage did not write (or another
    /// command's output): everything in it is deleted.
    #[arg(long)]
    pub force: bool,
}

#[derive(Serialize)]
struct Summary<'a> {
    plan: &'a str,
    stage: &'a str,
    mapper: MapperKind,
    axes: [&'a str; 3],
    duration_s: f64,
    samples: usize,
    rate_hz: f64,
    max_axis_velocity_m_per_s: f64,
    max_axis_acceleration_m_per_s2: f64,
    stroke_usage_max: f64,
    voltage_estimate_min_v: f64,
    voltage_estimate_max_v: f64,
    inverse_condition_min: f64,
    mapper_disagreement_max_m: f64,
    rapier_loop_gap_max_m: f64,
    rapier_seconds_per_sample: f64,
    rapier_substeps: usize,
    rapier_pgs_iterations: usize,
    planning_seconds: f64,
}

/// Runs `flexstage plan`.
pub fn run(args: &PlanArgs) -> Result<()> {
    let out = OutputDir::check(&args.out, "plan", args.force)?;
    let stage = super::load_stage("--stage", args.stage.as_deref())?;
    let kin = PlanarKinematics::new(&stage);
    let plan = Plan::from_file(&args.plan)?;

    let t0 = Instant::now();
    let motion = plan_motion(&plan, &stage, &kin, args.rate)
        .with_context(|| format!("planning {}", args.plan.display()))?;
    let planning_seconds = t0.elapsed().as_secs_f64();

    let solver = SolverConfig::default();
    let mut mapper = RapierMapper::new(&stage, &solver, 1.0 / args.rate)?;
    let lead_in = if motion.tool.pose.first().is_some_and(|p| p.amax() > 0.0) {
        100
    } else {
        0
    };
    let rapier = mapper.map(&motion.tool.pose, lead_in);
    let disagreement = rapier
        .q
        .iter()
        .zip(&motion.axes.q)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    if !disagreement.is_finite() {
        bail!("the rapier mapping diverged on this plan");
    }

    let axes = match args.mapper {
        MapperKind::Analytic => motion.axes.clone(),
        MapperKind::Rapier => {
            let n = rapier.qd.len();
            let dt = 1.0 / args.rate;
            let qdd = (0..n)
                .map(|k| {
                    let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
                    if b > a {
                        (rapier.qd[b] - rapier.qd[a]) / ((b - a) as f64 * dt)
                    } else {
                        AxisVector::zeros()
                    }
                })
                .collect();
            AxisTrajectory {
                names: motion.axes.names.clone(),
                t: motion.axes.t.clone(),
                q: rapier.q.clone(),
                qd: rapier.qd.clone(),
                qdd,
            }
        }
    };

    let names = kin.axis_names();
    let PlanStats {
        duration_s,
        samples,
        rate_hz,
        max_axis_velocity_m_per_s,
        max_axis_acceleration_m_per_s2,
        stroke_usage_max,
        voltage_range_v,
        inverse_condition_min,
    } = motion.stats.clone();
    let summary = Summary {
        plan: &plan.name,
        stage: &stage.stage.name,
        mapper: args.mapper,
        axes: names,
        duration_s,
        samples,
        rate_hz,
        max_axis_velocity_m_per_s,
        max_axis_acceleration_m_per_s2,
        stroke_usage_max,
        voltage_estimate_min_v: voltage_range_v.0,
        voltage_estimate_max_v: voltage_range_v.1,
        inverse_condition_min,
        mapper_disagreement_max_m: disagreement,
        rapier_loop_gap_max_m: rapier.loop_gap_max_m,
        rapier_seconds_per_sample: rapier.seconds_per_sample,
        rapier_substeps: solver.substeps,
        rapier_pgs_iterations: solver.pgs_iterations,
        planning_seconds,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    // Every file is written into a staging directory that replaces --out only when all are
    // complete, so a failure never leaves half a result in --out.
    out.write(|dir| {
        let axes_csv = dir.join("axes.csv");
        write_axes(&axes_csv, &axes).with_context(|| format!("writing {}", axes_csv.display()))?;
        let tool_csv = dir.join("tool.csv");
        write_tool(&tool_csv, &motion.tool)
            .with_context(|| format!("writing {}", tool_csv.display()))?;
        let summary = dir.join("summary.json");
        std::fs::write(&summary, format!("{json}\n"))
            .with_context(|| format!("writing {}", summary.display()))?;
        plots(dir, &plan.name, &motion.tool, &axes)
    })?;
    println!(
        "{}: {} samples, {:.4} s; max axis speed {:.3e} m/s; stroke usage {:.1} %; \
         analytic vs rapier {:.2e} m; wrote {}",
        if plan.name.is_empty() {
            args.plan.display().to_string()
        } else {
            plan.name.clone()
        },
        samples,
        duration_s,
        max_axis_velocity_m_per_s,
        100.0 * stroke_usage_max,
        disagreement,
        args.out.display()
    );
    Ok(())
}

fn write_axes(path: &Path, axes: &AxisTrajectory) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    let mut header = vec!["t_s".to_string()];
    for n in &axes.names {
        header.push(format!("{n}_x_m"));
        header.push(format!("{n}_v_m_per_s"));
        header.push(format!("{n}_a_m_per_s2"));
    }
    w.write_record(&header)?;
    for k in 0..axes.t.len() {
        let mut rec = vec![format!("{:.9}", axes.t[k])];
        for i in 0..3 {
            rec.push(format!("{:e}", axes.q[k][i]));
            rec.push(format!("{:e}", axes.qd[k][i]));
            rec.push(format!("{:e}", axes.qdd[k][i]));
        }
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}

fn write_tool(path: &Path, tool: &crate::planner::ToolTrajectory) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record([
        "t_s",
        "x_m",
        "y_m",
        "theta_rad",
        "vx_m_per_s",
        "vy_m_per_s",
        "omega_rad_per_s",
        "ax_m_per_s2",
        "ay_m_per_s2",
        "alpha_rad_per_s2",
    ])?;
    for k in 0..tool.t.len() {
        let mut rec = vec![format!("{:.9}", tool.t[k])];
        for v in [&tool.pose[k], &tool.vel[k], &tool.acc[k]] {
            rec.extend(v.iter().map(|c| format!("{c:e}")));
        }
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}

fn plots(
    out: &Path,
    name: &str,
    tool: &crate::planner::ToolTrajectory,
    axes: &AxisTrajectory,
) -> Result<()> {
    // At most ~4000 points per line: plenty for a 1000 px figure.
    let stride = (tool.t.len() / 4000).max(1);
    let idx: Vec<usize> = (0..tool.t.len()).step_by(stride).collect();
    let name = si_text(name);
    let t = ("t", "s");
    let path = Panel::new(
        format!("tool path in the plane: {name}"),
        ("x", "µm"),
        ("y", "µm"),
    )
    .with(
        "tool",
        idx.iter()
            .map(|&k| (tool.pose[k].x * 1e6, tool.pose[k].y * 1e6))
            .collect(),
    )
    .equal_aspect();
    let theta = Panel::new("tool rotation", t, ("θz", "mrad")).with(
        "θz",
        idx.iter()
            .map(|&k| (tool.t[k], tool.pose[k].z * 1e3))
            .collect(),
    );
    write_png(&out.join("tool_path.png"), 900, 620, &[path, theta])?;

    let mut pos = Panel::new(format!("axis references: {name}"), t, ("x_d", "µm"));
    let mut vel = Panel::new("axis velocities", t, ("ẋ_d", "mm/s"));
    for i in 0..3 {
        pos = pos.with(
            axes.names[i].clone(),
            idx.iter()
                .map(|&k| (axes.t[k], axes.q[k][i] * 1e6))
                .collect(),
        );
        vel = vel.with(
            axes.names[i].clone(),
            idx.iter()
                .map(|&k| (axes.t[k], axes.qd[k][i] * 1e3))
                .collect(),
        );
    }
    write_png(&out.join("axes.png"), 1000, 420, &[pos, vel])?;
    Ok(())
}
