//! CAN controller and bus error events, decoded from SocketCAN error frames.
//!
//! SocketCAN reports controller problems as *error frames* once an error mask is set
//! on the socket (they are off by default). The class bits are in the CAN id and the
//! detail in the data bytes, as defined by `linux/can/error.h`:
//!
//! | Class bit (id) | Meaning              | Detail                                  |
//! |----------------|----------------------|-----------------------------------------|
//! | `0x001`        | TX timeout           |                                         |
//! | `0x002`        | lost arbitration     | `data[0]`: bit number                   |
//! | `0x004`        | controller problem   | `data[1]`: warning / passive / overflow / active |
//! | `0x008`        | protocol violation   | `data[2]`: type, `data[3]`: location    |
//! | `0x010`        | transceiver status   | `data[4]`                               |
//! | `0x020`        | no ACK on transmit   |                                         |
//! | `0x040`        | bus-off              |                                         |
//! | `0x080`        | bus error            |                                         |
//! | `0x100`        | controller restarted |                                         |
//! | `0x200`        | error counters valid | `data[6]`: TX count, `data[7]`: RX count |
//!
//! The in-process bus can inject the same events ([`crate::InProcessBus::inject_bus_error`]).

use std::fmt;

/// Class bit: transmit timeout.
pub const ERR_TX_TIMEOUT: u32 = 0x001;
/// Class bit: lost arbitration.
pub const ERR_LOST_ARBITRATION: u32 = 0x002;
/// Class bit: controller problem (detail in `data[1]`).
pub const ERR_CONTROLLER: u32 = 0x004;
/// Class bit: protocol violation.
pub const ERR_PROTOCOL: u32 = 0x008;
/// Class bit: transceiver status.
pub const ERR_TRANSCEIVER: u32 = 0x010;
/// Class bit: no acknowledgement on transmission.
pub const ERR_NO_ACK: u32 = 0x020;
/// Class bit: bus-off.
pub const ERR_BUS_OFF: u32 = 0x040;
/// Class bit: bus error.
pub const ERR_BUS_ERROR: u32 = 0x080;
/// Class bit: controller restarted.
pub const ERR_RESTARTED: u32 = 0x100;
/// Class bit: error counters in `data[6..8]`.
pub const ERR_COUNTERS: u32 = 0x200;
/// All class bits: the error mask that switches every error report on.
pub const ERR_MASK_ALL: u32 = 0x1FFF_FFFF;

/// Controller detail (`data[1]`): receive buffer overflow.
pub const CTRL_RX_OVERFLOW: u8 = 0x01;
/// Controller detail: transmit buffer overflow.
pub const CTRL_TX_OVERFLOW: u8 = 0x02;
/// Controller detail: receive error warning level reached.
pub const CTRL_RX_WARNING: u8 = 0x04;
/// Controller detail: transmit error warning level reached.
pub const CTRL_TX_WARNING: u8 = 0x08;
/// Controller detail: receive error-passive.
pub const CTRL_RX_PASSIVE: u8 = 0x10;
/// Controller detail: transmit error-passive.
pub const CTRL_TX_PASSIVE: u8 = 0x20;
/// Controller detail: back to error-active.
pub const CTRL_ACTIVE: u8 = 0x40;

/// One condition an error frame reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BusErrorKind {
    /// The controller went bus-off: it no longer transmits or receives until restarted.
    BusOff,
    /// The controller is error-passive (TX or RX error counter ≥ 128).
    ErrorPassive,
    /// An error counter reached the warning level (≥ 96).
    ErrorWarning,
    /// The controller is back to error-active.
    BackToErrorActive,
    /// Frames were lost: the controller's receive buffer overflowed.
    RxOverflow,
    /// The controller's transmit buffer overflowed.
    TxOverflow,
    /// The controller was restarted after bus-off.
    Restarted,
    /// A transmitted frame was not acknowledged (no other node on the bus?).
    NoAck,
    /// A transmission timed out.
    TxTimeout,
    /// Arbitration was lost at the given bit.
    LostArbitration {
        /// Bit position, 0 = unspecified.
        bit: u8,
    },
    /// A protocol violation (stuff, form, bit or CRC error).
    Protocol {
        /// Violation type bits (`data[2]`).
        kind: u8,
        /// Location in the frame (`data[3]`).
        location: u8,
    },
    /// A transceiver fault (`data[4]`).
    Transceiver {
        /// Transceiver status byte.
        status: u8,
    },
    /// A bus error without more detail.
    BusError,
}

impl fmt::Display for BusErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BusOff => f.write_str("bus-off"),
            Self::ErrorPassive => f.write_str("error-passive"),
            Self::ErrorWarning => f.write_str("error-warning"),
            Self::BackToErrorActive => f.write_str("back-to-error-active"),
            Self::RxOverflow => f.write_str("rx-overflow"),
            Self::TxOverflow => f.write_str("tx-overflow"),
            Self::Restarted => f.write_str("restarted"),
            Self::NoAck => f.write_str("no-ack"),
            Self::TxTimeout => f.write_str("tx-timeout"),
            Self::LostArbitration { bit } => write!(f, "lost-arbitration(bit {bit})"),
            Self::Protocol { kind, location } => {
                write!(
                    f,
                    "protocol-violation(type {kind:#04x}, location {location:#04x})"
                )
            }
            Self::Transceiver { status } => write!(f, "transceiver({status:#04x})"),
            Self::BusError => f.write_str("bus-error"),
        }
    }
}

/// A decoded error frame: the raw class bits and data, with accessors per condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BusError {
    class: u32,
    data: [u8; 8],
}

impl BusError {
    /// From the class bits of the error frame's id and its data (missing bytes are 0,
    /// extra bytes ignored).
    pub fn from_raw(class: u32, data: &[u8]) -> Self {
        let mut d = [0u8; 8];
        for (dst, src) in d.iter_mut().zip(data) {
            *dst = *src;
        }
        Self {
            class: class & ERR_MASK_ALL,
            data: d,
        }
    }

    /// A bus-off event.
    pub fn bus_off() -> Self {
        Self::from_raw(ERR_BUS_OFF, &[])
    }

    /// An error-passive event with the TX and RX error counters.
    pub fn error_passive(tx_errors: u8, rx_errors: u8) -> Self {
        let mut d = [0u8; 8];
        d[1] = CTRL_TX_PASSIVE | CTRL_RX_PASSIVE;
        d[6] = tx_errors;
        d[7] = rx_errors;
        Self::from_raw(ERR_CONTROLLER | ERR_COUNTERS, &d)
    }

    /// A receive-overflow (frames lost) event.
    pub fn rx_overflow() -> Self {
        Self::from_raw(ERR_CONTROLLER, &[0, CTRL_RX_OVERFLOW])
    }

    /// The class bits.
    pub const fn class(&self) -> u32 {
        self.class
    }

    /// The eight detail bytes.
    pub const fn data(&self) -> [u8; 8] {
        self.data
    }

    /// Whether the controller went bus-off.
    pub const fn is_bus_off(&self) -> bool {
        self.class & ERR_BUS_OFF != 0
    }

    /// Whether the controller reports error-passive (TX or RX).
    pub const fn is_error_passive(&self) -> bool {
        self.class & ERR_CONTROLLER != 0 && self.data[1] & (CTRL_TX_PASSIVE | CTRL_RX_PASSIVE) != 0
    }

    /// Whether the controller lost received frames.
    pub const fn is_rx_overflow(&self) -> bool {
        self.class & ERR_CONTROLLER != 0 && self.data[1] & CTRL_RX_OVERFLOW != 0
    }

    /// The TX and RX error counters, when the frame carries them.
    pub const fn counters(&self) -> Option<(u8, u8)> {
        if self.class & ERR_COUNTERS != 0 {
            Some((self.data[6], self.data[7]))
        } else {
            None
        }
    }

    /// Every condition this frame reports, most severe first.
    pub fn kinds(&self) -> Vec<BusErrorKind> {
        let c = self.class;
        let ctrl = self.data[1];
        let mut v = Vec::new();
        if c & ERR_BUS_OFF != 0 {
            v.push(BusErrorKind::BusOff);
        }
        if c & ERR_CONTROLLER != 0 {
            if ctrl & (CTRL_TX_PASSIVE | CTRL_RX_PASSIVE) != 0 {
                v.push(BusErrorKind::ErrorPassive);
            }
            if ctrl & (CTRL_TX_WARNING | CTRL_RX_WARNING) != 0 {
                v.push(BusErrorKind::ErrorWarning);
            }
            if ctrl & CTRL_RX_OVERFLOW != 0 {
                v.push(BusErrorKind::RxOverflow);
            }
            if ctrl & CTRL_TX_OVERFLOW != 0 {
                v.push(BusErrorKind::TxOverflow);
            }
            if ctrl & CTRL_ACTIVE != 0 {
                v.push(BusErrorKind::BackToErrorActive);
            }
        }
        if c & ERR_RESTARTED != 0 {
            v.push(BusErrorKind::Restarted);
        }
        if c & ERR_NO_ACK != 0 {
            v.push(BusErrorKind::NoAck);
        }
        if c & ERR_TX_TIMEOUT != 0 {
            v.push(BusErrorKind::TxTimeout);
        }
        if c & ERR_LOST_ARBITRATION != 0 {
            v.push(BusErrorKind::LostArbitration { bit: self.data[0] });
        }
        if c & ERR_PROTOCOL != 0 {
            v.push(BusErrorKind::Protocol {
                kind: self.data[2],
                location: self.data[3],
            });
        }
        if c & ERR_TRANSCEIVER != 0 {
            v.push(BusErrorKind::Transceiver {
                status: self.data[4],
            });
        }
        if c & ERR_BUS_ERROR != 0 {
            v.push(BusErrorKind::BusError);
        }
        v
    }
}

impl fmt::Display for BusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kinds = self.kinds();
        if kinds.is_empty() {
            write!(f, "unspecified error (class {:#x})", self.class)?;
        }
        for (i, k) in kinds.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{k}")?;
        }
        if let Some((tx, rx)) = self.counters() {
            write!(f, " [tx errors {tx}, rx errors {rx}]")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_linux_error_frames() {
        // What the kernel sends when a controller goes error-passive on TX with counters
        // 128/0 (can_change_state: class CRTL|CNT, data[1] = TX_PASSIVE).
        let e = BusError::from_raw(0x204, &[0, 0x20, 0, 0, 0, 0, 128, 0]);
        assert!(e.is_error_passive());
        assert!(!e.is_bus_off());
        assert_eq!(e.counters(), Some((128, 0)));
        assert_eq!(e.kinds(), vec![BusErrorKind::ErrorPassive]);
        assert_eq!(e.to_string(), "error-passive [tx errors 128, rx errors 0]");

        let e = BusError::from_raw(0x040, &[0; 8]);
        assert!(e.is_bus_off());
        assert_eq!(e.to_string(), "bus-off");

        let e = BusError::from_raw(0x004, &[0, 0x01]);
        assert!(e.is_rx_overflow());
        assert_eq!(e, BusError::rx_overflow());
    }
}
