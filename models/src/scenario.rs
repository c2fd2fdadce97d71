//! Scenario files: everything needed to rerun a one-axis case, in TOML.
//!
//! `scenarios/liaw2005.toml` is the paper's Section VI (Table I, ζ = 1, w_n = 1256.64 rad/s,
//! α = −1, e_pss = 0.1 µm, ε = 1 V, k_s = 500 V·s/m, f_e = 0, the 5 V bias, and the Fig. 3
//! reference). Every field is required, so a file always says what it runs; the tables are
//! `[plant]`, `[law]` (with `estimate`, `bounds`, `target`, `limits`), `[sampled]`,
//! `[hysteresis]`, `[sensor]`, `[reference]` and `[simulation]`. Unknown keys are errors.

use std::path::Path;

use axis_control::{LawConfig, SampledConfig};
use serde::{Deserialize, Serialize};

use crate::hysteresis::HysteresisSpec;
use crate::pea::PeaParams;
use crate::sensor::SensorSpec;
use crate::trajectory::Trajectory;

/// The paper's scenario, embedded so the default run needs no file.
pub const LIAW2005_TOML: &str = include_str!("../scenarios/liaw2005.toml");

/// Numerical settings of the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Relative tolerance of the adaptive RK45 (continuous law).
    pub rtol: f64,
    /// Absolute tolerance on position, m (velocity and ξ tolerances scale from it by w_n).
    pub atol_m: f64,
    /// Largest RK45 step, s.
    pub h_max_s: f64,
    /// Largest RK4 substep of the plant between samples (sampled laws), s.
    pub max_substep_s: f64,
    /// Interval between rows of `trace.csv` for the continuous law, s.
    pub trace_interval_s: f64,
    /// Length of the rest window at the end of each dwell, s.
    pub rest_window_s: f64,
}

/// A one-axis scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name.
    pub name: String,
    /// Exact plant coefficients (Table I "Exact Values").
    pub plant: PeaParams,
    /// The paper's law: estimates, bounds, target, gains, bias and amplifier limits.
    pub law: LawConfig,
    /// The sampled-data law's settings.
    pub sampled: SampledConfig,
    /// Hysteresis model of the plant.
    pub hysteresis: HysteresisSpec,
    /// Sensor model.
    pub sensor: SensorSpec,
    /// Reference trajectory.
    pub reference: Trajectory,
    /// Numerical settings.
    pub simulation: SimulationSpec,
}

/// A scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML does not match the format (the message names the key and line).
    #[error("scenario {path}: {message}")]
    Parse {
        /// The path.
        path: String,
        /// toml's message.
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("scenario {path}: {message}")]
    Invalid {
        /// The path.
        path: String,
        /// Which field, its value and its limit.
        message: String,
    },
}

fn positive(field: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{field} = {v} must be > 0"))
    }
}

impl Scenario {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Self = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: origin.into(),
            message: e.to_string(),
        })?;
        s.validate().map_err(|message| ScenarioError::Invalid {
            path: origin.into(),
            message,
        })?;
        Ok(s)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The embedded paper scenario.
    pub fn liaw2005() -> Result<Self, ScenarioError> {
        Self::from_toml(LIAW2005_TOML, "models/scenarios/liaw2005.toml (embedded)")
    }

    /// Checks every value; the message names the field, the value and the limit.
    pub fn validate(&self) -> Result<(), String> {
        positive("plant.m", self.plant.m)?;
        positive("plant.b", self.plant.b)?;
        positive("plant.k", self.plant.k)?;
        self.law.validate().map_err(|e| format!("law.{e}"))?;
        self.sampled
            .validate()
            .map_err(|e| format!("sampled.{e}"))?;
        self.sensor.validate()?;
        if self.sampled.sensor_delay_samples != self.sensor.delay_samples {
            return Err(format!(
                "sampled.sensor_delay_samples = {} differs from sensor.delay_samples = {}: the law must be told the sensor's delay",
                self.sampled.sensor_delay_samples, self.sensor.delay_samples
            ));
        }
        self.reference.validate()?;
        if let HysteresisSpec::PrandtlIshlinskii(p) = &self.hysteresis {
            p.validate()?;
        }
        let s = &self.simulation;
        positive("simulation.rtol", s.rtol)?;
        positive("simulation.atol_m", s.atol_m)?;
        positive("simulation.h_max_s", s.h_max_s)?;
        positive("simulation.max_substep_s", s.max_substep_s)?;
        positive("simulation.trace_interval_s", s.trace_interval_s)?;
        positive("simulation.rest_window_s", s.rest_window_s)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_scenario_is_the_paper() {
        let s = Scenario::liaw2005().unwrap();
        assert_eq!(
            s.plant,
            PeaParams {
                m: 5e-4,
                b: 20.0,
                k: 5e5
            }
        );
        assert_eq!(s.law.estimate.k, 4e5);
        assert_eq!(s.law.bounds.dvh, 20.0);
        assert_eq!(s.law.target.omega_n_rad_s, 1256.64);
        assert_eq!(s.reference.moves.len(), 2);
    }

    #[test]
    fn bad_values_name_the_field() {
        let bad = LIAW2005_TOML.replace("alpha_per_s = -1.0", "alpha_per_s = 2.0");
        let e = Scenario::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("target.alpha_per_s = 2"), "{e}");
        let bad = LIAW2005_TOML.replace("ks = 500.0", "ks = -1.0");
        let e = Scenario::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("ks = -1 must be > 0"), "{e}");
        let bad = LIAW2005_TOML.replace("ks = 500.0", "ks = 500.0\nkz = 1.0");
        let e = Scenario::from_toml(&bad, "t").unwrap_err().to_string();
        assert!(e.contains("kz"), "{e}");
    }
}
