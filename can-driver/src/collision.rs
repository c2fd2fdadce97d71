//! CAN-id collisions: the ids a peer owns on the bus ([`OwnedIds`]), and what it does when a
//! frame arrives on one of them ([`CollisionPolicy`]).
//!
//! On CAN each id has one sender. A peer that receives a frame on an id it owns has seen
//! another sender on it: an intruder, or a second node configured with the same node id.
//! The transports here never hand a peer its own frames (SocketCAN's `CAN_RAW_RECV_OWN_MSGS`
//! is off, [`SocketCanConfig::recv_own_msgs`](crate::SocketCanConfig::recv_own_msgs)
//! defaults to `false`, and the in-process bus does the same), so every frame received on an
//! owned id is another sender's. CiA 301 names the event: EMCY `0x8150` "CAN-ID collision".

use std::fmt;
use std::str::FromStr;

use crate::ids::{AxisIndex, CanId, MessageKind, NodeId, STANDARD_ID_MASK};

/// The largest standard id, as the set's index type.
const MAX_RAW: u16 = STANDARD_ID_MASK as u16;

/// What a peer does on a frame received on one of its own ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CollisionPolicy {
    /// Count it and report it (the node by EMCY `0x8150`, the controller in its counters and
    /// log), and go on.
    Alarm,
    /// While the stage moves, stop it safely and name the collision as the cause; otherwise
    /// as [`CollisionPolicy::Alarm`]. The default.
    #[default]
    SafeStop,
}

impl CollisionPolicy {
    /// The name the configuration files and the command line use.
    pub const fn name(self) -> &'static str {
        match self {
            CollisionPolicy::Alarm => "alarm",
            CollisionPolicy::SafeStop => "stop",
        }
    }
}

impl fmt::Display for CollisionPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CollisionPolicy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "alarm" => Ok(CollisionPolicy::Alarm),
            "stop" => Ok(CollisionPolicy::SafeStop),
            other => Err(format!(
                "unknown ID-collision policy `{other}`: expected `alarm` or `stop`"
            )),
        }
    }
}

/// A set of standard (11-bit) CAN ids: those a peer owns. Extended ids are never owned.
#[derive(Clone, PartialEq, Eq)]
pub struct OwnedIds {
    /// Bit `id` set: the id is owned (2048 bits).
    bits: [u64; 32],
}

impl OwnedIds {
    /// No id.
    pub const fn none() -> Self {
        Self { bits: [0; 32] }
    }

    /// Adds the standard id `raw` (`raw` ≤ `0x7FF`; a larger value is ignored).
    pub fn insert(&mut self, raw: u16) {
        if raw <= MAX_RAW {
            self.bits[usize::from(raw / 64)] |= 1 << (raw % 64);
        }
    }

    /// Whether `id` is owned.
    pub fn contains(&self, id: CanId) -> bool {
        if id.is_extended() {
            return false;
        }
        let raw = id.raw();
        raw <= STANDARD_ID_MASK && self.bits[(raw / 64) as usize] & (1 << (raw % 64)) != 0
    }

    /// The owned ids, ascending.
    pub fn iter(&self) -> impl Iterator<Item = u16> + '_ {
        (0..=MAX_RAW).filter(|&raw| self.bits[usize::from(raw / 64)] & (1 << (raw % 64)) != 0)
    }

    /// What a controller (the CANopen master, node id 127) owns when it drives `node`'s
    /// `axes` axes: NMT, SYNC, its own heartbeat, `node`'s SDO request channel, and every
    /// command channel of `node` (each axis's default RPDO and the packed commands, in both
    /// layouts: a frame on either is applied by the node, whichever the controller uses).
    pub fn controller(node: NodeId, axes: usize) -> Self {
        let mut ids = Self::none();
        for kind in [MessageKind::Nmt, MessageKind::Sync] {
            ids.insert_kind(kind, node, AxisIndex::FIRST);
        }
        ids.insert_kind(MessageKind::Heartbeat, NodeId::CONTROLLER, AxisIndex::FIRST);
        for kind in [MessageKind::SdoRequest, MessageKind::PackedCommands] {
            ids.insert_kind(kind, node, AxisIndex::FIRST);
        }
        for axis in AxisIndex::all().take(axes) {
            ids.insert_kind(MessageKind::AxisCommand, node, axis);
        }
        ids
    }

    /// What a stage node `node` owns besides its TPDOs: its EMCY, SDO response and heartbeat
    /// channels and its packed readings. The caller adds the COB-ID of each TPDO in force.
    pub fn stage_node(node: NodeId) -> Self {
        let mut ids = Self::none();
        for kind in [
            MessageKind::Emergency,
            MessageKind::SdoResponse,
            MessageKind::Heartbeat,
            MessageKind::PackedReadings,
        ] {
            ids.insert_kind(kind, node, AxisIndex::FIRST);
        }
        ids
    }

    fn insert_kind(&mut self, kind: MessageKind, node: NodeId, axis: AxisIndex) {
        self.insert(kind.axis_can_id(node, axis).raw() as u16);
    }
}

/// `"0x201 (AXIS_COMMAND of node 1, axis 0)"`: a CAN id and what the protocol's default
/// connection set makes of it (`"0x7A3"` alone where it names nothing, `"0x00000201"` for an
/// extended id).
pub fn id_named(id: CanId) -> String {
    let Some(c) = MessageKind::classify(id) else {
        return format!("0x{id}");
    };
    let mut what = c.kind.name().to_string();
    if let Some(node) = c.node {
        what.push_str(&format!(" of node {node}"));
    }
    if let Some(axis) = c.axis {
        what.push_str(&format!(", axis {}", axis.get()));
    }
    format!("0x{id} ({what})")
}

impl Default for OwnedIds {
    fn default() -> Self {
        Self::none()
    }
}

impl fmt::Debug for OwnedIds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list()
            .entries(self.iter().map(|raw| format!("0x{raw:03X}")))
            .finish()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn id(raw: u16) -> CanId {
        CanId::standard(raw).unwrap()
    }

    /// The ids written out by hand from CiA 301's pre-defined connection set and the
    /// multi-axis PDO bases (`ids.rs`): node 1, three axes.
    #[test]
    fn a_controller_owns_nmt_sync_its_heartbeat_and_the_nodes_command_channels() {
        let ids = OwnedIds::controller(NodeId::new(1).unwrap(), 3);
        let want: Vec<u16> = vec![0x000, 0x080, 0x201, 0x301, 0x401, 0x441, 0x601, 0x77F];
        assert_eq!(ids.iter().collect::<Vec<_>>(), want);
        for raw in [0x181, 0x501, 0x581, 0x701, 0x081, 0x202] {
            assert!(!ids.contains(id(raw)), "0x{raw:03X}");
        }
        assert!(!ids.contains(CanId::extended(0x201).unwrap()));
    }

    #[test]
    fn a_stage_node_owns_its_emcy_sdo_response_heartbeat_and_packed_readings() {
        let mut ids = OwnedIds::stage_node(NodeId::new(5).unwrap());
        ids.insert(0x185);
        let want: Vec<u16> = vec![0x085, 0x185, 0x3C5, 0x585, 0x705];
        assert_eq!(ids.iter().collect::<Vec<_>>(), want);
        assert!(!ids.contains(id(0x605)));
    }

    #[test]
    fn the_set_keeps_both_ends_and_ignores_what_is_not_a_standard_id() {
        let mut ids = OwnedIds::none();
        ids.insert(0x000);
        ids.insert(0x7FF);
        ids.insert(0x800);
        assert_eq!(ids.iter().collect::<Vec<_>>(), vec![0x000, 0x7FF]);
        assert!(ids.contains(id(0x7FF)) && ids.contains(id(0)));
        assert!(!ids.contains(id(0x7FE)) && !ids.contains(id(1)));
        assert_eq!(format!("{ids:?}"), "[\"0x000\", \"0x7FF\"]");
    }

    #[test]
    fn an_id_is_named_by_the_message_it_carries() {
        assert_eq!(
            id_named(id(0x201)),
            "0x201 (AXIS_COMMAND of node 1, axis 0)"
        );
        assert_eq!(id_named(id(0x000)), "0x000 (NMT)");
        assert_eq!(id_named(id(0x77F)), "0x77F (HEARTBEAT of node 127)");
        assert_eq!(id_named(id(0x7A3)), "0x7A3");
    }

    #[test]
    fn the_policy_reads_its_two_names_and_refuses_another() {
        assert_eq!("alarm".parse(), Ok(CollisionPolicy::Alarm));
        assert_eq!("stop".parse(), Ok(CollisionPolicy::SafeStop));
        assert_eq!(CollisionPolicy::default(), CollisionPolicy::SafeStop);
        let err = "halt".parse::<CollisionPolicy>().unwrap_err();
        assert!(
            err.contains("`halt`") && err.contains("`alarm` or `stop`"),
            "{err}"
        );
        assert_eq!(CollisionPolicy::Alarm.to_string(), "alarm");
    }
}
