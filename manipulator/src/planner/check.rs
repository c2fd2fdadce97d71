//! The per-sample feasibility checks (module docs of [`super`]), written once and driven over
//! streamed samples ([`check_samples`], [`check_motion`]) or stored ones ([`map_and_check`],
//! [`plan_motion`]).

use super::extrema::{Extrema, check_continuous};
use super::sampler::{PlanSampler, ToolSample};
use super::{
    AxisTrajectory, Infeasibility, LimitKind, MIN_PERIODS_PER_MOVE, Plan, PlanError, PlanStats,
    PlannedMotion, ToolTrajectory,
};
use crate::kinematics::{AxisState, KinematicsError, PlanarKinematics};
use crate::stage::{PlanarLeg, PlanarStage};

/// Conditioning is evaluated every this many samples (and at the last one).
const CONDITIONING_EVERY: usize = 64;

/// A plan that passed every check: its sampler and figures. Memory is O(segments).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedPlan {
    /// The tool trajectory, sampled on demand.
    pub sampler: PlanSampler,
    /// Summary figures.
    pub stats: PlanStats,
}

/// A limit violated at sample `s`: the value, the allowed range, their unit.
fn at_sample(
    s: &ToolSample,
    limit: LimitKind,
    axis: String,
    value: f64,
    allowed: (f64, f64),
    unit: &'static str,
) -> Box<Infeasibility> {
    Box::new(Infeasibility {
        limit,
        axis,
        time_s: s.t,
        peak_time_s: s.t,
        segment: 0,
        segment_kind: "",
        value,
        allowed,
        unit,
        pose: [s.pose.x, s.pose.y, s.pose.z],
    })
}

fn kin_err(e: KinematicsError, s: &ToolSample, axes: &[&str; 3]) -> Box<Infeasibility> {
    let at = |limit, axis, value, allowed, unit| at_sample(s, limit, axis, value, allowed, unit);
    match e {
        KinematicsError::OutOfLimit {
            joint,
            position,
            min,
            max,
        } => {
            let hinge = !axes.contains(&joint.as_str());
            let (limit, unit) = if hinge {
                (LimitKind::Workspace, "rad")
            } else {
                (LimitKind::Stroke, "m")
            };
            at(limit, joint, position, (min, max), unit)
        }
        KinematicsError::Unreachable { joint, .. } => {
            at(LimitKind::Reach, joint, f64::NAN, (f64::NAN, f64::NAN), "")
        }
        other => at(
            LimitKind::Workspace,
            other.to_string(),
            f64::NAN,
            (f64::NAN, f64::NAN),
            "",
        ),
    }
}

/// The sample rate's own conditions on a plan: every segment lasts at least one sample period,
/// and every move (a timed piece that moves the tool) at least [`MIN_PERIODS_PER_MOVE`]
/// periods. The first segment that fails is refused with its index, duration and the limit.
pub fn check_rate(sampler: &PlanSampler) -> Result<(), PlanError> {
    let period = 1.0 / sampler.rate_hz();
    let rate_hz = sampler.rate_hz();
    let pieces = sampler.pieces();
    let mut i = 0;
    while i < pieces.len() {
        let (segment, kind) = (pieces[i].segment, pieces[i].kind);
        let end = pieces[i..]
            .iter()
            .position(|p| p.segment != segment)
            .map_or(pieces.len(), |n| i + n);
        let whole: f64 = pieces[i..end].iter().map(|p| p.law.duration_s()).sum();
        // A relative slack of 1e-9 keeps exact multiples of the period (0.4 ms at 10 kHz) in.
        if whole < period * (1.0 - 1e-9) {
            return Err(PlanError::TooShort {
                segment,
                kind,
                what: "the segment",
                duration_s: whole,
                min_duration_s: period,
                rate_hz,
                reason: "one sample period",
            });
        }
        let min_move = MIN_PERIODS_PER_MOVE * period;
        if let Some(p) = pieces[i..end]
            .iter()
            .find(|p| p.moves() && p.law.duration_s() < min_move * (1.0 - 1e-9))
        {
            return Err(PlanError::TooShort {
                segment,
                kind,
                what: if end - i > 1 {
                    "a move of it"
                } else {
                    "its move"
                },
                duration_s: p.law.duration_s(),
                min_duration_s: min_move,
                rate_hz,
                reason: "4 sample periods: a shorter move is stepped over by the samples and \
                         cannot be tracked at this rate",
            });
        }
        i = end;
    }
    Ok(())
}

/// The per-sample checks, and the figures only the samples give (the inverse condition; the
/// extrema are the continuous ones of [`check_plan`]).
struct Checker<'a> {
    stage: &'a PlanarStage,
    kin: &'a PlanarKinematics,
    stats: PlanStats,
}

impl<'a> Checker<'a> {
    /// A checker for `samples` samples at `rate_hz`, the last at `duration_s`.
    fn new(
        stage: &'a PlanarStage,
        kin: &'a PlanarKinematics,
        samples: usize,
        duration_s: f64,
        rate_hz: f64,
    ) -> Self {
        Self {
            stage,
            kin,
            stats: PlanStats {
                duration_s,
                samples,
                rate_hz,
                max_axis_velocity_m_per_s: 0.0,
                max_axis_acceleration_m_per_s2: 0.0,
                stroke_usage_max: 0.0,
                voltage_range_v: (f64::INFINITY, f64::NEG_INFINITY),
                inverse_condition_min: f64::INFINITY,
                notable_times_s: Vec::new(),
            },
        }
    }

    /// Maps sample `k` through the IK, checks it and folds it into the figures.
    fn check(&mut self, k: usize, s: &ToolSample) -> Result<AxisState, Box<Infeasibility>> {
        let names = self.kin.axis_names();
        let kin_err = |e| kin_err(e, s, &names);
        self.kin.check_workspace(&s.pose).map_err(kin_err)?;
        let state = self
            .kin
            .inverse_full(&s.pose, &s.vel, &s.acc)
            .map_err(kin_err)?;
        for (i, leg) in self.stage.legs.iter().enumerate() {
            self.check_axis(i, leg, names[i], s, &state)?;
        }
        if k.is_multiple_of(CONDITIONING_EVERY) || k + 1 == self.stats.samples {
            let c = self.kin.conditioning(&s.pose).map_err(kin_err)?;
            self.stats.inverse_condition_min =
                self.stats.inverse_condition_min.min(c.inverse_condition);
        }
        Ok(state)
    }

    /// Velocity, acceleration and voltage of axis `i` at sample `s`.
    fn check_axis(
        &self,
        i: usize,
        leg: &PlanarLeg,
        name: &str,
        s: &ToolSample,
        state: &AxisState,
    ) -> Result<(), Box<Infeasibility>> {
        let (q, qd, qdd) = (state.q[i], state.qd[i], state.qdd[i]);
        let violation = |limit, value, allowed, unit| {
            at_sample(s, limit, name.to_string(), value, allowed, unit)
        };
        let vmax = leg.velocity_limit_m_per_s;
        if qd.abs() > vmax {
            return Err(violation(LimitKind::Velocity, qd, (-vmax, vmax), "m/s"));
        }
        let amax = leg.drive.max_acceleration_m_per_s2;
        if qdd.abs() > amax {
            return Err(violation(
                LimitKind::Acceleration,
                qdd,
                (-amax, amax),
                "m/s²",
            ));
        }
        let v = leg.drive.voltage_estimate_v(q, qd, qdd);
        let range = (leg.drive.voltage_min_v, leg.drive.voltage_max_v);
        // Written so that a NaN estimate is refused too.
        if !(v >= range.0 && v <= range.1) {
            return Err(violation(LimitKind::Voltage, v, range, "V"));
        }
        Ok(())
    }
}

/// The checks that need no sample: every limit in continuous time ([`check_continuous`], so a
/// limit refuses a plan at every rate alike), then the rate's conditions ([`check_rate`]).
/// Returns the plan's continuous extrema.
pub fn check_plan(
    sampler: &PlanSampler,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
) -> Result<Extrema, PlanError> {
    let extrema = check_continuous(sampler, stage, kin).map_err(PlanError::Infeasible)?;
    check_rate(sampler)?;
    Ok(extrema)
}

/// Checks a plan at its sampler's rate: [`check_plan`], then every sample once, in order,
/// storing none; `visit` sees each checked sample with its axis references. Returns the
/// plan's figures (the extrema are the continuous ones), or the first refusal.
pub fn check_samples(
    sampler: &PlanSampler,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    visit: impl FnMut(&ToolSample, &AxisState),
) -> Result<PlanStats, PlanError> {
    let extrema = check_plan(sampler, stage, kin)?;
    check_each_sample(sampler, stage, kin, extrema, visit)
}

/// The sample pass of [`check_samples`] for a plan that passed [`check_plan`] with `extrema`.
pub fn check_each_sample(
    sampler: &PlanSampler,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    extrema: Extrema,
    mut visit: impl FnMut(&ToolSample, &AxisState),
) -> Result<PlanStats, PlanError> {
    let mut checker = Checker::new(
        stage,
        kin,
        sampler.len(),
        sampler.duration_s(),
        sampler.rate_hz(),
    );
    for (k, s) in sampler.iter().enumerate() {
        let state = checker.check(k, &s).map_err(PlanError::Infeasible)?;
        visit(&s, &state);
    }
    let mut stats = checker.stats;
    stats.max_axis_velocity_m_per_s = extrema.max_axis_velocity_m_per_s;
    stats.max_axis_acceleration_m_per_s2 = extrema.max_axis_acceleration_m_per_s2;
    stats.stroke_usage_max = extrema.stroke_usage_max;
    stats.voltage_range_v = extrema.voltage_range_v;
    stats.notable_times_s = extrema.notable_times_s;
    Ok(stats)
}

/// Checks a plan at `rate_hz` without storing its samples: memory is O(segments).
///
/// Refuses exactly what [`plan_motion`] refuses, with the same error.
pub fn check_motion(
    plan: &Plan,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    rate_hz: f64,
) -> Result<CheckedPlan, PlanError> {
    let sampler = PlanSampler::new(plan, rate_hz)?;
    let stats = check_samples(&sampler, stage, kin, |_, _| {})?;
    Ok(CheckedPlan { sampler, stats })
}

/// Plans a motion: samples the plan at `rate_hz`, maps it through the analytic IK and checks
/// it, storing every sample (about 150 bytes each; [`check_motion`] stores none).
///
/// An infeasible plan is refused with [`PlanError::Infeasible`] before any output exists.
pub fn plan_motion(
    plan: &Plan,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    rate_hz: f64,
) -> Result<PlannedMotion, PlanError> {
    let sampler = PlanSampler::new(plan, rate_hz)?;
    let mut tool = ToolTrajectory::with_capacity(sampler.len());
    let mut axes = AxisTrajectory::with_capacity(kin, sampler.len());
    let stats = check_samples(&sampler, stage, kin, |s, a| {
        tool.push(s);
        axes.push(s.t, a);
    })?;
    Ok(PlannedMotion { tool, axes, stats })
}

/// Samples a plan's tool trajectory at `rate_hz` and stores it (no feasibility check).
pub fn sample_tool(plan: &Plan, rate_hz: f64) -> Result<ToolTrajectory, PlanError> {
    let sampler = PlanSampler::new(plan, rate_hz)?;
    let mut tool = ToolTrajectory::with_capacity(sampler.len());
    for s in sampler.iter() {
        tool.push(&s);
    }
    Ok(tool)
}
