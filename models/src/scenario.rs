//! Scenario files: everything needed to rerun a one-axis case, in TOML.
//!
//! `scenarios/liaw2005.toml` is the paper's Section VI (Table I, ζ = 1, w_n = 1256.64 rad/s,
//! α = −1, e_pss = 0.1 µm, ε = 1 V, k_s = 500 V·s/m, f_e = 0, the 5 V bias, and the Fig. 3
//! reference). Every field is required, so a file always says what it runs; the tables are
//! `[plant]`, `[law]` (with `estimate`, `bounds`, `target`, `limits`), `[sampled]`,
//! `[hysteresis]`, `[sensor]`, `[reference]` and `[simulation]`. Unknown keys are errors.

use std::path::Path;

use toml::Spanned;
use toml::de::DeValue;

use axis_control::{BoundViolation, BoundViolations, LawConfig, PlantEstimate, SampledConfig};
use serde::{Deserialize, Serialize};

use crate::field::{FieldError, Relation, check};
use crate::hysteresis::HysteresisSpec;
use crate::pea::PeaParams;
use crate::sensor::SensorSpec;
use crate::trajectory::Trajectory;

/// The paper's scenario, embedded so the default run needs no file.
pub const LIAW2005_TOML: &str = include_str!("../scenarios/liaw2005.toml");

/// How messages name the embedded scenario.
pub const LIAW2005_ORIGIN: &str = "models/scenarios/liaw2005.toml (embedded)";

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

/// A scenario could not be loaded. Each message starts with the file and, where the fault sits
/// at one place in it, the line (`scenario s.toml:40: …`).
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
    /// The TOML does not match the format (unknown key, wrong type, missing field, bad syntax).
    #[error("scenario {}: {message}", At(path, *line, *column))]
    Parse {
        /// The path.
        path: String,
        /// Line of the fault, 1-based, when toml gives one.
        line: Option<usize>,
        /// Column of the fault, 1-based.
        column: Option<usize>,
        /// toml's message, which names the key.
        message: String,
    },
    /// A value is out of its allowed range.
    #[error("scenario {}: {source}", At(path, *line, None))]
    Invalid {
        /// The path.
        path: String,
        /// Line of the field (or of its table when the field is not written out), 1-based.
        line: Option<usize>,
        /// Which field, its value and its limit.
        source: Box<FieldError>,
    },
}

/// `path`, `path:line` or `path:line:column`.
struct At<'a>(&'a str, Option<usize>, Option<usize>);

impl std::fmt::Display for At<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.1, self.2) {
            (Some(l), Some(c)) => write!(f, "{}:{l}:{c}", self.0),
            (Some(l), None) => write!(f, "{}:{l}", self.0),
            _ => f.write_str(self.0),
        }
    }
}

/// A plant coefficient of a scenario outside the bounds (12) around the law's estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantOutsideBounds {
    /// Where the scenario came from.
    pub origin: String,
    /// Line of the coefficient in `[plant]`, 1-based, when known.
    pub line: Option<usize>,
    /// The coefficient, its value, estimate, bound and excess.
    pub violation: BoundViolation,
}

impl std::fmt::Display for PlantOutsideBounds {
    /// E.g. `scenario s.toml:8: plant.m (estimate law.estimate.m, bound law.bounds.dm):
    /// m = 500000 V·s²/m differs from its estimate …`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.violation.coefficient.symbol();
        write!(
            f,
            "scenario {}: plant.{s} (estimate law.estimate.{s}, bound law.bounds.d{s}): {}",
            At(&self.origin, self.line, None),
            self.violation
        )
    }
}

/// Line (1-based) and column (1-based, in characters) of byte offset `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Line of the dotted `path` (`law.target.alpha_per_s`, `reference.moves[1].end_s`) in the TOML
/// `text`: of the value itself, or of the deepest table on the path that is written out.
fn line_of(text: &str, path: &str) -> Option<usize> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut node: Option<&Spanned<DeValue>> = None;
    for segment in path.split('.') {
        let (key, indices) = match segment.split_once('[') {
            Some((k, rest)) => (k, rest),
            None => (segment, ""),
        };
        let found = match node {
            None => doc
                .get_ref()
                .iter()
                .find(|(k, _)| k.get_ref().as_ref() == key)
                .map(|(_, v)| v),
            Some(n) => n.get_ref().get(key),
        };
        let Some(mut next) = found else { break };
        for index in indices.split('[').filter(|i| !i.is_empty()) {
            let Some(item) = index
                .trim_end_matches(']')
                .parse::<usize>()
                .ok()
                .and_then(|i| next.get_ref().get(i))
            else {
                break;
            };
            next = item;
        }
        node = Some(next);
    }
    node.map(|n| line_col(text, n.span().start).0)
}

impl Scenario {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Self = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|r| line_col(text, r.start));
            ScenarioError::Parse {
                path: origin.into(),
                line: at.map(|a| a.0),
                column: at.map(|a| a.1),
                message: e.message().trim_end().to_string(),
            }
        })?;
        s.validate().map_err(|source| ScenarioError::Invalid {
            path: origin.into(),
            line: line_of(text, &source.field()),
            source: Box::new(source),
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
        Self::from_toml(LIAW2005_TOML, LIAW2005_ORIGIN)
    }

    /// Checks every value; the error names the field, the value and the limit.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("plant.m", self.plant.m, "V·s²/m", Relation::Above, 0.0)?;
        check("plant.b", self.plant.b, "V·s/m", Relation::Above, 0.0)?;
        check("plant.k", self.plant.k, "V/m", Relation::Above, 0.0)?;
        self.law.validate().map_err(|source| FieldError::Config {
            section: "law",
            source,
        })?;
        self.sampled
            .validate()
            .map_err(|source| FieldError::Config {
                section: "sampled",
                source,
            })?;
        self.sensor.validate()?;
        if self.sampled.sensor_delay_samples != self.sensor.delay_samples {
            return Err(FieldError::Mismatch {
                field: "sampled.sensor_delay_samples".into(),
                value: self.sampled.sensor_delay_samples as f64,
                other: "sensor.delay_samples".into(),
                other_value: self.sensor.delay_samples as f64,
                why: "the law must be told the sensor's delay",
            });
        }
        self.reference.validate()?;
        if let HysteresisSpec::PrandtlIshlinskii(p) = &self.hysteresis {
            p.validate()?;
        }
        let s = &self.simulation;
        for (field, value, unit) in [
            ("simulation.rtol", s.rtol, ""),
            ("simulation.atol_m", s.atol_m, "m"),
            ("simulation.h_max_s", s.h_max_s, "s"),
            ("simulation.max_substep_s", s.max_substep_s, "s"),
            ("simulation.trace_interval_s", s.trace_interval_s, "s"),
            ("simulation.rest_window_s", s.rest_window_s, "s"),
        ] {
            check(field, value, unit, Relation::Above, 0.0)?;
        }
        Ok(())
    }

    /// The plant coefficients (`[plant]`) outside the bounds (12) around the law's estimates
    /// (`[law.estimate]`, `[law.bounds]`): |m − m̂| ≤ δm, |b − b̂| ≤ δb, |k − k̂| ≤ δk.
    pub fn plant_violations(&self) -> BoundViolations {
        self.law.bound_violations(&PlantEstimate {
            m: self.plant.m,
            b: self.plant.b,
            k: self.plant.k,
        })
    }

    /// [`Scenario::plant_violations`] with the scenario's name and the line of each coefficient
    /// in `text` (the TOML the scenario was read from), for warnings.
    pub fn plant_outside_bounds(&self, text: &str, origin: &str) -> Vec<PlantOutsideBounds> {
        self.plant_violations()
            .iter()
            .map(|v| PlantOutsideBounds {
                origin: origin.into(),
                line: line_of(text, &format!("plant.{}", v.coefficient.symbol())),
                violation: *v,
            })
            .collect()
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

    /// Line (1-based) of the first line of the embedded scenario containing `needle`.
    fn line_with(needle: &str) -> usize {
        LIAW2005_TOML
            .lines()
            .position(|l| l.contains(needle))
            .expect("needle in the embedded scenario")
            + 1
    }

    #[test]
    fn bad_values_name_the_file_line_field_value_and_limit() {
        let line = line_with("alpha_per_s = -1.0");
        let bad = LIAW2005_TOML.replace("alpha_per_s = -1.0", "alpha_per_s = 2.0");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "scenario s.toml:{line}: law.target.alpha_per_s = 2 /s must be < 0 ("
            )),
            "{e}"
        );
        assert!(!e.contains("e308"), "{e}");

        let line = line_with("ks = 500.0");
        let bad = LIAW2005_TOML.replace("ks = 500.0", "ks = -1.0");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            format!("scenario s.toml:{line}: law.ks = -1 V·s/m must be > 0")
        );

        let line = line_with("dk = 2e5");
        let bad = LIAW2005_TOML.replace("dk = 2e5", "dk = 5e5");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "scenario s.toml:{line}: law.bounds.dk = 500000 V/m must be < estimate.k = 400000 V/m"
            )),
            "{e}"
        );

        let line = line_with("rate_hz = 2000.0");
        let bad = LIAW2005_TOML.replace("rate_hz = 2000.0", "rate_hz = 0.5");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            format!("scenario s.toml:{line}: sampled.rate_hz = 0.5 Hz is outside [1, 1e7] Hz")
        );
    }

    #[test]
    fn parse_errors_name_the_key_line_and_column() {
        let line = line_with("ks = 500.0");
        let bad = LIAW2005_TOML.replace("ks = 500.0", "ks = 500.0\nkz = 1.0");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!(
                "scenario s.toml:{}:1: unknown field `kz`",
                line + 1
            )),
            "{e}"
        );
        assert!(!e.contains('\n'), "one line: {e}");
        let bad = LIAW2005_TOML.replace("ks = 500.0", "ks = \"fast\"");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert!(e.starts_with(&format!("scenario s.toml:{line}:")), "{e}");
    }

    #[test]
    fn array_entries_and_unwritten_fields_are_located() {
        // The second move ends after the duration: the line of its end_s.
        let bad = LIAW2005_TOML.replace("end_s = 0.65", "end_s = 0.9");
        let line = line_with("end_s = 0.65");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "scenario s.toml:{line}: reference.moves[1].end_s = 0.9 s must be ≤ \
                 reference.duration_s = 0.8 s"
            )
        );
        // The delay sum is located at its first field.
        let bad =
            LIAW2005_TOML.replace("transport_delay_samples = 1", "transport_delay_samples = 9");
        let line = line_with("transport_delay_samples = 1");
        let e = Scenario::from_toml(&bad, "s.toml").unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "scenario s.toml:{line}: sampled.transport_delay_samples + sensor_delay_samples = \
                 9 samples must be ≤ 8 samples"
            )
        );
        assert_eq!(
            line_of(LIAW2005_TOML, "law.bounds.dvh_slope"),
            Some(line_with("[law.bounds]"))
        );
        assert_eq!(line_of(LIAW2005_TOML, "nowhere.x"), None);
    }

    #[test]
    fn plant_violations_name_each_coefficient_and_its_line() {
        let s = Scenario::liaw2005().unwrap();
        assert!(
            s.plant_violations().is_empty(),
            "Table I's plant is inside (12)"
        );
        // m and k swapped: both outside, b inside.
        let swapped = LIAW2005_TOML
            .replace("m = 5e-4", "m = 5e5")
            .replace("k = 5e5", "k = 5e-4");
        let s = Scenario::from_toml(&swapped, "s.toml").unwrap();
        let found = s.plant_outside_bounds(&swapped, "s.toml");
        assert_eq!(found.len(), 2);
        let m_line = line_with("m = 5e-4");
        assert_eq!(found[0].line, Some(m_line));
        assert_eq!(
            found[0].to_string(),
            format!(
                "scenario s.toml:{m_line}: plant.m (estimate law.estimate.m, bound law.bounds.dm): \
                 m = 500000 V·s²/m differs from its estimate 4e-4 V·s²/m by 500000 V·s²/m, \
                 beyond the bound δm = 2e-4 V·s²/m of (12) by 500000 V·s²/m"
            )
        );
        assert_eq!(found[1].violation.coefficient.symbol(), "k");
        assert_eq!(found[1].line, Some(line_with("k = 5e5")));
    }
}
