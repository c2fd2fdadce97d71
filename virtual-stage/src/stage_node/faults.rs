//! The node's faults: the error register, the EMCY frames, and the decision which axes a fault
//! latches ([`FaultAction`]). They return what to send; the node latches the amplifiers and
//! sends.

use std::time::Duration;

use can_driver::protocol::{Emergency, ErrorRegister, FaultCode};
use can_driver::{AxisIndex, AxisMask, CanId, Message, NodeId};

/// What a fault does: the axes it latches and the EMCY frames to send once every axis is
/// ramping to rest.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FaultAction {
    /// Axes whose fault latch is set.
    pub(crate) faulted: AxisMask,
    /// Axes whose watchdog expired.
    pub(crate) watchdog: AxisMask,
    /// EMCY frames, in order.
    pub(crate) emergencies: Vec<Message>,
    /// The error code the faulted axes' drives keep (`0x603F`): the EMCY code.
    pub(crate) code: u16,
}

/// The error register and the node's emergencies.
#[derive(Debug)]
pub(crate) struct Faults {
    node: NodeId,
    /// Every axis of the node (what a node-wide fault latches).
    axes: AxisMask,
    /// [`ErrorRegister`] bits.
    error_register: u8,
}

impl Faults {
    /// No fault, on node `node` with the axes `axes`.
    pub(crate) fn new(node: NodeId, axes: AxisMask) -> Self {
        Self {
            node,
            axes,
            error_register: 0,
        }
    }

    /// The error register (heartbeat and EMCY).
    pub(crate) fn register(&self) -> ErrorRegister {
        ErrorRegister::new(self.error_register).unwrap_or_default()
    }

    fn emergency(&self, code: FaultCode, axis: Option<AxisIndex>, data: u32) -> Message {
        Message::Emergency(Emergency {
            node: self.node,
            code,
            error_register: self.register(),
            axis,
            data,
        })
    }

    /// The EMCY of an RPDO or a SYNC of the wrong length: `code` (`0x8210` not processed,
    /// `0x8220` length exceeded, `0x8240` unexpected SYNC data length), data the bytes
    /// received. The node's state does not change.
    pub(crate) fn length_error(&self, code: FaultCode, len: usize) -> Message {
        self.emergency(code, None, len as u32)
    }

    fn communication_fault(&mut self) {
        self.error_register |= ErrorRegister::GENERIC | ErrorRegister::COMMUNICATION;
    }

    /// The command watchdog ran out on the axes `silent` (each with its silence): they are
    /// latched with the watchdog flag, one EMCY `COMMAND_WATCHDOG` each (data: silence in µs).
    pub(crate) fn watchdog(&mut self, silent: &[(AxisIndex, Duration)]) -> FaultAction {
        self.communication_fault();
        let axes = silent
            .iter()
            .fold(AxisMask::NONE, |m, &(axis, _)| m.with(axis));
        let emergencies = silent
            .iter()
            .map(|&(axis, silence)| {
                let data = u32::try_from(silence.as_micros()).unwrap_or(u32::MAX);
                self.emergency(FaultCode::COMMAND_WATCHDOG, Some(axis), data)
            })
            .collect();
        FaultAction {
            faulted: axes,
            watchdog: axes,
            emergencies,
            code: FaultCode::COMMAND_WATCHDOG.0,
        }
    }

    /// The controller's heartbeat stayed away for `silence`: every axis is latched, one EMCY
    /// `HEARTBEAT_TIMEOUT` (data: silence in ms).
    pub(crate) fn heartbeat_timeout(&mut self, silence: Duration) -> FaultAction {
        self.communication_fault();
        let data = u32::try_from(silence.as_millis()).unwrap_or(u32::MAX);
        FaultAction {
            faulted: self.axes,
            watchdog: AxisMask::NONE,
            emergencies: vec![self.emergency(FaultCode::HEARTBEAT_TIMEOUT, None, data)],
            code: FaultCode::HEARTBEAT_TIMEOUT.0,
        }
    }

    /// A frame from another sender on the node's own id `id`, with the outputs live and the
    /// policy a safe stop: every axis is latched, one EMCY `CAN_ID_COLLISION` (data: the id).
    pub(crate) fn id_collision(&mut self, id: CanId) -> FaultAction {
        self.communication_fault();
        FaultAction {
            faulted: self.axes,
            watchdog: AxisMask::NONE,
            emergencies: vec![self.emergency(FaultCode::CAN_ID_COLLISION, None, id.raw())],
            code: FaultCode::CAN_ID_COLLISION.0,
        }
    }

    /// The same collision as an alarm: its EMCY, with the register as it is; nothing is
    /// latched.
    pub(crate) fn id_collision_alarm(&self, id: CanId) -> Message {
        self.emergency(FaultCode::CAN_ID_COLLISION, None, id.raw())
    }

    /// After a fault reset (a controlword's transition 15), with `any_faulted`
    /// axes still latched: when a fault was active and none is latched any more, the register
    /// is cleared and the EMCY `NO_FAULT` is to be sent (CiA 301 §7.2.7.1: the error-reset
    /// EMCY). The NMT state does not change: the master starts the node again.
    pub(crate) fn after_reset(&mut self, any_faulted: bool) -> Option<Message> {
        if self.error_register == 0 || any_faulted {
            return None;
        }
        self.error_register = 0;
        Some(self.emergency(FaultCode::NO_FAULT, None, 0))
    }

    /// At NMT reset: the register is cleared, nothing is sent.
    pub(crate) fn reset(&mut self) {
        self.error_register = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(i: u8) -> AxisIndex {
        AxisIndex::new(i).expect("axis")
    }

    fn faults() -> Faults {
        let node = NodeId::new(5).expect("node");
        Faults::new(
            node,
            AxisMask::NONE.with(axis(0)).with(axis(1)).with(axis(2)),
        )
    }

    #[test]
    fn the_watchdog_latches_the_silent_axes_and_sends_one_emcy_each() {
        let mut f = faults();
        let silent = [(axis(1), Duration::from_micros(5_250))];
        let action = f.watchdog(&silent);
        assert_eq!(action.faulted, AxisMask::single(axis(1)));
        assert_eq!(action.watchdog, AxisMask::single(axis(1)));
        assert_eq!(f.register().bits(), 0x11, "generic | communication");
        let [emcy] = action.emergencies.as_slice() else {
            panic!("one EMCY, got {:?}", action.emergencies);
        };
        // EMCY 0x080 + 5: code 0xFF01 LE, register 0x11, axis 1, 5250 µs = 0x1482 LE.
        let frame = emcy.encode().expect("encodes");
        assert_eq!(frame.id(), CanId::standard(0x085).expect("id"));
        assert_eq!(
            frame.data(),
            &[0x01, 0xFF, 0x11, 0x01, 0x82, 0x14, 0x00, 0x00]
        );
    }

    #[test]
    fn a_heartbeat_timeout_latches_every_axis_with_the_silence_in_ms() {
        let mut f = faults();
        let action = f.heartbeat_timeout(Duration::from_micros(301_999));
        assert_eq!(action.faulted.bits(), 0b111);
        assert_eq!(action.watchdog, AxisMask::NONE);
        // Code 0x8130 LE, register 0x11, whole node 0xFF, 301 ms = 0x12D LE.
        let frame = action.emergencies[0].encode().expect("encodes");
        assert_eq!(
            frame.data(),
            &[0x30, 0x81, 0x11, 0xFF, 0x2D, 0x01, 0x00, 0x00]
        );
    }

    #[test]
    fn the_reset_of_the_last_fault_clears_the_register_with_emcy_no_fault() {
        let mut f = faults();
        let _ = f.heartbeat_timeout(Duration::ZERO);
        assert_eq!(f.after_reset(true), None, "an axis still latched");
        assert_eq!(f.register().bits(), 0x11);
        let cleared = f.after_reset(false).expect("the last fault reset");
        let cleared = cleared.encode().expect("encodes");
        assert_eq!(cleared.data(), &[0, 0, 0, 0xFF, 0, 0, 0, 0]);
        assert_eq!(f.register().bits(), 0);
        assert_eq!(f.after_reset(false), None, "no fault was active");
    }
}
