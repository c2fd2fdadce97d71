//! The node's PDOs in force: read from the communication and mapping parameters.
//!
//! [`PdoSet::from_access`] reads every PDO number 1 to 512 of both directions whose
//! communication parameter exists (an access answering `0x06020000`, no object, has no such
//! PDO). A PDO whose COB-ID has bit 31 set is not valid and left out without further
//! checks; a valid one whose parameters or mapping are refused (an error of
//! [`PdoError`]) is left out too and listed in [`PdoSet::rejected`]. The node builds the set
//! again after a remap, at NMT start.
//!
//! # Checks of a valid PDO
//!
//! | Check | Refused with |
//! |-------|--------------|
//! | COB-ID and transmission type as in [`super::communication`] | its error |
//! | sub 0 of the mapping 1 ..= 8, each word byte-aligned, at most 64 bits in all | [`PdoError::TooManyObjects`], [`PdoError::EmptyMapping`], [`PdoError::UnalignedLength`], [`PdoError::TooLong`] |
//! | TPDO: each mapped object reads at least its mapped bytes | [`PdoError::ReadRefused`], [`PdoError::ObjectLength`] |
//! | RPDO: each mapped object writable (`size_of`), of its mapped length when fixed | [`PdoError::WriteRefused`], [`PdoError::ObjectLength`] |
//! | no other valid PDO of its direction on its COB-ID | [`PdoError::DuplicateCobId`] (the higher number is left out) |
//!
//! # SYNC counting (CiA 301 §7.2.2.2)
//!
//! A TPDO of type *n* (1–240) goes out at the *n*-th SYNC after its previous transmission.
//! [`PdoSet::due_at_sync`] takes *k*, the number of SYNCs received since the set was built
//! (the first SYNC after NMT start is *k* = 1) and counts the start as a transmission: type
//! *n* is due when *k* is a multiple of *n* (type 3: *k* = 3, 6, 9, ...). *k* = 0 (no SYNC
//! yet) has none due. The SYNC frame's own counter (`0x1019`) and the SYNC start value (sub 6)
//! are not used.

use crate::dictionary::store::ObjectStore;
use crate::dictionary::{Access, Entry};
use crate::sdo::{AbortCode, ObjectAccess, ObjectAddress};

use super::communication::{self, PdoCommunication, TransmissionType};
use super::mapping::MAX_MAPPED_OBJECTS;
use super::{Direction, PdoError, PdoId, PdoMapping, Received};

/// One valid PDO: its number, communication parameters and mapping.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pdo {
    /// Its communication parameters.
    pub communication: PdoCommunication,
    /// Its mapping (which names the PDO).
    pub mapping: PdoMapping,
}

impl Pdo {
    /// The PDO's direction and number.
    pub fn id(&self) -> PdoId {
        self.mapping.pdo()
    }

    /// Its 11-bit CAN id.
    pub fn cob_id(&self) -> u16 {
        self.communication.cob_id.id
    }

    /// A TPDO's data, [`PdoMapping::pack`].
    pub fn pack(&self, access: &mut impl ObjectAccess) -> Result<Vec<u8>, PdoError> {
        self.mapping.pack(access)
    }

    /// An RPDO's data into the objects, [`PdoMapping::unpack`].
    pub fn unpack(
        &self,
        data: &[u8],
        access: &mut impl ObjectAccess,
    ) -> Result<Received, PdoError> {
        self.mapping.unpack(data, access)
    }
}

/// The valid PDOs of a node, and the ones left out for a refused parameter.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PdoSet {
    rpdos: Vec<Pdo>,
    tpdos: Vec<Pdo>,
    rejected: Vec<PdoError>,
}

/// The highest PDO number of each direction (`0x1400–0x15FF`, `0x1800–0x19FF`).
pub const MAX_PDO_NUMBER: u16 = 512;

impl PdoSet {
    /// The set as `access` holds it (see the module docs).
    pub fn from_access(access: &mut impl ObjectAccess) -> Self {
        let mut set = Self::default();
        for direction in [Direction::Receive, Direction::Transmit] {
            for number in 1..=MAX_PDO_NUMBER {
                let pdo = PdoId { direction, number };
                match read_pdo(access, pdo) {
                    Ok(Some(found)) => set.insert(found),
                    Ok(None) => {}
                    Err(e) => set.rejected.push(e),
                }
            }
        }
        set
    }

    /// The set as `store` holds it.
    pub fn from_store(store: &ObjectStore) -> Self {
        Self::from_access(&mut StoreView(store))
    }

    fn insert(&mut self, pdo: Pdo) {
        let list = match pdo.id().direction {
            Direction::Receive => &mut self.rpdos,
            Direction::Transmit => &mut self.tpdos,
        };
        if let Some(first) = list.iter().find(|p| p.cob_id() == pdo.cob_id()) {
            self.rejected.push(PdoError::DuplicateCobId {
                pdo: pdo.id(),
                cob_id: pdo.cob_id(),
                first: first.id(),
            });
            return;
        }
        list.push(pdo);
    }

    /// The valid RPDO received on the 11-bit CAN id `cob_id`.
    pub fn rpdo(&self, cob_id: u16) -> Option<&Pdo> {
        self.rpdos.iter().find(|p| p.cob_id() == cob_id)
    }

    /// The valid TPDO number `number` (1 ..= 512).
    pub fn tpdo(&self, number: u16) -> Option<&Pdo> {
        self.tpdos.iter().find(|p| p.id().number == number)
    }

    /// The valid RPDOs, by number.
    pub fn rpdos(&self) -> &[Pdo] {
        &self.rpdos
    }

    /// The valid TPDOs, by number.
    pub fn tpdos(&self) -> &[Pdo] {
        &self.tpdos
    }

    /// The valid PDOs left out, with why.
    pub fn rejected(&self) -> &[PdoError] {
        &self.rejected
    }

    /// The cyclic TPDOs due at SYNC number `k` (counted from 1 after the set was built): type
    /// *n* when `k` is a multiple of *n*; none at `k = 0`. Type 0 (acyclic) TPDOs are the
    /// node's to send after its event, never listed here.
    pub fn due_at_sync(&self, k: u64) -> impl Iterator<Item = &Pdo> {
        self.tpdos
            .iter()
            .filter(move |p| match p.communication.transmission {
                TransmissionType::SynchronousCyclic(n) => k != 0 && k.is_multiple_of(u64::from(n)),
                TransmissionType::SynchronousAcyclic => false,
            })
    }
}

/// One PDO's parameters: `None` if its communication object does not exist or it is invalid.
fn read_pdo(access: &mut impl ObjectAccess, pdo: PdoId) -> Result<Option<Pdo>, PdoError> {
    let raw_cob = match read_param(access, pdo, communication::address(pdo, 1), 4) {
        Err(PdoError::ParameterRefused {
            code: AbortCode::NO_OBJECT,
            ..
        }) => return Ok(None),
        other => other?,
    };
    if raw_cob & communication::COB_ID_INVALID != 0 {
        return Ok(None);
    }
    let transmission = read_param(access, pdo, communication::address(pdo, 2), 1)? as u8;
    let inhibit = read_optional(access, pdo, communication::address(pdo, 3), 2)? as u16;
    let event = read_optional(access, pdo, communication::address(pdo, 5), 2)? as u16;
    let communication = PdoCommunication::from_raw(pdo, raw_cob, transmission, inhibit, event)?;
    let mapping = read_mapping(access, pdo)?;
    check_objects(access, &mapping)?;
    Ok(Some(Pdo {
        communication,
        mapping,
    }))
}

/// The mapping of `pdo`: sub 0, then the words of subs 1 ..= sub 0.
fn read_mapping(access: &mut impl ObjectAccess, pdo: PdoId) -> Result<PdoMapping, PdoError> {
    let index = pdo.mapping_index();
    let count = read_param(access, pdo, ObjectAddress::new(index, 0), 1)?;
    if count == 0 {
        return Err(PdoError::EmptyMapping { pdo });
    }
    if count > u32::from(MAX_MAPPED_OBJECTS) {
        return Err(PdoError::TooManyObjects {
            pdo,
            count: u64::from(count),
            max: MAX_MAPPED_OBJECTS,
        });
    }
    let words = (1..=count as u8)
        .map(|sub| read_param(access, pdo, ObjectAddress::new(index, sub), 4))
        .collect::<Result<Vec<_>, _>>()?;
    PdoMapping::from_words(pdo, &words)
}

/// A TPDO's objects read their mapped bytes; an RPDO's are writable with their mapped length.
fn check_objects(access: &mut impl ObjectAccess, mapping: &PdoMapping) -> Result<(), PdoError> {
    let pdo = mapping.pdo();
    if pdo.direction == Direction::Transmit {
        return mapping.pack(access).map(|_| ());
    }
    for object in mapping.objects() {
        let size = access
            .size_of(object.address())
            .map_err(|code| PdoError::WriteRefused {
                pdo,
                object: object.address(),
                code,
            })?;
        if let Some(len) = size.filter(|&len| len != object.len_bytes()) {
            return Err(PdoError::ObjectLength {
                pdo,
                object: object.address(),
                len,
                mapped: object.len_bytes(),
            });
        }
    }
    Ok(())
}

/// An unsigned parameter of 1 to `width` bytes, little-endian.
fn read_param(
    access: &mut impl ObjectAccess,
    pdo: PdoId,
    object: ObjectAddress,
    width: usize,
) -> Result<u32, PdoError> {
    let bytes = access
        .read(object)
        .map_err(|code| PdoError::ParameterRefused { pdo, object, code })?;
    if bytes.is_empty() || bytes.len() > width {
        return Err(PdoError::ParameterLength {
            pdo,
            object,
            len: bytes.len(),
            max: width,
        });
    }
    let mut raw = [0u8; 4];
    raw[..bytes.len()].copy_from_slice(&bytes);
    Ok(u32::from_le_bytes(raw))
}

/// As [`read_param`], 0 for an absent sub-index.
fn read_optional(
    access: &mut impl ObjectAccess,
    pdo: PdoId,
    object: ObjectAddress,
    width: usize,
) -> Result<u32, PdoError> {
    match read_param(access, pdo, object, width) {
        Err(PdoError::ParameterRefused {
            code: AbortCode::NO_SUBINDEX,
            ..
        }) => Ok(0),
        other => other,
    }
}

/// A read-only view of an [`ObjectStore`] as an [`ObjectAccess`]: reads and `size_of` answer
/// as the store's own do (a text entry, which no PDO maps, reads `0x06070010`); writes are
/// refused (`0x06010002`).
struct StoreView<'a>(&'a ObjectStore);

impl StoreView<'_> {
    fn entry(&self, addr: ObjectAddress) -> Result<&Entry, AbortCode> {
        let object = self
            .0
            .dictionary()
            .object(addr.index)
            .ok_or(AbortCode::NO_OBJECT)?;
        object.entry(addr.sub).ok_or(AbortCode::NO_SUBINDEX)
    }
}

impl ObjectAccess for StoreView<'_> {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        let bits = self
            .entry(addr)?
            .data_type
            .bits()
            .ok_or(AbortCode::LENGTH_MISMATCH)?;
        let (index, sub) = (addr.index, addr.sub);
        let value = self
            .0
            .integer(index, sub)
            .or_else(|| self.0.real(index, sub).map(|r| r.to_bits() as i64))
            .ok_or(AbortCode::LENGTH_MISMATCH)?;
        Ok(value.to_le_bytes()[..usize::from(bits / 8)].to_vec())
    }

    fn write(&mut self, _addr: ObjectAddress, _data: &[u8]) -> Result<(), AbortCode> {
        Err(AbortCode::READ_ONLY)
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        let entry = self.entry(addr)?;
        if entry.access != Access::ReadWrite {
            return Err(AbortCode::READ_ONLY);
        }
        Ok(entry.data_type.bits().map(|b| usize::from(b / 8)))
    }
}
