//! The controller's watch of its node: every received frame decoded and counted
//! ([`Controller::ingest`]), readings handed to the intake and judged, and what the node
//! reports (EMCY, a heartbeat of another state than operational, an axis's statusword) turned
//! into the fault that stops the run, named by its cause; a frame on one of the controller's
//! own ids from another sender is an ID collision. The cycle itself is the parent module's.

use can_driver::collision::id_named;
use can_driver::protocol::{Emergency, FaultCode, Heartbeat, NodeState};
use can_driver::{CanId, CollisionPolicy, Message, Received, RxEvent, Transport};

use super::super::intake::{Now, Verdict};
use super::super::stop::{RuntimeError, StopReason};
use super::{Controller, RunState};

impl<T: Transport> Controller<T> {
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
        let msg = Message::decode(&frame);
        self.recorder.received(rx.timestamp, frame, self.in_cycle);
        if self.owned.contains(frame.id()) {
            self.on_id_collision(frame.id());
            return;
        }
        let Ok(msg) = msg else {
            self.counters.malformed_frames += 1;
            return;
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
            Message::Emergency(e) => self.on_emergency(e),
            Message::Heartbeat(h) => self.on_heartbeat(h),
            Message::SdoResponse(f) => {
                if !self.startup.sdo_response(&f.data, self.transport.now()) {
                    self.counters.ignored_frames += 1;
                }
            }
            _ => self.counters.ignored_frames += 1,
        }
    }

    /// A frame on one of the controller's own ids: another sender has it. Counted; with the
    /// policy [`CollisionPolicy::SafeStop`] the stop's reason while running (named by the id
    /// and the cycle), and the end of the bring-up before it.
    fn on_id_collision(&mut self, id: CanId) {
        self.counters.id_collisions += 1;
        if self.prep.config.on_id_collision == CollisionPolicy::Alarm {
            return;
        }
        match self.state {
            RunState::Running => {
                self.pending_stop.get_or_insert(StopReason::IdCollision {
                    id: id_named(id),
                    cycle: self.cycle,
                });
            }
            RunState::Starting => {
                self.startup
                    .fault(RuntimeError::IdCollision { id: id_named(id) });
            }
            RunState::Stopped(_) => {}
        }
    }

    /// An EMCY of the node: any code but "no fault" is a fault.
    fn on_emergency(&mut self, e: Emergency) {
        if e.code == FaultCode::NO_FAULT {
            return;
        }
        let axis = e
            .axis
            .and_then(|a| self.prep.axis_names.get(usize::from(a.get())).cloned())
            .map_or_else(|| "node".to_string(), |a| format!("axis `{a}`"));
        if e.code == FaultCode::CAN_ID_COLLISION
            && let Some(id) = u16::try_from(e.data).ok().and_then(CanId::standard)
        {
            self.fault(format!(
                "EMCY {} on {axis}: node {} received a frame on {}, one of its own ids, from \
                 another sender (error register 0x{:02X}), in cycle {}",
                e.code,
                self.node,
                id_named(id),
                e.error_register.bits(),
                self.cycle
            ));
            return;
        }
        self.fault(format!(
            "EMCY {} on {axis} (data 0x{:08X}, error register 0x{:02X})",
            e.code,
            e.data,
            e.error_register.bits()
        ));
    }

    /// The node's heartbeat: for the bring-up, and while running a fault unless operational.
    fn on_heartbeat(&mut self, h: Heartbeat) {
        self.startup.heartbeat(h);
        if self.state != RunState::Running {
            return;
        }
        if h.state != NodeState::Operational {
            self.fault(format!("node {} went to NMT {}", self.node, h.state.name()));
        }
    }

    /// A fault seen at the node. While running, the first one of a cycle is the stop's
    /// reason: the cause (an EMCY) comes before its symptoms (the NMT state it moved the node
    /// to, the axes it stopped).
    fn fault(&mut self, detail: String) {
        match self.state {
            RunState::Running => {
                self.pending_stop
                    .get_or_insert(StopReason::StageFault { detail });
            }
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
            Verdict::OutputDisabled { statusword } => Some(format!(
                "axis `{}` output disabled at the node, not by this controller: its CiA 402 \
                 drive left Operation enabled{} (a controlword of another master, or an NMT \
                 state change)",
                axis(),
                statusword.map_or_else(String::new, drive_state_named)
            )),
        };
        if let Some(detail) = fault {
            self.fault(detail);
        }
    }
}

/// `" for Switch on disabled (statusword 0x0660)"`: the drive state a statusword names (CiA
/// 402 Table 30), or that it names none.
fn drive_state_named(statusword: u16) -> String {
    match axis_control::Statusword(statusword).state() {
        Some(state) => format!(" for {state} (statusword 0x{statusword:04X})"),
        None => format!(" (statusword 0x{statusword:04X}, no CiA 402 state)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CiA 402 Table 30: 0x0760 is Switch on disabled (with bit 8), 0x4628 Fault (with bit
    /// 14); bits 0-3 = 0001 with bit 6 clear are no state.
    #[test]
    fn a_statusword_is_named_by_its_drive_state() {
        assert_eq!(
            drive_state_named(0x0760),
            " for Switch on disabled (statusword 0x0760)"
        );
        assert_eq!(drive_state_named(0x4628), " for Fault (statusword 0x4628)");
        assert_eq!(
            drive_state_named(0x0001),
            " (statusword 0x0001, no CiA 402 state)"
        );
    }
}
