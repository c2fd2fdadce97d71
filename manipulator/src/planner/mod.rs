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
//!
//! # Memory
//!
//! [`PlanSampler`] evaluates the trajectory sample by sample from the plan's timed pieces, in
//! O(segments) memory. [`check_motion`] runs the checks over it without storing a sample (what
//! the runtime uses, for plans of any duration); [`plan_motion`] runs the same checks and stores
//! tool and axis samples (about 150 bytes each), for the outputs of `flexstage plan`.

mod check;
mod plan;
mod sampler;
mod timing;

pub use check::{
    CheckedPlan, check_motion, check_samples, map_and_check, plan_motion, sample_tool,
};

pub use plan::{
    Arc, Circle, Dwell, Line, Plan, Point, PoseTarget, Quintic, Raster, Segment, SegmentLimits,
    Spiral,
};
pub use sampler::{PlanSampler, Samples, ToolSample};

use crate::kinematics::{AxisState, AxisVector, PlanarKinematics, ToolVector};
use serde::Serialize;
use thiserror::Error;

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

impl ToolTrajectory {
    /// An empty trajectory with room for `n` samples.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            pose: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            acc: Vec::with_capacity(n),
        }
    }

    /// Appends one sample.
    pub fn push(&mut self, s: &ToolSample) {
        self.t.push(s.t);
        self.pose.push(s.pose);
        self.vel.push(s.vel);
        self.acc.push(s.acc);
    }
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

impl AxisTrajectory {
    /// An empty trajectory of `kin`'s axes with room for `n` samples.
    pub fn with_capacity(kin: &PlanarKinematics, n: usize) -> Self {
        Self {
            names: kin.axis_names().map(str::to_string),
            t: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            qd: Vec::with_capacity(n),
            qdd: Vec::with_capacity(n),
        }
    }

    /// Appends the references of the sample at plan time `t_s`.
    pub fn push(&mut self, t_s: f64, s: &AxisState) {
        self.t.push(t_s);
        self.q.push(s.q);
        self.qd.push(s.qd);
        self.qdd.push(s.qdd);
    }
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
