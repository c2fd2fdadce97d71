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
//! | `0x080`           | SYNC (CiA 301, no counter)     | controller → nodes | classical   | 0 (or 1: a counter) |
//! | `0x080 + node`    | EMCY fault / emergency         | node → controller  | classical   | 8      |
//! | `0x180`, `0x280`, `0x380`, `0x480` `+ node` | TPDO1–4: AXIS_READING of axes 0–3 | node → controller | classical | 8 |
//! | `0x1C0`, `0x2C0` `+ node` | TPDO5–6: AXIS_READING of axes 4 and 5 | node → controller | classical | 8 |
//! | `0x200`, `0x300`, `0x400`, `0x500` `+ node` | RPDO1–4: AXIS_COMMAND of axes 0–3 | controller → node | classical | 7 |
//! | `0x240`, `0x340` `+ node` | RPDO5–6: AXIS_COMMAND of axes 4 and 5 | controller → node | classical | 7 |
//! | `0x3C0 + node`    | packed readings (all axes)     | node → controller  | CAN FD      | 48     |
//! | `0x440 + node`    | packed commands (all axes)     | controller → node  | CAN FD      | 32     |
//! | `0x580 + node`    | SDO response (CiA 301)         | node → controller  | classical   | 8      |
//! | `0x600 + node`    | SDO request (CiA 301)          | controller → node  | classical   | 8      |
//! | `0x700 + node`    | heartbeat / node state         | both               | classical   | 1      |
//!
//! Axis *a*'s reading and command are its CiA 402 TPDO and RPDO (the default mappings of
//! [`crate::dictionary`]). CiA 301's pre-defined connection set gives a node four PDOs of
//! each direction; the fifth and sixth, and the packed CAN FD frames, use the pre-defined
//! ids of node `node + 64`. A **stage node's id is therefore 1–63**
//! ([`NodeId::MAX_STAGE`]): in each PDO range (`0x180–0x57F`) an id whose low seven bits
//! are 1–63 is the PDO of that node, one whose low bits are 65–127 is the node-minus-64
//! frame of the table (in the TPDO4 and RPDO4 ranges, `0x4C1–0x4FF` and `0x541–0x57F`, it
//! is unused), and low bits 64 are no stage node's.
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
    /// The largest id of a stage node: its fifth and sixth PDOs and packed frames use the ids
    /// of node `id + 64` (see the [module docs](self)).
    pub const MAX_STAGE: u8 = 63;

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
    /// Axis 0.
    pub const FIRST: AxisIndex = AxisIndex(0);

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

/// The function part of a COB-ID (the id with the node id, and for per-axis kinds the axis,
/// removed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum MessageKind {
    /// NMT node control, id `0x000`.
    Nmt,
    /// SYNC, id `0x080`.
    Sync,
    /// Fault / emergency, id `0x080 + node`.
    Emergency,
    /// Per-axis sensor reading, axis *a*'s TPDO *a+1* ([`MessageKind::axis_base`]).
    AxisReading,
    /// Per-axis voltage command, axis *a*'s RPDO *a+1* ([`MessageKind::axis_base`]).
    AxisCommand,
    /// CAN FD packed readings of all axes, id `0x3C0 + node`.
    PackedReadings,
    /// CAN FD packed commands of all axes, id `0x440 + node`.
    PackedCommands,
    /// SDO response (server → client, CiA 301), id `0x580 + node`.
    SdoResponse,
    /// SDO request (client → server, CiA 301), id `0x600 + node`.
    SdoRequest,
    /// Heartbeat / node state, id `0x700 + node`.
    Heartbeat,
}

/// The TPDO COB-ID bases of axes 0–5 (TPDO1–6, without the node id).
const READING_BASES: [u16; MAX_AXES] = [0x180, 0x280, 0x380, 0x480, 0x1C0, 0x2C0];
/// The RPDO COB-ID bases of axes 0–5 (RPDO1–6, without the node id).
const COMMAND_BASES: [u16; MAX_AXES] = [0x200, 0x300, 0x400, 0x500, 0x240, 0x340];

/// What a CAN id names: its kind, node and axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Classified {
    /// The message kind.
    pub kind: MessageKind,
    /// The node; `None` for NMT and SYNC.
    pub node: Option<NodeId>,
    /// The axis, for the per-axis PDOs.
    pub axis: Option<AxisIndex>,
}

impl MessageKind {
    /// Every message kind.
    pub const ALL: [MessageKind; 10] = [
        MessageKind::Nmt,
        MessageKind::Sync,
        MessageKind::Emergency,
        MessageKind::AxisReading,
        MessageKind::AxisCommand,
        MessageKind::PackedReadings,
        MessageKind::PackedCommands,
        MessageKind::SdoResponse,
        MessageKind::SdoRequest,
        MessageKind::Heartbeat,
    ];

    /// The function base of the COB-ID. For node-specific kinds the id is `base + node`;
    /// for the per-axis kinds this is axis 0's ([`MessageKind::axis_base`]).
    pub const fn base(self) -> u16 {
        match self {
            MessageKind::Nmt => 0x000,
            MessageKind::Sync => 0x080,
            MessageKind::Emergency => 0x080,
            MessageKind::AxisReading => READING_BASES[0],
            MessageKind::AxisCommand => COMMAND_BASES[0],
            MessageKind::PackedReadings => 0x3C0,
            MessageKind::PackedCommands => 0x440,
            MessageKind::SdoResponse => 0x580,
            MessageKind::SdoRequest => 0x600,
            MessageKind::Heartbeat => 0x700,
        }
    }

    /// The function base of `axis`'s frame of this kind: the TPDO (readings) or RPDO
    /// (commands) of number `axis + 1`; [`MessageKind::base`] for the other kinds.
    pub const fn axis_base(self, axis: AxisIndex) -> u16 {
        match self {
            MessageKind::AxisReading => READING_BASES[axis.0 as usize],
            MessageKind::AxisCommand => COMMAND_BASES[axis.0 as usize],
            _ => self.base(),
        }
    }

    /// Whether the id carries a node id (`base + node`); NMT and SYNC are broadcast.
    pub const fn is_per_node(self) -> bool {
        !matches!(self, MessageKind::Nmt | MessageKind::Sync)
    }

    /// Whether the id carries an axis too: the per-axis PDOs.
    pub const fn is_per_axis(self) -> bool {
        matches!(self, MessageKind::AxisReading | MessageKind::AxisCommand)
    }

    /// Whether this kind is a stage node's PDO or packed frame: for a node above
    /// [`NodeId::MAX_STAGE`] its id would be unused or another node's (see the
    /// [module docs](self)).
    pub const fn needs_stage_node(self) -> bool {
        matches!(
            self,
            MessageKind::AxisReading
                | MessageKind::AxisCommand
                | MessageKind::PackedReadings
                | MessageKind::PackedCommands
        )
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
            MessageKind::Sync => 0,
            MessageKind::Emergency => 8,
            MessageKind::AxisReading => 8,
            MessageKind::AxisCommand => 7,
            MessageKind::PackedReadings => 48,
            MessageKind::PackedCommands => 32,
            MessageKind::SdoResponse => 8,
            MessageKind::SdoRequest => 8,
            MessageKind::Heartbeat => 1,
        }
    }

    /// The message name as in the DBC file (the per-axis kinds' DBC messages add `_A` and
    /// the axis: `AXIS_READING_A0`).
    pub const fn name(self) -> &'static str {
        match self {
            MessageKind::Nmt => "NMT",
            MessageKind::Sync => "SYNC",
            MessageKind::Emergency => "EMCY",
            MessageKind::AxisReading => "AXIS_READING",
            MessageKind::AxisCommand => "AXIS_COMMAND",
            MessageKind::PackedReadings => "PACKED_READINGS",
            MessageKind::PackedCommands => "PACKED_COMMANDS",
            MessageKind::SdoResponse => "SDO_RESPONSE",
            MessageKind::SdoRequest => "SDO_REQUEST",
            MessageKind::Heartbeat => "HEARTBEAT",
        }
    }

    /// The CAN id of this kind for `node` (ignored for NMT and SYNC); axis 0's for the
    /// per-axis kinds.
    pub const fn can_id(self, node: NodeId) -> CanId {
        self.axis_can_id(node, AxisIndex(0))
    }

    /// The CAN id of `axis`'s frame of this kind for `node` (both ignored where the kind
    /// has none). For a node above [`NodeId::MAX_STAGE`] the kinds of
    /// [`MessageKind::needs_stage_node`] give another node's id: check that first.
    pub const fn axis_can_id(self, node: NodeId, axis: AxisIndex) -> CanId {
        let raw = if self.is_per_node() {
            self.axis_base(axis) + node.get() as u16
        } else {
            self.base()
        };
        CanId {
            raw: raw as u32,
            extended: false,
        }
    }

    /// Splits a CAN id into its message kind, node id (`None` for broadcast kinds) and axis
    /// (the per-axis PDOs).
    ///
    /// Returns `None` for ids that the protocol does not use, including every
    /// extended id.
    pub const fn classify(id: CanId) -> Option<Classified> {
        if id.extended {
            return None;
        }
        let raw = id.raw as u16;
        if raw == 0x000 {
            return Some(Classified {
                kind: MessageKind::Nmt,
                node: None,
                axis: None,
            });
        }
        if raw == 0x080 {
            return Some(Classified {
                kind: MessageKind::Sync,
                node: None,
                axis: None,
            });
        }
        let region = raw & 0x780;
        let low = (raw & 0x07F) as u8;
        // In the eight PDO ranges, low 65–127 is node low − 64's second frame, and 64 is no
        // stage node's: node 0, no node (module docs).
        let in_pdo_range = region >= 0x180 && region <= 0x500;
        let upper = in_pdo_range && low >= 64;
        let Some(node) = NodeId::new(if upper { low - 64 } else { low }) else {
            return None;
        };
        let (kind, axis) = match (region, upper) {
            (0x080, _) => (MessageKind::Emergency, None),
            (0x180, false) => (MessageKind::AxisReading, Some(0)),
            (0x280, false) => (MessageKind::AxisReading, Some(1)),
            (0x380, false) => (MessageKind::AxisReading, Some(2)),
            (0x480, false) => (MessageKind::AxisReading, Some(3)),
            (0x180, true) => (MessageKind::AxisReading, Some(4)),
            (0x280, true) => (MessageKind::AxisReading, Some(5)),
            (0x380, true) => (MessageKind::PackedReadings, None),
            (0x200, false) => (MessageKind::AxisCommand, Some(0)),
            (0x300, false) => (MessageKind::AxisCommand, Some(1)),
            (0x400, false) => (MessageKind::AxisCommand, Some(2)),
            (0x500, false) => (MessageKind::AxisCommand, Some(3)),
            (0x200, true) => (MessageKind::AxisCommand, Some(4)),
            (0x300, true) => (MessageKind::AxisCommand, Some(5)),
            (0x400, true) => (MessageKind::PackedCommands, None),
            (0x580, _) => (MessageKind::SdoResponse, None),
            (0x600, _) => (MessageKind::SdoRequest, None),
            (0x700, _) => (MessageKind::Heartbeat, None),
            _ => return None,
        };
        Some(Classified {
            kind,
            node: Some(node),
            axis: match axis {
                Some(a) => Some(AxisIndex(a)),
                None => None,
            },
        })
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
                0x000, 0x080, 0x085, 0x185, 0x205, 0x3C5, 0x445, 0x585, 0x605, 0x705
            ]
        );
        let axes = |kind: MessageKind| -> Vec<u32> {
            AxisIndex::all()
                .map(|a| kind.axis_can_id(n, a).raw())
                .collect()
        };
        // CiA 301 Table 72: TPDO1–4 0x185, 0x285, 0x385, 0x485; RPDO1–4 0x205 ... 0x505;
        // the fifth and sixth are node 69's TPDO1–2 and RPDO1–2.
        assert_eq!(
            axes(MessageKind::AxisReading),
            [0x185, 0x285, 0x385, 0x485, 0x1C5, 0x2C5]
        );
        assert_eq!(
            axes(MessageKind::AxisCommand),
            [0x205, 0x305, 0x405, 0x505, 0x245, 0x345]
        );
    }

    #[test]
    fn classify_inverts_can_id_for_every_node_and_axis() {
        for raw in NodeId::MIN..=NodeId::MAX {
            let n = NodeId::new(raw).unwrap();
            for k in MessageKind::ALL {
                for a in AxisIndex::all() {
                    if raw > NodeId::MAX_STAGE && k.needs_stage_node() {
                        continue;
                    }
                    let c = MessageKind::classify(k.axis_can_id(n, a)).unwrap();
                    assert_eq!(c.kind, k, "{n} {a}");
                    assert_eq!(c.node, k.is_per_node().then_some(n));
                    assert_eq!(c.axis, k.is_per_axis().then_some(a));
                }
            }
        }
    }

    #[test]
    fn ids_of_nodes_above_64_in_the_pdo_ranges_are_node_minus_64s() {
        let c = |raw: u16| MessageKind::classify(CanId::standard(raw).unwrap()).unwrap();
        // 0x1C1 is node 1's axis 4, not node 65's TPDO1; node 64 has no PDOs.
        assert!(MessageKind::classify(CanId::standard(0x1C0).unwrap()).is_none());
        assert!(MessageKind::classify(CanId::standard(0x540).unwrap()).is_none());
        // Nor is the RPDO4 id of a node above 64 any stage node's (it was CONTROL's).
        assert!(MessageKind::classify(CanId::standard(0x541).unwrap()).is_none());
        assert!(MessageKind::classify(CanId::standard(0x57F).unwrap()).is_none());
        assert_eq!(c(0x1C1).node, NodeId::new(1));
        assert_eq!(c(0x1C1).axis, AxisIndex::new(4));
        assert_eq!(c(0x3FF).kind, MessageKind::PackedReadings);
        assert_eq!(c(0x3FF).node, NodeId::new(63));
        // EMCY, SDO and heartbeat ids are every node's own.
        assert_eq!(c(0x0C1).node, NodeId::new(65));
        assert_eq!(c(0x77F).node, NodeId::new(127));
    }

    #[test]
    fn classify_rejects_unused_ids() {
        for raw in [
            0x001u16, 0x100, 0x17F, 0x180, 0x480, 0x4C1, 0x4FF, 0x500, 0x680, 0x780, 0x7FF,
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
        // Bit i is axis i; adding an axis already in the set keeps it.
        let a3 = AxisIndex::new(3).unwrap();
        assert_eq!(AxisMask::single(a3).bits(), 0b1000);
        assert_eq!(AxisMask::single(a3).with(a3).bits(), 0b1000);
        assert_eq!(m.with(a3).bits(), 0b10_1101);
    }
}
