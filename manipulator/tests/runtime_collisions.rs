//! ID collisions at the controller: a frame on one of its own ids (NMT, SYNC, its heartbeat,
//! the node's SDO request and command channels) comes from another sender, since a transport
//! never hands the controller its own frames. Each forged frame here is what an intruder or a
//! second master would send; the run must stop in the cycle the frame arrives in, with the
//! collision, not its symptom, as the reason.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod runtime_common;

use can_driver::protocol::{AxisCommand, Emergency, ErrorRegister, FaultCode, Nmt, NmtCommand};
use can_driver::{AxisIndex, CanId, CollisionPolicy, Frame, Message, NodeId, Transport};
use manipulator::runtime::{RunState, RuntimeError, StopReason};
use runtime_common::{Faults, Rig, SHORT_PLAN, classical_1khz, finish_into, out_dir, rig};

/// A started run whose cycle `at` begins after `forged` was sent by another endpoint.
fn forged_at(name: &str, at: u64, policy: CollisionPolicy, forged: Message) -> Rig {
    let mut c = classical_1khz();
    c.on_id_collision = policy;
    let mut r = rig(SHORT_PLAN, &c, Faults::default(), &out_dir(name));
    r.startup().unwrap();
    let intruder = r.bus.endpoint();
    r.cycles(|_, k| {
        if k == at {
            intruder.send_message(&forged).unwrap();
        }
    });
    r
}

fn forged_command() -> Message {
    Message::AxisCommand(AxisCommand {
        node: NodeId::new(1).unwrap(),
        axis: AxisIndex::new(0).unwrap(),
        seq: 40,
        voltage_v: 100.0,
        controlword: AxisCommand::ENABLE_OPERATION,
    })
}

#[test]
fn a_forged_command_stops_the_run_in_its_cycle_named_by_its_id() {
    let r = forged_at(
        "collision-command",
        40,
        CollisionPolicy::SafeStop,
        forged_command(),
    );
    match r.ctl.state() {
        RunState::Stopped(StopReason::IdCollision { id, cycle }) => {
            assert_eq!(id, "0x201 (AXIS_COMMAND of node 1, axis 0)");
            assert_eq!(*cycle, 40);
        }
        other => panic!("expected an ID collision, got {other:?}"),
    }
    // The cycle the frame arrived in sent no SYNC: the stop came first.
    assert_eq!(r.ctl.counters().cycles, 40);
    assert_eq!(r.ctl.counters().id_collisions, 1);
    assert!(r.stage.safe_stop_received);
    let s = finish_into(r.ctl, &r.out).summary;
    assert_eq!(
        s.stop_reason,
        "ID collision: a frame on 0x201 (AXIS_COMMAND of node 1, axis 0), one of this \
         controller's ids, from another sender in cycle 40"
    );
    assert_eq!(s.counters.id_collisions, 1);
}

#[test]
fn a_forged_nmt_stop_is_named_as_a_collision_not_as_the_state_it_caused() {
    let stop = Message::Nmt(Nmt {
        command: NmtCommand::Stop,
        target: Some(NodeId::new(1).unwrap()),
    });
    let r = forged_at("collision-nmt", 25, CollisionPolicy::SafeStop, stop);
    match r.ctl.state() {
        RunState::Stopped(StopReason::IdCollision { id, cycle }) => {
            assert_eq!((id.as_str(), *cycle), ("0x000 (NMT)", 25));
        }
        other => panic!("expected an ID collision, got {other:?}"),
    }
}

#[test]
fn as_an_alarm_a_collision_is_counted_and_the_run_completes() {
    // The controller's own heartbeat id (0x77F) from another sender.
    let heartbeat = Frame::new(CanId::standard(0x77F).unwrap(), &[0x05]).unwrap();
    let mut c = classical_1khz();
    c.on_id_collision = CollisionPolicy::Alarm;
    let out = out_dir("collision-alarm");
    let mut r = rig(SHORT_PLAN, &c, Faults::default(), &out);
    r.startup().unwrap();
    let intruder = r.bus.endpoint();
    r.cycles(|_, k| {
        if k == 30 || k == 31 {
            intruder.send(&heartbeat).unwrap();
        }
    });
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(s.completed, "{}", s.stop_reason);
    assert_eq!(s.counters.id_collisions, 2);
}

#[test]
fn a_collision_during_the_bring_up_refuses_the_start() {
    let mut r = rig(
        SHORT_PLAN,
        &classical_1khz(),
        Faults::default(),
        &out_dir("collision-startup"),
    );
    // Another SDO client on the node's default channel (0x601) before the bring-up.
    let other = r.bus.endpoint();
    let upload = Frame::new(
        CanId::standard(0x601).unwrap(),
        &[0x40, 0, 0x10, 0, 0, 0, 0, 0],
    )
    .unwrap();
    other.send(&upload).unwrap();
    match r.startup() {
        Err(e @ RuntimeError::IdCollision { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("0x601 (SDO_REQUEST of node 1)") && text.contains("another master"),
                "{text}"
            );
        }
        other => panic!("expected the start refused, got {other:?}"),
    }
}

#[test]
fn another_nodes_command_channel_is_not_this_controllers() {
    // Node 2's RPDO1 (0x202): ignored, no collision, the run completes.
    let mut command = forged_command();
    if let Message::AxisCommand(c) = &mut command {
        c.node = NodeId::new(2).unwrap();
    }
    let r = forged_at(
        "collision-other-node",
        40,
        CollisionPolicy::SafeStop,
        command,
    );
    assert_eq!(r.ctl.counters().id_collisions, 0);
    let s = finish_into(r.ctl, &r.out).summary;
    assert!(s.completed, "{}", s.stop_reason);
}

#[test]
fn the_nodes_collision_emcy_is_named_by_the_id_it_carries() {
    // What the node sends when another sender used its packed readings id: EMCY 0x8150,
    // register generic + communication, the id as data.
    let emcy = Message::Emergency(Emergency {
        node: NodeId::new(1).unwrap(),
        code: FaultCode::CAN_ID_COLLISION,
        error_register: ErrorRegister::new(0x11).unwrap(),
        axis: None,
        data: 0x3C1,
    });
    let r = forged_at("collision-node-emcy", 30, CollisionPolicy::SafeStop, emcy);
    assert_eq!(
        r.ctl.counters().id_collisions,
        0,
        "not on the controller's ids"
    );
    let s = finish_into(r.ctl, &r.out).summary;
    assert_eq!(
        s.stop_reason,
        "stage fault: EMCY 0x8150 (CAN-ID collision) on node: node 1 received a frame on \
         0x3C1 (PACKED_READINGS of node 1), one of its own ids, from another sender (error \
         register 0x11), in cycle 30"
    );
}
