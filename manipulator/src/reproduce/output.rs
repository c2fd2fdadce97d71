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
    let fig5 = Panel::new(
        format!("Fig. 5 — position ({law})"),
        "t [s]",
        "position [µm]",
    )
    .with("x_d (desired)", series(|r| r.x_d, um))
    .with("x (actuator)", series(|r| r.x, um));
    write_png(&dir.join(FIGURES[0]), 1000, 420, &[fig5])?;
    let sigma_unit = if law == "sampled" {
        "σ [nm]"
    } else {
        "σ [m/s]"
    };
    let sigma_scale = if law == "sampled" { nm } else { 1.0 };
    let fig6 = [
        Panel::new(
            format!("Fig. 6 — command voltage ({law})"),
            "t [s]",
            "v_in [V]",
        )
        .with("v_in", series(|r| r.v_in, 1.0)),
        Panel::new("switching function", "t [s]", sigma_unit)
            .with("σ", series(|r| r.sigma, sigma_scale)),
    ];
    write_png(&dir.join(FIGURES[1]), 1000, 380, &fig6)?;
    let fig7 = [
        Panel::new(format!("Fig. 7 — hysteresis ({law})"), "t [s]", "v_h [V]")
            .with("v_h", series(|r| r.v_h, 1.0)),
        Panel::new("position tracking error", "t [s]", "e [nm]")
            .with("e = x − x_d", series(|r| r.e, nm)),
        // The start, where the plant leaves zero state out of balance with v_h, dwarfs the
        // tracking error; this panel starts at the first move.
        Panel::new(
            format!(
                "position tracking error from the first move (t >= {} s)",
                o.first_move_s
            ),
            "t [s]",
            "e [nm]",
        )
        .with(
            "e = x − x_d",
            o.rows
                .iter()
                .filter(|r| r.t >= o.first_move_s)
                .map(|r| (r.t, r.e * nm))
                .collect(),
        ),
    ];
    write_png(&dir.join(FIGURES[2]), 1000, 320, &fig7)?;
    let mut fig8 = Panel::new(
        format!("Fig. 8 — actuator against desired position ({law})"),
        "x_d [µm]",
        "x [µm]",
    )
    .with(
        "x against x_d",
        o.rows.iter().map(|r| (r.x_d * um, r.x * um)).collect(),
    );
    fig8.equal_aspect = true;
    write_png(&dir.join(FIGURES[3]), 700, 700, &[fig8])?;
    Ok(())
}
