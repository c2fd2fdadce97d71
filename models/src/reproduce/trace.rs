//! The one-axis reproduction's trace: one row per recorded instant (`trace.csv`).

/// One row of `trace.csv`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Row {
    /// Time, s.
    pub t: f64,
    /// x_d, m.
    pub x_d: f64,
    /// True actuator position, m.
    pub x: f64,
    /// e = x − x_d, m.
    pub e: f64,
    /// Applied v_in, V.
    pub v_in: f64,
    /// Hysteresis voltage v_h, V.
    pub v_h: f64,
    /// The law's sliding variable (m/s for the paper's σ, m for the sampled law's).
    pub sigma: f64,
}
