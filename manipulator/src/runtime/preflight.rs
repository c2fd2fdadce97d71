//! The checks that run before anything moves; they touch no bus.

use axis_control::stability::check_sampled;
use axis_control::{ConfigError, LawConfig, Reference, SampledLaw, StabilityError};
use can_driver::{BusLoadConfig, BusLoadReport, bus_load};

use crate::kinematics::{AxisState, AxisVector, PlanarKinematics, ToolVector};
use crate::planner::{CheckedPlan, Plan, PlanError, PlanSampler, ToolSample, check_samples};
use crate::stage::PlanarStage;

use super::config::{BusLayout, RuntimeConfig};
use super::phases::{Phase, PhaseBuilder, PhaseMap};

/// Why a run was refused before motion. Every variant names the limit or condition, the
/// value and (where there is one) the axis.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PreflightError {
    /// The plan cannot be executed (the planner names limit, axis, time and value).
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The cycle does not fit the bus.
    #[error(
        "bus load {load_percent:.1} % > 100 % at {rate_hz} Hz with {axes} axes ({layout}) at \
         {bitrate_bps} bit/s: the highest rate that fits is {max_rate_hz:.1} Hz"
    )]
    BusLoad {
        /// Worst-case load, % of the bus.
        load_percent: f64,
        /// Requested loop rate, Hz.
        rate_hz: f64,
        /// Axes on the bus.
        axes: usize,
        /// "classical" or "CAN FD packed".
        layout: &'static str,
        /// Arbitration bit rate, bit/s.
        bitrate_bps: f64,
        /// Highest rate that fits, Hz.
        max_rate_hz: f64,
    },
    /// The bus-load arguments are invalid.
    #[error("bus load: {0}")]
    BusArguments(#[from] can_driver::Error),
    /// An axis's law configuration is invalid.
    #[error("axis `{axis}`: law configuration: {source}")]
    LawConfig {
        /// The axis (actuator joint) name.
        axis: String,
        /// What is wrong.
        source: ConfigError,
    },
    /// An axis's sampled law is not stable at the rate.
    #[error("axis `{axis}`: {source}")]
    Unstable {
        /// The axis (actuator joint) name.
        axis: String,
        /// The loop rate, Hz.
        rate_hz: f64,
        /// The failed condition.
        source: StabilityError,
    },
    /// A runtime setting is out of range.
    #[error("runtime setting {field} = {value} is invalid: {reason}")]
    Setting {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
}

/// A checked run, ready to meet the bus.
///
/// Its memory does not grow with the plan's duration: references are evaluated per cycle from
/// the plan's sampler, and the phases are kept as intervals.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The plan's name.
    pub plan_name: String,
    /// The runtime configuration.
    pub config: RuntimeConfig,
    /// The checked motion: the plan's sampler at `config.rate_hz` and its figures.
    pub motion: CheckedPlan,
    /// The stage's kinematics (forward map of the measured axis positions).
    pub kinematics: PlanarKinematics,
    /// Axis names, in leg order (1 to [`can_driver::MAX_AXES`] axes; every per-axis field below has one
    /// entry per axis, in this order).
    pub axis_names: Vec<String>,
    /// Each axis's stroke (min, max), m.
    pub strokes_m: Vec<(f64, f64)>,
    /// Each axis's velocity limit (m/s) and acceleration limit (m/s²) from the stage.
    pub motion_limits: Vec<(f64, f64)>,
    /// Each axis's law configuration, as checked.
    pub laws: Vec<LawConfig>,
    /// The bus-load evaluation.
    pub bus: BusLoadReport,
    /// Worst closed-loop spectral radius per axis (from the stability check).
    pub stability_radius: Vec<f64>,
    phases: PhaseMap,
}

impl Prepared {
    /// Axes of the run (1 to [`can_driver::MAX_AXES`]).
    pub fn axis_count(&self) -> usize {
        self.axis_names.len()
    }

    /// Cycles of the run: the plan's samples plus the final hold.
    pub fn total_cycles(&self) -> u64 {
        self.phases.total_cycles()
    }

    /// The phase of cycle `k` (the last phase past the end).
    pub fn phase(&self, k: u64) -> Phase {
        self.phases.phase(k)
    }

    /// Plan sample index of cycle `k`: past the plan's end the last sample (held).
    fn index(&self, k: u64) -> Option<(usize, bool)> {
        let n = self.motion.sampler.len();
        if n == 0 {
            return None;
        }
        let i = usize::try_from(k).unwrap_or(usize::MAX);
        Some(if i < n { (i, false) } else { (n - 1, true) })
    }

    /// References of the axes at cycle `k` (IK of the plan's sample, evaluated now), one per
    /// entry of `out` (as many as [`Prepared::axis_count`]); past the plan's end the last
    /// positions at rest. Allocates nothing (it runs every cycle).
    pub fn axis_references_into(&self, k: u64, out: &mut [Reference]) {
        out.fill(Reference::default());
        let Some((i, held)) = self.index(k) else {
            return;
        };
        let s = self.motion.sampler.sample(i);
        // Every sample passed this IK in `prepare`, so the error branch is not taken.
        let Ok(a) = self.kinematics.inverse_full(&s.pose, &s.vel, &s.acc) else {
            return;
        };
        for (axis, r) in out.iter_mut().enumerate().take(a.q.len()) {
            *r = if held {
                Reference {
                    x: a.q[axis],
                    v: 0.0,
                    a: 0.0,
                }
            } else {
                Reference {
                    x: a.q[axis],
                    v: a.qd[axis],
                    a: a.qdd[axis],
                }
            };
        }
    }

    /// References of the axes at cycle `k` (see [`Prepared::axis_references_into`]).
    pub fn axis_references(&self, k: u64) -> Vec<Reference> {
        let mut out = vec![Reference::default(); self.axis_count()];
        self.axis_references_into(k, &mut out);
        out
    }

    /// Reference of `axis` at cycle `k`; past the plan's end the last position at rest.
    pub fn axis_reference(&self, axis: usize, k: u64) -> Reference {
        self.axis_references(k)[axis]
    }

    /// The tool pose (x m, y m, θz rad) the measured axis positions `measured_m` (one per axis)
    /// put the tool at: the forward kinematics, iterated from `near` (the planned pose).
    /// `None` when it does not converge or the positions are not one per axis.
    pub fn tool_pose_of(&self, measured_m: &[f64], near: [f64; 3]) -> Option<[f64; 3]> {
        let [a, b, c] = measured_m else {
            return None;
        };
        self.kinematics
            .forward_from(
                &AxisVector::new(*a, *b, *c),
                &ToolVector::new(near[0], near[1], near[2]),
            )
            .ok()
            .map(|p| [p.x, p.y, p.z])
    }

    /// Planned tool pose (x m, y m, θz rad) at cycle `k`.
    pub fn tool_reference(&self, k: u64) -> [f64; 3] {
        match self.index(k) {
            Some((i, _)) => {
                let p = self.motion.sampler.sample(i).pose;
                [p.x, p.y, p.z]
            }
            None => [0.0; 3],
        }
    }
}

fn layout_name(layout: BusLayout) -> &'static str {
    match layout {
        BusLayout::Classical => "classical",
        BusLayout::Fd { .. } => "CAN FD packed",
    }
}

/// Largest [`RuntimeConfig::max_consecutive_missed`]: a reading's cycle number is 8 bits, so
/// a reading up to 127 cycles ahead of the current one is told apart from a late one, and the
/// resynchronisation window is `max_consecutive_missed + 1` cycles.
pub const MAX_CONSECUTIVE_MISSED: u32 = 126;

fn check_settings(cfg: &RuntimeConfig) -> Result<(), PreflightError> {
    let checks: [(&'static str, f64, bool, &'static str); 8] = [
        (
            "rate_hz",
            cfg.rate_hz,
            cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0,
            "must be > 0",
        ),
        (
            "max_tracking_error_m",
            cfg.max_tracking_error_m,
            cfg.max_tracking_error_m.is_finite() && cfg.max_tracking_error_m > 0.0,
            "must be > 0",
        ),
        (
            "hold_after_s",
            cfg.hold_after_s,
            cfg.hold_after_s.is_finite() && cfg.hold_after_s >= 0.0,
            "must be >= 0",
        ),
        (
            "rest_window_s",
            cfg.rest_window_s,
            cfg.rest_window_s.is_finite() && cfg.rest_window_s >= 0.0,
            "must be >= 0",
        ),
        (
            "approach_s",
            cfg.approach_s,
            cfg.approach_s.is_finite() && (0.0..=10.0).contains(&cfg.approach_s),
            "must be in [0, 10]",
        ),
        (
            "max_start_offset_m",
            cfg.max_start_offset_m,
            cfg.max_start_offset_m.is_finite() && cfg.max_start_offset_m >= 0.0,
            "must be >= 0",
        ),
        (
            "max_consecutive_missed",
            f64::from(cfg.max_consecutive_missed),
            cfg.max_consecutive_missed <= MAX_CONSECUTIVE_MISSED,
            "must be <= 126 (a reading's 8-bit cycle number tells apart 127 cycles ahead)",
        ),
        (
            "rest_ramp_v_per_s",
            cfg.rest_ramp_v_per_s,
            cfg.rest_ramp_v_per_s.is_finite() && cfg.rest_ramp_v_per_s > 0.0,
            "must be > 0",
        ),
    ];
    for (field, value, ok, reason) in checks {
        if !ok {
            return Err(PreflightError::Setting {
                field,
                value,
                reason,
            });
        }
    }
    Ok(())
}

/// Whether a checked sample counts as moving: some axis's or the tool's reference velocity is
/// non-zero.
fn is_moving(tool: &ToolSample, axes: &AxisState) -> bool {
    axes.qd.amax() > 0.0 || tool.vel.amax() > 0.0
}

/// Plans `plan` on `stage`, checks its limits, the bus load and each axis's sampled law at
/// `config.rate_hz`, and returns the checked run.
pub fn prepare(
    plan: &Plan,
    stage: &PlanarStage,
    config: &RuntimeConfig,
) -> Result<Prepared, PreflightError> {
    check_settings(config)?;
    // A planar stage has three legs by its type, within the protocol's 1 to MAX_AXES.
    let axes = stage.legs.len();
    let kinematics = PlanarKinematics::new(stage);
    let samples = |s: f64| (s * config.rate_hz).round() as u64;
    // One pass over the plan: the checks, and the phases as run-length intervals.
    let sampler = PlanSampler::new(plan, config.rate_hz)?;
    let mut phases = PhaseBuilder::new(samples(config.rest_window_s));
    let stats = check_samples(&sampler, stage, &kinematics, |s, a| {
        phases.push(is_moving(s, a));
    })?;
    let phases = phases.finish(samples(config.hold_after_s));
    let motion = CheckedPlan { sampler, stats };
    let bus = check_bus(config, axes)?;
    let laws = check_laws(stage, config)?;
    Ok(Prepared {
        plan_name: plan.name.clone(),
        config: config.clone(),
        motion,
        kinematics,
        axis_names: stage.legs.iter().map(|l| l.actuator.clone()).collect(),
        strokes_m: stage.legs.iter().map(|l| l.stroke_m).collect(),
        motion_limits: stage
            .legs
            .iter()
            .map(|l| (l.velocity_limit_m_per_s, l.drive.max_acceleration_m_per_s2))
            .collect(),
        laws: laws.iter().map(|l| l.0).collect(),
        bus,
        stability_radius: laws.iter().map(|l| l.1).collect(),
        phases,
    })
}

/// The worst-case bus load of one cycle of `axes` axes at the configured rate, bit rate and
/// layout; refused when it does not fit.
fn check_bus(config: &RuntimeConfig, axes: usize) -> Result<BusLoadReport, PreflightError> {
    let fd_data_bitrate_bps = match config.layout {
        BusLayout::Classical => None,
        BusLayout::Fd { data_bitrate_bps } => Some(data_bitrate_bps),
    };
    let bus = bus_load(&BusLoadConfig {
        axes,
        rate_hz: config.rate_hz,
        bitrate_bps: config.bitrate_bps,
        fd_data_bitrate_bps,
    })?;
    if !bus.fits {
        return Err(PreflightError::BusLoad {
            load_percent: bus.load * 100.0,
            rate_hz: config.rate_hz,
            axes,
            layout: layout_name(config.layout),
            bitrate_bps: config.bitrate_bps,
            max_rate_hz: bus.max_rate_hz,
        });
    }
    Ok(bus)
}

/// Each leg's law from its drive's constants: validated, built at the rate and checked for
/// stability over the plant's uncertainty box; with its worst closed-loop spectral radius.
fn check_laws(
    stage: &PlanarStage,
    config: &RuntimeConfig,
) -> Result<Vec<(LawConfig, f64)>, PreflightError> {
    let sampled = config.sampled_config();
    let mut laws = Vec::with_capacity(stage.legs.len());
    for leg in &stage.legs {
        let law = config.law.law_config(&leg.drive);
        let refused = |source| PreflightError::LawConfig {
            axis: leg.actuator.clone(),
            source,
        };
        law.validate().map_err(refused)?;
        SampledLaw::new(law, sampled).map_err(refused)?;
        let report = check_sampled(&law, &sampled).map_err(|source| PreflightError::Unstable {
            axis: leg.actuator.clone(),
            rate_hz: config.rate_hz,
            source,
        })?;
        laws.push((law, report.worst_radius));
    }
    Ok(laws)
}
