//! The virtual node's watchdog and fault injection, and the voltage-range property across fault
//! cases, on the in-process bus in simulated time.

mod node_common;

use std::time::Duration;

use can_driver::Message;
use can_driver::protocol::{AxisStatus, FaultCode, NodeState};
use node_common::*;
use proptest::prelude::*;
use virtual_stage::{NodeConfig, StagePhysics, StuckSensor, UncoupledStage};

fn emergencies(seen: &[Seen]) -> Vec<(Duration, can_driver::protocol::Emergency)> {
    seen.iter()
        .filter_map(|s| match s.message {
            Message::Emergency(e) => Some((s.at, e)),
            _ => None,
        })
        .collect()
}

#[test]
fn watchdog_ramps_to_rest_within_the_configured_periods_and_sends_emcy() {
    let mut c = quiet_config();
    c.command_watchdog_periods = 4;
    c.safe_stop_ramp_v_per_s = 4000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    // Error behaviour "no change": the node stays operational, so its readings show the
    // fault reaction.
    h.error_behaviour(1);
    for _ in 0..20 {
        h.cycle(Some([65.0; 3]));
    }
    // Last command in cycle 19 (t = 9.5 ms); it applies at SYNC 20. Watchdog 4 periods = 2 ms:
    // expiry at 11.5 ms = cycle 23.
    let last_cmd = h.period * 19;
    let mut seen = Vec::new();
    for _ in 0..40 {
        seen.extend(h.cycle(None));
        if h.cycle == 24 {
            assert_eq!(emergencies(&seen).len(), 3, "expired at the 4th period");
        }
        if h.cycle == 23 {
            assert_eq!(emergencies(&seen), [], "not before");
            assert_eq!(h.node.output_voltages_v(), vec![65.0; 3]);
        }
    }
    let e = emergencies(&seen);
    assert_eq!(e.len(), 3, "one EMCY per axis: {e:?}");
    for (at, e) in &e {
        assert_eq!(e.code, FaultCode::COMMAND_WATCHDOG);
        assert_eq!(*at, last_cmd + Duration::from_millis(2), "{at:?}");
        assert_eq!(e.data, 2000, "silence in µs");
        assert!(e.error_register.bits() & 0x01 != 0);
    }
    // Ramp 65 → 25 V at 4000 V/s: 10 ms; by 11.5 + 10 ms = 21.5 ms (cycle 43) at rest.
    assert_eq!(h.node.output_voltages_v(), vec![V_REST; 3]);
    let r = readings(&seen);
    let after: Vec<_> = r
        .iter()
        .filter(|r| r.status().contains(AxisStatus::WATCHDOG_EXPIRED))
        .collect();
    // From the expiry (SYNC 23) to the end of the 40 cycles (SYNC 59): 37 readings per axis,
    // all faulted. CiA 402: Fault reaction active (SAFE_STOP) while the 10 ms ramp runs, 20
    // SYNCs (21 when the SYNC at its end, 21.5 ms, samples before the ramp's last chunk is
    // taken), then Fault: never SAFE_STOP again.
    assert_eq!(after.len(), 3 * 37);
    assert!(
        after
            .iter()
            .all(|r| r.status().contains(AxisStatus::AXIS_FAULT))
    );
    for axis in 0..3 {
        let of_axis: Vec<bool> = after
            .iter()
            .filter(|r| r.axis.get() == axis)
            .map(|r| r.status().contains(AxisStatus::SAFE_STOP))
            .collect();
        let ramping = of_axis.iter().take_while(|&&s| s).count();
        assert!((20..=21).contains(&ramping), "axis {axis}: {ramping}");
        assert!(of_axis[ramping..].iter().all(|&s| !s), "axis {axis}");
    }
    // The NMT state did not change: the heartbeat says operational.
    h.node.poll(Duration::from_secs(1)).expect("poll");
    let hb = heartbeats(&h.drain());
    assert!(!hb.is_empty());
    assert!(hb.iter().all(|(_, b)| b.state == NodeState::Operational));
    // The ramp followed the configured rate: check the output half-way.
    let mut h2 = Harness::uncoupled(c);
    h2.start_and_enable();
    h2.error_behaviour(1);
    for _ in 0..20 {
        h2.cycle(Some([65.0; 3]));
    }
    for _ in 0..13 {
        h2.cycle(None); // to 16 ms: 4.5 ms after the expiry at 11.5 ms
    }
    let v = h2.node.output_voltages_v()[0];
    assert!((v - (65.0 - 4000.0 * 4.5e-3)).abs() < 1e-9, "{v}");
}

#[test]
fn one_silent_axis_trips_the_watchdog_while_the_others_are_commanded() {
    // As above (watchdog 4 periods = 2 ms at 2 kHz), but only axis 1 falls silent after cycle
    // 19; axes 0 and 2 are commanded every cycle. The watchdog is per axis: axis 1 expires at
    // 11.5 ms (cycle 23), the node faults and every axis ramps to rest, with one EMCY, for axis 1.
    let mut c = quiet_config();
    c.command_watchdog_periods = 4;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.error_behaviour(1);
    for _ in 0..20 {
        h.cycle(Some([65.0; 3]));
    }
    let last_cmd = h.period * 19;
    let mut seen = Vec::new();
    for _ in 0..10 {
        h.clock.set(h.now());
        h.send(Message::Sync(can_driver::protocol::Sync::PLAIN));
        seen.extend(h.poll());
        // Polled at t = cycle · 0.5 ms.
        if h.cycle == 22 {
            assert_eq!(emergencies(&seen), [], "not before 11.5 ms");
        }
        if h.cycle == 23 {
            assert_eq!(emergencies(&seen).len(), 1, "axis 1 silent 2 ms");
        }
        h.command(0, 65.0);
        h.command(2, 65.0);
        seen.extend(h.poll());
        h.cycle += 1;
    }
    let e = emergencies(&seen);
    assert_eq!(e.len(), 1, "one EMCY, for the silent axis: {e:?}");
    let (at, e) = e[0];
    assert_eq!(e.code, FaultCode::COMMAND_WATCHDOG);
    assert_eq!(e.axis.map(|a| a.get()), Some(1));
    assert_eq!(at, last_cmd + Duration::from_millis(2));
    assert_eq!(e.data, 2000, "silence in µs");
    let r = readings(&seen);
    let late: Vec<_> = r
        .iter()
        .filter(|r| r.status().contains(AxisStatus::SAFE_STOP))
        .collect();
    assert!(!late.is_empty());
    for r in late {
        assert_eq!(
            r.status().contains(AxisStatus::WATCHDOG_EXPIRED),
            r.axis.get() == 1,
            "only the silent axis is marked expired: {r:?}"
        );
    }
}

/// The communication error's NMT state (`0x1029:01`, CiA 301 §7.5.2.32) after a watchdog
/// trip of a node at 30 V; the outputs ramp to rest in every case.
fn state_after_the_watchdog(behaviour: Option<u8>) -> (NodeState, Vec<Seen>, Vec<f64>) {
    let mut c = quiet_config();
    c.command_watchdog_periods = 2;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    if let Some(b) = behaviour {
        h.error_behaviour(b);
    }
    h.cycle(Some([30.0; 3]));
    // Watchdog 1 ms, in cycle 3; the ramp 30 → 25 V at 1000 V/s takes 5 ms: 15 cycles.
    let mut seen = Vec::new();
    for _ in 0..15 {
        seen.extend(h.cycle(None));
    }
    // Past the next heartbeat (100 ms).
    h.node.poll(Duration::from_millis(150)).expect("poll");
    seen.extend(h.drain());
    (h.node.state(), seen, h.node.output_voltages_v())
}

#[test]
fn a_communication_error_takes_the_nmt_state_of_the_error_behaviour() {
    for (behaviour, want) in [
        (None, NodeState::PreOperational),
        (Some(0), NodeState::PreOperational),
        (Some(1), NodeState::Operational),
        (Some(2), NodeState::Stopped),
    ] {
        let (state, seen, outputs) = state_after_the_watchdog(behaviour);
        assert_eq!(state, want, "0x1029:01 = {behaviour:?}");
        assert_eq!(outputs, vec![V_REST; 3], "{behaviour:?}: at rest");
        let hb = heartbeats(&seen);
        assert_eq!(hb.last().map(|(_, b)| b.state), Some(want), "{behaviour:?}");
        // The EMCYs go out before the state shows in a heartbeat: the cause comes first.
        let first_emcy = emergencies(&seen).first().map(|(at, _)| *at);
        assert!(first_emcy.is_some_and(|t| hb.iter().all(|(at, _)| *at >= t)));
        // Readings (TPDOs) after the trip only when the node stayed operational.
        let after = readings(&seen)
            .iter()
            .filter(|r| r.status().contains(AxisStatus::WATCHDOG_EXPIRED))
            .count();
        assert_eq!(after > 0, want == NodeState::Operational, "{behaviour:?}");
    }
}

/// An upload (`40 ii ii ss`) of a 1-byte entry: its answer must be `4F ii ii ss vv`; `vv`.
fn upload_u8(h: &mut Harness<UncoupledStage>, index: u16, sub: u8) -> u8 {
    let [lo, hi] = index.to_le_bytes();
    let answers = h.sdo([0x40, lo, hi, sub, 0, 0, 0, 0]);
    let [[0x4F, l, h_, s, v, 0, 0, 0]] = answers[..] else {
        panic!("{index:#06x}:{sub}: {answers:02X?}");
    };
    assert_eq!((l, h_, s), (lo, hi, sub));
    v
}

#[test]
fn each_emcy_sets_the_error_register_and_enters_the_error_history() {
    // Three EMCYs 0xFF01, axis 0 first, register 0x11 (generic, communication).
    let mut h = faulted_by_the_watchdog();
    assert_eq!(h.node.stats().emergencies_sent, 3);
    assert_eq!(upload_u8(&mut h, 0x1001, 0), 0x11);
    assert_eq!(upload_u8(&mut h, 0x1003, 0), 3);
    // Newest first: axis 2's at sub 1, answered 43 (4 bytes). Code 0xFF01 in bits 0–15,
    // the axis in bits 16–23.
    for (sub, axis) in [(1u8, 2u8), (2, 1), (3, 0)] {
        assert_eq!(
            h.sdo([0x40, 0x03, 0x10, sub, 0, 0, 0, 0]),
            [[0x43, 0x03, 0x10, sub, 0x01, 0xFF, axis, 0x00]],
            "sub {sub}"
        );
    }
    // The fault reset of every axis sends EMCY 0x0000: the register clears, the history
    // stays until a master clears it by writing 0 to sub 0.
    for axis in 0..3 {
        for cw in [0x0000, 0x0080] {
            h.controlword(axis, cw);
        }
    }
    assert_eq!(upload_u8(&mut h, 0x1001, 0), 0);
    assert_eq!(h.node.stats().emergencies_sent, 4, "and EMCY 0x0000");
    assert_eq!(upload_u8(&mut h, 0x1003, 0), 3);
    assert_eq!(
        h.sdo([0x2F, 0x03, 0x10, 0x00, 0x00, 0, 0, 0]),
        [[0x60, 0x03, 0x10, 0x00, 0, 0, 0, 0]]
    );
    assert_eq!(upload_u8(&mut h, 0x1003, 0), 0);
}

#[test]
fn a_fault_reset_by_rpdo_controlword_sends_no_fault_at_its_sync() {
    // Error behaviour "no change": the node stays operational after the watchdog, so its
    // RPDOs are taken. Each axis's RPDO1 carries the controlword; it takes effect at the
    // next SYNC: 0x0000, then 0x0080 (bit 7 rising, 15).
    let mut c = quiet_config();
    c.command_watchdog_periods = 2;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.error_behaviour(1);
    h.cycle(Some([V_REST; 3]));
    let mut seen = Vec::new();
    for _ in 0..4 {
        seen.extend(h.cycle(None));
    }
    assert_eq!(emergencies(&seen).len(), 3, "the watchdog tripped");
    assert_eq!(h.node.state(), NodeState::Operational);
    let rpdo = |h: &mut Harness<UncoupledStage>, controlword: u16| {
        for axis in 0..3 {
            h.send(Message::AxisCommand(can_driver::protocol::AxisCommand {
                node: h.node_id,
                axis: can_driver::AxisIndex::new(axis).expect("axis"),
                seq: 0,
                voltage_v: V_REST,
                controlword,
            }));
        }
        h.poll();
        h.cycle(None)
    };
    let first = rpdo(&mut h, 0x0000);
    assert_eq!(emergencies(&first), [], "no reset yet");
    let second = rpdo(&mut h, 0x0080);
    let e = emergencies(&second);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!(
        (e[0].1.code, e[0].1.error_register.bits()),
        (FaultCode::NO_FAULT, 0)
    );
    assert_eq!(upload_u8(&mut h, 0x1001, 0), 0);
    // Switch on disabled (0x0660 with bit 8, sensor valid): the watchdog latch cleared.
    let r = readings(&h.cycle(None));
    assert!(r.iter().all(|r| r.statusword.0 == 0x0760), "{r:?}");
}

#[test]
fn the_error_behaviour_takes_cia_301s_values_only() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    for (b, answer) in [
        (3u8, [0x80, 0x29, 0x10, 0x01, 0x31, 0x00, 0x09, 0x06]),
        (0x80, [0x80, 0x29, 0x10, 0x01, 0x31, 0x00, 0x09, 0x06]),
        (2, [0x60, 0x29, 0x10, 0x01, 0, 0, 0, 0]),
    ] {
        let answers = h.sdo([0x2F, 0x29, 0x10, 0x01, b, 0, 0, 0]);
        assert_eq!(answers, [answer], "0x1029:01 = {b}");
    }
}

#[test]
fn fault_reset_clears_the_fault_and_nmt_start_returns_to_operational() {
    let mut c = quiet_config();
    c.command_watchdog_periods = 2;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.cycle(Some([30.0; 3]));
    // The watchdog (1 ms) runs out in cycle 3; the fault reaction ramps 30 → 25 V at the
    // default 1000 V/s, 5 ms, then the drives are in Fault: only there does a fault reset act
    // (CiA 402 transition 15), so the reset comes after 15 cycles.
    for _ in 0..15 {
        h.cycle(None);
    }
    assert_eq!(h.node.state(), NodeState::PreOperational);
    // Enable operation outside NMT operational: abort 0x08000022 (and the drive stays in
    // Fault anyway: 4 is no transition of Fault).
    assert_eq!(
        h.controlword(0, 0x000F),
        [[0x80, 0x40, 0x60, 0x00, 0x22, 0x00, 0x00, 0x08]]
    );
    // Fault reset (bit 7 rising) of each axis; the last one sends EMCY "no fault".
    let mut e = Vec::new();
    for axis in 0..3 {
        for cw in [0x0000, 0x0080] {
            h.send(Message::SdoRequest(can_driver::protocol::SdoFrame {
                node: h.node_id,
                data: controlword_request(axis, cw),
            }));
            e.extend(emergencies(&h.poll()));
        }
    }
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!(e[0].1.code, FaultCode::NO_FAULT);
    assert_eq!(
        h.node.state(),
        NodeState::PreOperational,
        "the master starts it"
    );
    h.send(Message::Nmt(can_driver::protocol::Nmt {
        command: can_driver::protocol::NmtCommand::Start,
        target: Some(h.node_id),
    }));
    h.poll();
    assert_eq!(h.node.state(), NodeState::Operational);
    let r = readings(&h.cycle(None));
    assert!(
        r.iter()
            .all(|r| !r.status().contains(AxisStatus::WATCHDOG_EXPIRED))
    );
    assert!(
        r.iter()
            .all(|r| !r.status().contains(AxisStatus::OUTPUT_ENABLED))
    );
}

#[test]
fn controller_heartbeat_timeout_faults_the_node() {
    let mut c = quiet_config();
    c.heartbeat_timeout_s = Some(0.005);
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.controller_heartbeat();
    let mut seen = Vec::new();
    for _ in 0..30 {
        seen.extend(h.cycle(Some([V_REST; 3])));
    }
    let e = emergencies(&seen);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].1.code, FaultCode::HEARTBEAT_TIMEOUT);
    assert_eq!(e[0].0, Duration::from_millis(5));
    // CiA 301 error register: generic (bit 0) and communication (bit 4) error.
    assert_eq!(e[0].1.error_register.bits(), 0x11);
    // The default error behaviour: pre-operational; every axis latched in Fault (CiA 402:
    // statusword bits 0-3 and 6 = x0xx 1000), the controller's heartbeat being the node's.
    assert_eq!(h.node.state(), NodeState::PreOperational);
    for axis in 0..3u16 {
        let [lo, hi] = (0x6041 + 0x800 * axis).to_le_bytes();
        let answer = h.sdo([0x40, lo, hi, 0x00, 0, 0, 0, 0]);
        let word = u16::from_le_bytes([answer[0][4], answer[0][5]]);
        assert_eq!(word & 0x4F, 0x08, "axis {axis}: 0x{word:04X}");
    }
}

/// NMT reset forgets the controller's heartbeat: after a reset and a start, a controller that
/// has sent none since is not timed out (the consumer starts at the first heartbeat, CiA 301
/// §7.2.8.3.2.2); the heartbeat seen before the reset does not count.
#[test]
fn an_nmt_reset_forgets_the_controllers_last_heartbeat() {
    use can_driver::protocol::{Nmt, NmtCommand};
    let mut c = quiet_config();
    c.heartbeat_timeout_s = Some(0.005);
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.controller_heartbeat();
    h.cycle(Some([V_REST; 3]));
    for command in [NmtCommand::ResetNode, NmtCommand::Start] {
        h.send(Message::Nmt(Nmt {
            command,
            target: Some(h.node_id),
        }));
        h.poll();
    }
    let mut seen = Vec::new();
    for _ in 0..30 {
        seen.extend(h.cycle(None));
    }
    assert_eq!(
        emergencies(&seen),
        vec![],
        "no heartbeat timeout after the reset"
    );
    assert_eq!(h.node.state(), NodeState::Operational);
}

/// NMT reset clears the error register the EMCYs carry: after the watchdog's fault (register
/// 0x11) and a reset, the EMCY of a short RPDO (`0x8210`) carries 0.
#[test]
fn an_nmt_reset_clears_the_error_register_the_next_emcy_carries() {
    use can_driver::protocol::{Nmt, NmtCommand};
    use can_driver::{CanId, Frame, Transport};
    let mut h = faulted_by_the_watchdog();
    let e = emergencies(&h.seen);
    assert_eq!(e[0].1.error_register.bits(), 0x11);
    for command in [NmtCommand::ResetNode, NmtCommand::Start] {
        h.send(Message::Nmt(Nmt {
            command,
            target: Some(h.node_id),
        }));
        h.poll();
    }
    assert_eq!(h.node.state(), NodeState::Operational);
    let short = Frame::new(CanId::standard(0x201).expect("id"), &[0, 0, 1]).expect("frame");
    h.ctl.send(&short).expect("send");
    let e = emergencies(&h.poll());
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!(
        (e[0].1.code, e[0].1.error_register.bits()),
        (FaultCode::PDO_LENGTH, 0)
    );
}

#[test]
fn drop_rate_drops_that_fraction_of_readings_and_leaves_sequence_gaps() {
    let mut c = quiet_config();
    c.faults.drop_rate = 0.25;
    c.faults.drop_seed = 42;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    let cycles = 2000;
    for _ in 0..cycles {
        h.cycle(Some([V_REST; 3]));
    }
    let r = readings(&h.seen);
    let s = h.node.stats();
    assert_eq!(r.len() as u64 + s.readings_dropped, 3 * cycles as u64);
    let frac = s.readings_dropped as f64 / (3.0 * cycles as f64);
    // Binomial(6000, 0.25): σ = 0.0056; 4σ.
    assert!((frac - 0.25).abs() < 0.023, "dropped fraction {frac}");
    // The sequence numbers of the axis-0 stream show exactly the dropped ones as gaps (drops
    // before the first and after the last reading received cannot show).
    let seqs: Vec<u8> = r
        .iter()
        .filter(|r| r.axis.get() == 0)
        .map(|r| r.seq)
        .collect();
    let mut tracker = can_driver::SequenceTracker::new();
    for s in &seqs {
        let _ = tracker.observe(*s);
    }
    let (first, last) = (seqs[0], seqs[seqs.len() - 1]);
    let trailing = ((cycles - 1) as u8).wrapping_sub(last);
    let dropped0 = cycles as u64 - seqs.len() as u64;
    assert_eq!(
        tracker.stats().missed,
        dropped0 - u64::from(first) - u64::from(trailing)
    );
}

#[test]
fn reading_delay_holds_each_reading_back_by_that_time() {
    let mut c = quiet_config();
    c.faults.reading_delay_s = 200e-6;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for _ in 0..10 {
        // SYNC at k·T, then poll again at k·T + 200 µs.
        let k = h.cycle;
        let at_sync = readings(&h.cycle(Some([V_REST; 3])));
        assert!(at_sync.is_empty(), "held back");
        let t = h.period * k + Duration::from_micros(200);
        h.clock.set(t);
        h.node.poll(t).expect("poll");
        let got = h.drain();
        let r = readings(&got);
        assert_eq!(r.len(), 3);
        assert!(got.iter().all(|s| s.at == t));
    }
    assert_eq!(h.node.stats().readings_delayed, 30);
}

#[test]
fn stuck_sensor_holds_its_value_after_the_cycle() {
    let mut c = quiet_config();
    c.faults.stuck_sensor = Some(StuckSensor {
        axis: 1,
        after_cycle: 5,
    });
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    let mut by_cycle = Vec::new();
    for k in 0..40 {
        let v = 25.0 + 0.5 * f64::from(k);
        by_cycle.push(readings(&h.cycle(Some([v; 3]))));
    }
    let held = by_cycle[5][1].position_m;
    for r in &by_cycle[6..] {
        assert_eq!(r[1].position_m, held, "axis 1 stuck");
        assert!(r[1].status().contains(AxisStatus::SENSOR_VALID), "silently");
    }
    assert!(
        by_cycle[39][0].position_m > by_cycle[6][0].position_m + 1e-6,
        "axis 0 moves"
    );
    assert!(by_cycle[39][0].position_m > held + 1e-6);
}

#[test]
fn silence_after_n_cycles_means_no_frame_at_all() {
    let mut c = quiet_config();
    c.faults.silent_after_cycles = Some(10);
    c.heartbeat_period_s = 0.001;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for k in 0..100 {
        let out = h.cycle(Some([V_REST; 3]));
        if k < 10 {
            assert_eq!(readings(&out).len(), 3, "cycle {k}");
        } else if k == 10 {
            // A heartbeat due at the SYNC instant itself still precedes the silence.
            assert!(readings(&out).is_empty(), "cycle {k}: {out:?}");
        } else {
            assert!(out.is_empty(), "cycle {k}: {out:?}");
        }
    }
    assert!(h.node.stats().suppressed_frames >= 270);
}

fn arb_faults() -> impl Strategy<Value = NodeConfig> {
    (
        0.0..0.5f64,
        prop_oneof![Just(0.0), 0.0..400e-6f64],
        prop::option::of(0u64..50),
        prop::option::of((0u8..3, 0u64..50)),
        1u32..6,
    )
        .prop_map(|(drop, delay, silent, stuck, wd)| {
            let mut c = quiet_config();
            c.faults.drop_rate = drop;
            c.faults.reading_delay_s = delay;
            c.faults.silent_after_cycles = silent;
            c.faults.stuck_sensor =
                stuck.map(|(axis, after_cycle)| StuckSensor { axis, after_cycle });
            c.command_watchdog_periods = wd;
            c
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn output_voltage_never_leaves_the_amplifier_range(
        config in arb_faults(),
        commands in prop::collection::vec(
            prop::option::of(prop::array::uniform3(-500.0..500.0f64)), 60..120),
        // A master's controlwords by SDO: (cycle, axis, Shutdown / Switch on / Enable
        // operation / Quick stop / Disable voltage / Fault reset).
        control in prop::collection::vec(
            (0usize..120, 0u8..3, prop::sample::select(vec![6u16, 7, 0xF, 2, 0, 0x80])),
            0..6,
        ),
    ) {
        let mut h = Harness::uncoupled(config);
        h.start_and_enable();
        for (k, cmd) in commands.iter().enumerate() {
            for (at, axis, cw) in &control {
                if *at == k {
                    h.send(Message::SdoRequest(can_driver::protocol::SdoFrame {
                        node: h.node_id,
                        data: controlword_request(*axis, *cw),
                    }));
                }
            }
            h.cycle(*cmd);
            for v in h.node.output_voltages_v() {
                prop_assert!((V_MIN..=V_MAX).contains(&v), "cycle {k}: {v} V");
            }
            prop_assert!(h.node.physics().position_m(0).is_finite());
        }
    }
}

/// A sensor that reads past what the wire carries (i32 of 1 pm: ±2.147483647 mm) on two axes.
struct FarOut {
    t: f64,
}

impl StagePhysics for FarOut {
    fn axes(&self) -> usize {
        3
    }
    fn advance(&mut self, _: &[f64], dt_s: f64) {
        self.t += dt_s;
    }
    fn position_m(&self, axis: usize) -> f64 {
        [3e-3, -3e-3, 1e-3][axis]
    }
    fn velocity_m_per_s(&self, _: usize) -> f64 {
        0.0
    }
    fn hysteresis_v(&self, _: usize) -> f64 {
        0.0
    }
    fn time_s(&self) -> f64 {
        self.t
    }
    fn name(&self) -> &'static str {
        "far out"
    }
}

#[test]
fn a_position_beyond_the_wire_range_is_sent_saturated_and_flagged_overrange() {
    let mut h = Harness::with_physics(FarOut { t: 0.0 }, &drives(), quiet_config());
    h.start_and_enable();
    let r = readings(&h.cycle(Some([V_REST; 3])));
    assert_eq!(r.len(), 3, "{r:?}");
    // i32::MAX pm = 2.147483647 mm, by hand; the sign is kept.
    let want = [2.147483647e-3, -2.147483647e-3, 1e-3];
    for (r, want) in r.iter().zip(want) {
        let i = usize::from(r.axis.get());
        assert!((r.position_m - want).abs() < 1e-15, "axis {i}: {r:?}");
        assert!(r.status().contains(AxisStatus::SENSOR_VALID), "{r:?}");
        assert_eq!(
            r.status().contains(AxisStatus::SENSOR_OVERRANGE),
            i < 2,
            "only the axes past the range are flagged: {r:?}"
        );
    }
}
