//! The values of a [`Dictionary`], as the SDO server reads and writes them.
//!
//! [`ObjectStore`] holds one value per entry, starting from the defaults (the node id
//! resolved). A master reaches it through [`ObjectAccess`] (the SDO server); the node itself
//! sets what it produces (statusword, position, error register) with the `set_*` methods,
//! which bypass the access rules but keep the type's range.
//!
//! # What a write is refused with (CiA 301 Table 22)
//!
//! | Case | Abort code |
//! |------|------------|
//! | no object at the index / no such sub-index | `0x06020000` / `0x06090011` |
//! | a `const` or read-only entry | `0x06010002` |
//! | more / fewer bytes than the type | `0x06070012` / `0x06070013` |
//! | above / below the entry's limits (or the type's) | `0x06090031` / `0x06090032` |
//! | a value outside an entry's allowed set (modes, option codes), a NaN or infinite REAL64, a reserved bit set in a COB-ID or the heartbeat consumer, `0x1003:00` written other than 0 | `0x06090030` |
//! | a PDO parameter written while the node is operational | `0x08000022` |
//! | a PDO mapping changed while its PDO is valid, or while sub 0 is not 0 | `0x06010000` |
//! | a mapping word naming an entry that does not exist or cannot go into that PDO | `0x06040041` |
//! | sub 0 of a mapping enabling more than 64 bits | `0x06040042` |
//! | a PDO COB-ID changed while the PDO stays valid | `0x06090030` |
//! | a transmission type the node does not run (only synchronous, 0 ..= 240) | `0x06090030` |

use crate::sdo::{AbortCode, ObjectAccess, ObjectAddress};

use super::{Access, DataType, Dictionary, Entry, PdoMapping, Value};

/// Bit 31 of a PDO COB-ID: the PDO is not valid.
const PDO_INVALID: u32 = 0x8000_0000;
/// Bit 29 of a PDO COB-ID: a 29-bit id, which this node does not take. (Bit 30, "no RTR
/// allowed", may be either: the node answers no RTR.)
const PDO_EXTENDED_ID: u32 = 0x2000_0000;
/// The pre-defined error field (CiA 301 §7.5.2.5).
const ERROR_FIELD: u16 = 0x1003;
/// The most bits a classical CAN PDO carries.
const PDO_MAX_BITS: u32 = 64;

/// The values an axis's CiA 402 entry may take where they are fewer than its range.
fn allowed_values(index: u16) -> Option<&'static [i64]> {
    if !(0x6000..0x9000).contains(&index) {
        return None;
    }
    match 0x6000 + (index - 0x6000) % super::AXIS_OFFSET {
        // Modes of operation: none, or the cyclic voltage mode (CSP is not run yet).
        0x6060 => Some(&[0, -1]),
        // Quick stop option codes the drive state machine implements.
        0x605A => Some(&[0, 1, 2, 5, 6]),
        // Fault reaction: the quick stop ramp.
        0x605E => Some(&[2]),
        _ => None,
    }
}

/// A stored value.
#[derive(Debug, Clone, PartialEq)]
enum Stored {
    Integer(i64),
    Real(f64),
    Text(Vec<u8>),
}

/// The current values of a node's object dictionary.
#[derive(Debug, Clone)]
pub struct ObjectStore {
    dictionary: Dictionary,
    /// One value per entry, in the order of `dictionary.objects()` and their entries.
    values: Vec<Vec<Stored>>,
    operational: bool,
}

impl ObjectStore {
    /// The store of `dictionary` with every default, for node `node_id`; pre-operational.
    pub fn new(dictionary: Dictionary, node_id: u8) -> Self {
        let values = dictionary
            .objects()
            .iter()
            .map(|o| {
                o.entries
                    .iter()
                    .map(|e| match e.default.resolve(node_id) {
                        Value::Integer(i) => Stored::Integer(i),
                        Value::Real(r) => Stored::Real(r),
                        Value::Text(t) => Stored::Text(t.into_bytes()),
                        Value::NodeIdPlus(_) => unreachable!("resolved above"),
                    })
                    .collect()
            })
            .collect();
        Self {
            dictionary,
            values,
            operational: false,
        }
    }

    /// The dictionary.
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// Tells the store the node's NMT state: PDO parameters are written only when not
    /// operational (pre-operational or stopped).
    pub fn set_operational(&mut self, operational: bool) {
        self.operational = operational;
    }

    fn position(&self, addr: ObjectAddress) -> Result<(usize, usize), AbortCode> {
        let objects = self.dictionary.objects();
        let o = objects
            .binary_search_by_key(&addr.index, |o| o.index)
            .map_err(|_| AbortCode::NO_OBJECT)?;
        let e = objects[o]
            .entries
            .iter()
            .position(|e| e.sub == addr.sub)
            .ok_or(AbortCode::NO_SUBINDEX)?;
        Ok((o, e))
    }

    fn entry_at(&self, (o, e): (usize, usize)) -> &Entry {
        &self.dictionary.objects()[o].entries[e]
    }

    /// The integer value at `index:sub`; `None` if there is no such integer entry.
    pub fn integer(&self, index: u16, sub: u8) -> Option<i64> {
        let (o, e) = self.position(ObjectAddress::new(index, sub)).ok()?;
        match self.values[o][e] {
            Stored::Integer(i) => Some(i),
            _ => None,
        }
    }

    /// The REAL64 value at `index:sub`; `None` if there is no such REAL64 entry.
    pub fn real(&self, index: u16, sub: u8) -> Option<f64> {
        let (o, e) = self.position(ObjectAddress::new(index, sub)).ok()?;
        match self.values[o][e] {
            Stored::Real(r) => Some(r),
            _ => None,
        }
    }

    /// The node sets an integer it produces (no access rules; the type's range holds).
    pub fn set_integer(&mut self, index: u16, sub: u8, value: i64) -> Result<(), AbortCode> {
        let at = self.position(ObjectAddress::new(index, sub))?;
        let (lo, hi) = self
            .entry_at(at)
            .data_type
            .integer_range()
            .ok_or(AbortCode::LENGTH_MISMATCH)?;
        if value > hi {
            return Err(AbortCode::VALUE_TOO_HIGH);
        }
        if value < lo {
            return Err(AbortCode::VALUE_TOO_LOW);
        }
        self.values[at.0][at.1] = Stored::Integer(value);
        Ok(())
    }

    /// The node records an emergency in the pre-defined error field (`0x1003`, CiA 301
    /// §7.5.2.5): `word` (the error code in bits 0–15, manufacturer information in bits
    /// 16–31) at sub 1, the older errors one sub-index down, the oldest beyond the field's
    /// depth dropped; sub 0 counts the errors held. A dictionary without `0x1003` records
    /// nothing.
    pub fn record_error(&mut self, word: u32) {
        let Ok((o, _)) = self.position(ObjectAddress::new(ERROR_FIELD, 0)) else {
            return;
        };
        // The entries are sub 0 (the count), then subs 1 ..= depth in order.
        let field = &mut self.values[o];
        let depth = field.len() - 1;
        let held = match field[0] {
            Stored::Integer(n) => usize::try_from(n).unwrap_or(0),
            _ => 0,
        };
        field[1..].rotate_right(1);
        field[1] = Stored::Integer(i64::from(word));
        field[0] = Stored::Integer((held + 1).min(depth) as i64);
    }

    /// The default mapping words of PDO mapping object `index` now in force (sub 1 ..= sub 0).
    pub fn mapping(&self, index: u16) -> Vec<u32> {
        let count = self.integer(index, 0).unwrap_or(0);
        (1..=count)
            .filter_map(|sub| self.integer(index, sub as u8))
            .map(|w| w as u32)
            .collect()
    }

    /// Decodes the bytes of a write into a value of the entry's type, with the length codes.
    fn decode(entry: &Entry, data: &[u8]) -> Result<Stored, AbortCode> {
        let Some(bits) = entry.data_type.bits() else {
            return Ok(Stored::Text(data.to_vec()));
        };
        let len = usize::from(bits / 8);
        if data.len() > len {
            return Err(AbortCode::LENGTH_TOO_HIGH);
        }
        if data.len() < len {
            return Err(AbortCode::LENGTH_TOO_LOW);
        }
        let mut raw = [0u8; 8];
        raw[..len].copy_from_slice(data);
        let unsigned = u64::from_le_bytes(raw);
        Ok(match entry.data_type {
            DataType::Real64 => {
                let r = f64::from_bits(unsigned);
                if !r.is_finite() {
                    return Err(AbortCode::INVALID_VALUE);
                }
                Stored::Real(r)
            }
            DataType::Integer8 => Stored::Integer(i64::from(data[0] as i8)),
            DataType::Integer16 => {
                Stored::Integer(i64::from(i16::from_le_bytes([data[0], data[1]])))
            }
            DataType::Integer32 => Stored::Integer(i64::from(i32::from_le_bytes([
                data[0], data[1], data[2], data[3],
            ]))),
            _ => Stored::Integer(unsigned as i64),
        })
    }

    /// The limits and allowed sets of an entry.
    fn check_value(addr: ObjectAddress, entry: &Entry, value: &Stored) -> Result<(), AbortCode> {
        let Stored::Integer(v) = *value else {
            return Ok(());
        };
        let (type_lo, type_hi) = entry
            .data_type
            .integer_range()
            .unwrap_or((i64::MIN, i64::MAX));
        if v > entry.high.unwrap_or(type_hi) {
            return Err(AbortCode::VALUE_TOO_HIGH);
        }
        if v < entry.low.unwrap_or(type_lo) {
            return Err(AbortCode::VALUE_TOO_LOW);
        }
        if allowed_values(addr.index).is_some_and(|allowed| !allowed.contains(&v)) {
            return Err(AbortCode::INVALID_VALUE);
        }
        let reserved = match addr.index {
            // COB-ID SYNC: bit 30 would make this node the SYNC producer; COB-ID EMCY: bit 30
            // reserved. Bit 29, a 29-bit id, in both.
            0x1005 | 0x1014 => 0x6000_0000u32,
            // Consumer heartbeat: bits 24–31 reserved.
            0x1016 => 0xFF00_0000,
            _ => 0,
        };
        if (v as u32) & reserved != 0 {
            return Err(AbortCode::INVALID_VALUE);
        }
        Ok(())
    }

    /// The PDO rules of CiA 301 §7.3.3 for a write of `value` to `addr`.
    fn check_pdo(&self, addr: ObjectAddress, value: i64) -> Result<(), AbortCode> {
        let (index, sub) = (addr.index, addr.sub);
        let communication = matches!(index, 0x1400..=0x15FF | 0x1800..=0x19FF);
        let mapping = matches!(index, 0x1600..=0x17FF | 0x1A00..=0x1BFF);
        if !communication && !mapping {
            return Ok(());
        }
        if self.operational {
            return Err(AbortCode::CANNOT_STORE_DEVICE_STATE);
        }
        // The communication parameter of this PDO (0x1600 → 0x1400, 0x1A00 → 0x1800).
        let comm_index = if mapping { index - 0x200 } else { index };
        let valid = self
            .integer(comm_index, 1)
            .is_some_and(|cob| cob as u32 & PDO_INVALID == 0);
        if communication {
            return match sub {
                1 => {
                    let new = value as u32;
                    let old = self.integer(index, 1).unwrap_or(0) as u32;
                    if new & PDO_EXTENDED_ID != 0 || (valid && new & PDO_INVALID == 0 && new != old)
                    {
                        Err(AbortCode::INVALID_VALUE)
                    } else {
                        Ok(())
                    }
                }
                2 if value > 240 => Err(AbortCode::INVALID_VALUE),
                _ => Ok(()),
            };
        }
        if valid {
            return Err(AbortCode::UNSUPPORTED_ACCESS);
        }
        let transmit = index >= 0x1A00;
        if sub == 0 {
            let mut bits = 0u32;
            for s in 1..=value {
                let word = self.integer(index, s as u8).unwrap_or(0) as u32;
                self.check_mapped(word, transmit)?;
                bits += word & 0xFF;
            }
            if bits > PDO_MAX_BITS {
                return Err(AbortCode::PDO_LENGTH_EXCEEDED);
            }
            return Ok(());
        }
        if self.integer(index, 0).unwrap_or(0) != 0 {
            return Err(AbortCode::UNSUPPORTED_ACCESS);
        }
        self.check_mapped(value as u32, transmit)
    }

    /// A mapping word names a mappable entry of its size, in this PDO's direction.
    fn check_mapped(&self, word: u32, transmit: bool) -> Result<(), AbortCode> {
        let (index, sub, bits) = ((word >> 16) as u16, (word >> 8) as u8, word & 0xFF);
        let entry = self
            .dictionary
            .entry(index, sub)
            .ok_or(AbortCode::NOT_MAPPABLE)?;
        let direction = if transmit {
            PdoMapping::Transmit
        } else {
            PdoMapping::Receive
        };
        if entry.pdo != direction || entry.data_type.bits().map(u32::from) != Some(bits) {
            return Err(AbortCode::NOT_MAPPABLE);
        }
        Ok(())
    }
}

impl ObjectAccess for ObjectStore {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        let at = self.position(addr)?;
        let entry = self.entry_at(at);
        Ok(match &self.values[at.0][at.1] {
            Stored::Text(t) => t.clone(),
            Stored::Real(r) => r.to_le_bytes().to_vec(),
            Stored::Integer(i) => {
                let len = usize::from(entry.data_type.bits().unwrap_or(64) / 8);
                i.to_le_bytes()[..len].to_vec()
            }
        })
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        let at = self.position(addr)?;
        let entry = self.entry_at(at);
        if entry.access != Access::ReadWrite {
            return Err(AbortCode::READ_ONLY);
        }
        let value = Self::decode(entry, data)?;
        if addr.index == ERROR_FIELD && value != Stored::Integer(0) {
            return Err(AbortCode::INVALID_VALUE);
        }
        Self::check_value(addr, entry, &value)?;
        if let Stored::Integer(v) = value {
            self.check_pdo(addr, v)?;
        }
        if addr.index == ERROR_FIELD {
            // Writing 0 to sub 0 clears the history (CiA 301 §7.5.2.5).
            for v in self.values[at.0].iter_mut() {
                *v = Stored::Integer(0);
            }
            return Ok(());
        }
        self.values[at.0][at.1] = value;
        Ok(())
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        let at = self.position(addr)?;
        let entry = self.entry_at(at);
        if entry.access != Access::ReadWrite {
            return Err(AbortCode::READ_ONLY);
        }
        Ok(entry.data_type.bits().map(|b| usize::from(b / 8)))
    }
}
