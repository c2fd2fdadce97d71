//! The demo's closed loop ([`flexstage::cosim`]): the production node and controller in one
//! process over the in-process bus, called as a library function.

use std::io::{self, Write};
use std::path::Path;
use std::sync::{Arc, Mutex};

use flexstage::cli::load_stage;
use flexstage::cosim::{CoSim, CoSimConfig, co_simulate};
use manipulator::planner::Plan;
use manipulator::runtime::RunStreams;
use virtual_stage::PhysicsModel;

/// The demo's default setup: the shipped 50 µm plan on the embedded stage.
fn demo_config() -> CoSimConfig {
    let plan = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/plans/quintic_50um.toml");
    CoSimConfig::new(
        load_stage("--stage", None).unwrap(),
        Plan::from_file(&plan).unwrap(),
    )
}

/// A stream whose bytes the test reads back.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Captured {
    fn text(&self) -> String {
        String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
    }
}

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn demo_closes_the_loop_over_the_in_process_bus() {
    for physics in [PhysicsModel::Uncoupled, PhysicsModel::Coupled] {
        let mut config = demo_config();
        config.node.physics.model = physics;
        let candump = Captured::default();
        let streams = RunStreams {
            trace: Box::new(io::sink()),
            candump: Box::new(candump.clone()),
        };
        let run = co_simulate(config, streams).unwrap();
        let s = &run.record.summary;
        assert_eq!(s.stop_reason, "completed");
        assert_eq!(s.missed_cycles, 0);
        // The shipped 50 µm plan at 2 kHz meets the product's goals: tool-space error at most
        // 500 nm while moving and 2 nm at rest (measured: 264 nm / 0.37 nm coupled).
        let moving = s.tool_moving_max_abs_error_m.unwrap();
        let rest = s.tool_rest_max_abs_error_m.unwrap();
        assert!(moving <= 500e-9, "{physics:?}: moving {moving}");
        assert!(rest <= 2e-9, "{physics:?}: rest {rest}");
        assert!(
            candump.text().lines().count() > 2000,
            "every frame is logged"
        );
    }
}

#[test]
fn the_hysteresis_slope_bound_refuses_a_rate_the_virtual_stage_shows_to_diverge() {
    // The paper's box (±50 %, no slope bound, 200 Hz target) at 1.5 kHz: the per-axis check
    // accepts it, and the coupled stage with Bouc-Wen hysteresis diverges.
    let paper_box = |slope_fraction: f64| {
        let mut config = demo_config();
        let c = &mut config.controller;
        c.rate_hz = 1500.0;
        c.law.dm_fraction = 0.5;
        c.law.db_fraction = 0.5;
        c.law.dk_fraction = 0.5;
        c.law.target.omega_n_rad_s = 2.0 * std::f64::consts::PI * 200.0;
        c.sampling.disturbance_jerk_psd = 50.0;
        c.law.dvh_slope_fraction = slope_fraction;
        config
    };
    let run = co_simulate(paper_box(0.0), RunStreams::discard()).unwrap();
    let s = &run.record.summary;
    assert!(!s.completed);
    assert!(
        s.stop_reason.contains("tracking error"),
        "{}",
        s.stop_reason
    );
    // With the hysteresis slope of the default law the check refuses it before motion.
    let err = format!("{:#}", CoSim::new(paper_box(0.9)).unwrap_err());
    assert!(
        err.contains("refused before motion") && err.contains("spectral radius"),
        "{err}"
    );
}
