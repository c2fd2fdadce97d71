//! The SocketCAN transport (Linux), on `socketcan` 4.
//!
//! [`SocketCanTransport::open`] binds a blocking `socketcan::CanSocket` (classical) or
//! `socketcan::CanFdSocket` (CAN FD) to an interface and configures it:
//!
//! * **Receive filters** ([`ReceiveFilter`], e.g. [`crate::frame::node_filters`]) are
//!   installed in the kernel (`CAN_RAW_FILTER`), so other nodes' frames never reach
//!   user space.
//! * **Error frames** are switched on (`set_error_filter`, all classes by default):
//!   bus-off, error-passive, warnings, overflows and the rest arrive as
//!   [`RxEvent::BusError`] events, decoded by [`BusError`].
//! * **Receive timestamps**: every item carries the monotonic time read right after the
//!   read returned ([`Received::timestamp`], on the transport's [`Clock`]). With
//!   `kernel_timestamps` on (the default) `SO_TIMESTAMPNS` is enabled and
//!   [`Transport::recv_timeout`] also returns the kernel's socket-layer receive time
//!   ([`Received::kernel_time`], read from the `recvmsg` control message).
//!   [`Transport::try_recv`] (and `recv_timeout` with a zero timeout, and frames caught
//!   by [`SocketCanConfig::busy_poll`]) go through socketcan's poll-then-read path,
//!   which has no timestamp variant, so there `kernel_time` is `None`.
//! * **CAN FD** is used when the interface's MTU is 72 (`ip link set vcan0 mtu 72`), or
//!   required / refused by [`FdMode`].
//!
//! # Blocking I/O without a reactor
//!
//! The [`Transport`] methods are plain blocking socket calls, the same system calls a
//! hand-written raw socket loop makes, so a frame costs no event-loop wake-up:
//!
//! | method | system calls |
//! |--------|--------------|
//! | `recv_timeout` | `ppoll` for the timeout, then `recvmsg` (kernel timestamps on) or `read`, bounded by `SO_RCVTIMEO`; `setsockopt(SO_RCVTIMEO)` only when the timeout differs from the previous call's |
//! | `send` | `write`, bounded by `SO_SNDTIMEO` = [`SocketCanConfig::send_timeout`] |
//! | `try_recv` | `poll` with a zero timeout, then `read` if a frame is waiting |
//!
//! The wait itself is `ppoll`, whose timeout is a high-resolution timer. `SO_RCVTIMEO` alone
//! counts in scheduler ticks: on a `HZ=250` kernel (Debian's) any timeout below a few ticks
//! was measured to wait about 8 ms, so a 400 µs deadline of a 2 kHz loop overshot by 16
//! periods whenever its frame did not come.
//!
//! `SO_RCVTIMEO` is a property of the socket, so the transport is meant for one
//! receiving thread at a time (any number of sending threads): two threads blocked in
//! `recv_timeout` on the same transport share the timeout the later one set, and a
//! `try_recv` that loses a frame to a concurrent receiver between its `poll` and its
//! `read` waits for the next frame up to that timeout.
//!
//! Async code should use [`AsyncSocketCanTransport`](super::async_socket::AsyncSocketCanTransport),
//! built on `socketcan::tokio`, or a plain thread. The blocking methods called from any
//! thread of a tokio runtime (`spawn_blocking` threads included: tokio cannot tell them
//! apart) refuse to block it: `recv_timeout` gives [`Error::InsideAsyncRuntime`], and
//! `send` then writes without waiting and gives [`Error::InsideAsyncRuntime`] only if
//! the transmit queue is full. `try_recv` never blocks and works everywhere.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

use std::os::fd::AsFd;

use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFilter, CanFrame, EmbeddedFrame, ExtendedId,
    Frame as _, Id, Socket, SocketOptions, StandardId,
};

use super::bus_error::{BusError, ERR_MASK_ALL};
use super::clock::{Clock, MonotonicClock};
use super::{Received, RxEvent, Transport};
use crate::errors::{Error, fd_hint, interface_hint};
use crate::frame::{Frame, ReceiveFilter};
use crate::ids::CanId;

const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// MTU of a CAN FD capable SocketCAN interface (`sizeof(struct canfd_frame)`).
pub const CANFD_MTU: u32 = 72;
/// `sizeof(struct can_frame)`, bytes.
const CAN_MTU_BYTES: usize = 16;
/// `sizeof(struct canfd_frame)`, bytes.
const CANFD_MTU_BYTES: usize = 72;
/// `canfd_frame.flags`: bit-rate switch.
const CANFD_BRS: u8 = 0x01;
/// `canfd_frame.flags`: this is a CAN FD frame.
const CANFD_FDF: u8 = 0x04;
/// The kernel's socket timeouts have microsecond resolution (`struct timeval`), and a
/// zero `timeval` means "no timeout": anything shorter than this counts as expired.
const MIN_SOCKET_TIMEOUT: Duration = Duration::from_micros(1);

/// Whether to use CAN FD.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FdMode {
    /// Classical CAN only.
    Off,
    /// CAN FD if the interface's MTU is 72, else classical. The default.
    #[default]
    Auto,
    /// CAN FD; opening fails if the interface is not CAN FD capable.
    Require,
}

/// Settings of a [`SocketCanTransport`] (and of an
/// [`AsyncSocketCanTransport`](super::async_socket::AsyncSocketCanTransport)).
#[derive(Debug, Clone)]
pub struct SocketCanConfig {
    /// Interface name, e.g. `"vcan0"` or `"can0"`.
    pub iface: String,
    /// CAN FD use. Default [`FdMode::Auto`].
    pub fd: FdMode,
    /// Receive filters. Default: accept all.
    pub filters: Vec<ReceiveFilter>,
    /// Error classes to report (`linux/can/error.h` class bits). Default all
    /// ([`ERR_MASK_ALL`]); 0 switches error frames off.
    pub error_mask: u32,
    /// Request kernel receive timestamps (`SO_TIMESTAMPNS`). Default `true`.
    pub kernel_timestamps: bool,
    /// Whether this socket also receives the frames it sends. Default `false`.
    pub recv_own_msgs: bool,
    /// How long `send` waits for room in a full transmit queue (`SO_SNDTIMEO`).
    /// Zero: never wait. Default 100 ms. The async transport does not use it (bound its
    /// `send` with `tokio::time::timeout`).
    pub send_timeout: Duration,
    /// Kernel receive buffer size to request, bytes (`SO_RCVBUFFORCE` when permitted,
    /// else `SO_RCVBUF`, which the kernel caps at `net.core.rmem_max`). A CAN frame
    /// takes about 1 KiB of buffer, so the default 4 MiB absorbs bursts of a few
    /// thousand frames. `None` keeps the kernel default (about 200 frames).
    pub recv_buffer_bytes: Option<usize>,
    /// Before its blocking read, `recv_timeout` polls the socket without blocking for
    /// up to this long (busy-polling: lower wake-up latency, one core kept busy).
    /// Frames caught while busy-polling carry no `kernel_time`. Default 0 (off). The
    /// async transport does not use it.
    pub busy_poll: Duration,
    /// The clock that stamps received items. Default: a new [`MonotonicClock`].
    pub clock: Option<Arc<dyn Clock>>,
}

impl SocketCanConfig {
    /// Defaults for `iface`.
    pub fn new(iface: impl Into<String>) -> Self {
        Self {
            iface: iface.into(),
            fd: FdMode::Auto,
            filters: vec![ReceiveFilter::accept_all()],
            error_mask: ERR_MASK_ALL,
            kernel_timestamps: true,
            recv_own_msgs: false,
            send_timeout: Duration::from_millis(100),
            recv_buffer_bytes: Some(4 << 20),
            busy_poll: Duration::ZERO,
            clock: None,
        }
    }
}

#[derive(Debug)]
enum Sock {
    Classic(socketcan::CanSocket),
    Fd(socketcan::CanFdSocket),
}

/// A blocking SocketCAN transport; see the module docs.
#[derive(Debug)]
pub struct SocketCanTransport {
    sock: Sock,
    iface: String,
    clock: Arc<dyn Clock>,
    kernel_ts: AtomicBool,
    send_timeout: Duration,
    busy_poll: Duration,
    /// The `SO_RCVTIMEO` last set on the socket, ns; 0 before the first blocking read.
    rcv_timeout_ns: AtomicU64,
}

/// Whether `iface` exists (`/sys/class/net/IFACE`).
pub fn interface_exists(iface: &str) -> bool {
    !iface.is_empty()
        && !iface.contains('/')
        && std::path::Path::new("/sys/class/net").join(iface).exists()
}

/// The MTU of `iface` from sysfs: 16 for classical CAN, 72 for CAN FD.
pub fn interface_mtu(iface: &str) -> Option<u32> {
    if !interface_exists(iface) {
        return None;
    }
    let p = std::path::Path::new("/sys/class/net")
        .join(iface)
        .join("mtu");
    std::fs::read_to_string(p).ok()?.trim().parse().ok()
}

pub(super) fn open_error(iface: &str, e: io::Error) -> Error {
    // ENXIO 6, ENODEV 19, EPROTONOSUPPORT 93, EAFNOSUPPORT 97: no such interface, or
    // a kernel without CAN.
    let missing = matches!(e.raw_os_error(), Some(6 | 19 | 93 | 97))
        || e.kind() == io::ErrorKind::NotFound
        || !interface_exists(iface);
    if missing {
        Error::InterfaceUnavailable {
            iface: iface.to_owned(),
            source: Arc::new(e),
            hint: interface_hint(iface),
        }
    } else {
        io_error(iface, "opening the socket", e)
    }
}

pub(super) fn io_error(iface: &str, during: &'static str, e: io::Error) -> Error {
    Error::Io {
        iface: iface.to_owned(),
        during,
        source: Arc::new(e),
    }
}

/// Whether `config` asks for a CAN FD socket, given the interface's MTU.
pub(super) fn wants_fd(config: &SocketCanConfig) -> Result<bool, Error> {
    let iface = &config.iface;
    let mtu = interface_mtu(iface);
    match config.fd {
        FdMode::Off => Ok(false),
        FdMode::Auto => Ok(mtu == Some(CANFD_MTU)),
        FdMode::Require => {
            if mtu.is_some() && mtu != Some(CANFD_MTU) {
                return Err(Error::FdUnsupported {
                    transport: format!(
                        "socketcan {iface} (MTU {}; CAN FD needs 72: {})",
                        mtu.unwrap_or(0),
                        fd_hint(iface)
                    ),
                });
            }
            Ok(true)
        }
    }
}

/// Applies the socket options of `config` (receive buffer, filters, error filter, own
/// messages, kernel timestamps). Returns whether kernel timestamps are on.
pub(super) fn configure(s: &dyn SocketOptionsDyn, config: &SocketCanConfig) -> Result<bool, Error> {
    let iface = config.iface.as_str();
    if let Some(bytes) = config.recv_buffer_bytes {
        let v = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
        // FORCE needs CAP_NET_ADMIN; without it, the capped SO_RCVBUF is the best
        // available, so failure of the first call is expected and not an error.
        let forced = s.set_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v).is_ok();
        if !forced {
            s.set_int(libc::SOL_SOCKET, libc::SO_RCVBUF, v)
                .map_err(|e| io_error(iface, "setting the receive buffer size", e))?;
        }
    }
    apply_filters(s, &config.filters).map_err(|e| io_error(iface, "setting receive filters", e))?;
    s.set_error_filter(config.error_mask & ERR_MASK_ALL)
        .map_err(|e| io_error(iface, "setting the error filter", e))?;
    if config.recv_own_msgs {
        s.set_recv_own_msgs(true)
            .map_err(|e| io_error(iface, "enabling recv_own_msgs", e))?;
    }
    // Some kernels refuse SO_TIMESTAMPNS on CAN sockets; then only the monotonic
    // timestamp is available, which is documented.
    Ok(config.kernel_timestamps && s.set_recv_timestamp(true).is_ok())
}

pub(super) fn apply_filters(s: &dyn SocketOptionsDyn, filters: &[ReceiveFilter]) -> io::Result<()> {
    if filters.is_empty() {
        s.set_filter_drop_all()
    } else {
        let k: Vec<CanFilter> = filters.iter().map(to_kernel_filter).collect();
        s.set_filters_dyn(&k)
    }
}

/// The kernel `can_filter` words (`can_id`, `can_mask`) of a filter: the format check
/// is the `CAN_EFF_FLAG` bit in the mask (and in the id for extended ids).
fn kernel_filter_words(f: &ReceiveFilter) -> (u32, u32) {
    let (mut id, mut mask) = (f.id, f.mask);
    if f.match_format {
        mask |= CAN_EFF_FLAG;
        if f.extended {
            id |= CAN_EFF_FLAG;
        }
    }
    (id, mask)
}

fn to_kernel_filter(f: &ReceiveFilter) -> CanFilter {
    let (id, mask) = kernel_filter_words(f);
    CanFilter::new(id, mask)
}

fn hal_id(id: CanId) -> Option<Id> {
    if id.is_extended() {
        ExtendedId::new(id.raw()).map(Id::Extended)
    } else {
        u16::try_from(id.raw())
            .ok()
            .and_then(StandardId::new)
            .map(Id::Standard)
    }
}

fn our_id(raw: u32, extended: bool) -> Option<CanId> {
    if extended {
        CanId::extended(raw)
    } else {
        u16::try_from(raw).ok().and_then(CanId::standard)
    }
}

/// `frame` as a socketcan classical data frame; refuses CAN FD frames.
pub(super) fn to_classic(
    frame: &Frame,
    transport: impl FnOnce() -> String,
) -> Result<CanFrame, Error> {
    if frame.is_fd() {
        return Err(Error::FdUnsupported {
            transport: transport(),
        });
    }
    let id = hal_id(frame.id()).ok_or(Error::InvalidFrame {
        reason: "id out of range",
    })?;
    CanDataFrame::new(id, frame.data())
        .map(CanFrame::Data)
        .ok_or(Error::InvalidFrame {
            reason: "socketcan refused the classical frame",
        })
}

/// `frame` as a frame for a socketcan CAN FD socket (classical frames stay classical).
pub(super) fn to_any(frame: &Frame) -> Result<CanAnyFrame, Error> {
    let id = hal_id(frame.id()).ok_or(Error::InvalidFrame {
        reason: "id out of range",
    })?;
    Ok(if frame.is_fd() {
        let flags = if frame.is_brs() {
            FdFlags::BRS
        } else {
            FdFlags::empty()
        };
        CanFdFrame::with_flags(id, frame.data(), flags)
            .ok_or(Error::InvalidFrame {
                reason: "socketcan refused the CAN FD frame",
            })?
            .into()
    } else {
        CanDataFrame::new(id, frame.data())
            .ok_or(Error::InvalidFrame {
                reason: "socketcan refused the classical frame",
            })?
            .into()
    })
}

/// The bytes the kernel takes for `frame` (`struct can_frame`, 16 bytes, or
/// `struct canfd_frame`, 72 bytes), and how many of them to write. Used where a write
/// must not block (`MSG_DONTWAIT`), which socketcan's `write_frame` cannot ask for.
///
/// | bytes | `can_frame` | `canfd_frame` |
/// |-------|-------------|---------------|
/// | 0–3   | id word, native endian (`CAN_EFF_FLAG` for extended ids) | same |
/// | 4     | data length, bytes | data length, bytes (a valid CAN FD length) |
/// | 5     | 0 | flags: `CANFD_FDF`, plus `CANFD_BRS` |
/// | 6–7   | 0 | 0 |
/// | 8–    | data (8 bytes, zero padded) | data (64 bytes, zero padded) |
fn wire_bytes(frame: &Frame) -> Result<([u8; CANFD_MTU_BYTES], usize), Error> {
    let bad = Error::InvalidFrame {
        reason: "frame does not fit the kernel's frame layout",
    };
    let mut buf = [0u8; CANFD_MTU_BYTES];
    let mut word = frame.id().raw();
    if frame.id().is_extended() {
        word |= CAN_EFF_FLAG;
    }
    buf[..4].copy_from_slice(&word.to_ne_bytes());
    let data = frame.data();
    let len = u8::try_from(data.len()).map_err(|_| bad.clone())?;
    let size = if frame.is_fd() {
        CANFD_MTU_BYTES
    } else {
        CAN_MTU_BYTES
    };
    let room = buf.get_mut(8..size).ok_or(bad.clone())?;
    room.get_mut(..data.len()).ok_or(bad)?.copy_from_slice(data);
    buf[4] = len;
    if frame.is_fd() {
        buf[5] = CANFD_FDF | if frame.is_brs() { CANFD_BRS } else { 0 };
    }
    Ok((buf, size))
}

pub(super) fn from_classic(f: CanFrame) -> Result<RxEvent, Error> {
    let bad = || Error::InvalidFrame {
        reason: "kernel delivered a frame with an invalid id",
    };
    Ok(match f {
        CanFrame::Data(d) => {
            let id = our_id(d.raw_id(), d.is_extended()).ok_or_else(bad)?;
            RxEvent::Frame(Frame::new(id, d.data())?)
        }
        CanFrame::Remote(r) => RxEvent::Remote {
            id: our_id(r.raw_id(), r.is_extended()).ok_or_else(bad)?,
            dlc: u8::try_from(r.dlc()).unwrap_or(u8::MAX),
        },
        CanFrame::Error(e) => RxEvent::BusError(BusError::from_raw(e.error_bits(), e.data())),
    })
}

pub(super) fn from_any(f: CanAnyFrame) -> Result<RxEvent, Error> {
    match f {
        CanAnyFrame::Normal(d) => from_classic(CanFrame::Data(d)),
        CanAnyFrame::Remote(r) => from_classic(CanFrame::Remote(r)),
        CanAnyFrame::Error(e) => from_classic(CanFrame::Error(e)),
        CanAnyFrame::Fd(fd) => {
            let id = our_id(fd.raw_id(), fd.is_extended()).ok_or(Error::InvalidFrame {
                reason: "kernel delivered a frame with an invalid id",
            })?;
            Ok(RxEvent::Frame(Frame::new_fd(id, fd.data(), fd.is_brs())?))
        }
    }
}

/// Whether the caller runs on a tokio runtime's thread (only with the `tokio` feature: without
/// it there is no runtime to ask).
fn inside_async_runtime() -> bool {
    #[cfg(feature = "tokio")]
    {
        tokio::runtime::Handle::try_current().is_ok()
    }
    #[cfg(not(feature = "tokio"))]
    {
        false
    }
}

fn is_timeout(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

impl SocketCanTransport {
    /// Opens `iface` with default settings ([`SocketCanConfig::new`]).
    pub fn open(iface: &str) -> Result<Self, Error> {
        Self::open_with(SocketCanConfig::new(iface))
    }

    /// Opens and configures a socket. A missing interface (or a kernel without CAN)
    /// gives [`Error::InterfaceUnavailable`], whose message says how to create a `vcan…` interface
    /// or bring a hardware one up with its bit rate ([`crate::errors::interface_hint`]).
    pub fn open_with(config: SocketCanConfig) -> Result<Self, Error> {
        let iface = config.iface.clone();
        let sock = if wants_fd(&config)? {
            Sock::Fd(socketcan::CanFdSocket::open(&iface).map_err(|e| open_error(&iface, e))?)
        } else {
            Sock::Classic(socketcan::CanSocket::open(&iface).map_err(|e| open_error(&iface, e))?)
        };
        let kernel_ts = match &sock {
            Sock::Classic(s) => configure(s, &config)?,
            Sock::Fd(s) => configure(s, &config)?,
        };
        let t = Self {
            sock,
            iface,
            clock: config
                .clock
                .unwrap_or_else(|| Arc::new(MonotonicClock::new())),
            kernel_ts: AtomicBool::new(kernel_ts),
            send_timeout: config.send_timeout,
            busy_poll: config.busy_poll,
            rcv_timeout_ns: AtomicU64::new(0),
        };
        if !t.send_timeout.is_zero() {
            let timeout = t.send_timeout.max(MIN_SOCKET_TIMEOUT);
            t.set_socket_timeout(false, timeout)
                .map_err(|e| t.io("setting the send timeout", e))?;
        }
        Ok(t)
    }

    fn opts(&self) -> &dyn SocketOptionsDyn {
        match &self.sock {
            Sock::Classic(s) => s,
            Sock::Fd(s) => s,
        }
    }

    fn set_socket_timeout(&self, read: bool, timeout: Duration) -> io::Result<()> {
        match (&self.sock, read) {
            (Sock::Classic(s), true) => s.set_read_timeout(timeout),
            (Sock::Classic(s), false) => s.set_write_timeout(timeout),
            (Sock::Fd(s), true) => s.set_read_timeout(timeout),
            (Sock::Fd(s), false) => s.set_write_timeout(timeout),
        }
    }

    fn send_raw(&self, bytes: &[u8], flags: libc::c_int) -> io::Result<usize> {
        match &self.sock {
            Sock::Classic(s) => s.as_raw_socket().send_with_flags(bytes, flags),
            Sock::Fd(s) => s.as_raw_socket().send_with_flags(bytes, flags),
        }
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The kernel receive buffer size, bytes (as the kernel reports it: twice the
    /// requested size, for its bookkeeping).
    pub fn recv_buffer_bytes(&self) -> Result<usize, Error> {
        self.opts()
            .get_int(libc::SOL_SOCKET, libc::SO_RCVBUF)
            .map(|v| usize::try_from(v).unwrap_or(0))
            .map_err(|e| self.io("reading the receive buffer size", e))
    }

    /// Whether kernel receive timestamps are on.
    pub fn kernel_timestamps(&self) -> bool {
        self.kernel_ts.load(Ordering::Relaxed)
    }

    fn io(&self, during: &'static str, e: io::Error) -> Error {
        io_error(&self.iface, during, e)
    }

    /// Sets `SO_RCVTIMEO` to `timeout` (at least [`MIN_SOCKET_TIMEOUT`]) unless it
    /// already has that value.
    fn set_recv_timeout(&self, timeout: Duration) -> Result<(), Error> {
        let timeout = timeout.max(MIN_SOCKET_TIMEOUT);
        let ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        if self.rcv_timeout_ns.load(Ordering::Relaxed) == ns {
            return Ok(());
        }
        self.set_socket_timeout(true, timeout)
            .map_err(|e| self.io("setting the receive timeout", e))?;
        self.rcv_timeout_ns.store(ns, Ordering::Relaxed);
        Ok(())
    }

    /// Waits until a frame (or an error) can be read, for at most `timeout` (`ppoll`: a
    /// high-resolution timer). `Ok(false)` when the time ran out or a signal interrupted it.
    fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        let fd = match &self.sock {
            Sock::Classic(s) => s.as_fd(),
            Sock::Fd(s) => s.as_fd(),
        };
        let mut fds = [PollFd::new(fd, PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(TimeSpec::from_duration(timeout)), None) {
            Ok(n) => Ok(n > 0),
            Err(nix::errno::Errno::EINTR) => Ok(false),
            Err(e) => Err(e.into()),
        }
    }

    /// One blocking read, bounded by `SO_RCVTIMEO`.
    fn read_blocking(&self) -> io::Result<(Result<RxEvent, Error>, Option<SystemTime>)> {
        let ts = self.kernel_ts.load(Ordering::Relaxed);
        Ok(match (&self.sock, ts) {
            (Sock::Classic(s), true) => {
                let (f, t) = s.read_frame_with_timestamp()?;
                (from_classic(f), Some(t))
            }
            (Sock::Classic(s), false) => (from_classic(s.read_frame()?), None),
            (Sock::Fd(s), true) => {
                let (f, t) = s.read_frame_with_timestamp()?;
                (from_any(f), Some(t))
            }
            (Sock::Fd(s), false) => (from_any(s.read_frame()?), None),
        })
    }

    /// Writes `frame` without waiting (`MSG_DONTWAIT`): `Ok(false)` if the transmit
    /// queue is full.
    fn send_nowait(&self, frame: &Frame) -> Result<bool, Error> {
        if frame.is_fd() && !self.supports_fd() {
            return Err(Error::FdUnsupported {
                transport: self.name(),
            });
        }
        let (buf, size) = wire_bytes(frame)?;
        match self.send_raw(&buf[..size], libc::MSG_DONTWAIT) {
            Ok(n) if n == size => Ok(true),
            Ok(_) => Err(self.io("sending", io::ErrorKind::WriteZero.into())),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(false),
            Err(e) => Err(self.io("sending", e)),
        }
    }

    fn send_timed_out(&self) -> Error {
        Error::Timeout {
            operation: "CAN send (transmit queue full)",
            timeout_s: self.send_timeout.as_secs_f64(),
        }
    }
}

/// The object-safe part of `SocketOptions` the SocketCAN transports use.
pub(super) trait SocketOptionsDyn {
    fn set_filters_dyn(&self, filters: &[CanFilter]) -> io::Result<()>;
    fn set_filter_drop_all(&self) -> io::Result<()>;
    fn set_error_filter(&self, mask: u32) -> io::Result<()>;
    fn set_recv_own_msgs(&self, on: bool) -> io::Result<()>;
    fn set_recv_timestamp(&self, on: bool) -> io::Result<()>;
    fn set_int(&self, level: libc::c_int, name: libc::c_int, v: libc::c_int) -> io::Result<()>;
    fn get_int(&self, level: libc::c_int, name: libc::c_int) -> io::Result<libc::c_int>;
}

impl<T: SocketOptions> SocketOptionsDyn for T {
    fn set_filters_dyn(&self, filters: &[CanFilter]) -> io::Result<()> {
        SocketOptions::set_filters(self, filters)
    }
    fn set_filter_drop_all(&self) -> io::Result<()> {
        SocketOptions::set_filter_drop_all(self)
    }
    fn set_error_filter(&self, mask: u32) -> io::Result<()> {
        SocketOptions::set_error_filter(self, mask)
    }
    fn set_recv_own_msgs(&self, on: bool) -> io::Result<()> {
        SocketOptions::set_recv_own_msgs(self, on)
    }
    fn set_recv_timestamp(&self, on: bool) -> io::Result<()> {
        SocketOptions::set_recv_timestamp(self, on)
    }
    fn set_int(&self, level: libc::c_int, name: libc::c_int, v: libc::c_int) -> io::Result<()> {
        SocketOptions::set_socket_option_int(self, level, name, v)
    }
    fn get_int(&self, level: libc::c_int, name: libc::c_int) -> io::Result<libc::c_int> {
        SocketOptions::get_socket_option_int(self, level, name)
    }
}

impl Transport for SocketCanTransport {
    fn send(&self, frame: &Frame) -> Result<(), Error> {
        let inside = inside_async_runtime();
        if inside || self.send_timeout.is_zero() {
            return match self.send_nowait(frame)? {
                true => Ok(()),
                false if inside => Err(Error::InsideAsyncRuntime),
                false => Err(self.send_timed_out()),
            };
        }
        let res = match &self.sock {
            Sock::Classic(s) => s.write_frame(&to_classic(frame, || self.name())?),
            Sock::Fd(s) => s.write_frame(&to_any(frame)?),
        };
        res.map_err(|e| {
            if is_timeout(&e) {
                self.send_timed_out()
            } else {
                self.io("sending", e)
            }
        })
    }

    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error> {
        if inside_async_runtime() {
            return Err(Error::InsideAsyncRuntime);
        }
        if timeout < MIN_SOCKET_TIMEOUT {
            return self.try_recv();
        }
        let start = Instant::now();
        // `None`: a timeout too long for `Instant`, i.e. wait for ever.
        let deadline = start.checked_add(timeout);
        let left = |now: Instant| deadline.map_or(timeout, |d| d.saturating_duration_since(now));
        // The first wait uses `timeout` itself, so a receive loop with a fixed timeout
        // sets SO_RCVTIMEO once, not on every call.
        let mut wait = timeout;
        if !self.busy_poll.is_zero() {
            let spin = self.busy_poll.min(timeout);
            loop {
                if let Some(r) = self.try_recv()? {
                    return Ok(Some(r));
                }
                let now = Instant::now();
                if now.duration_since(start) >= spin {
                    wait = left(now);
                    break;
                }
                std::hint::spin_loop();
            }
        }
        loop {
            if wait < MIN_SOCKET_TIMEOUT {
                return Ok(None);
            }
            // Set before the wait, so nothing but the read itself follows the frame's arrival;
            // it bounds the read should another thread have taken the frame.
            self.set_recv_timeout(wait)?;
            if !self
                .wait_readable(wait)
                .map_err(|e| self.io("waiting for a frame", e))?
            {
                wait = left(Instant::now());
                continue;
            }
            match self.read_blocking() {
                Ok((event, kernel_time)) => {
                    return Ok(Some(Received {
                        event: event?,
                        timestamp: self.clock.now(),
                        kernel_time,
                    }));
                }
                // The kernel's timeout counts in scheduler ticks and may end a little
                // early, and a signal interrupts the wait: go on until the deadline.
                Err(e) if is_timeout(&e) => wait = left(Instant::now()),
                Err(e) => {
                    if e.kind() == io::ErrorKind::InvalidData && self.kernel_timestamps() {
                        // The kernel stopped attaching SO_TIMESTAMPNS: fall back to the
                        // monotonic stamp from now on, and report this read's failure.
                        self.kernel_ts.store(false, Ordering::Relaxed);
                    }
                    return Err(self.io("receiving", e));
                }
            }
        }
    }

    fn try_recv(&self) -> Result<Option<Received>, Error> {
        let r = match &self.sock {
            Sock::Classic(s) => s.read_frame_timeout(Duration::ZERO).map(from_classic),
            Sock::Fd(s) => s.read_frame_timeout(Duration::ZERO).map(from_any),
        };
        let timestamp = self.clock.now();
        match r {
            Err(e) if is_timeout(&e) => Ok(None),
            Err(e) => Err(self.io("receiving", e)),
            Ok(event) => Ok(Some(Received {
                event: event?,
                timestamp,
                kernel_time: None,
            })),
        }
    }

    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        apply_filters(self.opts(), filters).map_err(|e| self.io("setting receive filters", e))
    }

    fn supports_fd(&self) -> bool {
        matches!(self.sock, Sock::Fd(_))
    }

    fn now(&self) -> Duration {
        self.clock.now()
    }

    fn name(&self) -> String {
        format!(
            "socketcan {}{}",
            self.iface,
            if self.supports_fd() { " (CAN FD)" } else { "" }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::errors::ErrorKind;

    #[test]
    fn a_missing_vcan_interface_says_how_to_create_it() {
        let e = SocketCanTransport::open("vcan97").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InterfaceUnavailable, "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("CAN interface vcan97 is unavailable"),
            "{msg}"
        );
        assert!(
            msg.contains("sudo modprobe vcan && sudo ip link add dev vcan97 type vcan && sudo ip link set up vcan97"),
            "{msg}"
        );
        assert!(!msg.contains("bitrate"), "{msg}");
    }

    #[test]
    fn a_missing_hardware_interface_says_how_to_bring_it_up() {
        let e = SocketCanTransport::open("can97").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InterfaceUnavailable, "{e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("CAN interface can97 is unavailable"),
            "{msg}"
        );
        assert!(
            msg.contains("sudo ip link set can97 up type can bitrate 1000000"),
            "{msg}"
        );
        assert!(!msg.contains("type vcan"), "{msg}");
    }

    #[test]
    fn kernel_filter_words_match_linux_semantics() {
        let node = ReceiveFilter::node(crate::ids::NodeId::DEFAULT);
        assert_eq!(kernel_filter_words(&node), (0x001, 0x8000_007F));
        let ext = ReceiveFilter::exact(CanId::extended(0x1234).unwrap_or_else(|| unreachable!()));
        assert_eq!(kernel_filter_words(&ext), (0x8000_1234, 0x9FFF_FFFF));
        assert_eq!(kernel_filter_words(&ReceiveFilter::accept_all()), (0, 0));
    }

    /// The non-blocking send path writes the same bytes socketcan's frames hold.
    #[test]
    fn wire_bytes_match_socketcan_frames() {
        let std_id = CanId::standard(0x181).unwrap_or_else(|| unreachable!());
        let ext_id = CanId::extended(0x1ABC_DE01).unwrap_or_else(|| unreachable!());
        for id in [std_id, ext_id] {
            let f = Frame::new(id, &[1, 2, 3, 4, 5]).unwrap_or_else(|e| panic!("{e}"));
            let (buf, size) = wire_bytes(&f).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(size, CAN_MTU_BYTES);
            let CanFrame::Data(s) = to_classic(&f, String::new).unwrap_or_else(|e| panic!("{e}"))
            else {
                panic!("not a data frame")
            };
            assert_eq!(buf[..4], s.id_word().to_ne_bytes());
            assert_eq!(usize::from(buf[4]), s.len());
            assert_eq!(&buf[8..8 + s.len()], s.data());
            assert!(buf[5..8].iter().chain(&buf[8 + s.len()..]).all(|b| *b == 0));
            // The same frame through an FD socket is still a classical frame.
            assert!(matches!(to_any(&f), Ok(CanAnyFrame::Normal(_))));
        }
        for brs in [false, true] {
            let data: Vec<u8> = (0..48).collect();
            let f = Frame::new_fd(ext_id, &data, brs).unwrap_or_else(|e| panic!("{e}"));
            let (buf, size) = wire_bytes(&f).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(size, CANFD_MTU_BYTES);
            let Ok(CanAnyFrame::Fd(s)) = to_any(&f) else {
                panic!("not an FD frame")
            };
            assert_eq!(buf[..4], s.id_word().to_ne_bytes());
            assert_eq!(usize::from(buf[4]), s.len());
            assert_eq!(buf[5], s.flags().bits());
            assert_eq!(&buf[8..8 + s.len()], s.data());
            assert!(buf[8 + s.len()..].iter().all(|b| *b == 0));
            assert_eq!(
                to_classic(&f, || "t".into())
                    .map(|_| ())
                    .map_err(|e| e.kind()),
                Err(ErrorKind::FdUnsupported)
            );
        }
    }

    #[test]
    fn received_frames_convert_to_events() {
        let id = StandardId::new(0x205).unwrap_or_else(|| unreachable!());
        let d = CanDataFrame::new(id, &[9, 8, 7]).unwrap_or_else(|| unreachable!());
        let ev = from_classic(CanFrame::Data(d)).unwrap_or_else(|e| panic!("{e}"));
        let RxEvent::Frame(f) = ev else {
            panic!("{ev:?}")
        };
        assert_eq!((f.id().raw(), f.data()), (0x205, &[9u8, 8, 7][..]));
        let fd =
            CanFdFrame::with_flags(id, &[0; 12], FdFlags::BRS).unwrap_or_else(|| unreachable!());
        let ev = from_any(fd.into()).unwrap_or_else(|e| panic!("{e}"));
        let RxEvent::Frame(f) = ev else {
            panic!("{ev:?}")
        };
        assert!(f.is_fd() && f.is_brs() && f.len() == 12);
    }
}
