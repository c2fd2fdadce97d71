//! Streaming access to a plan's tool trajectory: the plan's timed pieces (O(segments) memory),
//! evaluated at any sample on demand.

use super::plan::{Plan, SegmentLimits};
use super::timing::{self, Piece};
use super::{MAX_SAMPLES, PlanError};
use crate::kinematics::ToolVector;

/// One sample of a tool trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolSample {
    /// Plan time, s (`k / rate_hz`).
    pub t: f64,
    /// Pose (m, m, rad), displacement from home.
    pub pose: ToolVector,
    /// Velocity (m/s, m/s, rad/s).
    pub vel: ToolVector,
    /// Acceleration (m/s², m/s², rad/s²).
    pub acc: ToolVector,
}

/// A plan's tool trajectory at a fixed rate, evaluated sample by sample from the plan's timed
/// pieces instead of being stored: memory is O(segments), independent of the duration.
///
/// Sample `k` is at `t = k / rate_hz`; the last sample is the first at or after the plan's end,
/// so the trajectory ends exactly at the plan's end pose. [`PlanSampler::sample`] and
/// [`PlanSampler::iter`] give bit-identical values.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSampler {
    /// Timed pieces, sorted by their start time `t0`.
    pieces: Vec<Piece>,
    /// Pose before the first piece (the plan's start), m, m, rad.
    start: ToolVector,
    rate_hz: f64,
    len: usize,
}

/// The plan's start pose (m, m, rad); unset fields are home.
fn start_pose(plan: &Plan) -> ToolVector {
    ToolVector::new(
        plan.start.x_m.unwrap_or(0.0),
        plan.start.y_m.unwrap_or(0.0),
        plan.start.theta_rad.unwrap_or(0.0),
    )
}

/// Turns a plan into timed pieces, starting from the plan's start pose; also returns the
/// plan's duration, s.
fn compile(plan: &Plan) -> Result<(Vec<Piece>, f64), PlanError> {
    let mut pose = start_pose(plan);
    for (field, value) in [("x_m", pose.x), ("y_m", pose.y), ("theta_rad", pose.z)] {
        if !value.is_finite() {
            return Err(PlanError::InvalidStart { field, value });
        }
    }
    let defaults = plan.limits.or(&SegmentLimits::DEFAULT);
    let mut pieces = Vec::new();
    let mut t0 = 0.0;
    for (i, seg) in plan.segments.iter().enumerate() {
        let new = timing::pieces_for(seg, i + 1, &pose, &defaults)?;
        for (geometry, law) in new {
            let duration = law.duration_s();
            let (end, _, _) = geometry.eval(geometry.length());
            pieces.push(Piece {
                t0,
                geometry,
                law,
                segment: i + 1,
                kind: seg.kind(),
            });
            t0 += duration;
            pose = end;
        }
    }
    Ok((pieces, t0))
}

impl PlanSampler {
    /// Compiles `plan` for sampling at `rate_hz` (no feasibility check).
    pub fn new(plan: &Plan, rate_hz: f64) -> Result<Self, PlanError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(PlanError::InvalidRate {
                rate_hz,
                reason: "must be a positive number".into(),
            });
        }
        let (pieces, duration) = compile(plan)?;
        if plan.segments.is_empty() {
            return Err(PlanError::NoMotion {
                reason: "it has no `[[segment]]`".into(),
            });
        }
        if !pieces.iter().any(Piece::moves) {
            return Err(PlanError::NoMotion {
                reason: format!(
                    "its {} segment(s) only hold the pose (dwells or moves of zero length)",
                    plan.segments.len()
                ),
            });
        }
        // The last sample is the first at or after the end, so the plan ends at its end pose.
        let samples = (duration * rate_hz - 1e-9).ceil().max(0.0) + 1.0;
        if samples > MAX_SAMPLES as f64 || samples.is_nan() {
            return Err(PlanError::TooLong {
                duration_s: duration,
                samples,
                rate_hz,
            });
        }
        let len = samples as usize;
        Ok(Self {
            pieces,
            start: start_pose(plan),
            rate_hz,
            len,
        })
    }

    /// Number of samples (at least 1).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always `false`: a plan has at least its start sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sample rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Plan time of sample `k`, s.
    pub fn time_s(&self, k: usize) -> f64 {
        k as f64 / self.rate_hz
    }

    /// Time of the last sample, s: the plan's duration rounded up to a whole sample period.
    pub fn duration_s(&self) -> f64 {
        self.time_s(self.len - 1)
    }

    /// Sample `k`, found by binary search over the pieces (O(log segments)). Meant for
    /// `k < len()`; beyond, the timing laws hold the end pose.
    pub fn sample(&self, k: usize) -> ToolSample {
        let t = self.time_s(k);
        let piece = self.pieces.partition_point(|p| p.t0 <= t).saturating_sub(1);
        self.eval(piece, t)
    }

    /// The plan's timed pieces, in time order.
    pub(super) fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Every sample in order, with a forward cursor over the pieces (O(1) per sample).
    pub fn iter(&self) -> Samples<'_> {
        Samples {
            sampler: self,
            k: 0,
            piece: 0,
        }
    }

    /// The trajectory at `t` on piece `piece` (the start pose at rest without pieces).
    fn eval(&self, piece: usize, t: f64) -> ToolSample {
        let (pose, vel, acc) = match self.pieces.get(piece) {
            Some(p) => p.eval(t),
            None => (self.start, ToolVector::zeros(), ToolVector::zeros()),
        };
        ToolSample { t, pose, vel, acc }
    }
}

/// Iterator over a [`PlanSampler`]'s samples, in order.
#[derive(Debug, Clone)]
pub struct Samples<'a> {
    sampler: &'a PlanSampler,
    k: usize,
    piece: usize,
}

impl Iterator for Samples<'_> {
    type Item = ToolSample;

    fn next(&mut self) -> Option<ToolSample> {
        if self.k >= self.sampler.len {
            return None;
        }
        let t = self.sampler.time_s(self.k);
        let pieces = &self.sampler.pieces;
        while self.piece + 1 < pieces.len() && t >= pieces[self.piece + 1].t0 {
            self.piece += 1;
        }
        self.k += 1;
        Some(self.sampler.eval(self.piece, t))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.sampler.len - self.k;
        (left, Some(left))
    }
}

impl ExactSizeIterator for Samples<'_> {}
