//! The controller: the per-cycle loop over one trajectory clock and the safe stop. It hands the
//! bring-up to [`super::startup`] and each received reading to [`super::intake`], which never
//! call back into it; what it receives and what the node reports is its watch of the node
//! (`controller/node_watch.rs`).
//!
//! # Cycle protocol (what the stage node must do)
//!
//! * Cycle k starts with a SYNC (CiA 301's, without counter). The node samples its sensors
//!   at SYNC and answers with one reading per axis (AXIS_READING per axis on classical CAN, one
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
    AxisCommand, Heartbeat, Nmt, NmtCommand, NodeState, PackedCommands, Sync,
};
use can_driver::{AxisIndex, MAX_AXES, Message, NodeId, OwnedIds, Transport};

use super::approach::Approach;
use super::config::BusLayout;
use super::intake::Intake;
use super::phases::Phase;
use super::preflight::Prepared;
use super::record::{AxisRecord, CycleRecord};
use super::recorder::{Recorder, RunStreams};
use super::startup::Startup;
use super::stop::{RuntimeError, StopReason};

mod node_watch;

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
    /// Frames that decoded but were not for this controller (other nodes, other kinds, SDO
    /// responses that answer no transfer of its own).
    pub ignored_frames: u64,
    /// Sequence gaps on the reading streams.
    pub sequence_gaps: u64,
    /// Times a reading stream's seq offset was fixed again because a reading mapped to a
    /// cycle not yet started (the first reading had arrived late).
    pub offset_resyncs: u64,
    /// Bus error events reported by the transport.
    pub bus_errors: u64,
    /// Frames on one of the controller's own ids from another sender (ID collisions).
    pub id_collisions: u64,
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

/// One axis's loop: its wire index, its law and what the law last did.
#[derive(Debug, Clone)]
struct AxisLoop {
    index: AxisIndex,
    law: SampledLaw,
    /// The voltage sent last (held while readings are missed), V.
    last_command_v: f64,
    /// Readings missed in a row.
    consecutive_missed: u32,
}

/// The controller's own heartbeat (producer): when it is next due.
#[derive(Debug, Clone, Copy)]
struct HeartbeatProducer {
    next_at: Duration,
}

impl HeartbeatProducer {
    /// Whether a heartbeat is due at `now`; the next one is then due `period` later.
    fn due(&mut self, now: Duration, period: Duration) -> bool {
        if now < self.next_at {
            return false;
        }
        self.next_at = now + period;
        true
    }
}

/// What the readings of one cycle showed, before any law is stepped.
#[derive(Debug, Clone)]
struct CycleReadings {
    /// Some axis's reading was missed.
    missed_any: bool,
    /// When the last of them arrived (transport clock).
    last_rx: Duration,
    /// The first limit a reading broke, or sensor silence.
    stop: Option<StopReason>,
}

/// The controller runtime over one transport (see the module docs).
pub struct Controller<T: Transport> {
    pub(crate) prep: Prepared,
    transport: T,
    node: NodeId,
    /// The ids this controller owns: a frame on one from another sender is a collision.
    owned: OwnedIds,
    /// One loop per axis of the run, in axis order.
    axes: Vec<AxisLoop>,
    /// The law's reference lead, samples.
    lead: u64,
    /// Which cycle each reading belongs to, and whether it is taken.
    intake: Intake,
    pub(crate) state: RunState,
    /// The bring-up handshake (until [`RunState::Running`]).
    startup: Startup,
    heartbeat: HeartbeatProducer,
    cycle: u64,
    in_cycle: bool,
    pub(crate) counters: Counters,
    /// Statistics, trace and candump.
    pub(crate) recorder: Recorder,
    stop: Arc<AtomicBool>,
    pending_stop: Option<StopReason>,
    /// Cycles of the approach before the plan's first cycle.
    approach_cycles: u64,
    /// The approach, fixed by the readings of cycle 0.
    approach: Option<Approach>,
    /// When the last frame was written (the transport's clock).
    last_sent_at: Duration,
    /// The current cycle's references (now, and `lead` samples ahead), one per axis, computed
    /// after its SYNC went out so the path from the readings to the commands does not include
    /// the kinematics; `refs_ready` says they are this cycle's.
    refs_now: Vec<Reference>,
    refs_lead: Vec<Reference>,
    refs_ready: bool,
    /// The current cycle's record of each axis.
    records: Vec<AxisRecord>,
}

impl<T: Transport> std::fmt::Debug for Controller<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("state", &self.state)
            .field("cycle", &self.cycle)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// The loop of each axis of `prep`: its law at the run's sampling, holding its rest voltage.
fn axis_loops(prep: &Prepared) -> Result<Vec<AxisLoop>, RuntimeError> {
    let sampled = prep.config.sampled_config();
    (0..prep.axis_count())
        .map(|i| {
            let law =
                SampledLaw::new(prep.laws[i], sampled).map_err(|source| RuntimeError::Law {
                    axis: prep.axis_names[i].clone(),
                    source,
                })?;
            // Preflight refused more axes than the protocol addresses.
            let index = u8::try_from(i)
                .ok()
                .and_then(AxisIndex::new)
                .ok_or(RuntimeError::WrongState("more axes than a node carries"))?;
            Ok(AxisLoop {
                index,
                law,
                last_command_v: prep.laws[i].bias_v,
                consecutive_missed: 0,
            })
        })
        .collect()
}

impl<T: Transport> Controller<T> {
    /// A controller for a checked run over `transport`, streaming its record into `streams`.
    /// [`Controller::finish`] flushes them and returns the summary and the plot series.
    pub fn new(prep: Prepared, transport: T, streams: RunStreams) -> Result<Self, RuntimeError> {
        let axes = axis_loops(&prep)?;
        let n = axes.len();
        let lead = axes
            .first()
            .map_or(0, |a| a.law.reference_lead_samples() as u64);
        let recorder = Recorder::new(
            streams,
            &prep.axis_names,
            &prep.config.log_iface,
            prep.config.flush_every_cycles,
        )?;
        let now = transport.now();
        let approach_cycles = (prep.config.approach_s * prep.config.rate_hz).round() as u64;
        let startup = Startup::new(&prep, now)?;
        let intake = Intake::new(n, prep.config.max_consecutive_missed);
        Ok(Self {
            node: prep.config.node,
            owned: OwnedIds::controller(prep.config.node, n),
            prep,
            transport,
            axes,
            lead,
            intake,
            state: RunState::Starting,
            startup,
            heartbeat: HeartbeatProducer { next_at: now },
            cycle: 0,
            in_cycle: false,
            counters: Counters::default(),
            recorder,
            stop: Arc::new(AtomicBool::new(false)),
            pending_stop: None,
            approach_cycles,
            approach: None,
            last_sent_at: now,
            refs_now: vec![Reference::default(); n],
            refs_lead: vec![Reference::default(); n],
            refs_ready: false,
            records: vec![AxisRecord::default(); n],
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

    /// The axis references of run cycle `k` into `out` (one per axis): the approach, then the
    /// plan.
    fn references_into(&self, k: u64, out: &mut [Reference]) {
        match (self.plan_cycle(k), &self.approach) {
            (Some(j), _) => self.prep.axis_references_into(j, out),
            (None, Some(a)) => {
                for (i, r) in out.iter_mut().enumerate() {
                    *r = a.reference(i, k);
                }
            }
            (None, None) => self.prep.axis_references_into(0, out),
        }
    }

    /// Computes cycle `k`'s references (now and `lead` ahead) into their buffers.
    fn compute_references(&mut self, k: u64) {
        let (mut now, mut lead) = (
            std::mem::take(&mut self.refs_now),
            std::mem::take(&mut self.refs_lead),
        );
        self.references_into(k, &mut now);
        self.references_into(k + self.lead, &mut lead);
        (self.refs_now, self.refs_lead) = (now, lead);
        self.refs_ready = true;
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
        let start: Vec<f64> = self.prep.axis_references(0).iter().map(|r| r.x).collect();
        let t_a = self.approach_cycles as f64 * self.prep.config.period_s();
        let mut from = start.clone();
        for (i, axis) in self.axes.iter_mut().enumerate() {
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
            let offset = (y0 - start[i]).abs();
            if offset > limit {
                return Some(StopReason::StartOffset {
                    axis: self.prep.axis_names[i].clone(),
                    offset_m: offset,
                    limit_m: limit,
                });
            }
            axis.law.start_from_hold(y0, self.prep.laws[i].bias_v);
            from[i] = y0;
        }
        self.approach = Some(Approach::new(
            from,
            start,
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

    /// Stops the run safely now, with `reason` (no-op when already stopped): every axis is
    /// quick-stopped, the node ramps its outputs to rest.
    pub fn safe_stop(&mut self, reason: StopReason) {
        if matches!(self.state, RunState::Stopped(_)) {
            return;
        }
        // One frame for every axis, so that they stop in the same instant: NMT enter
        // pre-operational to the node. Leaving operational quick-stops each axis's drive
        // (CiA 402 transition 11; the node's abort connection option, quick stop), and its
        // RPDOs are no longer taken (CiA 301 §7.3.2.2).
        let req = Message::Nmt(Nmt {
            command: NmtCommand::EnterPreOperational,
            target: Some(self.node),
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
        let _ = self.recorder.flush();
    }

    fn send(&mut self, msg: &Message) -> Result<(), can_driver::Error> {
        let frame = msg.encode()?;
        self.transport.send(&frame)?;
        let at = self.transport.now();
        self.last_sent_at = at;
        self.counters.frames_sent += 1;
        self.recorder.sent(at, &frame);
        Ok(())
    }

    fn send_heartbeat_if_due(&mut self) -> Result<(), can_driver::Error> {
        let now = self.transport.now();
        if !self.heartbeat.due(now, self.prep.config.heartbeat_period) {
            return Ok(());
        }
        let state = if matches!(self.state, RunState::Stopped(_)) {
            NodeState::Stopped
        } else {
            NodeState::Operational
        };
        self.send(&Message::Heartbeat(Heartbeat {
            node: NodeId::CONTROLLER,
            state,
        }))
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
        let stepped = self.startup.step(self.transport.now(), &mut out);
        // Sent even when the step failed: the abort of an SDO transfer it gave up.
        for msg in &out {
            self.send(msg)?;
        }
        let done = stepped?;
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
        let sync = Message::Sync(Sync::PLAIN);
        if let Err(e) = self.send(&sync) {
            self.safe_stop(StopReason::Bus {
                detail: e.to_string(),
            });
        }
        self.counters.cycles += 1;
        // Cycle 0's references wait for its readings (the approach starts from them).
        self.refs_ready = false;
        if self.cycle > 0 {
            self.compute_references(self.cycle);
        }
        Ok(())
    }

    /// Whether every axis's reading of the current cycle has arrived.
    pub fn readings_complete(&self) -> bool {
        self.intake.complete()
    }

    /// Ends cycle k: handles what was received (unless every reading is in already: the
    /// real-time loop received them, and what came after them waits for the next cycle's
    /// start, off the path from reading to command), checks each reading against its limits,
    /// steps each axis's law with its reading and the reference `lead` samples ahead (or holds
    /// the last command for a missed reading), sends the commands and records the cycle. A
    /// no-op when not running.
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
        let t_s = k as f64 * self.prep.config.period_s();
        if !self.refs_ready {
            self.compute_references(k);
        }
        self.refs_ready = false;
        let readings = self.check_readings(t_s);
        if readings.missed_any {
            self.counters.missed_cycles += 1;
        }
        if let Some(reason) = readings.stop {
            self.record(k, t_s, None, false)?;
            self.safe_stop(reason);
            return Ok(());
        }
        self.step_laws();
        if let Err(e) = self.send_commands(k) {
            self.record(k, t_s, None, true)?;
            self.safe_stop(StopReason::Bus {
                detail: e.to_string(),
            });
            return Ok(());
        }
        // Ends when the last command frame was written (before its logging).
        let latency =
            (!readings.missed_any).then(|| self.last_sent_at.saturating_sub(readings.last_rx));
        if let Some(l) = latency {
            self.recorder.latency(l);
        }
        self.in_cycle = false;
        self.record(k, t_s, latency.map(|l| l.as_secs_f64()), true)?;
        self.cycle += 1;
        if self.cycle >= self.total_cycles() {
            self.safe_stop(StopReason::Completed);
        }
        Ok(())
    }

    /// Checks the current cycle's readings (at trajectory time `t_s`) against each axis's
    /// stroke and the tracking-error limit, counts the missed ones (sensor silence after more
    /// than [`super::RuntimeConfig::max_consecutive_missed`] in a row) and starts the cycle's
    /// records with the references and the readings.
    fn check_readings(&mut self, t_s: f64) -> CycleReadings {
        let cfg = &self.prep.config;
        let mut out = CycleReadings {
            missed_any: false,
            last_rx: Duration::ZERO,
            stop: None,
        };
        for (i, axis) in self.axes.iter_mut().enumerate() {
            let rec = &mut self.records[i];
            *rec = AxisRecord {
                reference_m: self.refs_now[i].x,
                ..AxisRecord::default()
            };
            let name = || self.prep.axis_names[i].clone();
            let Some((pos, at)) = self.intake.readings()[i] else {
                out.missed_any = true;
                self.counters.missed_readings += 1;
                axis.consecutive_missed += 1;
                if axis.consecutive_missed > cfg.max_consecutive_missed {
                    out.stop.get_or_insert(StopReason::SensorSilence {
                        axis: name(),
                        cycles: axis.consecutive_missed,
                    });
                }
                continue;
            };
            axis.consecutive_missed = 0;
            out.last_rx = out.last_rx.max(at);
            rec.measured_m = Some(pos);
            let stroke = self.prep.strokes_m[i];
            let err = (pos - rec.reference_m).abs();
            if !within_stroke(pos, stroke) {
                out.stop.get_or_insert(StopReason::StrokeLimit {
                    axis: name(),
                    position_m: pos,
                    stroke_m: stroke,
                    time_s: t_s,
                });
            } else if err > cfg.max_tracking_error_m {
                out.stop.get_or_insert(StopReason::TrackingError {
                    axis: name(),
                    error_m: err,
                    limit_m: cfg.max_tracking_error_m,
                    time_s: t_s,
                });
            }
        }
        out
    }

    /// Steps each axis's law with its reading and its reference `lead` samples ahead; an axis
    /// whose reading was missed holds its last command. Every command is clamped to the
    /// axis's voltage limits.
    fn step_laws(&mut self) {
        for (i, axis) in self.axes.iter_mut().enumerate() {
            let rec = &mut self.records[i];
            let v = match rec.measured_m {
                Some(pos) => {
                    let c = axis.law.step(pos, &self.refs_lead[i]);
                    rec.sigma_m = c.sigma;
                    c.voltage_v
                }
                None => axis.last_command_v,
            };
            // The law clamps already; this guards the wire against any path that did not.
            let v = self.prep.laws[i].limits.clamp(v);
            axis.last_command_v = v;
            rec.command_v = v;
        }
    }

    fn send_commands(&mut self, k: u64) -> Result<(), can_driver::Error> {
        let seq = k as u8;
        match self.prep.config.layout {
            BusLayout::Classical => {
                for i in 0..self.axes.len() {
                    let AxisLoop {
                        index,
                        last_command_v,
                        ..
                    } = self.axes[i];
                    self.send(&Message::AxisCommand(AxisCommand {
                        node: self.node,
                        axis: index,
                        seq,
                        voltage_v: last_command_v,
                        controlword: AxisCommand::ENABLE_OPERATION,
                    }))?;
                }
                Ok(())
            }
            BusLayout::Fd { .. } => {
                let mut voltages_v = [None; MAX_AXES];
                for (slot, axis) in voltages_v.iter_mut().zip(&self.axes) {
                    *slot = Some(axis.last_command_v);
                }
                self.send(&Message::PackedCommands(PackedCommands {
                    node: self.node,
                    seq,
                    voltages_v,
                }))
            }
        }
    }

    /// Records cycle `k` (trajectory time `t_s`): its phase, the planned tool pose and the one
    /// the readings put the tool at, each axis's record, and the latency; `commanded` when the
    /// laws were stepped (the records hold the commands computed).
    fn record(
        &mut self,
        k: u64,
        t_s: f64,
        latency_s: Option<f64>,
        commanded: bool,
    ) -> Result<(), RuntimeError> {
        let phase = self.phase(k);
        let tool_ref = self.prep.tool_reference(self.plan_cycle(k).unwrap_or(0));
        let mut measured = [0.0; MAX_AXES];
        let all_measured = self
            .records
            .iter()
            .zip(&mut measured)
            .all(|(r, m)| r.measured_m.map(|x| *m = x).is_some());
        let tool_measured = all_measured
            .then(|| {
                self.prep
                    .tool_pose_of(&measured[..self.records.len()], tool_ref)
            })
            .flatten();
        self.recorder.cycle(
            phase,
            commanded,
            &CycleRecord {
                cycle: k,
                t_s,
                phase: phase.name(),
                axes: &self.records,
                tool_ref,
                tool_measured,
                latency_s,
            },
        )?;
        Ok(())
    }

    /// Flushes the streamed files and hands them (with the transport) to the summary step.
    pub(crate) fn close_streams(&mut self) -> Result<(), RuntimeError> {
        self.recorder.close()?;
        Ok(())
    }
}

/// Whether position `pos_m` is within the stroke `(lo, hi)`, both ends included, m.
fn within_stroke(pos_m: f64, (lo, hi): (f64, f64)) -> bool {
    lo <= pos_m && pos_m <= hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stroke_holds_both_its_ends_and_nothing_past_them() {
        // The shipped leg's stroke, ±50 µm (its URDF limit), and one wire step (1 pm) past
        // each end.
        let stroke = (-5.0e-5, 5.0e-5);
        assert!(within_stroke(-5.0e-5, stroke));
        assert!(within_stroke(5.0e-5, stroke));
        assert!(within_stroke(0.0, stroke));
        assert!(!within_stroke(-5.0e-5 - 1e-12, stroke));
        assert!(!within_stroke(5.0e-5 + 1e-12, stroke));
        assert!(!within_stroke(f64::NAN, stroke), "NaN is no position");
    }

    #[test]
    fn the_heartbeat_is_due_once_per_period() {
        let ms = Duration::from_millis;
        let period = ms(100);
        let mut hb = HeartbeatProducer { next_at: ms(0) };
        assert!(hb.due(ms(0), period));
        assert!(!hb.due(ms(0), period), "once per period");
        assert!(!hb.due(ms(99), period));
        assert!(hb.due(ms(100), period), "due exactly at the period");
        // Late by 150 ms: sent at once, the next one a period after it (at 350 ms).
        assert!(hb.due(ms(250), period));
        assert!(!hb.due(ms(349), period));
        assert!(hb.due(ms(350), period));
    }
}
