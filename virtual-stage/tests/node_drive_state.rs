//! Each axis of the node is a CiA 402 drive: its state machine walked by SDO writes of the
//! controlword (`0x6040 + 0x800·a`) and read back in the statusword (`0x6041 + 0x800·a`),
//! byte for byte as a CANopen master sees them.
//!
//! The frames are CiA 301 §7.2.4.3's expedited transfers, written out by hand: a download of
//! 2 bytes is `2B ii ii ss vv vv 00 00` (command: `001` download, n = 2 unused bytes, e = 1,
//! s = 1), of 1 byte `2F …`, of 3 bytes `27 …`; its answer `60 ii ii ss 00 00 00 00`. An
//! upload is `40 ii ii ss 00 00 00 00`, answered `4B ii ii ss vv vv 00 00` (2 bytes) or `4F ii
//! ii ss vv 00 00 00` (1 byte). An abort is `80 ii ii ss` and the code, little-endian.
//!
//! The statuswords are CiA 402-2's state coding (bits 0–3, 5, 6) with the node's flags: bit 9
//! remote always, bit 10 target reached while the output is at its target, bit 4 voltage
//! enabled while the output is driven. Switch on disabled `0x0660`, Ready to switch on
//! `0x0621`, Switched on `0x0623`, Operation enabled `0x0637`, Quick stop active (ramping)
//! `0x0217`, Fault `0x0628` (`0x4628` with flexstage's bit 14, watchdog expired).

mod node_common;

use can_driver::Message;
use can_driver::protocol::{AxisStatus, FaultCode, Nmt, NmtCommand, NodeState, SdoFrame};
use node_common::*;
use virtual_stage::UncoupledStage;

/// Sends one SDO request to the node, polls it and returns its one answer.
fn sdo(h: &mut Harness<UncoupledStage>, request: [u8; 8]) -> [u8; 8] {
    let answers = h.sdo(request);
    assert_eq!(answers.len(), 1, "one answer: {answers:02X?}");
    answers[0]
}

/// The index bytes of `base + 0x800·axis`.
fn index(base: u16, axis: u8) -> [u8; 2] {
    (base + 0x800 * u16::from(axis)).to_le_bytes()
}

/// Writes controlword `cw` to `axis`: the answer.
fn controlword(h: &mut Harness<UncoupledStage>, axis: u8, cw: u16) -> [u8; 8] {
    sdo(h, controlword_request(axis, cw))
}

/// The download answer for `base` of `axis`.
fn written(base: u16, axis: u8) -> [u8; 8] {
    let [i0, i1] = index(base, axis);
    [0x60, i0, i1, 0x00, 0, 0, 0, 0]
}

/// The abort of `base` of `axis` with `code`.
fn aborted(base: u16, axis: u8, code: u32) -> [u8; 8] {
    let [i0, i1] = index(base, axis);
    let [c0, c1, c2, c3] = code.to_le_bytes();
    [0x80, i0, i1, 0x00, c0, c1, c2, c3]
}

/// Reads the 2-byte object `base` of `axis`.
fn read16(h: &mut Harness<UncoupledStage>, base: u16, axis: u8) -> u16 {
    let [i0, i1] = index(base, axis);
    let answer = sdo(h, [0x40, i0, i1, 0x00, 0, 0, 0, 0]);
    assert_eq!(answer[..4], [0x4B, i0, i1, 0x00], "{answer:02X?}");
    u16::from_le_bytes([answer[4], answer[5]])
}

fn nmt(h: &mut Harness<UncoupledStage>, command: NmtCommand) {
    h.send(Message::Nmt(Nmt {
        command,
        target: Some(h.node_id),
    }));
    h.poll();
}

#[test]
fn the_controlword_walks_each_axis_to_operation_enabled_and_the_statusword_follows() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll(); // boot: pre-operational, every axis in Switch on disabled (transition 1)
    for axis in 0..3 {
        assert_eq!(read16(&mut h, 0x6041, axis), 0x0660, "axis {axis}");
        assert_eq!(read16(&mut h, 0x6040, axis), 0x0000);
    }
    // Shutdown (2) and Switch on (3) in pre-operational; Enable operation refused there.
    assert_eq!(controlword(&mut h, 1, 0x0006), written(0x6040, 1));
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0621);
    assert_eq!(controlword(&mut h, 1, 0x0007), written(0x6040, 1));
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0623);
    assert_eq!(
        controlword(&mut h, 1, 0x000F),
        aborted(0x6040, 1, 0x0800_0022)
    );
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0623, "still Switched on");
    // Operational: Enable operation (4). The other axes stay in Switch on disabled.
    nmt(&mut h, NmtCommand::Start);
    assert_eq!(controlword(&mut h, 1, 0x000F), written(0x6040, 1));
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0637);
    assert_eq!(read16(&mut h, 0x6040, 1), 0x000F);
    assert_eq!(read16(&mut h, 0x6041, 0), 0x0660);
    // Only axis 1 takes commands: its reading says output enabled, the others' do not.
    h.cycle(Some([40.0; 3]));
    let r = readings(&h.cycle(None));
    let enabled: Vec<bool> = r
        .iter()
        .map(|r| r.status().contains(AxisStatus::OUTPUT_ENABLED))
        .collect();
    assert_eq!(enabled, [false, true, false]);
    assert_eq!(h.node.output_voltages_v()[1], 40.0);
    // A command a state does not allow is not executed, and the write succeeds: Switch on
    // (0x0007) in Switch on disabled.
    assert_eq!(controlword(&mut h, 2, 0x0007), written(0x6040, 2));
    assert_eq!(read16(&mut h, 0x6041, 2), 0x0660);
}

#[test]
fn quick_stop_ramps_to_rest_then_disables_and_a_fault_reset_needs_the_fault_state() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 1000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for _ in 0..4 {
        h.cycle(Some([35.0; 3]));
    }
    // Quick stop (11) on axis 0: it ramps 35 → 25 V at 1000 V/s, 10 ms = 20 periods.
    assert_eq!(controlword(&mut h, 0, 0x0002), written(0x6040, 0));
    assert_eq!(read16(&mut h, 0x6041, 0), 0x0217);
    for _ in 0..10 {
        h.cycle(Some([35.0; 3]));
    }
    let v = h.node.output_voltages_v();
    assert_eq!(
        v[1..],
        [35.0, 35.0],
        "the others still follow their commands"
    );
    assert!(v[0] > 25.0 && v[0] < 35.0, "half-way down: {v:?}");
    for _ in 0..12 {
        h.cycle(Some([35.0; 3]));
    }
    // The ramp is over: option 2 goes on to Switch on disabled (12).
    assert_eq!(h.node.output_voltages_v()[0], V_REST);
    assert_eq!(read16(&mut h, 0x6041, 0), 0x0660);
    // A fault reset outside Fault does nothing.
    assert_eq!(controlword(&mut h, 0, 0x0080), written(0x6040, 0));
    assert_eq!(read16(&mut h, 0x6041, 0), 0x0660);
}

#[test]
fn a_fault_reset_by_controlword_of_every_axis_ends_the_node_fault() {
    let mut h = faulted_by_the_watchdog();
    assert_eq!(h.node.state(), NodeState::PreOperational);
    // Fault 0x0628 with flexstage's bit 14, watchdog expired: 0x4628.
    for axis in 0..3 {
        assert_eq!(read16(&mut h, 0x6041, axis), 0x4628, "axis {axis}");
    }
    // Fault reset (15) of axes 0 and 1: no EMCY "no fault" while axis 2 is faulted.
    for axis in 0..2 {
        assert_eq!(controlword(&mut h, axis, 0x0080), written(0x6040, axis));
        assert_eq!(read16(&mut h, 0x6041, axis), 0x0660);
    }
    // Bit 7 must rise: a second 0x0080 on axis 0 is no new reset, and 0x0080 on axis 2 ends
    // the node's fault with EMCY "no fault".
    h.send(Message::SdoRequest(SdoFrame {
        node: h.node_id,
        data: [0x2B, 0x40, 0x70, 0x00, 0x80, 0x00, 0, 0],
    }));
    let seen = h.poll();
    let emcy: Vec<FaultCode> = seen
        .iter()
        .filter_map(|s| match s.message {
            Message::Emergency(e) => Some(e.code),
            _ => None,
        })
        .collect();
    assert_eq!(emcy, [FaultCode::NO_FAULT]);
    // The NMT state is the master's to change: pre-operational sends no readings until
    // it starts the node.
    assert_eq!(h.node.state(), NodeState::PreOperational);
    assert_eq!(read16(&mut h, 0x6041, 2), 0x0660);
    assert!(readings(&h.cycle(None)).is_empty());
    h.send(Message::Nmt(Nmt {
        command: NmtCommand::Start,
        target: Some(h.node_id),
    }));
    h.poll();
    assert_eq!(h.node.state(), NodeState::Operational);
    let r = readings(&h.cycle(None));
    assert!(
        r.iter()
            .all(|r| r.status().bits() == AxisStatus::SENSOR_VALID),
        "{r:?}"
    );
}

#[test]
fn refusals_of_the_drive_objects_carry_their_abort_codes() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // The statusword and the mode display are read-only.
    assert_eq!(
        sdo(&mut h, [0x2B, 0x41, 0x60, 0x00, 0x37, 0x06, 0, 0]),
        aborted(0x6041, 0, 0x0601_0002)
    );
    assert_eq!(
        sdo(&mut h, [0x2F, 0x61, 0x68, 0x00, 0xFF, 0, 0, 0]),
        aborted(0x6061, 1, 0x0601_0002)
    );
    // A controlword of 3 bytes or 1 byte.
    assert_eq!(
        sdo(&mut h, [0x27, 0x40, 0x60, 0x00, 0x06, 0x00, 0x00, 0]),
        aborted(0x6040, 0, 0x0607_0012)
    );
    assert_eq!(
        sdo(&mut h, [0x2F, 0x40, 0x60, 0x00, 0x06, 0, 0, 0]),
        aborted(0x6040, 0, 0x0607_0013)
    );
    // An axis the node (3 axes) does not have: 0x6040 + 0x800·3.
    assert_eq!(
        controlword(&mut h, 3, 0x0006),
        aborted(0x6040, 3, 0x0602_0000)
    );
    // Modes of operation: the cyclic voltage mode (-1) and none (0) are taken; CSP (8) is
    // not run yet, 1 (profile position) never: value range 0x06090030.
    for mode in [8u8, 1] {
        assert_eq!(
            sdo(&mut h, [0x2F, 0x60, 0x60, 0x00, mode, 0, 0, 0]),
            aborted(0x6060, 0, 0x0609_0030),
            "mode {mode}"
        );
    }
    assert_eq!(
        sdo(&mut h, [0x2F, 0x60, 0x60, 0x00, 0xFF, 0, 0, 0]),
        written(0x6060, 0)
    );
    assert_eq!(
        sdo(&mut h, [0x40, 0x60, 0x60, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x60, 0x60, 0x00, 0xFF, 0, 0, 0]
    );
    // The display shows the mode the node runs: -1, also on axis 2 whose 0x6060 is 0.
    assert_eq!(
        sdo(&mut h, [0x40, 0x61, 0x70, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x61, 0x70, 0x00, 0xFF, 0, 0, 0]
    );
    assert_eq!(
        sdo(&mut h, [0x40, 0x60, 0x70, 0x00, 0, 0, 0, 0]),
        [0x4F, 0x60, 0x70, 0x00, 0x00, 0, 0, 0]
    );
}

#[test]
fn leaving_nmt_operational_quick_stops_every_axis_with_a_ramp() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 1000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for _ in 0..3 {
        h.cycle(Some([35.0; 3]));
    }
    // NMT enter pre-operational: each drive in Quick stop active (11), ramping 35 → 25 V at
    // 1000 V/s (10 ms), not at rest at once.
    let t0 = h.now();
    h.clock.set(t0);
    nmt(&mut h, NmtCommand::EnterPreOperational);
    for axis in 0..3 {
        assert_eq!(read16(&mut h, 0x6041, axis), 0x0217, "axis {axis}");
    }
    assert_eq!(h.node.output_voltages_v(), [35.0; 3]);
    h.clock.set(t0 + std::time::Duration::from_millis(5));
    h.poll();
    assert!(
        h.node
            .output_voltages_v()
            .iter()
            .all(|&v| (v - 30.0).abs() < 1e-9),
        "half-way after 5 ms: {:?}",
        h.node.output_voltages_v()
    );
    // After the ramp, 12: Switch on disabled.
    h.clock.set(t0 + std::time::Duration::from_millis(11));
    h.poll();
    assert_eq!(h.node.output_voltages_v(), [V_REST; 3]);
    for axis in 0..3 {
        assert_eq!(read16(&mut h, 0x6041, axis), 0x0660, "axis {axis}");
    }
}

/// Sends axis `axis`'s RPDO with `voltage_v` and controlword `cw` (no SYNC).
fn rpdo(h: &mut Harness<UncoupledStage>, axis: u8, voltage_v: f64, cw: u16) {
    h.send(Message::AxisCommand(can_driver::protocol::AxisCommand {
        node: h.node_id,
        axis: can_driver::AxisIndex::new(axis).expect("axis"),
        seq: 0,
        voltage_v,
        controlword: cw,
    }));
    h.poll();
}

/// One cycle with axes 0 and 2 commanded at 35 V (their watchdogs fed), axis 1 left to the
/// test: its readings.
fn cycle_others(h: &mut Harness<UncoupledStage>) -> Vec<can_driver::protocol::AxisReading> {
    let r = readings(&h.cycle(None));
    h.command(0, 35.0);
    h.command(2, 35.0);
    h.poll();
    r
}

#[test]
fn an_rpdos_controlword_takes_effect_at_the_next_sync_with_its_voltage() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 1000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.cycle(Some([35.0; 3]));
    cycle_others(&mut h);
    assert_eq!(h.node.output_voltages_v(), vec![35.0; 3]);
    // Axis 1's RPDO with Quick stop (0x0002): nothing before the SYNC, then Quick stop
    // active (11), ramping from 35 V; 0x6040 reads the RPDO's word back.
    rpdo(&mut h, 1, 35.0, 0x0002);
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0637, "not before the SYNC");
    let r = cycle_others(&mut h);
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0217);
    assert_eq!(read16(&mut h, 0x6040, 1), 0x0002);
    // The SYNC's own reading already carries it: Quick stop active with the sample's bit 8.
    assert_eq!(r[1].statusword.0, 0x0317);
    assert!(r[1].status().contains(AxisStatus::SAFE_STOP));
    assert_eq!(
        r[0].statusword.0, 0x0737,
        "axis 0 still in Operation enabled"
    );
    // After the ramp (10 V at 1000 V/s, 20 periods) Switch on disabled; an RPDO's Enable
    // operation there changes nothing (CiA 402: Switch on disabled leaves by Shutdown only).
    for _ in 0..22 {
        cycle_others(&mut h);
    }
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0660);
    rpdo(&mut h, 1, 40.0, 0x000F);
    cycle_others(&mut h);
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0660);
    assert_eq!(h.node.output_voltages_v()[1], V_REST);
    // Shutdown (2), then Switch on + enable operation (3, 4) by RPDO: Operation enabled,
    // the output holding at rest until the next command (the enabling RPDO's voltage is not
    // applied: the drive did not take commands when it came).
    rpdo(&mut h, 1, 40.0, 0x0006);
    cycle_others(&mut h);
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0621);
    rpdo(&mut h, 1, 40.0, 0x000F);
    cycle_others(&mut h);
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0637);
    assert_eq!(h.node.output_voltages_v()[1], V_REST);
    rpdo(&mut h, 1, 40.0, 0x000F);
    cycle_others(&mut h);
    assert_eq!(h.node.output_voltages_v()[1], 40.0);
}

#[test]
fn an_rpdos_controlword_does_not_outlive_leaving_nmt_operational() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 1000.0;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    cycle_others(&mut h);
    // Axis 1's Shutdown arrives, then the node leaves operational before any SYNC: every
    // axis quick-stops (abort connection option 3) and the Shutdown is dropped with the
    // connection.
    rpdo(&mut h, 1, 25.0, 0x0006);
    nmt(&mut h, NmtCommand::EnterPreOperational);
    for _ in 0..3 {
        h.cycle(None);
    }
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0660);
    nmt(&mut h, NmtCommand::Start);
    h.cycle(None);
    // Not 0x0621 (Ready to switch on): the stale Shutdown took no effect at this SYNC.
    assert_eq!(read16(&mut h, 0x6041, 1), 0x0660);
}

#[test]
fn an_nmt_reset_clears_a_watchdog_fault_back_to_switch_on_disabled() {
    let mut h = faulted_by_the_watchdog();
    assert_eq!(read16(&mut h, 0x6041, 0), 0x4628, "Fault, watchdog expired");
    // Reset node: every drive back to power-up and on to Switch on disabled (0, 1), the
    // watchdog latch and the last controlword cleared.
    nmt(&mut h, NmtCommand::ResetNode);
    h.cycle(None);
    assert_eq!(h.node.state(), NodeState::PreOperational);
    assert_eq!(read16(&mut h, 0x6041, 0), 0x0660);
    assert_eq!(read16(&mut h, 0x6040, 0), 0x0000);
}
