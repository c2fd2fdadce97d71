//! The virtual node on the in-process bus in simulated time: NMT, heartbeat, readings at SYNC
//! with the one-sample command delay (checked against an independently driven copy of the
//! physics), CONTROL, CONFIG acks, voltage clamping and malformed frames.

mod node_common;

use std::time::Duration;

use can_driver::protocol::{
    AckStatus, AxisStatus, ConfigWrite, Control, ControlRequest, NodeState, Parameter,
};
use can_driver::{AxisIndex, AxisMask, CanId, Frame, Message, Transport};
use node_common::*;
use virtual_stage::{NodeHysteresis, StagePhysics, UncoupledStage};

#[test]
fn boots_to_pre_operational_and_reads_only_when_operational() {
    let mut h = Harness::uncoupled(quiet_config());
    let boot = h.poll();
    let hb = heartbeats(&boot);
    assert_eq!(hb.len(), 1, "one boot-up heartbeat");
    assert_eq!(hb[0].1.state, NodeState::Boot);
    assert_eq!(h.node.state(), NodeState::PreOperational);
    assert!(readings(&h.cycle(None)).is_empty(), "no readings in pre-op");
    h.send(Message::Nmt(can_driver::protocol::Nmt {
        command: can_driver::protocol::NmtCommand::Start,
        target: None,
    }));
    h.poll();
    assert_eq!(h.node.state(), NodeState::Operational);
    let r = readings(&h.cycle(None));
    assert_eq!(r.len(), 3);
    for (i, r) in r.iter().enumerate() {
        assert_eq!(usize::from(r.axis.get()), i);
        assert!(r.status.contains(AxisStatus::SENSOR_VALID));
        assert!(!r.status.contains(AxisStatus::OUTPUT_ENABLED));
        assert!(r.position_m.abs() < 1e-12, "starts at home");
    }
}

#[test]
fn readings_answer_each_sync_with_consecutive_sequence_numbers() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    let mut seqs = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..300 {
        let r = readings(&h.cycle(Some([V_REST; 3])));
        assert_eq!(r.len(), 3, "one reading per axis per SYNC");
        for r in r {
            seqs[usize::from(r.axis.get())].push(r.seq);
        }
    }
    for s in &seqs {
        for (k, v) in s.iter().enumerate() {
            assert_eq!(*v, (k % 256) as u8, "reading seq wraps at 256");
        }
    }
}

#[test]
fn a_command_after_sync_n_takes_effect_at_sync_n_plus_1() {
    // Independent truth: a second copy of the physics driven with the voltage schedule the
    // CANopen timing prescribes (command of cycle n held over [t_{n+1}, t_{n+2})).
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    let mut truth = UncoupledStage::new(&axes(), NodeHysteresis::None);
    let t = h.period.as_secs_f64();
    let step_at = 10u32;
    let cmd = |k: u32| {
        if k >= step_at {
            [35.0, 20.0, 30.0]
        } else {
            [V_REST; 3]
        }
    };
    let mut applied = [V_REST; 3];
    let mut last_cmd_seq = None;
    for k in 0..60u32 {
        let r = readings(&h.cycle(Some(cmd(k))));
        // Reading k is the truth at k·T; the command applied from SYNC k is that of cycle k−1.
        for r in &r {
            let i = usize::from(r.axis.get());
            assert!(
                (r.position_m - truth.position_m(i)).abs() <= 0.5e-12,
                "cycle {k} axis {i}: node {} vs truth {}",
                r.position_m,
                truth.position_m(i)
            );
            if k >= 1 {
                assert_eq!(
                    r.applied_seq,
                    (k - 1) as u8,
                    "applied_seq names cycle k−1's command"
                );
            }
        }
        if k == step_at + 1 {
            // The step was commanded after SYNC 10: reading 11 is still at rest.
            assert!(r.iter().all(|r| r.position_m.abs() < 1e-12));
        }
        if k == step_at + 2 {
            assert!(
                r[0].position_m > 1e-9,
                "moved after SYNC 11: {}",
                r[0].position_m
            );
        }
        if k >= 1 {
            applied = cmd(k - 1);
        }
        truth.advance(&applied, t);
        last_cmd_seq = Some(k);
    }
    assert_eq!(last_cmd_seq, Some(59));
    // And the static value by hand: 35 V → x = 70 µm, q = 20 µm; 20 V → q = −10 µm.
    for _ in 0..200 {
        h.cycle(Some(cmd(100)));
    }
    let r = readings(&h.cycle(Some(cmd(100))));
    assert!(
        (r[0].position_m - 20e-6).abs() < 1e-10,
        "{}",
        r[0].position_m
    );
    assert!(
        (r[1].position_m + 10e-6).abs() < 1e-10,
        "{}",
        r[1].position_m
    );
    assert!(
        (r[2].position_m - 10e-6).abs() < 1e-10,
        "{}",
        r[2].position_m
    );
}

#[test]
fn heartbeat_comes_every_configured_period_with_a_counter() {
    let mut c = quiet_config();
    c.heartbeat_period_s = 0.01;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for _ in 0..400 {
        h.cycle(Some([V_REST; 3]));
    }
    let hb = heartbeats(&h.seen);
    // Boot-up at 0, then every 10 ms over 0.2 s (400 cycles of 0.5 ms): 20 more.
    assert_eq!(
        hb.len(),
        1 + 19,
        "{:?}",
        hb.iter().map(|x| x.0).collect::<Vec<_>>()
    );
    for (n, (at, b)) in hb.iter().enumerate().skip(1) {
        assert_eq!(*at, Duration::from_millis(10) * n as u32);
        assert_eq!(b.counter, n as u8);
        assert_eq!(b.state, NodeState::Operational);
        assert_eq!(b.enabled.bits(), 0b111);
    }
}

#[test]
fn config_writes_are_acknowledged_with_the_value_in_effect() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    let write = |h: &mut Harness<UncoupledStage>, token: u8, parameter: Parameter| {
        h.send(Message::ConfigWrite(ConfigWrite {
            node: h.node_id,
            token,
            parameter,
        }));
        let acks: Vec<_> = h
            .poll()
            .into_iter()
            .filter_map(|s| match s.message {
                Message::ConfigAck(a) => Some(a),
                _ => None,
            })
            .collect();
        assert_eq!(acks.len(), 1);
        assert_eq!(acks[0].token, token);
        acks[0]
    };
    let a = write(&mut h, 1, Parameter::LoopRate { rate_hz: 5000.0 });
    assert_eq!(a.status, AckStatus::Accepted);
    assert_eq!(a.parameter, Parameter::LoopRate { rate_hz: 5000.0 });
    let a = write(&mut h, 2, Parameter::CommandWatchdog { timeout_s: 2e-3 });
    assert_eq!(a.status, AckStatus::Accepted);
    let a = write(&mut h, 3, Parameter::HeartbeatPeriod { period_s: 0.05 });
    assert_eq!(a.status, AckStatus::Accepted);
    assert_eq!(a.parameter, Parameter::HeartbeatPeriod { period_s: 0.05 });
    let axis = AxisIndex::new(1).expect("axis");
    let a = write(
        &mut h,
        4,
        Parameter::VoltageMax {
            axis,
            voltage_v: 150.0,
        },
    );
    assert_eq!(a.status, AckStatus::OutOfRange, "beyond the amplifier");
    assert_eq!(
        a.parameter,
        Parameter::VoltageMax {
            axis,
            voltage_v: V_MAX
        }
    );
    let a = write(
        &mut h,
        5,
        Parameter::VoltageMax {
            axis,
            voltage_v: 30.0,
        },
    );
    assert_eq!(a.status, AckStatus::Accepted);
    let a = write(
        &mut h,
        6,
        Parameter::RestVoltage {
            axis: AxisIndex::new(4).expect("axis"),
            voltage_v: 0.0,
        },
    );
    assert_eq!(a.status, AckStatus::Rejected, "the node has 3 axes");
}

#[test]
fn a_disabled_axis_ramps_to_a_newly_written_rest_voltage() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 2000.0;
    let mut h = Harness::uncoupled(c);
    h.poll();
    h.send(Message::ConfigWrite(ConfigWrite {
        node: h.node_id,
        token: 1,
        parameter: Parameter::RestVoltage {
            axis: AxisIndex::new(0).expect("axis"),
            voltage_v: 30.0,
        },
    }));
    h.poll();
    // 5 V at 2000 V/s: 2.5 ms = 5 cycles of 0.5 ms. After 2 cycles (1 ms): 25 + 2 = 27 V.
    for _ in 0..2 {
        h.cycle(None);
    }
    h.clock.set(h.now());
    h.poll();
    let v = h.node.output_voltages_v();
    assert!((v[0] - 27.0).abs() < 1e-9, "{}", v[0]);
    assert_eq!(v[1], V_REST, "other axes untouched");
    for _ in 0..10 {
        h.cycle(None);
    }
    assert_eq!(
        h.node.output_voltages_v()[0],
        30.0,
        "the ramp ends at the new rest"
    );
}

#[test]
fn voltages_are_clamped_to_the_amplifier_range_and_flagged() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    h.cycle(Some([400.0, -100.0, 50.0]));
    let r = readings(&h.cycle(Some([400.0, -100.0, 50.0])));
    assert_eq!(h.node.output_voltages_v(), vec![V_MAX, V_MIN, 50.0]);
    assert!(r[0].status.contains(AxisStatus::VOLTAGE_LIMIT));
    assert!(r[1].status.contains(AxisStatus::VOLTAGE_LIMIT));
    assert!(!r[2].status.contains(AxisStatus::VOLTAGE_LIMIT));
    assert_eq!(h.node.stats().commands_clamped, 4);
}

#[test]
fn disable_is_immediate_and_safe_stop_ramps_at_the_configured_rate() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 2000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.cycle(Some([45.0, 45.0, 45.0]));
    h.cycle(None);
    assert_eq!(h.node.output_voltages_v(), vec![45.0; 3]);
    h.send(Message::Control(Control {
        node: h.node_id,
        request: ControlRequest::Disable,
        axes: AxisMask::single(AxisIndex::new(0).expect("axis")),
        token: 2,
    }));
    h.send(Message::Control(Control {
        node: h.node_id,
        request: ControlRequest::SafeStop,
        axes: AxisMask::single(AxisIndex::new(1).expect("axis")),
        token: 3,
    }));
    h.poll();
    let v = h.node.output_voltages_v();
    assert_eq!(v[0], V_REST, "disable: output to rest at once");
    assert_eq!(v[1], 45.0, "safe stop starts from the output");
    // 20 V at 2000 V/s: 10 ms = 20 cycles. After 5 cycles (2.5 ms): 45 − 5 = 40 V.
    for _ in 0..5 {
        h.cycle(Some([45.0; 3]));
    }
    let v = h.node.output_voltages_v();
    assert!((v[1] - 40.0).abs() < 1e-9, "{}", v[1]);
    assert_eq!(v[2], 45.0, "axis 2 untouched");
    let r = readings(&h.cycle(None));
    assert!(r[1].status.contains(AxisStatus::SAFE_STOP));
    assert!(!r[0].status.contains(AxisStatus::OUTPUT_ENABLED));
    for _ in 0..20 {
        h.cycle(Some([45.0; 3]));
    }
    assert_eq!(h.node.output_voltages_v()[1], V_REST, "ramp ends at rest");
}

#[test]
fn malformed_frames_are_ignored_and_counted() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    let id = |raw| CanId::standard(raw).expect("id");
    let bad = [
        Frame::new(id(0x201), &[0, 0, 1]).expect("frame"), // command of wrong length
        Frame::new(id(0x201), &[9, 0, 0, 0, 0, 0]).expect("frame"), // axis 9
        Frame::new(id(0x401), &[9, 1, 0]).expect("frame"), // unknown request
        Frame::new(id(0x601), &[77, 0xFF, 0, 0, 0, 0, 0, 0]).expect("frame"), // unknown param
        Frame::new(id(0x080), &[1, 2]).expect("frame"),    // SYNC of wrong length
        Frame::new(id(0x000), &[0x03, 0]).expect("frame"), // unknown NMT command
    ];
    for f in &bad {
        h.ctl.send(f).expect("send");
    }
    let out = h.poll();
    assert!(out.is_empty(), "no answer to malformed frames: {out:?}");
    assert_eq!(h.node.stats().malformed_frames, bad.len() as u64);
    assert_eq!(h.node.stats().syncs, 0, "a short SYNC is not a SYNC");
    // Still working.
    h.cycle(Some([30.0; 3]));
    assert_eq!(readings(&h.cycle(None)).len(), 3);
    assert_eq!(h.node.output_voltages_v(), vec![30.0; 3]);
}

#[test]
fn commands_for_other_nodes_and_disabled_axes_are_ignored() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    h.send(Message::AxisCommand(can_driver::protocol::AxisCommand {
        node: can_driver::NodeId::new(2).expect("id"),
        axis: AxisIndex::new(0).expect("axis"),
        seq: 0,
        voltage_v: 80.0,
    }));
    h.cycle(None);
    h.cycle(None);
    assert_eq!(h.node.output_voltages_v(), vec![V_REST; 3]);
}

#[test]
fn packed_commands_and_packed_readings_over_can_fd() {
    let mut c = quiet_config();
    c.packed_readings = true;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    let packed = |h: &Harness<UncoupledStage>, seq: u8, v: f64| {
        h.send(Message::PackedCommands(
            can_driver::protocol::PackedCommands {
                node: h.node_id,
                seq,
                voltages_v: [Some(v), Some(v), Some(v), None, None, None],
            },
        ));
    };
    let mut got = Vec::new();
    for k in 0..30u8 {
        h.clock.set(h.now());
        h.send(Message::Sync(can_driver::protocol::Sync {
            cycle: u32::from(k),
        }));
        got.extend(h.poll());
        packed(&h, k, 35.0);
        h.poll();
        h.cycle += 1;
    }
    let p: Vec<_> = got
        .iter()
        .filter_map(|s| match s.message {
            Message::PackedReadings(p) => Some(p),
            _ => None,
        })
        .collect();
    assert_eq!(p.len(), 30, "one packed frame per SYNC");
    assert!(readings(&got).is_empty());
    for (k, p) in p.iter().enumerate() {
        assert_eq!(p.seq, k as u8);
        assert!(p.samples[3].is_none());
        if k >= 1 {
            assert_eq!(p.applied_seq, (k - 1) as u8);
        }
    }
    assert_eq!(h.node.output_voltages_v(), vec![35.0; 3]);
}
