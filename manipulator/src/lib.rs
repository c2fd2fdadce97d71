//! flexstage's stage-side crate: the `flexstage` CLI's commands and the pieces they drive.
#![warn(missing_docs)]

pub mod cli;
pub mod kinematics;
pub mod mechanism;
pub mod node;
pub mod output_dir;
pub mod planner;
pub mod plot;
pub mod reproduce;
pub mod runtime;
pub mod stage;
