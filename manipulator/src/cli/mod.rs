//! The `flexstage` command line.

pub mod reproduce;
