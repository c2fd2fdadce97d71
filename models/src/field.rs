//! Errors of model and scenario fields: the dotted field path, the value in its unit and the
//! limit, in the words of [`axis_control::ConfigError`].

use axis_control::{ConfigError, Num};

/// How a value must compare with its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// value > limit.
    Above,
    /// value ≥ limit.
    AtLeast,
    /// value ≤ limit.
    AtMost,
}

impl Relation {
    fn symbol(self) -> &'static str {
        match self {
            Self::Above => ">",
            Self::AtLeast => "≥",
            Self::AtMost => "≤",
        }
    }

    /// Whether `value` satisfies the relation to `limit` (NaN never does).
    pub fn holds(self, value: f64, limit: f64) -> bool {
        match self {
            Self::Above => value > limit,
            Self::AtLeast => value >= limit,
            Self::AtMost => value <= limit,
        }
    }
}

/// A field whose value is not allowed. The message starts with the dotted field path
/// ([`FieldError::field`]), so a reader, or [`crate::scenario`], can find it in the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FieldError {
    /// A field of the law or the sampled law, checked by `axis-control`; `section` is the
    /// table it sits in (`law` or `sampled`).
    #[error("{section}.{source}")]
    Config {
        /// The table of the field.
        section: &'static str,
        /// The law's own message (field, value, unit, limit).
        source: ConfigError,
    },
    /// A value that must compare with a fixed limit.
    #[error(
        "{field} = {}{}{unit} must be {} {}{}{unit}{}",
        Num::beside(*value, *limit),
        sep(unit),
        relation.symbol(),
        Num::new(*limit),
        sep(unit),
        note(why)
    )]
    Limit {
        /// Dotted field path, e.g. `simulation.rtol`.
        field: String,
        /// The value given.
        value: f64,
        /// Its unit (empty when dimensionless).
        unit: &'static str,
        /// How it must compare.
        relation: Relation,
        /// The limit.
        limit: f64,
        /// Why, for the message (empty for nothing more to say).
        why: &'static str,
    },
    /// A value that must compare with another field's value.
    #[error(
        "{field} = {}{}{unit} must be {} {other} = {}{}{unit}{}",
        Num::beside(*value, *other_value),
        sep(unit),
        relation.symbol(),
        Num::beside(*other_value, *value),
        sep(unit),
        note(why)
    )]
    Order {
        /// Dotted field path.
        field: String,
        /// Its value.
        value: f64,
        /// Unit of both.
        unit: &'static str,
        /// How it must compare.
        relation: Relation,
        /// The other field.
        other: String,
        /// Its value.
        other_value: f64,
        /// Why (empty for nothing more to say).
        why: &'static str,
    },
    /// Two fields that must be equal differ.
    #[error("{field} = {value} differs from {other} = {other_value}: {why}")]
    Mismatch {
        /// Dotted field path.
        field: String,
        /// Its value.
        value: f64,
        /// The other field.
        other: String,
        /// Its value.
        other_value: f64,
        /// Why they must agree.
        why: &'static str,
    },
    /// A NaN or infinite value.
    #[error("{field} = {value} is not a finite number")]
    NotFinite {
        /// Dotted field path.
        field: String,
        /// The value.
        value: f64,
    },
    /// Two lists that must be as long as each other are not.
    #[error("{field} has {len} entries but {other} has {other_len}: they must have as many")]
    Length {
        /// Dotted field path.
        field: String,
        /// Its length.
        len: usize,
        /// The other list.
        other: String,
        /// Its length.
        other_len: usize,
    },
}

impl FieldError {
    /// The dotted path of the field at fault, e.g. `law.target.alpha_per_s` or
    /// `reference.moves[1].end_s` (for a sum of fields, the first of them).
    pub fn field(&self) -> String {
        match self {
            Self::Config { section, source } => {
                let f = source.field().unwrap_or("");
                let first = f.split(" + ").next().unwrap_or(f);
                if first.is_empty() {
                    (*section).to_string()
                } else {
                    format!("{section}.{first}")
                }
            }
            Self::Limit { field, .. }
            | Self::Order { field, .. }
            | Self::Mismatch { field, .. }
            | Self::NotFinite { field, .. }
            | Self::Length { field, .. } => field.clone(),
        }
    }
}

fn sep(unit: &str) -> &'static str {
    if unit.is_empty() { "" } else { " " }
}

fn note(why: &str) -> String {
    if why.is_empty() {
        String::new()
    } else {
        format!(" ({why})")
    }
}

/// Checks `value` (in `unit`) is finite and compares with `limit` as `relation` says.
pub(crate) fn check(
    field: &str,
    value: f64,
    unit: &'static str,
    relation: Relation,
    limit: f64,
) -> Result<(), FieldError> {
    finite(field, value)?;
    if relation.holds(value, limit) {
        Ok(())
    } else {
        Err(FieldError::Limit {
            field: field.into(),
            value,
            unit,
            relation,
            limit,
            why: "",
        })
    }
}

/// Checks `value` is finite.
pub(crate) fn finite(field: &str, value: f64) -> Result<(), FieldError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(FieldError::NotFinite {
            field: field.into(),
            value,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_value_unit_and_limit() {
        let e = check("simulation.rtol", -1.0, "", Relation::Above, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "simulation.rtol = -1 must be > 0");
        let e = check(
            "sensor.delay_samples",
            9.0,
            "samples",
            Relation::AtMost,
            8.0,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "sensor.delay_samples = 9 samples must be ≤ 8 samples"
        );
        let e = check("x", f64::NAN, "m", Relation::AtLeast, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "x = NaN is not a finite number");
        assert_eq!(e.field(), "x");
    }
}
