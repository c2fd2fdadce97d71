//! [`StageNode`]: the virtual stage's behaviour on the bus.

use std::collections::VecDeque;
use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use can_driver::frame::node_filters;
use can_driver::protocol::{
    AckStatus, AxisReading, AxisSample, AxisStatus, ConfigAck, ConfigWrite, Control,
    ControlRequest, Emergency, ErrorRegister, FaultCode, Heartbeat, Nmt, NmtCommand, NodeState,
    POSITION_LSB_M, PackedReadings, Parameter,
};
use can_driver::{
    AxisIndex, AxisMask, ErrorKind, Frame, MAX_AXES, Message, MessageKind, NodeId, ReceiveFilter,
    Received, RxEvent, SequenceTracker, Transport,
};
use models::sensor::{Sensor, SensorSpec};

use super::NodeError;
use super::config::{NodeConfig, PhysicsConfig, PhysicsModel};
use super::physics::{CoupledConfig, CoupledStage, PeaAxis, StagePhysics, UncoupledStage};
use manipulator::mechanism::{DynamicsConfig, SolverConfig};
use manipulator::stage::PlanarStage;

/// Largest position the wire carries, m (`i32` of 1 pm).
const POSITION_MAX_M: f64 = i32::MAX as f64 * POSITION_LSB_M;
/// Longest physics chunk while an output is ramping, so the ramp is followed closely.
const RAMP_CHUNK: Duration = Duration::from_micros(10);
/// Longest wait of the real-time loop between two looks at the clock.
const MAX_WAIT: Duration = Duration::from_millis(1);

/// One axis's amplifier: hardware range and rest voltage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisDrive {
    /// Lowest output the amplifier can produce, V.
    pub hardware_min_v: f64,
    /// Highest output the amplifier can produce, V.
    pub hardware_max_v: f64,
    /// Voltage of the PEA at rest (safe-stop target), V.
    pub rest_voltage_v: f64,
}

/// The amplifiers of a planar stage: range from `<flexstage:actuator>`, rest voltage from the
/// config or `k·x₀` (the voltage that holds home).
pub fn drives_for_stage(stage: &PlanarStage, config: &NodeConfig) -> Vec<AxisDrive> {
    stage
        .legs
        .iter()
        .zip(PeaAxis::from_stage(stage))
        .map(|(leg, pea)| AxisDrive {
            hardware_min_v: leg.drive.voltage_min_v,
            hardware_max_v: leg.drive.voltage_max_v,
            rest_voltage_v: config
                .rest_voltage_v
                .unwrap_or_else(|| pea.home_voltage_v()),
        })
        .collect()
}

/// The physics the config asks for, on a planar stage.
pub fn physics_for_stage(
    stage: &PlanarStage,
    config: &PhysicsConfig,
) -> Result<Box<dyn StagePhysics>, NodeError> {
    Ok(match config.model {
        PhysicsModel::Uncoupled => Box::new(
            UncoupledStage::for_stage(stage, config.hysteresis)
                .with_max_substep(config.rk4_substep_s),
        ),
        PhysicsModel::Coupled => Box::new(CoupledStage::new(
            stage,
            &CoupledConfig {
                dynamics: DynamicsConfig {
                    solver: SolverConfig {
                        substeps: config.solver_substeps,
                        pgs_iterations: config.pgs_iterations,
                    },
                    dt_s: config.mechanism_dt_s,
                    damping_ratio: config.damping_ratio,
                },
                transduction_n_per_v: config.transduction_n_per_v,
                hysteresis: config.hysteresis,
            },
        )?),
    })
}

/// Counters of a node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeStats {
    /// SYNCs handled.
    pub syncs: u64,
    /// Reading frames sent (after drops; delayed ones once they go out).
    pub readings_sent: u64,
    /// Readings not sent by the drop fault injection.
    pub readings_dropped: u64,
    /// Readings held back by the delay fault injection.
    pub readings_delayed: u64,
    /// Command frames accepted (stored for the next SYNC).
    pub commands_received: u64,
    /// Commands that took effect at a SYNC.
    pub commands_applied: u64,
    /// Command frames ignored: axis not enabled, safe-stopping, faulted, node not operational,
    /// or an axis the node does not have.
    pub commands_ignored: u64,
    /// Commands clamped to the amplifier range.
    pub commands_clamped: u64,
    /// Command sequence numbers missed (gaps), all axes.
    pub command_seq_missed: u64,
    /// Frames that failed to decode (wrong length, reserved bits, out-of-range values).
    pub malformed_frames: u64,
    /// Frames not for this node (other nodes, unknown ids, remote frames).
    pub foreign_frames: u64,
    /// Bus error events received.
    pub bus_errors: u64,
    /// Heartbeats sent.
    pub heartbeats_sent: u64,
    /// EMCY frames sent.
    pub emergencies_sent: u64,
    /// CONFIG_ACKs sent.
    pub config_acks_sent: u64,
    /// Command watchdog expiries.
    pub watchdog_trips: u64,
    /// Frames not sent because the node is silent (fault injection).
    pub suppressed_frames: u64,
    /// Frames the transport refused to send.
    pub send_errors: u64,
    /// Simulated time the physics advanced, s.
    pub physics_time_s: f64,
    /// Wall-clock time spent in the physics, s.
    pub physics_wall_s: f64,
}

impl fmt::Display for NodeStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "SYNCs handled          {}", self.syncs)?;
        writeln!(
            f,
            "readings sent          {} (dropped {}, delayed {})",
            self.readings_sent, self.readings_dropped, self.readings_delayed
        )?;
        writeln!(
            f,
            "commands               {} received, {} applied, {} ignored, {} clamped, {} missed (seq gaps)",
            self.commands_received,
            self.commands_applied,
            self.commands_ignored,
            self.commands_clamped,
            self.command_seq_missed
        )?;
        writeln!(
            f,
            "frames                 {} malformed, {} foreign, {} bus errors, {} send errors, {} suppressed",
            self.malformed_frames,
            self.foreign_frames,
            self.bus_errors,
            self.send_errors,
            self.suppressed_frames
        )?;
        writeln!(
            f,
            "heartbeats / EMCY / acks {} / {} / {}; watchdog trips {}",
            self.heartbeats_sent, self.emergencies_sent, self.config_acks_sent, self.watchdog_trips
        )?;
        let per = if self.physics_time_s > 0.0 {
            self.physics_wall_s / self.physics_time_s
        } else {
            0.0
        };
        write!(
            f,
            "physics                {:.3} s simulated in {:.3} s ({per:.2} s per simulated s)",
            self.physics_time_s, self.physics_wall_s
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Watchdog {
    Periods(u32),
    Seconds(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingCommand {
    seq: u8,
    voltage_v: f64,
    clamped: bool,
    packed: bool,
}

#[derive(Debug)]
struct AxisRt {
    index: AxisIndex,
    hardware_min_v: f64,
    hardware_max_v: f64,
    v_min: f64,
    v_max: f64,
    rest_v: f64,
    safe_ramp_v_per_s: f64,
    slew_v_per_s: Option<f64>,
    enabled: bool,
    safe_stop: bool,
    fault: bool,
    watchdog_expired: bool,
    output_v: f64,
    target_v: f64,
    rate_v_per_s: f64,
    pending: Option<PendingCommand>,
    applied_seq: u8,
    clamped: bool,
    last_command: Option<Duration>,
    reading_seq: u8,
    sensor: Sensor,
    held_m: Option<f64>,
    tracker: SequenceTracker,
}

impl AxisRt {
    fn accepting(&self) -> bool {
        self.enabled && !self.safe_stop && !self.fault
    }

    /// Moves the output toward `target` at `rate` (∞ = at once).
    fn set_target(&mut self, target: f64, rate_v_per_s: f64) {
        self.target_v = target;
        self.rate_v_per_s = rate_v_per_s;
        if rate_v_per_s.is_infinite() {
            self.output_v = target;
        }
    }

    fn ramp_to_rest(&mut self) {
        self.pending = None;
        self.set_target(self.rest_v, self.safe_ramp_v_per_s);
    }

    fn output_after(&self, dt_s: f64) -> f64 {
        let step = self.rate_v_per_s * dt_s;
        let d = self.target_v - self.output_v;
        if d.abs() <= step {
            self.target_v
        } else {
            self.output_v + step.copysign(d)
        }
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): the seeded draws of the drop injection.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Timed {
    Heartbeat,
    Watchdog,
    HeartbeatTimeout,
    Delayed,
}

/// A virtual stage node on a [`Transport`].
///
/// # Timing (CANopen)
///
/// On SYNC *n* (at its receive time t_n) the node advances the physics to t_n, samples every
/// sensor, then makes the latest command received for each axis since SYNC *n−1* take effect
/// (held until the next SYNC), and sends one `AXIS_READING` per axis. So a command sent after
/// SYNC *n* takes effect at SYNC *n+1* (one sample of delay) and first shows in the reading of
/// SYNC *n+2*. The reading's `applied_seq` is the seq of the command that took effect at this
/// SYNC (0 before the first command), its status bits describe the state after the switch, and
/// its position was measured just before it.
///
/// # States
///
/// Boot (one boot-up heartbeat) → pre-operational (config allowed, no motion, no readings) →
/// NMT start → operational (readings at SYNC; CONTROL enable/disable/safe stop; commands for
/// enabled axes) → NMT stop → stopped (outputs ramp to rest; only NMT is served). A fault
/// (command watchdog, controller heartbeat timeout) → state fault: every output ramps to its rest
/// voltage, commands are ignored, readings go on; CONTROL fault-reset of the faulted axes returns
/// to operational with the axes disabled. NMT reset (node or communication) reboots: faults
/// cleared, axes disabled and ramping to rest, configuration kept.
///
/// # Watchdog
///
/// Per axis, armed by the first command after enable: when no command arrives for the watchdog
/// time (`command_watchdog_periods / loop_rate_hz`, or the `CommandWatchdog` written), the axis
/// gets `WATCHDOG_EXPIRED | AXIS_FAULT`, an EMCY `COMMAND_WATCHDOG` (data: silence in µs) is
/// sent, the node enters fault, and all outputs ramp to rest at the safe-stop ramp rate.
///
/// # Two ways to run, one code path
///
/// [`StageNode::poll`] handles every frame available now and does what is due at `now`
/// (simulated time: the caller moves a `ManualClock` and calls it); [`StageNode::run_realtime`]
/// loops on `recv_timeout` with the transport's clock until told to stop.
pub struct StageNode<T: Transport, P: StagePhysics> {
    transport: T,
    physics: P,
    node: NodeId,
    config: NodeConfig,
    state: NodeState,
    booted: bool,
    axes: Vec<AxisRt>,
    voltages_scratch: Vec<f64>,
    phys_t: Duration,
    loop_rate_hz: f64,
    watchdog: Watchdog,
    heartbeat_period: Duration,
    next_heartbeat: Duration,
    heartbeat_counter: u8,
    heartbeat_timeout: Option<Duration>,
    last_controller_heartbeat: Option<Duration>,
    error_register: u8,
    sync_count: u64,
    silent: bool,
    delayed: VecDeque<(Duration, Frame)>,
    drop_rng: SplitMix64,
    packed_tracker: SequenceTracker,
    packed_reading_seq: u8,
    packed_applied_seq: u8,
    stats: NodeStats,
    exit_on_nmt_stop: bool,
    stop_requested: bool,
}

impl<T: Transport, P: StagePhysics> fmt::Debug for StageNode<T, P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StageNode")
            .field("node", &self.node)
            .field("state", &self.state)
            .field("transport", &self.transport.name())
            .field("physics", &self.physics.name())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl<T: Transport> StageNode<T, Box<dyn StagePhysics>> {
    /// A node for a planar stage with the physics, amplifier ranges and rest voltages the
    /// config and the stage give.
    pub fn for_stage(
        transport: T,
        stage: &PlanarStage,
        config: NodeConfig,
    ) -> Result<Self, NodeError> {
        config.validate()?;
        let physics = physics_for_stage(stage, &config.physics)?;
        let drives = drives_for_stage(stage, &config);
        Self::new(transport, physics, &drives, config)
    }
}

impl<T: Transport, P: StagePhysics> StageNode<T, P> {
    /// A node in state boot at the transport's current time; the first [`StageNode::poll`]
    /// sends the boot-up heartbeat. Sets the transport's receive filters to this node's
    /// traffic, the broadcasts and the controller's heartbeat.
    pub fn new(
        transport: T,
        physics: P,
        drives: &[AxisDrive],
        config: NodeConfig,
    ) -> Result<Self, NodeError> {
        config.validate()?;
        let n = physics.axes();
        if n == 0 || n > MAX_AXES || drives.len() != n {
            return Err(NodeError::Config {
                field: "axes",
                value: format!("{n} (physics), {} (drives)", drives.len()),
                limit: format!("must agree and be within [1, {MAX_AXES}]"),
            });
        }
        if let Some(s) = config.faults.stuck_sensor
            && usize::from(s.axis) >= n
        {
            return Err(NodeError::Config {
                field: "faults.stuck_sensor.axis",
                value: s.axis.to_string(),
                limit: format!("must be below the axis count {n}"),
            });
        }
        if config.packed_readings && !transport.supports_fd() {
            return Err(NodeError::Config {
                field: "packed_readings",
                value: "true".into(),
                limit: format!(
                    "needs a CAN FD transport; {} is classical",
                    transport.name()
                ),
            });
        }
        let node = NodeId::new(config.node_id).ok_or_else(|| NodeError::Config {
            field: "node_id",
            value: config.node_id.to_string(),
            limit: "must be within [1, 127]".into(),
        })?;
        let mut axes = Vec::with_capacity(n);
        for (i, (d, index)) in drives.iter().zip(AxisIndex::all()).enumerate() {
            let v_min = config.voltage_min_v.unwrap_or(d.hardware_min_v);
            let v_max = config.voltage_max_v.unwrap_or(d.hardware_max_v);
            let range = format!(
                "must be within the amplifier range [{}, {}] V",
                d.hardware_min_v, d.hardware_max_v
            );
            if v_min < d.hardware_min_v || v_min >= d.hardware_max_v {
                return Err(NodeError::Config {
                    field: "voltage_min_v",
                    value: v_min.to_string(),
                    limit: range,
                });
            }
            if v_max > d.hardware_max_v || v_max <= v_min {
                return Err(NodeError::Config {
                    field: "voltage_max_v",
                    value: v_max.to_string(),
                    limit: format!("{range} and above voltage_min_v = {v_min}"),
                });
            }
            if !(d.rest_voltage_v >= v_min && d.rest_voltage_v <= v_max) {
                return Err(NodeError::Config {
                    field: "rest_voltage_v",
                    value: d.rest_voltage_v.to_string(),
                    limit: format!("must be within the voltage range [{v_min}, {v_max}] V"),
                });
            }
            let spec = SensorSpec {
                noise_rms_m: config.sensor.noise_rms_m,
                quantum_m: config.sensor.quantum_m,
                delay_samples: config.sensor.delay_samples,
                seed: config.sensor.seed.wrapping_add(i as u64),
            };
            let sensor = Sensor::new(spec, physics.position_m(i))
                .map_err(|e| NodeError::Sensor(e.to_string()))?;
            axes.push(AxisRt {
                index,
                hardware_min_v: d.hardware_min_v,
                hardware_max_v: d.hardware_max_v,
                v_min,
                v_max,
                rest_v: d.rest_voltage_v,
                safe_ramp_v_per_s: config.safe_stop_ramp_v_per_s,
                slew_v_per_s: config.slew_limit_v_per_s,
                enabled: false,
                safe_stop: false,
                fault: false,
                watchdog_expired: false,
                output_v: d.rest_voltage_v,
                target_v: d.rest_voltage_v,
                rate_v_per_s: f64::INFINITY,
                pending: None,
                applied_seq: 0,
                clamped: false,
                last_command: None,
                reading_seq: 0,
                sensor,
                held_m: None,
                tracker: SequenceTracker::new(),
            });
        }
        let mut filters = node_filters(&[node]);
        filters.push(ReceiveFilter::exact(
            MessageKind::Heartbeat.can_id(NodeId::CONTROLLER),
        ));
        transport.set_filters(&filters)?;
        let now = transport.now();
        Ok(Self {
            physics,
            node,
            state: NodeState::Boot,
            booted: false,
            voltages_scratch: vec![0.0; n],
            axes,
            phys_t: now,
            loop_rate_hz: config.loop_rate_hz,
            watchdog: Watchdog::Periods(config.command_watchdog_periods),
            heartbeat_period: Duration::from_secs_f64(config.heartbeat_period_s),
            next_heartbeat: now,
            heartbeat_counter: 0,
            heartbeat_timeout: config.heartbeat_timeout_s.map(Duration::from_secs_f64),
            last_controller_heartbeat: None,
            error_register: 0,
            sync_count: 0,
            silent: false,
            delayed: VecDeque::new(),
            drop_rng: SplitMix64(config.faults.drop_seed),
            packed_tracker: SequenceTracker::new(),
            packed_reading_seq: 0,
            packed_applied_seq: 0,
            stats: NodeStats::default(),
            exit_on_nmt_stop: false,
            stop_requested: false,
            config,
            transport,
        })
    }

    /// Handles every frame the transport has available now, then does what is due at `now`
    /// (heartbeats, watchdog, delayed readings) and advances the physics to `now`.
    ///
    /// For simulated time: `now` is the `ManualClock`'s time. Each frame is handled at its
    /// receive timestamp (clamped to the time already reached and to `now`).
    pub fn poll(&mut self, now: Duration) -> Result<(), NodeError> {
        self.boot(now.max(self.phys_t));
        while let Some(rx) = self.transport.try_recv()? {
            self.handle_received(rx, now)?;
        }
        self.advance_to(now.max(self.phys_t));
        Ok(())
    }

    /// Runs on the transport's (real) clock until `stop` is set or, with
    /// [`StageNode::set_exit_on_nmt_stop`], an NMT stop arrives. Waits in `recv_timeout` for at
    /// most 1 ms or until the next timed event. Not for a simulated clock (it would spin).
    pub fn run_realtime(&mut self, stop: &AtomicBool) -> Result<NodeStats, NodeError> {
        while !stop.load(Ordering::Relaxed) && !self.stop_requested {
            let now = self.transport.now();
            self.boot(now.max(self.phys_t));
            let wait = self
                .next_deadline()
                .map_or(MAX_WAIT, |d| d.saturating_sub(now))
                .min(MAX_WAIT);
            if let Some(rx) = self.transport.recv_timeout(wait)? {
                let at = self.transport.now();
                self.handle_received(rx, at)?;
            }
            self.poll(self.transport.now())?;
        }
        Ok(self.stats())
    }

    /// With `true`, an NMT stop also ends [`StageNode::run_realtime`] (for `flexstage sim`
    /// driven by a test). Default false.
    pub fn set_exit_on_nmt_stop(&mut self, exit: bool) {
        self.exit_on_nmt_stop = exit;
    }

    /// Whether an NMT stop asked the real-time loop to end.
    pub fn stop_requested(&self) -> bool {
        self.stop_requested
    }

    /// The NMT state.
    pub fn state(&self) -> NodeState {
        self.state
    }

    /// The node id.
    pub fn node_id(&self) -> NodeId {
        self.node
    }

    /// Counters.
    pub fn stats(&self) -> NodeStats {
        let mut s = self.stats;
        s.command_seq_missed = self
            .axes
            .iter()
            .map(|a| a.tracker.stats().missed)
            .sum::<u64>()
            + self.packed_tracker.stats().missed;
        s
    }

    /// SYNCs handled so far (the next SYNC is this cycle).
    pub fn cycles(&self) -> u64 {
        self.sync_count
    }

    /// The physics.
    pub fn physics(&self) -> &P {
        &self.physics
    }

    /// The physics, mutable (e.g. to read a coupled model's mechanism).
    pub fn physics_mut(&mut self) -> &mut P {
        &mut self.physics
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// The configuration the node was built with.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// Amplifier output voltage of each axis now, V.
    pub fn output_voltages_v(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.output_v).collect()
    }

    /// Rest (safe-stop target) voltage of each axis, V.
    pub fn rest_voltages_v(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.rest_v).collect()
    }

    /// Time the physics has been advanced to, on the transport's clock.
    pub fn time(&self) -> Duration {
        self.phys_t
    }

    fn watchdog_time(&self) -> Duration {
        let s = match self.watchdog {
            Watchdog::Periods(n) => f64::from(n) / self.loop_rate_hz,
            Watchdog::Seconds(s) => s,
        };
        Duration::from_secs_f64(s)
    }

    fn boot(&mut self, now: Duration) {
        if self.booted {
            return;
        }
        self.booted = true;
        self.heartbeat_counter = 0;
        self.state = NodeState::Boot;
        self.send_heartbeat();
        self.state = if self.config.start_operational {
            NodeState::Operational
        } else {
            NodeState::PreOperational
        };
        self.next_heartbeat = now + self.heartbeat_period;
    }

    // ---- sending -------------------------------------------------------------------------

    fn send_frame(&mut self, frame: &Frame) -> bool {
        if self.silent {
            self.stats.suppressed_frames += 1;
            return false;
        }
        match self.transport.send(frame) {
            Ok(()) => true,
            Err(_) => {
                self.stats.send_errors += 1;
                false
            }
        }
    }

    fn send_message(&mut self, message: &Message) -> bool {
        match message.encode() {
            Ok(f) => self.send_frame(&f),
            Err(_) => {
                self.stats.send_errors += 1;
                false
            }
        }
    }

    fn send_heartbeat(&mut self) {
        let enabled = self
            .axes
            .iter()
            .filter(|a| a.enabled)
            .fold(AxisMask::NONE, |m, a| m.with(a.index));
        let hb = Message::Heartbeat(Heartbeat {
            node: self.node,
            state: self.state,
            counter: self.heartbeat_counter,
            enabled,
            error_register: self.error_register(),
        });
        if self.send_message(&hb) {
            self.stats.heartbeats_sent += 1;
        }
        self.heartbeat_counter = self.heartbeat_counter.wrapping_add(1);
    }

    fn error_register(&self) -> ErrorRegister {
        ErrorRegister::new(self.error_register).unwrap_or_default()
    }

    fn send_emergency(&mut self, code: FaultCode, axis: Option<AxisIndex>, data: u32) {
        let e = Message::Emergency(Emergency {
            node: self.node,
            code,
            error_register: self.error_register(),
            axis,
            data,
        });
        if self.send_message(&e) {
            self.stats.emergencies_sent += 1;
        }
    }

    fn refuse(&mut self, what: u8, token: u8) {
        self.send_emergency(
            FaultCode::REQUEST_REFUSED,
            None,
            u32::from(what) | (u32::from(token) << 8),
        );
    }

    fn emit_reading(&mut self, reading: Message, t: Duration) {
        let f = self.config.faults;
        if f.drop_rate > 0.0 && self.drop_rng.next_f64() < f.drop_rate {
            self.stats.readings_dropped += 1;
            return;
        }
        let Ok(frame) = reading.encode() else {
            self.stats.send_errors += 1;
            return;
        };
        if f.reading_delay_s > 0.0 {
            self.stats.readings_delayed += 1;
            self.delayed
                .push_back((t + Duration::from_secs_f64(f.reading_delay_s), frame));
        } else if self.send_frame(&frame) {
            self.stats.readings_sent += 1;
        }
    }

    // ---- time ----------------------------------------------------------------------------

    fn next_watchdog(&self) -> Option<Duration> {
        if self.state != NodeState::Operational {
            return None;
        }
        let wd = self.watchdog_time();
        self.axes
            .iter()
            .filter(|a| a.accepting())
            .filter_map(|a| a.last_command.map(|t| t + wd))
            .min()
    }

    fn next_heartbeat_timeout(&self) -> Option<Duration> {
        if self.state != NodeState::Operational {
            return None;
        }
        match (self.heartbeat_timeout, self.last_controller_heartbeat) {
            (Some(to), Some(last)) => Some(last + to),
            _ => None,
        }
    }

    fn next_event(&self) -> Option<(Duration, Timed)> {
        let mut best: Option<(Duration, Timed)> = None;
        let mut consider = |t: Option<Duration>, e: Timed| {
            if let Some(t) = t
                && best.is_none_or(|(b, _)| t < b)
            {
                best = Some((t, e));
            }
        };
        consider(self.booted.then_some(self.next_heartbeat), Timed::Heartbeat);
        consider(self.next_watchdog(), Timed::Watchdog);
        consider(self.next_heartbeat_timeout(), Timed::HeartbeatTimeout);
        consider(self.delayed.front().map(|d| d.0), Timed::Delayed);
        best
    }

    fn next_deadline(&self) -> Option<Duration> {
        self.next_event().map(|e| e.0)
    }

    /// Does every timed event due up to `t`, in time order, then advances the physics to `t`.
    fn advance_to(&mut self, t: Duration) {
        while let Some((at, event)) = self.next_event() {
            if at > t {
                break;
            }
            let at = at.max(self.phys_t);
            self.advance_physics(at);
            match event {
                Timed::Heartbeat => {
                    self.send_heartbeat();
                    self.next_heartbeat += self.heartbeat_period;
                    if self.next_heartbeat <= at {
                        self.next_heartbeat = at + self.heartbeat_period;
                    }
                }
                Timed::Watchdog => self.watchdog_expired(at),
                Timed::HeartbeatTimeout => {
                    let silence = self
                        .last_controller_heartbeat
                        .map_or(Duration::ZERO, |l| at.saturating_sub(l));
                    self.last_controller_heartbeat = None;
                    let data = u32::try_from(silence.as_millis()).unwrap_or(u32::MAX);
                    self.enter_fault(FaultCode::HEARTBEAT_TIMEOUT, None, data);
                }
                Timed::Delayed => {
                    if let Some((_, frame)) = self.delayed.pop_front()
                        && self.send_frame(&frame)
                    {
                        self.stats.readings_sent += 1;
                    }
                }
            }
        }
        self.advance_physics(t);
    }

    fn advance_physics(&mut self, t: Duration) {
        if t <= self.phys_t {
            return;
        }
        let wall = Instant::now();
        while self.phys_t < t {
            let remaining = t - self.phys_t;
            let ramping = self.axes.iter().any(|a| a.output_v != a.target_v);
            let chunk = if ramping {
                remaining.min(RAMP_CHUNK)
            } else {
                remaining
            };
            let dt = chunk.as_secs_f64();
            for (v, a) in self.voltages_scratch.iter_mut().zip(self.axes.iter_mut()) {
                let end = a.output_after(dt);
                *v = 0.5 * (a.output_v + end);
                a.output_v = end;
            }
            self.physics.advance(&self.voltages_scratch, dt);
            self.phys_t += chunk;
            self.stats.physics_time_s += dt;
        }
        self.stats.physics_wall_s += wall.elapsed().as_secs_f64();
    }

    // ---- receiving -----------------------------------------------------------------------

    fn handle_received(&mut self, rx: Received, now: Duration) -> Result<(), NodeError> {
        let t = rx.timestamp.min(now).max(self.phys_t);
        self.advance_to(t);
        let frame = match rx.event {
            RxEvent::Frame(f) => f,
            RxEvent::BusError(_) => {
                self.stats.bus_errors += 1;
                return Ok(());
            }
            RxEvent::Remote { .. } => {
                self.stats.foreign_frames += 1;
                return Ok(());
            }
        };
        let message = match Message::decode(&frame) {
            Ok(m) => m,
            Err(e) if e.kind() == ErrorKind::UnknownId => {
                self.stats.foreign_frames += 1;
                return Ok(());
            }
            Err(_) => {
                self.stats.malformed_frames += 1;
                return Ok(());
            }
        };
        match message {
            Message::Nmt(n) => self.on_nmt(n, t),
            Message::Sync(_) => self.on_sync(t),
            Message::AxisCommand(c) if c.node == self.node => {
                self.on_command(c.axis, c.seq, c.voltage_v, t, false)
            }
            Message::PackedCommands(p) if p.node == self.node => {
                // Duplicates and stale numbers are counted by the tracker; the frame still counts.
                let _ = self.packed_tracker.observe(p.seq);
                for (axis, v) in AxisIndex::all().zip(p.voltages_v) {
                    if let Some(v) = v {
                        self.on_command(axis, p.seq, v, t, true);
                    }
                }
            }
            Message::Control(c) if c.node == self.node => self.on_control(c),
            Message::ConfigWrite(w) if w.node == self.node => self.on_config(w, t),
            Message::Heartbeat(h) if h.node == NodeId::CONTROLLER => {
                self.last_controller_heartbeat = Some(t);
            }
            _ => self.stats.foreign_frames += 1,
        }
        Ok(())
    }

    fn on_sync(&mut self, t: Duration) {
        self.stats.syncs += 1;
        let cycle = self.sync_count;
        self.sync_count += 1;
        if self
            .config
            .faults
            .silent_after_cycles
            .is_some_and(|n| cycle >= n)
        {
            self.silent = true;
        }
        let stuck = self.config.faults.stuck_sensor;
        let mut samples = [0.0; MAX_AXES];
        for (i, a) in self.axes.iter_mut().enumerate() {
            let mut y = a.sensor.sample(self.physics.position_m(i));
            if let Some(s) = stuck
                && usize::from(s.axis) == i
            {
                if cycle <= s.after_cycle {
                    a.held_m = Some(y);
                } else if let Some(h) = a.held_m {
                    y = h;
                }
            }
            samples[i] = y;
        }
        if self.state == NodeState::Operational {
            for a in &mut self.axes {
                if let Some(p) = a.pending.take()
                    && a.accepting()
                {
                    let rate = a.slew_v_per_s.unwrap_or(f64::INFINITY);
                    a.set_target(p.voltage_v, rate);
                    a.applied_seq = p.seq;
                    if p.packed {
                        self.packed_applied_seq = p.seq;
                    }
                    a.clamped = p.clamped;
                    self.stats.commands_applied += 1;
                }
            }
        }
        if !matches!(self.state, NodeState::Operational | NodeState::Fault) {
            return;
        }
        let mut readings = Vec::with_capacity(self.axes.len());
        for (a, y) in self.axes.iter_mut().zip(samples) {
            let mut status = 0u8;
            let position_m = if !y.is_finite() {
                0.0
            } else if y.abs() > POSITION_MAX_M {
                status |= AxisStatus::SENSOR_VALID | AxisStatus::SENSOR_OVERRANGE;
                POSITION_MAX_M.copysign(y)
            } else {
                status |= AxisStatus::SENSOR_VALID;
                y
            };
            if a.enabled {
                status |= AxisStatus::OUTPUT_ENABLED;
            }
            if a.clamped && a.accepting() {
                status |= AxisStatus::VOLTAGE_LIMIT;
            }
            if a.accepting() && a.output_v != a.target_v {
                status |= AxisStatus::SLEW_LIMIT;
            }
            if a.safe_stop {
                status |= AxisStatus::SAFE_STOP;
            }
            if a.fault {
                status |= AxisStatus::AXIS_FAULT;
            }
            if a.watchdog_expired {
                status |= AxisStatus::WATCHDOG_EXPIRED;
            }
            let reading = AxisReading {
                node: self.node,
                axis: a.index,
                seq: a.reading_seq,
                status: AxisStatus::from_bits(status),
                applied_seq: a.applied_seq,
                position_m,
            };
            a.reading_seq = a.reading_seq.wrapping_add(1);
            readings.push(reading);
        }
        if self.config.packed_readings {
            let mut samples = [None; MAX_AXES];
            for r in &readings {
                samples[usize::from(r.axis.get())] = Some(AxisSample {
                    status: r.status,
                    position_m: r.position_m,
                });
            }
            let packed = Message::PackedReadings(PackedReadings {
                node: self.node,
                seq: self.packed_reading_seq,
                applied_seq: self.packed_applied_seq,
                samples,
            });
            self.packed_reading_seq = self.packed_reading_seq.wrapping_add(1);
            self.emit_reading(packed, t);
        } else {
            for r in readings {
                self.emit_reading(Message::AxisReading(r), t);
            }
        }
    }

    fn on_command(&mut self, axis: AxisIndex, seq: u8, voltage_v: f64, t: Duration, packed: bool) {
        let Some(a) = self.axes.get_mut(usize::from(axis.get())) else {
            self.stats.commands_ignored += 1;
            return;
        };
        if !packed {
            // Gaps, duplicates and stale numbers are counted by the tracker (see `stats`).
            let _ = a.tracker.observe(seq);
        }
        if self.state != NodeState::Operational || !a.accepting() {
            self.stats.commands_ignored += 1;
            return;
        }
        let v = voltage_v.clamp(a.v_min, a.v_max);
        let clamped = v != voltage_v;
        if clamped {
            self.stats.commands_clamped += 1;
        }
        a.pending = Some(PendingCommand {
            seq,
            voltage_v: v,
            clamped,
            packed,
        });
        a.last_command = Some(t);
        self.stats.commands_received += 1;
    }

    fn watchdog_expired(&mut self, at: Duration) {
        let wd = self.watchdog_time();
        let mut expired = Vec::new();
        for a in &mut self.axes {
            if let Some(last) = a.last_command
                && a.accepting()
                && last + wd <= at
            {
                a.watchdog_expired = true;
                a.fault = true;
                expired.push((a.index, at.saturating_sub(last)));
            }
        }
        self.stats.watchdog_trips += 1;
        self.error_register |= ErrorRegister::GENERIC | ErrorRegister::COMMUNICATION;
        self.fault_all_axes();
        for (axis, silence) in expired {
            let data = u32::try_from(silence.as_micros()).unwrap_or(u32::MAX);
            self.send_emergency(FaultCode::COMMAND_WATCHDOG, Some(axis), data);
        }
    }

    fn fault_all_axes(&mut self) {
        self.state = NodeState::Fault;
        for a in &mut self.axes {
            a.safe_stop = true;
            a.ramp_to_rest();
        }
    }

    fn enter_fault(&mut self, code: FaultCode, axis: Option<AxisIndex>, data: u32) {
        self.error_register |= ErrorRegister::GENERIC | ErrorRegister::COMMUNICATION;
        for a in &mut self.axes {
            if axis.is_none_or(|x| x == a.index) {
                a.fault = true;
            }
        }
        self.fault_all_axes();
        self.send_emergency(code, axis, data);
    }

    fn disable_all(&mut self) {
        for a in &mut self.axes {
            a.enabled = false;
            a.ramp_to_rest();
        }
    }

    fn on_nmt(&mut self, n: Nmt, t: Duration) {
        if n.target.is_some_and(|x| x != self.node) {
            self.stats.foreign_frames += 1;
            return;
        }
        match n.command {
            NmtCommand::Start => {
                if matches!(self.state, NodeState::PreOperational | NodeState::Stopped) {
                    self.state = NodeState::Operational;
                }
            }
            NmtCommand::Stop => {
                if self.state != NodeState::Fault {
                    self.state = NodeState::Stopped;
                }
                self.disable_all();
                if self.exit_on_nmt_stop {
                    self.stop_requested = true;
                }
            }
            NmtCommand::EnterPreOperational => {
                if self.state != NodeState::Fault {
                    self.state = NodeState::PreOperational;
                }
                self.disable_all();
            }
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                for a in &mut self.axes {
                    a.fault = false;
                    a.watchdog_expired = false;
                    a.safe_stop = false;
                    a.last_command = None;
                }
                self.disable_all();
                self.error_register = 0;
                self.last_controller_heartbeat = None;
                self.booted = false;
                self.boot(t);
            }
        }
    }

    fn on_control(&mut self, c: Control) {
        let n = self.axes.len();
        let known = c.axes.iter().all(|a| usize::from(a.get()) < n);
        let state_ok = match c.request {
            ControlRequest::Enable => self.state == NodeState::Operational,
            _ => matches!(self.state, NodeState::Operational | NodeState::Fault),
        };
        let addressed = |a: &AxisRt| c.axes.contains(a.index);
        if !known
            || !state_ok
            || (c.request == ControlRequest::Enable
                && self.axes.iter().any(|a| addressed(a) && a.fault))
        {
            self.refuse(c.request as u8, c.token);
            return;
        }
        match c.request {
            ControlRequest::Enable => {
                for a in self.axes.iter_mut().filter(|a| addressed(a)) {
                    a.enabled = true;
                    a.safe_stop = false;
                    a.pending = None;
                    a.last_command = None;
                    a.clamped = false;
                    a.target_v = a.output_v;
                }
            }
            ControlRequest::Disable => {
                for a in self.axes.iter_mut().filter(|a| addressed(a)) {
                    a.enabled = false;
                    a.safe_stop = false;
                    a.pending = None;
                    a.set_target(a.rest_v, f64::INFINITY);
                }
            }
            ControlRequest::SafeStop => {
                for a in self.axes.iter_mut().filter(|a| addressed(a)) {
                    a.safe_stop = true;
                    a.ramp_to_rest();
                }
            }
            ControlRequest::FaultReset => {
                for a in self.axes.iter_mut().filter(|a| addressed(a)) {
                    if a.fault {
                        a.fault = false;
                        a.watchdog_expired = false;
                        a.enabled = false;
                        a.last_command = None;
                    }
                }
                if self.state == NodeState::Fault && !self.axes.iter().any(|a| a.fault) {
                    self.state = NodeState::Operational;
                    self.error_register = 0;
                    for a in &mut self.axes {
                        a.enabled = false;
                    }
                    self.send_emergency(FaultCode::NO_FAULT, None, 0);
                }
            }
        }
    }

    fn current_value(&self, p: Parameter) -> Parameter {
        let axis = |ax: AxisIndex| self.axes.get(usize::from(ax.get()));
        match p {
            Parameter::LoopRate { .. } => Parameter::LoopRate {
                rate_hz: self.loop_rate_hz,
            },
            Parameter::CommandWatchdog { .. } => Parameter::CommandWatchdog {
                timeout_s: self.watchdog_time().as_secs_f64(),
            },
            Parameter::HeartbeatPeriod { .. } => Parameter::HeartbeatPeriod {
                period_s: self.heartbeat_period.as_secs_f64(),
            },
            Parameter::HeartbeatTimeout { timeout_s } => Parameter::HeartbeatTimeout {
                timeout_s: self
                    .heartbeat_timeout
                    .map_or(timeout_s, |d| d.as_secs_f64()),
            },
            Parameter::VoltageMin {
                axis: ax,
                voltage_v,
            } => Parameter::VoltageMin {
                axis: ax,
                voltage_v: axis(ax).map_or(voltage_v, |a| a.v_min),
            },
            Parameter::VoltageMax {
                axis: ax,
                voltage_v,
            } => Parameter::VoltageMax {
                axis: ax,
                voltage_v: axis(ax).map_or(voltage_v, |a| a.v_max),
            },
            Parameter::SlewLimit {
                axis: ax,
                rate_v_per_s,
            } => Parameter::SlewLimit {
                axis: ax,
                rate_v_per_s: axis(ax)
                    .and_then(|a| a.slew_v_per_s)
                    .unwrap_or(rate_v_per_s),
            },
            Parameter::SafeStopRamp {
                axis: ax,
                rate_v_per_s,
            } => Parameter::SafeStopRamp {
                axis: ax,
                rate_v_per_s: axis(ax).map_or(rate_v_per_s, |a| a.safe_ramp_v_per_s),
            },
            Parameter::RestVoltage {
                axis: ax,
                voltage_v,
            } => Parameter::RestVoltage {
                axis: ax,
                voltage_v: axis(ax).map_or(voltage_v, |a| a.rest_v),
            },
        }
    }

    fn apply_parameter(&mut self, p: Parameter, t: Duration) -> AckStatus {
        if let Some(ax) = p.axis()
            && usize::from(ax.get()) >= self.axes.len()
        {
            return AckStatus::Rejected;
        }
        let idx = p.axis().map_or(0, |a| usize::from(a.get()));
        match p {
            Parameter::LoopRate { rate_hz } => self.loop_rate_hz = rate_hz,
            Parameter::CommandWatchdog { timeout_s } => {
                self.watchdog = Watchdog::Seconds(timeout_s);
            }
            Parameter::HeartbeatPeriod { period_s } => {
                self.heartbeat_period = Duration::from_secs_f64(period_s);
                self.next_heartbeat = t + self.heartbeat_period;
            }
            Parameter::HeartbeatTimeout { timeout_s } => {
                self.heartbeat_timeout = Some(Duration::from_secs_f64(timeout_s));
            }
            Parameter::VoltageMin { voltage_v, .. } => {
                let a = &mut self.axes[idx];
                if voltage_v < a.hardware_min_v || voltage_v >= a.v_max || voltage_v > a.rest_v {
                    return AckStatus::OutOfRange;
                }
                a.v_min = voltage_v;
            }
            Parameter::VoltageMax { voltage_v, .. } => {
                let a = &mut self.axes[idx];
                if voltage_v > a.hardware_max_v || voltage_v <= a.v_min || voltage_v < a.rest_v {
                    return AckStatus::OutOfRange;
                }
                a.v_max = voltage_v;
            }
            Parameter::SlewLimit { rate_v_per_s, .. } => {
                self.axes[idx].slew_v_per_s = Some(rate_v_per_s);
            }
            Parameter::SafeStopRamp { rate_v_per_s, .. } => {
                self.axes[idx].safe_ramp_v_per_s = rate_v_per_s;
            }
            Parameter::RestVoltage { voltage_v, .. } => {
                let a = &mut self.axes[idx];
                if voltage_v < a.v_min || voltage_v > a.v_max {
                    return AckStatus::OutOfRange;
                }
                a.rest_v = voltage_v;
                // A disabled axis holds its rest voltage: it ramps to the new one.
                if !a.enabled {
                    a.ramp_to_rest();
                }
            }
        }
        AckStatus::Accepted
    }

    fn on_config(&mut self, w: ConfigWrite, t: Duration) {
        let status = if matches!(self.state, NodeState::Stopped | NodeState::Boot) {
            AckStatus::WrongState
        } else {
            self.apply_parameter(w.parameter, t)
        };
        let parameter = if status == AckStatus::Rejected {
            w.parameter
        } else {
            self.current_value(w.parameter)
        };
        let ack = Message::ConfigAck(ConfigAck {
            node: self.node,
            token: w.token,
            status,
            parameter,
        });
        if self.send_message(&ack) {
            self.stats.config_acks_sent += 1;
        }
    }
}
