//! Identifiers: CAN ids, node ids, axis indices and the CAN-ID allocation.
//!
//! # CAN-ID allocation
//!
//! The allocation follows the CANopen predefined connection set (CiA 301): every
//! node-specific COB-ID is `function base + node id`, so the low seven bits of an id are
//! the node id and one mask filter (`id & 0x07F == node`) selects a node's traffic. All
//! protocol ids are 11-bit (standard) ids; an extended (29-bit) frame is never part of
//! the protocol and decodes to [`ErrorKind::UnknownId`](crate::ErrorKind::UnknownId).
//!
//! | COB-ID            | Message                        | Direction          | Frame       | Length |
//! |-------------------|--------------------------------|--------------------|-------------|--------|
//! | `0x000`           | NMT node control               | controller → nodes | classical   | 2      |
//! | `0x080`           | SYNC with cycle counter        | controller → nodes | classical   | 4      |
//! | `0x080 + node`    | EMCY fault / emergency         | node → controller  | classical   | 8      |
//! | `0x180 + node`    | TPDO1 axis sensor reading      | node → controller  | classical   | 8      |
//! | `0x200 + node`    | RPDO1 axis voltage command     | controller → node  | classical   | 6      |
//! | `0x280 + node`    | TPDO2 packed readings (all axes) | node → controller | CAN FD     | 48     |
//! | `0x300 + node`    | RPDO2 packed commands (all axes) | controller → node | CAN FD     | 32     |
//! | `0x400 + node`    | RPDO3 enable / disable / safe-stop request | controller → node | classical | 3 |
//! | `0x580 + node`    | SDO response (CiA 301)         | node → controller  | classical   | 8      |
//! | `0x600 + node`    | SDO request (CiA 301)          | controller → node  | classical   | 8      |
//! | `0x700 + node`    | heartbeat / node state         | both               | classical   | 4      |
//!
//! Node ids are `1..=127` ([`NodeId`]); the published DBC file describes node 1
//! ([`NodeId::DEFAULT`]). The controller's own heartbeat uses its own node id (by
//! convention [`NodeId::CONTROLLER`], 127).

use core::fmt;

/// Bit mask of an 11-bit (standard) CAN id.
pub const STANDARD_ID_MASK: u32 = 0x7FF;
/// Bit mask of a 29-bit (extended) CAN id.
pub const EXTENDED_ID_MASK: u32 = 0x1FFF_FFFF;

/// A CAN identifier: an 11-bit standard id or a 29-bit extended id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanId {
    raw: u32,
    extended: bool,
}

impl CanId {
    /// A standard (11-bit) id; `None` when `raw > 0x7FF`.
    pub const fn standard(raw: u16) -> Option<Self> {
        if raw as u32 <= STANDARD_ID_MASK {
            Some(Self {
                raw: raw as u32,
                extended: false,
            })
        } else {
            None
        }
    }

    /// An extended (29-bit) id; `None` when `raw > 0x1FFF_FFFF`.
    pub const fn extended(raw: u32) -> Option<Self> {
        if raw <= EXTENDED_ID_MASK {
            Some(Self {
                raw,
                extended: true,
            })
        } else {
            None
        }
    }

    /// The numeric id, without any format flag.
    pub const fn raw(self) -> u32 {
        self.raw
    }

    /// Whether this is a 29-bit extended id.
    pub const fn is_extended(self) -> bool {
        self.extended
    }
}

impl fmt::Display for CanId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.extended {
            write!(f, "{:08X}", self.raw)
        } else {
            write!(f, "{:03X}", self.raw)
        }
    }
}

/// A CANopen-style node id, `1..=127`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// Smallest valid node id.
    pub const MIN: u8 = 1;
    /// Largest valid node id.
    pub const MAX: u8 = 127;
    /// The node id the published DBC file describes.
    pub const DEFAULT: NodeId = NodeId(1);
    /// The node id the controller uses for its own heartbeat, by convention.
    pub const CONTROLLER: NodeId = NodeId(127);

    /// A node id; `None` unless `1 <= raw <= 127`.
    pub const fn new(raw: u8) -> Option<Self> {
        if raw >= Self::MIN && raw <= Self::MAX {
            Some(Self(raw))
        } else {
            None
        }
    }

    /// The numeric node id.
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Maximum number of axes one stage node drives.
pub const MAX_AXES: usize = 6;

/// Index of an axis on a node, `0..MAX_AXES` (`0..=5`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct AxisIndex(u8);

impl AxisIndex {
    /// An axis index; `None` unless `raw < MAX_AXES`.
    pub const fn new(raw: u8) -> Option<Self> {
        if (raw as usize) < MAX_AXES {
            Some(Self(raw))
        } else {
            None
        }
    }

    /// The numeric index.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// All axis indices, in order.
    pub fn all() -> impl Iterator<Item = AxisIndex> {
        (0..MAX_AXES as u8).map(AxisIndex)
    }
}

impl fmt::Display for AxisIndex {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A set of axes of one node: bit `i` is axis `i`. Bits 6 and 7 are reserved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct AxisMask(u8);

impl AxisMask {
    /// No axis.
    pub const NONE: AxisMask = AxisMask(0);
    /// All [`MAX_AXES`] axes.
    pub const ALL: AxisMask = AxisMask((1 << MAX_AXES) - 1);

    /// A mask from raw bits; `None` if a reserved bit (6 or 7) is set.
    pub const fn new(bits: u8) -> Option<Self> {
        if bits & !Self::ALL.0 == 0 {
            Some(Self(bits))
        } else {
            None
        }
    }

    /// The raw bits.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// The mask with only `axis`.
    pub const fn single(axis: AxisIndex) -> Self {
        Self(1 << axis.0)
    }

    /// Whether `axis` is in the set.
    pub const fn contains(self, axis: AxisIndex) -> bool {
        self.0 & (1 << axis.0) != 0
    }

    /// The set with `axis` added.
    pub const fn with(self, axis: AxisIndex) -> Self {
        Self(self.0 | (1 << axis.0))
    }

    /// The axes in the set, in ascending order.
    pub fn iter(self) -> impl Iterator<Item = AxisIndex> {
        AxisIndex::all().filter(move |a| self.contains(*a))
    }
}

impl fmt::Display for AxisMask {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0 == 0 {
            return f.write_str("none");
        }
        let mut first = true;
        for a in self.iter() {
            if !first {
                f.write_str(",")?;
            }
            write!(f, "{a}")?;
            first = false;
        }
        Ok(())
    }
}

/// The function part of a COB-ID (the id with the node id removed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum MessageKind {
    /// NMT node control, id `0x000`.
    Nmt,
    /// SYNC, id `0x080`.
    Sync,
    /// Fault / emergency, id `0x080 + node`.
    Emergency,
    /// Per-axis sensor reading, id `0x180 + node`.
    AxisReading,
    /// Per-axis voltage command, id `0x200 + node`.
    AxisCommand,
    /// CAN FD packed readings of all axes, id `0x280 + node`.
    PackedReadings,
    /// CAN FD packed commands of all axes, id `0x300 + node`.
    PackedCommands,
    /// Enable / disable / safe-stop / fault-reset request, id `0x400 + node`.
    Control,
    /// SDO response (server → client, CiA 301), id `0x580 + node`.
    SdoResponse,
    /// SDO request (client → server, CiA 301), id `0x600 + node`.
    SdoRequest,
    /// Heartbeat / node state, id `0x700 + node`.
    Heartbeat,
}

impl MessageKind {
    /// Every message kind.
    pub const ALL: [MessageKind; 11] = [
        MessageKind::Nmt,
        MessageKind::Sync,
        MessageKind::Emergency,
        MessageKind::AxisReading,
        MessageKind::AxisCommand,
        MessageKind::PackedReadings,
        MessageKind::PackedCommands,
        MessageKind::Control,
        MessageKind::SdoResponse,
        MessageKind::SdoRequest,
        MessageKind::Heartbeat,
    ];

    /// The function base of the COB-ID. For node-specific kinds the id is `base + node`.
    pub const fn base(self) -> u16 {
        match self {
            MessageKind::Nmt => 0x000,
            MessageKind::Sync => 0x080,
            MessageKind::Emergency => 0x080,
            MessageKind::AxisReading => 0x180,
            MessageKind::AxisCommand => 0x200,
            MessageKind::PackedReadings => 0x280,
            MessageKind::PackedCommands => 0x300,
            MessageKind::Control => 0x400,
            MessageKind::SdoResponse => 0x580,
            MessageKind::SdoRequest => 0x600,
            MessageKind::Heartbeat => 0x700,
        }
    }

    /// Whether the id carries a node id (`base + node`); NMT and SYNC are broadcast.
    pub const fn is_per_node(self) -> bool {
        !matches!(self, MessageKind::Nmt | MessageKind::Sync)
    }

    /// Whether this kind travels in a CAN FD frame (the packed layouts).
    pub const fn is_fd(self) -> bool {
        matches!(
            self,
            MessageKind::PackedReadings | MessageKind::PackedCommands
        )
    }

    /// The data length in bytes of this kind's frame.
    pub const fn data_len(self) -> usize {
        match self {
            MessageKind::Nmt => 2,
            MessageKind::Sync => 4,
            MessageKind::Emergency => 8,
            MessageKind::AxisReading => 8,
            MessageKind::AxisCommand => 6,
            MessageKind::PackedReadings => 48,
            MessageKind::PackedCommands => 32,
            MessageKind::Control => 3,
            MessageKind::SdoResponse => 8,
            MessageKind::SdoRequest => 8,
            MessageKind::Heartbeat => 4,
        }
    }

    /// The message name as in the DBC file.
    pub const fn name(self) -> &'static str {
        match self {
            MessageKind::Nmt => "NMT",
            MessageKind::Sync => "SYNC",
            MessageKind::Emergency => "EMCY",
            MessageKind::AxisReading => "AXIS_READING",
            MessageKind::AxisCommand => "AXIS_COMMAND",
            MessageKind::PackedReadings => "PACKED_READINGS",
            MessageKind::PackedCommands => "PACKED_COMMANDS",
            MessageKind::Control => "CONTROL",
            MessageKind::SdoResponse => "SDO_RESPONSE",
            MessageKind::SdoRequest => "SDO_REQUEST",
            MessageKind::Heartbeat => "HEARTBEAT",
        }
    }

    /// The CAN id of this kind for `node` (ignored for NMT and SYNC).
    pub const fn can_id(self, node: NodeId) -> CanId {
        let raw = if self.is_per_node() {
            self.base() + node.get() as u16
        } else {
            self.base()
        };
        CanId {
            raw: raw as u32,
            extended: false,
        }
    }

    /// Splits a CAN id into its message kind and node id (`None` for broadcast kinds).
    ///
    /// Returns `None` for ids that the protocol does not use, including every
    /// extended id.
    pub const fn classify(id: CanId) -> Option<(MessageKind, Option<NodeId>)> {
        if id.extended {
            return None;
        }
        let raw = id.raw as u16;
        if raw == 0x000 {
            return Some((MessageKind::Nmt, None));
        }
        if raw == 0x080 {
            return Some((MessageKind::Sync, None));
        }
        let base = raw & 0x780;
        let node = match NodeId::new((raw & 0x07F) as u8) {
            Some(n) => n,
            None => return None,
        };
        let kind = match base {
            0x080 => MessageKind::Emergency,
            0x180 => MessageKind::AxisReading,
            0x200 => MessageKind::AxisCommand,
            0x280 => MessageKind::PackedReadings,
            0x300 => MessageKind::PackedCommands,
            0x400 => MessageKind::Control,
            0x580 => MessageKind::SdoResponse,
            0x600 => MessageKind::SdoRequest,
            0x700 => MessageKind::Heartbeat,
            _ => return None,
        };
        Some((kind, Some(node)))
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn node_id_range() {
        assert!(NodeId::new(0).is_none());
        assert_eq!(NodeId::new(1).map(NodeId::get), Some(1));
        assert_eq!(NodeId::new(127).map(NodeId::get), Some(127));
        assert!(NodeId::new(128).is_none());
    }

    #[test]
    fn can_id_ranges() {
        assert!(CanId::standard(0x7FF).is_some());
        assert!(CanId::standard(0x800).is_none());
        assert!(CanId::extended(0x1FFF_FFFF).is_some());
        assert!(CanId::extended(0x2000_0000).is_none());
    }

    #[test]
    fn cob_ids_of_node_5_match_the_table() {
        let n = NodeId::new(5).unwrap();
        let got: Vec<u32> = MessageKind::ALL.iter().map(|k| k.can_id(n).raw()).collect();
        assert_eq!(
            got,
            vec![
                0x000, 0x080, 0x085, 0x185, 0x205, 0x285, 0x305, 0x405, 0x585, 0x605, 0x705
            ]
        );
    }

    #[test]
    fn classify_inverts_can_id_for_every_node() {
        for raw in NodeId::MIN..=NodeId::MAX {
            let n = NodeId::new(raw).unwrap();
            for k in MessageKind::ALL {
                let (kind, node) = MessageKind::classify(k.can_id(n)).unwrap();
                assert_eq!(kind, k);
                if k.is_per_node() {
                    assert_eq!(node, Some(n));
                } else {
                    assert_eq!(node, None);
                }
            }
        }
    }

    #[test]
    fn classify_rejects_unused_ids() {
        for raw in [
            0x001u16, 0x100, 0x17F, 0x480, 0x500, 0x57F, 0x680, 0x780, 0x7FF,
        ] {
            assert!(
                MessageKind::classify(CanId::standard(raw).unwrap()).is_none(),
                "{raw:#x}"
            );
        }
        assert!(MessageKind::classify(CanId::extended(0x181).unwrap()).is_none());
    }

    #[test]
    fn axis_mask_rejects_reserved_bits() {
        assert!(AxisMask::new(0x3F).is_some());
        assert!(AxisMask::new(0x40).is_none());
        assert!(AxisMask::new(0x80).is_none());
        let m = AxisMask::new(0b10_0101).unwrap();
        assert_eq!(m.iter().map(AxisIndex::get).collect::<Vec<_>>(), [0, 2, 5]);
        assert_eq!(m.to_string(), "0,2,5");
    }
}
