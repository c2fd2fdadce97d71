//! Tool-space trajectory planning: plan file → timed tool path → axis references, with the
//! feasibility check that runs before anything moves.
//!
//! # Time parameterisation
//!
//! Each segment is a geometric path `G(s)` (pose as a function of a path parameter `s ∈ [0, S]`)
//! and a timing law `s(t)`. Then `X = G(s)`, `Ẋ = G′ṡ`, `Ẍ = G″ṡ² + G′s̈`. With `g₁ = max|G′|`,
//! `g₂ = max|G″|` over the path (translation and rotation separately), the timing law is limited to
//!
//! ```text
//! (P1)  ṡ ≤ min(v_max/g₁, √(a_max/(2 g₂)), ω_max/h₁, √(α_max/(2 h₂)))
//! (P2)  s̈ ≤ min(a_max/(2 g₁), α_max/(2 h₁))
//! ```
//!
//! so that the tool-space speed and acceleration stay within the segment's limits (half of the
//! acceleration budget goes to the centripetal term, half to the tangential one). Quintic
//! segments use `s = S(10τ³ − 15τ⁴ + 6τ⁵)`, `τ = t/T` (peak `ṡ = 1.875 S/T`, peak
//! `s̈ = 5.7735 S/T²`); all others a rest-to-rest trapezoidal speed profile.
//!
//! # Feasibility
//!
//! Every sample is mapped through the closed-form IK with derivatives, eqs. (K2)–(K4) of
//! [`crate::kinematics`], and checked, in this order, against: the workspace (reachable, hinge
//! rotation limits), each axis's stroke, velocity, acceleration and estimated voltage
//! (`k·(x₀ + q) + b·q̇ + m·q̈`, eq. (8) of the seed paper without hysteresis). The first violation
//! is reported as an [`Infeasibility`] naming the limit, the axis (or hinge), the time and the
//! value. Limits are checked at the samples; between samples the paths are smooth, and the
//! excursion is O(1/rate²).

mod plan;
mod timing;

pub use plan::{
    Arc, Circle, Dwell, Line, Plan, Point, PoseTarget, Quintic, Raster, Segment, SegmentLimits,
    Spiral,
};

use crate::kinematics::{AxisVector, KinematicsError, PlanarKinematics, ToolVector};
use crate::stage::PlanarStage;
use serde::Serialize;
use thiserror::Error;
use timing::Piece;

/// Which limit a plan violates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum LimitKind {
    /// The tool pose leaves the workspace (unreachable, or a hinge beyond its rotation limit).
    Workspace,
    /// An axis leaves its stroke.
    Stroke,
    /// An axis exceeds its velocity limit.
    Velocity,
    /// An axis exceeds its acceleration limit.
    Acceleration,
    /// The estimated drive voltage leaves the amplifier range.
    Voltage,
}

impl std::fmt::Display for LimitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LimitKind::Workspace => "workspace",
            LimitKind::Stroke => "stroke",
            LimitKind::Velocity => "velocity",
            LimitKind::Acceleration => "acceleration",
            LimitKind::Voltage => "voltage",
        })
    }
}

/// A violated limit: which, on which axis, when, and by how much.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Infeasibility {
    /// The limit.
    pub limit: LimitKind,
    /// Axis (actuator joint) or, for hinge limits, hinge joint name.
    pub axis: String,
    /// Plan time of the first violation, s.
    pub time_s: f64,
    /// The offending value (in `unit`).
    pub value: f64,
    /// Allowed range (in `unit`).
    pub allowed: (f64, f64),
    /// Unit of `value` and `allowed`.
    pub unit: &'static str,
}

impl std::fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} limit of `{}` exceeded at t = {:.6} s: {:e} {} outside [{:e}, {:e}] {}",
            self.limit,
            self.axis,
            self.time_s,
            self.value,
            self.unit,
            self.allowed.0,
            self.allowed.1,
            self.unit
        )
    }
}

/// Planning failures.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// The plan file is not valid TOML or does not match the plan schema.
    #[error("plan parse error: {0}")]
    Parse(String),
    /// A segment is geometrically or numerically invalid.
    #[error("segment {segment} ({kind}): {reason}")]
    InvalidSegment {
        /// 1-based index in the file.
        segment: usize,
        /// Segment type.
        kind: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The sampling rate is not usable.
    #[error("invalid sample rate {rate_hz} Hz: {reason}")]
    InvalidRate {
        /// Requested rate, Hz.
        rate_hz: f64,
        /// Why it is refused.
        reason: String,
    },
    /// The plan cannot be executed: a limit is violated.
    #[error("plan infeasible: {0}")]
    Infeasible(Infeasibility),
}

/// A tool trajectory sampled at a fixed rate.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ToolTrajectory {
    /// Sample times, s (`k / rate_hz`).
    pub t: Vec<f64>,
    /// Poses (m, m, rad), displacement from home.
    pub pose: Vec<ToolVector>,
    /// Velocities (m/s, m/s, rad/s).
    pub vel: Vec<ToolVector>,
    /// Accelerations (m/s², m/s², rad/s²).
    pub acc: Vec<ToolVector>,
}

/// Axis references for the per-axis loops: x_d, ẋ_d, ẍ_d per axis at every sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AxisTrajectory {
    /// Axis (actuator joint) names, in leg order.
    pub names: [String; 3],
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Positions x_d, m.
    pub q: Vec<AxisVector>,
    /// Velocities ẋ_d, m/s.
    pub qd: Vec<AxisVector>,
    /// Accelerations ẍ_d, m/s².
    pub qdd: Vec<AxisVector>,
}

/// Figures of a feasible plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanStats {
    /// Time of the last sample, s: the plan's duration rounded up to a whole sample period.
    pub duration_s: f64,
    /// Number of samples.
    pub samples: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Largest |ẋ_d| over all axes, m/s.
    pub max_axis_velocity_m_per_s: f64,
    /// Largest |ẍ_d| over all axes, m/s².
    pub max_axis_acceleration_m_per_s2: f64,
    /// Largest fraction of the stroke used on the side of the motion (q/upper or q/lower).
    pub stroke_usage_max: f64,
    /// Lowest and highest estimated drive voltage, V.
    pub voltage_range_v: (f64, f64),
    /// Lowest inverse condition number of the Jacobian along the path.
    pub inverse_condition_min: f64,
}

/// A planned, checked motion.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedMotion {
    /// The tool trajectory.
    pub tool: ToolTrajectory,
    /// The axis references (analytic mapping).
    pub axes: AxisTrajectory,
    /// Summary figures.
    pub stats: PlanStats,
}

/// Largest number of samples a plan may produce (about 28 h at 10 kHz).
pub const MAX_SAMPLES: usize = 1_000_000_000;

/// Turns a plan into timed pieces, starting from the plan's start pose.
fn compile(plan: &Plan) -> Result<(Vec<Piece>, f64), PlanError> {
    let mut pose = ToolVector::new(
        plan.start.x_m.unwrap_or(0.0),
        plan.start.y_m.unwrap_or(0.0),
        plan.start.theta_rad.unwrap_or(0.0),
    );
    let defaults = plan.limits.or(&SegmentLimits::DEFAULT);
    let mut pieces = Vec::new();
    let mut t0 = 0.0;
    for (i, seg) in plan.segments.iter().enumerate() {
        let new = timing::pieces_for(seg, i + 1, &pose, &defaults)?;
        for (geometry, law) in new {
            let duration = law.duration_s();
            let (end, _, _) = geometry.eval(geometry.length());
            pieces.push(Piece { t0, geometry, law });
            t0 += duration;
            pose = end;
        }
    }
    Ok((pieces, t0))
}

/// Samples a plan's tool trajectory at `rate_hz` (no feasibility check).
pub fn sample_tool(plan: &Plan, rate_hz: f64) -> Result<ToolTrajectory, PlanError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(PlanError::InvalidRate {
            rate_hz,
            reason: "must be a positive number".into(),
        });
    }
    let (pieces, duration) = compile(plan)?;
    // The last sample is the first at or after the end, so the plan ends exactly at its end pose.
    let n = (duration * rate_hz - 1e-9).ceil().max(0.0) as usize + 1;
    if n > MAX_SAMPLES {
        return Err(PlanError::InvalidRate {
            rate_hz,
            reason: format!("{n} samples exceeds the maximum {MAX_SAMPLES}"),
        });
    }
    let start = ToolVector::new(
        plan.start.x_m.unwrap_or(0.0),
        plan.start.y_m.unwrap_or(0.0),
        plan.start.theta_rad.unwrap_or(0.0),
    );
    let mut out = ToolTrajectory {
        t: Vec::with_capacity(n),
        pose: Vec::with_capacity(n),
        vel: Vec::with_capacity(n),
        acc: Vec::with_capacity(n),
    };
    let mut k_piece = 0;
    for k in 0..n {
        let t = k as f64 / rate_hz;
        while k_piece + 1 < pieces.len() && t >= pieces[k_piece + 1].t0 {
            k_piece += 1;
        }
        let (x, v, a) = match pieces.get(k_piece) {
            Some(p) => p.eval(t),
            None => (start, ToolVector::zeros(), ToolVector::zeros()),
        };
        out.t.push(t);
        out.pose.push(x);
        out.vel.push(v);
        out.acc.push(a);
    }
    Ok(out)
}

fn kin_err(e: KinematicsError, time_s: f64, axes: &[&str; 3]) -> Infeasibility {
    match e {
        KinematicsError::OutOfLimit {
            joint,
            position,
            min,
            max,
        } => {
            let hinge = !axes.contains(&joint.as_str());
            Infeasibility {
                limit: if hinge {
                    LimitKind::Workspace
                } else {
                    LimitKind::Stroke
                },
                axis: joint,
                time_s,
                value: position,
                allowed: (min, max),
                unit: if hinge { "rad" } else { "m" },
            }
        }
        KinematicsError::Unreachable {
            joint,
            discriminant,
            ..
        } => Infeasibility {
            limit: LimitKind::Workspace,
            axis: joint,
            time_s,
            value: discriminant,
            allowed: (0.0, f64::INFINITY),
            unit: "m² (IK discriminant)",
        },
        other => Infeasibility {
            limit: LimitKind::Workspace,
            axis: other.to_string(),
            time_s,
            value: f64::NAN,
            allowed: (f64::NAN, f64::NAN),
            unit: "",
        },
    }
}

/// Maps a tool trajectory to axis references and checks every sample (see the module docs).
pub fn map_and_check(
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    tool: &ToolTrajectory,
    rate_hz: f64,
) -> Result<(AxisTrajectory, PlanStats), Infeasibility> {
    let n = tool.t.len();
    let names = kin.axis_names().map(str::to_string);
    let mut axes = AxisTrajectory {
        names: names.clone(),
        t: tool.t.clone(),
        q: Vec::with_capacity(n),
        qd: Vec::with_capacity(n),
        qdd: Vec::with_capacity(n),
    };
    let mut stats = PlanStats {
        duration_s: tool.t.last().copied().unwrap_or(0.0),
        samples: n,
        rate_hz,
        max_axis_velocity_m_per_s: 0.0,
        max_axis_acceleration_m_per_s2: 0.0,
        stroke_usage_max: 0.0,
        voltage_range_v: (f64::INFINITY, f64::NEG_INFINITY),
        inverse_condition_min: f64::INFINITY,
    };
    let strokes = kin.strokes_m();
    for k in 0..n {
        let t = tool.t[k];
        kin.check_workspace(&tool.pose[k])
            .map_err(|e| kin_err(e, t, &kin.axis_names()))?;
        let s = kin
            .inverse_full(&tool.pose[k], &tool.vel[k], &tool.acc[k])
            .map_err(|e| kin_err(e, t, &kin.axis_names()))?;
        for (i, leg) in stage.legs.iter().enumerate() {
            let (q, qd, qdd) = (s.q[i], s.qd[i], s.qdd[i]);
            let vmax = leg.velocity_limit_m_per_s;
            if qd.abs() > vmax {
                return Err(Infeasibility {
                    limit: LimitKind::Velocity,
                    axis: names[i].clone(),
                    time_s: t,
                    value: qd,
                    allowed: (-vmax, vmax),
                    unit: "m/s",
                });
            }
            let amax = leg.drive.max_acceleration_m_per_s2;
            if qdd.abs() > amax {
                return Err(Infeasibility {
                    limit: LimitKind::Acceleration,
                    axis: names[i].clone(),
                    time_s: t,
                    value: qdd,
                    allowed: (-amax, amax),
                    unit: "m/s²",
                });
            }
            let v = leg.drive.voltage_estimate_v(q, qd, qdd);
            let (vlo, vhi) = (leg.drive.voltage_min_v, leg.drive.voltage_max_v);
            if !(v >= vlo && v <= vhi) {
                return Err(Infeasibility {
                    limit: LimitKind::Voltage,
                    axis: names[i].clone(),
                    time_s: t,
                    value: v,
                    allowed: (vlo, vhi),
                    unit: "V",
                });
            }
            let (lo, hi) = strokes[i];
            let usage = if q >= 0.0 { q / hi } else { q / lo };
            stats.stroke_usage_max = stats.stroke_usage_max.max(usage.abs());
            stats.max_axis_velocity_m_per_s = stats.max_axis_velocity_m_per_s.max(qd.abs());
            stats.max_axis_acceleration_m_per_s2 =
                stats.max_axis_acceleration_m_per_s2.max(qdd.abs());
            stats.voltage_range_v = (
                stats.voltage_range_v.0.min(v),
                stats.voltage_range_v.1.max(v),
            );
        }
        if k % 64 == 0 || k + 1 == n {
            let c = kin
                .conditioning(&tool.pose[k])
                .map_err(|e| kin_err(e, t, &kin.axis_names()))?;
            stats.inverse_condition_min = stats.inverse_condition_min.min(c.inverse_condition);
        }
        axes.q.push(s.q);
        axes.qd.push(s.qd);
        axes.qdd.push(s.qdd);
    }
    Ok((axes, stats))
}

/// Plans a motion: samples the plan at `rate_hz`, maps it through the analytic IK and checks it.
///
/// An infeasible plan is refused with [`PlanError::Infeasible`] before any output exists.
pub fn plan_motion(
    plan: &Plan,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    rate_hz: f64,
) -> Result<PlannedMotion, PlanError> {
    let tool = sample_tool(plan, rate_hz)?;
    let (axes, stats) = map_and_check(stage, kin, &tool, rate_hz).map_err(PlanError::Infeasible)?;
    Ok(PlannedMotion { tool, axes, stats })
}
