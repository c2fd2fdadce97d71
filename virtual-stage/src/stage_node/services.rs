//! The node's protocol services: the NMT state machine ([`Services::boot`],
//! [`Services::nmt`]) and CONTROL ([`Services::control`]). Each maps a received message to
//! state changes of the amplifiers and the faults it is handed, and returns what to send;
//! the node sends it. (SDO, the configuration channel, is `objects.rs` behind the node's
//! `SdoServer`.)

use can_driver::dictionary::communication::{ERROR_BEHAVIOUR_NO_CHANGE, ERROR_BEHAVIOUR_STOPPED};
use can_driver::protocol::{Control, ControlRequest, Nmt, NmtCommand, NodeState};
use can_driver::{AxisMask, Message, NodeId};

use super::amplifiers::Amplifiers;
use super::faults::Faults;

/// What an NMT command asks of the node beyond the state change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NmtOutcome {
    /// Addressed to another node: nothing changes.
    Foreign,
    /// The state changed (or stayed); the amplifiers as they were.
    Done,
    /// NMT stop: the axes are disabled.
    Stopped,
    /// Enter pre-operational: the axes are disabled.
    PreOperational,
    /// Reset node or communication: faults cleared, axes disabled, and a reboot.
    Reset,
}

/// The NMT state of a node and the services that depend on it.
#[derive(Debug)]
pub(crate) struct Services {
    node: NodeId,
    state: NodeState,
    booted: bool,
    start_operational: bool,
}

impl Services {
    /// Node `node` in state boot, not yet booted; after boot it enters operational when
    /// `start_operational`, else pre-operational.
    pub(crate) fn new(node: NodeId, start_operational: bool) -> Self {
        Self {
            node,
            state: NodeState::Boot,
            booted: false,
            start_operational,
        }
    }

    /// The NMT state.
    pub(crate) fn state(&self) -> NodeState {
        self.state
    }

    /// Whether the node has booted (sent its boot-up heartbeat).
    pub(crate) fn booted(&self) -> bool {
        self.booted
    }

    /// Whether the node is operational.
    pub(crate) fn operational(&self) -> bool {
        self.state == NodeState::Operational
    }

    /// Boots once: true when the boot-up heartbeat (state [`NodeState::Boot`]) is to go out
    /// now; the state is then already the one after boot.
    pub(crate) fn boot(&mut self) -> bool {
        if self.booted {
            return false;
        }
        self.booted = true;
        self.state = if self.start_operational {
            NodeState::Operational
        } else {
            NodeState::PreOperational
        };
        true
    }

    /// A communication error (the command watchdog, the controller's heartbeat lost): the
    /// NMT state the error behaviour `behaviour` (`0x1029:01`, CiA 301 §7.5.2.32) names.
    /// 0: an operational node enters pre-operational; 1: no change; 2: stopped. The
    /// dictionary holds no other value; one would be taken as 0.
    pub(crate) fn communication_error(&mut self, behaviour: u8) {
        match behaviour {
            ERROR_BEHAVIOUR_NO_CHANGE => {}
            ERROR_BEHAVIOUR_STOPPED => self.state = NodeState::Stopped,
            _ => {
                if self.state == NodeState::Operational {
                    self.state = NodeState::PreOperational;
                }
            }
        }
    }

    /// An NMT command; reset reboots.
    pub(crate) fn nmt(&mut self, n: Nmt) -> NmtOutcome {
        if n.target.is_some_and(|x| x != self.node) {
            return NmtOutcome::Foreign;
        }
        match n.command {
            NmtCommand::Start => {
                if matches!(self.state, NodeState::PreOperational | NodeState::Stopped) {
                    self.state = NodeState::Operational;
                }
                NmtOutcome::Done
            }
            NmtCommand::Stop => {
                self.state = NodeState::Stopped;
                NmtOutcome::Stopped
            }
            NmtCommand::EnterPreOperational => {
                self.state = NodeState::PreOperational;
                NmtOutcome::PreOperational
            }
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                self.booted = false;
                NmtOutcome::Reset
            }
        }
    }

    /// A CONTROL request on `amps`: the message to send, if any (EMCY `REQUEST_REFUSED` for
    /// an unknown axis, the wrong state or enabling a faulted axis; EMCY `NO_FAULT` when a
    /// fault reset clears the last fault).
    pub(crate) fn control(
        &mut self,
        c: &Control,
        amps: &mut Amplifiers,
        faults: &mut Faults,
    ) -> Option<Message> {
        let known = c.axes.iter().all(|a| usize::from(a.get()) < amps.len());
        let state_ok = match c.request {
            ControlRequest::Enable => self.state == NodeState::Operational,
            _ => matches!(
                self.state,
                NodeState::Operational | NodeState::PreOperational
            ),
        };
        if !known || !state_ok || (c.request == ControlRequest::Enable && amps.any_faulted(c.axes))
        {
            return Some(faults.refusal(c.request as u8, c.token));
        }
        match c.request {
            ControlRequest::Enable => amps.enable(c.axes),
            ControlRequest::Disable => amps.disable(c.axes),
            ControlRequest::SafeStop => amps.safe_stop(c.axes),
            ControlRequest::FaultReset => {
                amps.fault_reset(c.axes);
                return faults.after_reset(amps.any_faulted(AxisMask::ALL));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::config::NodeConfig;
    use can_driver::protocol::FaultCode;
    use can_driver::{AxisIndex, AxisMask};

    use super::super::amplifiers::{Amplifier, AxisDrive};

    fn node() -> NodeId {
        NodeId::new(3).expect("node")
    }

    fn nmt(command: NmtCommand, target: Option<NodeId>) -> Nmt {
        Nmt { command, target }
    }

    fn amplifiers() -> Amplifiers {
        let drive = AxisDrive {
            hardware_min_v: 0.0,
            hardware_max_v: 100.0,
            rest_voltage_v: 25.0,
        };
        let config = NodeConfig::default();
        let mut amps = Amplifiers::new(
            AxisIndex::all()
                .take(3)
                .map(|i| Amplifier::new(i, &drive, &config).expect("valid"))
                .collect(),
        );
        amps.boot_done();
        amps
    }

    #[test]
    fn boot_happens_once_and_nmt_moves_the_state() {
        let mut s = Services::new(node(), false);
        assert_eq!(s.state(), NodeState::Boot);
        assert!(s.boot());
        assert!(!s.boot());
        assert_eq!(s.state(), NodeState::PreOperational);
        let other = NodeId::new(4);
        assert_eq!(s.nmt(nmt(NmtCommand::Start, other)), NmtOutcome::Foreign);
        assert_eq!(s.nmt(nmt(NmtCommand::Start, None)), NmtOutcome::Done);
        assert!(s.operational());
        assert_eq!(
            s.nmt(nmt(NmtCommand::Stop, Some(node()))),
            NmtOutcome::Stopped
        );
        assert_eq!(s.state(), NodeState::Stopped);
        assert_eq!(s.nmt(nmt(NmtCommand::ResetNode, None)), NmtOutcome::Reset);
        assert!(!s.booted());
        assert!(s.boot());
    }

    #[test]
    fn control_refuses_enable_outside_operational_and_on_unknown_axes() {
        let mut s = Services::new(node(), true);
        let mut amps = amplifiers();
        let mut faults = Faults::new(node(), amps.all());
        let enable = |axes, token| Control {
            node: node(),
            request: ControlRequest::Enable,
            axes,
            token,
        };
        let refused = s.control(&enable(AxisMask::ALL, 1), &mut amps, &mut faults);
        assert_eq!(s.state(), NodeState::Boot);
        let Some(Message::Emergency(e)) = refused else {
            panic!("{refused:?}");
        };
        assert_eq!((e.code, e.data), (FaultCode::REQUEST_REFUSED, 1 | 1 << 8));
        s.boot();
        let six = AxisMask::single(AxisIndex::new(5).expect("axis"));
        assert!(s.control(&enable(six, 2), &mut amps, &mut faults).is_some());
        assert_eq!(
            s.control(&enable(amps.all(), 3), &mut amps, &mut faults),
            None
        );
        assert_eq!(amps.enabled().bits(), 0b111);
    }

    #[test]
    fn a_communication_error_takes_the_state_its_error_behaviour_names() {
        // CiA 301 §7.5.2.32, 0x1029:01: 0 pre-operational (from operational only), 1 no
        // change, 2 stopped; a value the dictionary refuses is taken as 0.
        let cases = [
            (0, NodeState::Operational, NodeState::PreOperational),
            (0, NodeState::PreOperational, NodeState::PreOperational),
            (0, NodeState::Stopped, NodeState::Stopped),
            (1, NodeState::Operational, NodeState::Operational),
            (1, NodeState::PreOperational, NodeState::PreOperational),
            (2, NodeState::Operational, NodeState::Stopped),
            (2, NodeState::PreOperational, NodeState::Stopped),
            (7, NodeState::Operational, NodeState::PreOperational),
        ];
        for (behaviour, from, to) in cases {
            let mut s = Services::new(node(), true);
            s.boot();
            match from {
                NodeState::PreOperational => {
                    s.nmt(nmt(NmtCommand::EnterPreOperational, None));
                }
                NodeState::Stopped => {
                    s.nmt(nmt(NmtCommand::Stop, None));
                }
                _ => {}
            }
            assert_eq!(s.state(), from);
            s.communication_error(behaviour);
            assert_eq!(s.state(), to, "behaviour {behaviour} from {from:?}");
        }
    }

    #[test]
    fn a_fault_reset_of_the_last_fault_sends_no_fault_and_keeps_the_nmt_state() {
        let mut s = Services::new(node(), true);
        s.boot();
        let mut amps = amplifiers();
        let mut faults = Faults::new(node(), amps.all());
        let action = faults.heartbeat_timeout(Duration::ZERO);
        amps.latch(action.faulted, action.watchdog, action.code);
        s.communication_error(0);
        assert_eq!(s.state(), NodeState::PreOperational);
        let reset = |axes| Control {
            node: node(),
            request: ControlRequest::FaultReset,
            axes,
            token: 9,
        };
        let first = AxisMask::single(AxisIndex::new(0).expect("axis"));
        assert_eq!(
            s.control(&reset(first), &mut amps, &mut faults),
            None,
            "two axes still faulted"
        );
        let cleared = s.control(&reset(amps.all()), &mut amps, &mut faults);
        let Some(Message::Emergency(e)) = cleared else {
            panic!("{cleared:?}");
        };
        assert_eq!((e.code, e.error_register.bits()), (FaultCode::NO_FAULT, 0));
        assert_eq!(s.state(), NodeState::PreOperational, "the master starts it");
    }
}
