//! SDO_REQUEST (`0x600 + node`, client → server) and SDO_RESPONSE (`0x580 + node`, server →
//! client): CiA 301 SDO frames, always 8 bytes, carried here whole. Their byte layout, the
//! transfers and the abort codes are in [`crate::sdo`], which encodes and decodes the bytes.

use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{CanId, NodeId};
use crate::sdo::FRAME_LEN;

/// One SDO frame of a node's SDO channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SdoFrame {
    /// The SDO server's node (the CAN id names it in both directions).
    pub node: NodeId,
    /// The 8 bytes ([`crate::sdo::SdoRequest`] / [`crate::sdo::SdoResponse`] decode them).
    pub data: [u8; FRAME_LEN],
}

impl SdoFrame {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        Frame::new(id, &self.data)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; FRAME_LEN]) -> Self {
        Self { node, data: *d }
    }
}
