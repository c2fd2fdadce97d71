//! Receiving: each event from the transport decoded (what is not a message for this node is
//! counted) and handed to its service: NMT, SYNC (sample, apply the stored commands and
//! controlwords, send the readings), the commands (RPDOs), CONTROL, SDO and the controller's
//! heartbeat.

use std::time::Duration;

use can_driver::protocol::Nmt;
use can_driver::sdo::FRAME_LEN;
use can_driver::{AxisIndex, ErrorKind, MAX_AXES, Message, NodeId, Received, RxEvent, Transport};

use super::StageNode;
use super::amplifiers::{CommandFrame, CommandOutcome};
use super::objects::NodeObjects;
use super::services::NmtOutcome;
use crate::NodeError;
use crate::physics::StagePhysics;

impl<T: Transport, P: StagePhysics> StageNode<T, P> {
    /// An event received: the node first does what is due up to its receive time (clamped to
    /// `now` and to the time already reached), then hands its message to its service.
    pub(crate) fn handle_received(&mut self, rx: Received, now: Duration) -> Result<(), NodeError> {
        let t = rx.timestamp.min(now).max(self.phys_t);
        self.advance_to(t);
        if let Some(message) = self.decode(rx.event) {
            self.dispatch(message, t);
        }
        Ok(())
    }

    /// The message of a received event; counts what is not one.
    fn decode(&mut self, event: RxEvent) -> Option<Message> {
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
        match Message::decode(&frame) {
            Ok(m) => Some(m),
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
    fn dispatch(&mut self, message: Message, t: Duration) {
        match message {
            Message::Nmt(n) => self.on_nmt(n, t),
            Message::Sync(_) | Message::CiaSync(_) => self.on_sync(t),
            Message::AxisCommand(c) if c.node == self.node => {
                let frame = CommandFrame::Axis {
                    controlword: c.controlword,
                };
                self.on_command(c.axis, c.seq, c.voltage_v, t, frame)
            }
            Message::PackedCommands(p) if p.node == self.node => {
                self.amplifiers.observe_packed(p.seq);
                for (axis, v) in AxisIndex::all().zip(p.voltages_v) {
                    if let Some(v) = v {
                        self.on_command(axis, p.seq, v, t, CommandFrame::Packed);
                    }
                }
            }
            Message::Control(c) if c.node == self.node => {
                let reply = self
                    .services
                    .control(&c, &mut self.amplifiers, &mut self.faults);
                if let Some(emergency) = reply {
                    self.send_emergency(&emergency);
                }
            }
            Message::SdoRequest(f) if f.node == self.node => self.on_sdo(&f.data, t),
            Message::Heartbeat(h) if h.node == NodeId::CONTROLLER => {
                self.timers.controller_heartbeat(t);
            }
            _ => self.stats.foreign_frames += 1,
        }
    }

    /// SYNC at `t`: every sensor is sampled, the stored commands take effect, the readings go
    /// out (operational or fault).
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
        }
        if !self.services.sends_readings() {
            return;
        }
        let messages = self.readings.messages(
            &samples_m,
            &self.amplifiers.statuses(),
            self.amplifiers.packed_applied_seq(),
        );
        for m in messages {
            self.emit_reading(m, t);
        }
    }

    /// An SDO request received at `t`: the server answers it from the node's objects. The
    /// store learns the NMT state first (operational or fault: PDO parameters are not
    /// written), so it is always that of the request.
    fn on_sdo(&mut self, data: &[u8; FRAME_LEN], t: Duration) {
        self.store.set_operational(self.services.sends_readings());
        let mut objects = NodeObjects {
            store: &mut self.store,
            timers: &mut self.timers,
            amps: &mut self.amplifiers,
            state: self.services.state(),
            now: t,
            fault_reset: false,
        };
        let answer = self.sdo.on_request(data, t.as_secs_f64(), &mut objects);
        let fault_reset = objects.fault_reset;
        if let Some(answer) = answer {
            self.send_sdo(answer);
        }
        if fault_reset
            && let Some(cleared) = self
                .services
                .fault_cleared(&self.amplifiers, &mut self.faults)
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

    fn on_nmt(&mut self, n: Nmt, t: Duration) {
        match self.services.nmt(n) {
            NmtOutcome::Foreign => self.stats.foreign_frames += 1,
            NmtOutcome::Done => {}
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
                self.timers.forget_controller();
                self.boot(t);
            }
        }
    }
}
