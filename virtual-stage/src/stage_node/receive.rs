//! Receiving: each event from the transport decoded (what is not a message for this node is
//! counted) and handed to its service: NMT, SYNC (its length checked against `0x1019`; then
//! sample, apply the stored commands and controlwords, send the readings), the RPDOs through
//! the PDO engine (`pdos.rs`), the packed commands, SDO and the controller's heartbeat. A frame
//! on one of the node's own transmit ids is another sender's: an ID collision.

use std::time::Duration;

use can_driver::dictionary::communication::SYNC_COUNTER_OVERFLOW;
use can_driver::pdo::PdoError;
use can_driver::protocol::{AxisCommand, FaultCode, Nmt, NodeState};
use can_driver::sdo::FRAME_LEN;
use can_driver::{
    AxisIndex, AxisMask, CanId, CollisionPolicy, ErrorKind, Frame, MAX_AXES, Message, MessageKind,
    NodeId, Received, RxEvent, Transport,
};

use super::StageNode;
use super::amplifiers::{CommandFrame, CommandOutcome};
use super::pdos::{CommandObjects, SampleObjects, StagedCommand};
use super::services::NmtOutcome;
use crate::NodeError;
use crate::physics::StagePhysics;

/// A received frame the node acts on.
enum Incoming {
    /// A message of the codec.
    Message(Message),
    /// A frame on the COB-ID of one of the node's valid RPDOs.
    Rpdo(Frame),
}

impl<T: Transport, P: StagePhysics> StageNode<T, P> {
    /// An event received: the node first does what is due up to its receive time (clamped to
    /// `now` and to the time already reached), then hands its message to its service.
    pub(crate) fn handle_received(&mut self, rx: Received, now: Duration) -> Result<(), NodeError> {
        let t = rx.timestamp.min(now).max(self.phys_t);
        self.advance_to(t);
        match self.decode(rx.event) {
            Some(Incoming::Message(message)) => self.dispatch(message, t)?,
            Some(Incoming::Rpdo(frame)) => self.on_rpdo(&frame, t),
            None => {}
        }
        Ok(())
    }

    /// What a received event is: a frame on a valid RPDO's COB-ID, or a message; counts
    /// what is neither.
    fn decode(&mut self, event: RxEvent) -> Option<Incoming> {
        let frame = match event {
            RxEvent::Frame(f) => f,
            RxEvent::BusError(_) => {
                self.stats.bus_errors += 1;
                return None;
            }
            RxEvent::Remote { .. } => {
                self.stats.foreign_frames += 1;
                return None;
            }
        };
        let id = frame.id();
        if !id.is_extended() && self.pdos.rpdo(id.raw() as u16).is_some() {
            return Some(Incoming::Rpdo(frame));
        }
        if self.owned.contains(id) {
            self.on_id_collision(id);
            return None;
        }
        if id == MessageKind::Sync.can_id(self.node) && !frame.is_fd() {
            let expected = self.sync_length();
            if frame.len() != expected {
                self.on_sync_length_error(frame.len());
                return None;
            }
        }
        match Message::decode(&frame) {
            Ok(m) => Some(Incoming::Message(m)),
            Err(e) if e.kind() == ErrorKind::UnknownId => {
                self.stats.foreign_frames += 1;
                None
            }
            Err(_) => {
                self.stats.malformed_frames += 1;
                None
            }
        }
    }

    /// Hands a message received at `t` to its service.
    fn dispatch(&mut self, message: Message, t: Duration) -> Result<(), NodeError> {
        match message {
            Message::Nmt(n) => self.on_nmt(n, t)?,
            Message::Sync(_) => self.on_sync(t),
            Message::PackedCommands(p) if p.node == self.node => {
                self.amplifiers.observe_packed(p.seq);
                for (axis, v) in AxisIndex::all().zip(p.voltages_v) {
                    if let Some(v) = v {
                        self.on_command(axis, p.seq, v, t, CommandFrame::Packed);
                    }
                }
            }
            Message::SdoRequest(f) if f.node == self.node => self.on_sdo(&f.data, t),
            Message::Heartbeat(h) if h.node == NodeId::CONTROLLER => {
                self.timers.controller_heartbeat(t);
            }
            _ => self.stats.foreign_frames += 1,
        }
        Ok(())
    }

    /// A frame on a valid RPDO's COB-ID at `t`: outside NMT operational ignored (counted);
    /// else unpacked into the command objects (`pdos.rs`), each axis's staged command handed
    /// to its amplifier. A length error is counted and reported by EMCY (`0x8210`: nothing
    /// done; `0x8220`: done, the excess ignored).
    fn on_rpdo(&mut self, frame: &Frame, t: Duration) {
        // PDOs are exchanged in NMT operational only (CiA 301 §7.3.2.2, Table 84).
        if !self.services.operational() {
            self.stats.commands_ignored += 1;
            return;
        }
        let Some(pdo) = self.pdos.rpdo(frame.id().raw() as u16) else {
            return;
        };
        let mut objects = CommandObjects {
            staged: [StagedCommand::default(); MAX_AXES],
            axes: self.amplifiers.len(),
            inner: node_objects!(self, t),
        };
        let unpacked = pdo.unpack(frame.data(), &mut objects);
        let staged = objects.staged;
        let emcy = match unpacked {
            Ok(received) => received.emcy(),
            Err(PdoError::TooShort { emcy, .. }) => Some(emcy),
            // An object refused its value: what was mapped before it stays written.
            Err(_) => {
                self.stats.pdo_errors += 1;
                None
            }
        };
        if let Some(code) = emcy {
            self.stats.pdo_errors += 1;
            let emergency = self.faults.length_error(code, frame.len());
            self.send_emergency(&emergency);
        }
        for (axis, command) in AxisIndex::all().zip(staged) {
            self.on_staged(axis, command, t);
        }
    }

    /// What an RPDO staged for `axis` at `t`: a voltage (with its sequence, else the one
    /// after the newest received, and its controlword) is a command; a controlword alone is
    /// stored for the next SYNC.
    fn on_staged(&mut self, axis: AxisIndex, staged: StagedCommand, t: Duration) {
        let operational = self.services.operational();
        let Some(raw) = staged.voltage_raw else {
            if let Some(cw) = staged.controlword
                && !self.amplifiers.rpdo_controlword(axis, cw, operational)
            {
                self.stats.commands_ignored += 1;
            }
            return;
        };
        let Ok(voltage_v) = AxisCommand::voltage_of_raw(raw) else {
            self.stats.malformed_frames += 1;
            return;
        };
        let seq = staged.seq.unwrap_or_else(|| self.amplifiers.next_seq(axis));
        let frame = CommandFrame::Axis {
            controlword: staged.controlword,
        };
        self.on_command(axis, seq, voltage_v, t, frame);
    }

    /// The SYNC length the synchronous counter overflow value `0x1019` asks for (CiA 301
    /// §7.5.2.22): no data while it is 0, one byte (the counter) while it is 2–240.
    fn sync_length(&self) -> usize {
        match self.store.integer(SYNC_COUNTER_OVERFLOW, 0) {
            Some(overflow) if overflow > 0 => 1,
            _ => 0,
        }
    }

    /// A SYNC of `len` bytes, not the length [`Self::sync_length`] asks for: it is not
    /// processed (no sample, no command applied, no TPDO), and is counted and reported by EMCY
    /// `0x8240` (data: the length), but by a stopped node, which sends no EMCY (CiA 301
    /// Table 84). The node's state does not change.
    fn on_sync_length_error(&mut self, len: usize) {
        self.stats.sync_errors += 1;
        if self.services.state() == NodeState::Stopped {
            return;
        }
        let emergency = self.faults.length_error(FaultCode::SYNC_LENGTH, len);
        self.send_emergency(&emergency);
    }

    /// A frame on one of the node's own transmit ids: another sender has the id (an intruder,
    /// or a second node with this node id). Counted, and reported by EMCY `0x8150` (data: the
    /// id) once per id until the next error or NMT reset. With the policy
    /// [`CollisionPolicy::SafeStop`] and an output enabled, the communication-error reaction
    /// (`enter_fault`): every axis latched in Fault and ramped to rest, the NMT state the error
    /// behaviour `0x1029:01` names. A stopped node sends no EMCY (CiA 301 Table 84).
    fn on_id_collision(&mut self, id: CanId) {
        self.stats.id_collisions += 1;
        let moving = self.amplifiers.enabled() != AxisMask::NONE;
        if self.config.on_id_collision == CollisionPolicy::SafeStop && moving {
            self.collisions_reported.insert(id.raw() as u16);
            let action = self.faults.id_collision(id);
            self.enter_fault(action);
            return;
        }
        if self.services.state() == NodeState::Stopped || self.collisions_reported.contains(id) {
            return;
        }
        self.collisions_reported.insert(id.raw() as u16);
        let emergency = self.faults.id_collision_alarm(id);
        self.send_emergency(&emergency);
    }

    /// SYNC at `t`: every sensor is sampled; in operational the stored commands take effect
    /// and the readings go out.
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
        let n = self.amplifiers.len();
        let mut positions_m = [0.0; MAX_AXES];
        for (i, x) in positions_m.iter_mut().enumerate().take(n) {
            *x = self.physics.position_m(i);
        }
        let samples_m = self.readings.sample(cycle, &positions_m[..n]);
        if self.services.operational() {
            self.stats.commands_applied += self.amplifiers.apply_pending();
            // An RPDO's controlword may have reset the last fault (15).
            if let Some(cleared) = self
                .faults
                .after_reset(self.amplifiers.any_faulted(AxisMask::ALL))
            {
                self.send_emergency(&cleared);
            }
        }
        if !self.services.operational() {
            return;
        }
        let readings = self.readings.take(&samples_m, &self.amplifiers.statuses());
        self.send_readings(&readings, t);
    }

    /// An SDO request received at `t`: the server answers it from the node's objects, the
    /// sampled ones as [`Readings::latest`](super::readings::Readings::latest) gives them
    /// (the position at the last SYNC, the sequences of the last reading sent), the
    /// statusword as of now. The store learns the NMT state first (operational: PDO
    /// parameters are not written), so it is always that of the request.
    fn on_sdo(&mut self, data: &[u8; FRAME_LEN], t: Duration) {
        self.store.set_operational(self.services.operational());
        let latest = self.readings.latest(&self.amplifiers.statuses());
        let mut objects = SampleObjects {
            readings: &latest,
            sampled_statusword: false,
            inner: node_objects!(self, t),
        };
        let answer = self.sdo.on_request(data, t.as_secs_f64(), &mut objects);
        let fault_reset = objects.inner.fault_reset;
        if let Some(answer) = answer {
            self.send_sdo(answer);
        }
        if fault_reset
            && let Some(cleared) = self
                .faults
                .after_reset(self.amplifiers.any_faulted(AxisMask::ALL))
        {
            self.send_emergency(&cleared);
        }
    }

    fn on_command(
        &mut self,
        axis: AxisIndex,
        seq: u8,
        voltage_v: f64,
        t: Duration,
        frame: CommandFrame,
    ) {
        let operational = self.services.operational();
        match self
            .amplifiers
            .command(axis, seq, voltage_v, t, frame, operational)
        {
            CommandOutcome::Ignored => self.stats.commands_ignored += 1,
            CommandOutcome::Accepted { clamped } => {
                if clamped {
                    self.stats.commands_clamped += 1;
                }
                self.stats.commands_received += 1;
            }
        }
    }

    fn on_nmt(&mut self, n: Nmt, t: Duration) -> Result<(), NodeError> {
        let was_operational = self.services.operational();
        match self.services.nmt(n) {
            NmtOutcome::Foreign => self.stats.foreign_frames += 1,
            NmtOutcome::Done => {
                if !was_operational && self.services.operational() {
                    self.read_pdos()?;
                }
            }
            NmtOutcome::Stopped => {
                self.amplifiers.disable_all();
                if self.exit_on_nmt_stop {
                    self.stop_requested = true;
                }
            }
            NmtOutcome::PreOperational => self.amplifiers.disable_all(),
            NmtOutcome::Reset => {
                self.amplifiers.clear_latches();
                self.amplifiers.disable_all();
                self.faults.reset();
                self.collisions_reported = can_driver::OwnedIds::none();
                self.set_error_register(0);
                self.timers.forget_controller();
                self.boot(t);
            }
        }
        Ok(())
    }
}
