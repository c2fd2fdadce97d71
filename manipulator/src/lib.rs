//! flexstage's host side: the stage from URDF ([`stage`]), its kinematics ([`kinematics`]) and
//! rapier mechanism ([`mechanism`]), the tool-space planner ([`planner`]) and the controller
//! runtime that drives a stage over CAN ([`runtime`]). The runtime still records its run
//! through [`output_dir`] and [`plot`]; both move to the `flexstage` crate with the recorder.
#![warn(missing_docs)]

pub mod kinematics;
pub mod mechanism;
pub mod output_dir;
pub mod planner;
pub mod plot;
pub mod runtime;
pub mod stage;
