//! Configuration: CONFIG_WRITE (`0x600 + node`) sets one node or axis parameter,
//! CONFIG_ACK (`0x580 + node`) answers it with the value now in effect. Byte layout and
//! the parameter table in the [module docs](super).

use super::wire::{
    Fixed, NODE_AXIS, RATE_LSB_V_PER_S, VOLTAGE_LSB_V, VOLTAGE_RAW_MAX, byte_enum, check_reserved,
    decode_axis, le_i32, le_u32,
};
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, CanId, NodeId};

byte_enum! {
    /// Status of a CONFIG_ACK.
    pub enum AckStatus (field "Status") {
        /// 0: accepted; the value is in effect.
        Accepted = 0 => "accepted",
        /// 1: the value is outside what this node supports; the old value stays.
        OutOfRange = 1 => "out-of-range",
        /// 2: not allowed in the node's current state (e.g. operational); the old value stays.
        WrongState = 2 => "wrong-state",
        /// 3: rejected for another reason; the old value stays.
        Rejected = 3 => "rejected",
    }
}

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
    /// The parameter id (CONFIG byte 0).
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

    /// Writes bytes 0, 1 and 4–7 of a CONFIG frame.
    fn encode_into(&self, d: &mut [u8; 8]) -> Result<(), Error> {
        let id = self.id();
        let raw = Self::field(id).encode(self.value())?;
        d[0] = id;
        d[1] = self.axis().map_or(NODE_AXIS, AxisIndex::get);
        let word = if Self::is_signed(id) {
            (raw as i32).to_le_bytes()
        } else {
            (raw as u32).to_le_bytes()
        };
        d[4..8].copy_from_slice(&word);
        Ok(())
    }

    /// Reads bytes 0, 1 and 4–7 of a CONFIG frame.
    fn decode_from(d: &[u8; 8]) -> Result<Self, Error> {
        let id = d[0];
        if !(1..=9).contains(&id) {
            return Err(Error::Reserved {
                field: "Param",
                raw: u64::from(id),
            });
        }
        let raw = if Self::is_signed(id) {
            i64::from(le_i32(d, 4))
        } else {
            i64::from(le_u32(d, 4))
        };
        let value = Self::field(id).decode(raw)?;
        let axis_raw = d[1];
        if id <= 4 {
            if axis_raw != NODE_AXIS {
                return Err(Error::Reserved {
                    field: "Axis",
                    raw: u64::from(axis_raw),
                });
            }
            return Ok(match id {
                1 => Self::LoopRate { rate_hz: value },
                2 => Self::CommandWatchdog { timeout_s: value },
                3 => Self::HeartbeatPeriod { period_s: value },
                _ => Self::HeartbeatTimeout { timeout_s: value },
            });
        }
        let axis = decode_axis(axis_raw)?;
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

/// Configuration write (`0x600 + node`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigWrite {
    /// The node.
    pub node: NodeId,
    /// Caller's token, echoed in the [`ConfigAck`].
    pub token: u8,
    /// The parameter and its new value.
    pub parameter: Parameter,
}

impl ConfigWrite {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let mut d = [0u8; 8];
        self.parameter.encode_into(&mut d)?;
        d[2] = self.token;
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 8]) -> Result<Self, Error> {
        check_reserved("reserved", &d[3..4])?;
        Ok(Self {
            node,
            token: d[2],
            parameter: Parameter::decode_from(d)?,
        })
    }
}

/// Configuration acknowledgement (`0x580 + node`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigAck {
    /// The node.
    pub node: NodeId,
    /// The token of the [`ConfigWrite`] answered.
    pub token: u8,
    /// Whether the write was accepted.
    pub status: AckStatus,
    /// The parameter and the value now in effect.
    pub parameter: Parameter,
}

impl ConfigAck {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let mut d = [0u8; 8];
        self.parameter.encode_into(&mut d)?;
        d[2] = self.token;
        d[3] = self.status as u8;
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 8]) -> Result<Self, Error> {
        Ok(Self {
            node,
            token: d[2],
            status: AckStatus::decode(d[3])?,
            parameter: Parameter::decode_from(d)?,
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
    fn config_bytes() {
        // Loop rate 10 kHz = 0x2710, node parameter: axis byte 0xFF.
        let w = Message::ConfigWrite(ConfigWrite {
            node: node(1),
            token: 0xAA,
            parameter: Parameter::LoopRate { rate_hz: 10_000.0 },
        });
        assert_eq!(w.encode().unwrap().to_string(), "601#01FFAA0010270000");
        // Watchdog 2 ms = 2000 µs = 0x07D0.
        let a = Message::ConfigAck(ConfigAck {
            node: node(1),
            token: 0xAB,
            status: AckStatus::WrongState,
            parameter: Parameter::CommandWatchdog { timeout_s: 2e-3 },
        });
        assert_eq!(a.encode().unwrap().to_string(), "581#02FFAB02D0070000");
        // Voltage min of axis 1: -20 V = -20_000_000 µV = 0xFECED300.
        let w = Message::ConfigWrite(ConfigWrite {
            node: node(1),
            token: 1,
            parameter: Parameter::VoltageMin {
                axis: axis(1),
                voltage_v: -20.0,
            },
        });
        assert_eq!(w.encode().unwrap().to_string(), "601#0501010000D3CEFE");
    }

    #[test]
    fn encode_refuses_a_watchdog_below_its_range() {
        let m = Message::ConfigWrite(ConfigWrite {
            node: node(1),
            token: 0,
            parameter: Parameter::CommandWatchdog { timeout_s: 50e-6 },
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
    }
}
