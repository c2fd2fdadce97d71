//! Errors of the codec and the transports.
//!
//! Every fallible function of this crate returns [`Error`]. Code that reacts to a
//! class of failure (drop the frame, count a gap, reopen the socket) matches on
//! [`Error::kind`] rather than on the variant, so new detail can be added without
//! breaking callers.

use std::io;
use std::sync::Arc;

use crate::ids::CanId;

/// A coarse, stable classification of an [`Error`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The CAN id is not part of the protocol.
    UnknownId,
    /// The frame's data length does not match the message layout.
    WrongLength,
    /// A classical frame where CAN FD was required, or the other way round.
    WrongFrameFormat,
    /// A value lies outside its field's range (encode: SI value; decode: raw value).
    OutOfRange,
    /// A value is NaN or infinite.
    NotFinite,
    /// A reserved value, bit or byte is used.
    Reserved,
    /// Sequence numbers skipped: frames were lost.
    SequenceGap,
    /// The same sequence number arrived twice in a row.
    SequenceDuplicate,
    /// A sequence number older than the last one arrived (reordered or stale).
    SequenceStale,
    /// A frame could not be built (too long, invalid CAN FD length).
    InvalidFrame,
    /// A CAN FD frame on a transport without CAN FD.
    FdUnsupported,
    /// The CAN interface does not exist or the kernel has no CAN support.
    InterfaceUnavailable,
    /// An operating-system I/O error.
    Io,
    /// An operation did not complete within its time limit.
    Timeout,
    /// The other side of an in-process bus is gone.
    Closed,
    /// A blocking transport call was made from inside an async runtime.
    InsideAsyncRuntime,
    /// An async transport was opened outside a tokio runtime.
    NoAsyncRuntime,
    /// An argument is invalid (for example a zero bit rate).
    InvalidArgument,
}

/// The shell commands that create the virtual CAN interface `vcan0` on Linux.
pub const VCAN_HINT: &str = "create it with: sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0";

/// What to do about a missing or unusable interface named `iface`: for a virtual interface
/// (`vcan…`) the commands that create it, for any other the command that brings a CAN adapter
/// up with its bit rate (1 Mbit/s, the protocol's default arbitration rate).
pub fn interface_hint(iface: &str) -> String {
    if iface.starts_with("vcan") {
        format!(
            "create it with: sudo modprobe vcan && sudo ip link add dev {iface} type vcan && \
             sudo ip link set up {iface}"
        )
    } else {
        format!(
            "check that the CAN adapter is connected and its driver loaded (`ip link show {iface}`), \
             then bring it up with its bit rate: sudo ip link set {iface} up type can bitrate 1000000 \
             (for a virtual bus use a vcan interface, e.g. --iface vcan0)"
        )
    }
}

/// How to make `iface` carry CAN FD frames: the MTU for a `vcan…` interface, the data bit rate
/// and `fd on` for a hardware adapter.
pub fn fd_hint(iface: &str) -> String {
    if iface.starts_with("vcan") {
        format!("sudo ip link set {iface} mtu 72")
    } else {
        format!(
            "sudo ip link set {iface} down && \
             sudo ip link set {iface} up type can bitrate 1000000 dbitrate 5000000 fd on"
        )
    }
}

/// Errors of this crate.
#[derive(Debug, Clone, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The CAN id is not part of the protocol.
    #[error("unknown CAN id {id}")]
    UnknownId {
        /// The id received.
        id: CanId,
    },
    /// The frame's data length does not match the message layout.
    #[error("{message}: wrong data length {got} bytes, expected {expected}")]
    WrongLength {
        /// Message name as in the DBC.
        message: &'static str,
        /// Expected length in bytes.
        expected: usize,
        /// Received length in bytes.
        got: usize,
    },
    /// Classical frame where CAN FD is required, or the other way round.
    #[error("{message}: expected a {} frame, got a {} frame", fd_name(*.expected_fd), fd_name(!*.expected_fd))]
    WrongFrameFormat {
        /// Message name as in the DBC.
        message: &'static str,
        /// Whether the message must travel in a CAN FD frame.
        expected_fd: bool,
    },
    /// An SI value outside the field's range (encode side).
    #[error("{field} = {value} {unit} is outside its range [{min}, {max}] {unit}")]
    OutOfRange {
        /// Field name as in the DBC signal.
        field: &'static str,
        /// The value given, in `unit`.
        value: f64,
        /// Smallest allowed value, in `unit`.
        min: f64,
        /// Largest allowed value, in `unit`.
        max: f64,
        /// SI unit of `value`, `min` and `max`.
        unit: &'static str,
    },
    /// A raw wire value outside the field's range (decode side).
    #[error("{field}: raw value {raw} is outside its range [{min}, {max}]")]
    RawOutOfRange {
        /// Field name as in the DBC signal.
        field: &'static str,
        /// The raw integer received.
        raw: i64,
        /// Smallest allowed raw value.
        min: i64,
        /// Largest allowed raw value.
        max: i64,
    },
    /// An SI value that is NaN or infinite.
    #[error("{field} = {value} is not a finite number")]
    NotFinite {
        /// Field name as in the DBC signal.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A reserved value, bit or byte is used.
    #[error("{field}: reserved value {raw:#x}")]
    Reserved {
        /// Field name (a DBC signal name, or `reserved` for padding bytes).
        field: &'static str,
        /// The raw value received.
        raw: u64,
    },
    /// Sequence numbers skipped.
    #[error("sequence gap: expected {expected}, got {got} ({missed} frames missing)")]
    SequenceGap {
        /// The sequence number expected next.
        expected: u8,
        /// The sequence number received.
        got: u8,
        /// Number of frames missing between the two.
        missed: u8,
    },
    /// The same sequence number twice in a row.
    #[error("duplicate sequence number {seq}")]
    SequenceDuplicate {
        /// The repeated sequence number.
        seq: u8,
    },
    /// A sequence number older than the newest one seen.
    #[error("stale sequence number {got}: {behind} behind the newest ({newest})")]
    SequenceStale {
        /// The newest sequence number seen.
        newest: u8,
        /// The sequence number received.
        got: u8,
        /// How far behind `newest` it is.
        behind: u8,
    },
    /// A frame could not be built.
    #[error("invalid frame: {reason}")]
    InvalidFrame {
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A CAN FD frame on a transport without CAN FD.
    #[error("{transport} does not carry CAN FD frames")]
    FdUnsupported {
        /// Description of the transport.
        transport: String,
    },
    /// The CAN interface does not exist, or the kernel has no CAN support.
    #[error("CAN interface {iface} is unavailable ({source}); {hint}")]
    InterfaceUnavailable {
        /// Interface name.
        iface: String,
        /// Operating-system error.
        source: Arc<io::Error>,
        /// How to create or bring up the interface ([`interface_hint`]).
        hint: String,
    },
    /// An operating-system I/O error.
    #[error("I/O error on {iface} while {during}: {source}")]
    Io {
        /// Interface name.
        iface: String,
        /// What the driver was doing.
        during: &'static str,
        /// Operating-system error.
        source: Arc<io::Error>,
    },
    /// An operation did not complete within its time limit.
    #[error("{operation} timed out after {timeout_s} s")]
    Timeout {
        /// What timed out.
        operation: &'static str,
        /// The limit, in seconds.
        timeout_s: f64,
    },
    /// The in-process bus is gone.
    #[error("the in-process bus is closed")]
    Closed,
    /// A blocking transport call was made from inside an async runtime.
    #[error(
        "blocking CAN transport call made inside an async runtime (spawn_blocking threads count too); call it from a plain std::thread, or use AsyncSocketCanTransport"
    )]
    InsideAsyncRuntime,
    /// An async transport was opened outside a tokio runtime.
    #[error(
        "the async CAN transport needs a tokio runtime with I/O enabled; open it from async code running on one"
    )]
    NoAsyncRuntime,
    /// An invalid argument.
    #[error("invalid argument {name}: {reason}")]
    InvalidArgument {
        /// Argument name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

fn fd_name(fd: bool) -> &'static str {
    if fd { "CAN FD" } else { "classical CAN" }
}

impl Error {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::UnknownId { .. } => ErrorKind::UnknownId,
            Error::WrongLength { .. } => ErrorKind::WrongLength,
            Error::WrongFrameFormat { .. } => ErrorKind::WrongFrameFormat,
            Error::OutOfRange { .. } | Error::RawOutOfRange { .. } => ErrorKind::OutOfRange,
            Error::NotFinite { .. } => ErrorKind::NotFinite,
            Error::Reserved { .. } => ErrorKind::Reserved,
            Error::SequenceGap { .. } => ErrorKind::SequenceGap,
            Error::SequenceDuplicate { .. } => ErrorKind::SequenceDuplicate,
            Error::SequenceStale { .. } => ErrorKind::SequenceStale,
            Error::InvalidFrame { .. } => ErrorKind::InvalidFrame,
            Error::FdUnsupported { .. } => ErrorKind::FdUnsupported,
            Error::InterfaceUnavailable { .. } => ErrorKind::InterfaceUnavailable,
            Error::Io { .. } => ErrorKind::Io,
            Error::Timeout { .. } => ErrorKind::Timeout,
            Error::Closed => ErrorKind::Closed,
            Error::InsideAsyncRuntime => ErrorKind::InsideAsyncRuntime,
            Error::NoAsyncRuntime => ErrorKind::NoAsyncRuntime,
            Error::InvalidArgument { .. } => ErrorKind::InvalidArgument,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hints_follow_the_interface_kind() {
        assert!(interface_hint("vcan1").contains("ip link add dev vcan1 type vcan"));
        assert!(
            interface_hint("can0").contains("sudo ip link set can0 up type can bitrate 1000000")
        );
        assert_eq!(fd_hint("vcan0"), "sudo ip link set vcan0 mtu 72");
        assert!(fd_hint("can1").contains("ip link set can1 up type can bitrate 1000000 dbitrate"));
    }

    #[test]
    fn messages_name_field_value_and_limit() {
        let e = Error::OutOfRange {
            field: "Voltage",
            value: 612.5,
            min: -500.0,
            max: 500.0,
            unit: "V",
        };
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        assert_eq!(
            e.to_string(),
            "Voltage = 612.5 V is outside its range [-500, 500] V"
        );
        let e = Error::WrongFrameFormat {
            message: "PACKED_COMMANDS",
            expected_fd: true,
        };
        assert_eq!(
            e.to_string(),
            "PACKED_COMMANDS: expected a CAN FD frame, got a classical CAN frame"
        );
    }
}
