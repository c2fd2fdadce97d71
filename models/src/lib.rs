#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
// Index loops over small fixed-size matrices read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod field;
pub mod hysteresis;
pub mod integrate;
pub mod pea;
pub mod reproduce;
pub mod scenario;
pub mod sensor;
pub mod trajectory;
