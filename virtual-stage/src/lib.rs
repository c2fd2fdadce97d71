//! The virtual stage node: a stage that behaves on the CAN bus as a real one would.
//!
//! - [`physics`]: voltages in, actuator positions out. [`physics::UncoupledStage`] (per-axis
//!   PEA (8) with Bouc-Wen hysteresis, RK4) and [`physics::CoupledStage`] (the PEAs as force
//!   sources on the legs of the rapier [`manipulator::mechanism::DynamicMechanism`]).
//! - [`config`]: [`NodeConfig`], the TOML node configuration with its defaults and limits.
//! - [`StageNode`]: NMT states, heartbeat, CiA 402 drives, an SDO server over the node's object
//!   dictionary (the configuration channel), SYNC-sampled readings with one sample of command
//!   delay, the command watchdog and fault injection, over any
//!   [`can_driver::Transport`], in simulated time ([`StageNode::poll`]) or in real time
//!   ([`StageNode::run_realtime`]).
//!
//! # Bring-up, as the controller sees it
//!
//! 1. The node sends one boot-up heartbeat (state boot) and enters pre-operational
//!    (unless `start_operational`): SDO writes of the configuration parameters are applied
//!    and answered, SYNCs get no readings.
//! 2. NMT start (to the node or to all) → operational: every SYNC gets one `AXIS_READING` per
//!    axis (or one `PACKED_READINGS` with `packed_readings`), axes still disabled.
//! 3. Each axis walked to Operation enabled by its controlword (`0x6040 + 0x800·a`: Shutdown
//!    `0x0006`, Switch on `0x0007`, Enable operation `0x000F`) → commands for those axes are
//!    taken; each one is applied at the next SYNC. The output starts at the rest voltage (default `k·x₀` = 25 V, which holds
//!    home), so the stage starts at rest at home.
//! 4. The command watchdog arms with the first command after enable.
//!
//! ```no_run
//! use can_driver::{BusConfig, InProcessBus, ManualClock};
//! use virtual_stage::{NodeConfig, StageNode};
//! use manipulator::stage::PlanarStage;
//! use std::time::Duration;
//!
//! let clock = ManualClock::new();
//! let bus = InProcessBus::new(BusConfig::default(), clock.clone())?;
//! let stage = PlanarStage::shipped()?;
//! let mut node = StageNode::for_stage(bus.endpoint(), &stage, NodeConfig::default())?;
//! let period = Duration::from_micros(500);
//! for k in 0..10u32 {
//!     clock.set(period * k);
//!     // … the controller sends SYNC here …
//!     node.poll(period * k)?; // samples, sends readings
//!     // … the controller reads them and sends commands …
//!     node.poll(period * k)?; // stores the commands for SYNC k+1
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod config;
mod error;
pub mod physics;
mod stage_node;

pub use config::{FaultConfig, NodeConfig, PhysicsConfig, PhysicsModel, SensorConfig, StuckSensor};
pub use error::NodeError;
pub use physics::{
    CoupledConfig, CoupledStage, NodeHysteresis, PeaAxis, PeaForceModel, StagePhysics,
    UncoupledStage,
};
pub use stage_node::{
    AxisDrive, NodeStats, SDO_TIMEOUT_S, StageNode, drives_for_stage, physics_for_stage,
};
