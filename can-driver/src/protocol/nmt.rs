//! Network management (CiA 301): NMT node control (`0x000`) and the heartbeat
//! (`0x700 + node`) by which every node shows its state. Byte layouts in the
//! [module docs](super).

use super::wire::byte_enum;
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{CanId, NodeId};

byte_enum! {
    /// NMT commands (CiA 301 command specifiers).
    pub enum NmtCommand (field "Command") {
        /// 0x01: start remote node (→ operational).
        Start = 0x01,
        /// 0x02: stop remote node (→ stopped; outputs ramp to rest).
        Stop = 0x02,
        /// 0x80: enter pre-operational (configuration allowed, no motion).
        EnterPreOperational = 0x80,
        /// 0x81: reset node.
        ResetNode = 0x81,
        /// 0x82: reset communication.
        ResetCommunication = 0x82,
    }
}

byte_enum! {
    /// NMT state, in HEARTBEAT byte 0 (CiA 301 §7.2.8.3.2.2, Table 54). A drive's faults are
    /// its CiA 402 state (statusword) and the EMCY; a communication error changes the NMT
    /// state as the node's error behaviour (`0x1029:01`) says.
    pub enum NodeState (field "State") {
        /// 0x00: booting (the boot-up heartbeat).
        Boot = 0x00 => "boot",
        /// 0x04: stopped; outputs at rest, only NMT is served.
        Stopped = 0x04 => "stopped",
        /// 0x05: operational; commands are applied.
        Operational = 0x05 => "operational",
        /// 0x7F: pre-operational; configuration allowed, no motion.
        PreOperational = 0x7F => "pre-operational",
    }
}

/// NMT node control (`0x000`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nmt {
    /// The command.
    pub command: NmtCommand,
    /// The node addressed; `None` = all nodes (wire value 0).
    pub target: Option<NodeId>,
}

impl Nmt {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        Frame::new(
            id,
            &[self.command as u8, self.target.map_or(0, NodeId::get)],
        )
    }

    pub(super) fn decode(d: &[u8; 2]) -> Result<Self, Error> {
        let command = NmtCommand::decode(d[0])?;
        let target = match d[1] {
            0 => None,
            raw => Some(NodeId::new(raw).ok_or(Error::RawOutOfRange {
                field: "Node",
                raw: i64::from(raw),
                min: 0,
                max: i64::from(NodeId::MAX),
            })?),
        };
        Ok(Self { command, target })
    }
}

/// Heartbeat (`0x700 + node`, CiA 301 §7.2.8.3.2.2): the producer's NMT state, one byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// The producing node.
    pub node: NodeId,
    /// Its state.
    pub state: NodeState,
}

impl Heartbeat {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        Frame::new(id, &[self.state as u8])
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 1]) -> Result<Self, Error> {
        Ok(Self {
            node,
            state: NodeState::decode(d[0])?,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Byte-level expectations here are written out by hand from the layout tables in
    //! the module docs, not computed by the codec.
    use super::*;
    use crate::protocol::Message;

    #[test]
    fn heartbeat_and_nmt_bytes() {
        let h = Message::Heartbeat(Heartbeat {
            node: NodeId::new(0x22).unwrap(),
            state: NodeState::Operational,
        });
        assert_eq!(h.encode().unwrap().to_string(), "722#05");
        // The former 4-byte heartbeat is refused: CiA 301's has one byte.
        let f = Frame::new(CanId::standard(0x722).unwrap(), &[5, 9, 0x3F, 0]).unwrap();
        assert!(Message::decode(&f).is_err());
        // Each state of CiA 301 Table 54 decodes; 0x08 (flexstage's former "fault") and the
        // other reserved values do not.
        for (byte, state) in [
            (0x00, NodeState::Boot),
            (0x04, NodeState::Stopped),
            (0x05, NodeState::Operational),
            (0x7F, NodeState::PreOperational),
        ] {
            let f = Frame::new(CanId::standard(0x722).unwrap(), &[byte]).unwrap();
            let Ok(Message::Heartbeat(h)) = Message::decode(&f) else {
                panic!("0x{byte:02X} does not decode");
            };
            assert_eq!(h.state, state);
        }
        for byte in [0x01, 0x08, 0x7E, 0x80, 0xFF] {
            let f = Frame::new(CanId::standard(0x722).unwrap(), &[byte]).unwrap();
            assert!(Message::decode(&f).is_err(), "0x{byte:02X}");
        }
        let n = Message::Nmt(Nmt {
            command: NmtCommand::Start,
            target: None,
        });
        assert_eq!(n.encode().unwrap().to_string(), "000#0100");
    }
}
