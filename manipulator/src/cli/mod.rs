//! The `flexstage` command line.

pub mod can;
pub mod demo;
pub mod law;
pub mod plan;
pub mod reproduce;
pub mod run;
pub mod sim;

/// Parses a finite number > 0 (for clap).
pub(crate) fn positive_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|e| format!("{s:?} is not a number: {e}"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be a finite number > 0"))
    }
}

/// Parses a finite number >= 0 (for clap).
pub(crate) fn non_negative_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|e| format!("{s:?} is not a number: {e}"))?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be a finite number >= 0"))
    }
}
