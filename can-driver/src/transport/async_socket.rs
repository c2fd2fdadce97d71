//! The async SocketCAN transport, on `socketcan::tokio`.
//!
//! [`AsyncSocketCanTransport`] is the counterpart of the blocking
//! [`SocketCanTransport`](super::socket::SocketCanTransport) for code that runs on a tokio
//! runtime: the same [`SocketCanConfig`], the same kernel filters, error frames as
//! [`RxEvent::BusError`] events, receive timestamps
//! (`SO_TIMESTAMPNS` in [`Received::kernel_time`] when kernel timestamps are on) and
//! CAN FD, but `send` and `recv` are `async fn`s that wait in the runtime's reactor
//! (`socketcan::tokio::CanSocket` / `CanFdSocket`, an `AsyncFd` over a non-blocking
//! socket) instead of blocking a thread.
//!
//! It does not implement the blocking [`Transport`](super::Transport) trait. Waking a
//! task through the reactor costs more per frame than a blocking read, so a
//! latency-critical loop on its own thread is better served by the blocking transport.
//!
//! ```no_run
//! # async fn demo() -> Result<(), can_driver::Error> {
//! use can_driver::transport::async_socket::AsyncSocketCanTransport;
//! use can_driver::{Message, SocketCanConfig};
//!
//! let can = AsyncSocketCanTransport::open_with(SocketCanConfig::new("vcan0"))?;
//! let rx = can.recv().await?;
//! if let Some(f) = rx.frame() {
//!     println!("{:?} at {:?}", Message::decode(f), rx.kernel_time);
//! }
//! # Ok(()) }
//! ```

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

use super::Received;
use super::RxEvent;
use super::clock::{Clock, MonotonicClock};
use super::socket::{
    SocketCanConfig, SocketOptionsDyn, apply_filters, configure, from_any, from_classic, io_error,
    open_error, to_any, to_classic, wants_fd,
};
use crate::errors::Error;
use crate::frame::{Frame, ReceiveFilter};
use crate::protocol::Message;

#[derive(Debug)]
enum Sock {
    Classic(socketcan::tokio::CanSocket),
    Fd(socketcan::tokio::CanFdSocket),
}

/// An async SocketCAN transport on the current tokio runtime; see the module docs.
#[derive(Debug)]
pub struct AsyncSocketCanTransport {
    sock: Sock,
    iface: String,
    clock: Arc<dyn Clock>,
    kernel_ts: AtomicBool,
}

impl AsyncSocketCanTransport {
    /// Opens `iface` with default settings ([`SocketCanConfig::new`]).
    pub fn open(iface: &str) -> Result<Self, Error> {
        Self::open_with(SocketCanConfig::new(iface))
    }

    /// Opens and configures a socket registered with the current tokio runtime.
    /// `config.send_timeout` and `config.busy_poll` are not used.
    ///
    /// Outside a tokio runtime this gives [`Error::NoAsyncRuntime`]; a missing
    /// interface (or a kernel without CAN) gives [`Error::InterfaceUnavailable`], whose
    /// message says what to do ([`crate::errors::interface_hint`]).
    ///
    /// # Panics
    ///
    /// If the current runtime was built without I/O (`enable_io`), as tokio's own
    /// sockets do.
    pub fn open_with(config: SocketCanConfig) -> Result<Self, Error> {
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(Error::NoAsyncRuntime);
        }
        let iface = config.iface.clone();
        let sock = if wants_fd(&config)? {
            Sock::Fd(
                socketcan::tokio::CanFdSocket::open(&iface).map_err(|e| open_error(&iface, e))?,
            )
        } else {
            Sock::Classic(
                socketcan::tokio::CanSocket::open(&iface).map_err(|e| open_error(&iface, e))?,
            )
        };
        let kernel_ts = match &sock {
            Sock::Classic(s) => configure(s, &config)?,
            Sock::Fd(s) => configure(s, &config)?,
        };
        Ok(Self {
            sock,
            iface,
            clock: config
                .clock
                .unwrap_or_else(|| Arc::new(MonotonicClock::new())),
            kernel_ts: AtomicBool::new(kernel_ts),
        })
    }

    fn opts(&self) -> &dyn SocketOptionsDyn {
        match &self.sock {
            Sock::Classic(s) => s,
            Sock::Fd(s) => s,
        }
    }

    fn io(&self, during: &'static str, e: io::Error) -> Error {
        io_error(&self.iface, during, e)
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// Whether kernel receive timestamps are on.
    pub fn kernel_timestamps(&self) -> bool {
        self.kernel_ts.load(Ordering::Relaxed)
    }

    /// Whether this transport carries CAN FD frames.
    pub fn supports_fd(&self) -> bool {
        matches!(self.sock, Sock::Fd(_))
    }

    /// The current time on the clock that stamps received items, since the clock's
    /// origin.
    pub fn now(&self) -> Duration {
        self.clock.now()
    }

    /// A short description for logs (`"socketcan vcan0 (async)"`).
    pub fn name(&self) -> String {
        format!(
            "socketcan {}{} (async)",
            self.iface,
            if self.supports_fd() { " (CAN FD)" } else { "" }
        )
    }

    /// Sends one frame, waiting in the reactor while the transmit queue is full (bound
    /// the wait with `tokio::time::timeout`). Fails with
    /// [`ErrorKind::FdUnsupported`](crate::ErrorKind::FdUnsupported) for a CAN FD frame
    /// on a classical-only transport.
    pub async fn send(&self, frame: &Frame) -> Result<(), Error> {
        let r = match &self.sock {
            Sock::Classic(s) => s.write_frame(to_classic(frame, || self.name())?).await,
            Sock::Fd(s) => s.write_frame(&to_any(frame)?).await,
        };
        r.map_err(|e| self.io("sending", e))
    }

    /// Encodes and sends a protocol message.
    pub async fn send_message(&self, message: &Message) -> Result<(), Error> {
        self.send(&message.encode()?).await
    }

    /// Waits for the next received item (bound the wait with `tokio::time::timeout`;
    /// cancelling it loses no frame). With kernel timestamps on, the item carries the
    /// kernel's receive time.
    pub async fn recv(&self) -> Result<Received, Error> {
        let r = self.read().await;
        let timestamp = self.clock.now();
        match r {
            Ok((event, kernel_time)) => Ok(Received {
                event: event?,
                timestamp,
                kernel_time,
            }),
            Err(e) => {
                if e.kind() == io::ErrorKind::InvalidData && self.kernel_timestamps() {
                    // The kernel stopped attaching SO_TIMESTAMPNS: fall back to the
                    // monotonic stamp from now on, and report this read's failure.
                    self.kernel_ts.store(false, Ordering::Relaxed);
                }
                Err(self.io("receiving", e))
            }
        }
    }

    /// The next received item if one is already waiting; never waits. Its
    /// `kernel_time` is `None` (socketcan's non-blocking read has no timestamp).
    pub fn try_recv(&self) -> Result<Option<Received>, Error> {
        let r = match &self.sock {
            Sock::Classic(s) => s.try_read_frame().map(from_classic),
            Sock::Fd(s) => s.try_read_frame().map(from_any),
        };
        let timestamp = self.clock.now();
        match r {
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(self.io("receiving", e)),
            Ok(event) => Ok(Some(Received {
                event: event?,
                timestamp,
                kernel_time: None,
            })),
        }
    }

    /// Replaces the receive filters. An empty list receives no data frames; bus error
    /// events are not filtered.
    pub fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        apply_filters(self.opts(), filters).map_err(|e| self.io("setting receive filters", e))
    }

    async fn read(&self) -> io::Result<(Result<RxEvent, Error>, Option<SystemTime>)> {
        let ts = self.kernel_ts.load(Ordering::Relaxed);
        Ok(match (&self.sock, ts) {
            (Sock::Classic(s), true) => {
                let (f, t) = s.read_frame_with_timestamp().await?;
                (from_classic(f), Some(t))
            }
            (Sock::Classic(s), false) => (from_classic(s.read_frame().await?), None),
            (Sock::Fd(s), true) => {
                let (f, t) = s.read_frame_with_timestamp().await?;
                (from_any(f), Some(t))
            }
            (Sock::Fd(s), false) => (from_any(s.read_frame().await?), None),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::errors::ErrorKind;

    #[test]
    fn outside_a_runtime_is_a_typed_error() {
        let e = AsyncSocketCanTransport::open("vcan0")
            .map(|_| ())
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NoAsyncRuntime, "{e}");
    }

    #[tokio::test]
    async fn missing_interface_says_how_to_create_it() {
        let e = AsyncSocketCanTransport::open("vcan97")
            .map(|_| ())
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InterfaceUnavailable, "{e}");
        assert!(
            e.to_string()
                .contains("sudo ip link add dev vcan97 type vcan"),
            "{e}"
        );
    }
}
