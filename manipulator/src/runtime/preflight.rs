//! The checks that run before anything moves; they touch no bus.

use axis_control::stability::check_sampled;
use axis_control::{ConfigError, LawConfig, Reference, SampledLaw, StabilityError};
use can_driver::{BusLoadConfig, BusLoadReport, bus_load};

use crate::kinematics::PlanarKinematics;
use crate::planner::{Plan, PlanError, PlannedMotion, plan_motion};
use crate::stage::PlanarStage;

use super::config::{BusLayout, RuntimeConfig};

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

/// Classification of a reference sample for the error statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The reference velocity of some axis or of the tool is non-zero.
    Moving,
    /// Within the last `rest_window_s` (at most the second half) of a stationary stretch that
    /// follows a motion.
    Rest,
    /// Stationary, outside the rest windows (settling, or before the first motion).
    Settling,
}

impl Phase {
    /// A short name for the trace.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Moving => "moving",
            Phase::Rest => "rest",
            Phase::Settling => "settling",
        }
    }
}

/// A checked run, ready to meet the bus.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The plan's name.
    pub plan_name: String,
    /// The runtime configuration.
    pub config: RuntimeConfig,
    /// The planned motion (tool and axis references at `config.rate_hz`).
    pub motion: PlannedMotion,
    /// The stage's kinematics (forward map of the measured axis positions).
    pub kinematics: PlanarKinematics,
    /// Axis names, in leg order.
    pub axis_names: [String; 3],
    /// Each axis's stroke (min, max), m.
    pub strokes_m: [(f64, f64); 3],
    /// Each axis's law configuration, as checked.
    pub laws: [LawConfig; 3],
    /// The bus-load evaluation.
    pub bus: BusLoadReport,
    /// Worst closed-loop spectral radius per axis (from the stability check).
    pub stability_radius: [f64; 3],
    phases: Vec<Phase>,
}

impl Prepared {
    /// Cycles of the run: the plan's samples plus the final hold.
    pub fn total_cycles(&self) -> u64 {
        self.phases.len() as u64
    }

    /// The phase of cycle `k` (the last phase past the end).
    pub fn phase(&self, k: u64) -> Phase {
        let i = usize::try_from(k).unwrap_or(usize::MAX);
        self.phases
            .get(i)
            .or(self.phases.last())
            .copied()
            .unwrap_or(Phase::Settling)
    }

    /// Plan sample index of cycle `k`: past the plan's end the last sample (held).
    fn index(&self, k: u64) -> Option<(usize, bool)> {
        let n = self.motion.axes.q.len();
        if n == 0 {
            return None;
        }
        let i = usize::try_from(k).unwrap_or(usize::MAX);
        Some(if i < n { (i, false) } else { (n - 1, true) })
    }

    /// Reference of `axis` at cycle `k`; past the plan's end the last position at rest.
    pub fn axis_reference(&self, axis: usize, k: u64) -> Reference {
        let Some((i, held)) = self.index(k) else {
            return Reference::default();
        };
        let a = &self.motion.axes;
        if held {
            Reference {
                x: a.q[i][axis],
                v: 0.0,
                a: 0.0,
            }
        } else {
            Reference {
                x: a.q[i][axis],
                v: a.qd[i][axis],
                a: a.qdd[i][axis],
            }
        }
    }

    /// Planned tool pose (x m, y m, θz rad) at cycle `k`.
    pub fn tool_reference(&self, k: u64) -> [f64; 3] {
        match self.index(k) {
            Some((i, _)) => {
                let p = self.motion.tool.pose[i];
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

fn check_settings(cfg: &RuntimeConfig) -> Result<(), PreflightError> {
    let checks: [(&'static str, f64, bool, &'static str); 4] = [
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

/// Classifies every cycle (plan samples, then `hold` held samples).
fn classify(motion: &PlannedMotion, hold: usize, rest_window: usize) -> Vec<Phase> {
    let n = motion.axes.qd.len();
    let total = n + if n > 0 { hold } else { 0 };
    let mut moving = Vec::with_capacity(total);
    for i in 0..total {
        let m = i < n
            && (motion.axes.qd[i].amax() > 0.0
                || motion.tool.vel.get(i).is_some_and(|v| v.amax() > 0.0));
        moving.push(m);
    }
    let mut phases: Vec<Phase> = moving
        .iter()
        .map(|&m| if m { Phase::Moving } else { Phase::Settling })
        .collect();
    // Stationary runs that follow a motion: their last `rest_window` samples are at rest.
    let mut i = 0;
    while i < total {
        if moving[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < total && !moving[i] {
            i += 1;
        }
        if start > 0 {
            // At most the second half of the stretch: the settling right after a move is
            // never counted as rest.
            let window = rest_window.min((i - start) / 2);
            for p in &mut phases[i - window..i] {
                *p = Phase::Rest;
            }
        }
    }
    phases
}

/// Plans `plan` on `stage`, checks its limits, the bus load and each axis's sampled law at
/// `config.rate_hz`, and returns the checked run.
pub fn prepare(
    plan: &Plan,
    stage: &PlanarStage,
    config: &RuntimeConfig,
) -> Result<Prepared, PreflightError> {
    check_settings(config)?;
    let kinematics = PlanarKinematics::new(stage);
    let motion = plan_motion(plan, stage, &kinematics, config.rate_hz)?;

    let fd_data_bitrate_bps = match config.layout {
        BusLayout::Classical => None,
        BusLayout::Fd { data_bitrate_bps } => Some(data_bitrate_bps),
    };
    let bus = bus_load(&BusLoadConfig {
        axes: 3,
        rate_hz: config.rate_hz,
        bitrate_bps: config.bitrate_bps,
        fd_data_bitrate_bps,
    })?;
    if !bus.fits {
        return Err(PreflightError::BusLoad {
            load_percent: bus.load * 100.0,
            rate_hz: config.rate_hz,
            axes: 3,
            layout: layout_name(config.layout),
            bitrate_bps: config.bitrate_bps,
            max_rate_hz: bus.max_rate_hz,
        });
    }

    let sampled = config.sampled_config();
    let mut laws = [LawConfig::default(); 3];
    let mut stability_radius = [0.0; 3];
    let mut axis_names: [String; 3] = Default::default();
    let mut strokes_m = [(0.0, 0.0); 3];
    for (i, leg) in stage.legs.iter().enumerate() {
        let law = config.law.law_config(&leg.drive);
        law.validate().map_err(|source| PreflightError::LawConfig {
            axis: leg.actuator.clone(),
            source,
        })?;
        SampledLaw::new(law, sampled).map_err(|source| PreflightError::LawConfig {
            axis: leg.actuator.clone(),
            source,
        })?;
        let report = check_sampled(&law, &sampled).map_err(|source| PreflightError::Unstable {
            axis: leg.actuator.clone(),
            rate_hz: config.rate_hz,
            source,
        })?;
        laws[i] = law;
        stability_radius[i] = report.worst_radius;
        axis_names[i] = leg.actuator.clone();
        strokes_m[i] = leg.stroke_m;
    }

    let samples = |s: f64| (s * config.rate_hz).round() as usize;
    let phases = classify(
        &motion,
        samples(config.hold_after_s),
        samples(config.rest_window_s),
    );
    Ok(Prepared {
        plan_name: plan.name.clone(),
        config: config.clone(),
        motion,
        kinematics,
        axis_names,
        strokes_m,
        laws,
        bus,
        stability_radius,
        phases,
    })
}
