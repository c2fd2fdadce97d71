//! The plan file: tool-space segments in TOML.

use serde::Deserialize;

/// A tool-space plan, as read from TOML.
///
/// ```toml
/// name = "50 um quintic"
/// start = { x_m = -25e-6 }
/// limits = { max_speed_m_per_s = 2e-3 }
///
/// [[segment]]
/// type = "quintic"
/// to = { x_m = 25e-6 }
/// duration_s = 0.1
/// ```
///
/// All poses are tool displacements from home: `x_m`, `y_m` (m) and `theta_rad` (rad); a missing
/// component of a target keeps its current value.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Free-text name.
    #[serde(default)]
    pub name: String,
    /// Start pose (default: home).
    #[serde(default)]
    pub start: PoseTarget,
    /// Plan-wide default limits; a segment's own limits override them field by field.
    #[serde(default)]
    pub limits: SegmentLimits,
    /// The segments, executed in order.
    #[serde(rename = "segment", default)]
    pub segments: Vec<Segment>,
}

/// A tool pose with optional components (m, m, rad).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseTarget {
    /// x, m.
    pub x_m: Option<f64>,
    /// y, m.
    pub y_m: Option<f64>,
    /// θz, rad.
    pub theta_rad: Option<f64>,
}

/// A point in the plane (m).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
}

/// Tool-space limits used to time a segment. Every field is optional.
///
/// Defaults when neither the segment nor the plan sets a field: see [`SegmentLimits::DEFAULT`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentLimits {
    /// Largest tool speed in the plane, m/s.
    pub max_speed_m_per_s: Option<f64>,
    /// Largest tool acceleration in the plane, m/s².
    pub max_accel_m_per_s2: Option<f64>,
    /// Largest tool angular speed, rad/s.
    pub max_angular_speed_rad_per_s: Option<f64>,
    /// Largest tool angular acceleration, rad/s².
    pub max_angular_accel_rad_per_s2: Option<f64>,
}

impl SegmentLimits {
    /// Defaults: 2 mm/s, 2 m/s², 0.1 rad/s, 100 rad/s² (about 1.5 mm/s and 1.5 m/s² at the
    /// 15 mm hinge radius of the shipped stage: well inside its 33 mm/s axis velocity limit).
    pub const DEFAULT: SegmentLimits = SegmentLimits {
        max_speed_m_per_s: Some(2e-3),
        max_accel_m_per_s2: Some(2.0),
        max_angular_speed_rad_per_s: Some(0.1),
        max_angular_accel_rad_per_s2: Some(100.0),
    };

    /// Field-by-field: `self` where set, else `fallback`.
    pub fn or(&self, fallback: &SegmentLimits) -> SegmentLimits {
        SegmentLimits {
            max_speed_m_per_s: self.max_speed_m_per_s.or(fallback.max_speed_m_per_s),
            max_accel_m_per_s2: self.max_accel_m_per_s2.or(fallback.max_accel_m_per_s2),
            max_angular_speed_rad_per_s: self
                .max_angular_speed_rad_per_s
                .or(fallback.max_angular_speed_rad_per_s),
            max_angular_accel_rad_per_s2: self
                .max_angular_accel_rad_per_s2
                .or(fallback.max_angular_accel_rad_per_s2),
        }
    }
}

/// One tool-space segment.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Segment {
    /// Point-to-point move with a quintic (minimum-jerk) timing law, zero velocity and
    /// acceleration at both ends, as in the seed paper's Fig. 3.
    Quintic(Quintic),
    /// Straight line, rest to rest, trapezoidal speed profile.
    Line(Line),
    /// Circular arc about a centre, rest to rest, trapezoidal profile in the swept angle.
    Arc(Arc),
    /// Full circle(s) about a centre, optionally with a sinusoidal rotation of the tool.
    Circle(Circle),
    /// Serpentine raster scan starting at the current point.
    Raster(Raster),
    /// Archimedean spiral about a centre.
    Spiral(Spiral),
    /// Hold the current pose.
    Dwell(Dwell),
}

/// See [`Segment::Quintic`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quintic {
    /// Target pose.
    pub to: PoseTarget,
    /// Duration, s; if absent, the shortest duration within the segment's tool-space limits.
    /// A given duration overrides those limits; the axis limits are checked either way.
    pub duration_s: Option<f64>,
    /// Limits for this segment.
    #[serde(default)]
    pub limits: SegmentLimits,
}

/// See [`Segment::Line`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    /// Target pose.
    pub to: PoseTarget,
    /// Limits for this segment.
    #[serde(default)]
    pub limits: SegmentLimits,
}

/// See [`Segment::Arc`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arc {
    /// Centre, m.
    pub center: Point,
    /// Swept angle, rad; positive is counter-clockwise.
    pub sweep_rad: f64,
    /// Tool rotation at the end of the arc, rad (linear in the swept angle); default: unchanged.
    pub theta_to_rad: Option<f64>,
    /// Limits for this segment.
    #[serde(default)]
    pub limits: SegmentLimits,
}

/// See [`Segment::Circle`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Circle {
    /// Centre, m. The circle passes through the current point.
    pub center: Point,
    /// Number of turns; negative is clockwise. Default 1.
    #[serde(default = "one")]
    pub turns: f64,
    /// Tool rotation `θ = θ₀ + A·sin(φ)` along the swept angle φ, amplitude A in rad. Default 0.
    #[serde(default)]
    pub rotation_amplitude_rad: f64,
    /// Limits for this segment.
    #[serde(default)]
    pub limits: SegmentLimits,
}

fn one() -> f64 {
    1.0
}

/// See [`Segment::Raster`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Raster {
    /// Length of each scan line along +x (then −x, alternating), m.
    pub width_m: f64,
    /// Total step-over along +y, m.
    pub height_m: f64,
    /// Number of scan lines (≥ 2).
    pub lines: usize,
    /// Limits for the scan lines and the step-overs.
    #[serde(default)]
    pub limits: SegmentLimits,
}

/// See [`Segment::Spiral`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spiral {
    /// Centre, m.
    pub center: Point,
    /// Number of turns (> 0); negative is clockwise.
    pub turns: f64,
    /// Radius at the end, m; the start radius is the current distance from the centre.
    pub end_radius_m: f64,
    /// Polar angle of the start point if it is on the centre, rad. Default 0.
    #[serde(default)]
    pub start_angle_rad: f64,
    /// Limits for this segment.
    #[serde(default)]
    pub limits: SegmentLimits,
}

/// See [`Segment::Dwell`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dwell {
    /// Hold time, s.
    pub duration_s: f64,
}

impl Segment {
    /// The segment's type, as written in the file (`type = "…"`).
    pub fn kind(&self) -> &'static str {
        match self {
            Segment::Quintic(_) => "quintic",
            Segment::Line(_) => "line",
            Segment::Arc(_) => "arc",
            Segment::Circle(_) => "circle",
            Segment::Raster(_) => "raster",
            Segment::Spiral(_) => "spiral",
            Segment::Dwell(_) => "dwell",
        }
    }
}

impl Plan {
    /// Parses a plan from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, super::PlanError> {
        toml::from_str(text).map_err(|e| super::PlanError::Parse(e.to_string()))
    }

    /// Reads and parses a plan file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, super::PlanError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| super::PlanError::Parse(format!("cannot read {}: {e}", path.display())))?;
        Self::from_toml_str(&text).map_err(|e| match e {
            super::PlanError::Parse(m) => {
                super::PlanError::Parse(format!("{}: {m}", path.display()))
            }
            other => other,
        })
    }

    /// The same plan with every geometric quantity (positions, radii, lengths, rotations) scaled by
    /// `factor`, and its timing limits left alone.
    pub fn scaled(&self, factor: f64) -> Plan {
        let sp = |p: &PoseTarget| PoseTarget {
            x_m: p.x_m.map(|v| v * factor),
            y_m: p.y_m.map(|v| v * factor),
            theta_rad: p.theta_rad.map(|v| v * factor),
        };
        let spt = |p: &Point| Point {
            x_m: p.x_m * factor,
            y_m: p.y_m * factor,
        };
        let segments = self
            .segments
            .iter()
            .map(|s| match s {
                Segment::Quintic(q) => Segment::Quintic(Quintic {
                    to: sp(&q.to),
                    ..q.clone()
                }),
                Segment::Line(l) => Segment::Line(Line {
                    to: sp(&l.to),
                    ..l.clone()
                }),
                Segment::Arc(a) => Segment::Arc(Arc {
                    center: spt(&a.center),
                    theta_to_rad: a.theta_to_rad.map(|v| v * factor),
                    ..a.clone()
                }),
                Segment::Circle(c) => Segment::Circle(Circle {
                    center: spt(&c.center),
                    rotation_amplitude_rad: c.rotation_amplitude_rad * factor,
                    ..c.clone()
                }),
                Segment::Raster(r) => Segment::Raster(Raster {
                    width_m: r.width_m * factor,
                    height_m: r.height_m * factor,
                    ..r.clone()
                }),
                Segment::Spiral(s) => Segment::Spiral(Spiral {
                    center: spt(&s.center),
                    end_radius_m: s.end_radius_m * factor,
                    ..s.clone()
                }),
                Segment::Dwell(d) => Segment::Dwell(d.clone()),
            })
            .collect();
        Plan {
            name: self.name.clone(),
            start: sp(&self.start),
            limits: self.limits,
            segments,
        }
    }
}
