//! Configuration of the controller runtime, with documented defaults.

use std::time::Duration;

use axis_control::{
    Bounds, LawConfig, OutputLimits, PlantEstimate, SampledConfig, TargetPerformance,
};
use can_driver::{CollisionPolicy, NodeId};

use crate::stage::ActuatorParams;

/// How the cycle's commands and readings are laid out on the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BusLayout {
    /// Classical CAN: one AXIS_COMMAND and one AXIS_READING frame per axis and cycle.
    Classical,
    /// CAN FD: one PACKED_COMMANDS and one PACKED_READINGS frame per node and cycle.
    Fd {
        /// CAN FD data-phase bit rate, bit/s.
        data_bitrate_bps: f64,
    },
}

/// How the per-axis law configuration is derived from the stage's actuator constants.
///
/// The estimates m̂, b̂, k̂ are the URDF's PEA constants of eq. (8); the bounds (12) are
/// fractions of them. The defaults differ from the seed paper's Table I proportions
/// (δ/m̂ = 0.5, w_n = 200 Hz) on purpose, for a 2 kHz loop over CAN:
///
/// - **±30 % on m, b, k.** PEA data sheets give stiffness to ±20 %; 30 % keeps margin. The
///   paper's ±50 % together with the hysteresis slope below leaves no stable observer at
///   2 kHz fast enough for sub-µm tracking (`flexstage demo` measures 574 nm at the best
///   stable setting against 264 nm with these defaults).
/// - **Hysteresis slope 0.9 k̂** ([`axis_control::Bounds::dvh_slope`]). While an axis moves one
///   way, hysteresis adds up to a + (β − γ)·a/(β + γ) of stiffness (4.5e5 V/m = 0.9 k̂ for the
///   default Bouc-Wen PEA of the virtual stage). Without it the stability check accepts
///   settings that the virtual stage shows to diverge (e.g. 1.5 kHz with the paper's box).
/// - **Target w_n = 300 Hz.** The residual of the sliding variable reaches the error through
///   1/(1 − β₁ + β₀), which falls from 4.6 at 200 Hz to 2.7 at 300 Hz (ζ = 1, 2 kHz).
///
/// δv_h = 20 V and k_s/m̂ are Table I's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawDefaults {
    /// δm / m̂ of (12). Default 0.3.
    pub dm_fraction: f64,
    /// δb / b̂ of (12). Default 0.3.
    pub db_fraction: f64,
    /// δk / k̂ of (12). Default 0.3.
    pub dk_fraction: f64,
    /// δv_h of (12), V. Default 20 (Table I).
    pub dvh_v: f64,
    /// δv_h′ / k̂: the hysteresis slope bound of [`axis_control::Bounds`] as a fraction of k̂.
    /// Default 0.9.
    pub dvh_slope_fraction: f64,
    /// Reaching rate k_s / m̂, 1/s (k_s = this × m̂). Default 1.25e6 (Table I: 500 / 4e-4).
    pub ks_over_m_per_s: f64,
    /// The target performance (11); default ζ = 1, w_n = 2π · 300 Hz, α and e_pss of Table I.
    pub target: TargetPerformance,
    /// Amplifier slew limit, V/s. Default 1e5 (the URDF gives only the range).
    pub slew_v_per_s: f64,
}

/// Default disturbance jerk density of the runtime's observers, V²/s³.
pub const DEFAULT_JERK_PSD: f64 = 20.0;

/// Default target natural frequency w_n / 2π of the runtime's laws, Hz.
pub const DEFAULT_TARGET_HZ: f64 = 300.0;

impl Default for LawDefaults {
    fn default() -> Self {
        Self {
            dm_fraction: 0.3,
            db_fraction: 0.3,
            dk_fraction: 0.3,
            dvh_v: 20.0,
            dvh_slope_fraction: 0.9,
            ks_over_m_per_s: 500.0 / 4e-4,
            target: TargetPerformance {
                omega_n_rad_s: 2.0 * std::f64::consts::PI * DEFAULT_TARGET_HZ,
                ..TargetPerformance::default()
            },
            slew_v_per_s: 1e5,
        }
    }
}

impl LawDefaults {
    /// The law configuration of one axis: estimates from `drive`, bounds and target from
    /// `self`, amplifier range from `drive`. The bias is `k̂ · rest_extension_m`, the voltage
    /// that holds the axis at its home (q = 0), so measured positions are joint positions q.
    pub fn law_config(&self, drive: &ActuatorParams) -> LawConfig {
        let estimate = PlantEstimate {
            m: drive.m_v_s2_per_m,
            b: drive.b_v_s_per_m,
            k: drive.k_v_per_m,
        };
        LawConfig {
            estimate,
            bounds: Bounds {
                dm: self.dm_fraction * estimate.m,
                db: self.db_fraction * estimate.b,
                dk: self.dk_fraction * estimate.k,
                dvh: self.dvh_v,
                dvh_slope: self.dvh_slope_fraction * estimate.k,
            },
            target: self.target,
            ks: self.ks_over_m_per_s * estimate.m,
            epsilon_v: 1.0,
            f_e_v: 0.0,
            bias_v: drive.k_v_per_m * drive.rest_extension_m,
            limits: OutputLimits {
                v_min: drive.voltage_min_v,
                v_max: drive.voltage_max_v,
                slew_v_per_s: self.slew_v_per_s,
            },
        }
    }
}

/// The sampling part of each axis's law ([`SampledConfig`] without its rate, which is
/// [`RuntimeConfig::rate_hz`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Transport delay D, samples: the command computed at sample n acts from n + D. Default 1.
    pub transport_delay_samples: usize,
    /// Sensor delay S, samples: the reading arriving at n was taken at n − S. Default 0.
    pub sensor_delay_samples: usize,
    /// RMS sensor noise the law's filter assumes, m. Default 5e-11 (0.05 nm).
    pub sensor_noise_m: f64,
    /// Spectral density of the lumped disturbance's jerk, V²/s³ (the filter's tuning knob).
    /// Default [`DEFAULT_JERK_PSD`].
    pub disturbance_jerk_psd: f64,
}

impl Default for Sampling {
    fn default() -> Self {
        let d = SampledConfig::default();
        Self {
            transport_delay_samples: d.transport_delay_samples,
            sensor_delay_samples: d.sensor_delay_samples,
            sensor_noise_m: d.sensor_noise_m,
            disturbance_jerk_psd: DEFAULT_JERK_PSD,
        }
    }
}

/// Everything the runtime needs besides the plan and the stage.
#[derive(Debug, Clone, PartialEq)]
pub struct RuntimeConfig {
    /// Control loop (SYNC) rate, Hz. Default 2000.
    pub rate_hz: f64,
    /// Arbitration bit rate of the bus, bit/s. Default 1e6.
    pub bitrate_bps: f64,
    /// Frame layout. Default CAN FD packed at a 5 Mbit/s data rate: classical CAN at
    /// 1 Mbit/s carries three axes only up to about 1.2 kHz.
    pub layout: BusLayout,
    /// Node id of the stage. Default [`NodeId::DEFAULT`] (1).
    pub node: NodeId,
    /// Per-axis law derivation.
    pub law: LawDefaults,
    /// The sampling part of the law, at [`RuntimeConfig::rate_hz`] (the one source of the
    /// loop rate). Default: transport delay 1 sample, sensor delay 0, 0.05 nm noise and a
    /// disturbance jerk density of [`DEFAULT_JERK_PSD`] (the check accepts it with the default
    /// law from 2 to 3 kHz; at 1 kHz use 1 with a 250 Hz target).
    pub sampling: Sampling,
    /// Consecutive missed readings of an axis that are ridden through (the last command is
    /// held). One more is sensor silence and stops the run safely. Default 5.
    pub max_consecutive_missed: u32,
    /// Largest tolerated |measured − reference| of any axis, m. Default 5e-6.
    pub max_tracking_error_m: f64,
    /// Time the final reference is held after the plan's end (a final rest, whose last
    /// `rest_window_s` count as at rest), s. Default 0.1.
    pub hold_after_s: f64,
    /// Length of the "at rest" window at the end of each dwell that follows a motion, s; a
    /// dwell shorter than twice this counts its second half. Default 0.05.
    pub rest_window_s: f64,
    /// Node watchdog written at startup: commands missing for this many periods make the node
    /// ramp down. Default 10.
    pub watchdog_periods: u32,
    /// Longest wait for the stage node's first heartbeat. Default 3 s.
    pub discover_timeout: Duration,
    /// Longest wait for each later startup step (config acks, operational, enabled). Default 1 s.
    pub step_timeout: Duration,
    /// Period of the controller's own heartbeat (node id 127). Default 100 ms.
    pub heartbeat_period: Duration,
    /// Interface name written into `candump.log`. Default `vcan0`.
    pub log_iface: String,
    /// Cycles between flushes of the streamed files. Default 2000.
    pub flush_every_cycles: u64,
    /// Duration of the approach from where the loop finds the stage to the plan's start
    /// ([`super::Approach`]), s; 0 for none. Default 0.02.
    pub approach_s: f64,
    /// Largest distance of an axis from the plan's start at takeover, m (the approach's
    /// velocity and acceleration limits may allow less). Default 2e-5.
    pub max_start_offset_m: f64,
    /// Ramp rate written to the node for its rest voltage and safe stops, V/s. Default 1000.
    pub rest_ramp_v_per_s: f64,
    /// What a frame on one of the controller's own ids (NMT, SYNC, its heartbeat, the node's
    /// SDO request and command channels; [`can_driver::OwnedIds::controller`]) from another
    /// sender does. [`CollisionPolicy::SafeStop`] (the default): while running, the run stops
    /// safely and names the id and the cycle; during the bring-up, the start is refused.
    /// [`CollisionPolicy::Alarm`]: counted only.
    pub on_id_collision: CollisionPolicy,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 2000.0,
            bitrate_bps: 1e6,
            layout: BusLayout::Fd {
                data_bitrate_bps: 5e6,
            },
            node: NodeId::DEFAULT,
            law: LawDefaults::default(),
            sampling: Sampling::default(),
            max_consecutive_missed: 5,
            max_tracking_error_m: 5e-6,
            hold_after_s: 0.1,
            rest_window_s: 0.05,
            watchdog_periods: 10,
            discover_timeout: Duration::from_secs(3),
            step_timeout: Duration::from_secs(1),
            heartbeat_period: Duration::from_millis(100),
            log_iface: "vcan0".into(),
            flush_every_cycles: 2000,
            approach_s: 0.02,
            max_start_offset_m: 2e-5,
            rest_ramp_v_per_s: 1000.0,
            on_id_collision: CollisionPolicy::SafeStop,
        }
    }
}

impl RuntimeConfig {
    /// The loop period T, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The sampled-law configuration at this rate.
    pub fn sampled_config(&self) -> SampledConfig {
        let s = self.sampling;
        SampledConfig {
            rate_hz: self.rate_hz,
            transport_delay_samples: s.transport_delay_samples,
            sensor_delay_samples: s.sensor_delay_samples,
            sensor_noise_m: s.sensor_noise_m,
            disturbance_jerk_psd: s.disturbance_jerk_psd,
        }
    }
}
