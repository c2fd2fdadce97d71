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
//! - The packed CAN FD readings: one PACKED_READINGS frame per SYNC decodes.
//! - Node 5 instead of 1: the same run, every per-node id moved by 4; read as node 1's log,
//!   every frame but NMT, SYNC and the controller's heartbeat is an unknown id.
//! - Hand-made logs: the script refuses each broken rule with the line number, and accepts a
//!   well-formed segmented transfer (the demo's transfers are all expedited).
//!
//! Skipped when python3 cannot import cantools and canopen, unless
//! `FLEXSTAGE_REQUIRE_CANOPEN=1` or `FLEXSTAGE_REQUIRE_CANTOOLS=1` (as in CI).

use std::collections::BTreeMap;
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
    // operational; the controller's heartbeat says operational from its first frame. The
    // run's stop is the second NMT command: enter pre-operational, to node 1.
    assert_eq!(
        line_after(&report, "heartbeat 1 states:"),
        "INITIALISING -> PRE-OPERATIONAL -> OPERATIONAL"
    );
    assert_eq!(line_after(&report, "heartbeat 127 states:"), "OPERATIONAL");
    assert_eq!(line_after(&report, "NMT:"), "2");
    assert_eq!(line_after(&report, "NMT OPERATIONAL to"), "1");
    assert_eq!(line_after(&report, "NMT PRE-OPERATIONAL to"), "1");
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
    std::fs::create_dir_all(dir).expect("log directory");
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
    // The transfers in order (manipulator's configure step): the identity's four reads
    // (0x1000, 0x1018:01–03), then the writes: loop rate 0x5000, watchdog 0x5001, axis 0's
    // voltage minimum 0x2002:01 taken; its maximum 0x2002:02 refused with CiA 301 Table 22's
    // 0x06040043 (virtual-stage's objects.rs: beyond the hardware range). Two frames a
    // transfer after the two heartbeat lines: the abort is line 2 + 2·8.
    assert_eq!(
        line_after(&report, "SDO transfers:"),
        "7 completed, 1 aborted"
    );
    assert_eq!(
        line_after(&report, "SDO abort:"),
        "Code 0x06040043, General parameter incompatibility reason on 0x2002:02 (download, \
         by the server) at line 18"
    );
    assert_eq!(row_count(&report, "0x601"), 8);
    assert_eq!(row_count(&report, "0x581"), 8);
    std::fs::remove_dir_all(&dir).ok();
}

/// Writes `frames` (`ID#DATA`) as a candump -L log in `dir`, 1 ms apart.
fn handmade_log(dir: &Path, name: &str, frames: &[&str]) -> PathBuf {
    let text: String = frames
        .iter()
        .enumerate()
        .map(|(k, f)| format!("({:.6}) inproc0 {f}\n", k as f64 * 1e-3))
        .collect();
    let log = dir.join(format!("{name}.log"));
    std::fs::write(&log, text).expect("write the log");
    log
}

// A segmented upload of 0x1008 "Manufacturer device name", by hand from CiA 301 §7.2.4.3.5–8
// (node 1: requests 0x601, responses 0x581; index little-endian 08 10):
// initiate upload 0x40; its response scs 2 with s = 1, e = 0 (0x41) and the size 20 (0x14);
// segment requests ccs 3 with toggle t in bit 4 (0x60, 0x70); segment responses with t in
// bit 4, the unused count n in bits 1–3 and c = 1 on the last: "flexsta" (0x00), "ge stag"
// (0x10), "e node" with n = 1, c = 1 (0x03).
const UPLOAD_REQUEST: &str = "601#4008100000000000";
const UPLOAD_SIZE_20: &str = "581#4108100014000000";
const SEGMENT_T0: &str = "601#6000000000000000";
const SEGMENT_T1: &str = "601#7000000000000000";
const FLEXSTA: &str = "581#00666C6578737461";
const GE_STAG: &str = "581#1067652073746167";
const E_NODE_LAST: &str = "581#0365206E6F646500";

#[test]
fn well_formed_segmented_transfers_decode_to_their_values() {
    if !has_tools() {
        return;
    }
    let dir = scratch("segmented");
    let upload = [
        UPLOAD_REQUEST,
        UPLOAD_SIZE_20,
        SEGMENT_T0,
        FLEXSTA,
        SEGMENT_T1,
        GE_STAG,
        SEGMENT_T0,
        E_NODE_LAST,
    ];
    // A segmented download of 0x5000 (loop rate, UNSIGNED32) = 2000 = D0 07 00 00: initiate
    // ccs 1 with s = 1 (0x21) and the size 4; one segment t = 0, n = 3, c = 1 (0x07); the
    // responses 0x60 (initiate) and 0x20 (segment, t = 0).
    let download = [
        "601#2100500004000000",
        "581#6000500000000000",
        "601#07D0070000000000",
        "581#2000000000000000",
    ];
    let frames: Vec<&str> = upload.iter().chain(&download).copied().collect();
    let log = handmade_log(&dir, "segmented", &frames);
    let (out, report) = decode(&log, &["--frames"]);
    assert_all_decoded(&out, &report, &log);
    assert_eq!(
        line_after(&report, "SDO transfers:"),
        "2 completed, 0 aborted"
    );
    assert_eq!(line_after(&report, "upload segmented:"), "1");
    assert_eq!(line_after(&report, "download segmented:"), "1");
    assert!(
        report.contains(
            "8: (0.007000) inproc0 581#0365206E6F646500  SDO response: upload \
             0x1008:00 Manufacturer device name = 'flexstage stage node'"
        ),
        "{report}"
    );
    assert!(
        report.contains("SDO response: download 0x5000:00 Loop rate = 2000"),
        "{report}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// One hand-made log the script must refuse: its frames, the line of the one failure (`None`:
/// the end of the log) and the words the failure must contain.
struct Refused {
    frames: &'static [&'static str],
    line: Option<usize>,
    says: &'static str,
}

/// Each case breaks one rule once, with a frame that keeps it on the other side of the
/// boundary before it where there is one. By hand from the DBC (lengths, value tables,
/// ranges, uncovered bits), CiA 301 §7.2.4.3 (SDO command bytes), Table 21 (EMCY classes),
/// Table 22 (abort codes) and §7.5.2.2 (error register bit 0), and the EDS (objects, access,
/// types).
const REFUSED: &[Refused] = &[
    Refused {
        frames: &["123#00"],
        line: Some(1),
        says: "UNKNOWN ID 0x123",
    },
    // Node 1's heartbeat is known; node 2 is no node of this bus.
    Refused {
        frames: &["701#05", "702#05"],
        line: Some(2),
        says: "UNKNOWN ID 0x702",
    },
    // CiA 301's heartbeat is one byte (flexstage's former 4 bytes among the refused).
    Refused {
        frames: &["701#"],
        line: Some(1),
        says: "HEARTBEAT: 0 bytes, the DBC says 1",
    },
    Refused {
        frames: &["701#05000000"],
        line: Some(1),
        says: "HEARTBEAT: 4 bytes, the DBC says 1",
    },
    // State 6 is in neither CiA 301's states nor the DBC's value table.
    Refused {
        frames: &["701#05", "701#06"],
        line: Some(2),
        says: "HEARTBEAT.State = 6: not in the DBC's value table",
    },
    // NMT 130 (reset communication) is the last command of the value table.
    Refused {
        frames: &["000#8201", "000#8301"],
        line: Some(2),
        says: "NMT.Command = 131: not in the DBC's value table",
    },
    // State 8, flexstage's former "fault", is no CiA 301 state either.
    Refused {
        frames: &["701#7F", "701#08"],
        line: Some(2),
        says: "HEARTBEAT.State = 8: not in the DBC's value table",
    },
    // PACKED_COMMANDS' AxisMask: 63 is the DBC maximum.
    Refused {
        frames: &[
            "441##0003F000000000000000000000000000000000000000000000000000000000000",
            "441##00040000000000000000000000000000000000000000000000000000000000000",
        ],
        line: Some(2),
        says: "PACKED_COMMANDS.AxisMask = 64 above the DBC maximum 63",
    },
    Refused {
        frames: &["181##10000006400000000"],
        line: Some(1),
        says: "AXIS_READING_A0: CAN FD frame, the DBC says classic CAN",
    },
    Refused {
        frames: &["garbage"],
        line: Some(1),
        says: "not a candump -L line",
    },
    Refused {
        frames: &["00000181#0000030064000000"],
        line: Some(1),
        says: "extended-id frame",
    },
    // Upload segments: the second request must toggle to 1.
    Refused {
        frames: &[
            UPLOAD_REQUEST,
            UPLOAD_SIZE_20,
            SEGMENT_T0,
            FLEXSTA,
            SEGMENT_T0,
        ],
        line: Some(5),
        says: "toggle 0, expected 1",
    },
    // The response must echo the request's toggle.
    Refused {
        frames: &[UPLOAD_REQUEST, UPLOAD_SIZE_20, SEGMENT_T0, GE_STAG],
        line: Some(4),
        says: "toggle 1, the request's 0",
    },
    // 21 bytes indicated (0x15), 20 carried.
    Refused {
        frames: &[
            UPLOAD_REQUEST,
            "581#4108100015000000",
            SEGMENT_T0,
            FLEXSTA,
            SEGMENT_T1,
            GE_STAG,
            SEGMENT_T0,
            E_NODE_LAST,
        ],
        line: Some(8),
        says: "segments carry 20 bytes, the size indicated is 21",
    },
    Refused {
        frames: &["581#6000500000000000"],
        line: Some(1),
        says: "SDO response with no request outstanding",
    },
    // 0x06040043 is in Table 22, 0x06040044 is not.
    Refused {
        frames: &["601#4000500000000000", "581#8000500044000406"],
        line: Some(2),
        says: "abort code 0x06040044 is not in CiA 301 Table 22",
    },
    Refused {
        frames: &["601#4000500000000000", "581#8001500043000406"],
        line: Some(2),
        says: "abort names 0x5001:00, the transfer 0x5000:00",
    },
    // EMCY: 0x0000 with register 0 (no error) is fine; 0x8130 needs bit 0 of the register.
    Refused {
        frames: &["081#000000FF00000000", "081#308110FF40000000"],
        line: Some(2),
        says: "bit 0 (generic) clear",
    },
    Refused {
        frames: &["081#00A011FF00000000"],
        line: Some(1),
        says: "EMCY code 0xA000 is in no class of CiA 301 Table 21",
    },
    Refused {
        frames: &["601#4000500000000000"],
        line: None,
        says: "the upload of 0x5000:00 from line 1 never ended",
    },
    // 0x1000 (device type) is ro in the EDS; 0x9900 is not in it.
    Refused {
        frames: &["601#2300100000000000", "581#6000100000000000"],
        line: Some(2),
        says: "download of 0x1000:00 (ro) succeeded",
    },
    Refused {
        frames: &["601#4000990000000000", "581#4300990001000000"],
        line: Some(2),
        says: "the EDS has no such object",
    },
    // 0x5000 is UNSIGNED32 (0x0007); the answer indicates 2 bytes (0x4B: n = 2, e = s = 1).
    Refused {
        frames: &["601#4000500000000000", "581#4B005000D0070000"],
        line: Some(2),
        says: "carried 2 bytes, the EDS type 0x0007 has 4",
    },
];

#[test]
fn the_script_refuses_each_broken_rule_with_its_line() {
    if !has_tools() {
        return;
    }
    let dir = scratch("refused");
    for (k, case) in REFUSED.iter().enumerate() {
        let log = handmade_log(&dir, &format!("case{k}"), case.frames);
        let (out, report) = decode(&log, &[]);
        assert_eq!(out.status.code(), Some(1), "case {k}: {report}");
        assert_eq!(line_after(&report, "failures:"), "1", "case {k}: {report}");
        let at = case
            .line
            .map_or("end of log".to_string(), |n| format!("line {n}"));
        let fail = line_after(&report, "FAIL");
        assert!(
            fail.starts_with(&at) && fail.contains(case.says),
            "case {k}: expected {at} saying {:?}, got {fail}",
            case.says
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Every table row of a report: CAN id → frames.
fn rows(report: &str) -> BTreeMap<u16, u64> {
    report
        .lines()
        .filter_map(|l| l.strip_prefix("0x"))
        .map(|l| {
            let id = u16::from_str_radix(&l[..3], 16).expect("a hex id");
            let n = l.split_whitespace().last().expect("a count");
            (id, n.parse().expect("a count"))
        })
        .collect()
}

#[test]
fn a_node_other_than_1_decodes_with_its_ids_and_is_unknown_as_node_1() {
    if !has_tools() {
        return;
    }
    let dir = scratch("node5");
    let (log1, outcome) = logged_run(demo_config(), &dir.join("1"));
    assert_eq!(outcome, "completed");
    let mut config = demo_config();
    config.node.node_id = 5;
    config.controller.node = can_driver::NodeId::new(5).expect("node 5");
    let (log5, outcome) = logged_run(config, &dir.join("5"));
    assert_eq!(outcome, "completed");
    let (out, report1) = decode(&log1, &[]);
    assert_all_decoded(&out, &report1, &log1);
    let (out, report5) = decode(&log5, &["--node", "5"]);
    assert_all_decoded(&out, &report5, &log5);
    // The DBC describes node 1; for node 5 every id but NMT (0x000), SYNC (0x080) and the
    // controller's heartbeat (0x77F) moves by 4 (the DBC's comment, CiA 301's predefined
    // connection set), and the run is the same frame for frame.
    let fixed = [0x000, 0x080, 0x77F];
    let moved: BTreeMap<u16, u64> = rows(&report1)
        .into_iter()
        .map(|(id, n)| (if fixed.contains(&id) { id } else { id + 4 }, n))
        .collect();
    assert_eq!(rows(&report5), moved);
    // Node 5's log read as node 1's: only the fixed ids are known, every other frame fails.
    let known: u64 = fixed.iter().filter_map(|id| moved.get(id)).sum();
    let total: u64 = moved.values().sum();
    let (out, as_node_1) = decode(&log5, &[]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(line_after(&as_node_1, "total decoded"), known.to_string());
    assert_eq!(
        line_after(&as_node_1, "failures:"),
        (total - known).to_string(),
        "{as_node_1}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_packed_can_fd_readings_decode_one_per_sync() {
    if !has_tools() {
        return;
    }
    let dir = scratch("packed");
    let mut config = demo_config();
    config.node.packed_readings = true;
    let (log, outcome) = logged_run(config, &dir);
    assert_eq!(outcome, "completed");
    let (out, report) = decode(&log, &[]);
    assert_all_decoded(&out, &report, &log);
    // virtual-stage's config: one CAN FD PACKED_READINGS frame per SYNC instead of one
    // AXIS_READING per axis.
    let r = rows(&report);
    assert_eq!(r.get(&0x3C1), r.get(&0x080), "{report}");
    for id in [0x181, 0x281, 0x381] {
        assert_eq!(r.get(&id), None, "{report}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
