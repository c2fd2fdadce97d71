//! flexstage's host side: the stage from URDF ([`stage`]), its kinematics ([`kinematics`]) and
//! rapier mechanism ([`mechanism`]), the tool-space planner ([`planner`]) and the controller
//! runtime that drives a stage over CAN ([`runtime`]). It draws nothing and owns no files: a
//! run streams its record into writers it is given and returns its summary and series.
#![warn(missing_docs)]

pub mod kinematics;
pub mod mechanism;
pub mod planner;
pub mod runtime;
pub mod stage;
