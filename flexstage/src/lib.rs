//! The `flexstage` command line: `demo`, `reproduce`, `plan`, `run`, `sim`, `monitor` and
//! `bus-load` (see [`cli`]), as a library so that tests and benches call the commands'
//! functions directly; the closed-loop co-simulation the demo runs ([`cosim`]) is a library
//! function of its own, which draws and writes nothing.
#![warn(missing_docs)]

pub mod cli;
pub mod cosim;
pub mod output_dir;
pub mod plot;
pub mod run_output;
