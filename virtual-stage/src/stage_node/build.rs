//! Building a node from a stage and its configuration: the drives (each axis's amplifier
//! range and rest voltage) and the physics of a planar stage, each axis's amplifier and
//! sensor, and the checks that the physics, the drives and the config agree on the axes.

use can_driver::{AxisIndex, MAX_AXES, Transport};
use manipulator::mechanism::{DynamicsConfig, SolverConfig};
use manipulator::stage::PlanarStage;
use models::sensor::{Sensor, SensorSpec};

use super::amplifiers::{Amplifier, AxisDrive};
use crate::NodeError;
use crate::config::{NodeConfig, PhysicsConfig, PhysicsModel};
use crate::physics::{CoupledConfig, CoupledStage, PeaAxis, StagePhysics, UncoupledStage};

/// The amplifiers of a planar stage: range from `<flexstage:actuator>`, rest voltage from the
/// config or `k·x₀` (the voltage that holds home).
pub fn drives_for_stage(stage: &PlanarStage, config: &NodeConfig) -> Vec<AxisDrive> {
    stage
        .legs
        .iter()
        .zip(PeaAxis::from_stage(stage))
        .map(|(leg, pea)| AxisDrive {
            hardware_min_v: leg.drive.voltage_min_v,
            hardware_max_v: leg.drive.voltage_max_v,
            rest_voltage_v: config
                .rest_voltage_v
                .unwrap_or_else(|| pea.home_voltage_v()),
        })
        .collect()
}

/// The physics the config asks for, on a planar stage.
pub fn physics_for_stage(
    stage: &PlanarStage,
    config: &PhysicsConfig,
) -> Result<Box<dyn StagePhysics>, NodeError> {
    Ok(match config.model {
        PhysicsModel::Uncoupled => Box::new(
            UncoupledStage::for_stage(stage, config.hysteresis)
                .with_max_substep(config.rk4_substep_s),
        ),
        PhysicsModel::Coupled => Box::new(CoupledStage::new(
            stage,
            &CoupledConfig {
                dynamics: DynamicsConfig {
                    solver: SolverConfig {
                        substeps: config.solver_substeps,
                        pgs_iterations: config.pgs_iterations,
                    },
                    dt_s: config.mechanism_dt_s,
                    damping_ratio: config.damping_ratio,
                },
                transduction_n_per_v: config.transduction_n_per_v,
                hysteresis: config.hysteresis,
            },
        )?),
    })
}

/// The axis count of the physics and the drives agree and are within [1, `MAX_AXES`]; the
/// stuck sensor is one of them; packed readings have a CAN FD transport.
pub(crate) fn check_axes<T: Transport>(
    config: &NodeConfig,
    n: usize,
    drives: usize,
    transport: &T,
) -> Result<(), NodeError> {
    if n == 0 || n > MAX_AXES || drives != n {
        return Err(NodeError::Config {
            field: "axes",
            value: format!("{n} (physics), {drives} (drives)"),
            limit: format!("must agree and be within [1, {MAX_AXES}]"),
        });
    }
    if let Some(s) = config.faults.stuck_sensor
        && usize::from(s.axis) >= n
    {
        return Err(NodeError::Config {
            field: "faults.stuck_sensor.axis",
            value: s.axis.to_string(),
            limit: format!("must be below the axis count {n}"),
        });
    }
    if config.packed_readings && !transport.supports_fd() {
        return Err(NodeError::Config {
            field: "packed_readings",
            value: "true".into(),
            limit: format!(
                "needs a CAN FD transport; {} is classical",
                transport.name()
            ),
        });
    }
    Ok(())
}

/// Each axis's amplifier (from its drive and the config) and sensor (seeded per axis, starting
/// at the physics' position), in axis order.
pub(crate) fn amplifiers_and_sensors<P: StagePhysics>(
    physics: &P,
    drives: &[AxisDrive],
    config: &NodeConfig,
) -> Result<(Vec<Amplifier>, Vec<Sensor>), NodeError> {
    let mut amplifiers = Vec::with_capacity(drives.len());
    let mut sensors = Vec::with_capacity(drives.len());
    for (i, (d, index)) in drives.iter().zip(AxisIndex::all()).enumerate() {
        amplifiers.push(Amplifier::new(index, d, config)?);
        let spec = SensorSpec {
            noise_rms_m: config.sensor.noise_rms_m,
            quantum_m: config.sensor.quantum_m,
            delay_samples: config.sensor.delay_samples,
            seed: config.sensor.seed.wrapping_add(i as u64),
        };
        let sensor = Sensor::new(spec, physics.position_m(i))
            .map_err(|e| NodeError::Sensor(e.to_string()))?;
        sensors.push(sensor);
    }
    Ok((amplifiers, sensors))
}
