//! The amplifier's output stage: range clamp and slew limit.

use crate::error::{ConfigError, below, finite, positive};

/// The amplifier's voltage range and slew-rate limit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct OutputLimits {
    /// Lowest voltage the amplifier may be commanded to, V. Default −20 (a typical PEA amplifier).
    pub v_min: f64,
    /// Highest voltage, V. Default 120.
    pub v_max: f64,
    /// Largest voltage change per second, V/s. Default 1e5 (a 100 V step in 1 ms).
    pub slew_v_per_s: f64,
}

impl Default for OutputLimits {
    fn default() -> Self {
        Self {
            v_min: -20.0,
            v_max: 120.0,
            slew_v_per_s: 1e5,
        }
    }
}

impl OutputLimits {
    /// Checks the limits are finite, ordered and the slew positive.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("limits.v_min", self.v_min)?;
        finite("limits.v_max", self.v_max)?;
        positive("limits.slew_v_per_s", self.slew_v_per_s, "V/s")?;
        below(
            ("limits.v_min", self.v_min),
            ("limits.v_max", self.v_max),
            "V",
            "",
        )
    }

    /// Clamps `v` to [v_min, v_max]. NaN maps to the midpoint's nearest safe value, v_min.max(0).
    pub fn clamp(&self, v: f64) -> f64 {
        if v.is_nan() {
            self.v_min.max(0.0).min(self.v_max)
        } else {
            v.clamp(self.v_min, self.v_max)
        }
    }
}

/// Range clamp and slew limit applied once per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputStage {
    limits: OutputLimits,
    max_step_v: f64,
    rest_v: f64,
    last_v: f64,
}

impl OutputStage {
    /// An output stage for period `dt_s`, starting (and resetting) at `rest_v`.
    pub fn new(limits: OutputLimits, dt_s: f64, rest_v: f64) -> Self {
        let rest_v = limits.clamp(rest_v);
        Self {
            limits,
            max_step_v: limits.slew_v_per_s * dt_s,
            rest_v,
            last_v: rest_v,
        }
    }

    /// Limits `raw_v` and remembers the result. Returns (voltage, limited?).
    pub fn apply(&mut self, raw_v: f64) -> (f64, bool) {
        let clamped = self.limits.clamp(raw_v);
        let v = clamped.clamp(self.last_v - self.max_step_v, self.last_v + self.max_step_v);
        // NaN never compares equal, so a NaN input also reports `limited`.
        let limited = v != raw_v;
        self.last_v = v;
        (v, limited)
    }

    /// The last voltage sent, V.
    pub fn last(&self) -> f64 {
        self.last_v
    }

    /// Back to the rest voltage.
    pub fn reset(&mut self) {
        self.last_v = self.rest_v;
    }
}
