#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod busload;
pub mod collision;
pub mod dictionary;
pub mod errors;
pub mod frame;
pub mod ids;
pub mod monitor;
pub mod pdo;
pub mod protocol;
pub mod sdo;
pub mod sequence;
pub mod transport;

pub use busload::{BusLoadConfig, BusLoadReport, bus_load};
pub use collision::{CollisionPolicy, OwnedIds};
pub use errors::{Error, ErrorKind};
pub use frame::{Frame, ReceiveFilter};
pub use ids::{AxisIndex, AxisMask, CanId, Classified, MAX_AXES, MessageKind, NodeId};
pub use monitor::{MonitorOptions, MonitorSummary, monitor_iface};
pub use protocol::Message;
pub use sequence::{SeqStats, SeqStatus, SequenceTracker};
#[cfg(feature = "tokio")]
pub use transport::async_socket::AsyncSocketCanTransport;
pub use transport::inproc::{BusConfig, BusEndpoint, BusStats, InProcessBus};
pub use transport::socket::{FdMode, SocketCanConfig, SocketCanTransport};
pub use transport::{
    BusError, BusErrorKind, Clock, ManualClock, MonotonicClock, Received, RxEvent, Transport,
};
