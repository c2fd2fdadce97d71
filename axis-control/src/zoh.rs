//! The paper's law (29) evaluated at a sample rate and held: the naive realization.
//!
//! Each sample it takes the measured position, estimates ẋ by a backward difference, advances
//! the compensator (14) by one forward-Euler step, evaluates (29), and holds the result for the
//! period. [`crate::stability`] refuses it at CAN rates: with Table I gains the σ-loop pole sits
//! near −(k_s + d/Δ)/m̂ ≈ −1.6e6 rad/s, so a period above ~1 µs overshoots it.

use crate::config::LawConfig;
use crate::error::{ConfigError, positive};
use crate::output::OutputStage;
use crate::paper::{PaperLaw, Switching};
use crate::{Command, Reference, SampledController};

/// The law (29) sampled at `rate_hz` with a zero-order hold.
#[derive(Debug, Clone)]
pub struct ZohLaw {
    law: PaperLaw,
    dt: f64,
    xi: f64,
    last_x: Option<f64>,
    out: OutputStage,
}

impl ZohLaw {
    /// A zero-order-hold realization of `cfg` at `rate_hz`.
    pub fn new(cfg: LawConfig, rate_hz: f64) -> Result<Self, ConfigError> {
        positive("rate_hz", rate_hz, "Hz")?;
        let law = PaperLaw::new(cfg)?;
        let dt = 1.0 / rate_hz;
        Ok(Self {
            law,
            dt,
            xi: 0.0,
            last_x: None,
            out: OutputStage::new(cfg.limits, dt, cfg.bias_v),
        })
    }

    /// The underlying continuous law.
    pub fn law(&self) -> &PaperLaw {
        &self.law
    }

    /// Sample period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Internal state for linearization: [ξ, last x, last output voltage].
    pub(crate) fn state(&self) -> [f64; 3] {
        [self.xi, self.last_x.unwrap_or(0.0), self.out.last()]
    }

    /// Overwrites the internal state (see [`ZohLaw::state`]).
    pub(crate) fn set_state(&mut self, s: &[f64]) {
        self.xi = s[0];
        self.last_x = Some(s[1]);
        self.out = OutputStage::new(self.law.config().limits, self.dt, s[2]);
    }
}

impl SampledController for ZohLaw {
    fn step(&mut self, y: f64, r: &Reference) -> Command {
        let x_dot = self.last_x.map_or(0.0, |x0| (y - x0) / self.dt);
        self.last_x = Some(y);
        let o = self
            .law
            .output(y, x_dot, self.xi, r, Switching::BoundaryLayer);
        self.xi += self.dt * o.xi_dot;
        let (voltage_v, limited) = self.out.apply(o.v_in);
        Command {
            voltage_v,
            sigma: o.sigma,
            limited,
        }
    }

    fn reference_lead_samples(&self) -> usize {
        0
    }

    fn reset(&mut self) {
        self.xi = 0.0;
        self.last_x = None;
        self.out.reset();
    }
}
