//! The seed paper's one-axis simulation (run by `flexstage reproduce`) (Section VI), with the paper's
//! continuous law, its naive zero-order-hold sampling, or the product's sampled-data law.
//!
//! Errors are measured on the plant's true position (not the noisy reading) against x_d at
//! the same instant: at every trace row (every `simulation.trace_interval_s`) for the
//! continuous law, and at every sample instant for the sampled laws. "Moving" is inside the
//! reference's moves; "rest" is the last `simulation.rest_window_s` of each dwell that follows
//! a move.

pub mod metrics;
pub mod simulate;
pub mod sweep;
pub mod trace;

pub use metrics::Summary;
pub use simulate::{
    LawKind, Outcome, Prepared, ReproduceError, RunSettings, prepare, run, simulate,
};
pub use sweep::{SweepReport, sweep};
pub use trace::Row;
