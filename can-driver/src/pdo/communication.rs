//! PDO communication parameters: `0x1400 + n` (RPDO n+1) and `0x1800 + n` (TPDO n+1).
//!
//! # The record (CiA 301 §7.5.2.35 / §7.5.2.37)
//!
//! | Sub | Entry | Type | Unit | Here |
//! |-----|-------|------|------|------|
//! | 1 | COB-ID used by the PDO | u32 | | bit layout below |
//! | 2 | transmission type | u8 | | table below |
//! | 3 | inhibit time (TPDO) | u16 | 100 µs | read and kept; not applied (synchronous PDOs only) |
//! | 5 | event timer (TPDO; RPDO: deadline) | u16 | ms | read and kept; not applied |
//!
//! An absent sub 3 or 5 (our RPDOs have neither) reads as 0, "not used".
//!
//! # COB-ID (sub 1)
//!
//! | Bit  | Meaning | Here |
//! |------|---------|------|
//! | 31   | 1: the PDO is not valid | an invalid PDO is left out of the [`super::PdoSet`] |
//! | 30   | 1: no RTR allowed on this PDO | kept; this engine answers no RTR either way |
//! | 29   | 1: 29-bit CAN id (bits 28–0) | refused, [`PdoError::ExtendedFrame`] |
//! | 28–11 | 0 with an 11-bit id | a bit set is refused, [`PdoError::CobIdReserved`] |
//! | 10–0 | the 11-bit CAN id | |
//!
//! # Transmission type (sub 2, CiA 301 Table 72)
//!
//! | Value | Meaning | Here |
//! |-------|---------|------|
//! | 0 | synchronous, acyclic: a TPDO goes out at the SYNC after the application's event; an RPDO takes effect at the next SYNC | run ([`TransmissionType::SynchronousAcyclic`]); the event is the node's, so such a TPDO is never in [`super::PdoSet::due_at_sync`] |
//! | 1–240 | synchronous, cyclic: a TPDO goes out at every n-th SYNC; an RPDO takes effect at the next SYNC | run ([`TransmissionType::SynchronousCyclic`]) |
//! | 241–251 | reserved | refused, [`PdoError::UnsupportedTransmission`] |
//! | 252, 253 | RTR only (synchronous, event-driven) | refused |
//! | 254, 255 | event-driven (manufacturer, profile) | refused |

use crate::sdo::ObjectAddress;

use super::{PdoError, PdoId};

/// Bit 31 of a PDO COB-ID: the PDO is not valid.
pub const COB_ID_INVALID: u32 = 1 << 31;
/// Bit 30 of a PDO COB-ID: no RTR allowed.
pub const COB_ID_NO_RTR: u32 = 1 << 30;
/// Bit 29 of a PDO COB-ID: a 29-bit CAN id.
pub const COB_ID_EXTENDED: u32 = 1 << 29;
/// Bits 10–0 of a PDO COB-ID: the 11-bit CAN id.
pub const COB_ID_MASK_11: u32 = 0x7FF;
/// Bits 28–11: zero with an 11-bit id.
pub const COB_ID_RESERVED_11: u32 = 0x1FFF_F800;
/// The highest synchronous cyclic transmission type: every 240th SYNC.
pub const MAX_SYNC_PERIOD: u8 = 240;

/// A PDO's COB-ID (sub 1), decoded; always an 11-bit id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CobId {
    /// Bit 31 clear: the PDO is sent or received.
    pub valid: bool,
    /// Bit 30 clear: a remote request is allowed (this engine answers none either way).
    pub rtr_allowed: bool,
    /// The 11-bit CAN id (bits 10–0).
    pub id: u16,
}

impl CobId {
    /// Decodes sub 1 of PDO `pdo`; refused for a 29-bit id or bits 28–11 set.
    pub fn from_raw(pdo: PdoId, raw: u32) -> Result<Self, PdoError> {
        if raw & COB_ID_EXTENDED != 0 {
            return Err(PdoError::ExtendedFrame { pdo, cob_id: raw });
        }
        let reserved = raw & COB_ID_RESERVED_11;
        if reserved != 0 {
            return Err(PdoError::CobIdReserved {
                pdo,
                cob_id: raw,
                reserved,
            });
        }
        Ok(Self {
            valid: raw & COB_ID_INVALID == 0,
            rtr_allowed: raw & COB_ID_NO_RTR == 0,
            id: (raw & COB_ID_MASK_11) as u16,
        })
    }

    /// The raw sub 1 value.
    pub const fn raw(self) -> u32 {
        let mut raw = self.id as u32;
        if !self.valid {
            raw |= COB_ID_INVALID;
        }
        if !self.rtr_allowed {
            raw |= COB_ID_NO_RTR;
        }
        raw
    }
}

/// A transmission type this engine runs (sub 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TransmissionType {
    /// 0: synchronous, acyclic.
    SynchronousAcyclic,
    /// 1–240: synchronous, every `n`-th SYNC (a TPDO; an RPDO takes effect at the next SYNC).
    SynchronousCyclic(u8),
}

impl TransmissionType {
    /// Decodes sub 2 of PDO `pdo`; 241–255 are refused.
    pub fn from_raw(pdo: PdoId, raw: u8) -> Result<Self, PdoError> {
        match raw {
            0 => Ok(Self::SynchronousAcyclic),
            1..=MAX_SYNC_PERIOD => Ok(Self::SynchronousCyclic(raw)),
            _ => Err(PdoError::UnsupportedTransmission {
                pdo,
                transmission_type: raw,
            }),
        }
    }

    /// The raw sub 2 value.
    pub const fn raw(self) -> u8 {
        match self {
            Self::SynchronousAcyclic => 0,
            Self::SynchronousCyclic(n) => n,
        }
    }
}

/// The communication parameter record of one PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PdoCommunication {
    /// Sub 1.
    pub cob_id: CobId,
    /// Sub 2.
    pub transmission: TransmissionType,
    /// Sub 3, 100 µs (0 when absent).
    pub inhibit_time_100us: u16,
    /// Sub 5, ms (0 when absent).
    pub event_timer_ms: u16,
}

impl PdoCommunication {
    /// The record of `pdo` from its raw subs 1, 2, 3 and 5.
    pub fn from_raw(
        pdo: PdoId,
        cob_id: u32,
        transmission_type: u8,
        inhibit_time_100us: u16,
        event_timer_ms: u16,
    ) -> Result<Self, PdoError> {
        Ok(Self {
            cob_id: CobId::from_raw(pdo, cob_id)?,
            transmission: TransmissionType::from_raw(pdo, transmission_type)?,
            inhibit_time_100us,
            event_timer_ms,
        })
    }
}

/// The address of sub `sub` of `pdo`'s communication parameter.
pub(super) const fn address(pdo: PdoId, sub: u8) -> ObjectAddress {
    ObjectAddress::new(pdo.communication_index(), sub)
}
