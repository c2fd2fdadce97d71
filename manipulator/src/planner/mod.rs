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
//! is reported as an [`Infeasibility`] naming the limit, the axis (or hinge), the segment, the
//! time and the value.
//!
//! The limits are checked in **continuous time**, independently of the loop rate
//! ([`check_continuous`]: each piece's extrema, found on a fine grid of its own and refined),
//! and again at every sample. The rate adds its own conditions ([`check_rate`]): no segment
//! shorter than one sample period, and no move shorter than [`MIN_PERIODS_PER_MOVE`] periods.
//! A plan without motion is refused.
//!
//! # Memory
//!
//! [`PlanSampler`] evaluates the trajectory sample by sample from the plan's timed pieces, in
//! O(segments) memory. [`check_motion`] runs the checks over it without storing a sample (what
//! the runtime uses, for plans of any duration); [`plan_motion`] runs the same checks and stores
//! tool and axis samples (about 150 bytes each), for the outputs of `flexstage plan`.

mod check;
mod extrema;
mod plan;
mod sampler;
mod timing;

pub use check::{
    CheckedPlan, check_each_sample, check_motion, check_plan, check_rate, check_samples,
    plan_motion, sample_tool,
};
pub use extrema::{Extrema, check_continuous};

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
    /// No leg can reach the tool pose: its link cannot span the distance (K2 has no real
    /// root).
    Reach,
}

impl std::fmt::Display for LimitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LimitKind::Workspace => "workspace",
            LimitKind::Stroke => "stroke",
            LimitKind::Velocity => "velocity",
            LimitKind::Acceleration => "acceleration",
            LimitKind::Voltage => "voltage",
            LimitKind::Reach => "reach",
        })
    }
}

/// A violated limit: which, on which axis, in which segment, when, and by how much.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Infeasibility {
    /// The limit.
    pub limit: LimitKind,
    /// Axis (actuator joint) or, for hinge limits, hinge joint name.
    pub axis: String,
    /// Plan time at which the limit is first exceeded, s.
    pub time_s: f64,
    /// Plan time of the worst excess (where `value` is taken), s.
    pub peak_time_s: f64,
    /// The plan segment (1-based index in the file; 0 when not known).
    pub segment: usize,
    /// The segment's type.
    pub segment_kind: &'static str,
    /// The worst offending value (in `unit`; NaN for [`LimitKind::Reach`]).
    pub value: f64,
    /// Allowed range (in `unit`).
    pub allowed: (f64, f64),
    /// Unit of `value` and `allowed` (SI).
    pub unit: &'static str,
    /// The tool pose at `time_s` (m, m, rad).
    pub pose: [f64; 3],
}

/// `value` in an SI `unit` scaled for a reader: the number (4 significant digits) and the
/// unit it is now in (µm for m, mm/s for m/s, mrad for rad, ms for s; others unchanged).
pub fn scaled(value: f64, unit: &str) -> (String, String) {
    let (scale, shown) = match unit {
        "m" => (1e6, "µm"),
        "m/s" => (1e3, "mm/s"),
        "rad" => (1e3, "mrad"),
        "s" => (1e3, "ms"),
        other => (1.0, other),
    };
    let v = value * scale;
    let number = if !v.is_finite() || v.abs() >= 1e7 || (v != 0.0 && v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        let digits = if v == 0.0 {
            0
        } else {
            (3 - v.abs().log10().floor() as i32).clamp(0, 6) as usize
        };
        format!("{v:.digits$}")
    };
    (number, shown.to_string())
}

/// `value` in an SI `unit`, scaled for a reader ([`scaled`]), with its unit.
pub fn engineering(value: f64, unit: &str) -> String {
    let (n, u) = scaled(value, unit);
    format!("{n} {u}")
}

impl std::fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} limit", self.limit)?;
        if !self.axis.is_empty() {
            write!(f, " of `{}`", self.axis)?;
        }
        let (word, peak) = if self.peak_time_s != self.time_s {
            (
                "from",
                format!(" at t = {}", engineering(self.peak_time_s, "s")),
            )
        } else {
            ("at", String::new())
        };
        write!(f, " exceeded {word} t = {}", engineering(self.time_s, "s"))?;
        if self.segment > 0 {
            write!(f, " (segment {}, {})", self.segment, self.segment_kind)?;
        }
        let [x, y, th] = self.pose;
        let pose = format!(
            "x = {}, y = {}, θz = {}",
            engineering(x, "m"),
            engineering(y, "m"),
            engineering(th, "rad")
        );
        if self.limit == LimitKind::Reach {
            return write!(
                f,
                ": the tool pose {pose} is out of reach (the leg's link cannot span the distance)"
            );
        }
        let (lo, hi) = self.allowed;
        let range = if lo == -hi {
            format!("±{}", engineering(hi, self.unit))
        } else {
            let ((lo, unit), (hi, _)) = (scaled(lo, self.unit), scaled(hi, self.unit));
            format!("[{lo}, {hi}] {unit}")
        };
        write!(
            f,
            ": {}{peak}, outside {range} (tool pose {pose})",
            engineering(self.value, self.unit)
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
    /// A component of the plan's start pose is not a finite number.
    #[error("plan start.{field} = {value} must be a finite number")]
    InvalidStart {
        /// The component (`x_m`, `y_m` or `theta_rad`).
        field: &'static str,
        /// Its value.
        value: f64,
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
    Infeasible(Box<Infeasibility>),
    /// The plan has no segments, or none that moves the tool.
    #[error("plan has no motion: {reason}")]
    NoMotion {
        /// What the plan holds instead.
        reason: String,
    },
    /// A segment is too short for the sample rate.
    #[error(
        "segment {segment} ({kind}): {what} lasts {} but must last at least {} at {rate_hz} Hz \
         ({reason})",
        engineering(*duration_s, "s"),
        engineering(*min_duration_s, "s")
    )]
    TooShort {
        /// 1-based index in the file.
        segment: usize,
        /// Segment type.
        kind: &'static str,
        /// "the segment" or "a move" (one timed piece of it).
        what: &'static str,
        /// Its duration, s.
        duration_s: f64,
        /// The shortest allowed at this rate, s.
        min_duration_s: f64,
        /// The sample rate, Hz.
        rate_hz: f64,
        /// Why that is the limit.
        reason: &'static str,
    },
    /// The plan is longer than the sampler can hold at this rate.
    #[error(
        "plan lasts {duration_s:.6e} s: at {rate_hz} Hz that is {samples:.3e} samples, more than \
         the {MAX_SAMPLES:.0e} allowed (at most {:.0} s at this rate); shorten its segments",
        MAX_SAMPLES as f64 / rate_hz
    )]
    TooLong {
        /// The plan's duration, s.
        duration_s: f64,
        /// Samples it would take.
        samples: f64,
        /// The sample rate, Hz.
        rate_hz: f64,
    },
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
    /// The instants a cross-check must cover ([`Extrema::notable_times_s`]), s.
    #[serde(skip)]
    pub notable_times_s: Vec<f64>,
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

/// A move (a timed piece that moves the tool) must span at least this many sample periods:
/// with fewer, the sampled reference steps over the move's velocity and acceleration peaks (a
/// quintic's acceleration has two lobes; four periods put at least one sample inside each), and
/// a loop closed at that rate cannot follow it.
pub const MIN_PERIODS_PER_MOVE: f64 = 4.0;
