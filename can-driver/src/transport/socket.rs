//! The SocketCAN transport (Linux), on `socketcan` 4 with its tokio sockets.
//!
//! [`SocketCanTransport::open`] binds a `socketcan::tokio::CanSocket` (classical) or
//! `socketcan::tokio::CanFdSocket` (CAN FD) to an interface and configures it:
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
//!   ([`Received::kernel_time`]); [`Transport::try_recv`] reads through tokio's
//!   readiness-free `try_read_frame` path, which has no timestamp variant, so there
//!   `kernel_time` is `None`.
//! * **CAN FD** is used when the interface's MTU is 72 (`ip link set vcan0 mtu 72`), or
//!   required / refused by [`FdMode`].
//!
//! The transport owns a single-threaded tokio runtime that drives its socket, so its
//! blocking methods work from any plain thread; calling them from inside another
//! tokio runtime gives [`Error::InsideAsyncRuntime`] instead of a panic.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, SystemTime};

use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFilter, CanFrame, EmbeddedFrame, ExtendedId,
    Frame as _, Id, SocketOptions, StandardId,
};

use super::bus_error::{BusError, ERR_MASK_ALL};
use super::clock::{Clock, MonotonicClock};
use super::{Received, RxEvent, Transport};
use crate::errors::{Error, VCAN_HINT};
use crate::frame::{Frame, ReceiveFilter};
use crate::ids::CanId;

const CAN_EFF_FLAG: u32 = 0x8000_0000;
/// MTU of a CAN FD capable SocketCAN interface (`sizeof(struct canfd_frame)`).
pub const CANFD_MTU: u32 = 72;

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

/// Settings of a [`SocketCanTransport`].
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
    /// How long `send` waits for room in a full transmit queue. Default 100 ms.
    pub send_timeout: Duration,
    /// Kernel receive buffer size to request, bytes (`SO_RCVBUFFORCE` when permitted,
    /// else `SO_RCVBUF`, which the kernel caps at `net.core.rmem_max`). A CAN frame
    /// takes about 1 KiB of buffer, so the default 4 MiB absorbs bursts of a few
    /// thousand frames. `None` keeps the kernel default (about 200 frames).
    pub recv_buffer_bytes: Option<usize>,
    /// Before waiting in the reactor, `recv_timeout` polls the socket without blocking
    /// for up to this long (busy-polling: lower wake-up latency, one core kept busy).
    /// Frames caught while busy-polling carry no `kernel_time`. Default 0 (off).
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
    Classic(socketcan::tokio::CanSocket),
    Fd(socketcan::tokio::CanFdSocket),
}

/// A SocketCAN transport; see the module docs.
#[derive(Debug)]
pub struct SocketCanTransport {
    // Declared before `rt` so the socket is deregistered before the runtime drops.
    sock: Sock,
    rt: tokio::runtime::Runtime,
    iface: String,
    clock: Arc<dyn Clock>,
    kernel_ts: AtomicBool,
    send_timeout: Duration,
    busy_poll: Duration,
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

fn open_error(iface: &str, e: io::Error) -> Error {
    // ENXIO 6, ENODEV 19, EPROTONOSUPPORT 93, EAFNOSUPPORT 97: no such interface, or
    // a kernel without CAN.
    let missing = matches!(e.raw_os_error(), Some(6 | 19 | 93 | 97))
        || e.kind() == io::ErrorKind::NotFound
        || !interface_exists(iface);
    if missing {
        Error::InterfaceUnavailable {
            iface: iface.to_owned(),
            source: Arc::new(e),
            hint: VCAN_HINT,
        }
    } else {
        Error::Io {
            iface: iface.to_owned(),
            during: "opening the socket",
            source: Arc::new(e),
        }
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

fn from_classic(f: CanFrame) -> Result<RxEvent, Error> {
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

fn from_any(f: CanAnyFrame) -> Result<RxEvent, Error> {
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

impl SocketCanTransport {
    /// Opens `iface` with default settings ([`SocketCanConfig::new`]).
    pub fn open(iface: &str) -> Result<Self, Error> {
        Self::open_with(SocketCanConfig::new(iface))
    }

    /// Opens and configures a socket. A missing interface (or a kernel without CAN)
    /// gives [`Error::InterfaceUnavailable`], whose message says how to create `vcan0`.
    pub fn open_with(config: SocketCanConfig) -> Result<Self, Error> {
        let iface = config.iface.clone();
        let io_err = |during: &'static str| {
            let iface = iface.clone();
            move |e: io::Error| Error::Io {
                iface,
                during,
                source: Arc::new(e),
            }
        };
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(io_err("starting the I/O runtime"))?;
        let mtu = interface_mtu(&iface);
        let use_fd = match config.fd {
            FdMode::Off => false,
            FdMode::Auto => mtu == Some(CANFD_MTU),
            FdMode::Require => {
                if mtu.is_some() && mtu != Some(CANFD_MTU) {
                    return Err(Error::FdUnsupported {
                        transport: format!(
                            "socketcan {iface} (MTU {}; set it with: ip link set {iface} mtu 72)",
                            mtu.unwrap_or(0)
                        ),
                    });
                }
                true
            }
        };
        let sock = {
            let _guard = rt.enter();
            if use_fd {
                Sock::Fd(
                    socketcan::tokio::CanFdSocket::open(&iface)
                        .map_err(|e| open_error(&iface, e))?,
                )
            } else {
                Sock::Classic(
                    socketcan::tokio::CanSocket::open(&iface).map_err(|e| open_error(&iface, e))?,
                )
            }
        };
        let t = Self {
            sock,
            rt,
            iface: iface.clone(),
            clock: config
                .clock
                .unwrap_or_else(|| Arc::new(MonotonicClock::new())),
            kernel_ts: AtomicBool::new(false),
            send_timeout: config.send_timeout,
            busy_poll: config.busy_poll,
        };
        if let Some(bytes) = config.recv_buffer_bytes {
            let v = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
            // FORCE needs CAP_NET_ADMIN; without it, the capped SO_RCVBUF is the best
            // available, so failure of the first call is expected and not an error.
            let forced = t
                .with_opts(|s| s.set_int(libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, v))
                .is_ok();
            if !forced {
                t.with_opts(|s| s.set_int(libc::SOL_SOCKET, libc::SO_RCVBUF, v))
                    .map_err(io_err("setting the receive buffer size"))?;
            }
        }
        t.set_filters(&config.filters)?;
        t.with_opts(|s| s.set_error_filter(config.error_mask & ERR_MASK_ALL))
            .map_err(io_err("setting the error filter"))?;
        if config.recv_own_msgs {
            t.with_opts(|s| s.set_recv_own_msgs(true))
                .map_err(io_err("enabling recv_own_msgs"))?;
        }
        if config.kernel_timestamps {
            // Some kernels refuse SO_TIMESTAMPNS on CAN sockets; then only the
            // monotonic timestamp is available, which is documented.
            let ok = t.with_opts(|s| s.set_recv_timestamp(true)).is_ok();
            t.kernel_ts.store(ok, Ordering::Relaxed);
        }
        Ok(t)
    }

    fn with_opts<R>(
        &self,
        f: impl FnOnce(&dyn SocketOptionsDyn) -> io::Result<R>,
    ) -> io::Result<R> {
        match &self.sock {
            Sock::Classic(s) => f(s),
            Sock::Fd(s) => f(s),
        }
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The kernel receive buffer size, bytes (as the kernel reports it: twice the
    /// requested size, for its bookkeeping).
    pub fn recv_buffer_bytes(&self) -> Result<usize, Error> {
        self.with_opts(|s| s.get_int(libc::SOL_SOCKET, libc::SO_RCVBUF))
            .map(|v| usize::try_from(v).unwrap_or(0))
            .map_err(|e| self.io("reading the receive buffer size", e))
    }

    /// Whether kernel receive timestamps are on.
    pub fn kernel_timestamps(&self) -> bool {
        self.kernel_ts.load(Ordering::Relaxed)
    }

    fn guard_runtime() -> Result<(), Error> {
        if tokio::runtime::Handle::try_current().is_ok() {
            Err(Error::InsideAsyncRuntime)
        } else {
            Ok(())
        }
    }

    fn io(&self, during: &'static str, e: io::Error) -> Error {
        Error::Io {
            iface: self.iface.clone(),
            during,
            source: Arc::new(e),
        }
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

/// The object-safe part of `SocketOptions` this transport uses.
trait SocketOptionsDyn {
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
        let id = hal_id(frame.id()).ok_or(Error::InvalidFrame {
            reason: "id out of range",
        })?;
        let res = match &self.sock {
            Sock::Classic(s) => {
                if frame.is_fd() {
                    return Err(Error::FdUnsupported {
                        transport: self.name(),
                    });
                }
                let f = CanDataFrame::new(id, frame.data()).ok_or(Error::InvalidFrame {
                    reason: "socketcan refused the classical frame",
                })?;
                match s.try_write_frame(CanFrame::Data(f)) {
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        Self::guard_runtime()?;
                        self.rt
                            .block_on(async {
                                tokio::time::timeout(
                                    self.send_timeout,
                                    s.write_frame(CanFrame::Data(f)),
                                )
                                .await
                            })
                            .unwrap_or_else(|_| Err(io::ErrorKind::TimedOut.into()))
                    }
                    other => other,
                }
            }
            Sock::Fd(s) => {
                let any: CanAnyFrame = if frame.is_fd() {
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
                };
                match s.try_write_frame(&any) {
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                        Self::guard_runtime()?;
                        self.rt
                            .block_on(async {
                                tokio::time::timeout(self.send_timeout, s.write_frame(&any)).await
                            })
                            .unwrap_or_else(|_| Err(io::ErrorKind::TimedOut.into()))
                    }
                    other => other,
                }
            }
        };
        res.map_err(|e| {
            if e.kind() == io::ErrorKind::TimedOut {
                Error::Timeout {
                    operation: "CAN send (transmit queue full)",
                    timeout_s: self.send_timeout.as_secs_f64(),
                }
            } else {
                self.io("sending", e)
            }
        })
    }

    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error> {
        Self::guard_runtime()?;
        let mut timeout = timeout;
        if !self.busy_poll.is_zero() {
            let t0 = std::time::Instant::now();
            let spin = self.busy_poll.min(timeout);
            loop {
                if let Some(r) = self.try_recv()? {
                    return Ok(Some(r));
                }
                let spun = t0.elapsed();
                if spun >= spin {
                    timeout = timeout.saturating_sub(spun);
                    break;
                }
                std::hint::spin_loop();
            }
        }
        let r = self
            .rt
            .block_on(async { tokio::time::timeout(timeout, self.read()).await });
        let timestamp = self.clock.now();
        match r {
            Err(_elapsed) => Ok(None),
            Ok(Err(e)) => {
                if e.kind() == io::ErrorKind::InvalidData && self.kernel_timestamps() {
                    // The kernel stopped attaching SO_TIMESTAMPNS: fall back to the
                    // monotonic stamp from now on, and report this read's failure.
                    self.kernel_ts.store(false, Ordering::Relaxed);
                }
                Err(self.io("receiving", e))
            }
            Ok(Ok((event, kernel_time))) => Ok(Some(Received {
                event: event?,
                timestamp,
                kernel_time,
            })),
        }
    }

    fn try_recv(&self) -> Result<Option<Received>, Error> {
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

    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        let r = if filters.is_empty() {
            self.with_opts(|s| s.set_filter_drop_all())
        } else {
            let k: Vec<CanFilter> = filters.iter().map(to_kernel_filter).collect();
            self.with_opts(|s| s.set_filters_dyn(&k))
        };
        r.map_err(|e| self.io("setting receive filters", e))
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
    fn missing_interface_says_how_to_create_vcan0() {
        let e = SocketCanTransport::open("flexstage-no-such-if0").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InterfaceUnavailable, "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0"),
            "{msg}"
        );
        assert!(msg.contains("flexstage-no-such-if0"), "{msg}");
    }

    #[test]
    fn kernel_filter_words_match_linux_semantics() {
        let node = ReceiveFilter::node(crate::ids::NodeId::DEFAULT);
        assert_eq!(kernel_filter_words(&node), (0x001, 0x8000_007F));
        let ext = ReceiveFilter::exact(CanId::extended(0x1234).unwrap_or_else(|| unreachable!()));
        assert_eq!(kernel_filter_words(&ext), (0x8000_1234, 0x9FFF_FFFF));
        assert_eq!(kernel_filter_words(&ReceiveFilter::accept_all()), (0, 0));
    }
}
