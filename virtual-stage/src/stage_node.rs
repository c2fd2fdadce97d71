//! [`StageNode`]: the virtual stage's behaviour on the bus. Here: the node, its constructors,
//! what it sends and its simulated time; what it receives and how each message is handled
//! (`receive.rs`), what a stage and its config make (`build.rs`), its counters (`stats.rs`),
//! and the collaborators the node wires to the bus (`services.rs`, `amplifiers.rs`,
//! `faults.rs`, `timers.rs`, `readings.rs`, `objects.rs`).

/// The node's objects at time `$t` ([`objects::NodeObjects`]) from the node `$node`'s store,
/// timers and amplifiers: a macro, so that the borrow of those three fields leaves the
/// node's others free.
macro_rules! node_objects {
    ($node:expr, $t:expr) => {
        $crate::stage_node::objects::NodeObjects {
            store: &mut $node.store,
            timers: &mut $node.timers,
            amps: &mut $node.amplifiers,
            state: $node.services.state(),
            now: $t,
            fault_reset: false,
        }
    };
}

mod amplifiers;
mod build;
mod faults;
mod objects;
mod pdos;
mod readings;
mod receive;
mod services;
mod stats;
mod timers;

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use can_driver::dictionary::Dictionary;
use can_driver::dictionary::communication::{
    ERROR_BEHAVIOUR, ERROR_BEHAVIOUR_PRE_OPERATIONAL, ERROR_REGISTER,
};
use can_driver::dictionary::store::ObjectStore;
use can_driver::frame::node_filters;
use can_driver::protocol::{FaultCode, Heartbeat, NodeState, SdoFrame};
use can_driver::sdo::{FRAME_LEN, SdoServer};
use can_driver::{
    AxisMask, CanId, Frame, Message, MessageKind, NodeId, OwnedIds, ReceiveFilter, Transport,
};

use super::NodeError;
use super::config::NodeConfig;
use super::physics::StagePhysics;
use manipulator::stage::PlanarStage;

use amplifiers::Amplifiers;
pub use amplifiers::AxisDrive;
use build::{amplifiers_and_sensors, check_axes};
pub use build::{drives_for_stage, physics_for_stage};
use faults::{FaultAction, Faults};
use pdos::{NodePdos, SampleObjects};
use readings::Readings;
use services::Services;
pub use stats::NodeStats;
use timers::{Timed, Timers};

/// Longest physics chunk while an output is ramping, so the ramp is followed closely.
const RAMP_CHUNK: Duration = Duration::from_micros(10);
/// Longest wait of the real-time loop between two looks at the clock.
const MAX_WAIT: Duration = Duration::from_millis(1);
/// SDO server timeout, s: a segmented transfer with no request for longer is aborted with
/// `0x05040000` (CiA 301 §7.2.4.3, Table 22 names the code and leaves the time to the
/// device). 1 s: well above a
/// controller's round trip on a loaded bus, short enough that a tool that died frees the
/// server quickly.
pub const SDO_TIMEOUT_S: f64 = 1.0;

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
/// NMT start → operational (readings at SYNC; each axis's CiA 402 state machine walked by
/// its controlword, by SDO or RPDO; commands for axes in Operation enabled) → NMT stop → stopped (outputs ramp to rest; NMT is served, and SDO, which
/// refuses parameter writes with `0x08000022`). A communication error (command watchdog,
/// controller heartbeat timeout) latches the axes it names in CiA 402 Fault, ramps every
/// output to its rest voltage, sends its EMCYs, and moves the node to the NMT state of its
/// error behaviour (`0x1029:01`, CiA 301 §7.5.2.32): pre-operational by default (no
/// readings, SDO served), or no change (readings go on, showing the fault), or stopped. A
/// fault reset of the faulted axes (controlword `0x0080`) clears the
/// error register with EMCY `0x0000`; the master then starts the node again. NMT reset
/// (node or communication) reboots: faults cleared, axes disabled and ramping to rest,
/// configuration kept.
///
/// # SDO
///
/// The node is the SDO server of `0x600 + node` / `0x580 + node` (CiA 301 §7.2.4) over its
/// object dictionary (`can_driver::dictionary`, `Dictionary::node` for its axis count): the
/// configuration parameters are written to and read from the timers and amplifiers that hold
/// them in effect, the sampled objects (position actual value, reading and applied
/// sequences) from the last SYNC's sample, every other object from the dictionary's store
/// (the table and the abort codes in `stage_node/objects.rs`). A segmented transfer silent for longer than
/// [`SDO_TIMEOUT_S`] is aborted (`0x05040000`) when the node next does what is due.
///
/// # Watchdog
///
/// Per axis, armed by the first command after enable: when no command arrives for the watchdog
/// time (`command_watchdog_periods / loop_rate_hz`, or the `CommandWatchdog` written), the axis
/// gets `WATCHDOG_EXPIRED | AXIS_FAULT`, an EMCY `COMMAND_WATCHDOG` (data: silence in µs) is
/// sent, the node takes its error behaviour (above), and all outputs ramp to rest at the
/// safe-stop ramp rate.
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
    services: Services,
    amplifiers: Amplifiers,
    faults: Faults,
    timers: Timers,
    readings: Readings,
    /// The SDO server of `0x600 + node`.
    sdo: SdoServer,
    /// The object dictionary's values behind it (the parameters in effect are in `timers`
    /// and `amplifiers`; `objects.rs`).
    store: ObjectStore,
    /// The PDOs in force, read from `store` when built and at each NMT start (`pdos.rs`).
    pdos: NodePdos,
    /// The receive filters of the node's own ids (the PDOs may add to them).
    filters: Vec<ReceiveFilter>,
    /// The ids the node transmits on: a frame there from another sender is a collision. Set
    /// with the PDOs in force.
    owned: OwnedIds,
    /// The ids whose collision has been reported by EMCY since the last error or NMT reset
    /// (one EMCY per id, not one per forged frame).
    collisions_reported: OwnedIds,
    /// Time the physics has reached.
    phys_t: Duration,
    sync_count: u64,
    /// Set by the silence injection: nothing is sent from then on.
    silent: bool,
    stats: NodeStats,
    exit_on_nmt_stop: bool,
    stop_requested: bool,
}

impl<T: Transport, P: StagePhysics> fmt::Debug for StageNode<T, P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StageNode")
            .field("node", &self.node)
            .field("state", &self.services.state())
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
        check_axes(&config, physics.axes(), drives.len(), &transport)?;
        let node = NodeId::new(config.node_id).ok_or_else(|| NodeError::Config {
            field: "node_id",
            value: config.node_id.to_string(),
            limit: "must be within [1, 63]".into(),
        })?;
        let (amplifiers, sensors) = amplifiers_and_sensors(&physics, drives, &config)?;
        let amplifiers = Amplifiers::new(amplifiers);
        let mut filters = node_filters(&[node]);
        filters.push(ReceiveFilter::exact(
            MessageKind::Heartbeat.can_id(NodeId::CONTROLLER),
        ));
        let now = transport.now();
        let timers = Timers::new(&config, now);
        let mut store = ObjectStore::new(Dictionary::node(amplifiers.len())?, node.get());
        objects::sync_store(&mut store, &timers, &amplifiers)
            .map_err(|(addr, code)| NodeError::ObjectRefused { addr, code })?;
        let mut node = Self {
            physics,
            node,
            services: Services::new(node, config.start_operational),
            faults: Faults::new(node, amplifiers.all()),
            timers,
            readings: Readings::new(node, sensors, config.packed_readings, &config.faults),
            sdo: SdoServer::new(SDO_TIMEOUT_S)?,
            store,
            pdos: NodePdos::default(),
            filters,
            owned: OwnedIds::none(),
            collisions_reported: OwnedIds::none(),
            amplifiers,
            phys_t: now,
            sync_count: 0,
            silent: false,
            stats: NodeStats::default(),
            exit_on_nmt_stop: false,
            stop_requested: false,
            config,
            transport,
        };
        node.read_pdos()?;
        Ok(node)
    }

    /// Reads the PDOs in force from the dictionary (at build and at each NMT start) and sets
    /// the receive filters for them. A PDO left out for a refused parameter is counted in
    /// [`NodeStats::pdo_errors`]; the store's write rules keep it from happening.
    fn read_pdos(&mut self) -> Result<(), NodeError> {
        let mut objects = node_objects!(self, self.phys_t);
        self.pdos = NodePdos::read(&mut objects);
        self.stats.pdo_errors += self.pdos.rejected().len() as u64;
        self.owned = OwnedIds::stage_node(self.node);
        for id in self.pdos.tpdo_ids() {
            self.owned.insert(id);
        }
        let mut filters = self.filters.clone();
        filters.extend(self.pdos.extra_filters(self.node));
        self.transport.set_filters(&filters)?;
        Ok(())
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
                .next_event()
                .map_or(MAX_WAIT, |(d, _)| d.saturating_sub(now))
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
        self.services.state()
    }

    /// The node id.
    pub fn node_id(&self) -> NodeId {
        self.node
    }

    /// Counters.
    pub fn stats(&self) -> NodeStats {
        let mut s = self.stats;
        s.command_seq_missed = self.amplifiers.seq_missed();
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
        self.amplifiers.outputs_v()
    }

    /// Rest (safe-stop target) voltage of each axis, V.
    pub fn rest_voltages_v(&self) -> Vec<f64> {
        self.amplifiers.rests_v()
    }

    /// Time the physics has been advanced to, on the transport's clock.
    pub fn time(&self) -> Duration {
        self.phys_t
    }

    /// Boots once: the boot-up heartbeat (state boot) goes out at `now`.
    fn boot(&mut self, now: Duration) {
        if !self.services.boot() {
            return;
        }
        self.amplifiers.boot_done();
        self.send_heartbeat(NodeState::Boot);
        self.timers.booted(now);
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

    fn send_heartbeat(&mut self, state: NodeState) {
        let hb = Message::Heartbeat(Heartbeat {
            node: self.node,
            state,
        });
        if self.send_message(&hb) {
            self.stats.heartbeats_sent += 1;
        }
    }

    fn send_sdo(&mut self, data: [u8; FRAME_LEN]) {
        let response = Message::SdoResponse(SdoFrame {
            node: self.node,
            data,
        });
        if self.send_message(&response) {
            self.stats.sdo_responses_sent += 1;
        }
    }

    /// Sends an EMCY, and keeps the dictionary in step with it first: the error register
    /// `0x1001` is the one the EMCY carries, and an error (any code but `0x0000`, the error
    /// reset) enters the pre-defined error field `0x1003` with its axis in bits 16–23
    /// (`0xFF`: the whole node), also when the frame cannot be sent.
    fn send_emergency(&mut self, emergency: &Message) {
        if let Message::Emergency(e) = emergency {
            self.set_error_register(e.error_register.bits());
            if e.code == FaultCode::NO_FAULT {
                // The error reset: a collision seen again is reported again.
                self.collisions_reported = OwnedIds::none();
            } else {
                let axis = e.axis.map_or(0xFF, |a| u32::from(a.get()));
                self.store.record_error(u32::from(e.code.0) | axis << 16);
            }
        }
        if self.send_message(emergency) {
            self.stats.emergencies_sent += 1;
        }
    }

    /// The error register `0x1001` (UNSIGNED8, so any `u8` fits).
    fn set_error_register(&mut self, bits: u8) {
        let _ = self.store.set_integer(ERROR_REGISTER, 0, i64::from(bits));
    }

    /// The readings of the SYNC at `t`: the packed frame, or the TPDOs due, each dropped,
    /// held back or sent as the fault injection says.
    fn send_readings(&mut self, readings: &[can_driver::protocol::AxisReading], t: Duration) {
        if self.readings.packed() {
            let packed = self
                .readings
                .packed_message(readings, self.amplifiers.packed_applied_seq());
            match packed.encode() {
                Ok(frame) => self.emit_reading(frame, t),
                Err(_) => self.stats.send_errors += 1,
            }
            return;
        }
        let mut objects = SampleObjects {
            readings,
            sampled_statusword: true,
            inner: node_objects!(self, t),
        };
        let (tpdos, errors) = self.pdos.at_sync(&mut objects);
        self.stats.pdo_errors += errors.len() as u64;
        for (cob_id, data) in tpdos {
            match CanId::standard(cob_id).map(|id| Frame::new(id, &data)) {
                Some(Ok(frame)) => self.emit_reading(frame, t),
                _ => self.stats.send_errors += 1,
            }
        }
    }

    /// A reading frame of the SYNC at `t`: dropped, held back or sent.
    fn emit_reading(&mut self, frame: Frame, t: Duration) {
        if self.readings.dropped() {
            self.stats.readings_dropped += 1;
            return;
        }
        let delay_s = self.config.faults.reading_delay_s;
        if delay_s > 0.0 {
            self.stats.readings_delayed += 1;
            self.timers
                .delay(t + Duration::from_secs_f64(delay_s), frame);
        } else if self.send_frame(&frame) {
            self.stats.readings_sent += 1;
        }
    }

    // ---- time ----------------------------------------------------------------------------

    fn next_event(&self) -> Option<(Duration, Timed)> {
        self.timers.next_event(
            self.services.booted(),
            self.services.operational(),
            self.amplifiers.oldest_command(),
        )
    }

    /// Does every timed event due up to `t`, in time order, then advances the physics to `t`.
    fn advance_to(&mut self, t: Duration) {
        while let Some((at, event)) = self.next_event() {
            if at > t {
                break;
            }
            let at = at.max(self.phys_t);
            self.advance_physics(at);
            self.on_timed(event, at);
        }
        if let Some(abort) = self.sdo.poll(t.as_secs_f64()) {
            self.send_sdo(abort);
        }
        self.advance_physics(t);
    }

    fn on_timed(&mut self, event: Timed, at: Duration) {
        match event {
            Timed::Heartbeat => {
                self.send_heartbeat(self.services.state());
                self.timers.heartbeat_sent(at);
            }
            Timed::Watchdog => {
                let silent = self
                    .amplifiers
                    .silent_since(at, self.timers.watchdog_time());
                self.stats.watchdog_trips += 1;
                let action = self.faults.watchdog(&silent);
                self.enter_fault(action);
            }
            Timed::HeartbeatTimeout => {
                let silence = self.timers.heartbeat_timed_out(at);
                let action = self.faults.heartbeat_timeout(silence);
                self.enter_fault(action);
            }
            Timed::Delayed => {
                if let Some(frame) = self.timers.take_delayed()
                    && self.send_frame(&frame)
                {
                    self.stats.readings_sent += 1;
                }
            }
        }
    }

    /// A communication error: the axes it names are latched (CiA 402 Fault), every output
    /// ramps to rest, the NMT state becomes the one the error behaviour (`0x1029:01`) names,
    /// then the EMCYs go out.
    fn enter_fault(&mut self, action: FaultAction) {
        self.amplifiers
            .latch(action.faulted, action.watchdog, action.code);
        self.amplifiers.safe_stop(AxisMask::ALL);
        let behaviour = self
            .store
            .integer(ERROR_BEHAVIOUR, 1)
            .and_then(|b| u8::try_from(b).ok())
            .unwrap_or(ERROR_BEHAVIOUR_PRE_OPERATIONAL);
        self.services.communication_error(behaviour);
        for emergency in &action.emergencies {
            self.send_emergency(emergency);
        }
    }

    fn advance_physics(&mut self, t: Duration) {
        if t <= self.phys_t {
            return;
        }
        let wall = Instant::now();
        while self.phys_t < t {
            let remaining = t - self.phys_t;
            let chunk = if self.amplifiers.ramping() {
                remaining.min(RAMP_CHUNK)
            } else {
                remaining
            };
            let dt = chunk.as_secs_f64();
            let voltages_v = self.amplifiers.step(dt);
            self.physics.advance(voltages_v, dt);
            self.phys_t += chunk;
            self.stats.physics_time_s += dt;
        }
        self.stats.physics_wall_s += wall.elapsed().as_secs_f64();
    }
}
