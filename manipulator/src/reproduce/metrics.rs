//! Error and voltage statistics of one run.

use models::trajectory::Trajectory;
use serde::Serialize;

use super::simulate::Row;

/// The figures of one run, in SI units (written as `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `continuous`, `zoh` or `sampled`.
    pub law: String,
    /// Loop rate, Hz (absent for the continuous law).
    pub rate_hz: Option<f64>,
    /// Transport delay, samples (absent for the continuous law).
    pub delay_samples: Option<usize>,
    /// Sensor noise RMS, m.
    pub noise_rms_m: f64,
    /// max |e| inside the moves, m.
    pub moving_max_abs_error_m: f64,
    /// RMS of e inside the moves, m.
    pub moving_rms_error_m: f64,
    /// max |e| in the rest windows, m.
    pub rest_max_abs_error_m: f64,
    /// Lowest v_in, V.
    pub v_in_min_v: f64,
    /// Highest v_in, V.
    pub v_in_max_v: f64,
    /// Lowest v_h, V.
    pub v_h_min_v: f64,
    /// Highest v_h, V.
    pub v_h_max_v: f64,
    /// Whether v_in stayed inside [v_min, v_max] without the clamp or slew limit acting.
    pub voltage_within_limits: bool,
    /// Closed-loop spectral radius the stability check found (worst over the plants checked).
    pub stability_worst_radius: Option<f64>,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time of the simulation, s.
    pub wall_s: f64,
    /// Rows in `trace.csv`.
    pub rows: usize,
}

fn inside(t: f64, windows: &[(f64, f64)]) -> bool {
    windows.iter().any(|(a, b)| t >= *a && t <= *b)
}

/// Max |e| and RMS of e over the rows inside `windows` (0 if none).
pub fn error_stats(rows: &[Row], windows: &[(f64, f64)]) -> (f64, f64) {
    let mut max: f64 = 0.0;
    let mut sq = 0.0;
    let mut n = 0usize;
    for r in rows.iter().filter(|r| inside(r.t, windows)) {
        max = max.max(r.e.abs());
        sq += r.e * r.e;
        n += 1;
    }
    (max, if n > 0 { (sq / n as f64).sqrt() } else { 0.0 })
}

/// Fills the error and voltage fields of a summary from `rows`.
pub fn summarize(rows: &[Row], traj: &Trajectory, rest_window_s: f64) -> (f64, f64, f64, [f64; 4]) {
    let (mmax, mrms) = error_stats(rows, &traj.moving_windows());
    let (rmax, _) = error_stats(rows, &traj.rest_windows(rest_window_s));
    let fold = |f: fn(&Row) -> f64| {
        rows.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (vin_lo, vin_hi) = fold(|r| r.v_in);
    let (vh_lo, vh_hi) = fold(|r| r.v_h);
    (mmax, mrms, rmax, [vin_lo, vin_hi, vh_lo, vh_hi])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, e: f64) -> Row {
        Row {
            t,
            x_d: 0.0,
            x: e,
            e,
            v_in: 0.0,
            v_h: 0.0,
            sigma: 0.0,
        }
    }

    #[test]
    fn stats_over_windows_by_hand() {
        let rows = [row(0.0, 9.0), row(1.0, 3.0), row(1.5, -4.0), row(3.0, 7.0)];
        let (max, rms) = error_stats(&rows, &[(1.0, 2.0)]);
        assert_eq!(max, 4.0);
        assert!((rms - (12.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(error_stats(&rows, &[(5.0, 6.0)]), (0.0, 0.0));
    }
}
