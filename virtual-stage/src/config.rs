//! The virtual node's configuration: a TOML file (`flexstage sim --config FILE`), every field
//! optional with the default written next to it.
//!
//! ```toml
//! node_id = 1                      # CANopen node id, 1..=63
//! loop_rate_hz = 2000.0            # expected SYNC rate (sets the watchdog period), Hz
//! command_watchdog_periods = 10    # commands may stop for this many periods, then safe stop
//! heartbeat_period_s = 0.1         # own heartbeat, s (1 ms ..= 60 s)
//! # heartbeat_timeout_s = 0.5      # controller heartbeat silence that faults the node; off by default
//! safe_stop_ramp_v_per_s = 1000.0  # ramp rate to the rest voltage, V/s
//! # rest_voltage_v = 25.0          # default: k·x₀ of each axis (holds home)
//! # voltage_min_v = -20.0          # default: the stage's amplifier range
//! # voltage_max_v = 120.0
//! # slew_limit_v_per_s = 1e5       # output slew limit; off by default
//! start_operational = false        # true: skip pre-operational (no NMT start needed)
//! packed_readings = false          # true: one CAN FD PACKED_READINGS frame per SYNC
//! on_id_collision = "stop"         # a frame on one of the node's own ids from another sender:
//!                                  # "stop" (safe stop while an output is enabled) or "alarm"
//!
//! [sensor]
//! noise_rms_m = 1e-10              # additive white noise, m RMS
//! quantum_m = 1e-10                # quantisation step, m (0 = none)
//! delay_samples = 0                # extra sensor delay, samples
//! seed = 1                         # noise seed (axis i uses seed + i)
//!
//! [physics]
//! model = "coupled"                # "coupled" (rapier) or "uncoupled" (per-axis PEA)
//! mechanism_dt_s = 1e-4            # rapier step, s
//! solver_substeps = 32             # rapier solver substeps (8 with pgs 4: 5× cheaper, 5 nm loop gap)
//! pgs_iterations = 8               # rapier PGS iterations per substep
//! damping_ratio = 0.02             # flexure damping ratio where the URDF gives none
//! rk4_substep_s = 5e-6             # uncoupled model's longest RK4 substep, s (2e-5: 4× cheaper)
//! # transduction_n_per_v = 20.0    # PEA T_em; default effort/(k·stroke) from the URDF
//!
//! [physics.hysteresis]
//! model = "bouc-wen"               # or "none"
//! a_v_per_m = 3e5
//! beta_per_m = 3e4
//! gamma_per_m = 1e4
//!
//! [faults]
//! drop_rate = 0.0                  # probability each reading is not sent, 0..=1
//! drop_seed = 1
//! reading_delay_s = 0.0            # extra delay of every reading, s
//! # silent_after_cycles = 1000     # send nothing at all from this SYNC on
//! # stuck_sensor = { axis = 1, after_cycle = 500 }  # axis holds its reading after that SYNC
//! ```
//!
//! Cycles count the SYNCs the node has handled since it started: the first SYNC is cycle 0.

use axis_control::Num;
use can_driver::{CollisionPolicy, NodeId};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::NodeError;

/// The limit of `node_id`: a stage node's fifth and sixth PDOs and packed frames use the ids
/// of node id + 64 (`can_driver::ids`).
const STAGE_NODE_IDS: &str = "must be within [1, 63] (the fifth and sixth PDOs and the packed frames use the ids of node id + 64)";
use super::physics::NodeHysteresis;

/// Sensor settings (per axis, same for all axes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// RMS of the additive white noise, m. Default 1e-10 (0.1 nm, a capacitive sensor at kHz
    /// bandwidth).
    pub noise_rms_m: f64,
    /// Quantisation step, m; 0 for none. Default 1e-10 (20 bits over 100 µm).
    pub quantum_m: f64,
    /// Samples between measuring and delivering. Default 0.
    pub delay_samples: usize,
    /// Noise seed; axis i uses `seed + i`. Default 1.
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            noise_rms_m: 1e-10,
            quantum_m: 1e-10,
            delay_samples: 0,
            seed: 1,
        }
    }
}

/// Which physics model the node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PhysicsModel {
    /// PEAs on the rapier mechanism ([`super::physics::CoupledStage`]). The default.
    #[default]
    Coupled,
    /// Independent per-axis PEA (8) ([`super::physics::UncoupledStage`]).
    Uncoupled,
}

/// Physics settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// The model. Default coupled.
    pub model: PhysicsModel,
    /// Rapier step of the coupled model, s. Default 1e-4.
    pub mechanism_dt_s: f64,
    /// Rapier solver substeps per step. Default 32 (loop gap 0.04 nm). Measured on the shipped
    /// stage (debug build, 2 kHz cycle = 5 steps): 32 × 8 costs ≈ 1.9 ms per cycle; 8 × 4
    /// ≈ 0.34 ms with a 5 nm loop gap and axis positions within 0.01 nm of 32 × 8.
    pub solver_substeps: usize,
    /// Rapier PGS iterations per substep. Default 8.
    pub pgs_iterations: usize,
    /// Damping ratio of flexures without URDF damping. Default 0.02.
    pub damping_ratio: f64,
    /// Longest RK4 substep of the uncoupled model, s. Default 5e-6 (ω·h = 0.16 for the
    /// paper's ω_n = 31 623 rad/s). 2e-5 (ω·h = 0.63) costs a quarter and stays within 6 nm of
    /// the default on a 20 µm step and ramp (`tests/node_physics.rs`): real time under
    /// emulation.
    pub rk4_substep_s: f64,
    /// PEA transduction ratio T_em, N/V; default `effort / (k·stroke)` from the URDF.
    pub transduction_n_per_v: Option<f64>,
    /// Hysteresis of every PEA. Default Bouc-Wen with the `models` defaults.
    pub hysteresis: NodeHysteresis,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            model: PhysicsModel::Coupled,
            mechanism_dt_s: 1e-4,
            solver_substeps: 32,
            pgs_iterations: 8,
            damping_ratio: 0.02,
            rk4_substep_s: 5e-6,
            transduction_n_per_v: None,
            hysteresis: NodeHysteresis::default(),
        }
    }
}

/// A sensor that stops updating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StuckSensor {
    /// The axis, 0-based.
    pub axis: u8,
    /// Last cycle whose reading is fresh; later readings repeat it.
    pub after_cycle: u64,
}

/// Fault injection. Default: none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Probability that one reading frame is not sent, 0..=1. Its sequence number is used up,
    /// so the controller sees a gap. Default 0.
    pub drop_rate: f64,
    /// Seed of the drop draws. Default 1.
    pub drop_seed: u64,
    /// Extra delay of every reading frame, s (≥ 0, ≤ 1). Default 0.
    pub reading_delay_s: f64,
    /// From this cycle on the node sends nothing (no readings, heartbeats, EMCY or SDO responses).
    pub silent_after_cycles: Option<u64>,
    /// A sensor that holds its value after a cycle.
    pub stuck_sensor: Option<StuckSensor>,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_rate: 0.0,
            drop_seed: 1,
            reading_delay_s: 0.0,
            silent_after_cycles: None,
            stuck_sensor: None,
        }
    }
}

/// The node's configuration (see the module docs for the TOML form and the defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeConfig {
    /// CANopen node id, 1..=63 (the fifth and sixth PDOs and packed frames use the ids of
    /// node id + 64). Default 1.
    pub node_id: u8,
    /// Expected SYNC rate, Hz (1 ..= 100 000); the watchdog counts periods of it. Default 2000.
    pub loop_rate_hz: f64,
    /// Command silence, in loop periods, after which the node safe-stops (≥ 1). Default 10.
    pub command_watchdog_periods: u32,
    /// Heartbeat period, s (1 ms ..= 60 s). Default 0.1.
    pub heartbeat_period_s: f64,
    /// Controller heartbeat silence after which the node faults, s; `None` = not watched.
    /// Default `None`.
    pub heartbeat_timeout_s: Option<f64>,
    /// Ramp rate of a safe stop (and of the watchdog's ramp), V/s (> 0). Default 1000.
    pub safe_stop_ramp_v_per_s: f64,
    /// Rest voltage of every axis, V; `None` = `k·x₀` per axis, which holds home. Default `None`.
    pub rest_voltage_v: Option<f64>,
    /// Lowest amplifier output, V; `None` = the stage's `voltage_min_v`. Default `None`.
    pub voltage_min_v: Option<f64>,
    /// Highest amplifier output, V; `None` = the stage's `voltage_max_v`. Default `None`.
    pub voltage_max_v: Option<f64>,
    /// Output slew limit, V/s; `None` = unlimited. Default `None`.
    pub slew_limit_v_per_s: Option<f64>,
    /// Go to operational right after boot, without waiting for NMT start. Default false.
    pub start_operational: bool,
    /// Answer SYNC with one CAN FD `PACKED_READINGS` frame instead of one `AXIS_READING` per
    /// axis (needs an FD transport). Packed commands are accepted either way. Default false.
    pub packed_readings: bool,
    /// What a frame on one of the node's own transmit ids, from another sender, does: EMCY
    /// `0x8150` either way, and with [`CollisionPolicy::SafeStop`] while an output is enabled
    /// the communication-error reaction (every axis latched in Fault and ramped to rest, the
    /// NMT state `0x1029:01` names). Default [`CollisionPolicy::SafeStop`] (`"stop"`).
    #[serde(
        serialize_with = "policy_to_name",
        deserialize_with = "policy_from_name"
    )]
    pub on_id_collision: CollisionPolicy,
    /// Sensors.
    pub sensor: SensorConfig,
    /// Physics.
    pub physics: PhysicsConfig,
    /// Fault injection.
    pub faults: FaultConfig,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            node_id: 1,
            loop_rate_hz: 2000.0,
            command_watchdog_periods: 10,
            heartbeat_period_s: 0.1,
            heartbeat_timeout_s: None,
            safe_stop_ramp_v_per_s: 1000.0,
            rest_voltage_v: None,
            voltage_min_v: None,
            voltage_max_v: None,
            slew_limit_v_per_s: None,
            start_operational: false,
            packed_readings: false,
            on_id_collision: CollisionPolicy::SafeStop,
            sensor: SensorConfig::default(),
            physics: PhysicsConfig::default(),
            faults: FaultConfig::default(),
        }
    }
}

fn policy_to_name<S: Serializer>(p: &CollisionPolicy, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(p.name())
}

fn policy_from_name<'de, D: Deserializer<'de>>(d: D) -> Result<CollisionPolicy, D::Error> {
    let name = String::deserialize(d)?;
    name.parse()
        .map_err(|e: String| serde::de::Error::custom(format!("on_id_collision: {e}")))
}

fn bad(field: &'static str, value: impl std::fmt::Display, limit: &str) -> NodeError {
    NodeError::Config {
        field,
        value: value.to_string(),
        limit: limit.to_string(),
    }
}

fn check_range(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), NodeError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        let limit = if v < lo { lo } else { hi };
        Err(bad(
            field,
            Num::beside(v, limit),
            &format!("must be within [{}, {}]", Num::new(lo), Num::new(hi)),
        ))
    }
}

fn check_positive(field: &'static str, v: f64) -> Result<(), NodeError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, Num::new(v), "must be a finite number > 0"))
    }
}

impl NodeConfig {
    /// Parses TOML text and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, NodeError> {
        let c: Self = toml::from_str(text).map_err(|e| NodeError::ConfigParse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every field against its limits; the error names the field, the value and the
    /// limit. Limits that depend on the stage (axis count, amplifier range) are checked when
    /// the node is built.
    pub fn validate(&self) -> Result<(), NodeError> {
        if !(1..=NodeId::MAX_STAGE).contains(&self.node_id) {
            return Err(bad("node_id", self.node_id, STAGE_NODE_IDS));
        }
        check_range("loop_rate_hz", self.loop_rate_hz, 1.0, 100_000.0)?;
        if self.command_watchdog_periods == 0 {
            return Err(bad("command_watchdog_periods", 0, "must be >= 1"));
        }
        check_range("heartbeat_period_s", self.heartbeat_period_s, 1e-3, 60.0)?;
        if let Some(t) = self.heartbeat_timeout_s {
            check_range("heartbeat_timeout_s", t, 1e-3, 60.0)?;
        }
        check_range(
            "safe_stop_ramp_v_per_s",
            self.safe_stop_ramp_v_per_s,
            0.01,
            1e7,
        )?;
        for (field, v) in [
            ("rest_voltage_v", self.rest_voltage_v),
            ("voltage_min_v", self.voltage_min_v),
            ("voltage_max_v", self.voltage_max_v),
        ] {
            if let Some(v) = v {
                check_range(field, v, -500.0, 500.0)?;
            }
        }
        if let (Some(lo), Some(hi)) = (self.voltage_min_v, self.voltage_max_v)
            && lo >= hi
        {
            return Err(bad(
                "voltage_min_v",
                lo,
                &format!("must be below voltage_max_v = {hi}"),
            ));
        }
        if let Some(s) = self.slew_limit_v_per_s {
            check_range("slew_limit_v_per_s", s, 0.01, 1e7)?;
        }
        let s = &self.sensor;
        check_range("sensor.noise_rms_m", s.noise_rms_m, 0.0, 1e-3)?;
        check_range("sensor.quantum_m", s.quantum_m, 0.0, 1e-3)?;
        if s.delay_samples > 8 {
            return Err(bad("sensor.delay_samples", s.delay_samples, "must be <= 8"));
        }
        let p = &self.physics;
        check_range("physics.mechanism_dt_s", p.mechanism_dt_s, 1e-7, 1e-2)?;
        check_range("physics.damping_ratio", p.damping_ratio, 0.0, 10.0)?;
        check_range("physics.rk4_substep_s", p.rk4_substep_s, 1e-8, 5e-5)?;
        for (field, n) in [
            ("physics.solver_substeps", p.solver_substeps),
            ("physics.pgs_iterations", p.pgs_iterations),
        ] {
            if !(1..=256).contains(&n) {
                return Err(bad(field, n, "must be within [1, 256]"));
            }
        }
        if let Some(t) = p.transduction_n_per_v {
            check_positive("physics.transduction_n_per_v", t)?;
        }
        if let NodeHysteresis::BoucWen(b) = p.hysteresis {
            check_range("physics.hysteresis.a_v_per_m", b.a_v_per_m, 0.0, 1e9)?;
            check_range("physics.hysteresis.beta_per_m", b.beta_per_m, -1e9, 1e9)?;
            check_range("physics.hysteresis.gamma_per_m", b.gamma_per_m, -1e9, 1e9)?;
            if b.a_v_per_m > 0.0 && b.beta_per_m + b.gamma_per_m <= 0.0 {
                return Err(bad(
                    "physics.hysteresis.beta_per_m",
                    b.beta_per_m,
                    "beta_per_m + gamma_per_m must be > 0 so that |h| stays bounded",
                ));
            }
        }
        let f = &self.faults;
        check_range("faults.drop_rate", f.drop_rate, 0.0, 1.0)?;
        check_range("faults.reading_delay_s", f.reading_delay_s, 0.0, 1.0)?;
        Ok(())
    }

    /// The command watchdog timeout, s: `command_watchdog_periods / loop_rate_hz`.
    pub fn command_watchdog_s(&self) -> f64 {
        f64::from(self.command_watchdog_periods) / self.loop_rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module docs' example, with its optional lines enabled.
    const EXAMPLE: &str = r#"
node_id = 1
loop_rate_hz = 2000.0
command_watchdog_periods = 10
heartbeat_period_s = 0.1
heartbeat_timeout_s = 0.5
safe_stop_ramp_v_per_s = 1000.0
rest_voltage_v = 25.0
voltage_min_v = -20.0
voltage_max_v = 120.0
slew_limit_v_per_s = 1e5
start_operational = false
packed_readings = false

[sensor]
noise_rms_m = 1e-10
quantum_m = 1e-10
delay_samples = 0
seed = 1

[physics]
model = "coupled"
mechanism_dt_s = 1e-4
solver_substeps = 32
pgs_iterations = 8
damping_ratio = 0.02
rk4_substep_s = 5e-6
transduction_n_per_v = 20.0

[physics.hysteresis]
model = "bouc-wen"
a_v_per_m = 3e5
beta_per_m = 3e4
gamma_per_m = 1e4

[faults]
drop_rate = 0.0
drop_seed = 1
reading_delay_s = 0.0
silent_after_cycles = 1000
stuck_sensor = { axis = 1, after_cycle = 500 }
"#;

    #[test]
    fn the_documented_example_parses_and_the_defaults_are_the_documented_ones() {
        let c = NodeConfig::from_toml_str(EXAMPLE).expect("example");
        assert_eq!(c.physics.transduction_n_per_v, Some(20.0));
        assert_eq!(
            c.faults.stuck_sensor,
            Some(StuckSensor {
                axis: 1,
                after_cycle: 500
            })
        );
        let d = NodeConfig::from_toml_str("").expect("empty");
        assert_eq!(d, NodeConfig::default());
        assert_eq!(d.command_watchdog_s(), 10.0 / 2000.0);
        let none =
            NodeConfig::from_toml_str("[physics.hysteresis]\nmodel = \"none\"\n").expect("none");
        assert_eq!(none.physics.hysteresis, NodeHysteresis::None);
    }

    /// The node's defaults are the ones its object dictionary (and so its EDS) publishes.
    #[test]
    fn the_defaults_are_the_object_dictionarys() {
        use can_driver::dictionary::{Dictionary, Value};
        let c = NodeConfig::default();
        let d = Dictionary::node(3).expect("three axes");
        let default = |index: u16, sub: u8| d.entry(index, sub).map(|e| e.default.clone());
        assert_eq!(
            default(0x5000, 0),
            Some(Value::Integer(c.loop_rate_hz as i64))
        );
        let watchdog_us = (c.command_watchdog_s() * 1e6).round() as i64;
        assert_eq!(default(0x5001, 0), Some(Value::Integer(watchdog_us)));
        let heartbeat_ms = (c.heartbeat_period_s * 1e3).round() as i64;
        assert_eq!(default(0x1017, 0), Some(Value::Integer(heartbeat_ms)));
        assert_eq!(
            default(0x1006, 0),
            Some(Value::Integer((1e6 / c.loop_rate_hz) as i64))
        );
        assert_eq!(c.heartbeat_timeout_s, None);
        assert_eq!(default(0x1016, 1), Some(Value::Integer(0)));
        let ramp = (c.safe_stop_ramp_v_per_s * 100.0).round() as i64;
        for axis in 0..3 {
            let index = can_driver::dictionary::axis_index(0x2002, axis);
            assert_eq!(default(index, 4), Some(Value::Integer(ramp)));
        }
    }

    #[test]
    fn errors_name_field_value_and_limit() {
        let e = NodeConfig::from_toml_str("[sensor]\nnoise_rms_m = -1.0\n").expect_err("neg");
        assert_eq!(
            e.to_string(),
            "node config: `sensor.noise_rms_m` = -1 must be within [0, 0.001]"
        );
        let e = NodeConfig::from_toml_str("[faults]\nstuck = 3\n").expect_err("unknown");
        assert!(e.to_string().contains("unknown field `stuck`"), "{e}");
        let e = NodeConfig::from_toml_str("node_id = 0\n").expect_err("id");
        assert!(e.to_string().contains("`node_id` = 0"), "{e}");
        // 63 is the last stage node id; 64 would put its PDOs on no node's ids.
        assert!(NodeConfig::from_toml_str("node_id = 63\n").is_ok());
        let e = NodeConfig::from_toml_str("node_id = 64\n").expect_err("id");
        assert!(
            e.to_string()
                .contains("`node_id` = 64 must be within [1, 63]"),
            "{e}"
        );
    }
}
