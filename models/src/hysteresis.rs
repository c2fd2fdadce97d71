//! Hysteresis models for the voltage drop v_h of (2), (8).
//!
//! - [`PolynomialBranches`]: the paper's approximation (33), a function of the *reference*
//!   x_d and of the direction the reference last moved in, exactly as the paper drives it.
//! - [`BoucWen`]: a first-order Bouc-Wen state h (V) driven by the actuator's own velocity ẋ:
//!   ḣ = a ẋ − β |ẋ| h − γ ẋ |h| (exponent n = 1), v_h = h. The default for the virtual stage.
//! - [`PrandtlIshlinskii`]: a weighted sum of play operators of x, with its exact inverse
//!   ([`PrandtlIshlinskii::inverse`]) for feedforward.

use serde::{Deserialize, Serialize};

use crate::field::{FieldError, Relation, check, finite};

/// The paper's branches (33): v_h = g·(x_d − (c + a₁ x_d + a₂ x_d²)), with (a₁, a₂) taken from
/// the forward or the backward branch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolynomialBranches {
    /// g, V/m. Paper: 1e6.
    pub gain_v_per_m: f64,
    /// c, m. Paper: 5e-6.
    pub offset_m: f64,
    /// Forward branch (a₁ [1], a₂ [1/m]). Paper: (0.4, 8000).
    pub forward: [f64; 2],
    /// Backward branch (a₁, a₂). Paper: (1.5, −14000).
    pub backward: [f64; 2],
}

impl Default for PolynomialBranches {
    fn default() -> Self {
        Self {
            gain_v_per_m: 1e6,
            offset_m: 5e-6,
            forward: [0.4, 8000.0],
            backward: [1.5, -14000.0],
        }
    }
}

impl PolynomialBranches {
    /// v_h at reference position `x_d` (m) moving in `direction` (> 0 forward), V.
    pub fn voltage(&self, x_d: f64, direction: f64) -> f64 {
        let [a1, a2] = if direction >= 0.0 {
            self.forward
        } else {
            self.backward
        };
        self.gain_v_per_m * (x_d - (self.offset_m + a1 * x_d + a2 * x_d * x_d))
    }
}

/// First-order Bouc-Wen hysteresis driven by the actuator velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoucWen {
    /// a, V/m: initial slope dh/dx. Default 3e5.
    pub a_v_per_m: f64,
    /// β, 1/m. Default 3e4.
    pub beta_per_m: f64,
    /// γ, 1/m. Default 1e4.
    pub gamma_per_m: f64,
}

impl Default for BoucWen {
    fn default() -> Self {
        // |h| saturates at a/(β+γ) = 7.5 V: a loop of roughly the paper's size over 50 µm.
        Self {
            a_v_per_m: 3e5,
            beta_per_m: 3e4,
            gamma_per_m: 1e4,
        }
    }
}

impl BoucWen {
    /// ḣ for velocity `x_dot` (m/s) at state `h` (V), V/s.
    pub fn h_dot(&self, x_dot: f64, h: f64) -> f64 {
        self.a_v_per_m * x_dot
            - self.beta_per_m * x_dot.abs() * h
            - self.gamma_per_m * x_dot * h.abs()
    }

    /// Largest |h| the loop reaches, a/(β + γ), V.
    pub fn saturation_v(&self) -> f64 {
        self.a_v_per_m / (self.beta_per_m + self.gamma_per_m)
    }
}

/// The play (backlash) operator of half-width r: z ← max(x − r, min(x + r, z)).
pub fn play(x: f64, r: f64, z: f64) -> f64 {
    (x - r).max((x + r).min(z))
}

/// Prandtl–Ishlinskii operator y = w₀ x + Σ wᵢ F_{rᵢ}[x], thresholds 0 < r₁ < r₂ < …
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrandtlIshlinskii {
    /// w₀, the linear part (output units per input unit; 0 for a pure hysteresis term).
    pub linear_weight: f64,
    /// Play thresholds rᵢ (input units), increasing and > 0.
    pub thresholds: Vec<f64>,
    /// Play weights wᵢ (output units per input unit).
    pub weights: Vec<f64>,
    /// Play states zᵢ (input units); empty means all zero.
    #[serde(default)]
    pub state: Vec<f64>,
}

impl Default for PrandtlIshlinskii {
    fn default() -> Self {
        // Four plays spanning 2–20 µm, ~2e5 V/m in all: a loop of a few volts over 50 µm.
        Self {
            linear_weight: 0.0,
            thresholds: vec![2e-6, 6e-6, 12e-6, 20e-6],
            weights: vec![8e4, 6e4, 4e4, 2e4],
            state: Vec::new(),
        }
    }
}

impl PrandtlIshlinskii {
    /// Checks sizes, ordering and (for an invertible operator) positive partial sums.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.thresholds.len() != self.weights.len() {
            return Err(FieldError::Length {
                field: "hysteresis.thresholds".into(),
                len: self.thresholds.len(),
                other: "hysteresis.weights".into(),
                other_len: self.weights.len(),
            });
        }
        for (i, r) in self.thresholds.iter().enumerate() {
            let field = format!("hysteresis.thresholds[{i}]");
            finite(&field, *r)?;
            match i.checked_sub(1).and_then(|p| self.thresholds.get(p)) {
                Some(prev) if *r <= *prev => {
                    return Err(FieldError::Order {
                        field,
                        value: *r,
                        unit: "",
                        relation: Relation::Above,
                        other: format!("hysteresis.thresholds[{}]", i - 1),
                        other_value: *prev,
                        why: "thresholds increase",
                    });
                }
                Some(_) => {}
                None => check(&field, *r, "", Relation::Above, 0.0)?,
            }
        }
        for (i, w) in self.weights.iter().enumerate() {
            finite(&format!("hysteresis.weights[{i}]"), *w)?;
        }
        Ok(())
    }

    fn z(&self, i: usize) -> f64 {
        self.state.get(i).copied().unwrap_or(0.0)
    }

    /// Output for input `x` from the current play states, without changing them.
    pub fn peek(&self, x: f64) -> f64 {
        let mut y = self.linear_weight * x;
        for (i, (r, w)) in self.thresholds.iter().zip(&self.weights).enumerate() {
            y += w * play(x, *r, self.z(i));
        }
        y
    }

    /// Output for input `x`, advancing the play states.
    pub fn apply(&mut self, x: f64) -> f64 {
        self.state.resize(self.thresholds.len(), 0.0);
        let mut y = self.linear_weight * x;
        for ((r, w), z) in self
            .thresholds
            .iter()
            .zip(&self.weights)
            .zip(self.state.iter_mut())
        {
            *z = play(x, *r, *z);
            y += w * *z;
        }
        y
    }

    /// The exact inverse operator (Kuhnen 2003), for zero initial states:
    /// r'ᵢ = Σ_{j≤i} wⱼ (rᵢ − rⱼ), w'₀ = 1/w₀, w'ᵢ = −wᵢ / (W_i W_{i−1}) with W_i = Σ_{j≤i} wⱼ.
    /// Needs w₀ > 0 and every W_i > 0 (a monotone operator).
    pub fn inverse(&self) -> Result<Self, String> {
        self.validate().map_err(|e| e.to_string())?;
        if self.linear_weight <= 0.0 {
            return Err(format!(
                "hysteresis.linear_weight = {} must be > 0 for the operator to be invertible",
                self.linear_weight
            ));
        }
        let r: Vec<f64> = core::iter::once(0.0)
            .chain(self.thresholds.iter().copied())
            .collect();
        let w: Vec<f64> = core::iter::once(self.linear_weight)
            .chain(self.weights.iter().copied())
            .collect();
        let mut thresholds = Vec::with_capacity(self.thresholds.len());
        let mut weights = Vec::with_capacity(self.weights.len());
        let mut sum_prev = w[0];
        for i in 1..w.len() {
            let sum = sum_prev + w[i];
            if sum <= 0.0 {
                return Err(format!(
                    "partial weight sum up to play {i} is {sum}: the operator is not monotone"
                ));
            }
            thresholds.push((0..=i).map(|j| w[j] * (r[i] - r[j])).sum());
            weights.push(-w[i] / (sum * sum_prev));
            sum_prev = sum;
        }
        Ok(Self {
            linear_weight: 1.0 / w[0],
            thresholds,
            weights,
            state: Vec::new(),
        })
    }
}

/// The hysteresis model a scenario uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum HysteresisSpec {
    /// No hysteresis (v_h = 0).
    None,
    /// The paper's branches (33), driven by the reference.
    Polynomial(PolynomialBranches),
    /// Bouc-Wen, driven by the actuator's velocity.
    BoucWen(BoucWen),
    /// Prandtl–Ishlinskii of the actuator position: v_h = PI[x].
    PrandtlIshlinskii(PrandtlIshlinskii),
}

impl Default for HysteresisSpec {
    fn default() -> Self {
        Self::Polynomial(PolynomialBranches::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_branches_meet_at_the_turning_points() {
        let p = PolynomialBranches::default();
        // Hand values: at x_d = 0 both branches give −c·g = −5 V; at 50 µm both give
        // (50 − 5 − 20 − 20) µm·1e6 = 5 V (forward) and (50 − 5 − 75 + 35) µm·1e6 = 5 V.
        assert!((p.voltage(0.0, 1.0) + 5.0).abs() < 1e-12);
        assert!((p.voltage(0.0, -1.0) + 5.0).abs() < 1e-12);
        assert!((p.voltage(50e-6, 1.0) - 5.0).abs() < 1e-9);
        assert!((p.voltage(50e-6, -1.0) - 5.0).abs() < 1e-9);
    }

    #[test]
    fn play_operator_hand_values() {
        assert_eq!(play(5.0, 1.0, 0.0), 4.0);
        assert_eq!(play(4.5, 1.0, 4.0), 4.0);
        assert_eq!(play(2.0, 1.0, 4.0), 3.0);
    }

    #[test]
    fn bouc_wen_saturates_at_a_over_beta_plus_gamma() {
        let bw = BoucWen::default();
        let mut h = 0.0;
        let v = 1e-3;
        // 1 mm of travel: 40 of the loop's 25 µm length constants 1/(β + γ).
        for _ in 0..1_000_000 {
            h += 1e-6 * bw.h_dot(v, h);
        }
        assert!((h - bw.saturation_v()).abs() < 1e-3 * bw.saturation_v());
    }
}
