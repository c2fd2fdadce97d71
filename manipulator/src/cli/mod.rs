//! The `flexstage` command line.

pub mod can;
pub mod reproduce;
