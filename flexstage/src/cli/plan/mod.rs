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
//! Memory does not grow with the plan: the samples are checked, written and plotted as they
//! are produced ([`records`], [`envelope`]), and the rapier cross-check ([`cross_check`], which
//! fills `mapper_disagreement_max_m`) steps every sample of a plan up to
//! [`cross_check::FULL_CHECK_SAMPLES`] samples and windows around the plan's notable instants
//! beyond. A rapier step costs about 0.2–0.3 ms in a release build.

mod cross_check;
mod envelope;
mod records;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::output_dir::OutputDir;
use crate::plot::{Panel, si_text, write_png};
use manipulator::kinematics::{AxisState, AxisVector, PlanarKinematics};
use manipulator::mechanism::SolverConfig;
use manipulator::planner::{
    Plan, PlanSampler, PlanStats, ToolSample, check_each_sample, check_plan,
};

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
    let planning = || format!("planning {}", args.plan.display());

    // Every refusal that needs no sample comes before anything is written.
    let t0 = Instant::now();
    let sampler = PlanSampler::new(&plan, args.rate).with_context(planning)?;
    let extrema = check_plan(&sampler, &stage, &kin).with_context(planning)?;
    let planning_seconds = t0.elapsed().as_secs_f64();
    let solver = SolverConfig::default();
    let names = kin.axis_names();

    // Every file is written into a pending directory that replaces --out only when all are
    // complete, so a failure never leaves half a result in --out.
    let mut figures = None;
    out.write(|dir| {
        let mut pass = Pass::new(
            dir,
            &stage,
            &solver,
            &sampler,
            &extrema.notable_times_s,
            args,
        )?;
        let stats = check_each_sample(&sampler, &stage, &kin, extrema.clone(), |s, a| {
            pass.sample(s, a);
        })
        .with_context(planning)?;
        let report = pass.finish(dir, &plan.name, &names)?;
        if !report.disagreement_max_m.is_finite() {
            bail!("the rapier mapping diverged on this plan");
        }
        let summary = summary(
            &plan,
            &stage.stage.name,
            args.mapper,
            names,
            &stats,
            &report,
        );
        let json = serde_json::to_string_pretty(&Summary {
            planning_seconds,
            rapier_substeps: solver.substeps,
            rapier_pgs_iterations: solver.pgs_iterations,
            ..summary
        })?;
        let path = dir.join("summary.json");
        std::fs::write(&path, format!("{json}\n"))
            .with_context(|| format!("writing {}", path.display()))?;
        figures = Some((stats, report));
        Ok(())
    })?;
    let Some((stats, report)) = figures else {
        bail!("the plan pass ended without figures");
    };
    println!(
        "{}: {} samples, {:.4} s; max axis speed {:.3e} m/s; stroke usage {:.1} %; \
         analytic vs rapier {:.2e} m ({} samples compared); wrote {}",
        if plan.name.is_empty() {
            args.plan.display().to_string()
        } else {
            plan.name.clone()
        },
        stats.samples,
        stats.duration_s,
        stats.max_axis_velocity_m_per_s,
        100.0 * stats.stroke_usage_max,
        report.disagreement_max_m,
        report.compared,
        args.out.display()
    );
    Ok(())
}

fn summary<'a>(
    plan: &'a Plan,
    stage: &'a str,
    mapper: MapperKind,
    axes: [&'a str; 3],
    stats: &PlanStats,
    report: &cross_check::CrossCheckReport,
) -> Summary<'a> {
    Summary {
        plan: &plan.name,
        stage,
        mapper,
        axes,
        duration_s: stats.duration_s,
        samples: stats.samples,
        rate_hz: stats.rate_hz,
        max_axis_velocity_m_per_s: stats.max_axis_velocity_m_per_s,
        max_axis_acceleration_m_per_s2: stats.max_axis_acceleration_m_per_s2,
        stroke_usage_max: stats.stroke_usage_max,
        voltage_estimate_min_v: stats.voltage_range_v.0,
        voltage_estimate_max_v: stats.voltage_range_v.1,
        inverse_condition_min: stats.inverse_condition_min,
        mapper_disagreement_max_m: report.disagreement_max_m,
        rapier_loop_gap_max_m: report.loop_gap_max_m,
        rapier_seconds_per_sample: report.seconds_per_step,
        rapier_substeps: 0,
        rapier_pgs_iterations: 0,
        planning_seconds: 0.0,
    }
}

/// One pass over the samples: the CSV rows, the plot envelopes and the cross-check.
struct Pass {
    axes: records::Records,
    tool: records::Records,
    cross: cross_check::CrossCheck,
    mapper: MapperKind,
    period_s: f64,
    /// With `--mapper rapier`, the sample held back until the next one gives its ẍ_d by a
    /// central difference: its time, q and q̇, and the q̇ before it.
    held: Option<(f64, AxisVector, AxisVector, Option<AxisVector>)>,
    path: envelope::Envelope,
    theta: envelope::Envelope,
    q: [envelope::Envelope; 3],
    qd: [envelope::Envelope; 3],
    k: usize,
    error: Option<anyhow::Error>,
}

impl Pass {
    fn new(
        dir: &Path,
        stage: &manipulator::stage::PlanarStage,
        solver: &SolverConfig,
        sampler: &PlanSampler,
        notable_s: &[f64],
        args: &PlanArgs,
    ) -> Result<Self> {
        let n = sampler.len();
        let names: Vec<&str> = stage.legs.iter().map(|l| l.actuator.as_str()).collect();
        let series = || std::array::from_fn(|_| envelope::Envelope::new(n, 1));
        Ok(Self {
            axes: records::Records::axes(&dir.join("axes.csv"), &names)?,
            tool: records::Records::tool(&dir.join("tool.csv"))?,
            cross: cross_check::CrossCheck::new(
                stage,
                solver,
                args.rate,
                n,
                notable_s,
                args.mapper == MapperKind::Rapier,
                cross_check::Budget::default(),
            )?,
            mapper: args.mapper,
            period_s: 1.0 / args.rate,
            held: None,
            path: envelope::Envelope::new(n, 2),
            theta: envelope::Envelope::new(n, 1),
            q: series(),
            qd: series(),
            k: 0,
            error: None,
        })
    }

    /// One checked sample; the first write error is kept and ends the writing.
    fn sample(&mut self, s: &ToolSample, a: &AxisState) {
        let k = self.k;
        self.k += 1;
        if self.error.is_some() {
            return;
        }
        let rapier = self.cross.sample(k, &s.pose, &a.q);
        let (q, qd) = match (self.mapper, rapier) {
            (MapperKind::Rapier, Some((q, qd))) => (q, qd),
            _ => (a.q, a.qd),
        };
        self.path.push(k, (s.pose.x * 1e6, s.pose.y * 1e6));
        self.theta.push(k, (s.t, s.pose.z * 1e3));
        for i in 0..3 {
            self.q[i].push(k, (s.t, q[i] * 1e6));
            self.qd[i].push(k, (s.t, qd[i] * 1e3));
        }
        let result = self.tool.tool_row(s).and_then(|()| match self.mapper {
            MapperKind::Analytic => self.axes.axis_row(s.t, &rows(&a.q, &a.qd, &a.qdd)),
            MapperKind::Rapier => self.rapier_row(s.t, q, qd),
        });
        if let Err(e) = result {
            self.error = Some(e);
        }
    }

    /// Writes the held `--mapper rapier` row now that the next q̇ (`qd`) is known, and holds
    /// this one: ẍ_d is the central difference of rapier's velocities (one-sided at the ends).
    fn rapier_row(&mut self, t_s: f64, q: AxisVector, qd: AxisVector) -> Result<()> {
        if let Some((t0, q0, qd0, before)) = self.held.take() {
            let qdd = match before {
                Some(b) => (qd - b) / (2.0 * self.period_s),
                None => (qd - qd0) / self.period_s,
            };
            self.axes.axis_row(t0, &rows(&q0, &qd0, &qdd))?;
            self.held = Some((t_s, q, qd, Some(qd0)));
        } else {
            self.held = Some((t_s, q, qd, None));
        }
        Ok(())
    }

    /// Writes the last held row, flushes the files and draws the plots.
    fn finish(
        mut self,
        dir: &Path,
        name: &str,
        names: &[&str; 3],
    ) -> Result<cross_check::CrossCheckReport> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        if let Some((t, q, qd, before)) = self.held.take() {
            let qdd = before.map_or(AxisVector::zeros(), |b| (qd - b) / self.period_s);
            self.axes.axis_row(t, &rows(&q, &qd, &qdd))?;
        }
        self.axes.finish()?;
        self.tool.finish()?;
        let report = self.cross.report();
        let name = si_text(name);
        let t = ("t", "s");
        let path = Panel::new(
            format!("tool path in the plane: {name}"),
            ("x", "µm"),
            ("y", "µm"),
        )
        .with("tool", self.path.finish())
        .equal_aspect();
        let theta = Panel::new("tool rotation", t, ("θz", "mrad")).with("θz", self.theta.finish());
        write_png(&dir.join("tool_path.png"), 900, 620, &[path, theta])?;
        let mut pos = Panel::new(format!("axis references: {name}"), t, ("x_d", "µm"));
        let mut vel = Panel::new("axis velocities", t, ("ẋ_d", "mm/s"));
        for ((axis, q), qd) in names.iter().zip(self.q).zip(self.qd) {
            pos = pos.with(axis.to_string(), q.finish());
            vel = vel.with(axis.to_string(), qd.finish());
        }
        write_png(&dir.join("axes.png"), 1000, 420, &[pos, vel])?;
        Ok(report)
    }
}

/// Per axis (x_d, ẋ_d, ẍ_d).
fn rows(q: &AxisVector, qd: &AxisVector, qdd: &AxisVector) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| [q[i], qd[i], qdd[i]])
}
