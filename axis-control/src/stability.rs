//! The check that runs before any loop starts.
//!
//! A sampled law is accepted at a rate only if the sampled closed loop — the exact ZOH
//! discretization of the PEA plant (8), the transport and sensor delays, and the law's own
//! state — has spectral radius below 1 for the nominal plant (m̂, b̂, k̂) **and for each of the
//! eight vertices of the uncertainty box (12)**. The loop is linearized at rest (zero reference,
//! zero disturbance, the bias balanced by the preload), where the boundary layer, the range
//! clamp and the slew limit are all inactive, by central differences of the actual step code,
//! so the check tests the code that will run rather than a second model of it. Vertices are
//! necessary points, not a proof over the whole box; `flexstage reproduce --sweep` samples its
//! interior.
//!
//! For the zero-order-hold law the check first evaluates the σ-loop condition that fails in
//! practice: inside the boundary layer σ obeys m σ̇ ≈ −(k_s + d/Δ) σ, whose forward-Euler image
//! is stable only while T (k_s + d/Δ)/m̂ < 2.

use crate::config::{LawConfig, PlantEstimate};
use crate::error::{ConfigError, Num};
use crate::linalg::{Mat, spectral_radius, zoh_second_order};
use crate::sampled::{MAX_DELAY_SAMPLES, SampledConfig, SampledLaw};
use crate::zoh::ZohLaw;
use crate::{Reference, SampledController};

/// Largest closed-loop dimension the check handles.
const N: usize = 32;

/// Why a configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StabilityError {
    /// The configuration itself is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The σ-loop gain condition of the zero-order-hold law fails.
    #[error(
        "{law} law at {} Hz: sigma-loop condition T*(ks + d/Delta)/m_hat < 2 fails: \
         T*(ks + d/Delta)/m_hat = {value:.4} (T = {} s, ks = {}, d/Delta = {d_over_delta:.4}, m_hat = {}); \
         the rate would have to be at least {min_rate_hz:.4e} Hz",
        Num::new(*rate_hz),
        Num::new(*dt_s),
        Num::new(*ks),
        Num::new(*m_hat)
    )]
    SigmaLoopGain {
        /// Which law.
        law: &'static str,
        /// Rate checked, Hz.
        rate_hz: f64,
        /// T (k_s + d/Δ)/m̂.
        value: f64,
        /// T, s.
        dt_s: f64,
        /// k_s, V·s/m.
        ks: f64,
        /// d/Δ at rest, V·s/m.
        d_over_delta: f64,
        /// m̂, V·s²/m.
        m_hat: f64,
        /// Smallest rate meeting the condition, Hz.
        min_rate_hz: f64,
    },
    /// The sampled closed loop has an eigenvalue on or outside the unit circle.
    #[error(
        "{law} law at {} Hz: closed-loop spectral radius {radius:.6} >= 1 (must be < 1) \
         for the plant m = {} V*s^2/m, b = {} V*s/m, k = {} V/m ({which})",
        Num::new(*rate_hz),
        Num::new(*m),
        Num::new(*b),
        Num::new(*k)
    )]
    Unstable {
        /// Which law.
        law: &'static str,
        /// Rate checked, Hz.
        rate_hz: f64,
        /// Spectral radius found.
        radius: f64,
        /// Plant mass, V·s²/m.
        m: f64,
        /// Plant damping, V·s/m.
        b: f64,
        /// Plant stiffness, V/m.
        k: f64,
        /// "nominal" or "vertex of the bounds (12)".
        which: &'static str,
    },
}

/// What the check found for an accepted configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityReport {
    /// Largest spectral radius over the plants checked.
    pub worst_radius: f64,
    /// The plant that gave it.
    pub worst_plant: PlantEstimate,
    /// Spectral radius at the nominal plant.
    pub nominal_radius: f64,
}

/// The nominal plant and the eight vertices of the box (12), whose stiffness ends are those of
/// [`crate::Bounds::stiffness_range`] (the hysteresis slope bound widens the upper end).
pub fn plants_to_check(cfg: &LawConfig) -> [(PlantEstimate, &'static str); 9] {
    let e = cfg.estimate;
    let b = cfg.bounds;
    let (k_lo, k_hi) = b.stiffness_range(e.k);
    let mut out = [(e, "nominal"); 9];
    let mut i = 1;
    for sm in [-1.0, 1.0] {
        for sb in [-1.0, 1.0] {
            for sk in [-1.0, 1.0] {
                out[i] = (
                    PlantEstimate {
                        m: e.m + sm * b.dm,
                        b: (e.b + sb * b.db).max(0.0),
                        k: if sk < 0.0 { k_lo } else { k_hi },
                    },
                    "vertex of the bounds (12)",
                );
                i += 1;
            }
        }
    }
    out
}

/// A law whose internal state can be read and written, so the closed loop can be linearized.
trait Linearizable: SampledController + Clone {
    fn len(&self) -> usize;
    fn read(&self, out: &mut [f64]);
    fn write(&mut self, s: &[f64]);
    fn scales(&self, out: &mut [f64]);
}

impl Linearizable for ZohLaw {
    fn len(&self) -> usize {
        3
    }
    fn read(&self, out: &mut [f64]) {
        out[..3].copy_from_slice(&self.state());
    }
    fn write(&mut self, s: &[f64]) {
        self.set_state(s);
    }
    fn scales(&self, out: &mut [f64]) {
        out[..3].copy_from_slice(&[1e-6, 1e-9, 1e-3]);
    }
}

impl Linearizable for SampledLaw {
    fn len(&self) -> usize {
        self.state_len()
    }
    fn read(&self, out: &mut [f64]) {
        self.state(out);
    }
    fn write(&mut self, s: &[f64]) {
        self.set_state(s);
    }
    fn scales(&self, out: &mut [f64]) {
        self.state_scales(out);
    }
}

/// The closed loop's state: plant (x, ẋ), commands in flight (D), sensor queue (S), law.
struct Loop<L> {
    law: L,
    phi: [[f64; 2]; 2],
    gamma: [f64; 2],
    bias: f64,
    delay: usize,
    sensor_delay: usize,
    omega: f64,
}

impl<L: Linearizable> Loop<L> {
    fn dim(&self) -> usize {
        2 + self.delay + self.sensor_delay + self.law.len()
    }

    /// One period of the closed loop from state `s`, written to `next`. Layout:
    /// [x, ẋ, in-flight commands (oldest first, law volts), sensor queue (oldest first), law].
    fn step(&self, s: &[f64], next: &mut [f64]) {
        let (dd, ss) = (self.delay, self.sensor_delay);
        let mut law = self.law.clone();
        law.write(&s[2 + dd + ss..]);
        let y = if ss == 0 { s[0] } else { s[2 + dd] };
        let u = law.step(y, &Reference::default()).voltage_v - self.bias;
        let applied = if dd == 0 { u } else { s[2] };
        let (x, v) = (s[0], s[1]);
        next[0] = self.phi[0][0] * x + self.phi[0][1] * v + self.gamma[0] * applied;
        next[1] = self.phi[1][0] * x + self.phi[1][1] * v + self.gamma[1] * applied;
        for i in 0..dd {
            next[2 + i] = if i + 1 < dd { s[3 + i] } else { u };
        }
        for i in 0..ss {
            next[2 + dd + i] = if i + 1 < ss { s[3 + dd + i] } else { x };
        }
        law.read(&mut next[2 + dd + ss..]);
    }

    fn radius(&self) -> f64 {
        let n = self.dim();
        let mut scale = [0.0; N];
        scale[0] = 1e-9;
        scale[1] = 1e-9 * self.omega;
        for v in scale[2..2 + self.delay].iter_mut() {
            *v = 1e-3;
        }
        for v in scale[2 + self.delay..2 + self.delay + self.sensor_delay].iter_mut() {
            *v = 1e-9;
        }
        self.law
            .scales(&mut scale[2 + self.delay + self.sensor_delay..n]);
        // The rest point: plant, queues and law as at power-up (the law's last output is the
        // bias, which the preload balances).
        let mut base = [0.0; N];
        self.law
            .read(&mut base[2 + self.delay + self.sensor_delay..n]);
        // Columns of the Jacobian in scaled coordinates, by central differences at rest.
        let mut m: Mat<N> = [[0.0; N]; N];
        let mut plus = [0.0; N];
        let mut minus = [0.0; N];
        for j in 0..n {
            let mut s = base;
            s[j] = base[j] + scale[j];
            self.step(&s[..n], &mut plus[..n]);
            s[j] = base[j] - scale[j];
            self.step(&s[..n], &mut minus[..n]);
            for i in 0..n {
                m[i][j] = (plus[i] - minus[i]) / (2.0 * scale[j]) * scale[j] / scale[i];
            }
        }
        spectral_radius(&m)
    }
}

fn check_law<L: Linearizable>(
    law: &L,
    cfg: &LawConfig,
    name: &'static str,
    rate_hz: f64,
    delay: usize,
    sensor_delay: usize,
) -> Result<StabilityReport, StabilityError> {
    let dt = 1.0 / rate_hz;
    let mut report = StabilityReport {
        worst_radius: 0.0,
        worst_plant: cfg.estimate,
        nominal_radius: 0.0,
    };
    for (p, which) in plants_to_check(cfg) {
        let (phi, gamma) = zoh_second_order(p.m, p.b, p.k, dt);
        let lp = Loop {
            law: law.clone(),
            phi,
            gamma,
            bias: cfg.bias_v,
            delay,
            sensor_delay,
            omega: libm::sqrt(p.k / p.m),
        };
        let radius = lp.radius();
        if which == "nominal" {
            report.nominal_radius = radius;
        }
        if radius.is_nan() || radius >= 1.0 {
            return Err(StabilityError::Unstable {
                law: name,
                rate_hz,
                radius,
                m: p.m,
                b: p.b,
                k: p.k,
                which,
            });
        }
        if radius > report.worst_radius {
            report.worst_radius = radius;
            report.worst_plant = p;
        }
    }
    Ok(report)
}

/// Checks the paper's law (29) evaluated at `rate_hz` and held, with a transport delay of
/// `delay` samples.
pub fn check_zoh(
    cfg: &LawConfig,
    rate_hz: f64,
    delay: usize,
) -> Result<StabilityReport, StabilityError> {
    let law = ZohLaw::new(*cfg, rate_hz)?;
    if delay > MAX_DELAY_SAMPLES {
        return Err(ConfigError::OutOfRange {
            field: "transport_delay_samples",
            value: delay as f64,
            unit: "samples",
            min: f64::NEG_INFINITY,
            max: MAX_DELAY_SAMPLES as f64,
        }
        .into());
    }
    let g = law.law().gains();
    let dt = 1.0 / rate_hz;
    let d_over_delta = (cfg.bounds.dvh + cfg.epsilon_v) / g.delta;
    let value = dt * (cfg.ks + d_over_delta) / cfg.estimate.m;
    if value.is_nan() || value >= 2.0 {
        return Err(StabilityError::SigmaLoopGain {
            law: "zoh",
            rate_hz,
            value,
            dt_s: dt,
            ks: cfg.ks,
            d_over_delta,
            m_hat: cfg.estimate.m,
            min_rate_hz: (cfg.ks + d_over_delta) / (2.0 * cfg.estimate.m),
        });
    }
    check_law(&law, cfg, "zoh", rate_hz, delay, 0)
}

/// Checks the sampled-data law at its configured rate and delays.
pub fn check_sampled(
    cfg: &LawConfig,
    sampled: &SampledConfig,
) -> Result<StabilityReport, StabilityError> {
    let law = SampledLaw::new(*cfg, *sampled)?;
    check_law(
        &law,
        cfg,
        "sampled",
        sampled.rate_hz,
        sampled.transport_delay_samples,
        sampled.sensor_delay_samples,
    )
}
