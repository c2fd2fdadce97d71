//! The paper's law configuration: plant estimates, uncertainty bounds (12), the target
//! performance (31)–(32), and the gains derived from them (17), (30).
//!
//! Every default is the paper's Section VI / Table I value.

use core::fmt;

use crate::error::{ConfigError, Num, below, finite, in_range, negative, positive};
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
        positive("estimate.m", self.estimate.m, "V·s²/m")?;
        positive("estimate.b", self.estimate.b, "V·s/m")?;
        positive("estimate.k", self.estimate.k, "V/m")?;
        positive("bounds.dm", self.bounds.dm, "V·s²/m")?;
        positive("bounds.db", self.bounds.db, "V·s/m")?;
        positive("bounds.dk", self.bounds.dk, "V/m")?;
        positive("bounds.dvh", self.bounds.dvh, "V")?;
        in_range(
            "bounds.dvh_slope",
            self.bounds.dvh_slope,
            "V/m",
            0.0,
            f64::INFINITY,
        )?;
        below(
            ("bounds.dm", self.bounds.dm),
            ("estimate.m", self.estimate.m),
            "V·s²/m",
            "the bounds (12) would admit a plant with no mass",
        )?;
        below(
            ("bounds.dk", self.bounds.dk),
            ("estimate.k", self.estimate.k),
            "V/m",
            "the bounds (12) would admit a plant with no stiffness",
        )?;
        positive("target.zeta", self.target.zeta, "")?;
        positive("target.omega_n_rad_s", self.target.omega_n_rad_s, "rad/s")?;
        negative(
            "target.alpha_per_s",
            self.target.alpha_per_s,
            "/s",
            "the pole of the compensator (14); Δ of (30) needs α < 0",
        )?;
        positive("target.e_pss_m", self.target.e_pss_m, "m")?;
        positive("ks", self.ks, "V·s/m")?;
        positive("epsilon_v", self.epsilon_v, "V")?;
        finite("f_e_v", self.f_e_v)?;
        finite("bias_v", self.bias_v)?;
        self.limits.validate()?;
        in_range(
            "bias_v",
            self.bias_v,
            "V",
            self.limits.v_min,
            self.limits.v_max,
        )?;
        Ok(())
    }

    /// The plant coefficients in `plant` that lie outside the bounds (12) around this
    /// configuration's estimates: |m − m̂| ≤ δm, |b − b̂| ≤ δb, |k − k̂| ≤ δk. See
    /// [`bound_violations`].
    pub fn bound_violations(&self, plant: &PlantEstimate) -> BoundViolations {
        bound_violations(plant, &self.estimate, &self.bounds)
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

/// One coefficient of the PEA model (8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coefficient {
    /// The mass term m, V·s²/m.
    M,
    /// The damping term b, V·s/m.
    B,
    /// The stiffness term k, V/m.
    K,
}

impl Coefficient {
    /// The symbol: `m`, `b` or `k`.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::M => "m",
            Self::B => "b",
            Self::K => "k",
        }
    }

    /// The unit: V·s²/m, V·s/m or V/m.
    pub fn unit(self) -> &'static str {
        match self {
            Self::M => "V·s²/m",
            Self::B => "V·s/m",
            Self::K => "V/m",
        }
    }
}

/// A plant coefficient outside the bounds (12): |value − estimate| > bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundViolation {
    /// Which coefficient.
    pub coefficient: Coefficient,
    /// The plant's value, in [`Coefficient::unit`].
    pub value: f64,
    /// The controller's estimate (m̂, b̂ or k̂).
    pub estimate: f64,
    /// The bound (δm, δb or δk).
    pub bound: f64,
    /// By how much |value − estimate| exceeds the bound (> 0; NaN if the value is NaN).
    pub excess: f64,
}

impl fmt::Display for BoundViolation {
    /// E.g. `k = 5e-4 V/m differs from its estimate 400000 V/m by 400000 V/m, beyond the bound
    /// δk = 200000 V/m of (12) by 200000 V/m`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.coefficient.symbol();
        let u = self.coefficient.unit();
        write!(
            f,
            "{s} = {} {u} differs from its estimate {} {u} by {} {u}, beyond the bound \
             δ{s} = {} {u} of (12) by {} {u}",
            Num::new(self.value),
            Num::new(self.estimate),
            Num::new((self.value - self.estimate).abs()),
            Num::new(self.bound),
            Num::new(self.excess),
        )
    }
}

/// The coefficients outside the bounds, in the order m, b, k (at most three; no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BoundViolations {
    found: [Option<BoundViolation>; 3],
}

impl BoundViolations {
    /// The violations, m before b before k.
    pub fn iter(&self) -> impl Iterator<Item = &BoundViolation> {
        self.found.iter().flatten()
    }

    /// True when every coefficient lies inside its bound.
    pub fn is_empty(&self) -> bool {
        self.found.iter().all(Option::is_none)
    }

    /// How many coefficients lie outside.
    pub fn len(&self) -> usize {
        self.iter().count()
    }
}

/// Relative slack of the bound check, so that a plant drawn at the end of an interval
/// (c ± δ, rounded) still counts as inside: 8 ulps of |estimate| + bound.
const BOUND_SLACK: f64 = 8.0 * f64::EPSILON;

/// Which coefficients of `plant` lie outside the bounds (12) around `estimate`:
/// |m − m̂| ≤ δm, |b − b̂| ≤ δb, |k − k̂| ≤ δk. A difference within a few ulps of the bound
/// counts as inside; a NaN coefficient is always outside.
///
/// Units: V·s²/m for m, V·s/m for b, V/m for k (plant, estimates and bounds alike).
pub fn bound_violations(
    plant: &PlantEstimate,
    estimate: &PlantEstimate,
    bounds: &Bounds,
) -> BoundViolations {
    let check = |coefficient, value: f64, estimate: f64, bound: f64| {
        let excess = (value - estimate).abs() - bound;
        let slack = BOUND_SLACK * (estimate.abs() + bound.abs());
        (excess.is_nan() || excess > slack).then_some(BoundViolation {
            coefficient,
            value,
            estimate,
            bound,
            excess,
        })
    };
    BoundViolations {
        found: [
            check(Coefficient::M, plant.m, estimate.m, bounds.dm),
            check(Coefficient::B, plant.b, estimate.b, bounds.db),
            check(Coefficient::K, plant.k, estimate.k, bounds.dk),
        ],
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;
    use std::vec::Vec;

    /// Table I: m̂ = 4e-4, b̂ = 16, k̂ = 4e5; δm = 2e-4, δb = 8, δk = 2e5.
    fn table_one() -> LawConfig {
        LawConfig::default()
    }

    #[test]
    fn the_papers_exact_plant_is_inside_its_bounds() {
        // Table I's exact values 5e-4, 20, 5e5 differ from the estimates by 1e-4, 4, 1e5.
        let plant = PlantEstimate {
            m: 5e-4,
            b: 20.0,
            k: 5e5,
        };
        assert!(table_one().bound_violations(&plant).is_empty());
    }

    #[test]
    fn the_ends_of_each_interval_are_inside() {
        let c = table_one();
        let e = c.estimate;
        let d = c.bounds;
        for (sm, sb, sk) in [(-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (1.0, -1.0, 1.0)] {
            let plant = PlantEstimate {
                m: e.m + sm * d.dm,
                b: e.b + sb * d.db,
                k: e.k + sk * d.dk,
            };
            assert!(c.bound_violations(&plant).is_empty(), "{plant:?}");
        }
    }

    #[test]
    fn swapped_m_and_k_are_both_outside_by_hand_computed_amounts() {
        // m = 5e5 against m̂ = 4e-4, δm = 2e-4: |m − m̂| = 499999.9996, excess 499999.9994.
        // k = 5e-4 against k̂ = 4e5, δk = 2e5: |k − k̂| = 399999.9995, excess 199999.9995.
        let plant = PlantEstimate {
            m: 5e5,
            b: 20.0,
            k: 5e-4,
        };
        let v = table_one().bound_violations(&plant);
        let found: Vec<_> = v.iter().collect();
        assert_eq!(v.len(), 2);
        assert_eq!(found[0].coefficient, Coefficient::M);
        assert!((found[0].excess - 499_999.999_4).abs() < 1e-6, "{found:?}");
        assert_eq!(found[1].coefficient, Coefficient::K);
        assert!((found[1].excess - 199_999.999_5).abs() < 1e-6, "{found:?}");
        assert_eq!(
            found[1].to_string(),
            "k = 5e-4 V/m differs from its estimate 400000 V/m by 400000 V/m, beyond the \
             bound δk = 200000 V/m of (12) by 200000 V/m"
        );
    }

    #[test]
    fn a_damping_just_beyond_its_bound_is_named() {
        // b = 24.5 against b̂ = 16, δb = 8: |b − b̂| = 8.5, excess 0.5.
        let plant = PlantEstimate {
            m: 4e-4,
            b: 24.5,
            k: 4e5,
        };
        let v = table_one().bound_violations(&plant);
        let only: Vec<_> = v.iter().collect();
        assert_eq!(only.len(), 1);
        assert_eq!(only[0].coefficient, Coefficient::B);
        assert!((only[0].excess - 0.5).abs() < 1e-12);
        assert!(
            only[0]
                .to_string()
                .contains("by 8.5 V·s/m, beyond the bound δb = 8 V·s/m of (12) by 0.5 V·s/m"),
            "{}",
            only[0]
        );
    }

    #[test]
    fn a_nan_coefficient_is_outside() {
        let plant = PlantEstimate {
            m: f64::NAN,
            ..PlantEstimate::default()
        };
        assert_eq!(table_one().bound_violations(&plant).len(), 1);
    }
}
