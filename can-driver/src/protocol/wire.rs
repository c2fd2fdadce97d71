//! The wire rules every message family shares: fixed-point fields, little-endian words,
//! reserved bytes, axis and axis-mask bytes, the frame format and length check, and
//! [`byte_enum!`] for the enums carried in one byte.

use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisMask, CanId, MessageKind, NodeId};

/// Position step: 1 LSB = 1 pm.
pub const POSITION_LSB_M: f64 = 1e-12;
/// Voltage step: 1 LSB = 1 µV.
pub const VOLTAGE_LSB_V: f64 = 1e-6;
/// Largest voltage magnitude the protocol carries, V.
pub const VOLTAGE_LIMIT_V: f64 = 500.0;
/// The raw value of [`VOLTAGE_LIMIT_V`], µV.
pub(super) const VOLTAGE_RAW_MAX: i64 = 500_000_000;
/// Slew and ramp rate step: 1 LSB = 0.01 V/s.
pub const RATE_LSB_V_PER_S: f64 = 0.01;

/// The axis byte of a node-wide EMCY or a node parameter.
pub(super) const NODE_AXIS: u8 = 0xFF;

/// The description of one fixed-point field: its name (as the DBC signal), step,
/// raw range and SI unit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Fixed {
    pub(super) field: &'static str,
    lsb: f64,
    min_raw: i64,
    max_raw: i64,
    pub(super) unit: &'static str,
}

impl Fixed {
    /// A field of step `lsb` (in `unit`) and raw range `min_raw ..= max_raw`.
    pub(super) const fn new(
        field: &'static str,
        lsb: f64,
        min_raw: i64,
        max_raw: i64,
        unit: &'static str,
    ) -> Self {
        Self {
            field,
            lsb,
            min_raw,
            max_raw,
            unit,
        }
    }

    /// A position field: 1 pm steps, the full `i32` range, m.
    pub(super) const fn position(field: &'static str) -> Self {
        Self::new(field, POSITION_LSB_M, i32::MIN as i64, i32::MAX as i64, "m")
    }

    /// A voltage field: 1 µV steps, ±500 V.
    pub(super) const fn voltage(field: &'static str) -> Self {
        Self::new(field, VOLTAGE_LSB_V, -VOLTAGE_RAW_MAX, VOLTAGE_RAW_MAX, "V")
    }

    /// The raw value of `value` (in the field's SI unit), rounded to the nearest step.
    pub(super) fn encode(&self, value: f64) -> Result<i64, Error> {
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

    /// The value (in the field's SI unit) of `raw`.
    pub(super) fn decode(&self, raw: i64) -> Result<f64, Error> {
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

pub(super) fn le_u16(d: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([d[o], d[o + 1]])
}
pub(super) fn le_u32(d: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}
pub(super) fn le_i32(d: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}

pub(super) fn check_reserved(field: &'static str, bytes: &[u8]) -> Result<(), Error> {
    match bytes.iter().position(|b| *b != 0) {
        None => Ok(()),
        Some(i) => Err(Error::Reserved {
            field,
            raw: u64::from(bytes[i]),
        }),
    }
}

pub(super) fn decode_mask(field: &'static str, raw: u8) -> Result<AxisMask, Error> {
    AxisMask::new(raw).ok_or(Error::Reserved {
        field,
        raw: u64::from(raw),
    })
}

/// Checks the frame format and length of `kind` and returns the data as an array.
pub(super) fn payload<const N: usize>(frame: &Frame, kind: MessageKind) -> Result<&[u8; N], Error> {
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

pub(super) fn require_node(node: Option<NodeId>, id: CanId) -> Result<NodeId, Error> {
    node.ok_or(Error::UnknownId { id })
}

/// An enum carried in one byte, written once: each variant with its wire value and,
/// optionally, its short lower-case name.
///
/// Defines the enum (`#[repr(u8)]`, so `value as u8` encodes it), a private
/// `decode(raw: u8)` that refuses any other value with [`Error::Reserved`] naming
/// `field`, and, when every variant has a name, `pub const fn name(self)`.
macro_rules! byte_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident (field $field:literal) {
            $($(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal,)+
        }
    ) => {
        $crate::protocol::wire::byte_enum! {
            $(#[$meta])*
            pub enum $name (field $field) {
                $($(#[$vmeta])* $variant = $value,)+
            }
        }

        impl $name {
            /// A short lower-case name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $text,)+
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        pub enum $name:ident (field $field:literal) {
            $($(#[$vmeta:meta])* $variant:ident = $value:literal,)+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $value,)+
        }

        impl $name {
            fn decode(raw: u8) -> Result<Self, $crate::errors::Error> {
                match raw {
                    $($value => Ok(Self::$variant),)+
                    _ => Err($crate::errors::Error::Reserved {
                        field: $field,
                        raw: u64::from(raw),
                    }),
                }
            }
        }
    };
}
pub(super) use byte_enum;
