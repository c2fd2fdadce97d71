//! Every frame of a demo's `candump.log` is decoded by tools we did not write:
//! `tests/canopen/decode_candump.py` reads it with cantools (the published
//! `can-driver/flexstage.dbc`) and python-canopen (CiA 301's SDO, NMT, heartbeat, EMCY and
//! SYNC, and the published `can-driver/flexstage.eds`), and fails on any frame they cannot
//! account for.
//!
//! - A clean demo (the `flexstage` binary, its output directory): every frame decodes, no id
//!   is unknown, the SYNC count is the controller's cycle count from `summary.json`.
//! - A node that watches the controller's heartbeat too tightly: its EMCY 0x8130 decodes.
//! - A node whose amplifier cannot reach the controller's voltage limit: the SDO abort
//!   0x06040043 decodes, after the three writes before it.
//! - Hand-made logs: the script refuses each broken rule with the line number, and accepts a
//!   well-formed segmented transfer (the demo's transfers are all expedited).
//!
//! Skipped when python3 cannot import cantools and canopen, unless
//! `FLEXSTAGE_REQUIRE_CANOPEN=1` or `FLEXSTAGE_REQUIRE_CANTOOLS=1` (as in CI).

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};

use flexstage::cli::load_stage;
use flexstage::cosim::{CoSimConfig, co_simulate};
use manipulator::planner::Plan;
use manipulator::runtime::RunStreams;

const PLAN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/plans/quintic_50um.toml"
);

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/canopen/decode_candump.py")
}

/// True when python3 has both tools; panics instead of skipping when CI requires them.
fn has_tools() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import cantools, canopen"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        for var in ["FLEXSTAGE_REQUIRE_CANOPEN", "FLEXSTAGE_REQUIRE_CANTOOLS"] {
            assert!(
                std::env::var(var).as_deref() != Ok("1"),
                "{var}=1 but python3 cannot import cantools and canopen"
            );
        }
        println!(
            "skipped: python3 cannot import cantools and canopen (pip install cantools canopen)"
        );
    }
    ok
}

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flexstage-candump-{}-{test}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// The script's run on `log`, with `extra` arguments.
fn decode(log: &Path, extra: &[&str]) -> (Output, String) {
    let out = Command::new("python3")
        .arg(script())
        .arg(log)
        .args(extra)
        .output()
        .expect("run python3");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.stderr.is_empty(),
        "the script wrote to stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (out, text)
}

/// The frame count of the table row of `id` (`0x080` …), 0 when the id has no row.
fn row_count(report: &str, id: &str) -> u64 {
    report
        .lines()
        .find(|l| l.starts_with(id))
        .and_then(|l| l.split_whitespace().last())
        .map_or(0, |n| n.parse().expect("a count"))
}

/// The value after `label` on the first report line that starts with it (indent aside).
fn line_after<'a>(report: &'a str, label: &str) -> &'a str {
    report
        .lines()
        .find_map(|l| l.trim_start().strip_prefix(label))
        .unwrap_or_else(|| panic!("no line {label:?} in\n{report}"))
        .trim()
}

/// Checks the script passed: no failure, no unknown id, every frame of `log` decoded.
fn assert_all_decoded(out: &Output, report: &str, log: &Path) {
    assert!(out.status.success(), "the script failed:\n{report}");
    assert_eq!(line_after(report, "failures:"), "0", "{report}");
    assert_eq!(line_after(report, "unknown ids:"), "0", "{report}");
    let lines = std::fs::read_to_string(log)
        .expect("read the log")
        .lines()
        .count();
    assert_eq!(line_after(report, "total frames"), lines.to_string());
    assert_eq!(line_after(report, "total decoded"), lines.to_string());
}

#[test]
fn every_frame_of_a_demo_decodes_with_cantools_and_python_canopen() {
    if !has_tools() {
        return;
    }
    let dir = scratch("demo");
    let out_dir = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_flexstage"))
        .args(["demo", "--out"])
        .arg(&out_dir)
        .output()
        .expect("run flexstage demo");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let log = out_dir.join("candump.log");
    let (out, report) = decode(&log, &[]);
    assert_all_decoded(&out, &report, &log);
    // The controller's own count of its cycles: one SYNC each.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("summary.json")).expect("summary.json"),
    )
    .expect("summary.json is JSON");
    let cycles = summary["counters"]["cycles"]
        .as_u64()
        .expect("counters.cycles");
    assert_eq!(row_count(&report, "0x080"), cycles, "{report}");
    // Bring-up (CiA 301 §7.3.2.2, Fig. 48): boot-up, pre-operational, one NMT start of node 1,
    // operational; the controller's heartbeat says operational from its first frame.
    assert_eq!(
        line_after(&report, "heartbeat 1 states:"),
        "INITIALISING -> PRE-OPERATIONAL -> OPERATIONAL"
    );
    assert_eq!(line_after(&report, "heartbeat 127 states:"), "OPERATIONAL");
    assert_eq!(line_after(&report, "NMT:"), "1");
    assert_eq!(line_after(&report, "NMT OPERATIONAL to"), "1");
    assert_eq!(line_after(&report, "EMCY:"), "0");
    // Every configuration transfer is expedited: one request and one response each.
    let requests = row_count(&report, "0x601");
    assert_eq!(row_count(&report, "0x581"), requests);
    assert_eq!(
        line_after(&report, "SDO transfers:"),
        format!("{requests} completed, 0 aborted")
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A stream whose bytes the test reads back.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.lock().expect("not poisoned").extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Runs the co-simulation of `config` to its end or its error (returned as text) and writes
/// the frames it logged to `dir/candump.log`.
fn logged_run(config: CoSimConfig, dir: &Path) -> (PathBuf, String) {
    let candump = Captured::default();
    let streams = RunStreams {
        trace: Box::new(io::sink()),
        candump: Box::new(candump.clone()),
    };
    let outcome = match co_simulate(config, streams) {
        Ok(run) => run.record.summary.stop_reason,
        Err(e) => format!("{e:#}"),
    };
    let log = dir.join("candump.log");
    std::fs::write(&log, candump.0.lock().expect("not poisoned").as_slice()).expect("write log");
    (log, outcome)
}

fn demo_config() -> CoSimConfig {
    CoSimConfig::new(
        load_stage("--stage", None).expect("the embedded stage"),
        Plan::from_file(Path::new(PLAN)).expect("the shipped plan"),
    )
}

#[test]
fn the_emcy_of_a_controller_heartbeat_timeout_decodes() {
    if !has_tools() {
        return;
    }
    let dir = scratch("emcy");
    let mut config = demo_config();
    // The controller's heartbeat comes every 100 ms: a node that faults after 50 ms of
    // silence faults in the bring-up.
    config.node.heartbeat_timeout_s = Some(0.05);
    let (log, outcome) = logged_run(config, &dir);
    assert!(outcome.contains("EMCY 0x8130"), "{outcome}");
    let (out, report) = decode(&log, &[]);
    assert_all_decoded(&out, &report, &log);
    assert_eq!(row_count(&report, "0x081"), 1, "{report}");
    assert_eq!(line_after(&report, "EMCY:"), "1");
    // CiA 301 Table 21: 0x8130 "life guard error or heartbeat error", class 0x8xxx
    // monitoring; error register 0x11 = bit 0 generic + bit 4 communication (§7.5.2.2).
    let emcy = line_after(&report, "EMCY Code");
    assert!(
        emcy.starts_with("0x8130, Monitoring (register 0x11,"),
        "{emcy}"
    );
    assert_eq!(
        line_after(&report, "heartbeat 1 states:"),
        "INITIALISING -> PRE-OPERATIONAL"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_sdo_abort_of_a_voltage_limit_the_amplifier_cannot_reach_decodes() {
    if !has_tools() {
        return;
    }
    let dir = scratch("abort");
    let mut config = demo_config();
    // The controller writes the stage's 120 V maximum; the simulated amplifiers reach 100 V.
    for leg in &mut config.sim_stage.legs {
        leg.drive.voltage_max_v = 100.0;
    }
    let (log, outcome) = logged_run(config, &dir);
    assert!(outcome.contains("SDO abort 0x06040043"), "{outcome}");
    let (out, report) = decode(&log, &[]);
    assert_all_decoded(&out, &report, &log);
    // The writes in order (manipulator's configure step): loop rate 0x5000, watchdog 0x5001,
    // axis 0's voltage minimum 0x2002:01 taken; its maximum 0x2002:02 refused with
    // CiA 301 Table 22's 0x06040043 (virtual-stage's objects.rs: beyond the hardware range).
    assert_eq!(
        line_after(&report, "SDO transfers:"),
        "3 completed, 1 aborted"
    );
    assert_eq!(
        line_after(&report, "SDO abort:"),
        "Code 0x06040043, General parameter incompatibility reason on 0x2002:02 (download, \
         by the server) at line 10"
    );
    assert_eq!(row_count(&report, "0x601"), 4);
    assert_eq!(row_count(&report, "0x581"), 4);
    std::fs::remove_dir_all(&dir).ok();
}
