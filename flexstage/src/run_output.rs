//! The output directory of a run (`flexstage run`, `flexstage demo`).
//!
//! While the run goes, the controller streams `trace.csv` and `candump.log` into a pending
//! directory beside the output directory ([`RunOutput::open`]). When it has finished,
//! [`RunOutput::commit`] writes `summary.json`, `tool_path.png` and `axis_error.png` next to
//! them and puts the pending directory in place of the output directory: all or nothing (see
//! [`crate::output_dir`]). A `RunOutput` dropped before its commit removes the pending
//! directory and leaves the output directory as it was.

use std::path::Path;

use anyhow::{Context, Result};
use manipulator::runtime::{RunRecord, RunSeries, RunStreams};

use crate::output_dir::{OutputDir, OutputDirError, PendingOutput};
use crate::plot::{Panel, si_text, write_png};

/// A run's output directory, pending until its commit.
#[derive(Debug)]
pub struct RunOutput {
    pending: PendingOutput,
}

impl RunOutput {
    /// Begins the output `out` and opens the run's two streams in its pending directory.
    pub fn open(out: &OutputDir) -> Result<(Self, RunStreams), OutputDirError> {
        let pending = out.begin()?;
        let trace = pending.create_file("trace.csv")?;
        let candump = pending.create_file("candump.log")?;
        let streams = RunStreams {
            trace: Box::new(trace),
            candump: Box::new(candump),
        };
        Ok((Self { pending }, streams))
    }

    /// The pending directory the streams are written into.
    pub fn pending_path(&self) -> &Path {
        self.pending.path()
    }

    /// Writes `summary.json` and the plots of `record` beside the streams and puts the
    /// directory in place. On error the pending directory is removed and the output
    /// directory is left as it was.
    pub fn commit(self, record: &RunRecord) -> Result<()> {
        let dir = self.pending.path().to_path_buf();
        let json = serde_json::to_string_pretty(&record.summary)?;
        let path = dir.join("summary.json");
        std::fs::write(&path, json + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
        write_plots(&dir, &record.series)?;
        self.pending.commit()?;
        Ok(())
    }
}

/// `tool_path.png` (measured against planned, µm) and `axis_error.png` (one panel per axis,
/// nm over s).
fn write_plots(dir: &Path, series: &RunSeries) -> Result<()> {
    let um = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter().map(|&(x, y)| (x * 1e6, y * 1e6)).collect()
    };
    let path = Panel::new(
        format!("tool path: {}", si_text(&series.plan_name)),
        ("x", "µm"),
        ("y", "µm"),
    )
    .with("measured (forward kinematics)", um(&series.tool_measured_m))
    .with_dashed("planned", um(&series.tool_planned_m))
    .equal_aspect();
    write_png(&dir.join("tool_path.png"), 800, 840, &[path])?;
    let panels: Vec<Panel> = series
        .axis_error_m
        .iter()
        .map(|(name, d)| {
            Panel::new(
                format!("axis {name}: tracking error"),
                ("t", "s"),
                ("e", "nm"),
            )
            .with("x − x_d", d.iter().map(|&(t, e)| (t, e * 1e9)).collect())
        })
        .collect();
    write_png(&dir.join("axis_error.png"), 1000, 320, &panels)?;
    Ok(())
}
