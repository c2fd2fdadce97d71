//! Position sensor: additive Gaussian noise, quantisation and an optional sample delay.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use axis_control::sampled::MAX_DELAY_SAMPLES;

use crate::field::{FieldError, Relation, check};

/// Sensor description.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// RMS of the additive white noise, m. Default 0.
    #[serde(default)]
    pub noise_rms_m: f64,
    /// Quantum (LSB), m; 0 for none. Default 0.
    #[serde(default)]
    pub quantum_m: f64,
    /// Samples between measuring and delivering a reading. Default 0.
    #[serde(default)]
    pub delay_samples: usize,
    /// Seed of the noise generator. Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            noise_rms_m: 0.0,
            quantum_m: 0.0,
            delay_samples: 0,
            seed: 1,
        }
    }
}

impl SensorSpec {
    /// Checks the fields; the error names the field (`sensor.…`), its value and the limit.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            "sensor.noise_rms_m",
            self.noise_rms_m,
            "m",
            Relation::AtLeast,
            0.0,
        )?;
        check(
            "sensor.quantum_m",
            self.quantum_m,
            "m",
            Relation::AtLeast,
            0.0,
        )?;
        check(
            "sensor.delay_samples",
            self.delay_samples as f64,
            "samples",
            Relation::AtMost,
            MAX_DELAY_SAMPLES as f64,
        )
    }
}

/// A running sensor.
#[derive(Debug, Clone)]
pub struct Sensor {
    spec: SensorSpec,
    noise: Option<Normal<f64>>,
    rng: StdRng,
    queue: VecDeque<f64>,
}

impl Sensor {
    /// A sensor; the delay line starts filled with `initial_m`.
    pub fn new(spec: SensorSpec, initial_m: f64) -> Result<Self, FieldError> {
        spec.validate()?;
        let noise = if spec.noise_rms_m > 0.0 {
            Some(
                Normal::new(0.0, spec.noise_rms_m).map_err(|_| FieldError::NotFinite {
                    field: "sensor.noise_rms_m".into(),
                    value: spec.noise_rms_m,
                })?,
            )
        } else {
            None
        };
        let queue = std::iter::repeat_n(initial_m, spec.delay_samples).collect();
        Ok(Self {
            spec,
            noise,
            rng: StdRng::seed_from_u64(spec.seed),
            queue,
        })
    }

    /// Measures the true position `x_m` now and returns the reading delivered now (taken
    /// `delay_samples` ago), noisy and quantised.
    pub fn sample(&mut self, x_m: f64) -> f64 {
        let mut y = x_m + self.noise.map_or(0.0, |n| n.sample(&mut self.rng));
        if self.spec.quantum_m > 0.0 {
            y = (y / self.spec.quantum_m).round() * self.spec.quantum_m;
        }
        self.queue.push_back(y);
        self.queue.pop_front().unwrap_or(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_quantum_and_noise_statistics() {
        let mut s = Sensor::new(
            SensorSpec {
                quantum_m: 1e-9,
                delay_samples: 2,
                ..Default::default()
            },
            0.0,
        )
        .unwrap();
        assert_eq!(s.sample(1.4e-9), 0.0);
        assert_eq!(s.sample(2.6e-9), 0.0);
        assert!((s.sample(0.0) - 1e-9).abs() < 1e-24);
        assert!((s.sample(0.0) - 3e-9).abs() < 1e-24);
        let mut n = Sensor::new(
            SensorSpec {
                noise_rms_m: 5e-11,
                ..Default::default()
            },
            0.0,
        )
        .unwrap();
        let k = 200_000;
        let rms = ((0..k).map(|_| n.sample(0.0).powi(2)).sum::<f64>() / k as f64).sqrt();
        assert!((rms - 5e-11).abs() < 1e-12, "rms {rms}");
    }
}
