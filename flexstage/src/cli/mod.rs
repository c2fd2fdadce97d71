//! The `flexstage` command line.

pub mod can;
pub mod demo;
pub mod law;
pub mod plan;
pub mod reproduce;
pub mod reproduce_output;
pub mod run;
pub mod sdo;
pub mod sim;

use std::path::Path;

use anyhow::{Context, Result};

use manipulator::stage::{FLEXSTAGE_3PRR_URDF, PlanarStage};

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

/// Refuses a CAN FD data bit rate below the arbitration bit rate (both bit/s), naming the
/// options: the data phase of CAN FD runs at least as fast as arbitration.
pub(crate) fn check_fd_bitrates(bitrate_bps: f64, fd_data_bitrate_bps: f64) -> Result<()> {
    if fd_data_bitrate_bps < bitrate_bps {
        anyhow::bail!(
            "--fd-data-bitrate {} bit/s must be ≥ --bitrate {} bit/s: the CAN FD data phase runs \
             at least as fast as arbitration",
            axis_control::Num::new(fd_data_bitrate_bps),
            axis_control::Num::new(bitrate_bps)
        );
    }
    Ok(())
}

/// The option's name as typed (`--rate`), for messages.
fn option_name(arg: Option<&clap::Arg>) -> String {
    arg.map_or_else(String::new, |a| match a.get_long() {
        Some(l) => format!("--{l}"),
        None => a.get_id().to_string(),
    })
}

/// A clap refusal that reads `error: --rate -5 must be a finite number > 0`.
fn refusal(cmd: &clap::Command, message: String) -> clap::Error {
    clap::Error::raw(clap::error::ErrorKind::ValueValidation, message).format(&mut cmd.clone())
}

/// Value parser for a finite number above (or at) a lower limit. Its refusal names the option
/// and the value: `--rate -5 must be a finite number > 0`. Give the option
/// `allow_hyphen_values = true` so that clap hands `-5` (and `-1e-9`, `-inf`, which clap's
/// negative-number test does not take for numbers) to it instead of reading a flag; a forgotten
/// value then reads `--rate --out is not a number (expected a finite number > 0)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Number {
    min: f64,
    /// Whether `min` itself is allowed.
    inclusive: bool,
}

/// A finite number > 0.
pub(crate) const fn positive_f64() -> Number {
    Number {
        min: 0.0,
        inclusive: false,
    }
}

/// A finite number ≥ 0.
pub(crate) const fn non_negative_f64() -> Number {
    Number {
        min: 0.0,
        inclusive: true,
    }
}

impl Number {
    fn limit(&self) -> String {
        format!(
            "a finite number {} {}",
            if self.inclusive { "≥" } else { ">" },
            axis_control::Num::new(self.min)
        )
    }
}

impl clap::builder::TypedValueParser for Number {
    type Value = f64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<f64, clap::Error> {
        let name = option_name(arg);
        let text = value.to_string_lossy();
        let Ok(v) = text.trim().parse::<f64>() else {
            return Err(refusal(
                cmd,
                format!("{name} {text} is not a number (expected {})", self.limit()),
            ));
        };
        let ok = v.is_finite() && (v > self.min || (self.inclusive && v == self.min));
        if ok {
            Ok(v)
        } else {
            Err(refusal(
                cmd,
                format!("{name} {text} must be {}", self.limit()),
            ))
        }
    }
}

/// Value parser for a whole number in `min..=max`, refused with the option's name:
/// `--delay -1 must be a whole number from 0 to 8`. Use with `allow_hyphen_values = true`.
#[derive(Debug)]
pub(crate) struct Whole<T> {
    min: u64,
    /// The largest allowed value; `None` for whatever `T` holds.
    max: Option<u64>,
    ty: std::marker::PhantomData<fn() -> T>,
}

impl<T> Clone for Whole<T> {
    fn clone(&self) -> Self {
        Self {
            min: self.min,
            max: self.max,
            ty: std::marker::PhantomData,
        }
    }
}

/// A whole number ≥ `min`, up to what `T` holds.
pub(crate) fn at_least<T: TryFrom<u64> + Bounded>(min: u64) -> Whole<T> {
    Whole {
        min,
        max: None,
        ty: std::marker::PhantomData,
    }
}

/// A whole number in `min..=max`.
pub(crate) fn whole<T: TryFrom<u64> + Bounded>(min: u64, max: u64) -> Whole<T> {
    Whole {
        min,
        max: Some(max.min(T::MAX_U64)),
        ty: std::marker::PhantomData,
    }
}

/// The largest value of an unsigned integer type, as u64.
pub(crate) trait Bounded {
    /// `T::MAX as u64`.
    const MAX_U64: u64;
}

impl Bounded for u8 {
    const MAX_U64: u64 = u8::MAX as u64;
}

impl Bounded for u32 {
    const MAX_U64: u64 = u32::MAX as u64;
}

impl Bounded for u64 {
    const MAX_U64: u64 = u64::MAX;
}

impl Bounded for usize {
    const MAX_U64: u64 = usize::MAX as u64;
}

impl<T: Bounded> Whole<T> {
    fn limit(&self, v: Option<u64>) -> String {
        match self.max {
            Some(max) => format!("a whole number from {} to {max}", self.min),
            None if v.is_some_and(|v| v > T::MAX_U64) => {
                format!("a whole number ≤ {}", T::MAX_U64)
            }
            None => format!("a whole number ≥ {}", self.min),
        }
    }
}

impl<T> clap::builder::TypedValueParser for Whole<T>
where
    T: TryFrom<u64> + Bounded + Clone + Send + Sync + 'static,
{
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<T, clap::Error> {
        let name = option_name(arg);
        let text = value.to_string_lossy();
        let parsed: Option<i128> = text.trim().parse().ok();
        let as_u64 = parsed.and_then(|v| u64::try_from(v).ok());
        let refuse = || refusal(cmd, format!("{name} {text} must be {}", self.limit(as_u64)));
        let v = as_u64.ok_or_else(refuse)?;
        if v < self.min || self.max.is_some_and(|max| v > max) {
            return Err(refuse());
        }
        T::try_from(v).map_err(|_| refuse())
    }
}
