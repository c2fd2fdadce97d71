//! Configuration errors, with the field, the value and the limit.

/// What kind of configuration error this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A value is NaN or infinite.
    NotFinite,
    /// A value that must be positive is zero or negative.
    NotPositive,
    /// A value lies outside its allowed interval.
    OutOfRange,
    /// Two values contradict each other (for example v_min ≥ v_max).
    Inconsistent,
}

/// A law configuration that is invalid on its face (before any stability question).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// `field` is NaN or infinite.
    #[error("{field} = {value} is not a finite number")]
    NotFinite {
        /// Dotted field name, e.g. `plant.m`.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// `field` must be > 0.
    #[error("{field} = {value} must be > 0")]
    NotPositive {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// `field` must lie in [min, max].
    #[error("{field} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Lowest allowed value.
        min: f64,
        /// Highest allowed value.
        max: f64,
    },
    /// Two fields contradict each other.
    #[error("{what}")]
    Inconsistent {
        /// Which fields, and why.
        what: &'static str,
    },
}

impl ConfigError {
    /// The kind of error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Self::NotFinite { .. } => ErrorKind::NotFinite,
            Self::NotPositive { .. } => ErrorKind::NotPositive,
            Self::OutOfRange { .. } => ErrorKind::OutOfRange,
            Self::Inconsistent { .. } => ErrorKind::Inconsistent,
        }
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(field: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::NotFinite { field, value })
    }
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(field: &'static str, value: f64) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::NotPositive { field, value })
    }
}

/// Checks that `value` is finite and in [min, max].
pub(crate) fn in_range(
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}
