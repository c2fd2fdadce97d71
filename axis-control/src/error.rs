//! Configuration errors, with the field, the value in its unit and the limit.

use core::fmt;

/// What kind of configuration error this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A value is NaN or infinite.
    NotFinite,
    /// A value that must be positive is zero or negative.
    NotPositive,
    /// A value that must be negative is zero or positive.
    NotNegative,
    /// A value lies outside its allowed interval.
    OutOfRange,
    /// Two values contradict each other (for example v_min ≥ v_max).
    Inconsistent,
}

/// A law configuration that is invalid on its face (before any stability question).
///
/// Every message reads `field = value unit`, then the limit: a one-sided limit is said as one
/// (`must be > 0`, `must be ≤ 8 samples`), a two-sided one as an interval. Values are printed
/// with at most six significant digits ([`Num`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// `field` is NaN or infinite.
    #[error("{field} = {value} is not a finite number")]
    NotFinite {
        /// Dotted field name, e.g. `estimate.m`.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// `field` must be > 0.
    #[error("{field} = {} must be > 0", Qty(Num::new(*value), unit))]
    NotPositive {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Unit of the value (empty when dimensionless).
        unit: &'static str,
    },
    /// `field` must be < 0.
    #[error("{field} = {} must be < 0{}", Qty(Num::new(*value), unit), Note(" (", meaning, ")"))]
    NotNegative {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Unit of the value.
        unit: &'static str,
        /// What the field is, for the message (e.g. "the compensator pole α of (14)").
        meaning: &'static str,
    },
    /// `field` must lie in [min, max]; an infinite end is no limit on that side.
    #[error("{field} = {}", Range { value: *value, unit, min: *min, max: *max })]
    OutOfRange {
        /// Dotted field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Unit of the value and of the limits.
        unit: &'static str,
        /// Lowest allowed value (−∞ for none).
        min: f64,
        /// Highest allowed value (+∞ for none).
        max: f64,
    },
    /// `field` must be below `other`: two fields contradict each other.
    #[error(
        "{field} = {} must be < {other} = {}{}",
        Qty(Num::beside(*value, *other_value), unit),
        Qty(Num::beside(*other_value, *value), unit),
        Note(": ", reason, "")
    )]
    Inconsistent {
        /// Dotted field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The field it must stay below.
        other: &'static str,
        /// That field's value.
        other_value: f64,
        /// Unit of both.
        unit: &'static str,
        /// Why (empty for no explanation).
        reason: &'static str,
    },
    /// The configuration is valid field by field but gives a law that cannot be designed.
    #[error("{what}")]
    Design {
        /// What failed.
        what: &'static str,
    },
}

impl ConfigError {
    /// The kind of error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Self::NotFinite { .. } => ErrorKind::NotFinite,
            Self::NotPositive { .. } => ErrorKind::NotPositive,
            Self::NotNegative { .. } => ErrorKind::NotNegative,
            Self::OutOfRange { .. } => ErrorKind::OutOfRange,
            Self::Inconsistent { .. } | Self::Design { .. } => ErrorKind::Inconsistent,
        }
    }

    /// The dotted name of the field at fault (the first of two for [`ConfigError::Inconsistent`];
    /// `None` for a design failure).
    pub fn field(&self) -> Option<&'static str> {
        match self {
            Self::NotFinite { field, .. }
            | Self::NotPositive { field, .. }
            | Self::NotNegative { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::Inconsistent { field, .. } => Some(field),
            Self::Design { .. } => None,
        }
    }
}

/// The value and limit part of [`ConfigError::OutOfRange`].
struct Range<'a> {
    value: f64,
    unit: &'a str,
    min: f64,
    max: f64,
}

impl fmt::Display for Range<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Self {
            value,
            unit,
            min,
            max,
        } = *self;
        let limit = if value < min { min } else { max };
        write!(f, "{}", Qty(Num::beside(value, limit), unit))?;
        match (min.is_finite(), max.is_finite()) {
            (true, true) => write!(
                f,
                " is outside [{}, {}]{}{unit}",
                Num::new(min),
                Num::new(max),
                sep(unit)
            ),
            (true, false) => write!(f, " must be ≥ {}", Qty(Num::new(min), unit)),
            (false, true) => write!(f, " must be ≤ {}", Qty(Num::new(max), unit)),
            (false, false) => f.write_str(" is out of range"),
        }
    }
}

/// An optional note: `before note after`, or nothing when the note is empty.
struct Note<'a>(&'static str, &'a str, &'static str);

impl fmt::Display for Note<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.1.is_empty() {
            Ok(())
        } else {
            write!(f, "{}{}{}", self.0, self.1, self.2)
        }
    }
}

/// A number printed for people: the shortest digits that read back as the value, rounded to six
/// significant digits when there are more; fixed notation from 0.001 to below 1e6, scientific
/// (`5e-7`, `1.79769e308`) outside that.
///
/// `format!("{}", Num::new(1256.64))` is `1256.64`, `Num::new(0.1 + 0.2)` is `0.3`,
/// `Num::new(2e-4)` is `2e-4`, `Num::new(1e-7)` is `1e-7`, `Num::new(f64::MAX)` is
/// `1.79769e308`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num {
    value: f64,
    digits: usize,
}

/// Significant digits [`Num`] keeps.
const NUM_DIGITS: usize = 6;

impl Num {
    /// `value` with at most six significant digits.
    pub fn new(value: f64) -> Self {
        Self {
            value,
            digits: NUM_DIGITS,
        }
    }

    /// `value` printed next to `limit`: with six significant digits, or with all its digits when
    /// six would print it equal to a different `limit` (so "1.0000001 must be ≤ 1" never reads
    /// "1 must be ≤ 1").
    pub fn beside(value: f64, limit: f64) -> Self {
        let short = Self::new(value);
        if value != limit && Buf::of(short) == Buf::of(Self::new(limit)) {
            Self { value, digits: 17 }
        } else {
            short
        }
    }
}

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.value;
        if !v.is_finite() {
            return write!(f, "{v}");
        }
        if v == 0.0 {
            return f.write_str("0");
        }
        // Shortest round-trip digits, d.ddde±x; rounded when longer than `digits`.
        let mut sci = Buf::new();
        write_sci(&mut sci, v, self.digits)?;
        let s = sci.as_str();
        let (mantissa, exp) = s.split_once('e').unwrap_or((s, "0"));
        let exp: i32 = exp.parse().unwrap_or(0);
        if (-3..6).contains(&exp) {
            let sig = mantissa.bytes().filter(u8::is_ascii_digit).count();
            let decimals = (sig as i32 - 1 - exp).max(0) as usize;
            let mut fixed = Buf::new();
            fmt::Write::write_fmt(&mut fixed, format_args!("{v:.decimals$}"))?;
            f.write_str(trim_zeros(fixed.as_str()))
        } else {
            write!(f, "{}e{exp}", trim_zeros(mantissa))
        }
    }
}

/// Writes `v` in scientific notation with its shortest digits, or rounded to `digits`
/// significant digits if it has more.
fn write_sci(out: &mut Buf, v: f64, digits: usize) -> fmt::Result {
    let mut shortest = Buf::new();
    fmt::Write::write_fmt(&mut shortest, format_args!("{v:e}"))?;
    let s = shortest.as_str();
    let mantissa = s.split_once('e').map_or(s, |(m, _)| m);
    let sig = mantissa.bytes().filter(u8::is_ascii_digit).count();
    if sig <= digits {
        out.push(s)
    } else {
        let p = digits - 1;
        fmt::Write::write_fmt(out, format_args!("{v:.p$e}"))
    }
}

/// Drops trailing zeros after a decimal point, and the point itself if nothing follows.
fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// A value with its unit, separated by a space unless the unit is empty.
struct Qty<'a>(Num, &'a str);

impl fmt::Display for Qty<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}{}", self.0, sep(self.1), self.1)
    }
}

fn sep(unit: &str) -> &'static str {
    if unit.is_empty() { "" } else { " " }
}

/// A small stack buffer for formatting without allocation (this crate is `no_std`).
#[derive(PartialEq, Eq)]
struct Buf {
    bytes: [u8; 48],
    len: usize,
}

impl Buf {
    fn new() -> Self {
        Self {
            bytes: [0; 48],
            len: 0,
        }
    }

    fn of(n: Num) -> Self {
        let mut b = Self::new();
        // A Num always fits in 48 bytes (at most 17 digits, sign, point and exponent).
        let _ = fmt::Write::write_fmt(&mut b, format_args!("{n}"));
        b
    }

    fn push(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        let dst = self.bytes.get_mut(self.len..end).ok_or(fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }

    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl fmt::Write for Buf {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push(s)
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

/// Checks that `value` (in `unit`) is finite and > 0.
pub(crate) fn positive(
    field: &'static str,
    value: f64,
    unit: &'static str,
) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::NotPositive { field, value, unit })
    }
}

/// Checks that `value` (in `unit`) is finite and < 0; `meaning` says what the field is.
pub(crate) fn negative(
    field: &'static str,
    value: f64,
    unit: &'static str,
    meaning: &'static str,
) -> Result<f64, ConfigError> {
    finite(field, value)?;
    if value < 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::NotNegative {
            field,
            value,
            unit,
            meaning,
        })
    }
}

/// Checks that `value` (in `unit`) is finite and in [min, max]; pass ±∞ for an open side.
pub(crate) fn in_range(
    field: &'static str,
    value: f64,
    unit: &'static str,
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
            unit,
            min,
            max,
        })
    }
}

/// Checks that `value` < `other_value`.
pub(crate) fn below(
    (field, value): (&'static str, f64),
    (other, other_value): (&'static str, f64),
    unit: &'static str,
    reason: &'static str,
) -> Result<(), ConfigError> {
    if value < other_value {
        Ok(())
    } else {
        Err(ConfigError::Inconsistent {
            field,
            value,
            other,
            other_value,
            unit,
            reason,
        })
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    extern crate std;
    use super::*;
    use std::format;
    use std::string::ToString;

    #[test]
    fn numbers_have_sensible_digits() {
        let cases = [
            (2.0, "2"),
            (-1.0, "-1"),
            (0.0, "0"),
            (1256.64, "1256.64"),
            (0.1 + 0.2, "0.3"),
            (2e-4, "2e-4"),
            (0.002, "0.002"),
            (1e-7, "1e-7"),
            (5e5, "500000"),
            (1e6, "1e6"),
            (2.5e-11, "2.5e-11"),
            (f64::MAX, "1.79769e308"),
            (-f64::MIN_POSITIVE, "-2.22507e-308"),
            (0.00012000000000000002, "1.2e-4"),
            (999_999.7, "1e6"),
            (123_456.7, "123457"),
            (f64::NAN, "NaN"),
        ];
        for (v, want) in cases {
            assert_eq!(format!("{}", Num::new(v)), want, "{v:e}");
        }
    }

    #[test]
    fn a_value_next_to_its_limit_keeps_its_digits() {
        assert_eq!(format!("{}", Num::beside(1.0000001, 1.0)), "1.0000001");
        assert_eq!(format!("{}", Num::beside(2.0, 1.0)), "2");
        // Full digits only where six would read equal to the limit: 0.1 + 0.2 beside 1 is 0.3.
        assert_eq!(format!("{}", Num::beside(0.1 + 0.2, 1.0)), "0.3");
        assert_eq!(format!("{}", Num::beside(1.0, 1.0)), "1");
    }

    #[test]
    fn one_sided_limits_read_as_one_sided() {
        let e = in_range("bounds.dvh_slope", -1.0, "V/m", 0.0, f64::INFINITY).unwrap_err();
        assert_eq!(e.to_string(), "bounds.dvh_slope = -1 V/m must be ≥ 0 V/m");
        let e = in_range("delay", 9.0, "samples", f64::NEG_INFINITY, 8.0).unwrap_err();
        assert_eq!(e.to_string(), "delay = 9 samples must be ≤ 8 samples");
        let e = in_range("rate_hz", 2e7, "Hz", 1.0, 1e7).unwrap_err();
        assert_eq!(e.to_string(), "rate_hz = 2e7 Hz is outside [1, 1e7] Hz");
        let e = negative("target.alpha_per_s", 2.0, "/s", "the pole").unwrap_err();
        assert_eq!(
            e.to_string(),
            "target.alpha_per_s = 2 /s must be < 0 (the pole)"
        );
        assert_eq!(e.kind(), ErrorKind::NotNegative);
        let e = below(("a", 5e-4), ("b", 4e-4), "V", "why").unwrap_err();
        assert_eq!(e.to_string(), "a = 5e-4 V must be < b = 4e-4 V: why");
        // Strictly below: equal is refused, the next value down is not.
        assert!(below(("a", 4e-4), ("b", 4e-4), "V", "").is_err());
        assert!(below(("a", 4e-4_f64.next_down()), ("b", 4e-4), "V", "").is_ok());
    }
}
