//! ID collisions at the node: a frame on one of its own transmit ids (EMCY, TPDOs, packed
//! readings, SDO response, heartbeat) comes from another sender, since a node never receives
//! its own frames. On the in-process bus in simulated time; the expected frames are written
//! out by hand from CiA 301 (EMCY `0x8150` "CAN-ID collision", the error register's bits 0
//! and 4) and the node's pre-defined connection set.

mod node_common;

use can_driver::protocol::{Emergency, FaultCode, NodeState};
use can_driver::{CanId, CollisionPolicy, Frame, Message, Transport};
use node_common::*;
use virtual_stage::UncoupledStage;

fn emergencies(seen: &[Seen]) -> Vec<Emergency> {
    seen.iter()
        .filter_map(|s| match s.message {
            Message::Emergency(e) => Some(e),
            _ => None,
        })
        .collect()
}

/// Sends `data` on the standard id `raw`, as another sender would, and polls the node.
fn forge(h: &mut Harness<UncoupledStage>, raw: u16, data: &[u8]) -> Vec<Seen> {
    let frame = Frame::new(CanId::standard(raw).expect("id"), data).expect("frame");
    h.ctl.send(&frame).expect("send");
    h.poll()
}

/// A node with every axis enabled and commanded to 40 V for 5 cycles, under `policy`.
fn moving(policy: CollisionPolicy) -> Harness<UncoupledStage> {
    let mut c = quiet_config();
    c.on_id_collision = policy;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    for _ in 0..5 {
        h.cycle(Some([40.0; 3]));
    }
    assert_eq!(h.node.output_voltages_v(), vec![40.0; 3]);
    h
}

/// The statusword of `axis` by SDO upload of `0x6041 + 0x800·axis`.
fn statusword(h: &mut Harness<UncoupledStage>, axis: u8) -> u16 {
    let [answer] = h.sdo([0x40, 0x41, 0x60 + 8 * axis, 0, 0, 0, 0, 0])[..] else {
        panic!("one answer")
    };
    u16::from_le_bytes([answer[4], answer[5]])
}

#[test]
fn a_forged_reading_while_moving_latches_every_axis_and_names_the_id_by_emcy_0x8150() {
    let mut h = moving(CollisionPolicy::SafeStop);
    // Axis 0's reading (TPDO1 of node 1, 0x181) from another sender: statusword, position,
    // sequences, as a real reading would carry them.
    let seen = forge(&mut h, 0x181, &[0x37, 0x06, 0, 0, 0, 0, 5, 5]);
    let e = emergencies(&seen);
    assert_eq!(e.len(), 1, "{seen:?}");
    assert_eq!(e[0].code, FaultCode::CAN_ID_COLLISION);
    assert_eq!(e[0].data, 0x181, "the id in the data");
    assert_eq!(e[0].axis, None, "the whole node");
    // Generic (bit 0) and communication (bit 4).
    assert_eq!(e[0].error_register.bits(), 0x11);
    // The default error behaviour (0x1029:01 = 0): pre-operational.
    assert_eq!(h.node.state(), NodeState::PreOperational);
    // Every axis in CiA 402 Fault reaction active (statusword x0xx 1111) while its output
    // ramps to rest (40 V -> 25 V at 1000 V/s: 15 ms = 30 cycles at 2 kHz), then in Fault
    // (x0xx 1000).
    for axis in 0..3 {
        assert_eq!(statusword(&mut h, axis) & 0x4F, 0x0F, "axis {axis}");
    }
    for _ in 0..40 {
        h.cycle(None);
    }
    assert_eq!(h.node.output_voltages_v(), vec![V_REST; 3]);
    for axis in 0..3 {
        assert_eq!(statusword(&mut h, axis) & 0x4F, 0x08, "axis {axis}");
    }
    // The pre-defined error field holds it: 0x8150 of the whole node (axis byte 0xFF).
    let [answer] = h.sdo([0x40, 0x03, 0x10, 1, 0, 0, 0, 0])[..] else {
        panic!("one answer")
    };
    assert_eq!(answer[4..8], [0x50, 0x81, 0xFF, 0x00]);
    // A second forged frame is counted but not reported again.
    let seen = forge(&mut h, 0x181, &[0x37, 0x06, 0, 0, 0, 0, 6, 6]);
    assert_eq!(emergencies(&seen), vec![]);
    assert_eq!(h.node.stats().id_collisions, 2);
}

#[test]
fn as_an_alarm_each_owned_id_is_reported_once_and_the_axes_keep_moving() {
    let mut h = moving(CollisionPolicy::Alarm);
    // The node's heartbeat id (0x701), twice; then its SDO response id (0x581).
    let first = forge(&mut h, 0x701, &[0x05]);
    let again = forge(&mut h, 0x701, &[0x05]);
    let other = forge(&mut h, 0x581, &[0x60, 0x40, 0x60, 0, 0, 0, 0, 0]);
    let data = |seen: &[Seen]| {
        emergencies(seen)
            .iter()
            .map(|e| (e.code, e.data))
            .collect::<Vec<_>>()
    };
    assert_eq!(data(&first), [(FaultCode::CAN_ID_COLLISION, 0x701)]);
    assert_eq!(data(&again), []);
    assert_eq!(data(&other), [(FaultCode::CAN_ID_COLLISION, 0x581)]);
    assert_eq!(h.node.state(), NodeState::Operational);
    h.cycle(Some([45.0; 3]));
    h.cycle(Some([45.0; 3]));
    assert_eq!(h.node.output_voltages_v(), vec![45.0; 3], "still commanded");
    let s = h.node.stats();
    assert_eq!((s.id_collisions, s.foreign_frames), (3, 0));
}

#[test]
fn with_no_output_enabled_a_collision_is_reported_and_nothing_is_latched() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    assert_eq!(h.node.state(), NodeState::PreOperational);
    // The node's EMCY id and its packed readings id (the id is owned, whatever the length).
    let seen = forge(&mut h, 0x081, &[0; 8]);
    let e = emergencies(&seen);
    assert_eq!(e.len(), 1);
    assert_eq!((e[0].code, e[0].data), (FaultCode::CAN_ID_COLLISION, 0x081));
    let e = emergencies(&forge(&mut h, 0x3C1, &[0; 8]));
    assert_eq!((e[0].code, e[0].data), (FaultCode::CAN_ID_COLLISION, 0x3C1));
    assert_eq!(h.node.state(), NodeState::PreOperational);
    // Switch on disabled (x1xx 0000): not latched in Fault.
    assert_eq!(statusword(&mut h, 0) & 0x4F, 0x40);
}

#[test]
fn a_stopped_node_counts_a_collision_and_sends_nothing() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    h.send(Message::Nmt(can_driver::protocol::Nmt {
        command: can_driver::protocol::NmtCommand::Stop,
        target: Some(h.node_id),
    }));
    h.poll();
    assert_eq!(h.node.state(), NodeState::Stopped);
    let seen = forge(&mut h, 0x181, &[0; 8]);
    assert!(seen.is_empty(), "{seen:?}");
    assert_eq!(h.node.stats().id_collisions, 1);
}

#[test]
fn frames_on_ids_the_node_does_not_send_are_no_collision() {
    let mut h = moving(CollisionPolicy::SafeStop);
    // Ids the node's filters pass (low 7 bits 1 or 65) that it does not send on: TPDO5
    // (0x1C1, a fifth axis's reading: this node has three) and node 65's heartbeat (0x741).
    for (raw, data) in [(0x1C1u16, &[0u8; 8][..]), (0x741, &[0x05][..])] {
        let seen = forge(&mut h, raw, data);
        assert_eq!(emergencies(&seen), vec![], "0x{raw:03X}");
    }
    assert_eq!(h.node.stats().id_collisions, 0);
    assert_eq!(h.node.state(), NodeState::Operational);
}
