//! Faults: sensor silence, dropped and late readings, malformed frames, stage faults, limit
//! violations, Ctrl-C, and the commanded voltage's range across fault cases.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod runtime_common;

use std::sync::atomic::Ordering;

use can_driver::protocol::{AxisCommand, AxisReading, Heartbeat, NodeState, Statusword};
use can_driver::{AxisIndex, Message, NodeId, Transport};
use manipulator::runtime::{RunState, RuntimeConfig, StopReason};
use manipulator::stage::PlanarStage;
use proptest::prelude::*;
use runtime_common::{Faults, SHORT_PLAN, classical_1khz, finish_into, out_dir, rig};

#[test]
fn sensor_silence_stops_within_the_stated_cycles_and_keeps_the_record() {
    let out = out_dir("silence");
    let c = classical_1khz();
    let silent_from = 30;
    let faults = Faults {
        silent_from: Some(silent_from),
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &c, faults, &out);
    r.startup().unwrap();
    r.cycles(|_, _| {});
    // Cycles silent_from ..= silent_from + bound are missed; the one past the bound stops.
    let n = c.max_consecutive_missed + 1;
    match r.ctl.state() {
        RunState::Stopped(StopReason::SensorSilence { cycles, .. }) => assert_eq!(*cycles, n),
        other => panic!("expected sensor silence, got {other:?}"),
    }
    assert_eq!(r.ctl.counters().cycles, u64::from(silent_from + n));
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(
        s.stop_reason.contains("sensor silence"),
        "{}",
        s.stop_reason
    );
    assert!(s.stop_reason.contains(&format!("{n} consecutive cycles")));
    assert!(r.stage.safe_stop_received);
    assert!(out.join("summary.json").is_file() && out.join("trace.csv").is_file());
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count() as u32, silent_from + n + 1);
}

#[test]
fn drops_up_to_the_bound_are_ridden_through_with_the_command_held() {
    let out = out_dir("drops");
    let c = classical_1khz();
    let bound = c.max_consecutive_missed;
    let mut faults = Faults::default();
    for k in 40..40 + bound {
        faults.drop.insert((1, k));
    }
    let (s, stage) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.counters.missed_readings, u64::from(bound));
    assert_eq!(s.missed_cycles, u64::from(bound));
    assert!(s.counters.sequence_gaps >= 1);
    // The commands of axis 1 during the drops equal the one before them.
    let held = &stage.commands[1][39..40 + bound as usize];
    assert!(held.iter().all(|v| *v == held[0]), "{held:?}");
}

#[test]
fn drops_past_the_bound_stop_safely() {
    let out = out_dir("drops-past");
    let c = classical_1khz();
    let mut faults = Faults::default();
    for k in 40..40 + c.max_consecutive_missed + 1 {
        faults.drop.insert((2, k));
    }
    let (s, stage) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(!s.completed);
    assert!(
        s.stop_reason.contains("sensor silence"),
        "{}",
        s.stop_reason
    );
    assert!(s.stop_reason.contains("slider") || s.stop_reason.contains('`'));
    assert!(stage.safe_stop_received);
}

#[test]
fn malformed_frames_are_ignored_and_counted() {
    let out = out_dir("malformed");
    let faults = Faults {
        malformed_every_cycle: true,
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.missed_cycles, 0);
    assert_eq!(s.counters.malformed_frames, s.planned_cycles);
}

#[test]
fn late_readings_are_counted_and_missed() {
    let out = out_dir("late");
    let faults = Faults {
        late_from: Some(20),
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert!(
        s.stop_reason.contains("sensor silence"),
        "{}",
        s.stop_reason
    );
    assert!(s.late_readings >= 3, "{}", s.late_readings);
}

#[test]
fn a_late_first_reading_does_not_shift_the_cycle_of_every_later_one() {
    // The first reading fixes the seq offset. Arriving one cycle late, it fixed it one off,
    // and every on-time reading after it counted as late: the run stopped as sensor silence.
    for fd in [false, true] {
        let out = out_dir(if fd { "late-first-fd" } else { "late-first" });
        let faults = Faults {
            late_once: Some(0),
            seq_offset: 17,
            ..Faults::default()
        };
        let mut cfg = classical_1khz();
        if fd {
            cfg.layout = manipulator::runtime::BusLayout::Fd {
                data_bitrate_bps: 5e6,
            };
        }
        let (s, _) = rig(SHORT_PLAN, &cfg, faults, &out).run();
        assert!(s.completed, "{}", s.stop_reason);
        assert_eq!(s.missed_cycles, 1, "only cycle 0 misses its reading");
        // One stream when packed, one per axis on classical CAN.
        assert_eq!(s.counters.offset_resyncs, if fd { 1 } else { 3 });
        assert!(s.late_readings <= 3, "{}", s.late_readings);
    }
}

#[test]
fn emcy_from_the_stage_stops_safely() {
    let out = out_dir("emcy");
    let faults = Faults {
        emcy_at: Some(25),
        ..Faults::default()
    };
    let (s, stage) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert!(
        s.stop_reason.starts_with("stage fault: EMCY 0x7300"),
        "{}",
        s.stop_reason
    );
    assert!(stage.safe_stop_received);
    assert!(s.counters.cycles <= 27);
}

#[test]
fn a_node_leaving_operational_stops_safely_naming_its_state() {
    let out = out_dir("pre-op-hb");
    let faults = Faults {
        pre_operational_from: Some(25),
        ..Faults::default()
    };
    let (s, stage) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert_eq!(
        s.stop_reason, "stage fault: node 1 went to NMT pre-operational",
        "{}",
        s.stop_reason
    );
    assert!(stage.safe_stop_received);
}

#[test]
fn the_stop_names_the_cause_an_emcy_not_the_state_change_after_it() {
    // As a node's communication error: the EMCY, then (the same cycle) the heartbeat of the
    // state its error behaviour names.
    let out = out_dir("emcy-then-pre-op");
    let faults = Faults {
        emcy_at: Some(25),
        pre_operational_from: Some(25),
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
    assert!(
        s.stop_reason.starts_with("stage fault: EMCY 0x7300"),
        "{}",
        s.stop_reason
    );
}

#[test]
fn tracking_error_beyond_the_bound_stops() {
    let out = out_dir("tracking");
    let c = classical_1khz();
    // The sensor jumps by twice the bound at cycle 50, after the approach.
    let faults = Faults {
        offset_m: 2.0 * c.max_tracking_error_m,
        offset_from: 50,
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(
        s.stop_reason.starts_with("tracking error"),
        "{}",
        s.stop_reason
    );
    // Cycles 0–49 ran; cycle 50, whose reading jumped, is the stopping one (counted).
    assert_eq!(s.counters.cycles, 51);
}

#[test]
fn a_stage_found_off_the_start_is_approached_and_one_too_far_is_refused() {
    let c = classical_1khz();
    // Found 15 µm off (within the 20 µm bound): the approach brings it to the start and the
    // plan runs; the approach cycles are outside the error statistics.
    let out = out_dir("approach-ok");
    let faults = Faults {
        offset_m: 15e-6,
        ..Faults::default()
    };
    let (s, stage) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert_eq!(s.stop_reason, "completed");
    let approach = (c.approach_s * c.rate_hz).round() as u64;
    // 20 approach cycles, the plan's 141 samples (0.14 s at 1 kHz), the 100-cycle hold.
    assert_eq!(s.planned_cycles, approach + 141 + 100);
    let moving = s.tool_moving_max_abs_error_m.unwrap();
    assert!(moving < 1e-6, "{moving}");
    // The first command stays by the bias the node holds (it differs only by the approach's
    // first 0.9 % of the way, ≈ 0.06 V); a cold start would step by k_c · 15 µm ≈ 6.8 V.
    let desc = PlanarStage::shipped().unwrap();
    let bias = desc.legs[0].drive.k_v_per_m * desc.legs[0].drive.rest_extension_m;
    assert!(
        (stage.commands[0][0] - bias).abs() < 0.1,
        "{}",
        stage.commands[0][0]
    );
    // Found 30 µm off: stopped before any command, naming the axis, offset and limit.
    let out = out_dir("approach-far");
    let faults = Faults {
        offset_m: 30e-6,
        ..Faults::default()
    };
    let (s, stage) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(
        s.stop_reason.starts_with("start offset: axis `act_1`"),
        "{}",
        s.stop_reason
    );
    assert!(
        s.stop_reason.contains("3e-5 m") && s.stop_reason.contains("2e-5 m"),
        "{}",
        s.stop_reason
    );
    assert!(stage.commands.iter().all(Vec::is_empty));
    assert!(stage.safe_stop_received);
}

#[test]
fn position_outside_the_stroke_stops() {
    let out = out_dir("stroke");
    let stage = PlanarStage::shipped().unwrap();
    let c = RuntimeConfig {
        max_tracking_error_m: 1.0,
        ..classical_1khz()
    };
    let faults = Faults {
        offset_m: stage.legs[0].stroke_m.1 + 1e-5,
        offset_from: 50,
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(
        s.stop_reason.starts_with("stroke limit"),
        "{}",
        s.stop_reason
    );
    assert!(
        s.stop_reason.contains(&stage.legs[0].actuator),
        "{}",
        s.stop_reason
    );
}

#[test]
fn position_below_the_stroke_stops_too() {
    // The other end of the stroke: an offset of −(stroke length + 10 µm) puts every reported
    // position below the lower end, wherever in the stroke the axis is.
    let out = out_dir("stroke-low");
    let stage = PlanarStage::shipped().unwrap();
    let (lo, hi) = stage.legs[0].stroke_m;
    let c = RuntimeConfig {
        max_tracking_error_m: 1.0,
        ..classical_1khz()
    };
    let faults = Faults {
        offset_m: lo - hi - 1e-5,
        offset_from: 50,
        ..Faults::default()
    };
    let (s, _) = rig(SHORT_PLAN, &c, faults, &out).run();
    assert!(
        s.stop_reason.starts_with("stroke limit")
            && s.stop_reason.contains(&stage.legs[0].actuator),
        "{}",
        s.stop_reason
    );
}

#[test]
fn stop_flag_stops_safely() {
    let out = out_dir("ctrlc");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    let flag = r.ctl.stop_handle();
    r.cycles(|_, k| {
        if k == 10 {
            flag.store(true, Ordering::Relaxed);
        }
    });
    assert_eq!(r.ctl.state(), &RunState::Stopped(StopReason::Interrupted));
    assert_eq!(r.ctl.counters().cycles, 10);
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(s.stop_reason.starts_with("interrupted"));
    assert!(r.stage.safe_stop_received);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Across plant mismatch, offsets, drops, silence and late readings, no command leaves
    /// the amplifier range.
    #[test]
    fn commanded_voltage_never_leaves_its_range(
        k_factor in 0.3f64..3.0,
        offset_um in -3.0f64..3.0,
        drops in proptest::collection::btree_set((0usize..3, 0u32..80), 0..30),
        silent in proptest::option::of(5u32..80),
        late in proptest::option::of(5u32..80),
    ) {
        let out = out_dir("prop");
        let faults = Faults {
            k_factor,
            offset_m: offset_um * 1e-6,
            drop: drops,
            silent_from: silent,
            late_from: late,
            ..Faults::default()
        };
        let (s, stage) = rig(SHORT_PLAN, &classical_1khz(), faults, &out).run();
        let desc = PlanarStage::shipped().unwrap();
        for (i, leg) in desc.legs.iter().enumerate() {
            let (lo, hi) = (leg.drive.voltage_min_v, leg.drive.voltage_max_v);
            for v in &stage.commands[i] {
                prop_assert!((lo..=hi).contains(v), "axis {i}: {v} V outside [{lo}, {hi}]");
            }
            let (a, b) = s.command_range_v[i];
            prop_assert!(a >= lo && b <= hi);
        }
    }
}

#[test]
fn frames_of_another_node_are_ignored_and_counted() {
    let out = out_dir("foreign");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    let before = r.ctl.counters().ignored_frames;
    let other = r.bus.endpoint();
    let foreign = Message::Heartbeat(Heartbeat {
        node: NodeId::new(2).unwrap(),
        state: NodeState::Stopped,
    });
    for _ in 0..3 {
        other.send_message(&foreign).unwrap();
    }
    r.ctl.poll_rx().unwrap();
    assert_eq!(r.ctl.counters().ignored_frames, before + 3);
    // Another node's fault is not this run's: it completes.
    r.cycles(|_, _| {});
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(s.completed, "{}", s.stop_reason);
}

#[test]
fn bus_errors_remote_frames_and_axes_the_run_lacks_are_counted_apart() {
    let out = out_dir("counted-apart");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    let before = *r.ctl.counters();
    let node = NodeId::new(1).unwrap();
    let axis4 = AxisIndex::new(4).unwrap();
    let other = r.bus.endpoint();
    // Two bus errors and a remote frame on the controller's heartbeat id (a request, not a
    // frame of its own).
    r.bus.inject_bus_error(can_driver::BusError::bus_off());
    r.bus.inject_bus_error(can_driver::BusError::rx_overflow());
    r.bus
        .inject_remote(can_driver::CanId::standard(0x77F).unwrap(), 1);
    // Node 1's fifth axis, which this three-axis run does not have: a reading (TPDO5,
    // 0x1C1) and a command (RPDO5, 0x241), neither the controller's.
    other
        .send_message(&Message::AxisReading(AxisReading {
            node,
            axis: axis4,
            seq: 0,
            statusword: Statusword(0x0637),
            applied_seq: 0,
            position_m: 0.0,
        }))
        .unwrap();
    other
        .send_message(&Message::AxisCommand(AxisCommand {
            node,
            axis: axis4,
            seq: 0,
            voltage_v: 10.0,
            controlword: AxisCommand::ENABLE_OPERATION,
        }))
        .unwrap();
    r.ctl.poll_rx().unwrap();
    let c = r.ctl.counters();
    assert_eq!(c.frames_received - before.frames_received, 5);
    assert_eq!(c.bus_errors - before.bus_errors, 2);
    assert_eq!(c.ignored_frames - before.ignored_frames, 3);
    assert_eq!(c.id_collisions, 0);
    assert_eq!(c.malformed_frames, before.malformed_frames);
}
