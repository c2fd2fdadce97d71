//! Files of a reproduce run: `summary.json`, `trace.csv` and the four figures of the paper
//! (and `sweep.json` for a sweep).
//!
//! [`write`] goes through [`crate::output_dir`], so an interrupted run never leaves half a
//! result; `flexstage reproduce` calls [`write_into`] and [`write_json`] on the pending
//! directory itself, so the sweep lands in the same all-or-nothing output.

use std::fs;
use std::path::Path;

use anyhow::{Context, Result};

use crate::output_dir::OutputDir;
use crate::plot::{Panel, write_png};

use models::reproduce::{Outcome, Row};

/// The figures, named after the paper's.
pub const FIGURES: [&str; 4] = [
    "fig5_position.png",
    "fig6_voltage_sigma.png",
    "fig7_hysteresis_error.png",
    "fig8_actuator_vs_desired.png",
];

/// Writes the run's files into `out`, replacing an earlier `reproduce` output there (see
/// [`crate::output_dir`] for what is refused).
pub fn write(outcome: &Outcome, out: &Path) -> Result<()> {
    OutputDir::check(out, "reproduce", false)?.write(|dir| write_into(outcome, dir))
}

/// Writes a JSON document (e.g. the sweep) as `dir/name`.
pub fn write_json(value: &impl serde::Serialize, dir: &Path, name: &str) -> Result<()> {
    let path = dir.join(name);
    fs::write(&path, serde_json::to_string_pretty(value)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes the run's files into the directory `dir` as they come (for all or nothing, use
/// [`write`] or [`OutputDir::write`]).
pub fn write_into(o: &Outcome, dir: &Path) -> Result<()> {
    write_json(&o.summary, dir, "summary.json")?;
    let trace = dir.join("trace.csv");
    write_trace(&trace, &o.rows).with_context(|| format!("writing {}", trace.display()))?;
    let um = 1e6;
    let nm = 1e9;
    let series = |f: fn(&Row) -> f64, scale: f64| -> Vec<(f64, f64)> {
        o.rows.iter().map(|r| (r.t, f(r) * scale)).collect()
    };
    let law = &o.summary.law;
    let t = ("t", "s");
    // The plant starts from zero state out of balance with v_h; the transient that follows,
    // during the initial rest, would set the scale of every time plot. The scale is taken
    // from the first move on, and the transient is clipped (and marked) where it is larger.
    let start = o.first_move_s;
    let transient = "start-up transient";
    let fig5 = Panel::new(format!("Fig. 5 — position ({law})"), t, ("x", "µm"))
        .with("x (actuator)", series(|r| r.x, um))
        .with_dashed("x_d (desired)", series(|r| r.x_d, um))
        .y_scale_from(start, transient);
    write_png(&dir.join(FIGURES[0]), 1000, 440, &[fig5])?;
    // The paper's σ is a velocity (m/s), the sampled law's a position (m).
    let (sigma_unit, sigma_scale) = if law == "sampled" {
        ("nm", nm)
    } else {
        ("mm/s", 1e3)
    };
    let fig6 = [
        Panel::new(
            format!("Fig. 6 — command voltage ({law})"),
            t,
            ("v_in", "V"),
        )
        .with("v_in", series(|r| r.v_in, 1.0))
        .y_scale_from(start, transient),
        Panel::new("switching function", t, ("σ", sigma_unit))
            .with("σ", series(|r| r.sigma, sigma_scale))
            .y_scale_from(start, transient),
    ];
    write_png(&dir.join(FIGURES[1]), 1000, 400, &fig6)?;
    let fig7 = [
        Panel::new(format!("Fig. 7 — hysteresis ({law})"), t, ("v_h", "V"))
            .with("v_h", series(|r| r.v_h, 1.0))
            .y_scale_from(start, transient),
        Panel::new("position tracking error", t, ("e", "nm"))
            .with("e = x − x_d", series(|r| r.e, nm))
            .y_scale_from(start, transient),
        // The start at its own scale.
        Panel::new(
            format!("position tracking error during the initial rest (t < {start} s)"),
            t,
            ("e", "nm"),
        )
        .with(
            "e = x − x_d",
            o.rows
                .iter()
                .filter(|r| r.t < start)
                .map(|r| (r.t, r.e * nm))
                .collect(),
        ),
    ];
    write_png(&dir.join(FIGURES[2]), 1000, 340, &fig7)?;
    let fig8 = Panel::new(
        format!("Fig. 8 — actuator against desired position ({law})"),
        ("x_d", "µm"),
        ("x", "µm"),
    )
    .with(
        "x against x_d",
        o.rows.iter().map(|r| (r.x_d * um, r.x * um)).collect(),
    )
    .equal_aspect();
    write_png(&dir.join(FIGURES[3]), 700, 740, &[fig8])?;
    Ok(())
}

fn write_trace(path: &Path, rows: &[Row]) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}
