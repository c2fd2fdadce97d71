//! The flexstage wire protocol: typed messages and their byte layouts.
//!
//! The same layouts are published as `flexstage.dbc` (next to this crate's
//! `Cargo.toml`), and a test keeps the two in agreement. The CAN-ID allocation is in
//! [`crate::ids`].
//!
//! All multi-byte fields are **little-endian** (Intel byte order, as in CANopen). Bytes
//! marked *reserved* are sent as zero; a frame with a non-zero reserved byte or bit is
//! refused with [`ErrorKind::Reserved`](crate::ErrorKind::Reserved). Every message has
//! exactly one data length; any other length is refused with
//! [`ErrorKind::WrongLength`](crate::ErrorKind::WrongLength).
//!
//! Encoding takes SI values (m, V, s, Hz, V/s) as `f64`, rounds to the nearest wire
//! step, and refuses a value outside the field's range with
//! [`Error::OutOfRange`] (naming the field, the value and the limits) or a NaN/infinity
//! with [`Error::NotFinite`]. Nothing is ever saturated.
//!
//! # Fixed-point fields
//!
//! | Field            | Wire type | Step (1 LSB)        | Range                               | Unit |
//! |------------------|-----------|---------------------|-------------------------------------|------|
//! | position         | `i32`     | 1 pm = 1e-12 m      | ±2.147483647 mm (full `i32`)        | m    |
//! | voltage          | `i32`     | 1 µV = 1e-6 V       | −500 V ..= +500 V                   | V    |
//! | loop rate        | `u32`     | 1 Hz                | 1 ..= 100 000 Hz                    | Hz   |
//! | command watchdog | `u32`     | 1 µs                | 100 µs ..= 10 s                     | s    |
//! | heartbeat period / timeout | `u32` | 1 ms          | 1 ms ..= 60 s                       | s    |
//! | slew / ramp rate | `u32`     | 0.01 V/s            | 0.01 ..= 10 000 000 V/s             | V/s  |
//!
//! # NMT (`0x000`, 2 bytes, controller → nodes)
//!
//! | Byte | Field   | Type | Meaning                                                        |
//! |------|---------|------|----------------------------------------------------------------|
//! | 0    | Command | u8   | 0x01 start (→ operational), 0x02 stop, 0x80 enter pre-operational, 0x81 reset node, 0x82 reset communication |
//! | 1    | Node    | u8   | target node id 1–127, 0 = all nodes                            |
//!
//! # SYNC (`0x080`, 4 bytes, controller → nodes)
//!
//! | Byte | Field | Type   | Meaning                                                 |
//! |------|-------|--------|---------------------------------------------------------|
//! | 0–3  | Cycle | u32 LE | cycle counter, +1 per SYNC, wraps at 2³²                |
//!
//! Nodes sample their sensors at SYNC; commands received in cycle *k* apply at SYNC *k+1*.
//!
//! # EMCY (`0x080 + node`, 8 bytes, node → controller)
//!
//! | Byte | Field         | Type   | Meaning                                                     |
//! |------|---------------|--------|-------------------------------------------------------------|
//! | 0–1  | Code          | u16 LE | fault code ([`FaultCode`]); 0x0000 = fault cleared          |
//! | 2    | ErrorRegister | u8     | CANopen error register bits ([`ErrorRegister`]); bit 6 reserved |
//! | 3    | Axis          | u8     | axis 0–5, 0xFF = whole node; other values reserved          |
//! | 4–7  | Data          | u32 LE | code-specific detail                                        |
//!
//! Fault codes are an open set (as in CANopen): a code this version does not name is
//! passed through unchanged, so no fault report is ever dropped.
//!
//! # AXIS_READING (`0x180 + node`, 8 bytes, node → controller)
//!
//! | Byte | Field      | Type   | Meaning                                                  |
//! |------|------------|--------|----------------------------------------------------------|
//! | 0    | Axis       | u8     | axis 0–5                                                 |
//! | 1    | Seq        | u8     | sequence number of this axis's reading stream (wraps)    |
//! | 2    | Status     | u8     | [`AxisStatus`] bits                                       |
//! | 3    | AppliedSeq | u8     | Seq of the command in effect when the sample was taken   |
//! | 4–7  | Position   | i32 LE | position, 1 pm/LSB, ±2.147483647 mm                      |
//!
//! # AXIS_COMMAND (`0x200 + node`, 6 bytes, controller → node)
//!
//! | Byte | Field   | Type   | Meaning                                                   |
//! |------|---------|--------|-----------------------------------------------------------|
//! | 0    | Axis    | u8     | axis 0–5                                                  |
//! | 1    | Seq     | u8     | sequence number of this axis's command stream (wraps)     |
//! | 2–5  | Voltage | i32 LE | amplifier voltage setpoint, 1 µV/LSB, ±500 V              |
//!
//! # PACKED_READINGS (`0x280 + node`, CAN FD, 48 bytes, node → controller)
//!
//! | Byte           | Field       | Type   | Meaning                                      |
//! |----------------|-------------|--------|----------------------------------------------|
//! | 0              | Seq         | u8     | sequence number of the node's packed stream  |
//! | 1              | AxisMask    | u8     | bit *i* set: axis *i* present; bits 6–7 reserved |
//! | 2              | AppliedSeq  | u8     | Seq of the packed command in effect          |
//! | 3              | reserved    |        | 0                                            |
//! | 4 + i (i<6)    | Status_i    | u8     | [`AxisStatus`] of axis *i* (0 if absent)     |
//! | 10–11          | reserved    |        | 0                                            |
//! | 12 + 4i (i<6)  | Position_i  | i32 LE | position of axis *i*, 1 pm/LSB (0 if absent) |
//! | 36–47          | reserved    |        | 0                                            |
//!
//! # PACKED_COMMANDS (`0x300 + node`, CAN FD, 32 bytes, controller → node)
//!
//! | Byte          | Field     | Type   | Meaning                                       |
//! |---------------|-----------|--------|-----------------------------------------------|
//! | 0             | Seq       | u8     | sequence number of the node's packed stream   |
//! | 1             | AxisMask  | u8     | bit *i* set: axis *i* present; bits 6–7 reserved |
//! | 2–3           | reserved  |        | 0                                             |
//! | 4 + 4i (i<6)  | Voltage_i | i32 LE | setpoint of axis *i*, 1 µV/LSB, ±500 V (0 if absent) |
//! | 28–31         | reserved  |        | 0                                             |
//!
//! # CONTROL (`0x400 + node`, 3 bytes, controller → node)
//!
//! | Byte | Field    | Type | Meaning                                                      |
//! |------|----------|------|--------------------------------------------------------------|
//! | 0    | Request  | u8   | 1 enable, 2 disable, 3 safe stop (ramp to rest voltage), 4 fault reset |
//! | 1    | AxisMask | u8   | axes addressed; bits 6–7 reserved                            |
//! | 2    | Token    | u8   | caller's token, echoed in EMCY data if the request is refused |
//!
//! The outcome shows in the node's heartbeat (`Enabled` mask, state); a refused request
//! raises EMCY [`FaultCode::REQUEST_REFUSED`].
//!
//! # CONFIG_WRITE (`0x600 + node`) and CONFIG_ACK (`0x580 + node`), 8 bytes
//!
//! | Byte | Field  | Type        | Meaning                                                   |
//! |------|--------|-------------|-----------------------------------------------------------|
//! | 0    | Param  | u8          | parameter id (multiplexor), table below                   |
//! | 1    | Axis   | u8          | axis 0–5 for per-axis parameters, 0xFF for node parameters |
//! | 2    | Token  | u8          | caller's token, echoed in the acknowledgement             |
//! | 3    | Status | u8          | ACK only: 0 accepted, 1 out of range, 2 not allowed in this state, 3 rejected; reserved (0) in WRITE |
//! | 4–7  | Value  | u32/i32 LE  | value, scale by parameter; ACK: the value now in effect   |
//!
//! | Param | Name             | Scope | Wire type | Step     | Range               |
//! |-------|------------------|-------|-----------|----------|---------------------|
//! | 1     | LoopRate         | node  | u32       | 1 Hz     | 1 ..= 100 000 Hz    |
//! | 2     | CommandWatchdog  | node  | u32       | 1 µs     | 100 µs ..= 10 s     |
//! | 3     | HeartbeatPeriod  | node  | u32       | 1 ms     | 1 ms ..= 60 s       |
//! | 4     | HeartbeatTimeout | node  | u32       | 1 ms     | 1 ms ..= 60 s       |
//! | 5     | VoltageMin       | axis  | i32       | 1 µV     | ±500 V              |
//! | 6     | VoltageMax       | axis  | i32       | 1 µV     | ±500 V              |
//! | 7     | SlewLimit        | axis  | u32       | 0.01 V/s | 0.01 ..= 1e7 V/s    |
//! | 8     | SafeStopRamp     | axis  | u32       | 0.01 V/s | 0.01 ..= 1e7 V/s    |
//! | 9     | RestVoltage      | axis  | i32       | 1 µV     | ±500 V              |
//!
//! A node that receives an unknown parameter id raises EMCY
//! [`FaultCode::REQUEST_REFUSED`] instead of acknowledging.
//!
//! # HEARTBEAT (`0x700 + node`, 4 bytes, every node and the controller)
//!
//! | Byte | Field         | Type | Meaning                                                 |
//! |------|---------------|------|---------------------------------------------------------|
//! | 0    | State         | u8   | 0x00 boot, 0x04 stopped, 0x05 operational, 0x7F pre-operational, 0x08 fault; others reserved |
//! | 1    | Counter       | u8   | +1 per heartbeat (wraps), so missed heartbeats show     |
//! | 2    | Enabled       | u8   | axes whose output stage is enabled; bits 6–7 reserved   |
//! | 3    | ErrorRegister | u8   | CANopen error register bits ([`ErrorRegister`])          |
//!
//! Byte 0 is the CANopen heartbeat state (CiA 301), extended with 0x08 = fault.

use core::fmt;

use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, AxisMask, CanId, MAX_AXES, MessageKind, NodeId};

/// Position step: 1 LSB = 1 pm.
pub const POSITION_LSB_M: f64 = 1e-12;
/// Voltage step: 1 LSB = 1 µV.
pub const VOLTAGE_LSB_V: f64 = 1e-6;
/// Largest voltage magnitude the protocol carries, V.
pub const VOLTAGE_LIMIT_V: f64 = 500.0;
const VOLTAGE_RAW_MAX: i64 = 500_000_000;
/// Slew and ramp rate step: 1 LSB = 0.01 V/s.
pub const RATE_LSB_V_PER_S: f64 = 0.01;

/// The description of one fixed-point field: its name (as the DBC signal), step,
/// raw range and SI unit.
#[derive(Debug, Clone, Copy)]
struct Fixed {
    field: &'static str,
    lsb: f64,
    min_raw: i64,
    max_raw: i64,
    unit: &'static str,
}

impl Fixed {
    fn encode(&self, value: f64) -> Result<i64, Error> {
        if !value.is_finite() {
            return Err(Error::NotFinite {
                field: self.field,
                value,
            });
        }
        let scaled = (value / self.lsb).round();
        // Compare in f64 before converting, so huge values cannot wrap.
        if scaled < self.min_raw as f64 || scaled > self.max_raw as f64 {
            return Err(Error::OutOfRange {
                field: self.field,
                value,
                min: self.min_raw as f64 * self.lsb,
                max: self.max_raw as f64 * self.lsb,
                unit: self.unit,
            });
        }
        Ok(scaled as i64)
    }

    fn decode(&self, raw: i64) -> Result<f64, Error> {
        if raw < self.min_raw || raw > self.max_raw {
            return Err(Error::RawOutOfRange {
                field: self.field,
                raw,
                min: self.min_raw,
                max: self.max_raw,
            });
        }
        Ok(raw as f64 * self.lsb)
    }
}

const fn position(field: &'static str) -> Fixed {
    Fixed {
        field,
        lsb: POSITION_LSB_M,
        min_raw: i32::MIN as i64,
        max_raw: i32::MAX as i64,
        unit: "m",
    }
}

const fn voltage(field: &'static str) -> Fixed {
    Fixed {
        field,
        lsb: VOLTAGE_LSB_V,
        min_raw: -VOLTAGE_RAW_MAX,
        max_raw: VOLTAGE_RAW_MAX,
        unit: "V",
    }
}

const POSITION: Fixed = position("Position");
const VOLTAGE: Fixed = voltage("Voltage");
const POSITION_I: [Fixed; MAX_AXES] = [
    position("Position_0"),
    position("Position_1"),
    position("Position_2"),
    position("Position_3"),
    position("Position_4"),
    position("Position_5"),
];
const VOLTAGE_I: [Fixed; MAX_AXES] = [
    voltage("Voltage_0"),
    voltage("Voltage_1"),
    voltage("Voltage_2"),
    voltage("Voltage_3"),
    voltage("Voltage_4"),
    voltage("Voltage_5"),
];

fn le_u16(d: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([d[o], d[o + 1]])
}
fn le_u32(d: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}
fn le_i32(d: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}

fn check_reserved(field: &'static str, bytes: &[u8]) -> Result<(), Error> {
    match bytes.iter().position(|b| *b != 0) {
        None => Ok(()),
        Some(i) => Err(Error::Reserved {
            field,
            raw: u64::from(bytes[i]),
        }),
    }
}

fn decode_axis(raw: u8) -> Result<AxisIndex, Error> {
    AxisIndex::new(raw).ok_or(Error::RawOutOfRange {
        field: "Axis",
        raw: i64::from(raw),
        min: 0,
        max: MAX_AXES as i64 - 1,
    })
}

fn decode_mask(field: &'static str, raw: u8) -> Result<AxisMask, Error> {
    AxisMask::new(raw).ok_or(Error::Reserved {
        field,
        raw: u64::from(raw),
    })
}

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

    fn decode(raw: u8) -> Result<Self, Error> {
        Self::new(raw).ok_or(Error::Reserved {
            field: "ErrorRegister",
            raw: u64::from(raw),
        })
    }

    fn encode(self) -> Result<u8, Error> {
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
    /// A command frame had the wrong length. Data: the length received.
    pub const PDO_LENGTH: FaultCode = FaultCode(0x8210);
    /// The command watchdog expired; the axis is ramping to rest. Data: silence in µs.
    pub const COMMAND_WATCHDOG: FaultCode = FaultCode(0xFF01);
    /// The measured position left the allowed stroke. Data: position in pm (i32).
    pub const STROKE_LIMIT: FaultCode = FaultCode(0xFF02);
    /// A CONTROL or CONFIG_WRITE request was refused. Data: byte 0 = request or
    /// parameter id, byte 1 = token.
    pub const REQUEST_REFUSED: FaultCode = FaultCode(0xFF03);

    /// The name of a code this version defines.
    pub const fn name(self) -> Option<&'static str> {
        Some(match self.0 {
            0x0000 => "no fault",
            0x1000 => "generic fault",
            0x2310 => "over-current",
            0x3210 => "supply over-voltage",
            0x4210 => "over-temperature",
            0x7300 => "sensor fault",
            0x8110 => "CAN overrun",
            0x8130 => "heartbeat timeout",
            0x8140 => "recovered from bus-off",
            0x8210 => "PDO length error",
            0xFF01 => "command watchdog expired",
            0xFF02 => "stroke limit",
            0xFF03 => "request refused",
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

/// NMT commands (CiA 301 command specifiers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum NmtCommand {
    /// 0x01: start remote node (→ operational).
    Start = 0x01,
    /// 0x02: stop remote node (→ stopped; outputs ramp to rest).
    Stop = 0x02,
    /// 0x80: enter pre-operational (configuration allowed, no motion).
    EnterPreOperational = 0x80,
    /// 0x81: reset node.
    ResetNode = 0x81,
    /// 0x82: reset communication.
    ResetCommunication = 0x82,
}

impl NmtCommand {
    fn decode(raw: u8) -> Result<Self, Error> {
        Ok(match raw {
            0x01 => Self::Start,
            0x02 => Self::Stop,
            0x80 => Self::EnterPreOperational,
            0x81 => Self::ResetNode,
            0x82 => Self::ResetCommunication,
            _ => {
                return Err(Error::Reserved {
                    field: "Command",
                    raw: u64::from(raw),
                });
            }
        })
    }
}

/// Node state, in HEARTBEAT byte 0 (CANopen values plus 0x08 = fault).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum NodeState {
    /// 0x00: booting (the boot-up heartbeat).
    Boot = 0x00,
    /// 0x04: stopped; outputs at rest, only NMT is served.
    Stopped = 0x04,
    /// 0x05: operational; commands are applied.
    Operational = 0x05,
    /// 0x08: fault; outputs at rest until a fault reset.
    Fault = 0x08,
    /// 0x7F: pre-operational; configuration allowed, no motion.
    PreOperational = 0x7F,
}

impl NodeState {
    fn decode(raw: u8) -> Result<Self, Error> {
        Ok(match raw {
            0x00 => Self::Boot,
            0x04 => Self::Stopped,
            0x05 => Self::Operational,
            0x08 => Self::Fault,
            0x7F => Self::PreOperational,
            _ => {
                return Err(Error::Reserved {
                    field: "State",
                    raw: u64::from(raw),
                });
            }
        })
    }

    /// A short lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Boot => "boot",
            Self::Stopped => "stopped",
            Self::Operational => "operational",
            Self::Fault => "fault",
            Self::PreOperational => "pre-operational",
        }
    }
}

/// CONTROL requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ControlRequest {
    /// 1: enable the output stage of the axes.
    Enable = 1,
    /// 2: disable the output stage (output to rest voltage immediately).
    Disable = 2,
    /// 3: safe stop: ramp to the rest voltage at the configured ramp rate, then hold.
    SafeStop = 3,
    /// 4: clear latched faults of the axes.
    FaultReset = 4,
}

impl ControlRequest {
    fn decode(raw: u8) -> Result<Self, Error> {
        Ok(match raw {
            1 => Self::Enable,
            2 => Self::Disable,
            3 => Self::SafeStop,
            4 => Self::FaultReset,
            _ => {
                return Err(Error::Reserved {
                    field: "Request",
                    raw: u64::from(raw),
                });
            }
        })
    }

    /// A short lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Enable => "enable",
            Self::Disable => "disable",
            Self::SafeStop => "safe-stop",
            Self::FaultReset => "fault-reset",
        }
    }
}

/// Status of a CONFIG_ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum AckStatus {
    /// 0: accepted; the value is in effect.
    Accepted = 0,
    /// 1: the value is outside what this node supports; the old value stays.
    OutOfRange = 1,
    /// 2: not allowed in the node's current state (e.g. operational); the old value stays.
    WrongState = 2,
    /// 3: rejected for another reason; the old value stays.
    Rejected = 3,
}

impl AckStatus {
    fn decode(raw: u8) -> Result<Self, Error> {
        Ok(match raw {
            0 => Self::Accepted,
            1 => Self::OutOfRange,
            2 => Self::WrongState,
            3 => Self::Rejected,
            _ => {
                return Err(Error::Reserved {
                    field: "Status",
                    raw: u64::from(raw),
                });
            }
        })
    }

    /// A short lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Accepted => "accepted",
            Self::OutOfRange => "out-of-range",
            Self::WrongState => "wrong-state",
            Self::Rejected => "rejected",
        }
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

const NODE_AXIS: u8 = 0xFF;

const fn fx(
    field: &'static str,
    lsb: f64,
    min_raw: i64,
    max_raw: i64,
    unit: &'static str,
) -> Fixed {
    Fixed {
        field,
        lsb,
        min_raw,
        max_raw,
        unit,
    }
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
            1 => fx("LoopRate", 1.0, 1, 100_000, "Hz"),
            2 => fx("CommandWatchdog", 1e-6, 100, 10_000_000, "s"),
            3 => fx("HeartbeatPeriod", 1e-3, 1, 60_000, "s"),
            4 => fx("HeartbeatTimeout", 1e-3, 1, 60_000, "s"),
            5 => fx("VoltageMin", VOLTAGE_LSB_V, -V, V, "V"),
            6 => fx("VoltageMax", VOLTAGE_LSB_V, -V, V, "V"),
            7 => fx("SlewLimit", RATE_LSB_V_PER_S, 1, 1_000_000_000, "V/s"),
            8 => fx("SafeStopRamp", RATE_LSB_V_PER_S, 1, 1_000_000_000, "V/s"),
            _ => fx("RestVoltage", VOLTAGE_LSB_V, -V, V, "V"),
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

/// NMT node control (`0x000`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nmt {
    /// The command.
    pub command: NmtCommand,
    /// The node addressed; `None` = all nodes (wire value 0).
    pub target: Option<NodeId>,
}

/// SYNC (`0x080`): starts a control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sync {
    /// Cycle counter, +1 per SYNC, wraps at 2³².
    pub cycle: u32,
}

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

/// One axis's voltage command (`0x200 + node`), applied at the next SYNC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisCommand {
    /// The node.
    pub node: NodeId,
    /// The axis.
    pub axis: AxisIndex,
    /// Sequence number of this axis's command stream.
    pub seq: u8,
    /// Amplifier voltage setpoint, V (1 µV steps, ±500 V).
    pub voltage_v: f64,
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

/// Commands for all axes of a node in one CAN FD frame (`0x300 + node`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackedCommands {
    /// The node.
    pub node: NodeId,
    /// Sequence number of the node's packed command stream.
    pub seq: u8,
    /// Voltage setpoints by axis index, V (1 µV steps, ±500 V); `None` = axis not commanded.
    pub voltages_v: [Option<f64>; MAX_AXES],
}

/// Enable / disable / safe-stop / fault-reset request (`0x400 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Control {
    /// The node.
    pub node: NodeId,
    /// The request.
    pub request: ControlRequest,
    /// The axes addressed.
    pub axes: AxisMask,
    /// Caller's token.
    pub token: u8,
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

/// Heartbeat / node state (`0x700 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// The producing node.
    pub node: NodeId,
    /// Its state.
    pub state: NodeState,
    /// Heartbeat counter, +1 per heartbeat (wraps).
    pub counter: u8,
    /// Axes whose output stage is enabled.
    pub enabled: AxisMask,
    /// Error register.
    pub error_register: ErrorRegister,
}

/// Identifies one sequence-numbered stream, for [`crate::SequenceTracker`] bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StreamId {
    /// The message kind.
    pub kind: MessageKind,
    /// The node.
    pub node: NodeId,
    /// The axis, for per-axis streams.
    pub axis: Option<AxisIndex>,
}

/// Any protocol message.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Message {
    /// NMT node control.
    Nmt(Nmt),
    /// SYNC.
    Sync(Sync),
    /// Fault / emergency.
    Emergency(Emergency),
    /// Per-axis reading.
    AxisReading(AxisReading),
    /// Per-axis command.
    AxisCommand(AxisCommand),
    /// CAN FD packed readings.
    PackedReadings(PackedReadings),
    /// CAN FD packed commands.
    PackedCommands(PackedCommands),
    /// Enable / disable / safe-stop / fault-reset.
    Control(Control),
    /// Configuration write.
    ConfigWrite(ConfigWrite),
    /// Configuration acknowledgement.
    ConfigAck(ConfigAck),
    /// Heartbeat.
    Heartbeat(Heartbeat),
}

macro_rules! impl_from {
    ($($t:ident),*) => {$(
        impl From<$t> for Message {
            fn from(m: $t) -> Self {
                Message::$t(m)
            }
        }
    )*};
}
impl_from!(
    Nmt,
    Sync,
    Emergency,
    AxisReading,
    AxisCommand,
    PackedReadings,
    PackedCommands,
    Control,
    ConfigWrite,
    ConfigAck,
    Heartbeat
);

/// Checks the frame format and length of `kind` and returns the data as an array.
fn payload<const N: usize>(frame: &Frame, kind: MessageKind) -> Result<&[u8; N], Error> {
    if frame.is_fd() != kind.is_fd() {
        return Err(Error::WrongFrameFormat {
            message: kind.name(),
            expected_fd: kind.is_fd(),
        });
    }
    frame.data().try_into().map_err(|_| Error::WrongLength {
        message: kind.name(),
        expected: N,
        got: frame.len(),
    })
}

fn require_node(node: Option<NodeId>, id: CanId) -> Result<NodeId, Error> {
    node.ok_or(Error::UnknownId { id })
}

impl Message {
    /// The message kind.
    pub const fn kind(&self) -> MessageKind {
        match self {
            Message::Nmt(_) => MessageKind::Nmt,
            Message::Sync(_) => MessageKind::Sync,
            Message::Emergency(_) => MessageKind::Emergency,
            Message::AxisReading(_) => MessageKind::AxisReading,
            Message::AxisCommand(_) => MessageKind::AxisCommand,
            Message::PackedReadings(_) => MessageKind::PackedReadings,
            Message::PackedCommands(_) => MessageKind::PackedCommands,
            Message::Control(_) => MessageKind::Control,
            Message::ConfigWrite(_) => MessageKind::ConfigWrite,
            Message::ConfigAck(_) => MessageKind::ConfigAck,
            Message::Heartbeat(_) => MessageKind::Heartbeat,
        }
    }

    /// The node the CAN id names; `None` for NMT and SYNC.
    pub const fn node(&self) -> Option<NodeId> {
        Some(match self {
            Message::Nmt(_) | Message::Sync(_) => return None,
            Message::Emergency(m) => m.node,
            Message::AxisReading(m) => m.node,
            Message::AxisCommand(m) => m.node,
            Message::PackedReadings(m) => m.node,
            Message::PackedCommands(m) => m.node,
            Message::Control(m) => m.node,
            Message::ConfigWrite(m) => m.node,
            Message::ConfigAck(m) => m.node,
            Message::Heartbeat(m) => m.node,
        })
    }

    /// The CAN id this message is sent with.
    pub const fn can_id(&self) -> CanId {
        match self.node() {
            Some(n) => self.kind().can_id(n),
            None => self.kind().can_id(NodeId::DEFAULT),
        }
    }

    /// The sequence-numbered stream this message belongs to, and its number: axis
    /// commands and readings (per node and axis), packed commands and readings (per
    /// node), and heartbeats (per node, the counter).
    pub const fn sequence(&self) -> Option<(StreamId, u8)> {
        let (node, axis, seq) = match self {
            Message::AxisReading(m) => (m.node, Some(m.axis), m.seq),
            Message::AxisCommand(m) => (m.node, Some(m.axis), m.seq),
            Message::PackedReadings(m) => (m.node, None, m.seq),
            Message::PackedCommands(m) => (m.node, None, m.seq),
            Message::Heartbeat(m) => (m.node, None, m.counter),
            _ => return None,
        };
        Some((
            StreamId {
                kind: self.kind(),
                node,
                axis,
            },
            seq,
        ))
    }

    /// Encodes into a frame. CAN FD kinds give CAN FD frames with bit-rate switching.
    pub fn encode(&self) -> Result<Frame, Error> {
        let id = self.can_id();
        match self {
            Message::Nmt(m) => Frame::new(id, &[m.command as u8, m.target.map_or(0, NodeId::get)]),
            Message::Sync(m) => Frame::new(id, &m.cycle.to_le_bytes()),
            Message::Emergency(m) => {
                let mut d = [0u8; 8];
                d[0..2].copy_from_slice(&m.code.0.to_le_bytes());
                d[2] = m.error_register.encode()?;
                d[3] = m.axis.map_or(NODE_AXIS, AxisIndex::get);
                d[4..8].copy_from_slice(&m.data.to_le_bytes());
                Frame::new(id, &d)
            }
            Message::AxisReading(m) => {
                let raw = POSITION.encode(m.position_m)? as i32;
                let mut d = [0u8; 8];
                d[0] = m.axis.get();
                d[1] = m.seq;
                d[2] = m.status.bits();
                d[3] = m.applied_seq;
                d[4..8].copy_from_slice(&raw.to_le_bytes());
                Frame::new(id, &d)
            }
            Message::AxisCommand(m) => {
                let raw = VOLTAGE.encode(m.voltage_v)? as i32;
                let mut d = [0u8; 6];
                d[0] = m.axis.get();
                d[1] = m.seq;
                d[2..6].copy_from_slice(&raw.to_le_bytes());
                Frame::new(id, &d)
            }
            Message::PackedReadings(m) => {
                let mut d = [0u8; 48];
                let mut mask = AxisMask::NONE;
                for (i, axis) in AxisIndex::all().enumerate() {
                    if let Some(s) = m.samples[i] {
                        let raw = POSITION_I[i].encode(s.position_m)? as i32;
                        mask = mask.with(axis);
                        d[4 + i] = s.status.bits();
                        d[12 + 4 * i..16 + 4 * i].copy_from_slice(&raw.to_le_bytes());
                    }
                }
                d[0] = m.seq;
                d[1] = mask.bits();
                d[2] = m.applied_seq;
                Frame::new_fd(id, &d, true)
            }
            Message::PackedCommands(m) => {
                let mut d = [0u8; 32];
                let mut mask = AxisMask::NONE;
                for (i, axis) in AxisIndex::all().enumerate() {
                    if let Some(v) = m.voltages_v[i] {
                        let raw = VOLTAGE_I[i].encode(v)? as i32;
                        mask = mask.with(axis);
                        d[4 + 4 * i..8 + 4 * i].copy_from_slice(&raw.to_le_bytes());
                    }
                }
                d[0] = m.seq;
                d[1] = mask.bits();
                Frame::new_fd(id, &d, true)
            }
            Message::Control(m) => Frame::new(id, &[m.request as u8, m.axes.bits(), m.token]),
            Message::ConfigWrite(m) => {
                let mut d = [0u8; 8];
                m.parameter.encode_into(&mut d)?;
                d[2] = m.token;
                Frame::new(id, &d)
            }
            Message::ConfigAck(m) => {
                let mut d = [0u8; 8];
                m.parameter.encode_into(&mut d)?;
                d[2] = m.token;
                d[3] = m.status as u8;
                Frame::new(id, &d)
            }
            Message::Heartbeat(m) => Frame::new(
                id,
                &[
                    m.state as u8,
                    m.counter,
                    m.enabled.bits(),
                    m.error_register.encode()?,
                ],
            ),
        }
    }

    /// Decodes a frame. Never panics; every malformed frame gives a typed [`Error`].
    pub fn decode(frame: &Frame) -> Result<Message, Error> {
        let id = frame.id();
        let Some((kind, node)) = MessageKind::classify(id) else {
            return Err(Error::UnknownId { id });
        };
        Ok(match kind {
            MessageKind::Nmt => {
                let d = payload::<2>(frame, kind)?;
                let command = NmtCommand::decode(d[0])?;
                let target = match d[1] {
                    0 => None,
                    raw => Some(NodeId::new(raw).ok_or(Error::RawOutOfRange {
                        field: "Node",
                        raw: i64::from(raw),
                        min: 0,
                        max: i64::from(NodeId::MAX),
                    })?),
                };
                Message::Nmt(Nmt { command, target })
            }
            MessageKind::Sync => {
                let d = payload::<4>(frame, kind)?;
                Message::Sync(Sync {
                    cycle: le_u32(d, 0),
                })
            }
            MessageKind::Emergency => {
                let node = require_node(node, id)?;
                let d = payload::<8>(frame, kind)?;
                let axis = match d[3] {
                    NODE_AXIS => None,
                    raw => Some(AxisIndex::new(raw).ok_or(Error::Reserved {
                        field: "Axis",
                        raw: u64::from(raw),
                    })?),
                };
                Message::Emergency(Emergency {
                    node,
                    code: FaultCode(le_u16(d, 0)),
                    error_register: ErrorRegister::decode(d[2])?,
                    axis,
                    data: le_u32(d, 4),
                })
            }
            MessageKind::AxisReading => {
                let node = require_node(node, id)?;
                let d = payload::<8>(frame, kind)?;
                Message::AxisReading(AxisReading {
                    node,
                    axis: decode_axis(d[0])?,
                    seq: d[1],
                    status: AxisStatus(d[2]),
                    applied_seq: d[3],
                    position_m: POSITION.decode(i64::from(le_i32(d, 4)))?,
                })
            }
            MessageKind::AxisCommand => {
                let node = require_node(node, id)?;
                let d = payload::<6>(frame, kind)?;
                Message::AxisCommand(AxisCommand {
                    node,
                    axis: decode_axis(d[0])?,
                    seq: d[1],
                    voltage_v: VOLTAGE.decode(i64::from(le_i32(d, 2)))?,
                })
            }
            MessageKind::PackedReadings => {
                let node = require_node(node, id)?;
                let d = payload::<48>(frame, kind)?;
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
                Message::PackedReadings(PackedReadings {
                    node,
                    seq: d[0],
                    applied_seq: d[2],
                    samples,
                })
            }
            MessageKind::PackedCommands => {
                let node = require_node(node, id)?;
                let d = payload::<32>(frame, kind)?;
                let mask = decode_mask("AxisMask", d[1])?;
                check_reserved("reserved", &d[2..4])?;
                check_reserved("reserved", &d[28..32])?;
                let mut voltages_v = [None; MAX_AXES];
                for (i, axis) in AxisIndex::all().enumerate() {
                    let raw = le_i32(d, 4 + 4 * i);
                    if mask.contains(axis) {
                        voltages_v[i] = Some(VOLTAGE_I[i].decode(i64::from(raw))?);
                    } else if raw != 0 {
                        return Err(Error::Reserved {
                            field: VOLTAGE_I[i].field,
                            raw: u64::from(raw as u32),
                        });
                    }
                }
                Message::PackedCommands(PackedCommands {
                    node,
                    seq: d[0],
                    voltages_v,
                })
            }
            MessageKind::Control => {
                let node = require_node(node, id)?;
                let d = payload::<3>(frame, kind)?;
                Message::Control(Control {
                    node,
                    request: ControlRequest::decode(d[0])?,
                    axes: decode_mask("AxisMask", d[1])?,
                    token: d[2],
                })
            }
            MessageKind::ConfigWrite => {
                let node = require_node(node, id)?;
                let d = payload::<8>(frame, kind)?;
                check_reserved("reserved", &d[3..4])?;
                Message::ConfigWrite(ConfigWrite {
                    node,
                    token: d[2],
                    parameter: Parameter::decode_from(d)?,
                })
            }
            MessageKind::ConfigAck => {
                let node = require_node(node, id)?;
                let d = payload::<8>(frame, kind)?;
                Message::ConfigAck(ConfigAck {
                    node,
                    token: d[2],
                    status: AckStatus::decode(d[3])?,
                    parameter: Parameter::decode_from(d)?,
                })
            }
            MessageKind::Heartbeat => {
                let node = require_node(node, id)?;
                let d = payload::<4>(frame, kind)?;
                Message::Heartbeat(Heartbeat {
                    node,
                    state: NodeState::decode(d[0])?,
                    counter: d[1],
                    enabled: decode_mask("Enabled", d[2])?,
                    error_register: ErrorRegister::decode(d[3])?,
                })
            }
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

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }
    fn axis(a: u8) -> AxisIndex {
        AxisIndex::new(a).unwrap()
    }

    #[test]
    fn axis_command_bytes() {
        // 12.345678 V = 12_345_678 µV = 0x00BC614E.
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(2),
            seq: 7,
            voltage_v: 12.345678,
        });
        let f = m.encode().unwrap();
        assert_eq!(f.to_string(), "201#02074E61BC00");
        // -1 µV = 0xFFFFFFFF.
        let m = Message::AxisCommand(AxisCommand {
            node: node(3),
            axis: axis(0),
            seq: 255,
            voltage_v: -1e-6,
        });
        assert_eq!(m.encode().unwrap().to_string(), "203#00FFFFFFFFFF");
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
    fn sync_heartbeat_nmt_emcy_bytes() {
        let s = Message::Sync(Sync { cycle: 0x01020304 });
        assert_eq!(s.encode().unwrap().to_string(), "080#04030201");
        let h = Message::Heartbeat(Heartbeat {
            node: node(0x22),
            state: NodeState::Operational,
            counter: 9,
            enabled: AxisMask::ALL,
            error_register: ErrorRegister::new(0).unwrap(),
        });
        assert_eq!(h.encode().unwrap().to_string(), "722#05093F00");
        let n = Message::Nmt(Nmt {
            command: NmtCommand::Start,
            target: None,
        });
        assert_eq!(n.encode().unwrap().to_string(), "000#0100");
        let e = Message::Emergency(Emergency {
            node: node(1),
            code: FaultCode::COMMAND_WATCHDOG,
            error_register: ErrorRegister::new(0x81).unwrap(),
            axis: None,
            data: 1000,
        });
        assert_eq!(e.encode().unwrap().to_string(), "081#01FF81FFE8030000");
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
    fn packed_commands_layout() {
        let m = Message::PackedCommands(PackedCommands {
            node: node(1),
            seq: 3,
            voltages_v: [Some(1e-6), None, Some(-1e-6), None, None, Some(500.0)],
        });
        let f = m.encode().unwrap();
        assert!(f.is_fd());
        let mut want = [0u8; 32];
        want[0] = 3;
        want[1] = 0b10_0101;
        want[4] = 1; // axis 0: +1 µV
        want[12..16].copy_from_slice(&[0xFF; 4]); // axis 2: -1 µV
        want[24..28].copy_from_slice(&[0x00, 0x65, 0xCD, 0x1D]); // axis 5: 500_000_000 µV
        assert_eq!(f.data(), &want);
        assert_eq!(Message::decode(&f).unwrap(), m);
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
    fn encode_refuses_out_of_range_naming_field_value_and_limit() {
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(0),
            seq: 0,
            voltage_v: 500.1,
        });
        let e = m.encode().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        assert_eq!(
            e.to_string(),
            "Voltage = 500.1 V is outside its range [-500, 500] V"
        );
        let m = Message::AxisReading(AxisReading {
            node: node(1),
            axis: axis(0),
            seq: 0,
            status: AxisStatus::default(),
            applied_seq: 0,
            position_m: 2.2e-3,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(0),
            seq: 0,
            voltage_v: f64::NAN,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::NotFinite);
        let m = Message::ConfigWrite(ConfigWrite {
            node: node(1),
            token: 0,
            parameter: Parameter::CommandWatchdog { timeout_s: 50e-6 },
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::OutOfRange);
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

    fn frame(id: u16, data: &[u8]) -> Frame {
        Frame::new(CanId::standard(id).unwrap(), data).unwrap()
    }

    #[test]
    fn decode_errors_are_typed() {
        let k = |f: Frame| Message::decode(&f).unwrap_err().kind();
        assert_eq!(k(frame(0x100, &[])), ErrorKind::UnknownId);
        assert_eq!(k(frame(0x180, &[0; 8])), ErrorKind::UnknownId);
        assert_eq!(k(frame(0x181, &[0; 7])), ErrorKind::WrongLength);
        assert_eq!(
            k(frame(0x181, &[6, 0, 0, 0, 0, 0, 0, 0])),
            ErrorKind::OutOfRange
        );
        // 500.000001 V = 500_000_001 µV = 0x1DCD6501.
        assert_eq!(
            k(frame(0x201, &[0, 0, 0x01, 0x65, 0xCD, 0x1D])),
            ErrorKind::OutOfRange
        );
        assert_eq!(k(frame(0x701, &[0x06, 0, 0, 0])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x701, &[0x05, 0, 0x40, 0])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x701, &[0x05, 0, 0, 0x40])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x401, &[5, 1, 0])), ErrorKind::Reserved);
        assert_eq!(
            k(frame(0x601, &[10, 0xFF, 0, 0, 1, 0, 0, 0])),
            ErrorKind::Reserved
        );
        assert_eq!(
            k(frame(0x601, &[1, 0, 0, 0, 1, 0, 0, 0])),
            ErrorKind::Reserved
        );
        assert_eq!(
            k(frame(0x601, &[1, 0xFF, 0, 1, 1, 0, 0, 0])),
            ErrorKind::Reserved
        );
        assert_eq!(
            k(frame(0x601, &[1, 0xFF, 0, 0, 0, 0, 0, 0])),
            ErrorKind::OutOfRange
        );
        assert_eq!(
            k(frame(0x581, &[1, 0xFF, 0, 4, 1, 0, 0, 0])),
            ErrorKind::Reserved
        );
        assert_eq!(
            k(frame(0x081, &[0, 0, 0, 6, 0, 0, 0, 0])),
            ErrorKind::Reserved
        );
        assert_eq!(k(frame(0x000, &[0x03, 0])), ErrorKind::Reserved);
        assert_eq!(k(frame(0x000, &[0x01, 0x80])), ErrorKind::OutOfRange);
        // Packed commands in a classical frame, and axis data outside the mask.
        assert_eq!(k(frame(0x301, &[0; 8])), ErrorKind::WrongFrameFormat);
        let id = CanId::standard(0x301).unwrap();
        let mut d = [0u8; 32];
        d[1] = 0x01;
        d[8] = 1;
        assert_eq!(k(Frame::new_fd(id, &d, true).unwrap()), ErrorKind::Reserved);
        // A classical message in an FD frame.
        let id = CanId::standard(0x181).unwrap();
        assert_eq!(
            k(Frame::new_fd(id, &[0; 8], true).unwrap()),
            ErrorKind::WrongFrameFormat
        );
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
