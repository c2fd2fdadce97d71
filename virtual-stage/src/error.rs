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
    /// The node's object dictionary could not be built for its axis count.
    #[error("object dictionary: {0}")]
    Dictionary(#[from] can_driver::dictionary::DictionaryError),
    /// The node's SDO server refused its configuration.
    #[error("SDO server: {0}")]
    Sdo(#[from] can_driver::sdo::SdoConfigError),
    /// The object dictionary refused a value the node runs with.
    #[error("object dictionary: {addr} refused the node's value with SDO abort {code}")]
    ObjectRefused {
        /// The entry.
        addr: can_driver::sdo::ObjectAddress,
        /// The store's abort code.
        code: can_driver::sdo::AbortCode,
    },
}
