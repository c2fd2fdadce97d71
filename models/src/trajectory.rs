//! Reference trajectories made of rests and quintic point-to-point moves (the paper's Fig. 3,
//! after Craig's quintic polynomial: zero velocity and acceleration at both ends).

use axis_control::Reference;
use serde::{Deserialize, Serialize};

use crate::field::{FieldError, Relation, check, finite};

/// One quintic move from the previous position to `to_m` over [start_s, end_s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Move {
    /// Start time, s.
    pub start_s: f64,
    /// End time, s.
    pub end_s: f64,
    /// Target position, m.
    pub to_m: f64,
}

/// A reference: rest at `start_m`, then moves separated by dwells, until `duration_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Initial position, m.
    pub start_m: f64,
    /// Total duration, s.
    pub duration_s: f64,
    /// The moves, in time order, not overlapping.
    pub moves: Vec<Move>,
}

/// Quintic blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives in τ.
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )
}

impl Trajectory {
    /// The reference at time `t_s`.
    pub fn at(&self, t_s: f64) -> Reference {
        let mut x = self.start_m;
        for mv in &self.moves {
            if t_s < mv.start_s {
                break;
            }
            if t_s >= mv.end_s {
                x = mv.to_m;
                continue;
            }
            let span = mv.end_s - mv.start_s;
            let d = mv.to_m - x;
            let (p, v, a) = quintic((t_s - mv.start_s) / span);
            return Reference {
                x: x + d * p,
                v: d * v / span,
                a: d * a / (span * span),
            };
        }
        Reference { x, v: 0.0, a: 0.0 }
    }

    /// Direction of the most recent move that started at or before `t_s`: +1 forward, −1
    /// backward; +1 before any move. This is how the paper's hysteresis (33) picks its branch.
    pub fn direction(&self, t_s: f64) -> f64 {
        let mut x = self.start_m;
        let mut dir = 1.0;
        for mv in &self.moves {
            if t_s <= mv.start_s {
                break;
            }
            if mv.to_m > x {
                dir = 1.0;
            } else if mv.to_m < x {
                dir = -1.0;
            }
            x = mv.to_m;
        }
        dir
    }

    /// Time windows of the moves, [(start, end)], s.
    pub fn moving_windows(&self) -> Vec<(f64, f64)> {
        self.moves.iter().map(|m| (m.start_s, m.end_s)).collect()
    }

    /// The last `window_s` of each dwell that follows a move (a dwell ends at the next move or
    /// at `duration_s`). The initial rest is not a dwell.
    pub fn rest_windows(&self, window_s: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for (i, mv) in self.moves.iter().enumerate() {
            let end = self.moves.get(i + 1).map_or(self.duration_s, |n| n.start_s);
            if end > mv.end_s {
                out.push(((end - window_s).max(mv.end_s), end));
            }
        }
        out
    }

    /// Largest |x_d| reached, m.
    pub fn max_abs_position(&self) -> f64 {
        self.moves
            .iter()
            .map(|m| m.to_m.abs())
            .fold(self.start_m.abs(), f64::max)
    }

    /// Checks times are finite, ordered, within the duration and the moves do not overlap.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            "reference.duration_s",
            self.duration_s,
            "s",
            Relation::Above,
            0.0,
        )?;
        finite("reference.start_m", self.start_m)?;
        let mut prev: Option<(String, f64)> = None;
        for (i, m) in self.moves.iter().enumerate() {
            let at = |name: &str| format!("reference.moves[{i}].{name}");
            finite(&at("start_s"), m.start_s)?;
            finite(&at("end_s"), m.end_s)?;
            finite(&at("to_m"), m.to_m)?;
            let order = |field: String, value, relation, other: String, other_value, why| {
                if Relation::holds(relation, value, other_value) {
                    Ok(())
                } else {
                    Err(FieldError::Order {
                        field,
                        value,
                        unit: "s",
                        relation,
                        other,
                        other_value,
                        why,
                    })
                }
            };
            match &prev {
                Some((field, end)) => order(
                    at("start_s"),
                    m.start_s,
                    Relation::AtLeast,
                    field.clone(),
                    *end,
                    "moves are in time order and do not overlap",
                )?,
                None => check(&at("start_s"), m.start_s, "s", Relation::AtLeast, 0.0)?,
            }
            order(
                at("end_s"),
                m.end_s,
                Relation::Above,
                at("start_s"),
                m.start_s,
                "",
            )?;
            order(
                at("end_s"),
                m.end_s,
                Relation::AtMost,
                "reference.duration_s".into(),
                self.duration_s,
                "",
            )?;
            prev = Some((at("end_s"), m.end_s));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Trajectory {
        Trajectory {
            start_m: 0.0,
            duration_s: 0.8,
            moves: vec![
                Move {
                    start_s: 0.05,
                    end_s: 0.25,
                    to_m: 50e-6,
                },
                Move {
                    start_s: 0.45,
                    end_s: 0.65,
                    to_m: 0.0,
                },
            ],
        }
    }

    #[test]
    fn quintic_midpoint_and_peaks_match_hand_values() {
        let t = paper();
        // Midpoint: half the distance; peak velocity 15/8·D/T; ends at rest.
        let mid = t.at(0.15);
        assert!((mid.x - 25e-6).abs() < 1e-18);
        assert!((mid.v - 15.0 / 8.0 * 50e-6 / 0.2).abs() < 1e-15);
        assert!(mid.a.abs() < 1e-12);
        // Peak acceleration at τ = 1/2 − √3/6: 10√3/3·D/T².
        let tau = 0.5 - 3f64.sqrt() / 6.0;
        let a = t.at(0.05 + tau * 0.2).a;
        assert!((a - 10.0 * 3f64.sqrt() / 3.0 * 50e-6 / 0.04).abs() < 1e-12);
        assert_eq!(
            t.at(0.3),
            Reference {
                x: 50e-6,
                v: 0.0,
                a: 0.0
            }
        );
        assert_eq!(t.at(0.7).x, 0.0);
    }

    #[test]
    fn windows_and_direction() {
        let t = paper();
        assert_eq!(t.rest_windows(0.05), vec![(0.40, 0.45), (0.75, 0.8)]);
        assert_eq!(t.direction(0.3), 1.0);
        assert_eq!(t.direction(0.5), -1.0);
        assert_eq!(t.direction(0.7), -1.0);
    }
}
