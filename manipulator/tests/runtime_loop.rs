//! The closed loop over the in-process bus in simulated time, against a test-double stage.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod runtime_common;

use can_driver::{Clock, Frame, MessageKind};
use manipulator::kinematics::PlanarKinematics;
use manipulator::planner::{Plan, plan_motion};
use manipulator::runtime::record::parse_candump_line;
use manipulator::runtime::{BusLayout, PLOT_POINTS, RuntimeConfig};
use manipulator::stage::PlanarStage;
use runtime_common::{Faults, SHORT_PLAN, classical_1khz, finish_into, out_dir, rig};

/// Stated bounds for the short plan (5 µm in 20 ms) on the static test plant with the URDF's
/// constants. At 1 kHz (classical CAN, jerk density 1): 200 nm moving (measured 138 nm).
const MOVING_BOUND_1KHZ_M: f64 = 200e-9;
/// At 2 kHz (CAN FD, default jerk density 50): 75 nm moving (measured 49 nm).
const MOVING_BOUND_2KHZ_M: f64 = 75e-9;
/// At rest (last 50 ms of a dwell), both rates: 1 nm (measured 3 pm, the 1 pm wire step).
const REST_BOUND_M: f64 = 1e-9;

#[test]
fn short_plan_tracks_within_bound_with_no_missed_cycles() {
    let out = out_dir("track");
    let cfg = classical_1khz();
    let r = rig(SHORT_PLAN, &cfg, Faults::default(), &out);
    let (s, stage) = r.run();
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.missed_cycles, 0);
    assert_eq!(s.counters.missed_readings, 0);
    assert_eq!(s.counters.late_readings, 0);
    assert!(s.moving_samples > 0 && s.rest_samples > 0);
    assert!(
        s.tool_moving_max_abs_error_m.unwrap() < MOVING_BOUND_1KHZ_M,
        "{}",
        s.table()
    );
    assert!(
        s.tool_rest_max_abs_error_m.unwrap() < REST_BOUND_M,
        "{}",
        s.table()
    );

    // Independent truth: the double's own positions against the planner's references.
    let stage_desc = PlanarStage::shipped().unwrap();
    let kin = PlanarKinematics::new(&stage_desc);
    let plan = Plan::from_toml_str(SHORT_PLAN).unwrap();
    let motion = plan_motion(&plan, &stage_desc, &kin, 1000.0).unwrap();
    // Run cycle k is plan cycle k − approach (the approach cycles are not the plan's).
    let approach = (cfg.approach_s * cfg.rate_hz).round() as u64;
    let mut worst = 0.0f64;
    for (i, pos) in stage.positions.iter().enumerate() {
        assert_eq!(pos.len() as u64, s.planned_cycles);
        for &(k, x) in pos {
            let Some(j) = u64::from(k).checked_sub(approach) else {
                continue;
            };
            let q = motion.axes.q[(j as usize).min(motion.axes.q.len() - 1)][i];
            worst = worst.max((x - q).abs());
        }
    }
    // The plan's cycles are moving, rest or settling; their largest reported error is the
    // double's own worst (its readings are its positions, without noise).
    let reported = s
        .axis_moving_max_abs_error_m
        .iter()
        .chain(&s.axis_rest_max_abs_error_m)
        .chain(&s.axis_settling_max_abs_error_m)
        .flatten()
        .fold(0.0f64, |a, b| a.max(*b));
    assert!(
        worst < MOVING_BOUND_1KHZ_M,
        "true worst axis error {worst:e} m"
    );
    assert!(
        (reported - worst).abs() <= 1e-9 * worst,
        "reported {reported:e} vs true {worst:e}"
    );
    // The whole-run figure covers the approach too, so it is at least that.
    let whole = s
        .axis_max_abs_error_m
        .iter()
        .flatten()
        .fold(0.0f64, |a, b| a.max(*b));
    assert!(whole >= reported, "{}", s.table());
    // Every command the stage saw is inside the amplifier range.
    for (i, leg) in stage_desc.legs.iter().enumerate() {
        assert_eq!(stage.commands[i].len() as u64, s.planned_cycles);
        for v in &stage.commands[i] {
            assert!((leg.drive.voltage_min_v..=leg.drive.voltage_max_v).contains(v));
        }
    }
    assert!(
        stage.safe_stop_received,
        "the end of a run hands the stage to safe stop"
    );
}

#[test]
fn fd_layout_runs_at_2khz() {
    let out = out_dir("fd");
    let cfg = RuntimeConfig {
        rate_hz: 2000.0,
        layout: BusLayout::Fd {
            data_bitrate_bps: 5e6,
        },
        ..RuntimeConfig::default()
    };
    let (s, stage) = rig(SHORT_PLAN, &cfg, Faults::default(), &out).run();
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.missed_cycles, 0);
    assert!(
        s.tool_moving_max_abs_error_m.unwrap() < MOVING_BOUND_2KHZ_M,
        "{}",
        s.table()
    );
    assert!(
        s.tool_rest_max_abs_error_m.unwrap() < REST_BOUND_M,
        "{}",
        s.table()
    );
    assert_eq!(stage.commands[0].len() as u64, s.planned_cycles);
}

#[test]
fn streams_are_written_and_summary_has_the_keys() {
    let out = out_dir("files");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    r.cycles(|_, _| {});
    let record = finish_into(r.ctl, &r.out);
    let s = record.summary;
    for f in ["summary.json", "trace.csv", "candump.log"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // The series to plot: one per axis, named, decimated, and as long as the run allows.
    let series = record.series;
    assert_eq!(series.plan_name, s.plan);
    let names: Vec<&str> = series
        .axis_error_m
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    assert_eq!(names, ["act_1", "act_2", "act_3"]);
    let run_cycles = usize::try_from(s.counters.cycles).unwrap();
    for pts in series
        .axis_error_m
        .iter()
        .map(|(_, p)| p)
        .chain([&series.tool_measured_m, &series.tool_planned_m])
    {
        assert!(
            !pts.is_empty() && pts.len() <= PLOT_POINTS.min(run_cycles),
            "{}",
            pts.len()
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "tool_moving_max_abs_error_m",
        "tool_rest_max_abs_error_m",
        "tool_max_abs_error_m",
        "tool_max_error_phase",
        "tool_max_error_t_s",
        "tool_settling_max_abs_error_m",
        "tool_approach_max_abs_error_m",
        "axis_moving_max_abs_error_m",
        "axis_max_abs_error_m",
        "missed_cycles",
        "latency_p50_s",
        "latency_p99_s",
        "stop_reason",
    ] {
        assert!(json.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(
        json["axis_moving_max_abs_error_m"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    assert_eq!(json["stop_reason"], "completed");
    // One trace row per cycle plus the header.
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count() as u64, s.planned_cycles + 1);
    let header: Vec<&str> = trace.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = trace.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(header.len(), row.len());
    // Latency in simulated time with bus latency 0 is 0.
    assert_eq!(s.latency_p50_s, 0.0);
}

#[test]
fn candump_log_parses_back_to_the_frames_on_the_bus() {
    let out = out_dir("candump");
    let (_, stage) = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out).run();
    let text = std::fs::read_to_string(out.join("candump.log")).unwrap();
    let mut logged: Vec<Frame> = Vec::new();
    let mut last = std::time::Duration::ZERO;
    for line in text.lines() {
        let (at, iface, frame) = parse_candump_line(line).expect(line);
        assert_eq!(iface, "vcan0");
        assert!(
            at >= last,
            "timestamps must not go back (canplayer replays in order)"
        );
        last = at;
        logged.push(frame);
    }
    // The controller's frames, in order, are exactly what the stage received; the stage's
    // frames, in order, are exactly what it sent.
    let from_controller = |f: &Frame| {
        let c = MessageKind::classify(f.id()).expect("a protocol id");
        match c.kind {
            MessageKind::Heartbeat => c.node == Some(can_driver::NodeId::CONTROLLER),
            k => matches!(
                k,
                MessageKind::Nmt
                    | MessageKind::Sync
                    | MessageKind::AxisCommand
                    | MessageKind::PackedCommands
                    | MessageKind::SdoRequest
            ),
        }
    };
    let sent: Vec<Frame> = logged
        .iter()
        .copied()
        .filter(|f| from_controller(f))
        .collect();
    let received: Vec<Frame> = logged
        .iter()
        .copied()
        .filter(|f| !from_controller(f))
        .collect();
    assert_eq!(sent, stage.rx_frames);
    // The stage may heartbeat once more after the controller closed its record.
    assert_eq!(&stage.tx_frames[..received.len()], &received[..]);
    assert!(stage.tx_frames.len() - received.len() <= 1);
    assert!(
        sent.iter()
            .any(|f| f.id() == MessageKind::Sync.can_id(can_driver::NodeId::DEFAULT))
    );
    // The controller's own heartbeat (0x77F), which the node's consumer watches: one every
    // heartbeat_period (100 ms), CiA 301's one byte (state operational, 0x05), from the
    // bring-up to the end.
    let beats: Vec<(std::time::Duration, Vec<u8>)> = text
        .lines()
        .filter_map(parse_candump_line)
        .filter(|(_, _, f)| f.id().raw() == 0x77F)
        .map(|(at, _, f)| (at, f.data().to_vec()))
        .collect();
    assert!(beats.len() >= 3, "{} controller heartbeats", beats.len());
    let period = RuntimeConfig::default().heartbeat_period;
    for (i, w) in beats.windows(2).enumerate() {
        assert_eq!(w[1].1, [0x05], "heartbeat {}", i + 1);
        let gap = w[1].0 - w[0].0;
        assert!(
            gap >= period && gap < 2 * period,
            "heartbeat {} came {gap:?} after the one before",
            i + 1
        );
    }
    assert_eq!(beats[0].1, [0x05]);
}

#[test]
fn a_node_whose_reading_seq_is_offset_from_the_cycle_is_followed() {
    let out = out_dir("seq-offset");
    let faults = Faults {
        seq_offset: 77,
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.missed_cycles, 0);
    assert_eq!(s.late_readings, 0);
}

/// `trace.csv` split into its header and rows of cells.
struct Trace {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

/// A completed run of the short plan at 1 kHz, and its `trace.csv`.
fn completed_run_with_trace(name: &str) -> (manipulator::runtime::RunSummary, Trace) {
    let out = out_dir(name);
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out).run();
    assert!(s.completed, "{}", s.stop_reason);
    let text = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    let mut lines = text.lines();
    let header = split(lines.next().unwrap());
    let rows = lines.map(split).collect();
    (s, Trace { header, rows })
}

/// The summary's figures recomputed a second way, from `trace.csv` (one row per cycle, full
/// precision): max and RMS of the tool error and of each axis's error, per phase, and the
/// sample counts. A summary that reported the RMS as the max, mixed phases or axes, or counted
/// a phase's samples in another fails here.
#[test]
fn summary_figures_equal_those_recomputed_from_the_trace() {
    let (s, trace) = completed_run_with_trace("summary-vs-trace");
    let (header, rows) = (&trace.header, &trace.rows);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    // (max |e|, RMS, count) over the rows of `phase` with a value in column `c`.
    let figures = |phase: &str, c: usize| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r[col("phase")] == phase && !r[c].is_empty())
            .map(|r| r[c].parse::<f64>().unwrap())
            .collect();
        let max = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        (max, rms, v.len() as u64)
    };
    let close = |what: &str, got: Option<f64>, want: f64| {
        let got = got.unwrap_or_else(|| panic!("{what}: none"));
        assert!(
            (got - want).abs() <= 1e-9 * want.abs() + 1e-18,
            "{what}: summary {got:e}, from the trace {want:e}"
        );
    };
    let tool = col("tool_err_m");
    let (max, rms, n) = figures("moving", tool);
    assert!(
        n > 0 && max > rms,
        "a moving window with a peak above its RMS"
    );
    close("tool moving max", s.tool_moving_max_abs_error_m, max);
    close("tool moving rms", s.tool_moving_rms_error_m, rms);
    assert_eq!(s.moving_samples, n);
    let (max, rms, n) = figures("rest", tool);
    close("tool rest max", s.tool_rest_max_abs_error_m, max);
    close("tool rest rms", s.tool_rest_rms_error_m, rms);
    assert_eq!(s.rest_samples, n);
    for (i, a) in s.axes.iter().enumerate() {
        let c = col(&format!("{a}_err_m"));
        let (max, rms, _) = figures("moving", c);
        close(
            &format!("{a} moving max"),
            s.axis_moving_max_abs_error_m[i],
            max,
        );
        close(
            &format!("{a} moving rms"),
            s.axis_moving_rms_error_m[i],
            rms,
        );
        let (max, rms, _) = figures("rest", c);
        close(
            &format!("{a} rest max"),
            s.axis_rest_max_abs_error_m[i],
            max,
        );
        close(&format!("{a} rest rms"), s.axis_rest_rms_error_m[i], rms);
    }
}

/// The lowest and highest voltage commanded per axis, recomputed from `trace.csv`'s
/// `<axis>_cmd_v` column (every cycle of a completed run sends a command; the column is
/// written to the µV, so the two agree to 0.5 µV).
#[test]
fn command_ranges_equal_those_of_the_trace() {
    let (s, trace) = completed_run_with_trace("command-range-vs-trace");
    let (header, rows) = (&trace.header, &trace.rows);
    for (i, a) in s.axes.iter().enumerate() {
        let c = header
            .iter()
            .position(|h| *h == format!("{a}_cmd_v"))
            .unwrap();
        let (lo, hi) = rows
            .iter()
            .map(|r| r[c].parse::<f64>().unwrap())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        assert!(hi > lo, "{a}: the axis moved ({lo} V … {hi} V)");
        let (got_lo, got_hi) = s.command_range_v[i];
        assert!(
            (got_lo - lo).abs() <= 5e-7 && (got_hi - hi).abs() <= 5e-7,
            "{a}: summary {got_lo} … {got_hi} V, trace {lo} … {hi} V"
        );
    }
}

/// The printed table carries the summary's own figures, in nm with three decimals, in the
/// column of their heading, and the stop reason.
#[test]
fn the_printed_table_shows_the_summary_figures_in_their_columns() {
    let out = out_dir("summary-table");
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out).run();
    let table = s.table();
    assert!(table.contains(&s.stop_reason), "{table}");
    let cells = |label: &str| -> Vec<String> {
        let line = table
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no row {label:?} in\n{table}"));
        line[label.len()..]
            .split_whitespace()
            .map(str::to_string)
            .collect()
    };
    let nm = |v: Option<f64>| format!("{:.3}", v.unwrap() * 1e9);
    let tool = cells("tool (x, y)");
    assert_eq!(tool[0], nm(s.tool_moving_max_abs_error_m), "{table}");
    assert_eq!(tool[1], nm(s.tool_moving_rms_error_m), "{table}");
    assert_eq!(tool[2], nm(s.tool_rest_max_abs_error_m), "{table}");
    assert_eq!(tool[3], nm(s.tool_rest_rms_error_m), "{table}");
    assert_eq!(tool[6], nm(s.tool_max_abs_error_m), "{table}");
    for (i, a) in s.axes.iter().enumerate() {
        let row = cells(a);
        assert_eq!(row[0], nm(s.axis_moving_max_abs_error_m[i]), "{table}");
        assert_eq!(row[2], nm(s.axis_rest_max_abs_error_m[i]), "{table}");
    }
    assert!(
        table.contains(&format!(
            "cycles {} of {} at {} Hz",
            s.counters.cycles, s.planned_cycles, s.rate_hz
        )),
        "{table}"
    );
}

/// A run ended while it is still moving (the CLI does this on an error of its own) is
/// stopped safely first, and says so: not completed, reason "interrupted", fewer cycles than
/// planned, and its outputs written.
#[test]
fn finishing_a_run_that_is_still_moving_stops_it_as_interrupted() {
    let out = out_dir("finish-mid-run");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    let period = std::time::Duration::from_secs_f64(r.ctl.prepared().config.period_s());
    let t0 = r.clock.now();
    for k in 0..5u32 {
        r.clock.set(t0 + period * k);
        r.ctl.begin_cycle().unwrap();
        r.stage.poll();
        r.ctl.finish_cycle().unwrap();
        r.stage.poll();
    }
    assert!(r.ctl.is_running());
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(!s.completed);
    assert_eq!(s.stop_reason, "interrupted (stop requested)");
    assert_eq!(s.counters.cycles, 5);
    assert!(s.planned_cycles > 5);
    assert!(out.join("summary.json").is_file() && out.join("trace.csv").is_file());
}
