//! The node's NMT state machine: boot ([`Services::boot`]), NMT commands
//! ([`Services::nmt`]) and the error behaviour of a communication error
//! ([`Services::communication_error`]). It returns what a command asks of the node beyond
//! the state change; the node does it. (SDO, the configuration channel, is `objects.rs`
//! behind the node's `SdoServer`; the drives' controlwords are the amplifiers'.)

use can_driver::NodeId;
use can_driver::dictionary::communication::{ERROR_BEHAVIOUR_NO_CHANGE, ERROR_BEHAVIOUR_STOPPED};
use can_driver::protocol::{Nmt, NmtCommand, NodeState};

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
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node() -> NodeId {
        NodeId::new(3).expect("node")
    }

    fn nmt(command: NmtCommand, target: Option<NodeId>) -> Nmt {
        Nmt { command, target }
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
}
