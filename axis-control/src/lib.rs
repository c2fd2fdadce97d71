#![doc = include_str!("../README.md")]
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]
// Index loops over small fixed-size matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod drive_state;
pub mod error;
pub mod linalg;
pub mod output;
pub mod paper;
pub mod sampled;
pub mod stability;
pub mod zoh;

pub use config::{
    BoundViolation, BoundViolations, Bounds, Coefficient, LawConfig, PlantEstimate,
    TargetPerformance, bound_violations,
};
pub use drive_state::{
    Controlword, DriveCommand, DriveState, DriveStateMachine, QuickStopOption,
    QuickStopOptionError, StatusFlags, Statusword, Step, StopRamp, Transition,
};
pub use error::{ConfigError, ErrorKind, Num};
pub use output::{OutputLimits, OutputStage};
pub use paper::{PaperLaw, PaperOutput};
pub use sampled::{SampledConfig, SampledLaw};
pub use stability::{StabilityError, StabilityReport};
pub use zoh::ZohLaw;

/// The desired motion at one instant: position, velocity and acceleration of the reference
/// trajectory x_d(t) (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Reference {
    /// x_d, m.
    pub x: f64,
    /// ẋ_d, m/s.
    pub v: f64,
    /// ẍ_d, m/s².
    pub a: f64,
}

/// What a sampled law returns each sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Command {
    /// Amplifier voltage v_in to apply, after the range clamp and slew limit, V.
    pub voltage_v: f64,
    /// The law's sliding variable at this sample (units depend on the law: m/s for the paper's
    /// σ = ė_p + ξ, m for the sampled law's position-based σ).
    pub sigma: f64,
    /// True when the range clamp or the slew limit changed the law's raw output.
    pub limited: bool,
}

/// A law that runs once per sample: measurement in, command out.
pub trait SampledController {
    /// One sample: `measured_position_m` is the newest sensor reading, `reference` the reference
    /// at the instant named by [`SampledController::reference_lead_samples`]. Returns the voltage
    /// to send; it takes effect after the configured transport delay.
    fn step(&mut self, measured_position_m: f64, reference: &Reference) -> Command;
    /// How many samples ahead of the measurement instant the `reference` passed to
    /// [`SampledController::step`] must be taken.
    fn reference_lead_samples(&self) -> usize;
    /// Forgets all state, as at power-up.
    fn reset(&mut self);
}
