//! `flexstage reproduce`: the seed paper's one-axis simulation (Section VI), with the paper's
//! continuous law, its naive zero-order-hold sampling, or the product's sampled-data law.
//!
//! Errors are measured on the plant's true position (not the noisy reading) against x_d at
//! the same instant: at every trace row (every `simulation.trace_interval_s`) for the
//! continuous law, and at every sample instant for the sampled laws. "Moving" is inside the
//! reference's moves; "rest" is the last `simulation.rest_window_s` of each dwell that follows
//! a move.

pub mod metrics;
pub mod output;
pub mod simulate;
pub mod sweep;

pub use metrics::Summary;
pub use simulate::{
    LawKind, Outcome, Prepared, ReproduceError, Row, RunSettings, prepare, run, simulate,
};
pub use sweep::{SweepReport, sweep};
