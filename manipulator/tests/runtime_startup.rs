//! The startup handshake: discovery, configuration, NMT start, enable — and its errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod runtime_common;

use can_driver::{Clock, Message};
use manipulator::runtime::{RunState, RuntimeError};
use runtime_common::{Faults, SHORT_PLAN, classical_1khz, out_dir, rig};

#[test]
fn handshake_configures_starts_and_enables_in_order() {
    let out = out_dir("startup-ok");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    assert_eq!(r.ctl.state(), &RunState::Running);
    let kinds: Vec<&'static str> = r
        .stage
        .rx_frames
        .iter()
        .filter_map(|f| Message::decode(f).ok())
        .filter(|m| !matches!(m, Message::Heartbeat(_)))
        .map(|m| m.kind().name())
        .collect();
    let first_nmt = kinds.iter().position(|k| *k == "NMT").unwrap();
    let first_control = kinds.iter().position(|k| *k == "CONTROL").unwrap();
    let writes = kinds.iter().filter(|k| **k == "CONFIG_WRITE").count();
    // Loop rate, watchdog, and v_min, v_max, safe-stop ramp and rest voltage of three axes.
    assert_eq!(writes, 14);
    // The rest voltage is each law's bias k̂·x₀ = 5e5 V/m · 50 µm, the voltage the node holds
    // when the loop takes over.
    let rest: Vec<f64> = r
        .stage
        .rx_frames
        .iter()
        .filter_map(|f| match Message::decode(f) {
            Ok(Message::ConfigWrite(w)) => match w.parameter {
                can_driver::protocol::Parameter::RestVoltage { voltage_v, .. } => Some(voltage_v),
                _ => None,
            },
            _ => None,
        })
        .collect();
    assert_eq!(rest.len(), 3);
    assert!(rest.iter().all(|v| (v - 25.0).abs() < 1e-6), "{rest:?}");
    assert!(kinds[..first_nmt].iter().all(|k| *k == "CONFIG_WRITE"));
    assert!(first_nmt < first_control);
    assert_eq!(r.stage.enabled.bits(), 0b111);
}

#[test]
fn a_missing_node_is_reported_after_the_discovery_timeout() {
    let out = out_dir("startup-absent");
    let faults = Faults {
        absent: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    assert!(
        matches!(err, RuntimeError::NoHeartbeat { node: 1, .. }),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("no heartbeat from stage node 1 within 3 s")
    );
    // It gave up just after the timeout, not before (simulated time).
    let t = r.clock.now().as_secs_f64();
    assert!((3.0..3.01).contains(&t), "{t}");
}

#[test]
fn a_refused_configuration_names_the_parameter() {
    let out = out_dir("startup-refused");
    let faults = Faults {
        refuse_config: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("LoopRate = 1000 Hz"), "{msg}");
    assert!(msg.contains("out-of-range"), "{msg}");
}

#[test]
fn a_node_that_never_enables_times_out_with_its_state() {
    let out = out_dir("startup-enable");
    let faults = Faults {
        never_enable: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("all axes enabled"), "{msg}");
    assert!(msg.contains("state operational, enabled 0x00"), "{msg}");
}
