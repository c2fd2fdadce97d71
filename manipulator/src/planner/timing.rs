//! Path geometries, timing laws, and the expansion of plan segments into timed pieces.

use super::PlanError;
use super::plan::{
    Arc, Circle, Dwell, Line, Point, PoseTarget, Quintic, Raster, Segment, SegmentLimits, Spiral,
};
use crate::kinematics::ToolVector;
use std::f64::consts::TAU;

/// A geometric path `G(s)`, `s ∈ [0, length]`.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Geometry {
    /// Straight interpolation between two poses, `s ∈ [0, 1]`.
    Line { from: ToolVector, to: ToolVector },
    /// Polar path about `c`: radius `r0 + dr·s`, angle `phi0 + s` (s = swept angle, signed via
    /// `dir`), rotation `th0 + dth·s/len + amp·sin(s)`. Covers arcs, circles and spirals.
    Polar {
        cx: f64,
        cy: f64,
        r0: f64,
        dr: f64,
        phi0: f64,
        dir: f64,
        len: f64,
        th0: f64,
        dth: f64,
        amp: f64,
    },
    /// Constant pose for `s ∈ [0, 1]`.
    Hold { pose: ToolVector },
}

impl Geometry {
    pub(super) fn length(&self) -> f64 {
        match self {
            Geometry::Line { .. } | Geometry::Hold { .. } => 1.0,
            Geometry::Polar { len, .. } => *len,
        }
    }

    /// `(G(s), G′(s), G″(s))`.
    pub(super) fn eval(&self, s: f64) -> (ToolVector, ToolVector, ToolVector) {
        match *self {
            Geometry::Line { from, to } => (from + (to - from) * s, to - from, ToolVector::zeros()),
            Geometry::Hold { pose } => (pose, ToolVector::zeros(), ToolVector::zeros()),
            Geometry::Polar {
                cx,
                cy,
                r0,
                dr,
                phi0,
                dir,
                len,
                th0,
                dth,
                amp,
            } => {
                let r = r0 + dr * s;
                let (sn, cs) = (phi0 + dir * s).sin_cos();
                // d/ds of (r cos φ, r sin φ) with φ' = dir, r' = dr.
                let p = (cx + r * cs, cy + r * sn);
                let d1 = (dr * cs - r * dir * sn, dr * sn + r * dir * cs);
                let d2 = (-2.0 * dr * dir * sn - r * cs, 2.0 * dr * dir * cs - r * sn);
                let (asn, acs) = s.sin_cos();
                let th = th0 + dth * s / len + amp * asn;
                let th1 = dth / len + amp * acs;
                let th2 = -amp * asn;
                (
                    ToolVector::new(p.0, p.1, th),
                    ToolVector::new(d1.0, d1.1, th1),
                    ToolVector::new(d2.0, d2.1, th2),
                )
            }
        }
    }

    /// `(g₁, g₂, h₁, h₂)`: max |G′| and |G″| of the translation, and of the rotation, sampled
    /// densely along the path (exact for lines and arcs, 1e-6-accurate for spirals).
    fn bounds(&self) -> (f64, f64, f64, f64) {
        let n = 2048;
        let len = self.length();
        let mut b = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for i in 0..=n {
            let (_, d1, d2) = self.eval(len * i as f64 / n as f64);
            b.0 = b.0.max(d1.xy().norm());
            b.1 = b.1.max(d2.xy().norm());
            b.2 = b.2.max(d1.z.abs());
            b.3 = b.3.max(d2.z.abs());
        }
        b
    }
}

/// A timing law `s(t)` for `t ∈ [0, T]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum TimeLaw {
    /// `s = S·(10τ³ − 15τ⁴ + 6τ⁵)`, `τ = t/T`.
    Quintic { len: f64, t_total: f64 },
    /// Rest-to-rest trapezoidal speed: accelerate at `a` to `v`, cruise, decelerate at `a`.
    Trapezoid {
        len: f64,
        v: f64,
        a: f64,
        t_acc: f64,
        t_total: f64,
    },
    /// Stand still for `t_total`.
    Still { t_total: f64 },
}

impl TimeLaw {
    pub(super) fn duration_s(&self) -> f64 {
        match *self {
            TimeLaw::Quintic { t_total, .. }
            | TimeLaw::Trapezoid { t_total, .. }
            | TimeLaw::Still { t_total } => t_total,
        }
    }

    /// Shortest quintic within `ṡ ≤ v`, `s̈ ≤ a`.
    fn quintic(len: f64, v: f64, a: f64) -> Self {
        let t_total = (1.875 * len / v).max((5.773_502_691_896_258 * len / a).sqrt());
        TimeLaw::Quintic { len, t_total }
    }

    /// Shortest trapezoid within `ṡ ≤ v`, `s̈ ≤ a` (triangular if the path is short).
    fn trapezoid(len: f64, v: f64, a: f64) -> Self {
        let v = v.min((len * a).sqrt());
        let t_acc = v / a;
        let t_total = 2.0 * t_acc + (len - v * t_acc) / v;
        TimeLaw::Trapezoid {
            len,
            v,
            a,
            t_acc,
            t_total,
        }
    }

    /// `(s, ṡ, s̈)` at time `t` (clamped to `[0, T]`).
    pub(super) fn eval(&self, t: f64) -> (f64, f64, f64) {
        match *self {
            TimeLaw::Quintic { len, t_total } => {
                let tau = (t / t_total).clamp(0.0, 1.0);
                let (t2, t3) = (tau * tau, tau * tau * tau);
                let s = len * t3 * (10.0 - 15.0 * tau + 6.0 * t2);
                let sd = len * 30.0 * t2 * (1.0 - 2.0 * tau + t2) / t_total;
                let sdd = len * 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (t_total * t_total);
                (s, sd, sdd)
            }
            TimeLaw::Trapezoid {
                len,
                v,
                a,
                t_acc,
                t_total,
            } => {
                let t = t.clamp(0.0, t_total);
                if t < t_acc {
                    (0.5 * a * t * t, a * t, a)
                } else if t <= t_total - t_acc {
                    (0.5 * a * t_acc * t_acc + v * (t - t_acc), v, 0.0)
                } else if t < t_total {
                    let r = t_total - t;
                    (len - 0.5 * a * r * r, a * r, -a)
                } else {
                    (len, 0.0, 0.0)
                }
            }
            TimeLaw::Still { .. } => (0.0, 0.0, 0.0),
        }
    }
}

/// A timed piece of the plan.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Piece {
    /// Plan time of the piece's start, s.
    pub t0: f64,
    pub geometry: Geometry,
    pub law: TimeLaw,
    /// The plan segment the piece belongs to (1-based index in the file) and its type.
    pub segment: usize,
    pub kind: &'static str,
}

impl Piece {
    /// The smooth phases of the piece in plan time, s: between them the timing law's
    /// acceleration steps (a trapezoid's `t_acc` and `T − t_acc`).
    pub(super) fn phases(&self) -> Vec<(f64, f64)> {
        let t0 = self.t0;
        match self.law {
            TimeLaw::Trapezoid { t_acc, t_total, .. } => {
                let cruise_end = t_total - t_acc;
                let mut cuts = vec![0.0, t_acc];
                if cruise_end > t_acc {
                    cuts.push(cruise_end);
                }
                cuts.push(t_total);
                cuts.windows(2).map(|w| (t0 + w[0], t0 + w[1])).collect()
            }
            _ => vec![(t0, t0 + self.law.duration_s())],
        }
    }

    /// Angle swept by a polar path, rad (0 for lines and holds).
    pub(super) fn swept_rad(&self) -> f64 {
        match self.geometry {
            Geometry::Polar { len, .. } => len,
            _ => 0.0,
        }
    }

    /// Whether the piece moves the tool: a hold, or a path of zero length, does not.
    pub(super) fn moves(&self) -> bool {
        match self.geometry {
            Geometry::Hold { .. } => false,
            Geometry::Line { from, to } => from != to,
            Geometry::Polar {
                r0, dr, dth, amp, ..
            } => r0 != 0.0 || dr != 0.0 || dth != 0.0 || amp != 0.0,
        }
    }

    /// Tool pose, velocity and acceleration at plan time `t`.
    pub(super) fn eval(&self, t: f64) -> (ToolVector, ToolVector, ToolVector) {
        let (s, sd, sdd) = self.law.eval(t - self.t0);
        let (g, g1, g2) = self.geometry.eval(s);
        (g, g1 * sd, g2 * (sd * sd) + g1 * sdd)
    }
}

fn div(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::INFINITY }
}

/// Fills in a segment's limits and checks they are positive.
fn limits(
    own: &SegmentLimits,
    defaults: &SegmentLimits,
    seg: usize,
    kind: &'static str,
) -> Result<[f64; 4], PlanError> {
    let l = own.or(defaults);
    let vals = [
        ("max_speed_m_per_s", l.max_speed_m_per_s),
        ("max_accel_m_per_s2", l.max_accel_m_per_s2),
        ("max_angular_speed_rad_per_s", l.max_angular_speed_rad_per_s),
        (
            "max_angular_accel_rad_per_s2",
            l.max_angular_accel_rad_per_s2,
        ),
    ];
    let mut out = [0.0; 4];
    for (o, (name, v)) in out.iter_mut().zip(vals) {
        match v {
            Some(v) if v.is_finite() && v > 0.0 => *o = v,
            _ => {
                return Err(PlanError::InvalidSegment {
                    segment: seg,
                    kind,
                    reason: format!("limit {name} must be a positive number"),
                });
            }
        }
    }
    Ok(out)
}

/// `(ṡ_max, s̈_max)` from (P1)–(P2).
fn path_rate_limits(g: &Geometry, lim: &[f64; 4]) -> (f64, f64) {
    let (g1, g2, h1, h2) = g.bounds();
    let [v, a, w, al] = *lim;
    let sd = div(v, g1)
        .min(div(a, 2.0 * g2).sqrt())
        .min(div(w, h1))
        .min(div(al, 2.0 * h2).sqrt());
    let sdd = div(a, 2.0 * g1).min(div(al, 2.0 * h1));
    (sd, sdd)
}

/// The components of a segment's target, named as in the file.
fn target_fields(to: &ToolVector) -> [(&'static str, f64); 3] {
    [("to.x_m", to.x), ("to.y_m", to.y), ("to.theta_rad", to.z)]
}

fn finite(seg: usize, kind: &'static str, vals: &[(&str, f64)]) -> Result<(), PlanError> {
    for (name, v) in vals {
        if !v.is_finite() {
            return Err(PlanError::InvalidSegment {
                segment: seg,
                kind,
                reason: format!("{name} = {v} must be a finite number"),
            });
        }
    }
    Ok(())
}

fn target(pose: &ToolVector, to: &PoseTarget) -> ToolVector {
    ToolVector::new(
        to.x_m.unwrap_or(pose.x),
        to.y_m.unwrap_or(pose.y),
        to.theta_rad.unwrap_or(pose.z),
    )
}

fn timed(g: Geometry, lim: &[f64; 4], quintic: bool) -> Option<(Geometry, TimeLaw)> {
    let (sd, sdd) = path_rate_limits(&g, lim);
    if !(sd.is_finite() && sdd.is_finite()) {
        // Zero-length path: nothing to do.
        return None;
    }
    let len = g.length();
    let law = if quintic {
        TimeLaw::quintic(len, sd, sdd)
    } else {
        TimeLaw::trapezoid(len, sd, sdd)
    };
    Some((g, law))
}

/// The timed pieces of one plan segment.
type Pieces = Vec<(Geometry, TimeLaw)>;

/// Expands one plan segment, starting at `pose`, into timed pieces.
pub(super) fn pieces_for(
    seg: &Segment,
    index: usize,
    pose: &ToolVector,
    defaults: &SegmentLimits,
) -> Result<Pieces, PlanError> {
    let start = SegmentStart {
        index,
        pose,
        defaults,
    };
    match seg {
        Segment::Quintic(q) => start.quintic(q),
        Segment::Line(l) => start.line(l),
        Segment::Arc(a) => start.arc(a),
        Segment::Circle(c) => start.circle(c),
        Segment::Spiral(s) => start.spiral(s),
        Segment::Raster(r) => start.raster(r),
        Segment::Dwell(d) => start.dwell(d),
    }
}

/// Where a segment starts and what it falls back on: each method checks one segment type's
/// fields and expands it into timed pieces from here.
struct SegmentStart<'a> {
    /// The segment's 1-based index in the plan file.
    index: usize,
    /// The tool pose at the segment's start (m, m, rad).
    pose: &'a ToolVector,
    /// The plan's limits, for those the segment does not set.
    defaults: &'a SegmentLimits,
}

impl SegmentStart<'_> {
    fn invalid(&self, kind: &'static str, reason: String) -> PlanError {
        PlanError::InvalidSegment {
            segment: self.index,
            kind,
            reason,
        }
    }

    fn limits(&self, own: &SegmentLimits, kind: &'static str) -> Result<[f64; 4], PlanError> {
        limits(own, self.defaults, self.index, kind)
    }

    fn finite(&self, kind: &'static str, vals: &[(&str, f64)]) -> Result<(), PlanError> {
        finite(self.index, kind, vals)
    }

    /// The polar path about `center` from the current point, sweeping `sweep_rad` (signed)
    /// while the radius goes to `end_radius_m` (kept when `None`) and the tool turns to
    /// `theta_to_rad` plus `amplitude_rad · sin(swept angle)`. `start_angle_rad` is the
    /// path's first angle when the current point is the centre.
    fn polar(
        &self,
        center: &Point,
        sweep_rad: f64,
        end_radius_m: Option<f64>,
        theta_to_rad: f64,
        amplitude_rad: f64,
        start_angle_rad: f64,
    ) -> Geometry {
        let pose = self.pose;
        let (cx, cy) = (center.x_m, center.y_m);
        let (dx, dy) = (pose.x - cx, pose.y - cy);
        let r0 = dx.hypot(dy);
        let phi0 = if r0 > 0.0 {
            dy.atan2(dx)
        } else {
            start_angle_rad
        };
        let len = sweep_rad.abs();
        Geometry::Polar {
            cx,
            cy,
            r0,
            dr: end_radius_m.map_or(0.0, |r1| (r1 - r0) / len),
            phi0,
            dir: sweep_rad.signum(),
            len,
            th0: pose.z,
            dth: theta_to_rad - pose.z,
            amp: amplitude_rad,
        }
    }

    /// `g`, refused when the current point is its centre (an arc or circle of radius 0).
    fn off_centre(&self, kind: &'static str, g: Geometry) -> Result<Geometry, PlanError> {
        if let Geometry::Polar { r0, .. } = g
            && r0 == 0.0
        {
            return Err(self.invalid(kind, "the current point is the centre".into()));
        }
        Ok(g)
    }

    fn quintic(&self, q: &Quintic) -> Result<Pieces, PlanError> {
        let kind = "quintic";
        let lim = self.limits(&q.limits, kind)?;
        let to = target(self.pose, &q.to);
        self.finite(kind, &target_fields(&to))?;
        let g = Geometry::Line {
            from: *self.pose,
            to,
        };
        match q.duration_s {
            Some(d) if d.is_finite() && d > 0.0 => Ok(vec![(
                g,
                TimeLaw::Quintic {
                    len: 1.0,
                    t_total: d,
                },
            )]),
            Some(d) => Err(self.invalid(kind, format!("duration_s = {d} must be > 0"))),
            None => Ok(timed(g, &lim, true).into_iter().collect()),
        }
    }

    fn line(&self, l: &Line) -> Result<Pieces, PlanError> {
        let kind = "line";
        let lim = self.limits(&l.limits, kind)?;
        let to = target(self.pose, &l.to);
        self.finite(kind, &target_fields(&to))?;
        let g = Geometry::Line {
            from: *self.pose,
            to,
        };
        Ok(timed(g, &lim, false).into_iter().collect())
    }

    fn arc(&self, a: &Arc) -> Result<Pieces, PlanError> {
        let kind = "arc";
        let lim = self.limits(&a.limits, kind)?;
        self.finite(
            kind,
            &[
                ("center.x_m", a.center.x_m),
                ("center.y_m", a.center.y_m),
                ("sweep_rad", a.sweep_rad),
                ("theta_to_rad", a.theta_to_rad.unwrap_or(0.0)),
            ],
        )?;
        if a.sweep_rad == 0.0 {
            return Err(self.invalid(kind, "sweep_rad must not be 0".into()));
        }
        let theta_to = a.theta_to_rad.unwrap_or(self.pose.z);
        let g = self.polar(&a.center, a.sweep_rad, None, theta_to, 0.0, 0.0);
        let g = self.off_centre(kind, g)?;
        Ok(timed(g, &lim, false).into_iter().collect())
    }

    fn circle(&self, c: &Circle) -> Result<Pieces, PlanError> {
        let kind = "circle";
        let lim = self.limits(&c.limits, kind)?;
        self.finite(
            kind,
            &[
                ("center.x_m", c.center.x_m),
                ("center.y_m", c.center.y_m),
                ("turns", c.turns),
                ("rotation_amplitude_rad", c.rotation_amplitude_rad),
            ],
        )?;
        if c.turns == 0.0 {
            return Err(self.invalid(kind, "turns must not be 0".into()));
        }
        let g = self.polar(
            &c.center,
            c.turns * TAU,
            None,
            self.pose.z,
            c.rotation_amplitude_rad,
            0.0,
        );
        let g = self.off_centre(kind, g)?;
        Ok(timed(g, &lim, false).into_iter().collect())
    }

    fn spiral(&self, s: &Spiral) -> Result<Pieces, PlanError> {
        let kind = "spiral";
        let lim = self.limits(&s.limits, kind)?;
        self.finite(
            kind,
            &[
                ("center.x_m", s.center.x_m),
                ("center.y_m", s.center.y_m),
                ("turns", s.turns),
                ("end_radius_m", s.end_radius_m),
                ("start_angle_rad", s.start_angle_rad),
            ],
        )?;
        if s.turns == 0.0 || s.end_radius_m < 0.0 {
            return Err(self.invalid(
                kind,
                "turns must not be 0 and end_radius_m must be >= 0".into(),
            ));
        }
        let g = self.polar(
            &s.center,
            s.turns * TAU,
            Some(s.end_radius_m),
            self.pose.z,
            0.0,
            s.start_angle_rad,
        );
        Ok(timed(g, &lim, false).into_iter().collect())
    }

    /// A serpentine: `lines` strokes of `width_m` along x, alternating in direction, each but
    /// the last followed by a step along y; `height_m` in all.
    fn raster(&self, r: &Raster) -> Result<Pieces, PlanError> {
        let kind = "raster";
        let lim = self.limits(&r.limits, kind)?;
        self.finite(kind, &[("width_m", r.width_m), ("height_m", r.height_m)])?;
        if r.lines < 2 || r.width_m <= 0.0 || r.height_m <= 0.0 {
            return Err(self.invalid(
                kind,
                "needs lines >= 2 and positive width_m and height_m".into(),
            ));
        }
        let step = r.height_m / (r.lines - 1) as f64;
        let mut out = Vec::new();
        let mut p = *self.pose;
        for i in 0..r.lines {
            let dir = if i % 2 == 0 { 1.0 } else { -1.0 };
            let to = p + ToolVector::new(dir * r.width_m, 0.0, 0.0);
            out.extend(timed(Geometry::Line { from: p, to }, &lim, false));
            p = to;
            if i + 1 < r.lines {
                let to = p + ToolVector::new(0.0, step, 0.0);
                out.extend(timed(Geometry::Line { from: p, to }, &lim, false));
                p = to;
            }
        }
        Ok(out)
    }

    fn dwell(&self, d: &Dwell) -> Result<Pieces, PlanError> {
        if !(d.duration_s.is_finite() && d.duration_s > 0.0) {
            return Err(self.invalid("dwell", "duration_s must be > 0".into()));
        }
        Ok(vec![(
            Geometry::Hold { pose: *self.pose },
            TimeLaw::Still {
                t_total: d.duration_s,
            },
        )])
    }
}
