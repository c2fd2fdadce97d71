//! The CAN frame this crate's codec and transports exchange.
//!
//! [`Frame`] is independent of `socketcan`'s types, so code above the transport
//! layer does not depend on SocketCAN. It holds an 11-bit or 29-bit id, up to 8
//! data bytes (classical CAN) or up to 64 (CAN FD), and for CAN FD the
//! bit-rate-switch flag. Remote (RTR) and error frames are not [`Frame`]s: the
//! transports report them as separate events.
//!
//! CAN FD data lengths are restricted to the lengths a DLC can express:
//! 0–8, 12, 16, 20, 24, 32, 48 and 64 bytes. A frame of any other length is
//! refused rather than padded, so both transports carry byte-identical frames.

use core::fmt;

use crate::errors::Error;
use crate::ids::CanId;

/// Largest data length of a classical CAN frame, in bytes.
pub const CLASSICAL_MAX_LEN: usize = 8;
/// Largest data length of a CAN FD frame, in bytes.
pub const FD_MAX_LEN: usize = 64;

/// Whether `len` bytes is a length a CAN FD DLC can express.
pub const fn is_valid_fd_len(len: usize) -> bool {
    matches!(len, 0..=8 | 12 | 16 | 20 | 24 | 32 | 48 | 64)
}

/// The smallest valid CAN FD length `>= len`; `None` above 64.
pub const fn fd_len_for(len: usize) -> Option<usize> {
    match len {
        0..=8 => Some(len),
        9..=12 => Some(12),
        13..=16 => Some(16),
        17..=20 => Some(20),
        21..=24 => Some(24),
        25..=32 => Some(32),
        33..=48 => Some(48),
        49..=64 => Some(64),
        _ => None,
    }
}

/// A CAN data frame: classical (≤ 8 bytes) or CAN FD (≤ 64 bytes).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    id: CanId,
    len: u8,
    fd: bool,
    brs: bool,
    data: [u8; FD_MAX_LEN],
}

impl Frame {
    /// A classical CAN data frame; fails if `data` is longer than 8 bytes.
    pub fn new(id: CanId, data: &[u8]) -> Result<Self, Error> {
        if data.len() > CLASSICAL_MAX_LEN {
            return Err(Error::InvalidFrame {
                reason: "a classical CAN frame carries at most 8 data bytes",
            });
        }
        Ok(Self::from_parts(id, data, false, false))
    }

    /// A CAN FD data frame with bit-rate switching on (`brs`); fails unless
    /// `data.len()` is a valid CAN FD length ([`is_valid_fd_len`]).
    pub fn new_fd(id: CanId, data: &[u8], brs: bool) -> Result<Self, Error> {
        if !is_valid_fd_len(data.len()) {
            return Err(Error::InvalidFrame {
                reason: "CAN FD data length must be 0-8, 12, 16, 20, 24, 32, 48 or 64 bytes",
            });
        }
        Ok(Self::from_parts(id, data, true, brs))
    }

    fn from_parts(id: CanId, data: &[u8], fd: bool, brs: bool) -> Self {
        let mut buf = [0u8; FD_MAX_LEN];
        buf[..data.len()].copy_from_slice(data);
        Self {
            id,
            // Lengths were checked against 64 by the callers.
            len: data.len() as u8,
            fd,
            brs,
            data: buf,
        }
    }

    /// The CAN id.
    pub const fn id(&self) -> CanId {
        self.id
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The data length in bytes.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the frame carries no data.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether this is a CAN FD frame.
    pub const fn is_fd(&self) -> bool {
        self.fd
    }

    /// Whether the CAN FD bit-rate-switch flag is set (always `false` for classical frames).
    pub const fn is_brs(&self) -> bool {
        self.brs
    }
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Frame({self})")
    }
}

/// The `candump -L` / `cansend` notation: `123#DEADBEEF`, `123##1DEADBEEF` for CAN FD
/// (the digit after `##` is the FD flags nibble, 1 = BRS).
impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}#", self.id)?;
        if self.fd {
            write!(f, "#{:X}", u8::from(self.brs))?;
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// A receive filter, with the semantics of a SocketCAN `can_filter`: a frame passes
/// when `frame_id & mask == id & mask`, and the id format (standard/extended) matches
/// when [`ReceiveFilter::match_format`] is set.
///
/// Both transports apply filters identically. A transport with an empty filter list
/// receives no data frames; the default is [`ReceiveFilter::accept_all`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ReceiveFilter {
    /// Id bits to compare.
    pub id: u32,
    /// Which bits of the id take part in the comparison.
    pub mask: u32,
    /// Whether standard/extended format must match `extended`.
    pub match_format: bool,
    /// The id format to match when `match_format` is set.
    pub extended: bool,
}

impl ReceiveFilter {
    /// Passes every data frame.
    pub const fn accept_all() -> Self {
        Self {
            id: 0,
            mask: 0,
            match_format: false,
            extended: false,
        }
    }

    /// Passes every standard-id frame of `node` (ids whose low 7 bits are the node id).
    pub const fn node(node: crate::ids::NodeId) -> Self {
        Self {
            id: node.get() as u32,
            mask: 0x07F,
            match_format: true,
            extended: false,
        }
    }

    /// Passes the broadcast messages NMT (`0x000`) and SYNC (`0x080`): standard ids
    /// whose low 7 bits are zero.
    pub const fn broadcast() -> Self {
        Self {
            id: 0,
            mask: 0x07F,
            match_format: true,
            extended: false,
        }
    }

    /// Passes exactly one standard or extended id.
    pub const fn exact(id: CanId) -> Self {
        Self {
            id: id.raw(),
            mask: if id.is_extended() {
                crate::ids::EXTENDED_ID_MASK
            } else {
                crate::ids::STANDARD_ID_MASK
            },
            match_format: true,
            extended: id.is_extended(),
        }
    }

    /// Whether a frame with `id` passes this filter.
    pub const fn matches(&self, id: CanId) -> bool {
        if self.match_format && self.extended != id.is_extended() {
            return false;
        }
        id.raw() & self.mask == self.id & self.mask
    }
}

/// The filters that pass the nodes' traffic and the broadcasts (NMT, SYNC). A stage node
/// (id 1–63) also has the ids of node id + 64: its fifth and sixth PDOs and packed frames
/// ([`crate::ids`]).
pub fn node_filters(nodes: &[crate::ids::NodeId]) -> Vec<ReceiveFilter> {
    use crate::ids::NodeId;
    let mut v = Vec::with_capacity(2 * nodes.len() + 1);
    v.push(ReceiveFilter::broadcast());
    for n in nodes {
        v.push(ReceiveFilter::node(*n));
        if n.get() <= NodeId::MAX_STAGE
            && let Some(upper) = NodeId::new(n.get() + 64)
        {
            v.push(ReceiveFilter::node(upper));
        }
    }
    v
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::ids::NodeId;

    fn sid(raw: u16) -> CanId {
        CanId::standard(raw).unwrap()
    }

    #[test]
    fn classical_frames_hold_at_most_8_bytes() {
        assert!(Frame::new(sid(1), &[0; 8]).is_ok());
        assert!(Frame::new(sid(1), &[0; 9]).is_err());
    }

    #[test]
    fn fd_frames_need_a_dlc_length() {
        for len in 0..=64 {
            let ok = Frame::new_fd(sid(1), &vec![0; len], true).is_ok();
            let expect = len <= 8 || [12, 16, 20, 24, 32, 48, 64].contains(&len);
            assert_eq!(ok, expect, "len {len}");
        }
        assert!(Frame::new_fd(sid(1), &[0; 65], true).is_err());
        assert_eq!(fd_len_for(26), Some(32));
        assert_eq!(fd_len_for(65), None);
    }

    #[test]
    fn display_is_candump_notation() {
        let f = Frame::new(sid(0x181), &[0xDE, 0xAD]).unwrap();
        assert_eq!(f.to_string(), "181#DEAD");
        let f = Frame::new_fd(CanId::extended(0x1234).unwrap(), &[1], true).unwrap();
        assert_eq!(f.to_string(), "00001234##101");
    }

    #[test]
    fn node_filter_passes_only_that_node_and_standard_ids() {
        let f = ReceiveFilter::node(NodeId::new(3).unwrap());
        assert!(f.matches(sid(0x183)));
        assert!(f.matches(sid(0x703)));
        assert!(!f.matches(sid(0x184)));
        assert!(!f.matches(CanId::extended(0x183).unwrap()));
        let b = ReceiveFilter::broadcast();
        assert!(b.matches(sid(0x000)));
        assert!(b.matches(sid(0x080)));
        assert!(!b.matches(sid(0x081)));
        let e = ReceiveFilter::exact(sid(0x205));
        assert!(e.matches(sid(0x205)));
        assert!(!e.matches(sid(0x206)));
    }

    #[test]
    fn a_stage_nodes_filters_pass_its_upper_ids_too() {
        let f = node_filters(&[NodeId::new(3).unwrap()]);
        let passes = |raw: u16| f.iter().any(|f| f.matches(sid(raw)));
        // TPDO5 0x1C3, RPDO5 0x243, packed readings 0x3C3; not node 4's or 68's.
        for raw in [0x000, 0x080, 0x183, 0x1C3, 0x243, 0x3C3, 0x703] {
            assert!(passes(raw), "{raw:#x}");
        }
        assert!(!passes(0x184) && !passes(0x1C4));
        // Node 100 is no stage node: only its own ids.
        let f = node_filters(&[NodeId::new(100).unwrap()]);
        assert_eq!(f.len(), 2);
    }
}
