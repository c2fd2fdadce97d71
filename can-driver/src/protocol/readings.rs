//! The node's sensor readings, sampled at SYNC: one axis per frame (AXIS_READING,
//! `0x180 + node`) or all axes in one CAN FD frame (PACKED_READINGS, `0x280 + node`), with
//! the status bits of an axis. Byte layouts in the [module docs](super).

use core::fmt;

use super::wire::{Fixed, check_reserved, decode_axis, decode_mask, le_i32};
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, AxisMask, CanId, MAX_AXES, NodeId};

const POSITION: Fixed = Fixed::position("Position");
const POSITION_I: [Fixed; MAX_AXES] = [
    Fixed::position("Position_0"),
    Fixed::position("Position_1"),
    Fixed::position("Position_2"),
    Fixed::position("Position_3"),
    Fixed::position("Position_4"),
    Fixed::position("Position_5"),
];

/// Status bits of one axis, in AXIS_READING byte 2 and PACKED_READINGS `Status_i`.
///
/// All eight bits are defined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct AxisStatus(u8);

impl AxisStatus {
    /// Bit 0: the position sensor reading is valid.
    pub const SENSOR_VALID: u8 = 0x01;
    /// Bit 1: the amplifier output stage is enabled.
    pub const OUTPUT_ENABLED: u8 = 0x02;
    /// Bit 2: the applied voltage was clamped at a voltage limit.
    pub const VOLTAGE_LIMIT: u8 = 0x04;
    /// Bit 3: the applied voltage was slew-rate limited.
    pub const SLEW_LIMIT: u8 = 0x08;
    /// Bit 4: the position is beyond the sensor's calibrated range.
    pub const SENSOR_OVERRANGE: u8 = 0x10;
    /// Bit 5: the axis has an active fault (see EMCY).
    pub const AXIS_FAULT: u8 = 0x20;
    /// Bit 6: a safe stop is in progress (ramping to the rest voltage).
    pub const SAFE_STOP: u8 = 0x40;
    /// Bit 7: the command watchdog expired (no command within its period).
    pub const WATCHDOG_EXPIRED: u8 = 0x80;

    /// Names of the bits, in bit order, as the DBC signals.
    pub const NAMES: [&'static str; 8] = [
        "SensorValid",
        "OutputEnabled",
        "VoltageLimit",
        "SlewLimit",
        "SensorOverrange",
        "AxisFault",
        "SafeStop",
        "WatchdogExpired",
    ];

    /// A status from raw bits.
    pub const fn from_bits(bits: u8) -> Self {
        Self(bits)
    }

    /// The raw bits.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Whether all of `bits` are set.
    pub const fn contains(self, bits: u8) -> bool {
        self.0 & bits == bits
    }
}

impl fmt::Display for AxisStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0 == 0 {
            return f.write_str("-");
        }
        let mut first = true;
        for (i, name) in Self::NAMES.iter().enumerate() {
            if self.0 & (1 << i) != 0 {
                if !first {
                    f.write_str("|")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}

/// One axis's sensor reading (`0x180 + node`), sampled at SYNC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisReading {
    /// The node.
    pub node: NodeId,
    /// The axis.
    pub axis: AxisIndex,
    /// Sequence number of this axis's reading stream.
    pub seq: u8,
    /// Status bits.
    pub status: AxisStatus,
    /// Sequence number of the command in effect at the sample.
    pub applied_seq: u8,
    /// Position, m (1 pm steps, ±2.147483647 mm).
    pub position_m: f64,
}

impl AxisReading {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let raw = POSITION.encode(self.position_m)? as i32;
        let mut d = [0u8; 8];
        d[0] = self.axis.get();
        d[1] = self.seq;
        d[2] = self.status.bits();
        d[3] = self.applied_seq;
        d[4..8].copy_from_slice(&raw.to_le_bytes());
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 8]) -> Result<Self, Error> {
        Ok(Self {
            node,
            axis: decode_axis(d[0])?,
            seq: d[1],
            status: AxisStatus(d[2]),
            applied_seq: d[3],
            position_m: POSITION.decode(i64::from(le_i32(d, 4)))?,
        })
    }
}

/// One axis's sample in [`PackedReadings`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSample {
    /// Status bits.
    pub status: AxisStatus,
    /// Position, m (1 pm steps, ±2.147483647 mm).
    pub position_m: f64,
}

/// Readings of all axes of a node in one CAN FD frame (`0x280 + node`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackedReadings {
    /// The node.
    pub node: NodeId,
    /// Sequence number of the node's packed reading stream.
    pub seq: u8,
    /// Sequence number of the packed command in effect at the sample.
    pub applied_seq: u8,
    /// Samples by axis index; `None` = axis not present.
    pub samples: [Option<AxisSample>; MAX_AXES],
}

impl PackedReadings {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let mut d = [0u8; 48];
        let mut mask = AxisMask::NONE;
        for (i, axis) in AxisIndex::all().enumerate() {
            if let Some(s) = self.samples[i] {
                let raw = POSITION_I[i].encode(s.position_m)? as i32;
                mask = mask.with(axis);
                d[4 + i] = s.status.bits();
                d[12 + 4 * i..16 + 4 * i].copy_from_slice(&raw.to_le_bytes());
            }
        }
        d[0] = self.seq;
        d[1] = mask.bits();
        d[2] = self.applied_seq;
        Frame::new_fd(id, &d, true)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 48]) -> Result<Self, Error> {
        let mask = decode_mask("AxisMask", d[1])?;
        check_reserved("reserved", &d[3..4])?;
        check_reserved("reserved", &d[10..12])?;
        check_reserved("reserved", &d[36..48])?;
        let mut samples = [None; MAX_AXES];
        for (i, axis) in AxisIndex::all().enumerate() {
            let status = d[4 + i];
            let raw = le_i32(d, 12 + 4 * i);
            if mask.contains(axis) {
                samples[i] = Some(AxisSample {
                    status: AxisStatus(status),
                    position_m: POSITION_I[i].decode(i64::from(raw))?,
                });
            } else if status != 0 || raw != 0 {
                return Err(Error::Reserved {
                    field: POSITION_I[i].field,
                    raw: u64::from(raw as u32) | (u64::from(status) << 32),
                });
            }
        }
        Ok(Self {
            node,
            seq: d[0],
            applied_seq: d[2],
            samples,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Byte-level expectations here are written out by hand from the layout tables in
    //! the module docs, not computed by the codec.
    use super::*;
    use crate::errors::ErrorKind;
    use crate::protocol::Message;

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }
    fn axis(a: u8) -> AxisIndex {
        AxisIndex::new(a).unwrap()
    }

    #[test]
    fn axis_reading_bytes() {
        // 1.5 µm = 1_500_000 pm = 0x0016E360; status valid|enabled = 0x03.
        let m = Message::AxisReading(AxisReading {
            node: node(1),
            axis: axis(5),
            seq: 0x10,
            status: AxisStatus::from_bits(0x03),
            applied_seq: 0x0F,
            position_m: 1.5e-6,
        });
        assert_eq!(m.encode().unwrap().to_string(), "181#0510030F60E31600");
    }

    #[test]
    fn packed_readings_layout() {
        let mut samples = [None; MAX_AXES];
        samples[1] = Some(AxisSample {
            status: AxisStatus::from_bits(0x81),
            position_m: -2e-12,
        });
        let m = Message::PackedReadings(PackedReadings {
            node: node(2),
            seq: 200,
            applied_seq: 199,
            samples,
        });
        let f = m.encode().unwrap();
        assert_eq!(f.id().raw(), 0x282);
        let mut want = [0u8; 48];
        want[0] = 200;
        want[1] = 0b10;
        want[2] = 199;
        want[5] = 0x81;
        want[16..20].copy_from_slice(&[0xFE, 0xFF, 0xFF, 0xFF]);
        assert_eq!(f.data(), &want);
        assert_eq!(Message::decode(&f).unwrap(), m);
    }

    #[test]
    fn position_resolution_is_one_picometre() {
        let m = Message::AxisReading(AxisReading {
            node: node(1),
            axis: axis(0),
            seq: 0,
            status: AxisStatus::default(),
            applied_seq: 0,
            position_m: 1.000_000_000_4e-3,
        });
        let Message::AxisReading(back) = Message::decode(&m.encode().unwrap()).unwrap() else {
            panic!()
        };
        assert!((back.position_m - 1.000_000_000_4e-3).abs() <= 0.5e-12);
    }

    #[test]
    fn encode_refuses_a_position_out_of_range() {
        let m = Message::AxisReading(AxisReading {
            node: node(1),
            axis: axis(0),
            seq: 0,
            status: AxisStatus::default(),
            applied_seq: 0,
            position_m: 2.2e-3,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
    }
}
