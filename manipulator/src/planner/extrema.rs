//! The rate-independent limit check: every timed piece's extrema of every limited quantity,
//! found in continuous time rather than at the control samples.
//!
//! # Method
//!
//! A piece's timing law is smooth between its breakpoints (a quintic has none; a trapezoid
//! switches acceleration at `t_acc` and `T − t_acc`), and the geometry and the inverse
//! kinematics (K2)–(K4) are smooth in time, so on each smooth phase every checked quantity
//! `f(t)` (per axis: position q, velocity q̇, acceleration q̈, estimated voltage
//! `k·(x₀ + q) + b·q̇ + m·q̈`; per hinge: its rotation) is a smooth function. Each phase is
//! evaluated on a grid of [`GRID_PER_PIECE`] points (more for polar paths:
//! [`GRID_PER_RADIAN`] per radian swept) that includes both ends, evaluated just inside the
//! phase ([`EDGE_INSET`]) so a one-sided value at an acceleration step is seen; every local
//! maximum and minimum of the grid is then refined by golden-section search on its two
//! neighbouring grid cells to [`REFINE_TOLERANCE`] of the phase duration. The extremum found is
//! the true one to that tolerance unless two extrema of one quantity share a grid cell, which
//! for the grid densities above needs a quantity oscillating faster than the path's own
//! geometry.
//!
//! Reachability is checked on the same grid; the first unreachable time is located by
//! bisection between the last reachable and the first unreachable grid point.
//!
//! The check does not depend on the loop rate, so `flexstage plan`, `demo` and `run` accept
//! and refuse the same plans at every rate, up to the rate's own conditions
//! ([`super::check_rate`]).

use super::sampler::PlanSampler;
use super::timing::Piece;
use super::{Infeasibility, LimitKind};
use crate::kinematics::{AxisState, PlanarKinematics, ToolVector};
use crate::stage::PlanarStage;

/// Grid points per smooth piece (per phase of its timing law, proportionally to duration).
pub const GRID_PER_PIECE: usize = 64;
/// Extra grid points per radian swept along a polar path (arcs, circles, spirals).
pub const GRID_PER_RADIAN: f64 = 32.0;
/// Relative inset of the evaluation at a phase's ends (fraction of the phase duration).
pub const EDGE_INSET: f64 = 1e-9;
/// Golden-section refinement stops at this fraction of the phase duration.
pub const REFINE_TOLERANCE: f64 = 1e-10;

/// Steps of the golden-section search: each keeps 0.618 of the interval, so 48 reach
/// [`REFINE_TOLERANCE`] and 120 shrink any interval by 1e-25, past the rounding of its ends.
const GOLDEN_MAX_STEPS: u32 = 120;

/// Quantities per axis (q, q̇, q̈, v) and per hinge (2 per leg).
const PER_AXIS: usize = 4;
const CHANNELS: usize = 3 * PER_AXIS + 3 * 2;

/// The continuous extrema of a checked plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Extrema {
    /// Largest |q̇| over all axes and all times, m/s.
    pub max_axis_velocity_m_per_s: f64,
    /// Largest |q̈| over all axes and all times, m/s².
    pub max_axis_acceleration_m_per_s2: f64,
    /// Largest fraction of the stroke used on the side of the motion.
    pub stroke_usage_max: f64,
    /// Lowest and highest estimated drive voltage, V.
    pub voltage_range_v: (f64, f64),
    /// Plan times (s, ascending) where some piece starts or ends, or some axis position peaks
    /// within a piece: the instants a cross-check must cover. O(pieces) entries.
    pub notable_times_s: Vec<f64>,
}

/// One limited quantity: its limit kind, joint, allowed range and unit.
struct Channel {
    limit: LimitKind,
    joint: String,
    allowed: (f64, f64),
    unit: &'static str,
}

/// Evaluates every channel at a plan time; `None` where the pose is unreachable.
struct Probe<'a> {
    stage: &'a PlanarStage,
    kin: &'a PlanarKinematics,
}

impl Probe<'_> {
    fn values(&self, piece: &Piece, t: f64) -> Option<[f64; CHANNELS]> {
        let (pose, vel, acc) = piece.eval(t);
        let AxisState { q, qd, qdd } = self.kin.inverse_full(&pose, &vel, &acc).ok()?;
        let hinges = self.kin.hinge_angles(&pose).ok()?;
        let mut out = [0.0; CHANNELS];
        for (i, leg) in self.stage.legs.iter().enumerate() {
            let o = &mut out[i * PER_AXIS..(i + 1) * PER_AXIS];
            o[0] = q[i];
            o[1] = qd[i];
            o[2] = qdd[i];
            o[3] = leg.drive.voltage_estimate_v(q[i], qd[i], qdd[i]);
            out[3 * PER_AXIS + 2 * i] = hinges[i][0];
            out[3 * PER_AXIS + 2 * i + 1] = hinges[i][1];
        }
        // A non-finite value (a NaN pose, an overflow) counts as out of reach.
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    fn pose(&self, piece: &Piece, t: f64) -> ToolVector {
        piece.eval(t).0
    }
}

fn channels(stage: &PlanarStage) -> Vec<Channel> {
    let mut out = Vec::with_capacity(CHANNELS);
    for leg in &stage.legs {
        let (v, a) = (
            leg.velocity_limit_m_per_s,
            leg.drive.max_acceleration_m_per_s2,
        );
        let joint = || leg.actuator.clone();
        out.push(Channel {
            limit: LimitKind::Stroke,
            joint: joint(),
            allowed: leg.stroke_m,
            unit: "m",
        });
        out.push(Channel {
            limit: LimitKind::Velocity,
            joint: joint(),
            allowed: (-v, v),
            unit: "m/s",
        });
        out.push(Channel {
            limit: LimitKind::Acceleration,
            joint: joint(),
            allowed: (-a, a),
            unit: "m/s²",
        });
        out.push(Channel {
            limit: LimitKind::Voltage,
            joint: joint(),
            allowed: (leg.drive.voltage_min_v, leg.drive.voltage_max_v),
            unit: "V",
        });
    }
    for leg in &stage.legs {
        for (name, allowed) in [&leg.hinge_a, &leg.hinge_b]
            .into_iter()
            .zip(leg.hinge_limits_rad)
        {
            out.push(Channel {
                limit: LimitKind::Workspace,
                joint: name.clone(),
                allowed,
                unit: "rad",
            });
        }
    }
    out
}

/// Golden-section search for the maximum of `f` on `[a, b]`, to `tol`; returns `(t, f(t))`.
/// At most [`GOLDEN_MAX_STEPS`] steps, so a `tol` below the rounding of `a` and `b` ends too.
fn golden_max(mut a: f64, mut b: f64, tol: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    const R: f64 = 0.618_033_988_749_894_8;
    let mut c = b - R * (b - a);
    let mut d = a + R * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    let mut steps = 0;
    while (b - a) > tol && steps < GOLDEN_MAX_STEPS {
        steps += 1;
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - R * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + R * (b - a);
            fd = f(d);
        }
    }
    if fc >= fd { (c, fc) } else { (d, fd) }
}

/// The running extrema of one channel: `(value, time)` of its maximum and minimum.
#[derive(Debug, Clone, Copy)]
struct Range {
    max: (f64, f64),
    min: (f64, f64),
}

impl Default for Range {
    fn default() -> Self {
        Self {
            max: (f64::NEG_INFINITY, 0.0),
            min: (f64::INFINITY, 0.0),
        }
    }
}

/// Grid size of a piece: [`GRID_PER_PIECE`] plus [`GRID_PER_RADIAN`] per radian swept.
fn grid_size(piece: &Piece) -> usize {
    GRID_PER_PIECE + (GRID_PER_RADIAN * piece.swept_rad()).ceil() as usize
}

/// Checks one smooth phase `[t0, t1]` of `piece`; folds the refined extrema into `ranges`.
fn check_phase(
    probe: &Probe,
    piece: &Piece,
    (t0, t1): (f64, f64),
    n: usize,
    ranges: &mut [Range],
) -> Result<(), f64> {
    let inset = EDGE_INSET * (t1 - t0);
    let (a, b) = (t0 + inset, t1 - inset);
    let times: Vec<f64> = (0..=n).map(|j| a + (b - a) * j as f64 / n as f64).collect();
    let mut grid = Vec::with_capacity(times.len());
    for (j, &t) in times.iter().enumerate() {
        match probe.values(piece, t) {
            Some(v) => grid.push(v),
            None => return Err(first_unreachable(probe, piece, &times, j)),
        }
    }
    let tol = REFINE_TOLERANCE * (t1 - t0);
    for (c, range) in ranges.iter_mut().enumerate() {
        for sign in [1.0, -1.0] {
            let g = |j: usize| sign * grid[j][c];
            for j in 0..grid.len() {
                let left = j.checked_sub(1).map_or(f64::NEG_INFINITY, g);
                let right = if j + 1 < grid.len() {
                    g(j + 1)
                } else {
                    f64::NEG_INFINITY
                };
                // A local maximum of the grid (strict on one side, so a plateau refines once).
                if !((g(j) >= left && g(j) > right) || (g(j) > left && g(j) >= right)) {
                    continue;
                }
                let lo = times[j.saturating_sub(1)];
                let hi = times[(j + 1).min(times.len() - 1)];
                let f = |t: f64| {
                    probe
                        .values(piece, t)
                        .map_or(f64::NEG_INFINITY, |v| sign * v[c])
                };
                let (mut t, mut v) = golden_max(lo, hi, tol, f);
                if g(j) >= v {
                    (t, v) = (times[j], g(j));
                }
                let slot = if sign > 0.0 {
                    &mut range.max
                } else {
                    &mut range.min
                };
                let value = sign * v;
                if (sign > 0.0 && value > slot.0) || (sign < 0.0 && value < slot.0) {
                    *slot = (value, t);
                }
            }
        }
    }
    Ok(())
}

/// The first time on `piece` at which channel `c` is `outside` its limit, at or before its
/// extremum at `peak_s`: the first grid point outside, or the extremum itself, located by
/// bisection from the last point inside before it.
fn first_crossing(
    probe: &Probe,
    piece: &Piece,
    c: usize,
    peak_s: f64,
    outside: &dyn Fn(f64) -> bool,
) -> f64 {
    let is_out = |t: f64| probe.values(piece, t).is_none_or(|v| outside(v[c]));
    let (t0, t1) = (piece.t0, piece.t0 + piece.law.duration_s());
    let n = grid_size(piece);
    let step = (t1 - t0) / n as f64;
    let mut inside = t0;
    let mut out = peak_s;
    for j in 0..=n {
        let t = (t0 + step * j as f64).min(peak_s);
        if is_out(t) {
            out = t;
            break;
        }
        inside = t;
        if t >= peak_s {
            break;
        }
    }
    if inside >= out {
        return out;
    }
    for _ in 0..60 {
        let mid = 0.5 * (inside + out);
        if is_out(mid) {
            out = mid;
        } else {
            inside = mid;
        }
    }
    out
}

/// The first unreachable time between grid point `j − 1` (reachable, if any) and `j`.
fn first_unreachable(probe: &Probe, piece: &Piece, times: &[f64], j: usize) -> f64 {
    let Some(prev) = j.checked_sub(1) else {
        return times[0];
    };
    let (mut ok, mut bad) = (times[prev], times[j]);
    for _ in 0..60 {
        let mid = 0.5 * (ok + bad);
        if probe.values(piece, mid).is_some() {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    bad
}

/// The refusal of an unreachable pose at `t` on `piece`: names the first leg that cannot
/// reach it.
fn unreachable(probe: &Probe, piece: &Piece, t: f64) -> Box<Infeasibility> {
    let pose = probe.pose(piece, t);
    let joint = match probe.kin.inverse(&pose) {
        Err(crate::kinematics::KinematicsError::Unreachable { joint, .. }) => joint,
        _ => String::new(),
    };
    Box::new(Infeasibility {
        limit: LimitKind::Reach,
        axis: joint,
        time_s: t,
        peak_time_s: t,
        segment: piece.segment,
        segment_kind: piece.kind,
        value: f64::NAN,
        allowed: (f64::NAN, f64::NAN),
        unit: "",
        pose: [pose.x, pose.y, pose.z],
    })
}

/// Checks every piece of `sampler` in continuous time, in time order, against the stage's
/// limits (module docs). Returns the plan's extrema, or the first piece's violation (the one of
/// its quantities checked first: stroke, velocity, acceleration, voltage per axis, then the
/// hinges).
pub fn check_continuous(
    sampler: &PlanSampler,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
) -> Result<Extrema, Box<Infeasibility>> {
    let probe = Probe { stage, kin };
    let chans = channels(stage);
    let mut whole = vec![Range::default(); chans.len()];
    let mut notable = Vec::new();
    for piece in sampler.pieces() {
        let mut ranges = vec![Range::default(); chans.len()];
        let n = grid_size(piece);
        let total = piece.law.duration_s();
        for phase in piece.phases() {
            let share = ((phase.1 - phase.0) / total * n as f64).ceil() as usize;
            check_phase(&probe, piece, phase, share.max(8), &mut ranges)
                .map_err(|t| unreachable(&probe, piece, t))?;
        }
        let mut first: Option<Box<Infeasibility>> = None;
        for (c, (ch, r)) in chans.iter().zip(&ranges).enumerate() {
            let (lo, hi) = ch.allowed;
            // A NaN is outside any range.
            let above = |v: f64| v > hi || v.is_nan();
            let below = |v: f64| v < lo || v.is_nan();
            let upper = above(r.max.0);
            if !upper && !below(r.min.0) {
                continue;
            }
            let peak = if upper { r.max } else { r.min };
            let outside = |v: f64| if upper { above(v) } else { below(v) };
            let since = first_crossing(&probe, piece, c, peak.1, &outside);
            if first.as_ref().is_some_and(|f| f.time_s <= since) {
                continue;
            }
            let pose = probe.pose(piece, peak.1);
            first = Some(Box::new(Infeasibility {
                limit: ch.limit,
                axis: ch.joint.clone(),
                time_s: since,
                peak_time_s: peak.1,
                segment: piece.segment,
                segment_kind: piece.kind,
                value: peak.0,
                allowed: ch.allowed,
                unit: ch.unit,
                pose: [pose.x, pose.y, pose.z],
            }));
        }
        if let Some(f) = first {
            return Err(f);
        }
        notable.push(piece.t0);
        for (ch, r) in chans.iter().zip(&ranges) {
            if ch.limit == LimitKind::Stroke {
                notable.extend([r.max.1, r.min.1]);
            }
        }
        notable.push(piece.t0 + piece.law.duration_s());
        for (w, r) in whole.iter_mut().zip(&ranges) {
            if r.max.0 > w.max.0 {
                w.max = r.max;
            }
            if r.min.0 < w.min.0 {
                w.min = r.min;
            }
        }
    }
    notable.sort_by(f64::total_cmp);
    notable.dedup();
    Ok(extrema(&whole, &chans, notable))
}

fn extrema(whole: &[Range], chans: &[Channel], notable_times_s: Vec<f64>) -> Extrema {
    let mut e = Extrema {
        max_axis_velocity_m_per_s: 0.0,
        max_axis_acceleration_m_per_s2: 0.0,
        stroke_usage_max: 0.0,
        voltage_range_v: (f64::INFINITY, f64::NEG_INFINITY),
        notable_times_s,
    };
    for (r, ch) in whole.iter().zip(chans) {
        if r.max.0 < r.min.0 {
            continue;
        }
        let peak = r.max.0.abs().max(r.min.0.abs());
        match ch.limit {
            LimitKind::Stroke => {
                let (lo, hi) = ch.allowed;
                let usage = (r.max.0 / hi).max(r.min.0 / lo);
                e.stroke_usage_max = e.stroke_usage_max.max(usage);
            }
            LimitKind::Velocity => {
                e.max_axis_velocity_m_per_s = e.max_axis_velocity_m_per_s.max(peak);
            }
            LimitKind::Acceleration => {
                e.max_axis_acceleration_m_per_s2 = e.max_axis_acceleration_m_per_s2.max(peak);
            }
            LimitKind::Voltage => {
                e.voltage_range_v = (
                    e.voltage_range_v.0.min(r.min.0),
                    e.voltage_range_v.1.max(r.max.0),
                );
            }
            _ => {}
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::golden_max;

    #[test]
    fn golden_section_finds_an_interior_maximum() {
        // f(t) = 1 − (t − 0.3)², maximum 1 at 0.3.
        let (t, v) = golden_max(0.0, 1.0, 1e-12, |t| 1.0 - (t - 0.3) * (t - 0.3));
        assert!((t - 0.3).abs() < 1e-6, "{t}");
        assert!((v - 1.0).abs() < 1e-12, "{v}");
    }

    #[test]
    fn golden_section_finds_a_maximum_at_an_end() {
        let (t, v) = golden_max(0.0, 2.0, 1e-12, |t| t);
        assert!((t - 2.0).abs() < 1e-9, "{t}");
        assert!((v - 2.0).abs() < 1e-9, "{v}");
    }

    #[test]
    fn golden_section_ends_with_a_tolerance_below_rounding() {
        // Around t = 3600 s one ulp is 4.5e-13 s: a tolerance of 0 can never be met.
        let (t, v) = golden_max(3600.0, 3600.001, 0.0, |t| -(t - 3600.0004).abs());
        assert!((t - 3600.0004).abs() < 1e-9, "{t}");
        assert!(v <= 0.0 && v > -1e-9, "{v}");
    }
}
