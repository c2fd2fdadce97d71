//! What the PDO engine refuses, naming the PDO, the object and the limit or abort code.

use crate::protocol::FaultCode;
use crate::sdo::{AbortCode, ObjectAddress};

use super::PdoId;

/// A refused mapping word, mapping, communication parameter or PDO frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PdoError {
    /// A mapped length that is not a whole number of bytes from 8 to 64 bits (this engine maps
    /// byte-aligned objects only; CiA 301 §7.4.8.2 allows any bit length).
    #[error(
        "{pdo}: mapping word {word:#010X} maps {object} with {bits} bits: only 8, 16, ..., 64 are taken"
    )]
    UnalignedLength {
        /// The PDO.
        pdo: PdoId,
        /// The mapping word as read.
        word: u32,
        /// The object it names.
        object: ObjectAddress,
        /// Its length field (bits 7–0), bits.
        bits: u8,
    },
    /// Sub 0 of a mapping names more objects than a classical CAN frame can carry.
    #[error("{pdo}: {count} mapped objects, at most {max}")]
    TooManyObjects {
        /// The PDO.
        pdo: PdoId,
        /// Sub 0 of the mapping parameter.
        count: u64,
        /// The limit: 8 (64 bits of at least 8 each).
        max: u8,
    },
    /// The mapped objects add up to more than a classical CAN frame carries.
    #[error("{pdo}: the mapping adds up to {bits} bits, at most {max}")]
    TooLong {
        /// The PDO.
        pdo: PdoId,
        /// The sum of the mapped lengths, bits.
        bits: u32,
        /// The limit, bits (64).
        max: u32,
    },
    /// A valid PDO whose mapping is empty (sub 0 = 0: the mapping is disabled).
    #[error("{pdo}: valid with no mapped object")]
    EmptyMapping {
        /// The PDO.
        pdo: PdoId,
    },
    /// A mapped object could not be read (missing from the dictionary, write-only, ...).
    #[error("{pdo}: reading {object} refused: {code}")]
    ReadRefused {
        /// The PDO.
        pdo: PdoId,
        /// The mapped object.
        object: ObjectAddress,
        /// The access's abort code.
        code: AbortCode,
    },
    /// A mapped object's length does not fit its mapped length: a TPDO's object read fewer
    /// bytes than mapped, or an RPDO's object takes another length than mapped (as its
    /// access's `size_of` says).
    #[error("{pdo}: {object} has {len} bytes, mapped {mapped}")]
    ObjectLength {
        /// The PDO.
        pdo: PdoId,
        /// The mapped object.
        object: ObjectAddress,
        /// The object's bytes.
        len: usize,
        /// The mapped length, bytes.
        mapped: usize,
    },
    /// A received PDO writing a mapped object was refused; the objects before it in the
    /// mapping were written, the ones after it were not.
    #[error("{pdo}: writing {object} refused: {code}")]
    WriteRefused {
        /// The PDO.
        pdo: PdoId,
        /// The mapped object.
        object: ObjectAddress,
        /// The access's abort code.
        code: AbortCode,
    },
    /// A received PDO with fewer bytes than mapped: not processed (CiA 301 §7.2.2.3 / Table
    /// 21, EMCY `0x8210` "PDO not processed due to length error").
    #[error("{pdo}: {len} bytes received, {mapped} mapped: not processed, EMCY {emcy}")]
    TooShort {
        /// The PDO.
        pdo: PdoId,
        /// The bytes received.
        len: usize,
        /// The mapped length, bytes.
        mapped: usize,
        /// The EMCY error code to report: `0x8210`.
        emcy: FaultCode,
    },
    /// A communication or mapping parameter could not be read.
    #[error("{pdo}: reading parameter {object} refused: {code}")]
    ParameterRefused {
        /// The PDO.
        pdo: PdoId,
        /// The parameter.
        object: ObjectAddress,
        /// The access's abort code.
        code: AbortCode,
    },
    /// A parameter read with a length no unsigned parameter has (0 or more than 4 bytes).
    #[error("{pdo}: parameter {object} read {len} bytes, 1 to {max} expected")]
    ParameterLength {
        /// The PDO.
        pdo: PdoId,
        /// The parameter.
        object: ObjectAddress,
        /// The bytes read.
        len: usize,
        /// The most bytes a parameter has (4, UNSIGNED32).
        max: usize,
    },
    /// A COB-ID with a 29-bit frame (bit 29), which this engine does not run.
    #[error("{pdo}: COB-ID {cob_id:#010X} asks for a 29-bit frame (bit 29): 11-bit ids only")]
    ExtendedFrame {
        /// The PDO.
        pdo: PdoId,
        /// The COB-ID as read.
        cob_id: u32,
    },
    /// An 11-bit COB-ID with bits set between 11 and 28 (CiA 301 §7.5.2.35: 0 for an 11-bit id).
    #[error("{pdo}: COB-ID {cob_id:#010X} has bits 11–28 set ({reserved:#010X}) with an 11-bit id")]
    CobIdReserved {
        /// The PDO.
        pdo: PdoId,
        /// The COB-ID as read.
        cob_id: u32,
        /// The bits set in 11–28.
        reserved: u32,
    },
    /// A transmission type this engine does not run: 241–251 (reserved), 252/253 (RTR) and
    /// 254/255 (event-driven). Only synchronous PDOs, types 0 to 240, are run.
    #[error("{pdo}: transmission type {transmission_type} not run (synchronous 0 ..= 240 only)")]
    UnsupportedTransmission {
        /// The PDO.
        pdo: PdoId,
        /// Sub 2 of the communication parameter.
        transmission_type: u8,
    },
    /// A valid PDO whose COB-ID another valid PDO of the same direction already uses.
    #[error("{pdo}: COB-ID {cob_id:#05X} already used by {first}")]
    DuplicateCobId {
        /// The PDO left out.
        pdo: PdoId,
        /// The 11-bit CAN id.
        cob_id: u16,
        /// The PDO that keeps it (the lower-numbered one).
        first: PdoId,
    },
}
