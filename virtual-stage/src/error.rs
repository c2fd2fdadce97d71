//! Errors of the virtual stage node.

use thiserror::Error;

/// What can go wrong building or running a virtual stage node.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum NodeError {
    /// A configuration value is outside its limits.
    #[error("node config: `{field}` = {value} {limit}")]
    Config {
        /// The field (TOML path).
        field: &'static str,
        /// The value given.
        value: String,
        /// The limit it breaks.
        limit: String,
    },
    /// The configuration file is not valid TOML for [`super::NodeConfig`] (unknown field,
    /// wrong type); the message names the field.
    #[error("node config: {0}")]
    ConfigParse(String),
    /// The transport failed (send, receive, filters).
    #[error("CAN transport: {0}")]
    Transport(#[from] can_driver::Error),
    /// The rapier mechanism could not be built.
    #[error("mechanism: {0}")]
    Mechanism(#[from] manipulator::mechanism::MechanismError),
    /// A sensor could not be built.
    #[error("sensor: {0}")]
    Sensor(String),
}
