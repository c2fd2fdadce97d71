//! `flexstage sim`'s configuration handling (the TOML file and the command-line overrides).

use clap::Parser;
use flexstage::cli::sim;
use virtual_stage::{NodeConfig, PhysicsModel, StuckSensor};

#[derive(Debug, Parser)]
struct Cli {
    #[command(flatten)]
    sim: sim::SimArgs,
}

fn args(extra: &[&str]) -> sim::SimArgs {
    let mut v = vec!["flexstage-sim"];
    if !extra.contains(&"--iface") {
        v.extend_from_slice(&["--iface", "vcan0"]);
    }
    v.extend_from_slice(extra);
    Cli::try_parse_from(v).expect("args").sim
}

fn write_config(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("flexstage-node-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

#[test]
fn defaults_without_a_file() {
    let c = sim::load_config(&args(&[])).expect("config");
    assert_eq!(c, NodeConfig::default());
}

#[test]
fn the_file_and_the_flags_combine() {
    let p = write_config(
        "ok.toml",
        "node_id = 3\nloop_rate_hz = 5000.0\n[sensor]\nnoise_rms_m = 0.0\n[physics]\nmodel = \"uncoupled\"\n[physics.hysteresis]\nmodel = \"none\"\n[faults]\nstuck_sensor = { axis = 2, after_cycle = 9 }\n",
    );
    let path = p.to_string_lossy().to_string();
    let c = sim::load_config(&args(&[
        "--config",
        &path,
        "--drop-rate",
        "0.1",
        "--stuck-sensor",
        "1:50",
    ]))
    .expect("config");
    assert_eq!(c.node_id, 3);
    assert_eq!(c.loop_rate_hz, 5000.0);
    assert_eq!(c.physics.model, PhysicsModel::Uncoupled);
    assert_eq!(c.faults.drop_rate, 0.1);
    assert_eq!(
        c.faults.stuck_sensor,
        Some(StuckSensor {
            axis: 1,
            after_cycle: 50
        })
    );
}

#[test]
fn errors_name_the_field_the_value_and_the_limit() {
    let p = write_config("unknown.toml", "[faults]\ndrop_rat = 0.5\n");
    let e = sim::load_config(&args(&["--config", &p.to_string_lossy()])).expect_err("unknown");
    let msg = format!("{e:#}");
    assert!(msg.contains("drop_rat"), "{msg}");
    let p = write_config("range.toml", "heartbeat_period_s = 120.0\n");
    let msg = format!(
        "{:#}",
        sim::load_config(&args(&["--config", &p.to_string_lossy()])).expect_err("range")
    );
    assert!(
        msg.contains("heartbeat_period_s") && msg.contains("120") && msg.contains("60"),
        "{msg}"
    );
    let msg = format!(
        "{:#}",
        sim::load_config(&args(&["--drop-rate", "1.5"])).expect_err("flag")
    );
    assert!(
        msg.contains("faults.drop_rate") && msg.contains("1.5") && msg.contains("[0, 1]"),
        "{msg}"
    );
    assert!(Cli::try_parse_from(["x", "--iface", "v", "--stuck-sensor", "1"]).is_err());
    assert!(Cli::try_parse_from(["x", "--iface", "v", "--physics", "magic"]).is_err());
}

#[test]
fn a_missing_interface_is_a_clear_error() {
    let e = sim::run(&args(&["--iface", "nosuchcan9", "--physics", "uncoupled"]))
        .expect_err("no iface");
    let msg = format!("{e:#}");
    assert!(msg.contains("nosuchcan9"), "{msg}");
}
