//! The controller runtime (`flexstage run`, and the controller half of `flexstage demo`).
//!
//! * [`prepare`]: the checks before motion, touching no bus: the plan and its limits
//!   (planner), the bus load at the bit rate, and each axis's sampled law at the rate
//!   ([`axis_control::stability::check_sampled`]), the laws built from the stage's PEA
//!   constants ([`LawDefaults`]).
//! * [`Controller`]: the startup handshake ([`Controller::poll_startup`]), then one
//!   [`axis_control::SampledLaw`] per axis on one trajectory clock, cycle by cycle
//!   ([`Controller::begin_cycle`] sends SYNC, [`Controller::finish_cycle`] consumes the
//!   readings and sends the commands), safe stops with a reason ([`StopReason`]), and
//!   [`Controller::finish`], which returns the summary and the series to plot. Its
//!   collaborators never call back into it: the bring-up ([`startup`]), the reading intake
//!   ([`intake`]) and the recorder ([`recorder`]: statistics, `trace.csv` and `candump.log`).
//! * [`run_realtime`]: the same calls paced in real time over SocketCAN.
//!
//! "Moving" is every sample whose reference velocity (of any axis, or of the tool) is
//! non-zero; "at rest" is the last [`RuntimeConfig::rest_window_s`] (default 50 ms, but at
//! most the second half) of each stationary stretch that follows a motion, so the settling
//! right after a move is not counted as rest; the stretches include the final hold
//! ([`RuntimeConfig::hold_after_s`], default 100 ms) after the plan's end.
//!
//! Memory does not grow with the plan's duration: the references are evaluated per cycle from
//! the plan's pieces ([`crate::planner::PlanSampler`], IK on the fly), the phases are kept as
//! intervals, everything recorded per cycle is streamed to disk, and the statistics and plot
//! series have fixed size.

mod approach;
mod config;
mod configure;
mod controller;
mod intake;
mod phases;
mod preflight;
mod realtime;
pub mod record;
mod recorder;
mod startup;
pub mod stats;
mod stop;
mod summary;

pub use approach::Approach;
pub use config::{
    BusLayout, DEFAULT_JERK_PSD, DEFAULT_TARGET_HZ, LawDefaults, RuntimeConfig, Sampling,
};
pub use controller::{Controller, Counters, RunState};
pub use phases::Phase;
pub use preflight::{MAX_CONSECUTIVE_MISSED, PreflightError, Prepared, prepare};
pub use realtime::{PacingReport, RealtimeConfig, run_realtime};
pub use recorder::{PLOT_POINTS, RunSeries, RunStreams, Stream};
pub use stop::{RuntimeError, StopReason};
pub use summary::{RunRecord, RunSummary};
