//! The per-sample feasibility checks (module docs of [`super`]), written once and driven over
//! streamed samples ([`check_samples`], [`check_motion`]) or stored ones ([`map_and_check`],
//! [`plan_motion`]).

use super::sampler::{PlanSampler, ToolSample};
use super::{
    AxisTrajectory, Infeasibility, LimitKind, Plan, PlanError, PlanStats, PlannedMotion,
    ToolTrajectory,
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

/// The per-sample checks and the running figures of the samples checked so far.
struct Checker<'a> {
    stage: &'a PlanarStage,
    kin: &'a PlanarKinematics,
    strokes_m: [(f64, f64); 3],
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
            strokes_m: kin.strokes_m(),
            stats: PlanStats {
                duration_s,
                samples,
                rate_hz,
                max_axis_velocity_m_per_s: 0.0,
                max_axis_acceleration_m_per_s2: 0.0,
                stroke_usage_max: 0.0,
                voltage_range_v: (f64::INFINITY, f64::NEG_INFINITY),
                inverse_condition_min: f64::INFINITY,
            },
        }
    }

    /// Maps sample `k` through the IK, checks it and folds it into the figures.
    fn check(&mut self, k: usize, s: &ToolSample) -> Result<AxisState, Infeasibility> {
        let names = self.kin.axis_names();
        let kin_err = |e| kin_err(e, s.t, &names);
        self.kin.check_workspace(&s.pose).map_err(kin_err)?;
        let state = self
            .kin
            .inverse_full(&s.pose, &s.vel, &s.acc)
            .map_err(kin_err)?;
        for (i, leg) in self.stage.legs.iter().enumerate() {
            self.check_axis(i, leg, names[i], s.t, &state)?;
        }
        if k.is_multiple_of(CONDITIONING_EVERY) || k + 1 == self.stats.samples {
            let c = self.kin.conditioning(&s.pose).map_err(kin_err)?;
            self.stats.inverse_condition_min =
                self.stats.inverse_condition_min.min(c.inverse_condition);
        }
        Ok(state)
    }

    /// Velocity, acceleration and voltage of axis `i` at `time_s`, then its figures.
    fn check_axis(
        &mut self,
        i: usize,
        leg: &PlanarLeg,
        name: &str,
        time_s: f64,
        state: &AxisState,
    ) -> Result<(), Infeasibility> {
        let (q, qd, qdd) = (state.q[i], state.qd[i], state.qdd[i]);
        // The violation of a limit on this axis: the value, the allowed range, their unit.
        let violation = |limit, value, allowed, unit| Infeasibility {
            limit,
            axis: name.to_string(),
            time_s,
            value,
            allowed,
            unit,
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

        let st = &mut self.stats;
        let (lo, hi) = self.strokes_m[i];
        let usage = if q >= 0.0 { q / hi } else { q / lo };
        st.stroke_usage_max = st.stroke_usage_max.max(usage.abs());
        st.max_axis_velocity_m_per_s = st.max_axis_velocity_m_per_s.max(qd.abs());
        st.max_axis_acceleration_m_per_s2 = st.max_axis_acceleration_m_per_s2.max(qdd.abs());
        st.voltage_range_v = (st.voltage_range_v.0.min(v), st.voltage_range_v.1.max(v));
        Ok(())
    }
}

/// Checks every sample of `sampler` once, in order, storing none; `visit` sees each checked
/// sample with its axis references. Returns the plan's figures, or the first violation.
pub fn check_samples(
    sampler: &PlanSampler,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    mut visit: impl FnMut(&ToolSample, &AxisState),
) -> Result<PlanStats, Infeasibility> {
    let mut checker = Checker::new(
        stage,
        kin,
        sampler.len(),
        sampler.duration_s(),
        sampler.rate_hz(),
    );
    for (k, s) in sampler.iter().enumerate() {
        let state = checker.check(k, &s)?;
        visit(&s, &state);
    }
    Ok(checker.stats)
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
    let stats = check_samples(&sampler, stage, kin, |_, _| {}).map_err(PlanError::Infeasible)?;
    Ok(CheckedPlan { sampler, stats })
}

/// Maps a stored tool trajectory to axis references and checks every sample (see the module
/// docs of [`super`]).
pub fn map_and_check(
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    tool: &ToolTrajectory,
    rate_hz: f64,
) -> Result<(AxisTrajectory, PlanStats), Infeasibility> {
    let n = tool.t.len();
    let duration_s = tool.t.last().copied().unwrap_or(0.0);
    let mut checker = Checker::new(stage, kin, n, duration_s, rate_hz);
    let mut axes = AxisTrajectory::with_capacity(kin, n);
    for k in 0..n {
        let s = ToolSample {
            t: tool.t[k],
            pose: tool.pose[k],
            vel: tool.vel[k],
            acc: tool.acc[k],
        };
        axes.push(s.t, &checker.check(k, &s)?);
    }
    Ok((axes, checker.stats))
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
    })
    .map_err(PlanError::Infeasible)?;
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
