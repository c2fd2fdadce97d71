//! The flexstage wire protocol: typed messages and their byte layouts.
//!
//! The same layouts are published as `flexstage.dbc` (next to this crate's
//! `Cargo.toml`), and a test keeps the two in agreement. The CAN-ID allocation is in
//! [`crate::ids`].
//!
//! All multi-byte fields are **little-endian** (Intel byte order, as in CANopen). Bytes
//! marked *reserved* are sent as zero; a frame with a non-zero reserved byte or bit is
//! refused with [`ErrorKind::Reserved`](crate::ErrorKind::Reserved). Every message has
//! exactly one data length (but SYNC, which is CiA 301's 0 or 1 byte); any other
//! length is refused with [`ErrorKind::WrongLength`](crate::ErrorKind::WrongLength).
//!
//! Encoding takes SI values (m, V, s, Hz, V/s) as `f64`, rounds to the nearest wire
//! step, and refuses a value outside the field's range with
//! [`Error::OutOfRange`] (naming the field, the value and the limits) or a NaN/infinity
//! with [`Error::NotFinite`]. Nothing is ever saturated.
//!
//! # Fixed-point fields
//!
//! | Field            | Wire type | Step (1 LSB)        | Range                               | Unit |
//! |------------------|-----------|---------------------|-------------------------------------|------|
//! | position         | `i32`     | 1 pm = 1e-12 m      | ±2.147483647 mm (full `i32`)        | m    |
//! | voltage          | `i32`     | 1 µV = 1e-6 V       | −500 V ..= +500 V                   | V    |
//! | loop rate        | `u32`     | 1 Hz                | 1 ..= 100 000 Hz                    | Hz   |
//! | command watchdog | `u32`     | 1 µs                | 100 µs ..= 10 s                     | s    |
//! | heartbeat period / timeout | `u32` | 1 ms          | 1 ms ..= 60 s                       | s    |
//! | slew / ramp rate | `u32`     | 0.01 V/s            | 0.01 ..= 10 000 000 V/s             | V/s  |
//!
//! # NMT (`0x000`, 2 bytes, controller → nodes)
//!
//! | Byte | Field   | Type | Meaning                                                        |
//! |------|---------|------|----------------------------------------------------------------|
//! | 0    | Command | u8   | 0x01 start (→ operational), 0x02 stop, 0x80 enter pre-operational, 0x81 reset node, 0x82 reset communication |
//! | 1    | Node    | u8   | target node id 1–127, 0 = all nodes                            |
//!
//! # SYNC (`0x080`, 0 or 1 byte, controller → nodes; CiA 301 §7.2.5)
//!
//! | Byte | Field   | Type | Meaning                                                 |
//! |------|---------|------|---------------------------------------------------------|
//! | (0)  | Counter | u8   | only in a SYNC with counter: 1–240, +1 per SYNC, then 1 again |
//!
//! Nodes sample their sensors at SYNC; commands received in cycle *k* apply at SYNC *k+1*.
//! flexstage's controller sends the SYNC without counter (no data), which every CiA 301
//! consumer takes by default (synchronous counter overflow value `0x1019` = 0); a node
//! whose `0x1019` is 2–240 takes the 1-byte counter instead, and a SYNC of the other length
//! gets EMCY `0x8240` (the codec decodes both).
//!
//! # EMCY (`0x080 + node`, 8 bytes, node → controller)
//!
//! | Byte | Field         | Type   | Meaning                                                     |
//! |------|---------------|--------|-------------------------------------------------------------|
//! | 0–1  | Code          | u16 LE | fault code ([`FaultCode`]); 0x0000 = fault cleared          |
//! | 2    | ErrorRegister | u8     | CANopen error register bits ([`ErrorRegister`]); bit 6 reserved |
//! | 3    | Axis          | u8     | axis 0–5, 0xFF = whole node; other values reserved          |
//! | 4–7  | Data          | u32 LE | code-specific detail                                        |
//!
//! Fault codes are an open set (as in CANopen): a code this version does not name is
//! passed through unchanged, so no fault report is ever dropped.
//!
//! # AXIS_READING (axis *a*'s TPDO *a+1*, 8 bytes, node → controller)
//!
//! The ids are `0x180`, `0x280`, `0x380`, `0x480`, `0x1C0`, `0x2C0` `+ node` for axes 0–5
//! ([`crate::ids`]). The layout is the TPDO's default mapping ([`crate::dictionary`]).
//!
//! | Byte | Field      | Object   | Type   | Meaning                                          |
//! |------|------------|----------|--------|--------------------------------------------------|
//! | 0–1  | Statusword | `0x6041` | u16 LE | CiA 402 statusword with flexstage's bits ([`Statusword`]); bit 15 reserved |
//! | 2–5  | Position   | `0x6064` | i32 LE | position actual value, 1 pm/LSB, ±2.147483647 mm |
//! | 6    | Seq        | `0x2003` | u8     | sequence number of this axis's reading stream (wraps) |
//! | 7    | AppliedSeq | `0x2004` | u8     | Seq of the command in effect when the sample was taken |
//!
//! # AXIS_COMMAND (axis *a*'s RPDO *a+1*, 7 bytes, controller → node)
//!
//! The ids are `0x200`, `0x300`, `0x400`, `0x500`, `0x240`, `0x340` `+ node` for axes 0–5.
//! The layout is the RPDO's default mapping.
//!
//! | Byte | Field       | Object   | Type   | Meaning                                          |
//! |------|-------------|----------|--------|--------------------------------------------------|
//! | 0–3  | Voltage     | `0x2000` | i32 LE | target voltage, 1 µV/LSB, ±500 V                 |
//! | 4    | Seq         | `0x2005` | u8     | sequence number of this axis's command stream (wraps) |
//! | 5–6  | Controlword | `0x6040` | u16 LE | CiA 402 controlword; a running master sends Enable operation, `0x000F` |
//!
//! # PACKED_READINGS (`0x3C0 + node`, CAN FD, 48 bytes, node → controller)
//!
//! | Byte           | Field       | Type   | Meaning                                      |
//! |----------------|-------------|--------|----------------------------------------------|
//! | 0              | Seq         | u8     | sequence number of the node's packed stream  |
//! | 1              | AxisMask    | u8     | bit *i* set: axis *i* present; bits 6–7 reserved |
//! | 2              | AppliedSeq  | u8     | Seq of the packed command in effect          |
//! | 3              | reserved    |        | 0                                            |
//! | 4 + i (i<6)    | Status_i    | u8     | [`AxisStatus`] of axis *i* (0 if absent)     |
//! | 10–11          | reserved    |        | 0                                            |
//! | 12 + 4i (i<6)  | Position_i  | i32 LE | position of axis *i*, 1 pm/LSB (0 if absent) |
//! | 36–47          | reserved    |        | 0                                            |
//!
//! # PACKED_COMMANDS (`0x440 + node`, CAN FD, 32 bytes, controller → node)
//!
//! | Byte          | Field     | Type   | Meaning                                       |
//! |---------------|-----------|--------|-----------------------------------------------|
//! | 0             | Seq       | u8     | sequence number of the node's packed stream   |
//! | 1             | AxisMask  | u8     | bit *i* set: axis *i* present; bits 6–7 reserved |
//! | 2–3           | reserved  |        | 0                                             |
//! | 4 + 4i (i<6)  | Voltage_i | i32 LE | setpoint of axis *i*, 1 µV/LSB, ±500 V (0 if absent) |
//! | 28–31         | reserved  |        | 0                                             |
//!
//! # Enabling and stopping the axes: CiA 402 and NMT, no message of flexstage's own
//!
//! An axis is enabled, disabled, quick-stopped and fault-reset by its controlword
//! (`0x6040 + 0x800·a`, by SDO or in its RPDO); the outcome shows in its statusword. The
//! controller stops a run with NMT enter pre-operational to its node: every axis
//! quick-stops (its outputs ramp to rest) in the same instant.
//!
//! # SDO_REQUEST (`0x600 + node`) and SDO_RESPONSE (`0x580 + node`), 8 bytes
//!
//! CiA 301 SDO: the controller (or any CANopen tool) reads and writes the node's object
//! dictionary ([`crate::dictionary`]; its EDS is `flexstage.eds`). The frame layout, the
//! expedited and segmented transfers and the abort codes are in [`crate::sdo`]; the
//! configuration parameters and the objects that hold them in [`Parameter`]'s module
//! (`config.rs`).
//!
//! # HEARTBEAT (`0x700 + node`, 1 byte, every node and the controller; CiA 301 §7.2.8.3.2)
//!
//! | Byte | Field | Type | Meaning                                                 |
//! |------|-------|------|---------------------------------------------------------|
//! | 0    | State | u8   | 0x00 boot, 0x04 stopped, 0x05 operational, 0x7F pre-operational; others reserved |
//!
//! CiA 301's states only. A fault is an EMCY with the error register, and the faulted axes'
//! CiA 402 state (statusword); a communication error (command watchdog, the controller's
//! heartbeat lost) also changes the NMT state as the node's error behaviour `0x1029:01`
//! says (default: to pre-operational). Which axes are enabled is each axis's statusword.
//!
//! # Source layout
//!
//! One file per message family holds its types, their encoding and decoding, and their
//! tests: `nmt.rs` (NMT, HEARTBEAT), `sync.rs` (SYNC), `emergency.rs` (EMCY, fault codes,
//! error register), `readings.rs` (AXIS_READING, PACKED_READINGS), `commands.rs`
//! (AXIS_COMMAND, PACKED_COMMANDS), `sdo.rs` (SDO_REQUEST,
//! SDO_RESPONSE) and `config.rs` (the configuration parameters and their objects). `wire.rs` holds the field rules they share. This file holds
//! [`Message`] and dispatches on the CAN id.

mod commands;
mod config;
mod emergency;
mod nmt;
mod readings;
mod sdo;
mod sync;
mod wire;

pub use commands::{AxisCommand, PackedCommands};
pub use config::Parameter;
pub use emergency::{Emergency, ErrorRegister, FaultCode};
pub use nmt::{Heartbeat, Nmt, NmtCommand, NodeState};
pub use readings::{AxisReading, AxisSample, AxisStatus, PackedReadings, Statusword};
pub use sdo::SdoFrame;
pub use sync::Sync;
pub use wire::{POSITION_LSB_M, RATE_LSB_V_PER_S, VOLTAGE_LIMIT_V, VOLTAGE_LSB_V};

use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, CanId, Classified, MessageKind, NodeId};
use wire::{payload, require_node};

/// Identifies one sequence-numbered stream, for [`crate::SequenceTracker`] bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StreamId {
    /// The message kind.
    pub kind: MessageKind,
    /// The node.
    pub node: NodeId,
    /// The axis, for per-axis streams.
    pub axis: Option<AxisIndex>,
}

/// Any protocol message.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Message {
    /// NMT node control.
    Nmt(Nmt),
    /// SYNC: no data, or a 1-byte counter (CiA 301).
    Sync(Sync),
    /// Fault / emergency.
    Emergency(Emergency),
    /// Per-axis reading.
    AxisReading(AxisReading),
    /// Per-axis command.
    AxisCommand(AxisCommand),
    /// CAN FD packed readings.
    PackedReadings(PackedReadings),
    /// CAN FD packed commands.
    PackedCommands(PackedCommands),
    /// SDO request (client → server).
    SdoRequest(SdoFrame),
    /// SDO response (server → client).
    SdoResponse(SdoFrame),
    /// Heartbeat.
    Heartbeat(Heartbeat),
}

macro_rules! impl_from {
    ($($t:ident),*) => {$(
        impl From<$t> for Message {
            fn from(m: $t) -> Self {
                Message::$t(m)
            }
        }
    )*};
}
impl_from!(
    Nmt,
    Sync,
    Emergency,
    AxisReading,
    AxisCommand,
    PackedReadings,
    PackedCommands,
    Heartbeat
);

impl Message {
    /// The message kind.
    pub const fn kind(&self) -> MessageKind {
        match self {
            Message::Nmt(_) => MessageKind::Nmt,
            Message::Sync(_) => MessageKind::Sync,
            Message::Emergency(_) => MessageKind::Emergency,
            Message::AxisReading(_) => MessageKind::AxisReading,
            Message::AxisCommand(_) => MessageKind::AxisCommand,
            Message::PackedReadings(_) => MessageKind::PackedReadings,
            Message::PackedCommands(_) => MessageKind::PackedCommands,
            Message::SdoRequest(_) => MessageKind::SdoRequest,
            Message::SdoResponse(_) => MessageKind::SdoResponse,
            Message::Heartbeat(_) => MessageKind::Heartbeat,
        }
    }

    /// The node the CAN id names; `None` for NMT and SYNC.
    pub const fn node(&self) -> Option<NodeId> {
        Some(match self {
            Message::Nmt(_) | Message::Sync(_) => return None,
            Message::Emergency(m) => m.node,
            Message::AxisReading(m) => m.node,
            Message::AxisCommand(m) => m.node,
            Message::PackedReadings(m) => m.node,
            Message::PackedCommands(m) => m.node,
            Message::SdoRequest(m) => m.node,
            Message::SdoResponse(m) => m.node,
            Message::Heartbeat(m) => m.node,
        })
    }

    /// The axis the CAN id names: that of a per-axis reading or command.
    pub const fn axis(&self) -> Option<AxisIndex> {
        match self {
            Message::AxisReading(m) => Some(m.axis),
            Message::AxisCommand(m) => Some(m.axis),
            _ => None,
        }
    }

    /// The CAN id this message is sent with. For a node above [`NodeId::MAX_STAGE`] the
    /// kinds of [`MessageKind::needs_stage_node`] name another node's id; [`Message::encode`]
    /// refuses them.
    pub const fn can_id(&self) -> CanId {
        let axis = match self.axis() {
            Some(a) => a,
            None => AxisIndex::FIRST,
        };
        match self.node() {
            Some(n) => self.kind().axis_can_id(n, axis),
            None => self.kind().can_id(NodeId::DEFAULT),
        }
    }

    /// The sequence-numbered stream this message belongs to, and its number: axis
    /// commands and readings (per node and axis), packed commands and readings (per
    /// node).
    pub const fn sequence(&self) -> Option<(StreamId, u8)> {
        let (node, axis, seq) = match self {
            Message::AxisReading(m) => (m.node, Some(m.axis), m.seq),
            Message::AxisCommand(m) => (m.node, Some(m.axis), m.seq),
            Message::PackedReadings(m) => (m.node, None, m.seq),
            Message::PackedCommands(m) => (m.node, None, m.seq),
            _ => return None,
        };
        Some((
            StreamId {
                kind: self.kind(),
                node,
                axis,
            },
            seq,
        ))
    }

    /// Encodes into a frame. CAN FD kinds give CAN FD frames with bit-rate switching.
    pub fn encode(&self) -> Result<Frame, Error> {
        if let Some(node) = self.node()
            && node.get() > NodeId::MAX_STAGE
            && self.kind().needs_stage_node()
        {
            return Err(Error::InvalidArgument {
                name: "node",
                reason: format!(
                    "{} of node {node} would take another node's CAN id: a stage node's id is 1 to {}",
                    self.kind(),
                    NodeId::MAX_STAGE
                ),
            });
        }
        let id = self.can_id();
        match self {
            Message::Nmt(m) => m.encode(id),
            Message::Sync(m) => m.encode(id),
            Message::Emergency(m) => m.encode(id),
            Message::AxisReading(m) => m.encode(id),
            Message::AxisCommand(m) => m.encode(id),
            Message::PackedReadings(m) => m.encode(id),
            Message::PackedCommands(m) => m.encode(id),
            Message::SdoRequest(m) => m.encode(id),
            Message::SdoResponse(m) => m.encode(id),
            Message::Heartbeat(m) => m.encode(id),
        }
    }

    /// Decodes a frame. Never panics; every malformed frame gives a typed [`Error`].
    ///
    /// The frame format (from the [`MessageKind`]) and the data length (that of the array
    /// the family's decoder takes) are checked here, then the family's decoder reads the
    /// fields.
    pub fn decode(frame: &Frame) -> Result<Message, Error> {
        let id = frame.id();
        let Some(Classified {
            kind,
            node: id_node,
            axis,
        }) = MessageKind::classify(id)
        else {
            return Err(Error::UnknownId { id });
        };
        // Every kind but NMT and SYNC is sent by or to one node, named by the CAN id; the
        // per-axis PDOs name the axis too.
        let node = || require_node(id_node, id);
        let axis = || axis.ok_or(Error::UnknownId { id });
        Ok(match kind {
            MessageKind::Nmt => Nmt::decode(payload(frame, kind)?)?.into(),
            MessageKind::Sync if !frame.is_fd() && frame.len() <= 1 => {
                Sync::decode(frame.data())?.into()
            }
            // Any other length, or CAN FD: the error of the 0-byte SYNC.
            MessageKind::Sync => payload::<0>(frame, kind).map(|_| Message::Sync(Sync::PLAIN))?,
            MessageKind::Emergency => Emergency::decode(node()?, payload(frame, kind)?)?.into(),
            MessageKind::AxisReading => {
                AxisReading::decode(node()?, axis()?, payload(frame, kind)?)?.into()
            }
            MessageKind::AxisCommand => {
                AxisCommand::decode(node()?, axis()?, payload(frame, kind)?)?.into()
            }
            MessageKind::PackedReadings => {
                PackedReadings::decode(node()?, payload(frame, kind)?)?.into()
            }
            MessageKind::PackedCommands => {
                PackedCommands::decode(node()?, payload(frame, kind)?)?.into()
            }
            MessageKind::SdoRequest => {
                Message::SdoRequest(SdoFrame::decode(node()?, payload(frame, kind)?))
            }
            MessageKind::SdoResponse => {
                Message::SdoResponse(SdoFrame::decode(node()?, payload(frame, kind)?))
            }
            MessageKind::Heartbeat => Heartbeat::decode(node()?, payload(frame, kind)?)?.into(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Byte-level expectations here are written out by hand from the layout tables in
    //! the module docs, not computed by the codec.
    use super::*;
    use crate::errors::ErrorKind;
    use crate::ids::CanId;

    fn frame(id: u16, data: &[u8]) -> Frame {
        Frame::new(CanId::standard(id).unwrap(), data).unwrap()
    }

    #[test]
    fn decode_errors_are_typed() {
        let k = |f: Frame| Message::decode(&f).unwrap_err().kind();
        assert_eq!(k(frame(0x100, &[])), ErrorKind::UnknownId);
        assert_eq!(k(frame(0x180, &[0; 8])), ErrorKind::UnknownId);
        assert_eq!(k(frame(0x181, &[0; 7])), ErrorKind::WrongLength);
        // Statusword bit 15 is reserved.
        assert_eq!(
            k(frame(0x181, &[0, 0x80, 0, 0, 0, 0, 0, 0])),
            ErrorKind::Reserved
        );
        // 500.000001 V = 500_000_001 µV = 0x1DCD6501.
        assert_eq!(
            k(frame(0x201, &[0x01, 0x65, 0xCD, 0x1D, 0, 0x0F, 0])),
            ErrorKind::OutOfRange
        );
        assert_eq!(k(frame(0x201, &[0; 6])), ErrorKind::WrongLength);
        // A heartbeat state CiA 301 does not name (flexstage's former 8 = fault among them),
        // and the former 4-byte heartbeat.
        assert_eq!(k(frame(0x701, &[0x06])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x701, &[0x08])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x701, &[0x05, 0, 0, 0])), ErrorKind::WrongLength);
        // 0x540 + node was flexstage's CONTROL; it is node 65's RPDO4 id, no stage node's.
        assert_eq!(k(frame(0x541, &[3, 7, 1])), ErrorKind::UnknownId);
        // SDO frames are 8 bytes; their contents are the SDO layer's (crate::sdo).
        assert_eq!(
            k(frame(0x601, &[0x40, 0, 0x10, 0, 0, 0, 0])),
            ErrorKind::WrongLength
        );
        assert_eq!(
            k(frame(0x581, &[0x60, 0, 0x10, 0, 0])),
            ErrorKind::WrongLength
        );
        assert_eq!(
            k(frame(0x081, &[0, 0, 0, 6, 0, 0, 0, 0])),
            ErrorKind::Reserved
        );
        // A stage node's frames are refused on encode for a node above 63.
        let m = Message::AxisReading(AxisReading {
            node: NodeId::new(64).unwrap(),
            axis: AxisIndex::FIRST,
            seq: 0,
            statusword: Statusword::default(),
            applied_seq: 0,
            position_m: 0.0,
        });
        let e = m.encode().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
        assert!(
            e.to_string().contains("a stage node's id is 1 to 63"),
            "{e}"
        );
        assert_eq!(k(frame(0x000, &[0x03, 0])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x000, &[0x01, 0x80])), ErrorKind::OutOfRange);
        // Packed commands in a classical frame, and axis data outside the mask.
        assert_eq!(k(frame(0x441, &[0; 8])), ErrorKind::WrongFrameFormat);
        let id = CanId::standard(0x441).unwrap();
        let mut d = [0u8; 32];
        d[1] = 0x01;
        d[8] = 1;
        assert_eq!(k(Frame::new_fd(id, &d, true).unwrap()), ErrorKind::Reserved);
        // A classical message in an FD frame.
        let id = CanId::standard(0x181).unwrap();
        assert_eq!(
            k(Frame::new_fd(id, &[0; 8], true).unwrap()),
            ErrorKind::WrongFrameFormat
        );
    }
}
