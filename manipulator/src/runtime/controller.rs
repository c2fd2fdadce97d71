//! The controller: the per-cycle loop over one trajectory clock and the safe stop. It hands the
//! bring-up to [`super::startup`] and each received reading to [`super::intake`], which never
//! call back into it.
//!
//! # Cycle protocol (what the stage node must do)
//!
//! * Cycle k starts with `SYNC{cycle: k}` (k wraps at 2³²). The node samples its sensors at
//!   SYNC and answers with one reading per axis (AXIS_READING per axis on classical CAN, one
//!   PACKED_READINGS on CAN FD) whose `seq` advances by one per SYNC. The first reading of
//!   each stream in the run fixes the offset between its `seq` and `k mod 256` (0 for a node
//!   that counts from the run's first SYNC; the virtual node counts the SYNCs it answered, so
//!   a second run against the same node has another offset); a reading of cycle k is one
//!   whose `seq − offset = k mod 256`. A first reading that arrived late (after the next
//!   SYNC) fixes a wrong offset; the first on-time reading after it then maps to a cycle
//!   not yet started, which no reading can answer, and fixes the offset again
//!   ([`Counters::offset_resyncs`]). The reading's position is the axis's joint position q
//!   (m from the stage's home), the coordinate of the planner's axis references.
//! * The controller answers with one command per axis, `seq = k mod 256` (AXIS_COMMAND, or
//!   one PACKED_COMMANDS). The node applies it at SYNC k+1 (one sample of transport delay,
//!   the law's `transport_delay_samples = 1`).
//! * A reading of cycle k that arrives after cycle k's commands went out is *late*: counted
//!   and discarded. A reading that has not arrived by then is *missed*: the axis holds its
//!   last command (its law is not stepped that cycle); more than
//!   [`RuntimeConfig::max_consecutive_missed`] consecutive misses on an axis is sensor
//!   silence and stops the run.
//!
//! # Takeover and approach
//!
//! At startup the controller writes each axis's rest voltage (the law's bias k̂·x₀) and the
//! ramp rate to the node, and waits until a disabled output could have ramped there from
//! anywhere in its range. At cycle 0 each law starts from the position the node reports under
//! that voltage ([`SampledLaw::start_from_hold`]), and the first
//! [`RuntimeConfig::approach_s`] of cycles move the axes from there to the plan's start on a
//! quintic ([`Approach`], phase `approach`, outside the error statistics); the plan's cycle 0
//! follows. An axis farther from the start than [`RuntimeConfig::max_start_offset_m`], or than
//! the approach can move within the axis's velocity and acceleration limits, stops the run
//! before any command is sent.
//!
//! # Driving it
//!
//! Simulated time (one thread, bus latency 0), per cycle k with period T:
//! `clock.set(k·T); ctl.begin_cycle()?; node handles SYNC; ctl.finish_cycle()?; node stores
//! commands`, while `ctl.is_running()`. Before that, call [`Controller::poll_startup`] (with
//! the node polled and the clock advanced in between) until it returns `true`. Real time:
//! [`super::realtime::run_realtime`].

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axis_control::{Reference, SampledController, SampledLaw};
use can_driver::protocol::{
    AxisCommand, Control, ControlRequest, ErrorRegister, FaultCode, Heartbeat, NodeState,
    PackedCommands, Sync,
};
use can_driver::{
    AxisIndex, AxisMask, Frame, MAX_AXES, Message, NodeId, Received, RxEvent, Transport,
};

use crate::kinematics::{AxisVector, ToolVector};

use super::approach::Approach;
use super::config::BusLayout;
use super::intake::{Intake, Now, Verdict};
use super::phases::Phase;
use super::preflight::Prepared;
use super::record::{AxisRecord, CandumpLog, CycleRecord, TraceWriter};
use super::startup::{Startup, Tokens};
use super::stats::{Decimator, LatencyHistogram, PhaseErrors};
use super::stop::{RuntimeError, StopReason};

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counters {
    /// Cycles run (SYNCs sent).
    pub cycles: u64,
    /// Cycles in which at least one reading was missing at the deadline.
    pub missed_cycles: u64,
    /// Readings missing at their cycle's deadline (summed over axes).
    pub missed_readings: u64,
    /// Readings that arrived after their cycle's deadline (discarded).
    pub late_readings: u64,
    /// Readings whose status said the sensor value is invalid (treated as missed).
    pub invalid_readings: u64,
    /// Frames that did not decode (ignored).
    pub malformed_frames: u64,
    /// Frames that decoded but were not for this controller (other nodes, other kinds).
    pub ignored_frames: u64,
    /// Sequence gaps on the reading streams.
    pub sequence_gaps: u64,
    /// Times a reading stream's seq offset was fixed again because a reading mapped to a
    /// cycle not yet started (the first reading had arrived late).
    pub offset_resyncs: u64,
    /// Bus error events reported by the transport.
    pub bus_errors: u64,
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames received.
    pub frames_received: u64,
}

/// The controller's state.
#[derive(Debug, Clone, PartialEq)]
pub enum RunState {
    /// The startup handshake is in progress.
    Starting,
    /// Cycles are running.
    Running,
    /// The run stopped (safe stop sent).
    Stopped(StopReason),
}

/// Statistics kept over the run (O(1) memory).
#[derive(Debug, Clone)]
pub(crate) struct RunStats {
    /// Per-axis |x − x_d|, m, by phase.
    pub axis: [PhaseErrors; 3],
    /// Tool translation error |(x, y) − (x_d, y_d)|, m, by phase.
    pub tool: PhaseErrors,
    /// Tool rotation error θ − θ_d, rad, by phase.
    pub tool_theta: PhaseErrors,
    pub latency: LatencyHistogram,
    pub command_range_v: [(f64, f64); 3],
    pub plot_tool_ref: Decimator,
    pub plot_tool_meas: Decimator,
    pub plot_axis_err: [Decimator; 3],
}

/// Points kept per plotted series.
pub const PLOT_POINTS: usize = 4000;

impl RunStats {
    fn new() -> Self {
        Self {
            axis: Default::default(),
            tool: PhaseErrors::default(),
            tool_theta: PhaseErrors::default(),
            latency: LatencyHistogram::default(),
            command_range_v: [(f64::INFINITY, f64::NEG_INFINITY); 3],
            plot_tool_ref: Decimator::new(PLOT_POINTS),
            plot_tool_meas: Decimator::new(PLOT_POINTS),
            plot_axis_err: [
                Decimator::new(PLOT_POINTS),
                Decimator::new(PLOT_POINTS),
                Decimator::new(PLOT_POINTS),
            ],
        }
    }
}

/// The controller runtime over one transport (see the module docs).
pub struct Controller<T: Transport> {
    pub(crate) prep: Prepared,
    transport: T,
    node: NodeId,
    laws: [SampledLaw; 3],
    lead: u64,
    /// Which cycle each reading belongs to, and whether it is taken.
    intake: Intake,
    pub(crate) state: RunState,
    /// The bring-up handshake (until [`RunState::Running`]).
    startup: Startup,
    tokens: Tokens,
    heartbeat_counter: u8,
    next_heartbeat_at: Duration,
    cycle: u64,
    in_cycle: bool,
    last_command_v: [f64; 3],
    consecutive_missed: [u32; 3],
    pub(crate) counters: Counters,
    pub(crate) stats: RunStats,
    trace: TraceWriter<Stream>,
    candump: CandumpLog<Stream>,
    stop: Arc<AtomicBool>,
    axes_mask: AxisMask,
    pending_stop: Option<StopReason>,
    /// Cycles of the approach before the plan's first cycle.
    approach_cycles: u64,
    /// The approach, fixed by the readings of cycle 0.
    approach: Option<Approach>,
    /// When the last frame was written (the transport's clock).
    last_sent_at: Duration,
    /// The current cycle's references (now, lead), computed after its SYNC went out so the
    /// path from the readings to the commands does not include the kinematics.
    cycle_refs: Option<([Reference; 3], [Reference; 3])>,
    /// Frames received inside a cycle, logged to `candump.log` only once the cycle's first
    /// frame goes out (they are all older than it, so the log stays in time order), to keep
    /// the formatting off the path from the readings to the commands.
    deferred_rx: Vec<(Duration, Frame)>,
}

/// Most received frames a cycle defers logging for; more are logged at once.
const DEFERRED_RX_MAX: usize = 32;

impl<T: Transport> std::fmt::Debug for Controller<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// The three axes' wire indices.
const AXES: [AxisIndex; 3] = {
    const fn at(i: u8) -> AxisIndex {
        match AxisIndex::new(i) {
            Some(a) => a,
            None => panic!("axis index out of range"),
        }
    }
    [at(0), at(1), at(2)]
};

fn axis(i: usize) -> AxisIndex {
    AXES[i]
}

/// A stream the run writes as it goes (each is buffered by the controller).
pub type Stream = Box<dyn std::io::Write + Send>;

/// Where a run streams its record: one row per cycle ([`super::record::TraceWriter`], the
/// columns of `trace.csv`) and every frame sent and received ([`super::record::CandumpLog`],
/// `candump -L` lines). The caller owns where they go (files of an output directory, memory);
/// the controller only writes and flushes them.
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
            trace: Box::new(std::io::sink()),
            candump: Box::new(std::io::sink()),
        }
    }
}

impl<T: Transport> Controller<T> {
    /// A controller for a checked run over `transport`, streaming its record into `streams`.
    /// [`Controller::finish`] flushes them and returns the summary and the plot series.
    pub fn new(prep: Prepared, transport: T, streams: RunStreams) -> Result<Self, RuntimeError> {
        let sampled = prep.config.sampled_config();
        let mk = |i: usize| {
            SampledLaw::new(prep.laws[i], sampled).map_err(|source| RuntimeError::Law {
                axis: prep.axis_names[i].clone(),
                source,
            })
        };
        let laws = [mk(0)?, mk(1)?, mk(2)?];
        let lead = laws[0].reference_lead_samples() as u64;
        let trace = TraceWriter::new(streams.trace, &prep.axis_names)?;
        let candump = CandumpLog::new(streams.candump, &prep.config.log_iface);
        let now = transport.now();
        let last_command_v = [
            prep.laws[0].bias_v,
            prep.laws[1].bias_v,
            prep.laws[2].bias_v,
        ];
        let approach_cycles = (prep.config.approach_s * prep.config.rate_hz).round() as u64;
        let mut mask = AxisMask::NONE;
        for i in 0..3 {
            mask = mask.with(axis(i));
        }
        let startup = Startup::new(&prep, mask, now);
        let intake = Intake::new(prep.config.max_consecutive_missed);
        Ok(Self {
            node: prep.config.node,
            prep,
            transport,
            laws,
            lead,
            intake,
            state: RunState::Starting,
            startup,
            tokens: Tokens::new(),
            heartbeat_counter: 0,
            next_heartbeat_at: now,
            cycle: 0,
            in_cycle: false,
            last_command_v,
            consecutive_missed: [0; 3],
            counters: Counters::default(),
            stats: RunStats::new(),
            trace,
            candump,
            stop: Arc::new(AtomicBool::new(false)),
            axes_mask: mask,
            pending_stop: None,
            approach_cycles,
            approach: None,
            last_sent_at: now,
            cycle_refs: None,
            deferred_rx: Vec::with_capacity(DEFERRED_RX_MAX),
        })
    }

    /// The checked run.
    pub fn prepared(&self) -> &Prepared {
        &self.prep
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The state.
    pub fn state(&self) -> &RunState {
        &self.state
    }

    /// Whether cycles are running.
    pub fn is_running(&self) -> bool {
        self.state == RunState::Running
    }

    /// The next cycle number (cycles completed so far).
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// Cycles of the whole run.
    pub fn total_cycles(&self) -> u64 {
        self.prep.total_cycles() + self.approach_cycles
    }

    /// The plan's cycle index of run cycle `k`, `None` during the approach.
    fn plan_cycle(&self, k: u64) -> Option<u64> {
        k.checked_sub(self.approach_cycles)
    }

    /// The axis references of run cycle `k`: the approach, then the plan.
    fn references(&self, k: u64) -> [Reference; 3] {
        match (self.plan_cycle(k), &self.approach) {
            (Some(j), _) => self.prep.axis_references(j),
            (None, Some(a)) => std::array::from_fn(|i| a.reference(i, k)),
            (None, None) => self.prep.axis_references(0),
        }
    }

    /// The phase of run cycle `k`.
    fn phase(&self, k: u64) -> Phase {
        self.plan_cycle(k)
            .map_or(Phase::Approach, |j| self.prep.phase(j))
    }

    /// Takes the stage over at cycle 0: each law starts from the position it found under the
    /// rest voltage the node holds (the law's bias, configured at startup), and the approach
    /// runs from there to the plan's start. `None`, or the reason to stop.
    fn take_over(&mut self) -> Option<StopReason> {
        let start = self.prep.axis_references(0);
        let t_a = self.approach_cycles as f64 * self.prep.config.period_s();
        let mut from = start.map(|r| r.x);
        for i in 0..3 {
            let Some((y0, _)) = self.intake.readings()[i] else {
                continue;
            };
            let (v_max, a_max) = self.prep.motion_limits[i];
            let limit = if self.approach_cycles == 0 {
                self.prep.config.max_tracking_error_m
            } else {
                self.prep
                    .config
                    .max_start_offset_m
                    .min(Approach::largest_offset_m(t_a, v_max, a_max))
            };
            let offset = (y0 - start[i].x).abs();
            if offset > limit {
                return Some(StopReason::StartOffset {
                    axis: self.prep.axis_names[i].clone(),
                    offset_m: offset,
                    limit_m: limit,
                });
            }
            self.laws[i].start_from_hold(y0, self.prep.laws[i].bias_v);
            from[i] = y0;
        }
        self.approach = Some(Approach::new(
            from,
            start.map(|r| r.x),
            self.approach_cycles,
            self.prep.config.period_s(),
        ));
        None
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// A flag that, once set (e.g. from a Ctrl-C handler), stops the run safely at the next
    /// cycle start.
    pub fn stop_handle(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// Stops the run safely now, with `reason` (no-op when already stopped).
    pub fn safe_stop(&mut self, reason: StopReason) {
        if matches!(self.state, RunState::Stopped(_)) {
            return;
        }
        let req = Message::Control(Control {
            node: self.node,
            request: ControlRequest::SafeStop,
            axes: self.axes_mask,
            token: self.tokens.take(),
        });
        let reason = match self.send(&req) {
            Ok(()) => reason,
            Err(e) => match reason {
                StopReason::Bus { detail } => StopReason::Bus {
                    detail: format!("{detail}; the safe-stop request failed too: {e}"),
                },
                other => StopReason::Bus {
                    detail: format!("{other}; then the safe-stop request failed: {e}"),
                },
            },
        };
        self.in_cycle = false;
        self.state = RunState::Stopped(reason);
        let _ = self.trace.flush();
        let _ = self.candump.flush();
    }

    fn send(&mut self, msg: &Message) -> Result<(), can_driver::Error> {
        let frame = msg.encode()?;
        self.transport.send(&frame)?;
        let at = self.transport.now();
        self.last_sent_at = at;
        self.counters.frames_sent += 1;
        // The record is best effort here; write errors surface at the next flush.
        self.log_deferred();
        let _ = self.candump.log(at, &frame);
        Ok(())
    }

    /// Logs the frames received since the last frame went out.
    fn log_deferred(&mut self) {
        for (at, frame) in self.deferred_rx.drain(..) {
            let _ = self.candump.log(at, &frame);
        }
    }

    fn send_heartbeat_if_due(&mut self) -> Result<(), can_driver::Error> {
        let now = self.transport.now();
        if now < self.next_heartbeat_at {
            return Ok(());
        }
        self.next_heartbeat_at = now + self.prep.config.heartbeat_period;
        let state = if matches!(self.state, RunState::Stopped(_)) {
            NodeState::Stopped
        } else {
            NodeState::Operational
        };
        let hb = Message::Heartbeat(Heartbeat {
            node: NodeId::CONTROLLER,
            state,
            counter: self.heartbeat_counter,
            enabled: AxisMask::NONE,
            error_register: ErrorRegister::default(),
        });
        self.heartbeat_counter = self.heartbeat_counter.wrapping_add(1);
        self.send(&hb)
    }

    /// Drains everything already received.
    pub fn poll_rx(&mut self) -> Result<(), RuntimeError> {
        while let Some(rx) = self.transport.try_recv()? {
            self.ingest(rx);
        }
        Ok(())
    }

    /// Handles one received item (frame, bus error or remote frame).
    pub fn ingest(&mut self, rx: Received) {
        self.counters.frames_received += 1;
        let frame = match rx.event {
            RxEvent::Frame(f) => f,
            RxEvent::BusError(_) => {
                self.counters.bus_errors += 1;
                return;
            }
            RxEvent::Remote { .. } => {
                self.counters.ignored_frames += 1;
                return;
            }
        };
        if self.in_cycle && self.deferred_rx.len() < DEFERRED_RX_MAX {
            self.deferred_rx.push((rx.timestamp, frame));
        } else {
            self.log_deferred();
            let _ = self.candump.log(rx.timestamp, &frame);
        }
        let msg = match Message::decode(&frame) {
            Ok(m) => m,
            Err(_) => {
                self.counters.malformed_frames += 1;
                return;
            }
        };
        if msg.node() != Some(self.node) {
            self.counters.ignored_frames += 1;
            return;
        }
        match msg {
            Message::AxisReading(r) => match self.intake.axis_reading(&r, self.now(), rx.timestamp)
            {
                Some(v) => self.judged(usize::from(r.axis.get()), v),
                None => self.counters.ignored_frames += 1,
            },
            Message::PackedReadings(p) => {
                for (i, v) in self.intake.packed(&p, self.now(), rx.timestamp) {
                    self.judged(i, v);
                }
            }
            Message::Emergency(e) => {
                if e.code != FaultCode::NO_FAULT {
                    let axis = e
                        .axis
                        .and_then(|a| self.prep.axis_names.get(usize::from(a.get())).cloned())
                        .map_or_else(|| "node".to_string(), |a| format!("axis `{a}`"));
                    let detail = format!(
                        "EMCY {} on {axis} (data 0x{:08X}, error register 0x{:02X})",
                        e.code,
                        e.data,
                        e.error_register.bits()
                    );
                    self.fault(detail);
                }
            }
            Message::Heartbeat(h) => {
                self.startup.heartbeat(h);
                if self.state == RunState::Running {
                    if h.state == NodeState::Fault {
                        self.fault(format!(
                            "heartbeat state fault (error register 0x{:02X})",
                            h.error_register.bits()
                        ));
                    } else if h.state != NodeState::Operational {
                        self.fault(format!("node left operational: state {}", h.state.name()));
                    }
                }
            }
            Message::ConfigAck(a) => {
                if !self.startup.config_ack(&a) {
                    self.counters.ignored_frames += 1;
                }
            }
            _ => self.counters.ignored_frames += 1,
        }
    }

    fn fault(&mut self, detail: String) {
        match self.state {
            RunState::Running => self.pending_stop = Some(StopReason::StageFault { detail }),
            RunState::Starting => self.startup.fault(RuntimeError::NodeFault(detail)),
            RunState::Stopped(_) => {}
        }
    }

    /// Where the run is, for the intake.
    fn now(&self) -> Now {
        Now {
            cycle: self.in_cycle.then_some(self.cycle as u8),
            running: self.state == RunState::Running,
        }
    }

    /// Counts what the intake made of axis `i`'s sample, and stops on a fault.
    fn judged(&mut self, i: usize, verdict: Verdict) {
        self.counters.sequence_gaps = self.intake.gaps();
        self.counters.offset_resyncs = self.intake.resyncs();
        let axis = || self.prep.axis_names[i].clone();
        let fault = match verdict {
            Verdict::Taken => None,
            Verdict::Late => {
                self.counters.late_readings += 1;
                None
            }
            Verdict::Invalid => {
                self.counters.invalid_readings += 1;
                None
            }
            Verdict::AxisFault => Some(format!("axis `{}` reports an axis fault", axis())),
            Verdict::SafeStop { watchdog_expired } => Some(format!(
                "axis `{}` is in safe stop (watchdog expired: {watchdog_expired})",
                axis()
            )),
        };
        if let Some(detail) = fault {
            self.fault(detail);
        }
    }

    /// One step of the startup handshake ([`super::startup`]): handles what was received and
    /// sends what is due. Returns `Ok(true)` once the stage is operational with all axes
    /// enabled (the state is then [`RunState::Running`]).
    pub fn poll_startup(&mut self) -> Result<bool, RuntimeError> {
        match self.state {
            RunState::Starting => {}
            RunState::Running => return Ok(true),
            RunState::Stopped(_) => return Err(RuntimeError::WrongState("stopped")),
        }
        self.poll_rx()?;
        self.send_heartbeat_if_due()?;
        let mut out = Vec::new();
        let done = self
            .startup
            .step(self.transport.now(), &mut self.tokens, &mut out)?;
        for msg in &out {
            self.send(msg)?;
        }
        if done {
            self.state = RunState::Running;
        }
        Ok(done)
    }

    /// Runs [`Controller::poll_startup`] until the stage is enabled, waiting on the transport
    /// between steps (for real-time transports).
    pub fn startup_blocking(&mut self) -> Result<(), RuntimeError> {
        while !self.poll_startup()? {
            if let Some(rx) = self.transport.recv_timeout(Duration::from_millis(5))? {
                self.ingest(rx);
            }
        }
        Ok(())
    }

    /// Starts cycle k: checks the stop flag, handles what was received, sends SYNC(k).
    /// A no-op when not running.
    pub fn begin_cycle(&mut self) -> Result<(), RuntimeError> {
        if self.state != RunState::Running {
            return Ok(());
        }
        self.poll_rx()?;
        if self.stop.load(Ordering::Relaxed) {
            self.safe_stop(StopReason::Interrupted);
            return Ok(());
        }
        if let Some(reason) = self.pending_stop.take() {
            self.safe_stop(reason);
            return Ok(());
        }
        if let Err(e) = self.send_heartbeat_if_due() {
            self.safe_stop(StopReason::Bus {
                detail: e.to_string(),
            });
            return Ok(());
        }
        self.intake.begin_cycle();
        self.in_cycle = true;
        let sync = Message::Sync(Sync {
            cycle: self.cycle as u32,
        });
        if let Err(e) = self.send(&sync) {
            self.safe_stop(StopReason::Bus {
                detail: e.to_string(),
            });
        }
        self.counters.cycles += 1;
        // Cycle 0's references wait for its readings (the approach starts from them).
        let k = self.cycle;
        self.cycle_refs = (k > 0).then(|| (self.references(k), self.references(k + self.lead)));
        Ok(())
    }

    /// Whether every axis's reading of the current cycle has arrived.
    pub fn readings_complete(&self) -> bool {
        self.intake.complete()
    }

    /// Ends cycle k: handles what was received (unless every reading is in already: the
    /// real-time loop received them, and what came after them waits for the next cycle's
    /// start, off the path from reading to command), steps each axis's law with its reading
    /// and the reference `lead` samples ahead (or holds the last command for a missed
    /// reading), checks the limits, sends the commands and records the cycle. A no-op when
    /// not running.
    pub fn finish_cycle(&mut self) -> Result<(), RuntimeError> {
        if self.state != RunState::Running || !self.in_cycle {
            return Ok(());
        }
        if !self.readings_complete() {
            self.poll_rx()?;
        }
        if let Some(reason) = self.pending_stop.take() {
            self.safe_stop(reason);
            return Ok(());
        }
        let k = self.cycle;
        if k == 0
            && let Some(reason) = self.take_over()
        {
            self.safe_stop(reason);
            return Ok(());
        }
        let cfg = &self.prep.config;
        let t_s = k as f64 * cfg.period_s();
        let mut axes = [AxisRecord::default(); 3];
        let mut missed_any = false;
        let mut last_rx = Duration::ZERO;
        let mut stop = None;
        let (refs_now, refs_lead) = match self.cycle_refs.take() {
            Some(r) => r,
            None => (self.references(k), self.references(k + self.lead)),
        };
        for (i, rec) in axes.iter_mut().enumerate() {
            let r_now = refs_now[i];
            rec.reference_m = r_now.x;
            match self.intake.readings()[i] {
                Some((pos, at)) => {
                    self.consecutive_missed[i] = 0;
                    last_rx = last_rx.max(at);
                    rec.measured_m = Some(pos);
                    let stroke = self.prep.strokes_m[i];
                    let err = (pos - r_now.x).abs();
                    if pos < stroke.0 || pos > stroke.1 {
                        stop.get_or_insert(StopReason::StrokeLimit {
                            axis: self.prep.axis_names[i].clone(),
                            position_m: pos,
                            stroke_m: stroke,
                            time_s: t_s,
                        });
                    } else if err > cfg.max_tracking_error_m {
                        stop.get_or_insert(StopReason::TrackingError {
                            axis: self.prep.axis_names[i].clone(),
                            error_m: err,
                            limit_m: cfg.max_tracking_error_m,
                            time_s: t_s,
                        });
                    }
                }
                None => {
                    missed_any = true;
                    self.counters.missed_readings += 1;
                    self.consecutive_missed[i] += 1;
                    if self.consecutive_missed[i] > cfg.max_consecutive_missed {
                        stop.get_or_insert(StopReason::SensorSilence {
                            axis: self.prep.axis_names[i].clone(),
                            cycles: self.consecutive_missed[i],
                        });
                    }
                }
            }
        }
        if missed_any {
            self.counters.missed_cycles += 1;
        }
        if let Some(reason) = stop {
            self.record(k, t_s, axes, None)?;
            self.safe_stop(reason);
            return Ok(());
        }
        for (i, rec) in axes.iter_mut().enumerate() {
            let v = match rec.measured_m {
                Some(pos) => {
                    let c = self.laws[i].step(pos, &refs_lead[i]);
                    rec.sigma_m = c.sigma;
                    c.voltage_v
                }
                None => self.last_command_v[i],
            };
            // The law clamps already; this guards the wire against any path that did not.
            let v = self.prep.laws[i].limits.clamp(v);
            self.last_command_v[i] = v;
            rec.command_v = v;
            let range = &mut self.stats.command_range_v[i];
            *range = (range.0.min(v), range.1.max(v));
        }
        let sent = self.send_commands(k);
        if let Err(e) = sent {
            self.record(k, t_s, axes, None)?;
            self.safe_stop(StopReason::Bus {
                detail: e.to_string(),
            });
            return Ok(());
        }
        // Ends when the last command frame was written (before its logging).
        let latency = (!missed_any).then(|| self.last_sent_at.saturating_sub(last_rx));
        if let Some(l) = latency {
            self.stats.latency.add(l);
        }
        self.in_cycle = false;
        self.record(k, t_s, axes, latency.map(|l| l.as_secs_f64()))?;
        self.cycle += 1;
        if self.cycle >= self.total_cycles() {
            self.safe_stop(StopReason::Completed);
        }
        Ok(())
    }

    fn send_commands(&mut self, k: u64) -> Result<(), can_driver::Error> {
        let seq = k as u8;
        match self.prep.config.layout {
            BusLayout::Classical => {
                for i in 0..3 {
                    self.send(&Message::AxisCommand(AxisCommand {
                        node: self.node,
                        axis: axis(i),
                        seq,
                        voltage_v: self.last_command_v[i],
                    }))?;
                }
                Ok(())
            }
            BusLayout::Fd { .. } => {
                let mut voltages_v = [None; MAX_AXES];
                for (slot, v) in voltages_v.iter_mut().zip(self.last_command_v) {
                    *slot = Some(v);
                }
                self.send(&Message::PackedCommands(PackedCommands {
                    node: self.node,
                    seq,
                    voltages_v,
                }))
            }
        }
    }

    fn record(
        &mut self,
        k: u64,
        t_s: f64,
        axes: [AxisRecord; 3],
        latency_s: Option<f64>,
    ) -> Result<(), RuntimeError> {
        let phase = self.phase(k);
        let tool_ref = self.prep.tool_reference(self.plan_cycle(k).unwrap_or(0));
        let tool_measured = match (axes[0].measured_m, axes[1].measured_m, axes[2].measured_m) {
            (Some(a), Some(b), Some(c)) => self
                .prep
                .kinematics
                .forward_from(
                    &AxisVector::new(a, b, c),
                    &ToolVector::new(tool_ref[0], tool_ref[1], tool_ref[2]),
                )
                .ok()
                .map(|p| [p.x, p.y, p.z]),
            _ => None,
        };
        let st = &mut self.stats;
        for (i, a) in axes.iter().enumerate() {
            if let Some(m) = a.measured_m {
                let e = m - a.reference_m;
                st.axis[i].add(phase, e, t_s);
                st.plot_axis_err[i].push(t_s, e);
            }
        }
        st.plot_tool_ref.push(tool_ref[0], tool_ref[1]);
        if let Some(p) = tool_measured {
            let e = (p[0] - tool_ref[0]).hypot(p[1] - tool_ref[1]);
            let et = p[2] - tool_ref[2];
            st.tool.add(phase, e, t_s);
            st.tool_theta.add(phase, et, t_s);
            st.plot_tool_meas.push(p[0], p[1]);
        }
        self.trace.write(&CycleRecord {
            cycle: k,
            t_s,
            phase: phase.name(),
            axes,
            tool_ref,
            tool_measured,
            latency_s,
        })?;
        if self
            .trace
            .rows()
            .is_multiple_of(self.prep.config.flush_every_cycles.max(1))
        {
            self.trace.flush()?;
            self.candump.flush()?;
        }
        Ok(())
    }

    /// Flushes the streamed files and hands them (with the transport) to the summary step.
    pub(crate) fn close_streams(&mut self) -> Result<(), RuntimeError> {
        self.log_deferred();
        self.trace.flush()?;
        self.candump.flush()?;
        Ok(())
    }
}
