//! EMCY (`0x080 + node`): a node's fault reports, with the fault codes and the CANopen
//! error register (which the heartbeat carries too). Byte layout in the
//! [module docs](super).

use core::fmt;

use super::wire::{NODE_AXIS, le_u16, le_u32};
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, CanId, NodeId};

/// Fault / emergency (`0x080 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Emergency {
    /// The reporting node.
    pub node: NodeId,
    /// The fault code.
    pub code: FaultCode,
    /// The error register after this event.
    pub error_register: ErrorRegister,
    /// The axis concerned; `None` = the whole node (wire 0xFF).
    pub axis: Option<AxisIndex>,
    /// Code-specific detail (see [`FaultCode`]).
    pub data: u32,
}

impl Emergency {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let mut d = [0u8; 8];
        d[0..2].copy_from_slice(&self.code.0.to_le_bytes());
        d[2] = self.error_register.encode()?;
        d[3] = self.axis.map_or(NODE_AXIS, AxisIndex::get);
        d[4..8].copy_from_slice(&self.data.to_le_bytes());
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 8]) -> Result<Self, Error> {
        let axis = match d[3] {
            NODE_AXIS => None,
            raw => Some(AxisIndex::new(raw).ok_or(Error::Reserved {
                field: "Axis",
                raw: u64::from(raw),
            })?),
        };
        Ok(Self {
            node,
            code: FaultCode(le_u16(d, 0)),
            error_register: ErrorRegister::decode(d[2])?,
            axis,
            data: le_u32(d, 4),
        })
    }
}

/// The CANopen error register (object 0x1001), in EMCY and HEARTBEAT. Bit 6 is reserved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ErrorRegister(u8);

impl ErrorRegister {
    /// Bit 0: generic error (set whenever any fault is active).
    pub const GENERIC: u8 = 0x01;
    /// Bit 1: current.
    pub const CURRENT: u8 = 0x02;
    /// Bit 2: voltage.
    pub const VOLTAGE: u8 = 0x04;
    /// Bit 3: temperature.
    pub const TEMPERATURE: u8 = 0x08;
    /// Bit 4: communication.
    pub const COMMUNICATION: u8 = 0x10;
    /// Bit 5: device profile specific.
    pub const DEVICE_PROFILE: u8 = 0x20;
    /// Bit 7: manufacturer specific.
    pub const MANUFACTURER: u8 = 0x80;
    const RESERVED: u8 = 0x40;

    /// An error register; `None` if the reserved bit 6 is set.
    pub const fn new(bits: u8) -> Option<Self> {
        if bits & Self::RESERVED == 0 {
            Some(Self(bits))
        } else {
            None
        }
    }

    /// The raw bits.
    pub const fn bits(self) -> u8 {
        self.0
    }

    pub(super) fn decode(raw: u8) -> Result<Self, Error> {
        Self::new(raw).ok_or(Error::Reserved {
            field: "ErrorRegister",
            raw: u64::from(raw),
        })
    }

    pub(super) fn encode(self) -> Result<u8, Error> {
        Self::decode(self.0).map(|r| r.0)
    }
}

/// A fault code (EMCY bytes 0–1). Open set: any `u16` is carried; the named ones are
/// those this version defines (CANopen CiA 301 classes where one fits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FaultCode(pub u16);

impl FaultCode {
    /// No fault: the previous fault is cleared.
    pub const NO_FAULT: FaultCode = FaultCode(0x0000);
    /// Generic fault.
    pub const GENERIC: FaultCode = FaultCode(0x1000);
    /// Amplifier output over-current.
    pub const OVERCURRENT: FaultCode = FaultCode(0x2310);
    /// Amplifier supply over-voltage.
    pub const SUPPLY_OVERVOLTAGE: FaultCode = FaultCode(0x3210);
    /// Amplifier over-temperature.
    pub const OVERTEMPERATURE: FaultCode = FaultCode(0x4210);
    /// Position sensor fault (signal lost or invalid). Data: sensor-specific.
    pub const SENSOR_FAULT: FaultCode = FaultCode(0x7300);
    /// CAN receive overrun: frames were lost. Data: number lost.
    pub const CAN_OVERRUN: FaultCode = FaultCode(0x8110);
    /// The controller's heartbeat timed out. Data: silence in ms.
    pub const HEARTBEAT_TIMEOUT: FaultCode = FaultCode(0x8130);
    /// The node's CAN controller recovered from bus-off.
    pub const BUS_OFF_RECOVERED: FaultCode = FaultCode(0x8140);
    /// A frame arrived on one of the node's own transmit ids, sent by another (CiA 301
    /// "CAN-ID collision": an intruder, or a second node with the same id). Data: the CAN id.
    pub const CAN_ID_COLLISION: FaultCode = FaultCode(0x8150);
    /// An RPDO had fewer bytes than mapped and was not processed (CiA 301 Table 21). Data:
    /// the length received.
    pub const PDO_LENGTH: FaultCode = FaultCode(0x8210);
    /// A PDO arrived with more bytes than mapped; the excess was ignored (CiA 301 Table 21).
    pub const PDO_LENGTH_EXCEEDED: FaultCode = FaultCode(0x8220);
    /// A SYNC of a length other than the synchronous counter overflow value `0x1019` asks
    /// for (CiA 301 §7.5.2.22); the SYNC was not processed. Data: the length received.
    pub const SYNC_LENGTH: FaultCode = FaultCode(0x8240);
    /// The command watchdog expired; the axis is ramping to rest. Data: silence in µs.
    pub const COMMAND_WATCHDOG: FaultCode = FaultCode(0xFF01);
    /// The measured position left the allowed stroke. Data: position in pm (i32).
    pub const STROKE_LIMIT: FaultCode = FaultCode(0xFF02);

    /// Every code this version names, in ascending order (the DBC's EMCY comment lists the
    /// same).
    pub const NAMED: [FaultCode; 15] = [
        Self::NO_FAULT,
        Self::GENERIC,
        Self::OVERCURRENT,
        Self::SUPPLY_OVERVOLTAGE,
        Self::OVERTEMPERATURE,
        Self::SENSOR_FAULT,
        Self::CAN_OVERRUN,
        Self::HEARTBEAT_TIMEOUT,
        Self::BUS_OFF_RECOVERED,
        Self::CAN_ID_COLLISION,
        Self::PDO_LENGTH,
        Self::PDO_LENGTH_EXCEEDED,
        Self::SYNC_LENGTH,
        Self::COMMAND_WATCHDOG,
        Self::STROKE_LIMIT,
    ];

    /// The name of a code this version defines.
    pub const fn name(self) -> Option<&'static str> {
        Some(match self {
            Self::NO_FAULT => "no fault",
            Self::GENERIC => "generic fault",
            Self::OVERCURRENT => "over-current",
            Self::SUPPLY_OVERVOLTAGE => "supply over-voltage",
            Self::OVERTEMPERATURE => "over-temperature",
            Self::SENSOR_FAULT => "sensor fault",
            Self::CAN_OVERRUN => "CAN overrun",
            Self::HEARTBEAT_TIMEOUT => "heartbeat timeout",
            Self::BUS_OFF_RECOVERED => "recovered from bus-off",
            Self::CAN_ID_COLLISION => "CAN-ID collision",
            Self::PDO_LENGTH => "PDO length error",
            Self::PDO_LENGTH_EXCEEDED => "PDO length exceeded",
            Self::SYNC_LENGTH => "unexpected SYNC data length",
            Self::COMMAND_WATCHDOG => "command watchdog expired",
            Self::STROKE_LIMIT => "stroke limit",
            _ => return None,
        })
    }
}

impl fmt::Display for FaultCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.name() {
            Some(n) => write!(f, "0x{:04X} ({n})", self.0),
            None => write!(f, "0x{:04X} (unnamed)", self.0),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Byte-level expectations here are written out by hand from the layout tables in
    //! the module docs, not computed by the codec.
    use super::*;
    use crate::frame::Frame;
    use crate::protocol::Message;

    fn frame(id: u16, data: &[u8]) -> Frame {
        Frame::new(CanId::standard(id).unwrap(), data).unwrap()
    }

    #[test]
    fn emergency_bytes() {
        let e = Message::Emergency(Emergency {
            node: NodeId::new(1).unwrap(),
            code: FaultCode::COMMAND_WATCHDOG,
            error_register: ErrorRegister::new(0x81).unwrap(),
            axis: None,
            data: 1000,
        });
        assert_eq!(e.encode().unwrap().to_string(), "081#01FF81FFE8030000");
    }

    #[test]
    fn named_fault_codes_by_their_wire_value() {
        let named = [
            (0x0000, "no fault"),
            (0x1000, "generic fault"),
            (0x2310, "over-current"),
            (0x3210, "supply over-voltage"),
            (0x4210, "over-temperature"),
            (0x7300, "sensor fault"),
            (0x8110, "CAN overrun"),
            (0x8130, "heartbeat timeout"),
            (0x8140, "recovered from bus-off"),
            (0x8150, "CAN-ID collision"),
            (0x8210, "PDO length error"),
            (0x8220, "PDO length exceeded"),
            (0x8240, "unexpected SYNC data length"),
            (0xFF01, "command watchdog expired"),
            (0xFF02, "stroke limit"),
        ];
        for (raw, name) in named {
            assert_eq!(FaultCode(raw).name(), Some(name), "{raw:#06x}");
        }
        let listed: Vec<u16> = FaultCode::NAMED.iter().map(|c| c.0).collect();
        let by_hand: Vec<u16> = named.iter().map(|&(raw, _)| raw).collect();
        assert_eq!(listed, by_hand);
        // NAMED is every code `name` names, none left out (the DBC test goes by NAMED).
        let every: Vec<u16> = (0..=u16::MAX)
            .filter(|&raw| FaultCode(raw).name().is_some())
            .collect();
        assert_eq!(listed, every);
    }

    #[test]
    fn unnamed_fault_codes_pass_through() {
        let f = frame(0x081, &[0x34, 0x12, 0, 0xFF, 0, 0, 0, 0]);
        let Message::Emergency(e) = Message::decode(&f).unwrap() else {
            panic!()
        };
        assert_eq!(e.code, FaultCode(0x1234));
        assert_eq!(e.code.name(), None);
    }
}
