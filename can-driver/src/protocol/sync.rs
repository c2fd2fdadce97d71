//! SYNC (`0x080`): the start of a control cycle, as CiA 301 §7.2.5 has it: no data, or one
//! byte of counter. Byte layout in the [module docs](super).

use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::CanId;

/// SYNC (`0x080`): starts a control cycle. No data (what flexstage's controller sends: the
/// synchronous counter overflow value `0x1019` is 0, the default of every CiA 301
/// consumer), or one byte of counter 1 ..= 240, as a master with `0x1019` > 1 sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sync {
    /// The counter, when the SYNC carries one.
    pub counter: Option<u8>,
}

impl Sync {
    /// The largest counter CiA 301 allows (`0x1019` ≤ 240).
    pub const COUNTER_MAX: u8 = crate::dictionary::communication::SYNC_COUNTER_MAX;

    /// The SYNC without counter.
    pub const PLAIN: Self = Self { counter: None };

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

    /// CiA 301 §7.2.5.3: a SYNC of 0 bytes, or of 1 byte counter 1 ..= 240; any other length
    /// is refused (flexstage's former 4-byte SYNC among them).
    #[test]
    fn cia_301_syncs_decode_and_others_are_refused() {
        let f = |d: &[u8]| Frame::new(CanId::standard(0x080).unwrap(), d).unwrap();
        let m = |d: &[u8]| Message::decode(&f(d));
        assert_eq!(m(&[]).unwrap(), Message::Sync(Sync { counter: None }));
        assert_eq!(
            m(&[240]).unwrap(),
            Message::Sync(Sync { counter: Some(240) })
        );
        assert_eq!(m(&[0]).unwrap_err().kind(), ErrorKind::OutOfRange);
        assert_eq!(m(&[241]).unwrap_err().kind(), ErrorKind::OutOfRange);
        assert_eq!(m(&[1, 2]).unwrap_err().kind(), ErrorKind::WrongLength);
        assert_eq!(m(&[4, 3, 2, 1]).unwrap_err().kind(), ErrorKind::WrongLength);
        let back = Message::Sync(Sync { counter: Some(7) });
        assert_eq!(back.encode().unwrap().to_string(), "080#07");
        assert_eq!(
            Message::Sync(Sync::PLAIN).encode().unwrap().to_string(),
            "080#"
        );
        let bad = Message::Sync(Sync { counter: Some(0) });
        assert_eq!(bad.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
    }
}
