//! The robust law of Liaw, Oetomo, Shirinzadeh & Alici (2005), exactly as written.
//!
//! With e_p = x − x_d:
//! - switching function (13): σ = ė_p + ξ;
//! - dynamic compensator (14): ξ̇ = α ξ + k_p e_p + k_v ė_p;
//! - equivalent acceleration (20): ẍ_eq = ẍ_d − ξ̇;
//! - robust gain (21), taken with equality: d = δm |ẍ_eq| + δb |ẋ| + δk |x| + δv_h + ε;
//! - control law (19): v_in = m̂ ẍ_eq + b̂ ẋ + k̂ x + f_e − k_s σ − d σ/|σ|;
//! - with the boundary layer (28)–(29): σ/|σ| is replaced by sat(σ/Δ).
//!
//! This is a continuous-time law: [`PaperLaw::output`] is an algebraic function of the state
//! (x, ẋ, ξ) and the reference, and [`PaperLaw::xi_dot`] is the compensator's right-hand side,
//! to be integrated together with the plant.

use crate::Reference;
use crate::config::{Gains, LawConfig};
use crate::error::ConfigError;

/// The boundary-layer saturation (28).
pub fn sat(s: f64) -> f64 {
    s.clamp(-1.0, 1.0)
}

/// Sign of σ for (19); 0 at σ = 0.
fn sign(s: f64) -> f64 {
    if s > 0.0 {
        1.0
    } else if s < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Which switching term to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switching {
    /// σ/|σ|, as in (19).
    Discontinuous,
    /// sat(σ/Δ), as in (29).
    BoundaryLayer,
}

/// The law's output and its intermediate quantities at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperOutput {
    /// The law's voltage (19) or (29), without the bias, V.
    pub law_v: f64,
    /// v_in = law_v + bias, before any amplifier limit, V.
    pub v_in: f64,
    /// σ of (13), m/s.
    pub sigma: f64,
    /// ξ̇ of (14), m/s².
    pub xi_dot: f64,
    /// ẍ_eq of (20), m/s².
    pub x_eq_ddot: f64,
    /// d of (21), V.
    pub d: f64,
}

/// The paper's law with its configuration and derived gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperLaw {
    cfg: LawConfig,
    gains: Gains,
}

impl PaperLaw {
    /// Validates `cfg` and derives the gains (17), (30), (32).
    pub fn new(cfg: LawConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            gains: cfg.gains(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LawConfig {
        &self.cfg
    }

    /// The derived gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Switching function (13): σ = ė_p + ξ.
    pub fn sigma(e_dot: f64, xi: f64) -> f64 {
        e_dot + xi
    }

    /// Compensator (14): ξ̇ = α ξ + k_p e_p + k_v ė_p.
    pub fn xi_dot(&self, xi: f64, e: f64, e_dot: f64) -> f64 {
        self.gains.alpha * xi + self.gains.k_p * e + self.gains.k_v * e_dot
    }

    /// The robust gain (21) with equality, V.
    pub fn robust_gain(&self, x: f64, x_dot: f64, x_eq_ddot: f64) -> f64 {
        let b = &self.cfg.bounds;
        b.dm * x_eq_ddot.abs() + b.db * x_dot.abs() + b.dk * x.abs() + b.dvh + self.cfg.epsilon_v
    }

    /// The control law (19) or (29) at state (x, ẋ, ξ) and reference `r`.
    pub fn output(
        &self,
        x: f64,
        x_dot: f64,
        xi: f64,
        r: &Reference,
        switching: Switching,
    ) -> PaperOutput {
        let e = x - r.x;
        let e_dot = x_dot - r.v;
        let sigma = Self::sigma(e_dot, xi);
        let xi_dot = self.xi_dot(xi, e, e_dot);
        let x_eq_ddot = r.a - xi_dot; // (20)
        let d = self.robust_gain(x, x_dot, x_eq_ddot);
        let switch = match switching {
            Switching::Discontinuous => sign(sigma),
            Switching::BoundaryLayer => sat(sigma / self.gains.delta),
        };
        let est = &self.cfg.estimate;
        let law_v = est.m * x_eq_ddot + est.b * x_dot + est.k * x + self.cfg.f_e_v
            - self.cfg.ks * sigma
            - d * switch;
        PaperOutput {
            law_v,
            v_in: law_v + self.cfg.bias_v,
            sigma,
            xi_dot,
            x_eq_ddot,
            d,
        }
    }
}
