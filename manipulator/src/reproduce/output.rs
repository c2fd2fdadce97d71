//! Files of a reproduce run: `summary.json`, `trace.csv` and the four figures of the paper.
//!
//! Everything goes through [`crate::staged::write_staged`], so an interrupted run never leaves
//! half a result.

use std::fs;
use std::path::Path;

use anyhow::Result;

use crate::plot::{Panel, write_png};
use crate::staged::write_staged;

use super::simulate::Outcome;

/// The figures, named after the paper's.
pub const FIGURES: [&str; 4] = [
    "fig5_position.png",
    "fig6_voltage_sigma.png",
    "fig7_hysteresis_error.png",
    "fig8_actuator_vs_desired.png",
];

/// Writes the run's files into `out`.
pub fn write(outcome: &Outcome, out: &Path) -> Result<()> {
    write_staged(out, |dir| write_into(outcome, dir))
}

/// Writes an extra JSON document (e.g. the sweep) atomically into `out`.
pub fn write_json(value: &impl serde::Serialize, out: &Path, name: &str) -> Result<()> {
    write_staged(out, |dir| {
        fs::write(dir.join(name), serde_json::to_string_pretty(value)? + "\n")?;
        Ok(())
    })
}

fn write_into(o: &Outcome, dir: &Path) -> Result<()> {
    fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&o.summary)? + "\n",
    )?;
    let mut w = csv::Writer::from_path(dir.join("trace.csv"))?;
    for r in &o.rows {
        w.serialize(r)?;
    }
    w.flush()?;
    let um = 1e6;
    let nm = 1e9;
    let series = |f: fn(&super::Row) -> f64, scale: f64| -> Vec<(f64, f64)> {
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
