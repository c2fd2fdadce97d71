//! `flexstage reproduce`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use axis_control::sampled::MAX_DELAY_SAMPLES;
use indicatif::{ProgressBar, ProgressStyle};
use models::scenario::{
    LIAW2005_ORIGIN, LIAW2005_TOML, PlantOutsideBounds, Scenario, ScenarioError,
};

use super::reproduce_output as output;
use crate::output_dir::OutputDir;
use models::reproduce::{LawKind, RunSettings, Summary, run, sweep};

/// `--law`: which realization of the law to run ([`LawKind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LawArg {
    /// The paper's law (29), integrated continuously with adaptive RK45.
    Continuous,
    /// The paper's law (29) evaluated at the rate and held (naive).
    Zoh,
    /// The product's sampled-data sliding-mode law.
    Sampled,
}

impl From<LawArg> for LawKind {
    fn from(a: LawArg) -> Self {
        match a {
            LawArg::Continuous => Self::Continuous,
            LawArg::Zoh => Self::Zoh,
            LawArg::Sampled => Self::Sampled,
        }
    }
}

/// Arguments of `flexstage reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Scenario file (TOML); default: the embedded models/scenarios/liaw2005.toml.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Which realization of the law to run.
    #[arg(long, value_enum, default_value = "continuous")]
    pub law: LawArg,
    /// Loop rate for the zoh and sampled laws, Hz (default: the scenario's sampled.rate_hz).
    #[arg(long, value_name = "HZ", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub rate: Option<f64>,
    /// Transport delay, samples (default: the scenario's sampled.transport_delay_samples).
    #[arg(
        long,
        value_name = "SAMPLES",
        value_parser = super::whole::<usize>(0, MAX_DELAY_SAMPLES as u64),
        allow_hyphen_values = true
    )]
    pub delay: Option<usize>,
    /// Sensor noise RMS, m (default: the scenario's sensor.noise_rms_m).
    #[arg(long = "noise-m", value_name = "RMS", value_parser = super::non_negative_f64(), allow_hyphen_values = true)]
    pub noise_m: Option<f64>,
    /// Output directory (replaced as a whole, with the sweep; see --force).
    #[arg(long, value_name = "DIR", default_value = "out/reproduce")]
    pub out: PathBuf,
    /// Replace --out even if it is a non-empty directory flexstage did not write (or another
    /// command's output): everything in it is deleted.
    #[arg(long)]
    pub force: bool,
    /// Refuse to run (exit non-zero, write nothing) when the scenario's `[plant]` lies outside
    /// the bounds (12) around `[law.estimate]`; without it that is a warning.
    #[arg(long)]
    pub strict: bool,
    /// Also run N plants drawn inside the bounds (12) and report the worst case.
    #[arg(long, value_name = "N", value_parser = super::at_least::<usize>(1), allow_hyphen_values = true)]
    pub sweep: Option<usize>,
    /// Seed of the sweep's draw.
    #[arg(
        long,
        default_value_t = 2005,
        requires = "sweep",
        value_parser = super::at_least::<u64>(0),
        allow_hyphen_values = true
    )]
    pub seed: u64,
}

fn fmt_len(m: f64) -> String {
    let a = m.abs();
    if !a.is_finite() {
        format!("{m}")
    } else if a >= 1e-6 {
        format!("{:.3} µm", m * 1e6)
    } else if a >= 1e-9 {
        format!("{:.2} nm", m * 1e9)
    } else {
        format!("{:.1} pm", m * 1e12)
    }
}

/// A length, or "n/a" for a window without samples.
fn fmt_opt(m: Option<f64>) -> String {
    m.map_or_else(|| "n/a".into(), fmt_len)
}

/// The summary table printed after a run.
pub fn table(s: &Summary) -> String {
    let rate = s.rate_hz.map_or("continuous (RK45)".into(), |r| {
        format!("{r} Hz, delay {} sample(s)", s.delay_samples.unwrap_or(0))
    });
    let mut t = String::new();
    t += &format!("law                      {} ({rate})\n", s.law);
    t += &format!("sensor noise (rms)       {}\n", fmt_len(s.noise_rms_m));
    t += &format!(
        "moving max |e|           {}\n",
        fmt_opt(s.moving_max_abs_error_m)
    );
    t += &format!(
        "moving rms e             {}\n",
        fmt_opt(s.moving_rms_error_m)
    );
    t += &format!(
        "rest max |e|             {}\n",
        fmt_opt(s.rest_max_abs_error_m)
    );
    let at = match (s.max_error_t_s, s.max_error_phase) {
        (Some(t), Some(p)) => format!(" at t = {t:.4} s ({p})"),
        _ => String::new(),
    };
    t += &format!(
        "whole-run max |e|        {}{at}\n",
        fmt_opt(s.max_abs_error_m)
    );
    t += &format!(
        "v_in range               {:.3} .. {:.3} V\n",
        s.v_in_min_v, s.v_in_max_v
    );
    t += &format!(
        "v_h range                {:.3} .. {:.3} V\n",
        s.v_h_min_v, s.v_h_max_v
    );
    t += &format!(
        "voltage within limits    {}\n",
        if s.voltage_within_limits { "yes" } else { "NO" }
    );
    if let Some(r) = s.stability_worst_radius {
        t +=
            &format!("stability check          passed, worst closed-loop spectral radius {r:.4}\n");
    }
    t += &format!(
        "simulated / wall time    {} s / {:.3} s\n",
        s.simulated_s, s.wall_s
    );
    t
}

/// Warns of each plant coefficient outside the bounds (12), or with `strict` refuses.
///
/// The lines are the same for `reproduce` and `demo`: a heading naming what is outside what, then
/// one line per coefficient.
pub(crate) fn bounds_check(heading: &str, lines: &[String], strict: bool) -> Result<()> {
    if lines.is_empty() {
        return Ok(());
    }
    if strict {
        bail!("refused (--strict): {heading}: {}", lines.join("; "));
    }
    eprintln!("warning: {heading} (--strict refuses):");
    for l in lines {
        eprintln!("warning:   {l}");
    }
    Ok(())
}

/// The heading of the bounds warning: what a plant outside (12) means for the law.
pub(crate) const OUTSIDE_BOUNDS: &str = "the plant lies outside the bounds (12) the law is designed \
                                         and checked for, so its robustness does not cover it";

/// Runs the command.
pub fn run_cmd(args: &ReproduceArgs) -> Result<()> {
    let out = OutputDir::check(&args.out, "reproduce", args.force)?;
    if args.law == LawArg::Continuous {
        for (given, option) in [
            (args.rate.is_some(), "--rate"),
            (args.delay.is_some(), "--delay"),
        ] {
            if given {
                bail!(
                    "{option} applies to --law zoh and --law sampled; --law continuous (the \
                     default) integrates the paper's law and has no loop rate or delay"
                );
            }
        }
    }
    let (text, origin) = match &args.scenario {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|source| ScenarioError::Io {
                path: p.display().to_string(),
                source,
            })?,
            p.display().to_string(),
        ),
        None => (LIAW2005_TOML.to_string(), LIAW2005_ORIGIN.to_string()),
    };
    let scenario = Scenario::from_toml(&text, &origin)?;
    let outside: Vec<String> = scenario
        .plant_outside_bounds(&text, &origin)
        .iter()
        .map(PlantOutsideBounds::to_string)
        .collect();
    bounds_check(OUTSIDE_BOUNDS, &outside, args.strict)?;
    let settings = RunSettings {
        rate_hz: args.rate,
        delay_samples: args.delay,
        noise_m: args.noise_m,
    };
    let outcome = run(&scenario, args.law.into(), settings)?;
    print!("{}", table(&outcome.summary));
    let mut sweep_failures = None;
    out.write(|dir| {
        output::write_into(&outcome, dir)?;
        if let Some(n) = args.sweep {
            let report = run_sweep(&scenario, args.law.into(), settings, n, args.seed)?;
            output::write_json(&report, dir, "sweep.json")?;
            sweep_failures = Some((report.failures, report.plants));
        }
        Ok::<(), anyhow::Error>(())
    })?;
    let sweep_file = if args.sweep.is_some() {
        ", sweep.json"
    } else {
        ""
    };
    println!(
        "wrote {}/{{summary.json, trace.csv, {}{sweep_file}}}",
        args.out.display(),
        output::FIGURES.join(", ")
    );
    if let Some((failures, plants)) = sweep_failures
        && failures > 0
    {
        anyhow::bail!("{failures} of {plants} plants failed");
    }
    Ok(())
}

/// Runs and prints the sweep.
fn run_sweep(
    scenario: &Scenario,
    law: LawKind,
    settings: RunSettings,
    n: usize,
    seed: u64,
) -> Result<models::reproduce::SweepReport> {
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template("sweep {bar:40} {pos}/{len} plants ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let report = sweep(scenario, law, settings, n, seed, |i| {
        bar.set_position(i as u64)
    })?;
    bar.finish_and_clear();
    println!(
        "sweep: {} plants inside the bounds (12), {} failed; worst moving max |e| {} (m = {:e}, b = {:.3}, k = {:e}); worst rest max |e| {}",
        report.plants,
        report.failures,
        fmt_len(report.worst_moving_max_abs_error_m),
        report.worst_plant.map_or(f64::NAN, |p| p.m),
        report.worst_plant.map_or(f64::NAN, |p| p.b),
        report.worst_plant.map_or(f64::NAN, |p| p.k),
        fmt_len(report.worst_rest_max_abs_error_m),
    );
    for c in report.cases.iter().filter(|c| c.failure.is_some()) {
        println!(
            "  failed: m = {:e}, b = {:.3}, k = {:e}: {}",
            c.plant.m,
            c.plant.b,
            c.plant.k,
            c.failure.as_deref().unwrap_or("")
        );
    }
    Ok(report)
}
