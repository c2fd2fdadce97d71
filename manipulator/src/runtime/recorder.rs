//! The recorder: what a run keeps of itself while it runs. It takes each frame sent and
//! received (the `candump.log` stream), each cycle's record (the `trace.csv` stream and the
//! statistics by phase) and each command and latency, and at the end gives the statistics for
//! the summary and the decimated series to plot. It never calls back into the controller,
//! draws nothing and holds O(1) memory: the streams are written as the run goes, the
//! statistics and series have fixed size.
//!
//! The frames received inside a cycle are logged only once the cycle's first frame goes out
//! (they are all older than it, so the log stays in time order), to keep the formatting off the
//! path from the readings to the commands.

use std::io;
use std::time::Duration;

use can_driver::Frame;

use super::phases::Phase;
use super::record::{CandumpLog, CycleRecord, TraceWriter};
use super::stats::{Decimator, LatencyHistogram, PhaseErrors};

/// A stream the run writes as it goes (each is buffered by the recorder).
pub type Stream = Box<dyn io::Write + Send>;

/// Where a run streams its record: one row per cycle ([`super::record::TraceWriter`], the
/// columns of `trace.csv`) and every frame sent and received ([`super::record::CandumpLog`],
/// `candump -L` lines). The caller owns where they go (files of an output directory, memory);
/// the recorder only writes and flushes them.
pub struct RunStreams {
    /// The per-cycle trace (CSV).
    pub trace: Stream,
    /// The frame log (`candump -L` format).
    pub candump: Stream,
}

impl std::fmt::Debug for RunStreams {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunStreams").finish_non_exhaustive()
    }
}

impl RunStreams {
    /// Streams that keep nothing (a run whose record is not wanted).
    pub fn discard() -> Self {
        Self {
            trace: Box::new(io::sink()),
            candump: Box::new(io::sink()),
        }
    }
}

/// The decimated series of a run (at most [`super::recorder::PLOT_POINTS`] points each).
#[derive(Debug, Clone, PartialEq)]
pub struct RunSeries {
    /// The plan's name.
    pub plan_name: String,
    /// Measured tool path (forward kinematics of the readings), (x m, y m).
    pub tool_measured_m: Vec<(f64, f64)>,
    /// Planned tool path, (x m, y m).
    pub tool_planned_m: Vec<(f64, f64)>,
    /// Per axis, its name and the tracking error x − x_d over time, (t s, e m).
    pub axis_error_m: Vec<(String, Vec<(f64, f64)>)>,
}

/// Points kept per plotted series.
pub const PLOT_POINTS: usize = 4000;

/// Most received frames a cycle defers logging for; more are logged at once.
const DEFERRED_RX_MAX: usize = 32;

/// Statistics kept over the run (O(1) memory), one entry per axis where per axis.
#[derive(Debug, Clone)]
pub(crate) struct RunStats {
    /// Per-axis |x − x_d|, m, by phase.
    pub axis: Vec<PhaseErrors>,
    /// Tool translation error |(x, y) − (x_d, y_d)|, m, by phase.
    pub tool: PhaseErrors,
    /// Tool rotation error θ − θ_d, rad, by phase.
    pub tool_theta: PhaseErrors,
    /// Latency of each complete cycle (last reading received → last command sent).
    pub latency: LatencyHistogram,
    /// Lowest and highest voltage commanded per axis, V (±∞ before the first command).
    pub command_range_v: Vec<(f64, f64)>,
    plot_tool_ref: Decimator,
    plot_tool_meas: Decimator,
    plot_axis_err: Vec<Decimator>,
}

impl RunStats {
    fn new(axes: usize) -> Self {
        Self {
            axis: vec![PhaseErrors::default(); axes],
            tool: PhaseErrors::default(),
            tool_theta: PhaseErrors::default(),
            latency: LatencyHistogram::default(),
            command_range_v: vec![(f64::INFINITY, f64::NEG_INFINITY); axes],
            plot_tool_ref: Decimator::new(PLOT_POINTS),
            plot_tool_meas: Decimator::new(PLOT_POINTS),
            plot_axis_err: vec![Decimator::new(PLOT_POINTS); axes],
        }
    }

    /// Adds one cycle of `phase` to the statistics and the plotted series.
    fn add(&mut self, phase: Phase, r: &CycleRecord<'_>) {
        for (i, a) in r.axes.iter().enumerate() {
            if let Some(m) = a.measured_m {
                let e = m - a.reference_m;
                self.axis[i].add(phase, e, r.t_s);
                self.plot_axis_err[i].push(r.t_s, e);
            }
        }
        let planned = r.tool_ref;
        self.plot_tool_ref.push(planned[0], planned[1]);
        if let Some(p) = r.tool_measured {
            let e = (p[0] - planned[0]).hypot(p[1] - planned[1]);
            self.tool.add(phase, e, r.t_s);
            self.tool_theta.add(phase, p[2] - planned[2], r.t_s);
            self.plot_tool_meas.push(p[0], p[1]);
        }
    }
}

/// The record of one run as it is being written (see the module docs).
pub(crate) struct Recorder {
    stats: RunStats,
    trace: TraceWriter<Stream>,
    candump: CandumpLog<Stream>,
    /// Frames received inside the current cycle, not yet logged.
    deferred_rx: Vec<(Duration, Frame)>,
    /// The streams are flushed every this many cycles (≥ 1).
    flush_every_cycles: u64,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("rows", &self.trace.rows())
            .field("frames", &self.candump.frames())
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// A recorder of a run of the axes `axis_names` into `streams`; the candump lines name
    /// `iface`. Writes the trace's header at once.
    pub(crate) fn new(
        streams: RunStreams,
        axis_names: &[String],
        iface: &str,
        flush_every_cycles: u64,
    ) -> io::Result<Self> {
        Ok(Self {
            stats: RunStats::new(axis_names.len()),
            trace: TraceWriter::new(streams.trace, axis_names)?,
            candump: CandumpLog::new(streams.candump, iface),
            deferred_rx: Vec::with_capacity(DEFERRED_RX_MAX),
            flush_every_cycles: flush_every_cycles.max(1),
        })
    }

    /// A frame received at `at` (transport clock); `in_cycle` defers its logging until the
    /// cycle's next frame goes out. Logging is best effort: write errors surface at the next
    /// flush.
    pub(crate) fn received(&mut self, at: Duration, frame: Frame, in_cycle: bool) {
        if in_cycle && self.deferred_rx.len() < DEFERRED_RX_MAX {
            self.deferred_rx.push((at, frame));
        } else {
            self.log_deferred();
            let _ = self.candump.log(at, &frame);
        }
    }

    /// A frame sent at `at`: logged after the frames received before it.
    pub(crate) fn sent(&mut self, at: Duration, frame: &Frame) {
        self.log_deferred();
        let _ = self.candump.log(at, frame);
    }

    /// A complete cycle's latency (last reading received → last command sent).
    pub(crate) fn latency(&mut self, latency: Duration) {
        self.stats.latency.add(latency);
    }

    /// One cycle of `phase`: its statistics (the commands' range too when `commanded`: the
    /// laws were stepped and each axis's record holds the voltage sent or to be sent), its trace
    /// row, and every `flush_every_cycles` rows a flush of both streams.
    pub(crate) fn cycle(
        &mut self,
        phase: Phase,
        commanded: bool,
        r: &CycleRecord<'_>,
    ) -> io::Result<()> {
        self.stats.add(phase, r);
        if commanded {
            for (range, a) in self.stats.command_range_v.iter_mut().zip(r.axes) {
                *range = (range.0.min(a.command_v), range.1.max(a.command_v));
            }
        }
        self.trace.write(r)?;
        if self.trace.rows().is_multiple_of(self.flush_every_cycles) {
            self.flush()?;
        }
        Ok(())
    }

    /// Flushes both streams (what was deferred stays deferred).
    pub(crate) fn flush(&mut self) -> io::Result<()> {
        self.trace.flush()?;
        self.candump.flush()
    }

    /// Logs what was deferred and flushes both streams (at the end of a run).
    pub(crate) fn close(&mut self) -> io::Result<()> {
        self.log_deferred();
        self.flush()
    }

    /// The statistics so far.
    pub(crate) fn stats(&self) -> &RunStats {
        &self.stats
    }

    /// The decimated series of the run of `plan_name` over the axes `axis_names`.
    pub(crate) fn series(&self, plan_name: &str, axis_names: &[String]) -> RunSeries {
        let st = &self.stats;
        RunSeries {
            plan_name: plan_name.to_string(),
            tool_measured_m: st.plot_tool_meas.points().to_vec(),
            tool_planned_m: st.plot_tool_ref.points().to_vec(),
            axis_error_m: axis_names
                .iter()
                .zip(&st.plot_axis_err)
                .map(|(name, d)| (name.clone(), d.points().to_vec()))
                .collect(),
        }
    }

    /// Logs the frames received since the last frame went out.
    fn log_deferred(&mut self) {
        for (at, frame) in self.deferred_rx.drain(..) {
            let _ = self.candump.log(at, &frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use can_driver::{CanId, Frame};

    use super::*;
    use crate::runtime::record::{AxisRecord, parse_candump_line};

    /// A stream whose bytes the test can read.
    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);

    impl io::Write for Shared {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl Shared {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    fn recorder(axes: &[&str], flush_every: u64) -> (Recorder, Shared, Shared) {
        let (trace, candump) = (Shared::default(), Shared::default());
        let names: Vec<String> = axes.iter().map(|a| a.to_string()).collect();
        let streams = RunStreams {
            trace: Box::new(trace.clone()),
            candump: Box::new(candump.clone()),
        };
        let r = Recorder::new(streams, &names, "vcan0", flush_every).unwrap();
        (r, trace, candump)
    }

    fn frame(id: u16) -> Frame {
        Frame::new(CanId::standard(id).unwrap(), &[id as u8]).unwrap()
    }

    #[test]
    fn frames_received_in_a_cycle_are_logged_before_the_next_one_sent() {
        let (mut r, _, candump) = recorder(&["a"], 1);
        let ms = Duration::from_millis;
        r.received(ms(1), frame(0x181), true);
        r.received(ms(2), frame(0x182), true);
        r.sent(ms(3), &frame(0x201));
        r.received(ms(4), frame(0x183), false);
        r.received(ms(5), frame(0x184), true);
        r.close().unwrap();
        let ids: Vec<String> = candump
            .text()
            .lines()
            .map(|l| l.split(' ').nth(2).unwrap().to_string())
            .collect();
        assert_eq!(ids, ["181#81", "182#82", "201#01", "183#83", "184#84"]);
        assert!(candump.text().starts_with("(0.001000) vcan0 181#81\n"));
    }

    #[test]
    fn a_cycle_adds_its_errors_by_phase_and_its_row() {
        let (mut r, trace, _) = recorder(&["a", "b"], 2);
        let axes = [
            AxisRecord {
                // Binary fractions: the error 0.25 is exact.
                reference_m: 0.5,
                measured_m: Some(0.75),
                command_v: 10.0,
                sigma_m: 0.0,
            },
            AxisRecord {
                reference_m: 0.0,
                measured_m: None,
                command_v: 20.0,
                sigma_m: 0.0,
            },
        ];
        let row = CycleRecord {
            cycle: 0,
            t_s: 0.25,
            phase: Phase::Moving.name(),
            axes: &axes,
            tool_ref: [0.0, 0.0, 0.0],
            // 3-4-5: a translation error of 5 nm.
            tool_measured: Some([3e-9, 4e-9, 1e-6]),
            latency_s: None,
        };
        r.cycle(Phase::Moving, false, &row).unwrap();
        assert_eq!(trace.text(), "", "buffered: flushed every 2 rows");
        r.cycle(Phase::Rest, false, &row).unwrap();
        assert_eq!(trace.text().lines().count(), 3);
        let st = r.stats();
        let moving = st.axis[0].phase(Phase::Moving);
        assert_eq!((moving.count, moving.max_abs()), (1, Some(0.25)));
        assert_eq!(st.axis[1].phase(Phase::Moving).count, 0, "a missed reading");
        let tool = st.tool.phase(Phase::Rest);
        assert!((tool.max_abs().unwrap() - 5e-9).abs() < 1e-24);
        assert_eq!(st.tool_theta.phase(Phase::Rest).max_abs(), Some(1e-6));
        let s = r.series("p", &["a".into(), "b".into()]);
        assert_eq!(s.axis_error_m[0].1, vec![(0.25, 0.25), (0.25, 0.25)]);
        assert!(s.axis_error_m[1].1.is_empty());
        assert_eq!(s.tool_planned_m.len(), 2);
    }

    #[test]
    fn the_command_range_is_per_axis_and_only_of_commanded_cycles() {
        let names = ["a", "b", "c", "d", "e", "f"];
        let (mut r, _, _) = recorder(&names, 1);
        let mut cycle = |commanded: bool, volts: [f64; 6]| {
            let axes = volts.map(|command_v| AxisRecord {
                command_v,
                ..AxisRecord::default()
            });
            let row = CycleRecord {
                axes: &axes,
                phase: Phase::Moving.name(),
                ..CycleRecord::default()
            };
            r.cycle(Phase::Moving, commanded, &row).unwrap();
        };
        cycle(true, [5.0, 1.0, 1.0, 1.0, 1.0, 100.0]);
        cycle(true, [-2.0, 1.0, 3.0, 1.0, 1.0, 100.0]);
        // A cycle stopped before its laws were stepped holds no command (zeros): not counted.
        cycle(false, [0.0; 6]);
        let range = &r.stats().command_range_v;
        assert_eq!(range.len(), 6);
        assert_eq!(
            (range[0], range[1], range[2], range[5]),
            ((-2.0, 5.0), (1.0, 1.0), (1.0, 3.0), (100.0, 100.0))
        );
    }

    #[test]
    fn a_frame_outside_a_cycle_is_logged_at_once_and_at_most_32_wait_inside_one() {
        let (mut r, _, candump) = recorder(&["a"], 1);
        let lines = |c: &Shared| c.text().lines().count();
        r.received(Duration::ZERO, frame(0x180), false);
        r.flush().unwrap();
        assert_eq!(lines(&candump), 1, "outside a cycle: logged at once");
        for i in 0..32u16 {
            r.received(Duration::from_micros(u64::from(i)), frame(0x181 + i), true);
        }
        r.flush().unwrap();
        assert_eq!(
            lines(&candump),
            1,
            "32 frames of a cycle wait for its next frame out"
        );
        r.received(Duration::from_micros(40), frame(0x1A1), true);
        r.flush().unwrap();
        let ids: Vec<u32> = candump
            .text()
            .lines()
            .map(|l| parse_candump_line(l).unwrap().2.id().raw())
            .collect();
        let expected: Vec<u32> = (0x180..=0x1A1).collect();
        assert_eq!(
            ids, expected,
            "the 33rd is logged at once, after the 32 in order"
        );
    }

    #[test]
    fn tool_errors_are_measured_from_the_planned_pose() {
        let (mut r, _, _) = recorder(&["a"], 1);
        let axes = [AxisRecord::default()];
        // Planned (1, 2) µm at 0.5 rad; measured (4, 6) µm at 0.25 rad: a 3-4-5 triangle, 5 µm
        // off, and θ − θ_d = −0.25 rad.
        let row = CycleRecord {
            axes: &axes,
            tool_ref: [1e-6, 2e-6, 0.5],
            tool_measured: Some([4e-6, 6e-6, 0.25]),
            ..CycleRecord::default()
        };
        r.cycle(Phase::Moving, false, &row).unwrap();
        let st = r.stats();
        let e = st.tool.phase(Phase::Moving).max_abs().unwrap();
        assert!((e - 5e-6).abs() < 1e-18, "{e}");
        assert_eq!(st.tool_theta.phase(Phase::Moving).max_abs(), Some(0.25));
        assert_eq!(
            r.series("p", &["a".into()]).tool_measured_m,
            vec![(4e-6, 6e-6)]
        );
    }

    #[test]
    fn latencies_go_into_the_histogram() {
        let (mut r, _, _) = recorder(&["a"], 1);
        r.latency(Duration::from_micros(10));
        r.latency(Duration::from_micros(30));
        let h = &r.stats().latency;
        assert_eq!((h.count(), h.max_s()), (2, 30e-6));
    }
}
