//! SYNC (`0x080`): the controller's start of a control cycle, with its cycle counter
//! (flexstage's 4 bytes), or CiA 301's SYNC without a counter or with its 1-byte counter,
//! which a node takes from any CANopen master. Byte layouts in the [module docs](super).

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

/// CiA 301's SYNC (§7.2.5): no data, or one byte of counter 1 ..= 240 (the synchronous
/// counter overflow value `0x1019` at most), as a third-party master sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CiaSync {
    /// The counter, when the SYNC carries one.
    pub counter: Option<u8>,
}

impl CiaSync {
    /// The largest counter CiA 301 allows (`0x1019` ≤ 240).
    pub const COUNTER_MAX: u8 = 240;

    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        match self.counter {
            None => Frame::new(id, &[]),
            Some(c) => Frame::new(id, &[Self::check(c)?]),
        }
    }

    /// The SYNC of `data`, 0 or 1 byte long (the dispatch sends no other length here).
    pub(super) fn decode(data: &[u8]) -> Result<Self, Error> {
        Ok(Self {
            counter: match data {
                [c] => Some(Self::check(*c)?),
                _ => None,
            },
        })
    }

    fn check(counter: u8) -> Result<u8, Error> {
        if (1..=Self::COUNTER_MAX).contains(&counter) {
            Ok(counter)
        } else {
            Err(Error::RawOutOfRange {
                field: "SyncCounter",
                raw: i64::from(counter),
                min: 1,
                max: i64::from(Self::COUNTER_MAX),
            })
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::errors::ErrorKind;
    use crate::protocol::Message;

    #[test]
    fn sync_bytes() {
        let s = Message::Sync(Sync { cycle: 0x01020304 });
        assert_eq!(s.encode().unwrap().to_string(), "080#04030201");
    }

    /// CiA 301 §7.2.5.3: a SYNC of 0 bytes, or of 1 byte counter 1 ..= 240; any other length
    /// but flexstage's 4 is refused.
    #[test]
    fn cia_301_syncs_decode_and_others_are_refused() {
        let f = |d: &[u8]| Frame::new(CanId::standard(0x080).unwrap(), d).unwrap();
        let m = |d: &[u8]| Message::decode(&f(d));
        assert_eq!(m(&[]).unwrap(), Message::CiaSync(CiaSync { counter: None }));
        assert_eq!(
            m(&[240]).unwrap(),
            Message::CiaSync(CiaSync { counter: Some(240) })
        );
        assert_eq!(m(&[0]).unwrap_err().kind(), ErrorKind::OutOfRange);
        assert_eq!(m(&[241]).unwrap_err().kind(), ErrorKind::OutOfRange);
        assert_eq!(m(&[1, 2]).unwrap_err().kind(), ErrorKind::WrongLength);
        let back = Message::CiaSync(CiaSync { counter: Some(7) });
        assert_eq!(back.encode().unwrap().to_string(), "080#07");
        let none = Message::CiaSync(CiaSync { counter: None });
        assert_eq!(none.encode().unwrap().to_string(), "080#");
    }
}
