//! CONTROL (`0x540 + node`, node + 64's RPDO4 id): the controller's enable, disable, safe-stop and
//! fault-reset requests for a set of axes. Byte layout in the [module docs](super).

use super::wire::{byte_enum, decode_mask};
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisMask, CanId, NodeId};

byte_enum! {
    /// CONTROL requests.
    pub enum ControlRequest (field "Request") {
        /// 1: enable the output stage of the axes.
        Enable = 1 => "enable",
        /// 2: disable the output stage (output to rest voltage immediately).
        Disable = 2 => "disable",
        /// 3: safe stop: ramp to the rest voltage at the configured ramp rate, then hold.
        SafeStop = 3 => "safe-stop",
        /// 4: clear latched faults of the axes.
        FaultReset = 4 => "fault-reset",
    }
}

/// Enable / disable / safe-stop / fault-reset request (`0x540 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Control {
    /// The node.
    pub node: NodeId,
    /// The request.
    pub request: ControlRequest,
    /// The axes addressed.
    pub axes: AxisMask,
    /// Caller's token.
    pub token: u8,
}

impl Control {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        Frame::new(id, &[self.request as u8, self.axes.bits(), self.token])
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 3]) -> Result<Self, Error> {
        Ok(Self {
            node,
            request: ControlRequest::decode(d[0])?,
            axes: decode_mask("AxisMask", d[1])?,
            token: d[2],
        })
    }
}
