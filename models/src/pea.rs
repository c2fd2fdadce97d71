//! The PEA model (8): m ẍ + b ẋ + k x + v_h + f_e = v_in.
//!
//! Goldfarb & Celanovic (1997) split the actuator into an electrical stage, where hysteresis
//! H(q) drops the voltage v_h = H(q) (2), and a mechanical stage m_z ẍ + b_z ẋ + k_z x = T_em v_z − f_ext
//! (6). Substituting v_z = v_in − v_h and dividing by the transduction ratio T_em gives (8), with
//! m = m_z/T_em (V·s²/m), b = b_z/T_em (V·s/m), k = k_z/T_em (V/m) and f_e = f_ext/T_em (V).

use serde::{Deserialize, Serialize};

/// Exact plant coefficients of (8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeaParams {
    /// m, V·s²/m. Table I: 5e-4.
    pub m: f64,
    /// b, V·s/m. Table I: 20.
    pub b: f64,
    /// k, V/m. Table I: 5e5.
    pub k: f64,
}

impl Default for PeaParams {
    fn default() -> Self {
        Self {
            m: 5e-4,
            b: 20.0,
            k: 5e5,
        }
    }
}

impl PeaParams {
    /// ẍ from (8): (v_in − b ẋ − k x − v_h − f_e)/m, m/s². `v_net` is v_in less any preload the
    /// bias balances.
    pub fn acceleration(&self, x: f64, x_dot: f64, v_net: f64, v_h: f64, f_e: f64) -> f64 {
        (v_net - self.b * x_dot - self.k * x - v_h - f_e) / self.m
    }

    /// Undamped natural frequency √(k/m), rad/s.
    pub fn omega_n(&self) -> f64 {
        (self.k / self.m).sqrt()
    }

    /// Damping ratio b / (2 √(k m)).
    pub fn zeta(&self) -> f64 {
        self.b / (2.0 * (self.k * self.m).sqrt())
    }
}
