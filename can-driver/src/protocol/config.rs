//! Configuration parameters: what the controller sets on a node before a run, each held by
//! one object of the node's dictionary and written by SDO (CiA 301 expedited download, see
//! [`crate::sdo`]). The object, its type and its step:
//!
//! | Parameter        | Object                 | Type | Step       | Range                |
//! |------------------|------------------------|------|------------|----------------------|
//! | LoopRate         | `0x5000:00`            | u32  | 1 Hz       | 1 ..= 100 000 Hz     |
//! | CommandWatchdog  | `0x5001:00`            | u32  | 1 µs       | 100 µs ..= 10 s      |
//! | HeartbeatPeriod  | `0x1017:00`            | u16  | 1 ms       | 1 ms ..= 60 s        |
//! | HeartbeatTimeout | `0x1016:01`            | u32  | 1 ms in bits 0–15; the controller's node id (127) in bits 16–23 | 1 ms ..= 60 s |
//! | VoltageMin       | `0x2002 + 0x800·a:01`  | i32  | 1 µV       | ±500 V               |
//! | VoltageMax       | `0x2002 + 0x800·a:02`  | i32  | 1 µV       | ±500 V               |
//! | SlewLimit        | `0x2002 + 0x800·a:03`  | u32  | 0.01 V/s   | 0.01 ..= 1e7 V/s     |
//! | SafeStopRamp     | `0x2002 + 0x800·a:04`  | u32  | 0.01 V/s   | 0.01 ..= 1e7 V/s     |
//! | RestVoltage      | `0x2002 + 0x800·a:05`  | i32  | 1 µV       | ±500 V               |

use super::wire::{Fixed, RATE_LSB_V_PER_S, VOLTAGE_LSB_V, VOLTAGE_RAW_MAX};
use crate::dictionary::axis_index;
use crate::errors::Error;
use crate::ids::{AxisIndex, NodeId};
use crate::sdo::ObjectAddress;

/// A configuration parameter with its value, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parameter {
    /// 1: control loop (SYNC) rate, Hz; 1 Hz steps, 1 ..= 100 000 Hz.
    LoopRate {
        /// Rate, Hz.
        rate_hz: f64,
    },
    /// 2: time without a command after which the node safe-stops, s; 1 µs steps, 100 µs ..= 10 s.
    CommandWatchdog {
        /// Timeout, s.
        timeout_s: f64,
    },
    /// 3: period of the node's heartbeat, s; 1 ms steps, 1 ms ..= 60 s.
    HeartbeatPeriod {
        /// Period, s.
        period_s: f64,
    },
    /// 4: silence of the controller's heartbeat after which the node safe-stops, s;
    /// 1 ms steps, 1 ms ..= 60 s.
    HeartbeatTimeout {
        /// Timeout, s.
        timeout_s: f64,
    },
    /// 5: lower amplifier voltage limit of an axis, V; 1 µV steps, ±500 V.
    VoltageMin {
        /// The axis.
        axis: AxisIndex,
        /// Limit, V.
        voltage_v: f64,
    },
    /// 6: upper amplifier voltage limit of an axis, V; 1 µV steps, ±500 V.
    VoltageMax {
        /// The axis.
        axis: AxisIndex,
        /// Limit, V.
        voltage_v: f64,
    },
    /// 7: output slew-rate limit of an axis, V/s; 0.01 V/s steps, 0.01 ..= 1e7 V/s.
    SlewLimit {
        /// The axis.
        axis: AxisIndex,
        /// Rate, V/s.
        rate_v_per_s: f64,
    },
    /// 8: ramp rate of a safe stop, V/s; 0.01 V/s steps, 0.01 ..= 1e7 V/s.
    SafeStopRamp {
        /// The axis.
        axis: AxisIndex,
        /// Rate, V/s.
        rate_v_per_s: f64,
    },
    /// 9: rest voltage of an axis (safe-stop target), V; 1 µV steps, ±500 V.
    RestVoltage {
        /// The axis.
        axis: AxisIndex,
        /// Voltage, V.
        voltage_v: f64,
    },
}

impl Parameter {
    /// The parameter's row in the table of the module docs, 1 ..= 9.
    pub const fn id(&self) -> u8 {
        match self {
            Self::LoopRate { .. } => 1,
            Self::CommandWatchdog { .. } => 2,
            Self::HeartbeatPeriod { .. } => 3,
            Self::HeartbeatTimeout { .. } => 4,
            Self::VoltageMin { .. } => 5,
            Self::VoltageMax { .. } => 6,
            Self::SlewLimit { .. } => 7,
            Self::SafeStopRamp { .. } => 8,
            Self::RestVoltage { .. } => 9,
        }
    }

    /// The axis of a per-axis parameter.
    pub const fn axis(&self) -> Option<AxisIndex> {
        match self {
            Self::VoltageMin { axis, .. }
            | Self::VoltageMax { axis, .. }
            | Self::SlewLimit { axis, .. }
            | Self::SafeStopRamp { axis, .. }
            | Self::RestVoltage { axis, .. } => Some(*axis),
            _ => None,
        }
    }

    /// The value in SI units (Hz, s, V or V/s).
    pub const fn value(&self) -> f64 {
        match self {
            Self::LoopRate { rate_hz } => *rate_hz,
            Self::CommandWatchdog { timeout_s } | Self::HeartbeatTimeout { timeout_s } => {
                *timeout_s
            }
            Self::HeartbeatPeriod { period_s } => *period_s,
            Self::VoltageMin { voltage_v, .. }
            | Self::VoltageMax { voltage_v, .. }
            | Self::RestVoltage { voltage_v, .. } => *voltage_v,
            Self::SlewLimit { rate_v_per_s, .. } | Self::SafeStopRamp { rate_v_per_s, .. } => {
                *rate_v_per_s
            }
        }
    }

    /// The parameter's name as the DBC signal.
    pub const fn name(&self) -> &'static str {
        Self::field(self.id()).field
    }

    /// The SI unit of the value.
    pub const fn unit(&self) -> &'static str {
        Self::field(self.id()).unit
    }

    const fn field(id: u8) -> Fixed {
        const V: i64 = VOLTAGE_RAW_MAX;
        match id {
            1 => Fixed::new("LoopRate", 1.0, 1, 100_000, "Hz"),
            2 => Fixed::new("CommandWatchdog", 1e-6, 100, 10_000_000, "s"),
            3 => Fixed::new("HeartbeatPeriod", 1e-3, 1, 60_000, "s"),
            4 => Fixed::new("HeartbeatTimeout", 1e-3, 1, 60_000, "s"),
            5 => Fixed::new("VoltageMin", VOLTAGE_LSB_V, -V, V, "V"),
            6 => Fixed::new("VoltageMax", VOLTAGE_LSB_V, -V, V, "V"),
            7 => Fixed::new("SlewLimit", RATE_LSB_V_PER_S, 1, 1_000_000_000, "V/s"),
            8 => Fixed::new("SafeStopRamp", RATE_LSB_V_PER_S, 1, 1_000_000_000, "V/s"),
            _ => Fixed::new("RestVoltage", VOLTAGE_LSB_V, -V, V, "V"),
        }
    }

    const fn is_signed(id: u8) -> bool {
        matches!(id, 5 | 6 | 9)
    }

    /// The object that holds the parameter.
    pub const fn address(&self) -> ObjectAddress {
        let (index, sub) = match self {
            Self::LoopRate { .. } => (0x5000, 0),
            Self::CommandWatchdog { .. } => (0x5001, 0),
            Self::HeartbeatPeriod { .. } => (0x1017, 0),
            Self::HeartbeatTimeout { .. } => (0x1016, 1),
            Self::VoltageMin { axis, .. } => (axis_index(0x2002, axis.get() as usize), 1),
            Self::VoltageMax { axis, .. } => (axis_index(0x2002, axis.get() as usize), 2),
            Self::SlewLimit { axis, .. } => (axis_index(0x2002, axis.get() as usize), 3),
            Self::SafeStopRamp { axis, .. } => (axis_index(0x2002, axis.get() as usize), 4),
            Self::RestVoltage { axis, .. } => (axis_index(0x2002, axis.get() as usize), 5),
        };
        ObjectAddress::new(index, sub)
    }

    /// The value as the bytes of its object (little-endian, in the object's step), for an
    /// SDO download. Refuses a value outside the range with [`Error::OutOfRange`].
    pub fn object_bytes(&self) -> Result<Vec<u8>, Error> {
        let id = self.id();
        let raw = Self::field(id).encode(self.value())?;
        Ok(match self {
            Self::HeartbeatPeriod { .. } => (raw as u16).to_le_bytes().to_vec(),
            Self::HeartbeatTimeout { .. } => {
                let producer = u32::from(NodeId::CONTROLLER.get()) << 16;
                (producer | raw as u32).to_le_bytes().to_vec()
            }
            _ if Self::is_signed(id) => (raw as i32).to_le_bytes().to_vec(),
            _ => (raw as u32).to_le_bytes().to_vec(),
        })
    }

    /// The parameter object `addr` holds, read from its bytes; `None` when `addr` holds no
    /// parameter. A value outside the range, a wrong length, or a heartbeat consumer entry
    /// for another producer than the controller is an error.
    pub fn from_object(addr: ObjectAddress, data: &[u8]) -> Option<Result<Self, Error>> {
        let (id, axis) = Self::at(addr)?;
        Some(Self::read(id, axis, data))
    }

    /// The parameter id and axis of an object address.
    fn at(addr: ObjectAddress) -> Option<(u8, Option<AxisIndex>)> {
        let node_wide = match (addr.index, addr.sub) {
            (0x5000, 0) => Some(1),
            (0x5001, 0) => Some(2),
            (0x1017, 0) => Some(3),
            (0x1016, 1) => Some(4),
            _ => None,
        };
        if let Some(id) = node_wide {
            return Some((id, None));
        }
        let offset = addr.index.checked_sub(0x2002)?;
        let axis = AxisIndex::new(u8::try_from(offset / 0x800).ok()?)?;
        (offset % 0x800 == 0 && (1..=5).contains(&addr.sub)).then_some((4 + addr.sub, Some(axis)))
    }

    fn read(id: u8, axis: Option<AxisIndex>, data: &[u8]) -> Result<Self, Error> {
        let expected = if id == 3 { 2 } else { 4 };
        if data.len() != expected {
            return Err(Error::WrongLength {
                message: Self::field(id).field,
                expected,
                got: data.len(),
            });
        }
        let mut word = [0u8; 4];
        word[..expected].copy_from_slice(data);
        let unsigned = u32::from_le_bytes(word);
        let raw = match id {
            4 => {
                let producer = unsigned >> 16;
                if producer != u32::from(NodeId::CONTROLLER.get()) {
                    return Err(Error::Reserved {
                        field: "HeartbeatProducer",
                        raw: u64::from(producer),
                    });
                }
                i64::from(unsigned & 0xFFFF)
            }
            _ if Self::is_signed(id) => i64::from(unsigned as i32),
            _ => i64::from(unsigned),
        };
        let value = Self::field(id).decode(raw)?;
        let Some(axis) = axis else {
            return Ok(match id {
                1 => Self::LoopRate { rate_hz: value },
                2 => Self::CommandWatchdog { timeout_s: value },
                3 => Self::HeartbeatPeriod { period_s: value },
                _ => Self::HeartbeatTimeout { timeout_s: value },
            });
        };
        Ok(match id {
            5 => Self::VoltageMin {
                axis,
                voltage_v: value,
            },
            6 => Self::VoltageMax {
                axis,
                voltage_v: value,
            },
            7 => Self::SlewLimit {
                axis,
                rate_v_per_s: value,
            },
            8 => Self::SafeStopRamp {
                axis,
                rate_v_per_s: value,
            },
            _ => Self::RestVoltage {
                axis,
                voltage_v: value,
            },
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
    fn axis(a: u8) -> AxisIndex {
        AxisIndex::new(a).unwrap()
    }

    /// Objects and bytes by hand from the table in the module docs.
    #[test]
    fn parameters_as_objects_by_hand() {
        // Loop rate 10 kHz = 0x2710 in 0x5000:00.
        let p = Parameter::LoopRate { rate_hz: 10_000.0 };
        assert_eq!(p.address(), ObjectAddress::new(0x5000, 0));
        assert_eq!(p.object_bytes().unwrap(), [0x10, 0x27, 0, 0]);
        // Watchdog 2 ms = 2000 µs = 0x07D0.
        let p = Parameter::CommandWatchdog { timeout_s: 2e-3 };
        assert_eq!(p.object_bytes().unwrap(), [0xD0, 0x07, 0, 0]);
        // Heartbeat 100 ms in the UNSIGNED16 0x1017.
        let p = Parameter::HeartbeatPeriod { period_s: 0.1 };
        assert_eq!(p.object_bytes().unwrap(), [100, 0]);
        // Controller heartbeat watched for 500 ms = 0x01F4, producer 0x7F: 0x007F_01F4.
        let p = Parameter::HeartbeatTimeout { timeout_s: 0.5 };
        assert_eq!(p.address(), ObjectAddress::new(0x1016, 1));
        assert_eq!(p.object_bytes().unwrap(), [0xF4, 0x01, 0x7F, 0x00]);
        // Voltage min of axis 1: 0x2802:01, -20 V = -20_000_000 µV = 0xFECED300.
        let p = Parameter::VoltageMin {
            axis: axis(1),
            voltage_v: -20.0,
        };
        assert_eq!(p.address(), ObjectAddress::new(0x2802, 1));
        assert_eq!(p.object_bytes().unwrap(), [0x00, 0xD3, 0xCE, 0xFE]);
        // Rest voltage of axis 5: 0x4802:05.
        let p = Parameter::RestVoltage {
            axis: axis(5),
            voltage_v: 1.0,
        };
        assert_eq!(p.address(), ObjectAddress::new(0x4802, 5));
    }

    #[test]
    fn every_parameter_reads_back_from_its_object() {
        let all = [
            Parameter::LoopRate { rate_hz: 2000.0 },
            Parameter::CommandWatchdog { timeout_s: 5e-3 },
            Parameter::HeartbeatPeriod { period_s: 60.0 },
            Parameter::HeartbeatTimeout { timeout_s: 1e-3 },
            Parameter::VoltageMin {
                axis: axis(0),
                voltage_v: -500.0,
            },
            Parameter::VoltageMax {
                axis: axis(2),
                voltage_v: 500.0,
            },
            Parameter::SlewLimit {
                axis: axis(3),
                rate_v_per_s: 0.01,
            },
            Parameter::SafeStopRamp {
                axis: axis(4),
                rate_v_per_s: 1e7,
            },
            Parameter::RestVoltage {
                axis: axis(5),
                voltage_v: -0.000_001,
            },
        ];
        for p in all {
            let bytes = p.object_bytes().unwrap();
            assert_eq!(
                Parameter::from_object(p.address(), &bytes).map(Result::ok),
                Some(Some(p))
            );
        }
        // Objects that hold no parameter, and neighbours of those that do.
        for (index, sub) in [
            (0x2002, 0),
            (0x2002, 6),
            (0x2003, 1),
            (0x1016, 0),
            (0x1017, 1),
            (0x5002, 0),
            (0x5002, 1),
            (0x2001, 1),
            (0x5003, 0),
        ] {
            assert!(
                Parameter::from_object(ObjectAddress::new(index, sub), &[0; 4]).is_none(),
                "0x{index:04X}:{sub}"
            );
        }
        // Axis 6 would be at 0x2002 + 6·0x800 = 0x5002: there is none.
        assert!(
            Parameter::from_object(ObjectAddress::new(0x2002 + 6 * 0x800, 1), &[0; 4]).is_none()
        );
    }

    #[test]
    fn object_values_out_of_range_or_length_are_errors() {
        let rate = ObjectAddress::new(0x5000, 0);
        let kind = |a, d: &[u8]| Parameter::from_object(a, d).unwrap().unwrap_err().kind();
        assert_eq!(kind(rate, &0u32.to_le_bytes()), ErrorKind::OutOfRange);
        assert_eq!(kind(rate, &100_001u32.to_le_bytes()), ErrorKind::OutOfRange);
        assert_eq!(kind(rate, &[1, 0]), ErrorKind::WrongLength);
        assert_eq!(
            kind(ObjectAddress::new(0x1017, 0), &[1, 0, 0, 0]),
            ErrorKind::WrongLength
        );
        // A heartbeat consumer entry for node 0x10 instead of the controller.
        assert_eq!(
            kind(ObjectAddress::new(0x1016, 1), &[0xF4, 0x01, 0x10, 0]),
            ErrorKind::Reserved
        );
        let low = Parameter::CommandWatchdog { timeout_s: 50e-6 };
        assert_eq!(
            low.object_bytes().unwrap_err().kind(),
            ErrorKind::OutOfRange
        );
    }
}
