//! The paper's law configuration: plant estimates, uncertainty bounds (12), the target
//! performance (31)–(32), and the gains derived from them (17), (30).
//!
//! Every default is the paper's Section VI / Table I value.

use crate::error::{ConfigError, finite, in_range, positive};
use crate::output::OutputLimits;

/// Estimated PEA coefficients m̂, b̂, k̂ of model (8).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PlantEstimate {
    /// m̂, V·s²/m. Default 4e-4 (Table I).
    pub m: f64,
    /// b̂, V·s/m. Default 16 (Table I).
    pub b: f64,
    /// k̂, V/m. Default 4e5 (Table I).
    pub k: f64,
}

impl Default for PlantEstimate {
    fn default() -> Self {
        Self {
            m: 4e-4,
            b: 16.0,
            k: 4e5,
        }
    }
}

/// Uncertainty bounds (12): |m − m̂| ≤ δm, |b − b̂| ≤ δb, |k − k̂| ≤ δk, |v_h| ≤ δv_h, and
/// (beyond the paper) 0 ≤ dv_h/dx ≤ δv_h′ along the motion.
///
/// The slope bound matters to sampled loops: while the stage moves one way, hysteresis acts as
/// an extra stiffness dv_h/dx, so the incremental stiffness the loop sees lies in
/// [k̂ − δk, k̂ + δk + δv_h′]. A Bouc-Wen loop ḣ = aẋ − β|ẋ|h − γẋ|h| (β ≥ γ) has slopes from
/// 0 on the saturated branch to a + (β − γ)·a/(β + γ) just after a reversal.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Bounds {
    /// δm, V·s²/m. Default 2e-4.
    pub dm: f64,
    /// δb, V·s/m. Default 8.
    pub db: f64,
    /// δk, V/m. Default 2e5.
    pub dk: f64,
    /// δv_h, V (hysteresis and other unmodelled disturbance). Default 20.
    pub dvh: f64,
    /// δv_h′, V/m: the largest slope dv_h/dx of the hysteresis (≥ 0). Default 0, the paper's
    /// (12), which bounds only the magnitude; optional in files.
    #[cfg_attr(feature = "serde", serde(default))]
    pub dvh_slope: f64,
}

impl Bounds {
    /// The range of incremental stiffness the bounds admit, [k̂ − δk, k̂ + δk + δv_h′], V/m.
    pub fn stiffness_range(&self, k_hat: f64) -> (f64, f64) {
        (k_hat - self.dk, k_hat + self.dk + self.dvh_slope)
    }
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            dm: 2e-4,
            db: 8.0,
            dk: 2e5,
            dvh: 20.0,
            dvh_slope: 0.0,
        }
    }
}

/// The target performance (11), chosen through (31)–(32), plus the compensator pole α (14) and
/// the steady-state error spec used by (30).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct TargetPerformance {
    /// Damping ratio ζ of (31). Default 1 (critically damped).
    pub zeta: f64,
    /// Undamped natural frequency w_n of (31), rad/s. Default 1256.64 (200 Hz).
    pub omega_n_rad_s: f64,
    /// Compensator constant α of (14), 1/s; must be < 0. Default −1.
    pub alpha_per_s: f64,
    /// Steady-state position error spec e_pss of (30), m. Default 1e-7 (0.1 µm).
    pub e_pss_m: f64,
}

impl Default for TargetPerformance {
    fn default() -> Self {
        Self {
            zeta: 1.0,
            omega_n_rad_s: 1256.64,
            alpha_per_s: -1.0,
            e_pss_m: 1e-7,
        }
    }
}

/// Everything the paper's law (29) needs.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LawConfig {
    /// m̂, b̂, k̂.
    pub estimate: PlantEstimate,
    /// The bounds (12).
    pub bounds: Bounds,
    /// ζ, w_n, α and e_pss.
    pub target: TargetPerformance,
    /// k_s of (19), V·s/m; any positive value. Default 500.
    pub ks: f64,
    /// ε of (21), V; any positive value. Default 1.
    pub epsilon_v: f64,
    /// Known external load f_e of (8) and (19), V. Default 0.
    pub f_e_v: f64,
    /// Constant bias added to the command so that v_in stays positive, V; the plant carries the
    /// equal preload (Section VI). Default 5, which gives the paper's 0–35 V command range.
    pub bias_v: f64,
    /// Amplifier range and slew limit.
    pub limits: OutputLimits,
}

impl Default for LawConfig {
    fn default() -> Self {
        Self {
            estimate: PlantEstimate::default(),
            bounds: Bounds::default(),
            target: TargetPerformance::default(),
            ks: 500.0,
            epsilon_v: 1.0,
            f_e_v: 0.0,
            bias_v: 5.0,
            limits: OutputLimits::default(),
        }
    }
}

/// Gains derived from a [`LawConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// m_d of (32), V·s²/m (= 1).
    pub m_d: f64,
    /// b_d = 2 ζ w_n of (32), V·s/m.
    pub b_d: f64,
    /// k_d = w_n² of (32), V/m.
    pub k_d: f64,
    /// k_p = k_d / m_d of (17), 1/s².
    pub k_p: f64,
    /// k_v = b_d / m_d + α of (17), 1/s.
    pub k_v: f64,
    /// α of (14), 1/s.
    pub alpha: f64,
    /// Boundary-layer thickness Δ = σ_ss = −k_d e_pss / (m_d α) of (30), m/s.
    pub delta: f64,
}

impl LawConfig {
    /// Checks every field: finite, positive where the paper requires it, α < 0, and a
    /// consistent output stage.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("estimate.m", self.estimate.m)?;
        positive("estimate.b", self.estimate.b)?;
        positive("estimate.k", self.estimate.k)?;
        positive("bounds.dm", self.bounds.dm)?;
        positive("bounds.db", self.bounds.db)?;
        positive("bounds.dk", self.bounds.dk)?;
        positive("bounds.dvh", self.bounds.dvh)?;
        in_range("bounds.dvh_slope", self.bounds.dvh_slope, 0.0, f64::MAX)?;
        if self.bounds.dm >= self.estimate.m {
            return Err(ConfigError::Inconsistent {
                what: "bounds.dm must be < estimate.m: the bounds (12) would admit a plant with no mass",
            });
        }
        if self.bounds.dk >= self.estimate.k {
            return Err(ConfigError::Inconsistent {
                what: "bounds.dk must be < estimate.k: the bounds (12) would admit a plant with no stiffness",
            });
        }
        positive("target.zeta", self.target.zeta)?;
        positive("target.omega_n_rad_s", self.target.omega_n_rad_s)?;
        in_range(
            "target.alpha_per_s",
            self.target.alpha_per_s,
            f64::MIN,
            -f64::MIN_POSITIVE,
        )?;
        positive("target.e_pss_m", self.target.e_pss_m)?;
        positive("ks", self.ks)?;
        positive("epsilon_v", self.epsilon_v)?;
        finite("f_e_v", self.f_e_v)?;
        finite("bias_v", self.bias_v)?;
        self.limits.validate()?;
        if !(self.limits.v_min..=self.limits.v_max).contains(&self.bias_v) {
            return Err(ConfigError::OutOfRange {
                field: "bias_v",
                value: self.bias_v,
                min: self.limits.v_min,
                max: self.limits.v_max,
            });
        }
        Ok(())
    }

    /// The gains (17), (32) and the boundary layer (30). Call [`LawConfig::validate`] first.
    pub fn gains(&self) -> Gains {
        let t = &self.target;
        let m_d = 1.0; // (32)
        let b_d = 2.0 * t.zeta * t.omega_n_rad_s; // (32)
        let k_d = t.omega_n_rad_s * t.omega_n_rad_s; // (32)
        let k_p = k_d / m_d; // (17)
        let k_v = b_d / m_d + t.alpha_per_s; // (17)
        let delta = -k_d * t.e_pss_m / (m_d * t.alpha_per_s); // (30)
        Gains {
            m_d,
            b_d,
            k_d,
            k_p,
            k_v,
            alpha: t.alpha_per_s,
            delta,
        }
    }
}
