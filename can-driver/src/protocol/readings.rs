//! The node's sensor readings, sampled at SYNC: one axis per frame (AXIS_READING, the
//! axis's TPDO) or all axes in one CAN FD frame (PACKED_READINGS, `0x3C0 + node`), with
//! the statusword and status bits of an axis. Byte layouts in the [module docs](super).

use core::fmt;

use super::wire::{Fixed, check_reserved, decode_mask, le_i32, le_u16};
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

/// Status flags of one axis: derived from AXIS_READING's statusword ([`Statusword::status`]),
/// carried as they are in PACKED_READINGS `Status_i`.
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

/// The CiA 402 statusword of an axis (`0x6041 + 0x800·a`), as its TPDO carries it: the
/// drive state and CiA 402's bits, with flexstage's mode- and manufacturer-specific bits.
///
/// | Bit | Meaning (CiA 402 Table 30 and §6.2) | flexstage's use |
/// |-----|-------------------------------------|-----------------|
/// | 0–3, 5, 6 | ready to switch on, switched on, operation enabled, fault, quick stop, switch on disabled | the drive state |
/// | 4   | voltage enabled | the output is driven |
/// | 7   | warning | 0 |
/// | 8   | manufacturer-specific | **sensor valid** |
/// | 9   | remote | 1 (the controlword is processed) |
/// | 10  | target reached | the output is at its target |
/// | 11  | internal limit active | **voltage limit**: the command in effect was clamped |
/// | 12  | operation-mode specific | **slew limit** (cyclic voltage mode): the output is still ramping to the command |
/// | 13  | operation-mode specific | **sensor over-range** |
/// | 14  | manufacturer-specific | **watchdog expired** |
/// | 15  | manufacturer-specific | reserved, 0 |
///
/// [`Statusword::status`] derives the flexstage status flags ([`AxisStatus`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Statusword(pub u16);

impl Statusword {
    /// Bit 2, operation enabled: set in Operation enabled, Quick stop active and Fault
    /// reaction active (the output is driven or ramping).
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    /// Bit 3, fault: set in Fault reaction active and Fault.
    pub const FAULT: u16 = 1 << 3;
    /// Bit 8: the position sensor reading is valid.
    pub const SENSOR_VALID: u16 = 1 << 8;
    /// Bit 11, internal limit active: the command in effect was clamped at a voltage limit.
    pub const VOLTAGE_LIMIT: u16 = 1 << 11;
    /// Bit 12: the output is slew-rate limited (still ramping to the command).
    pub const SLEW_LIMIT: u16 = 1 << 12;
    /// Bit 13: the position is beyond the sensor's calibrated range.
    pub const SENSOR_OVERRANGE: u16 = 1 << 13;
    /// Bit 14: the command watchdog expired.
    pub const WATCHDOG_EXPIRED: u16 = 1 << 14;
    /// Bit 15, reserved.
    pub const RESERVED: u16 = 1 << 15;

    /// Quick stop active: `xxxx xxxx x0x0 0111` (mask `0x6F`, CiA 402 Table 30).
    pub const fn quick_stop_active(self) -> bool {
        self.0 & 0x6F == 0x07
    }

    /// Fault reaction active: `xxxx xxxx x0xx 1111` (mask `0x4F`).
    pub const fn fault_reaction_active(self) -> bool {
        self.0 & 0x4F == 0x0F
    }

    /// The status flags: OUTPUT_ENABLED is bit 2, AXIS_FAULT bit 3, SAFE_STOP quick stop
    /// active or fault reaction active, the others their bits above.
    pub fn status(self) -> AxisStatus {
        let w = self.0;
        let mut s = 0u8;
        let bit = |mask: u16, flag: u8| if w & mask != 0 { flag } else { 0 };
        s |= bit(Self::SENSOR_VALID, AxisStatus::SENSOR_VALID);
        s |= bit(Self::OPERATION_ENABLED, AxisStatus::OUTPUT_ENABLED);
        s |= bit(Self::VOLTAGE_LIMIT, AxisStatus::VOLTAGE_LIMIT);
        s |= bit(Self::SLEW_LIMIT, AxisStatus::SLEW_LIMIT);
        s |= bit(Self::SENSOR_OVERRANGE, AxisStatus::SENSOR_OVERRANGE);
        s |= bit(Self::FAULT, AxisStatus::AXIS_FAULT);
        if self.quick_stop_active() || self.fault_reaction_active() {
            s |= AxisStatus::SAFE_STOP;
        }
        s |= bit(Self::WATCHDOG_EXPIRED, AxisStatus::WATCHDOG_EXPIRED);
        AxisStatus(s)
    }

    /// A statusword whose [`status`](Self::status) is `status`, with the drive state the
    /// flags imply and the bits flexstage's node sets in it (voltage enabled with the
    /// output, remote): Fault reaction active `0x021F`, Fault `0x0228`, Quick stop active
    /// `0x0217`, Operation enabled `0x0237`, else Switch on disabled `0x0240`; the
    /// flag bits on top. For test doubles and tools that speak in flags; where the flags
    /// hold no drive state (OUTPUT_ENABLED with AXIS_FAULT but no SAFE_STOP) the state is
    /// Fault reaction active.
    pub fn from_status(status: AxisStatus) -> Self {
        let has = |flag: u8| status.0 & flag != 0;
        let state = if has(AxisStatus::AXIS_FAULT) {
            if has(AxisStatus::OUTPUT_ENABLED) || has(AxisStatus::SAFE_STOP) {
                0x021F
            } else {
                0x0228
            }
        } else if has(AxisStatus::SAFE_STOP) {
            0x0217
        } else if has(AxisStatus::OUTPUT_ENABLED) {
            0x0237
        } else {
            0x0240
        };
        let mut w = state;
        let bit = |flag: u8, mask: u16| if has(flag) { mask } else { 0 };
        w |= bit(AxisStatus::SENSOR_VALID, Self::SENSOR_VALID);
        w |= bit(AxisStatus::VOLTAGE_LIMIT, Self::VOLTAGE_LIMIT);
        w |= bit(AxisStatus::SLEW_LIMIT, Self::SLEW_LIMIT);
        w |= bit(AxisStatus::SENSOR_OVERRANGE, Self::SENSOR_OVERRANGE);
        w |= bit(AxisStatus::WATCHDOG_EXPIRED, Self::WATCHDOG_EXPIRED);
        Self(w)
    }
}

/// One axis's sensor reading: its TPDO (axis *a*: TPDO *a+1*, [`MessageKind::axis_base`]),
/// sampled at SYNC.
///
/// [`MessageKind::axis_base`]: crate::MessageKind::axis_base
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisReading {
    /// The node.
    pub node: NodeId,
    /// The axis.
    pub axis: AxisIndex,
    /// Sequence number of this axis's reading stream (`0x2003`).
    pub seq: u8,
    /// The statusword (`0x6041`).
    pub statusword: Statusword,
    /// Sequence number of the command in effect at the sample (`0x2004`).
    pub applied_seq: u8,
    /// Position actual value (`0x6064`), m (1 pm steps, ±2.147483647 mm).
    pub position_m: f64,
}

impl AxisReading {
    /// The status flags the statusword carries.
    pub fn status(&self) -> AxisStatus {
        self.statusword.status()
    }

    /// The position actual value as `0x6064` holds it, 1 pm steps; refused beyond
    /// ±2.147483647 mm.
    pub fn position_raw(&self) -> Result<i32, Error> {
        Ok(POSITION.encode(self.position_m)? as i32)
    }

    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let raw = self.position_raw()?;
        let mut d = [0u8; 8];
        d[0..2].copy_from_slice(&self.statusword.0.to_le_bytes());
        d[2..6].copy_from_slice(&raw.to_le_bytes());
        d[6] = self.seq;
        d[7] = self.applied_seq;
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, axis: AxisIndex, d: &[u8; 8]) -> Result<Self, Error> {
        let statusword = le_u16(d, 0);
        if statusword & Statusword::RESERVED != 0 {
            return Err(Error::Reserved {
                field: "Statusword",
                raw: u64::from(statusword),
            });
        }
        Ok(Self {
            node,
            axis,
            seq: d[6],
            statusword: Statusword(statusword),
            applied_seq: d[7],
            position_m: POSITION.decode(i64::from(le_i32(d, 2)))?,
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

/// Readings of all axes of a node in one CAN FD frame (`0x3C0 + node`).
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
        // Axis 5 is TPDO6 of node 1: 0x2C0 + 1. Statusword Operation enabled with voltage
        // enabled, remote and target reached (0x0637) and sensor valid (bit 8): 0x0737;
        // 1.5 µm = 1_500_000 pm = 0x0016E360.
        let m = Message::AxisReading(AxisReading {
            node: node(1),
            axis: axis(5),
            seq: 0x10,
            statusword: Statusword(0x0737),
            applied_seq: 0x0F,
            position_m: 1.5e-6,
        });
        assert_eq!(m.encode().unwrap().to_string(), "2C1#370760E31600100F");
        let back = Message::decode(&m.encode().unwrap()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn statusword_flags_follow_cia_402_table_30() {
        let flags = |w: u16| Statusword(w).status().bits();
        let (valid, en, fault, stop) = (
            AxisStatus::SENSOR_VALID,
            AxisStatus::OUTPUT_ENABLED,
            AxisStatus::AXIS_FAULT,
            AxisStatus::SAFE_STOP,
        );
        // Switch on disabled, ready to switch on, switched on: no output.
        assert_eq!(flags(0x0660), 0);
        assert_eq!(flags(0x0621), 0);
        assert_eq!(flags(0x0623), 0);
        // Operation enabled, with sensor valid.
        assert_eq!(flags(0x0737), valid | en);
        // Quick stop active (bit 5 clear): still driven, ramping.
        assert_eq!(flags(0x0217), en | stop);
        // Fault reaction active, then Fault.
        assert_eq!(flags(0x021F), en | fault | stop);
        assert_eq!(flags(0x0628), fault);
        // The flexstage bits 11–14.
        assert_eq!(flags(1 << 11), AxisStatus::VOLTAGE_LIMIT);
        assert_eq!(flags(1 << 12), AxisStatus::SLEW_LIMIT);
        assert_eq!(flags(1 << 13), AxisStatus::SENSOR_OVERRANGE);
        assert_eq!(flags(1 << 14), AxisStatus::WATCHDOG_EXPIRED);
    }

    #[test]
    fn from_status_gives_back_its_flags() {
        for bits in 0..=u8::MAX {
            let s = AxisStatus::from_bits(bits);
            let back = Statusword::from_status(s).status();
            // A safe stop or a fault is a driven drive state; the flags of one always
            // come back whole, and the other five bits as they were.
            let mut want = bits;
            if want & AxisStatus::AXIS_FAULT != 0
                && want & (AxisStatus::OUTPUT_ENABLED | AxisStatus::SAFE_STOP) != 0
            {
                want |= AxisStatus::OUTPUT_ENABLED | AxisStatus::SAFE_STOP;
            } else if want & AxisStatus::SAFE_STOP != 0 {
                want |= AxisStatus::OUTPUT_ENABLED;
            }
            assert_eq!(back.bits(), want, "{bits:#04x}");
        }
    }

    #[test]
    fn a_reading_with_statusword_bit_15_is_refused() {
        let f = Frame::new(
            CanId::standard(0x181).unwrap(),
            &[0, 0x80, 0, 0, 0, 0, 0, 0],
        )
        .unwrap();
        assert_eq!(Message::decode(&f).unwrap_err().kind(), ErrorKind::Reserved);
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
        assert_eq!(f.id().raw(), 0x3C2);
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
            statusword: Statusword::default(),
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
            statusword: Statusword::default(),
            applied_seq: 0,
            position_m: 2.2e-3,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
    }
}
