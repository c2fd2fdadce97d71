//! Error and voltage statistics of one run.

use crate::trajectory::Trajectory;
use serde::Serialize;

use super::trace::Row;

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
    /// max |e| inside the moves, m (`null` when the reference has no move).
    pub moving_max_abs_error_m: Option<f64>,
    /// RMS of e inside the moves, m.
    pub moving_rms_error_m: Option<f64>,
    /// max |e| in the rest windows, m (`null` when there is none).
    pub rest_max_abs_error_m: Option<f64>,
    /// max |e| over the whole run, every row, m.
    pub max_abs_error_m: Option<f64>,
    /// … its time, s.
    pub max_error_t_s: Option<f64>,
    /// … and its phase: `moving`, `rest`, or `settling` (everything else, the initial rest
    /// from zero state included).
    pub max_error_phase: Option<&'static str>,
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

/// Max |e| and RMS of e over the rows inside `windows` (`None` if no row is inside).
pub fn error_stats(rows: &[Row], windows: &[(f64, f64)]) -> Option<(f64, f64)> {
    let mut max: f64 = 0.0;
    let mut sq = 0.0;
    let mut n = 0usize;
    for r in rows.iter().filter(|r| inside(r.t, windows)) {
        max = max.max(r.e.abs());
        sq += r.e * r.e;
        n += 1;
    }
    (n > 0).then(|| (max, (sq / n as f64).sqrt()))
}

/// The error figures of a run: moving, rest and the whole run's peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorFigures {
    /// Max |e| and RMS inside the moves, m.
    pub moving: Option<(f64, f64)>,
    /// Max |e| and RMS in the rest windows, m.
    pub rest: Option<(f64, f64)>,
    /// The whole run's largest |e| (m), its time (s) and its phase.
    pub peak: Option<(f64, f64, &'static str)>,
}

/// The error figures of `rows` against the reference's windows.
pub fn error_figures(rows: &[Row], traj: &Trajectory, rest_window_s: f64) -> ErrorFigures {
    let (moving_w, rest_w) = (traj.moving_windows(), traj.rest_windows(rest_window_s));
    let peak = rows
        .iter()
        .filter(|r| r.e.is_finite())
        .fold(None::<&Row>, |best, r| match best {
            Some(b) if b.e.abs() >= r.e.abs() => Some(b),
            _ => Some(r),
        })
        .map(|r| {
            let phase = if inside(r.t, &moving_w) {
                "moving"
            } else if inside(r.t, &rest_w) {
                "rest"
            } else {
                "settling"
            };
            (r.e.abs(), r.t, phase)
        });
    ErrorFigures {
        moving: error_stats(rows, &moving_w),
        rest: error_stats(rows, &rest_w),
        peak,
    }
}

/// The lowest and highest v_in and v_h of `rows`, V: `[v_in min, v_in max, v_h min, v_h max]`.
pub fn voltage_ranges(rows: &[Row]) -> [f64; 4] {
    let fold = |f: fn(&Row) -> f64| {
        rows.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (vin_lo, vin_hi) = fold(|r| r.v_in);
    let (vh_lo, vh_hi) = fold(|r| r.v_h);
    [vin_lo, vin_hi, vh_lo, vh_hi]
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
        let (max, rms) = error_stats(&rows, &[(1.0, 2.0)]).unwrap();
        assert_eq!(max, 4.0);
        assert!((rms - (12.5f64).sqrt()).abs() < 1e-12);
        // A window without rows has no figures, not zeros.
        assert_eq!(error_stats(&rows, &[(5.0, 6.0)]), None);
    }

    #[test]
    fn the_whole_run_peak_names_its_time_and_phase() {
        let traj = Trajectory {
            start_m: 0.0,
            duration_s: 4.0,
            moves: vec![crate::trajectory::Move {
                start_s: 1.0,
                end_s: 2.0,
                to_m: 1e-6,
            }],
        };
        let rows = [row(0.0, 9.0), row(1.0, 3.0), row(1.5, -4.0), row(3.99, 7.0)];
        let f = error_figures(&rows, &traj, 0.5);
        // The initial row (t = 0) is before the first move: settling, and the largest.
        assert_eq!(f.peak, Some((9.0, 0.0, "settling")));
        assert_eq!(f.moving.map(|m| m.0), Some(4.0));
        assert_eq!(f.rest.map(|m| m.0), Some(7.0));
    }
}
