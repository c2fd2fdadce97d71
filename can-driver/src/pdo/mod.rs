//! The CiA 301 PDO engine, sans-IO: mappings, communication parameters, the set of PDOs in
//! force, packing a TPDO and unpacking an RPDO through [`ObjectAccess`](crate::sdo::ObjectAccess).
//!
//! The engine owns no socket, clock or NMT state: the node hands it an object access (the
//! [`ObjectStore`](crate::dictionary::store::ObjectStore) or its own adapter), the data of a
//! received frame, or the number of the SYNC; it returns the bytes to send, the EMCY code to
//! report or the error.
//!
//! | Module | Holds |
//! |--------|-------|
//! | [`mapping`] | [`MappedObject`] (the mapping word), [`PdoMapping`]: layout, [`PdoMapping::pack`], [`PdoMapping::unpack`] and the length rules |
//! | [`communication`] | [`PdoCommunication`]: [`CobId`], [`TransmissionType`], inhibit time, event timer |
//! | [`set`] | [`PdoSet`]: the valid RPDOs by COB-ID, the TPDOs due at a SYNC |
//! | [`error`] | [`PdoError`] |
//!
//! # What is supported
//!
//! * Classical CAN: at most 8 data bytes (64 mapped bits) per PDO, 11-bit COB-IDs.
//! * Byte-aligned mapped objects (8 to 64 bits, a multiple of 8); no dummy mapping.
//! * Synchronous transmission types 0 and 1–240; RTR (252, 253) and event-driven (254, 255)
//!   PDOs are refused with [`PdoError::UnsupportedTransmission`]. Inhibit time and event
//!   timer are read and kept, not applied.
//!
//! # PDO numbers and their objects
//!
//! | PDO | Communication | Mapping |
//! |-----|---------------|---------|
//! | RPDO *n* (1–512) | `0x1400 + n − 1` | `0x1600 + n − 1` |
//! | TPDO *n* (1–512) | `0x1800 + n − 1` | `0x1A00 + n − 1` |

pub mod communication;
pub mod error;
pub mod mapping;
pub mod set;

use std::fmt;

pub use communication::{CobId, PdoCommunication, TransmissionType};
pub use error::PdoError;
pub use mapping::{
    EMCY_PDO_LENGTH, EMCY_PDO_LENGTH_EXCEEDED, MAX_PDO_BITS, MappedObject, PdoMapping, Received,
};
pub use set::{Pdo, PdoSet};

/// The direction of a PDO, seen from the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Direction {
    /// A receive PDO (RPDO): master → node.
    Receive,
    /// A transmit PDO (TPDO): node → master.
    Transmit,
}

/// A PDO: its direction and number (1 ..= 512).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PdoId {
    /// Receive or transmit.
    pub direction: Direction,
    /// The PDO number, from 1 (RPDO1 at `0x1400`, TPDO1 at `0x1800`).
    pub number: u16,
}

impl PdoId {
    /// RPDO number `number`.
    pub const fn rpdo(number: u16) -> Self {
        Self {
            direction: Direction::Receive,
            number,
        }
    }

    /// TPDO number `number`.
    pub const fn tpdo(number: u16) -> Self {
        Self {
            direction: Direction::Transmit,
            number,
        }
    }

    /// The index of the communication parameter: `0x1400` / `0x1800` + number − 1.
    pub const fn communication_index(self) -> u16 {
        let base = match self.direction {
            Direction::Receive => 0x1400,
            Direction::Transmit => 0x1800,
        };
        base + self.number.wrapping_sub(1)
    }

    /// The index of the mapping parameter: `0x1600` / `0x1A00` + number − 1.
    pub const fn mapping_index(self) -> u16 {
        self.communication_index() + 0x200
    }
}

impl fmt::Display for PdoId {
    /// `RPDO1`, `TPDO6`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.direction {
            Direction::Receive => "RPDO",
            Direction::Transmit => "TPDO",
        };
        write!(f, "{kind}{}", self.number)
    }
}
