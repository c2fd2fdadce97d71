//! PDO mapping: the mapping words and the layout of the mapped objects in the frame.
//!
//! # The mapping word (CiA 301 §7.4.8.2, Table 74; §7.5.2.36)
//!
//! | Bits  | Field                       |
//! |-------|-----------------------------|
//! | 31–16 | index of the mapped object  |
//! | 15–8  | sub-index                   |
//! | 7–0   | length, bits                |
//!
//! This engine maps **byte-aligned objects only**: a length of 8, 16, 24, ..., 64 bits. Any
//! other length (0, or not a multiple of 8) is refused ([`PdoError::UnalignedLength`]), and
//! so are the dummy entries of CiA 301 §7.4.8.3 unless the dictionary holds them (ours does
//! not). A classical CAN PDO carries at most 64 bits, so at most 8 objects.
//!
//! # Layout in the frame
//!
//! The objects follow one another in mapping order from byte 0, each its value's low
//! `bits / 8` bytes, little-endian (CiA 301 §7.4.8.2: LSB first). The default TPDO of
//! axis 0, statusword 16 + position actual value 32 + reading sequence 8 + applied command
//! sequence 8:
//!
//! | Byte | 0–1        | 2–5                    | 6                | 7                        |
//! |------|------------|------------------------|------------------|--------------------------|
//! | Data | `0x6041` LE | `0x6064` LE (i32, pm) | `0x2003` (u8)    | `0x2004` (u8)            |
//!
//! # Received length (CiA 301 §7.2.2.3, EMCY codes of Table 21)
//!
//! | Bytes received | What [`PdoMapping::unpack`] does |
//! |----------------|----------------------------------|
//! | fewer than mapped | nothing written: [`PdoError::TooShort`], EMCY `0x8210` "PDO not processed due to length error" |
//! | as many as mapped | every object written ([`Received::Exact`]) |
//! | more than mapped | the mapped bytes written, **the excess ignored** ([`Received::Excess`], whose [`Received::emcy`] is `0x8220` "PDO length exceeded", to report) |
//!
//! A write the access refuses stops the unpacking there ([`PdoError::WriteRefused`]); the
//! objects mapped before it stay written (the access has no transaction).

use crate::protocol::FaultCode;
use crate::sdo::{ObjectAccess, ObjectAddress};

use super::{PdoError, PdoId};

/// The most bits a classical CAN PDO carries (8 data bytes).
pub const MAX_PDO_BITS: u32 = 64;
/// The most objects a mapping of byte-aligned objects can hold in 64 bits.
pub const MAX_MAPPED_OBJECTS: u8 = 8;
/// EMCY error code of a received PDO shorter than its mapping (CiA 301 Table 21).
pub const EMCY_PDO_LENGTH: FaultCode = FaultCode::PDO_LENGTH;
/// EMCY error code of a received PDO longer than its mapping (CiA 301 Table 21).
pub const EMCY_PDO_LENGTH_EXCEEDED: FaultCode = FaultCode::PDO_LENGTH_EXCEEDED;

/// One mapped object: the decoded mapping word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MappedObject {
    /// Index of the object (word bits 31–16).
    pub index: u16,
    /// Sub-index (word bits 15–8).
    pub sub: u8,
    /// Length, bits (word bits 7–0): 8, 16, ..., 64.
    pub bits: u8,
}

impl MappedObject {
    /// The mapping word `word` of PDO `pdo`; refused unless its length is 8 to 64 bits, a
    /// multiple of 8.
    pub fn from_word(pdo: PdoId, word: u32) -> Result<Self, PdoError> {
        let object = Self {
            index: (word >> 16) as u16,
            sub: (word >> 8) as u8,
            bits: word as u8,
        };
        if object.bits == 0
            || !object.bits.is_multiple_of(8)
            || u32::from(object.bits) > MAX_PDO_BITS
        {
            return Err(PdoError::UnalignedLength {
                pdo,
                word,
                object: object.address(),
                bits: object.bits,
            });
        }
        Ok(object)
    }

    /// The mapping word: index in bits 31–16, sub-index in 15–8, length in 7–0.
    pub const fn word(self) -> u32 {
        (self.index as u32) << 16 | (self.sub as u32) << 8 | self.bits as u32
    }

    /// The object's address.
    pub const fn address(self) -> ObjectAddress {
        ObjectAddress::new(self.index, self.sub)
    }

    /// The mapped length, bytes.
    pub const fn len_bytes(self) -> usize {
        self.bits as usize / 8
    }
}

/// How a received PDO's length compared with its mapping, when it was processed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// Exactly the mapped bytes.
    Exact,
    /// More bytes than mapped: the mapped ones were written, the rest ignored.
    Excess {
        /// The bytes received.
        len: usize,
        /// The mapped length, bytes.
        mapped: usize,
    },
}

impl Received {
    /// The EMCY error code to report: `0x8220` for an excess, none for an exact length.
    pub const fn emcy(self) -> Option<FaultCode> {
        match self {
            Self::Exact => None,
            Self::Excess { .. } => Some(EMCY_PDO_LENGTH_EXCEEDED),
        }
    }
}

/// The objects one PDO carries, in frame order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PdoMapping {
    pdo: PdoId,
    objects: Vec<MappedObject>,
}

impl PdoMapping {
    /// The mapping of `pdo` from its words (subs 1 ..= sub 0 of `0x1600`/`0x1A00` + n);
    /// refused for a word of an unaligned length or a total above 64 bits.
    pub fn from_words(pdo: PdoId, words: &[u32]) -> Result<Self, PdoError> {
        if words.len() > usize::from(MAX_MAPPED_OBJECTS) {
            return Err(PdoError::TooManyObjects {
                pdo,
                count: words.len() as u64,
                max: MAX_MAPPED_OBJECTS,
            });
        }
        let objects = words
            .iter()
            .map(|&w| MappedObject::from_word(pdo, w))
            .collect::<Result<Vec<_>, _>>()?;
        let bits: u32 = objects.iter().map(|o| u32::from(o.bits)).sum();
        if bits > MAX_PDO_BITS {
            return Err(PdoError::TooLong {
                pdo,
                bits,
                max: MAX_PDO_BITS,
            });
        }
        Ok(Self { pdo, objects })
    }

    /// The PDO this mapping belongs to.
    pub fn pdo(&self) -> PdoId {
        self.pdo
    }

    /// The mapped objects, in frame order.
    pub fn objects(&self) -> &[MappedObject] {
        &self.objects
    }

    /// The mapping words, in order.
    pub fn words(&self) -> Vec<u32> {
        self.objects.iter().map(|o| o.word()).collect()
    }

    /// The PDO's data length, bytes (0 to 8).
    pub fn len_bytes(&self) -> usize {
        self.objects.iter().map(|o| o.len_bytes()).sum()
    }

    /// The PDO's data: each mapped object read through `access`, its low `bits / 8` bytes
    /// in mapping order.
    pub fn pack(&self, access: &mut impl ObjectAccess) -> Result<Vec<u8>, PdoError> {
        let mut data = Vec::with_capacity(self.len_bytes());
        for object in &self.objects {
            let value = access
                .read(object.address())
                .map_err(|code| PdoError::ReadRefused {
                    pdo: self.pdo,
                    object: object.address(),
                    code,
                })?;
            let mapped = object.len_bytes();
            let Some(low) = value.get(..mapped) else {
                return Err(PdoError::ObjectLength {
                    pdo: self.pdo,
                    object: object.address(),
                    len: value.len(),
                    mapped,
                });
            };
            data.extend_from_slice(low);
        }
        Ok(data)
    }

    /// Writes a received PDO's data into the mapped objects through `access`, after the
    /// length check of the module docs (fewer bytes: nothing written, EMCY `0x8210`; more:
    /// the excess ignored, EMCY `0x8220` to report).
    pub fn unpack(
        &self,
        data: &[u8],
        access: &mut impl ObjectAccess,
    ) -> Result<Received, PdoError> {
        let mapped = self.len_bytes();
        if data.len() < mapped {
            return Err(PdoError::TooShort {
                pdo: self.pdo,
                len: data.len(),
                mapped,
                emcy: EMCY_PDO_LENGTH,
            });
        }
        let mut at = 0;
        for object in &self.objects {
            let field = &data[at..at + object.len_bytes()];
            access
                .write(object.address(), field)
                .map_err(|code| PdoError::WriteRefused {
                    pdo: self.pdo,
                    object: object.address(),
                    code,
                })?;
            at += object.len_bytes();
        }
        Ok(if data.len() == mapped {
            Received::Exact
        } else {
            Received::Excess {
                len: data.len(),
                mapped,
            }
        })
    }
}
