//! One abstraction over the SocketCAN transport and the in-process bus.
//!
//! Code above this layer holds a `Box<dyn Transport>` (or `Arc<dyn Transport>`) and
//! cannot tell which transport it has: both carry the same [`Frame`]s byte for byte,
//! apply [`ReceiveFilter`]s with the same semantics, report controller errors as
//! [`BusError`] events, and stamp every received item with the time of the
//! transport's [`Clock`].
//!
//! All methods take `&self`, so one transport can be shared between a sending and a
//! receiving thread. The calls block the calling thread (at most for the given
//! timeout). From async code use the async SocketCAN transport
//! [`async_socket::AsyncSocketCanTransport`], or run the blocking transport on a thread
//! of its own (`std::thread::spawn`): [`socket::SocketCanTransport`] refuses to block
//! any thread of a tokio runtime, `spawn_blocking` threads included, with
//! [`Error::InsideAsyncRuntime`] (tokio cannot tell them apart), while the in-process
//! bus also works from `tokio::task::spawn_blocking`.

#[cfg(feature = "tokio")]
pub mod async_socket;
pub mod bus_error;
pub mod clock;
pub mod inproc;
pub mod sdo;
pub mod socket;

use std::time::{Duration, SystemTime};

use crate::errors::Error;
use crate::frame::{Frame, ReceiveFilter};
use crate::ids::CanId;
use crate::protocol::Message;

pub use bus_error::{BusError, BusErrorKind};
pub use clock::{Clock, ManualClock, MonotonicClock};

/// What a transport received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxEvent {
    /// A data frame (classical or CAN FD).
    Frame(Frame),
    /// A controller / bus error report (bus-off, error-passive, overflow, …).
    BusError(BusError),
    /// A remote-transmission-request frame (not used by the protocol; reported so it is
    /// not silently hidden).
    Remote {
        /// Its id.
        id: CanId,
        /// Its requested data length code.
        dlc: u8,
    },
}

/// A received item with its receive timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    /// What was received.
    pub event: RxEvent,
    /// Receive time on the transport's [`Clock`] (see [`Transport::now`]):
    /// for SocketCAN the monotonic clock read right after the read returned; for the
    /// in-process bus the (real or simulated) time at which the frame arrived.
    pub timestamp: Duration,
    /// The kernel's socket-layer receive time (`SO_TIMESTAMPNS`, wall clock), when the
    /// transport has it: SocketCAN `recv_timeout` (and the async transport's `recv`) on a
    /// socket with kernel timestamps on. `None` for the in-process bus and for SocketCAN
    /// `try_recv`.
    pub kernel_time: Option<SystemTime>,
}

impl Received {
    /// The data frame, if this is one.
    pub fn frame(&self) -> Option<&Frame> {
        match &self.event {
            RxEvent::Frame(f) => Some(f),
            _ => None,
        }
    }
}

/// A CAN transport: SocketCAN ([`socket::SocketCanTransport`]) or an endpoint of the
/// in-process bus ([`inproc::BusEndpoint`]).
pub trait Transport: Send + Sync {
    /// Sends one frame. Fails with [`ErrorKind::FdUnsupported`](crate::ErrorKind::FdUnsupported)
    /// for a CAN FD frame on a classical-only transport, and with
    /// [`ErrorKind::Timeout`](crate::ErrorKind::Timeout) if the transmit queue stays full.
    fn send(&self, frame: &Frame) -> Result<(), Error>;

    /// Waits up to `timeout` for the next received item; `Ok(None)` if none came.
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error>;

    /// The next received item if one is already waiting; never blocks.
    fn try_recv(&self) -> Result<Option<Received>, Error>;

    /// Replaces the receive filters. An empty list receives no data frames; bus error
    /// events are not filtered.
    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error>;

    /// Whether this transport carries CAN FD frames.
    fn supports_fd(&self) -> bool;

    /// The current time on the clock that stamps received items.
    fn now(&self) -> Duration;

    /// A short description for logs (`"socketcan vcan0 (FD)"`, `"in-process bus #2"`).
    fn name(&self) -> String;

    /// Encodes and sends a protocol message.
    fn send_message(&self, message: &Message) -> Result<(), Error> {
        self.send(&message.encode()?)
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn send(&self, frame: &Frame) -> Result<(), Error> {
        (**self).send(frame)
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error> {
        (**self).recv_timeout(timeout)
    }
    fn try_recv(&self) -> Result<Option<Received>, Error> {
        (**self).try_recv()
    }
    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        (**self).set_filters(filters)
    }
    fn supports_fd(&self) -> bool {
        (**self).supports_fd()
    }
    fn now(&self) -> Duration {
        (**self).now()
    }
    fn name(&self) -> String {
        (**self).name()
    }
}

impl<T: Transport + ?Sized> Transport for std::sync::Arc<T> {
    fn send(&self, frame: &Frame) -> Result<(), Error> {
        (**self).send(frame)
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error> {
        (**self).recv_timeout(timeout)
    }
    fn try_recv(&self) -> Result<Option<Received>, Error> {
        (**self).try_recv()
    }
    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        (**self).set_filters(filters)
    }
    fn supports_fd(&self) -> bool {
        (**self).supports_fd()
    }
    fn now(&self) -> Duration {
        (**self).now()
    }
    fn name(&self) -> String {
        (**self).name()
    }
}
