//! SYNC (`0x080`): the controller's start of a control cycle, with its cycle counter.
//! Byte layout in the [module docs](super).

use super::wire::le_u32;
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::CanId;

/// SYNC (`0x080`): starts a control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sync {
    /// Cycle counter, +1 per SYNC, wraps at 2³².
    pub cycle: u32,
}

impl Sync {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        Frame::new(id, &self.cycle.to_le_bytes())
    }

    pub(super) fn decode(d: &[u8; 4]) -> Self {
        Self {
            cycle: le_u32(d, 0),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::protocol::Message;

    #[test]
    fn sync_bytes() {
        let s = Message::Sync(Sync { cycle: 0x01020304 });
        assert_eq!(s.encode().unwrap().to_string(), "080#04030201");
    }
}
