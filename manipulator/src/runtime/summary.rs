//! The end of a run: the summary (`summary.json`), its table, and the series to plot.
//!
//! The series are decimated ([`super::stats::Decimator`], at most
//! [`super::recorder::PLOT_POINTS`] points each), so they stay small for runs of any length.

use std::fmt::Write as _;

use can_driver::Transport;
use serde::Serialize;

use super::controller::{Controller, Counters, RunState};
use super::recorder::RunSeries;
use super::stats::PhaseErrors;
use super::stop::{RuntimeError, StopReason};

/// A finished run: its summary and the series to plot.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// What the run achieved.
    pub summary: RunSummary,
    /// The decimated series.
    pub series: RunSeries,
}

/// What a run achieved; written as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Why the run stopped (`"completed"` for a full run).
    pub stop_reason: String,
    /// Whether every cycle ran.
    pub completed: bool,
    /// Plan name.
    pub plan: String,
    /// Axis names, in leg order.
    pub axes: Vec<String>,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Cycles of the whole run (approach, plan and final hold).
    pub planned_cycles: u64,
    /// Worst-case bus load of the cycle layout (1 = 100 %).
    pub bus_load: f64,
    /// Worst closed-loop spectral radius of each axis's law (stability check).
    pub stability_radius: Vec<f64>,
    /// Tool translation error |(x, y) − (x_d, y_d)| while moving: max, m (`null` without
    /// moving samples, as for every figure of a phase that had none).
    pub tool_moving_max_abs_error_m: Option<f64>,
    /// … RMS, m.
    pub tool_moving_rms_error_m: Option<f64>,
    /// Tool translation error at rest: max, m.
    pub tool_rest_max_abs_error_m: Option<f64>,
    /// … RMS, m.
    pub tool_rest_rms_error_m: Option<f64>,
    /// Tool translation error while settling (stationary outside the rest windows): max, m.
    pub tool_settling_max_abs_error_m: Option<f64>,
    /// Tool translation error during the approach to the plan's start: max, m.
    pub tool_approach_max_abs_error_m: Option<f64>,
    /// Tool translation error over the whole run, every phase: max, m.
    pub tool_max_abs_error_m: Option<f64>,
    /// … the phase it occurred in (`moving`, `rest`, `settling` or `approach`).
    pub tool_max_error_phase: Option<&'static str>,
    /// … and its run time, s (the trace's `t_s`).
    pub tool_max_error_t_s: Option<f64>,
    /// Tool rotation error while moving: max |θ − θ_d|, rad.
    pub tool_theta_moving_max_abs_error_rad: Option<f64>,
    /// Tool rotation error at rest: max, rad.
    pub tool_theta_rest_max_abs_error_rad: Option<f64>,
    /// Tool rotation error over the whole run: max, rad.
    pub tool_theta_max_abs_error_rad: Option<f64>,
    /// Per-axis |x − x_d| while moving: max, m.
    pub axis_moving_max_abs_error_m: Vec<Option<f64>>,
    /// … RMS, m.
    pub axis_moving_rms_error_m: Vec<Option<f64>>,
    /// Per-axis |x − x_d| at rest: max, m.
    pub axis_rest_max_abs_error_m: Vec<Option<f64>>,
    /// … RMS, m.
    pub axis_rest_rms_error_m: Vec<Option<f64>>,
    /// Per-axis |x − x_d| while settling: max, m.
    pub axis_settling_max_abs_error_m: Vec<Option<f64>>,
    /// Per-axis |x − x_d| during the approach: max, m.
    pub axis_approach_max_abs_error_m: Vec<Option<f64>>,
    /// Per-axis |x − x_d| over the whole run: max, m.
    pub axis_max_abs_error_m: Vec<Option<f64>>,
    /// … its phase.
    pub axis_max_error_phase: Vec<Option<&'static str>>,
    /// … its run time, s.
    pub axis_max_error_t_s: Vec<Option<f64>>,
    /// Samples counted as moving.
    pub moving_samples: u64,
    /// Samples counted at rest.
    pub rest_samples: u64,
    /// Samples counted as settling.
    pub settling_samples: u64,
    /// Samples of the approach.
    pub approach_samples: u64,
    /// Cycles with a reading missing at the deadline.
    pub missed_cycles: u64,
    /// Readings that arrived after their deadline.
    pub late_readings: u64,
    /// Latency (last reading received → last command sent), median, s.
    pub latency_p50_s: f64,
    /// … 99th percentile, s.
    pub latency_p99_s: f64,
    /// … maximum, s.
    pub latency_max_s: f64,
    /// Lowest and highest voltage commanded per axis, V.
    pub command_range_v: Vec<(f64, f64)>,
    /// All counters.
    pub counters: Counters,
}

fn nan_to_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// A length in nm to 3 decimals, "n/a" for a phase without samples.
fn nm(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{:.3}", v * 1e9))
}

/// Where a run maximum occurred: "PHASE T s", or "n/a".
fn at(phase: Option<&str>, t: Option<f64>) -> String {
    match (phase, t) {
        (Some(p), Some(t)) => format!("{p} {t:.4} s"),
        _ => "n/a".into(),
    }
}

/// One row of the error table: a label, seven figures (nm) and where the run maximum was.
fn error_row(s: &mut String, label: &str, figures: [Option<f64>; 7], max_at: String) {
    let _ = write!(s, "{label:<14}");
    for f in figures {
        let _ = write!(s, " {:>11}", nm(f));
    }
    let _ = writeln!(s, "  {max_at}");
}

impl RunSummary {
    /// The summary table printed at the end of a run ("n/a" for a phase without samples).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "run of {:?}: {}", self.plan, self.stop_reason);
        let _ = write!(s, "{:<14}", "error [nm]");
        for h in [
            "moving max",
            "moving RMS",
            "rest max",
            "rest RMS",
            "settle max",
            "approach",
            "run max",
        ] {
            let _ = write!(s, " {h:>11}");
        }
        let _ = writeln!(s, "  run max at");
        for (i, a) in self.axes.iter().enumerate() {
            let figures = [
                self.axis_moving_max_abs_error_m[i],
                self.axis_moving_rms_error_m[i],
                self.axis_rest_max_abs_error_m[i],
                self.axis_rest_rms_error_m[i],
                self.axis_settling_max_abs_error_m[i],
                self.axis_approach_max_abs_error_m[i],
                self.axis_max_abs_error_m[i],
            ];
            let max_at = at(self.axis_max_error_phase[i], self.axis_max_error_t_s[i]);
            error_row(&mut s, a, figures, max_at);
        }
        let figures = [
            self.tool_moving_max_abs_error_m,
            self.tool_moving_rms_error_m,
            self.tool_rest_max_abs_error_m,
            self.tool_rest_rms_error_m,
            self.tool_settling_max_abs_error_m,
            self.tool_approach_max_abs_error_m,
            self.tool_max_abs_error_m,
        ];
        let max_at = at(self.tool_max_error_phase, self.tool_max_error_t_s);
        error_row(&mut s, "tool (x, y)", figures, max_at);
        self.footer(&mut s);
        s
    }

    /// The table's last lines: rotation errors, samples, cycles and latency.
    fn footer(&self, s: &mut String) {
        let rad = |v: Option<f64>| v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.3e} rad"));
        let _ = writeln!(
            s,
            "tool θz max error: moving {}, rest {}, whole run {}",
            rad(self.tool_theta_moving_max_abs_error_rad),
            rad(self.tool_theta_rest_max_abs_error_rad),
            rad(self.tool_theta_max_abs_error_rad)
        );
        let _ = writeln!(
            s,
            "samples: moving {}, rest {}, settling {}, approach {}",
            self.moving_samples, self.rest_samples, self.settling_samples, self.approach_samples
        );
        let c = &self.counters;
        let _ = writeln!(
            s,
            "cycles {} of {} at {} Hz; missed cycles {} (readings {}), late readings {}, \
             malformed frames {}, sequence gaps {}, ID collisions {}",
            c.cycles,
            self.planned_cycles,
            self.rate_hz,
            self.missed_cycles,
            c.missed_readings,
            self.late_readings,
            c.malformed_frames,
            c.sequence_gaps,
            c.id_collisions
        );
        let _ = writeln!(
            s,
            "latency (reading in → command out): p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            self.latency_p50_s * 1e6,
            self.latency_p99_s * 1e6,
            self.latency_max_s * 1e6
        );
    }
}

impl<T: Transport> Controller<T> {
    /// The summary of the run so far.
    pub fn summary(&self) -> RunSummary {
        use super::phases::Phase::{Approach, Moving, Rest, Settling};
        let st = self.recorder.stats();
        let tool_max = st.tool.whole_run_max();
        let per_axis = |f: fn(&PhaseErrors) -> Option<f64>| -> Vec<Option<f64>> {
            st.axis.iter().map(f).collect()
        };
        let stop_reason = match &self.state {
            RunState::Stopped(r) => r.to_string(),
            RunState::Running => "running".into(),
            RunState::Starting => "starting".into(),
        };
        RunSummary {
            completed: self.state == RunState::Stopped(StopReason::Completed),
            stop_reason,
            plan: self.prep.plan_name.clone(),
            axes: self.prep.axis_names.clone(),
            rate_hz: self.prep.config.rate_hz,
            planned_cycles: self.total_cycles(),
            bus_load: self.prep.bus.load,
            stability_radius: self.prep.stability_radius.clone(),
            tool_moving_max_abs_error_m: st.tool.phase(Moving).max_abs(),
            tool_moving_rms_error_m: st.tool.phase(Moving).rms(),
            tool_rest_max_abs_error_m: st.tool.phase(Rest).max_abs(),
            tool_rest_rms_error_m: st.tool.phase(Rest).rms(),
            tool_settling_max_abs_error_m: st.tool.phase(Settling).max_abs(),
            tool_approach_max_abs_error_m: st.tool.phase(Approach).max_abs(),
            tool_max_abs_error_m: tool_max.map(|m| m.0),
            tool_max_error_phase: tool_max.map(|m| m.1.name()),
            tool_max_error_t_s: tool_max.map(|m| m.2),
            tool_theta_moving_max_abs_error_rad: st.tool_theta.phase(Moving).max_abs(),
            tool_theta_rest_max_abs_error_rad: st.tool_theta.phase(Rest).max_abs(),
            tool_theta_max_abs_error_rad: st.tool_theta.whole_run_max().map(|m| m.0),
            axis_moving_max_abs_error_m: per_axis(|e| e.phase(Moving).max_abs()),
            axis_moving_rms_error_m: per_axis(|e| e.phase(Moving).rms()),
            axis_rest_max_abs_error_m: per_axis(|e| e.phase(Rest).max_abs()),
            axis_rest_rms_error_m: per_axis(|e| e.phase(Rest).rms()),
            axis_settling_max_abs_error_m: per_axis(|e| e.phase(Settling).max_abs()),
            axis_approach_max_abs_error_m: per_axis(|e| e.phase(Approach).max_abs()),
            axis_max_abs_error_m: per_axis(|e| e.whole_run_max().map(|m| m.0)),
            axis_max_error_phase: st
                .axis
                .iter()
                .map(|e| e.whole_run_max().map(|m| m.1.name()))
                .collect(),
            axis_max_error_t_s: per_axis(|e| e.whole_run_max().map(|m| m.2)),
            moving_samples: st.tool.phase(Moving).count,
            rest_samples: st.tool.phase(Rest).count,
            settling_samples: st.tool.phase(Settling).count,
            approach_samples: st.tool.phase(Approach).count,
            missed_cycles: self.counters.missed_cycles,
            late_readings: self.counters.late_readings,
            latency_p50_s: st.latency.quantile_s(0.5),
            latency_p99_s: st.latency.quantile_s(0.99),
            latency_max_s: st.latency.max_s(),
            command_range_v: st
                .command_range_v
                .iter()
                .map(|&(a, b)| (nan_to_zero(a), nan_to_zero(b)))
                .collect(),
            counters: self.counters,
        }
    }

    /// Ends the run: stops safely if still running (reason: interrupted), flushes the
    /// streams and returns what the run achieved with the series to plot. Nothing is drawn
    /// or written here beyond the streams.
    pub fn finish(mut self) -> Result<RunRecord, RuntimeError> {
        if !matches!(self.state, RunState::Stopped(_)) {
            self.safe_stop(StopReason::Interrupted);
        }
        self.close_streams()?;
        let series = self
            .recorder
            .series(&self.prep.plan_name, &self.prep.axis_names);
        Ok(RunRecord {
            summary: self.summary(),
            series,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::{at, nm};

    #[test]
    fn the_tables_cells_by_hand() {
        assert_eq!(at(Some("moving"), Some(0.296)), "moving 0.2960 s");
        assert_eq!(at(None, Some(0.296)), "n/a");
        assert_eq!(at(Some("rest"), None), "n/a");
        assert_eq!(nm(Some(263.806_916_5e-9)), "263.807");
        assert_eq!(nm(None), "n/a");
    }
}
