//! The `flexstage` command line.

pub mod can;
pub mod demo;
pub mod law;
pub mod plan;
pub mod reproduce;
pub mod run;
pub mod sim;

use std::path::Path;

use anyhow::{Context, Result};

use crate::stage::{FLEXSTAGE_3PRR_URDF, PlanarStage};

/// How messages name the embedded stage.
pub const EMBEDDED_STAGE: &str = "models/stages/flexstage_3prr.urdf (embedded)";

/// The stage description at `path`, given with the command-line option `option` (`--stage`,
/// `--sim-stage`), checked for the planar solver; without a path, the embedded 3-PRR stage.
/// Errors read `--sim-stage: FILE:LINE:COLUMN: what is wrong` (the line where the fault sits in
/// one element or attribute).
pub fn load_stage(option: &str, path: Option<&Path>) -> Result<PlanarStage> {
    let stage = match path {
        Some(p) => PlanarStage::from_urdf_file(p),
        None => PlanarStage::from_urdf_text(FLEXSTAGE_3PRR_URDF, EMBEDDED_STAGE),
    };
    stage.with_context(|| option.to_string())
}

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
