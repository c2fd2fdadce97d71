//! The startup handshake: discovery, the identity check and the configuration by SDO
//! (reads of the identity, writes, then read-backs), the PDO mapping, NMT start, the walk of the CiA 402
//! drives to Operation enabled by SDO — and its errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod runtime_common;

use std::time::Duration;

use can_driver::protocol::SdoFrame;
use can_driver::sdo::{AbortCode, ObjectAddress};
use can_driver::{Clock, CollisionPolicy, Message, NodeId, Transport};
use manipulator::runtime::{RunState, RuntimeError, StopReason};
use runtime_common::{Faults, SHORT_PLAN, SdoSeen, classical_1khz, finish_into, out_dir, rig};

/// The double's SDO traffic must alternate request, answer: the controller never sends a
/// second request before the answer to the first (the double answers at the end of its poll,
/// so two requests sent together would show in a row). Returns the requests.
fn one_at_a_time(seen: &[SdoSeen]) -> Vec<[u8; 8]> {
    let mut requests = Vec::new();
    for (k, pair) in seen.chunks(2).enumerate() {
        match pair {
            [SdoSeen::Request(q), SdoSeen::Response(a)] => {
                // The answer names the request's object (bytes 1-3).
                assert_eq!(q[1..4], a[1..4], "transfer {k}: {q:02X?} answered {a:02X?}");
                requests.push(*q);
            }
            [SdoSeen::Request(q)] => requests.push(*q),
            other => panic!("transfer {k}: not one request and its answer: {other:02X?}"),
        }
    }
    requests
}

#[test]
fn handshake_configures_by_sdo_starts_and_enables_in_order() {
    let out = out_dir("startup-ok");
    let mut r = rig(SHORT_PLAN, &classical_1khz(), Faults::default(), &out);
    r.startup().unwrap();
    assert_eq!(r.ctl.state(), &RunState::Running);
    let kinds: Vec<&'static str> = r
        .stage
        .rx_frames
        .iter()
        .filter_map(|f| Message::decode(f).ok())
        .filter(|m| !matches!(m, Message::Heartbeat(_)))
        .map(|m| m.kind().name())
        .collect();
    let first_nmt = kinds.iter().position(|k| *k == "NMT").unwrap();
    // Before NMT start: the identity (0x1000, 0x1018:01–03), then loop rate, watchdog, and
    // v_min, v_max, safe-stop ramp and rest voltage of three axes: 4 reads, 14 writes, 14
    // read-backs; then the PDO mapping of three axes: per axis TPDO 9 writes + 7 reads and
    // RPDO 8 + 6, 90 in all. After it: per axis the mode and three controlwords, each
    // controlword's statusword read: 3 × 7 = 21.
    assert_eq!(first_nmt, 32 + 90);
    assert!(kinds[..first_nmt].iter().all(|k| *k == "SDO_REQUEST"));
    assert_eq!(
        kinds[first_nmt + 1..]
            .iter()
            .filter(|k| **k == "SDO_REQUEST")
            .count(),
        21
    );
    // The first write on 0x601, by hand: initiate download expedited with 4 bytes (0x23),
    // 0x5000:00, LoopRate 1000 Hz = 0x03E8 little-endian.
    let first = r
        .stage
        .rx_frames
        .iter()
        .find(|f| f.id().raw() == 0x601 && f.data()[0] == 0x23)
        .unwrap();
    assert_eq!(
        first.data(),
        [0x23, 0x00, 0x50, 0x00, 0xE8, 0x03, 0x00, 0x00]
    );
    // One transfer at a time; the double answered every read of 4 bytes with `43`, every
    // write with `60`, and (the walk) the mode written with 1 byte (`2F`), each controlword
    // with 2 (`2B`) and each statusword read with `4B` (2 bytes). The PDO mapping writes
    // 4-byte COB-IDs and words (`23`) and 1-byte types and counts (`2F`), and reads them
    // back (`43`, `4F`).
    let requests = one_at_a_time(&r.stage.sdo_seen);
    assert_eq!(requests.len(), 53 + 90);
    assert_eq!(r.stage.sdo_seen.len(), 2 * (53 + 90));
    let walk = |k: usize| [[0x2F, 0x60], [0x2B, 0x60], [0x40, 0x4B]][[0, 1, 2, 1, 2, 1, 2][k % 7]];
    for (k, s) in r.stage.sdo_seen.iter().enumerate() {
        let t = k / 2;
        let pdo_byte = |r: &[u8; 8]| {
            let (sub, high) = (r[3], r[2]);
            let one_byte = sub == 2 && matches!(high, 0x14 | 0x18) || sub == 0;
            match (t < 32 + 51, one_byte) {
                (true, true) => [0x2F, 0x60],
                (true, false) => [0x23, 0x60],
                (false, true) => [0x40, 0x4F],
                (false, false) => [0x40, 0x43],
            }
        };
        let [q, a] = match (t, s) {
            (0..4 | 18..32, _) => [0x40, 0x43],
            (4..18, _) => [0x23, 0x60],
            (32..122, SdoSeen::Request(r)) => pdo_byte(r),
            (32..122, SdoSeen::Response(_)) => pdo_byte(&requests[t]),
            _ => walk(t - 122),
        };
        let (byte0, want) = match s {
            SdoSeen::Request(r) => (r[0], q),
            SdoSeen::Response(r) => (r[0], a),
        };
        assert_eq!(byte0, want, "frame {k}");
    }
    // The reads ask for the written objects, in the same order.
    for (w, rd) in requests[4..18].iter().zip(&requests[18..32]) {
        assert_eq!(w[1..4], rd[1..4]);
    }
    // The node's dictionary now holds the configuration: 1000 Hz, 10 periods of 1 ms =
    // 10 000 µs, and the rest voltage of each axis, its law's bias k̂·x₀ = 5e5 V/m · 50 µm
    // = 25 V = 25 000 000 µV, the voltage the node holds when the loop takes over.
    let store = &r.stage.objects.store;
    assert_eq!(store.integer(0x5000, 0), Some(1000));
    assert_eq!(store.integer(0x5001, 0), Some(10_000));
    for index in [0x2002, 0x2802, 0x3002] {
        assert_eq!(
            store.integer(index, 5),
            Some(25_000_000),
            "0x{index:04X}:05"
        );
    }
    // And each axis's default PDOs: TPDO1 on 0x181 mapping the position second
    // (0x60640020), RPDO3 on 0x401 mapping axis 2's controlword third (0x70400010).
    assert_eq!(store.integer(0x1800, 1), Some(0x181));
    assert_eq!(store.integer(0x1A00, 2), Some(0x6064_0020));
    assert_eq!(store.integer(0x1402, 1), Some(0x401));
    assert_eq!(store.integer(0x1602, 3), Some(0x7040_0010));
    // Every SDO answer was the controller's: none ignored.
    assert_eq!(r.ctl.counters().ignored_frames, 0);
    assert_eq!(r.stage.enabled.bits(), 0b111);
}

#[test]
fn a_missing_node_is_reported_after_the_discovery_timeout() {
    let out = out_dir("startup-absent");
    let faults = Faults {
        absent: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    assert!(
        matches!(err, RuntimeError::NoHeartbeat { node: 1, .. }),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("no heartbeat from stage node 1 within 3 s")
    );
    // It gave up just after the timeout, not before (simulated time).
    let t = r.clock.now().as_secs_f64();
    assert!((3.0..3.01).contains(&t), "{t}");
}

/// The NMT frames the double received.
fn starts(r: &runtime_common::Rig) -> usize {
    r.stage
        .rx_frames
        .iter()
        .filter_map(|f| Message::decode(f).ok())
        .filter(|m| matches!(m, Message::Nmt(_)))
        .count()
}

#[test]
fn an_sdo_abort_names_the_parameter_the_object_and_the_code() {
    let out = out_dir("startup-refused");
    let faults = Faults {
        refuse_write: Some((ObjectAddress::new(0x5000, 0), AbortCode(0x0609_0031))),
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    assert_eq!(
        err.to_string(),
        "stage node: writing LoopRate = 1000 Hz failed: SDO abort 0x06090031 on 0x5000:00: \
         value of parameter written too high (download only)"
    );
    // The identity's 4 reads and answers; then one write, its abort (`80 00 50 00` and
    // 0x06090031 little-endian), nothing after.
    assert_eq!(r.stage.sdo_seen.len(), 10);
    assert_eq!(
        r.stage.sdo_seen[8..],
        [
            SdoSeen::Request([0x23, 0x00, 0x50, 0x00, 0xE8, 0x03, 0x00, 0x00]),
            SdoSeen::Response([0x80, 0x00, 0x50, 0x00, 0x31, 0x00, 0x09, 0x06]),
        ]
    );
    assert_eq!(starts(&r), 0);
}

#[test]
fn a_value_read_back_that_differs_from_the_one_sent_ends_the_bring_up() {
    let out = out_dir("startup-misread");
    // Axis 1's rest voltage (0x2802:05) reads 20 V = 20 000 000 µV = 0x01312D00.
    let faults = Faults {
        misread: Some((ObjectAddress::new(0x2802, 5), vec![0x00, 0x2D, 0x31, 0x01])),
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    assert_eq!(
        err.to_string(),
        "stage node: RestVoltage read back from 0x2802:05 as 20 V, sent 25 V"
    );
    // 4 identity reads, 14 writes and the first 10 read-backs (loop rate, watchdog, 4 of
    // axis 0, 4 of axis 1).
    let requests = one_at_a_time(&r.stage.sdo_seen);
    assert_eq!(requests.len(), 28);
    assert_eq!(requests[27], [0x40, 0x02, 0x28, 0x05, 0, 0, 0, 0]);
    assert_eq!(starts(&r), 0);
}

#[test]
fn a_silent_sdo_server_is_aborted_just_past_the_sdo_timeout() {
    let out = out_dir("startup-sdo-silent");
    let faults = Faults {
        sdo_silent: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    assert_eq!(
        err.to_string(),
        "stage node: reading the device type at 0x1000:00 failed: SDO timeout on 0x1000:00: no \
         response for more than 0.5 s (abort 0x05040000: SDO protocol timed out)"
    );
    // The read went out with the first heartbeat at 0 ms; at 500 ms it was still awaited,
    // at the next step (501 ms) the controller gave up and sent its abort
    // (`80 00 10 00` and 0x05040000 little-endian) before reporting.
    assert_eq!(r.clock.now(), Duration::from_millis(501));
    r.stage.poll();
    assert_eq!(
        r.stage.sdo_seen,
        vec![
            SdoSeen::Request([0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]),
            SdoSeen::Request([0x80, 0x00, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05]),
        ]
    );
}

#[test]
fn sdo_traffic_of_another_tool_is_ignored_and_counted() {
    let out = out_dir("startup-foreign-sdo");
    // The tool's request is on the controller's own SDO channel, an ID collision: as an alarm
    // it is counted and the bring-up goes on (the default refuses the start,
    // `runtime_collisions.rs`).
    let mut c = classical_1khz();
    c.on_id_collision = CollisionPolicy::Alarm;
    let mut r = rig(SHORT_PLAN, &c, Faults::default(), &out);
    let other = r.bus.endpoint();
    let node = NodeId::DEFAULT;
    // Another tool's answer (an upload of 0x1000:00), twice before the bring-up.
    let answer = Message::SdoResponse(SdoFrame {
        node,
        data: [0x43, 0x00, 0x10, 0x00, 0x91, 0x01, 0x0F, 0x00],
    });
    other.send_message(&answer).unwrap();
    other.send_message(&answer).unwrap();
    // A few steps into the configuration, the tool reads 0x1000:00 from the node: its
    // request and the node's answer reach the controller too.
    for _ in 0..5 {
        r.stage.poll();
        assert!(!r.ctl.poll_startup().unwrap());
        r.stage.poll();
        r.clock.advance(Duration::from_millis(1));
    }
    assert_eq!(r.ctl.counters().ignored_frames, 2);
    other
        .send_message(&Message::SdoRequest(SdoFrame {
            node,
            data: [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0],
        }))
        .unwrap();
    r.startup().unwrap();
    assert_eq!(r.ctl.counters().ignored_frames, 3, "the node's answer");
    assert_eq!(r.ctl.counters().id_collisions, 1, "the tool's request");
    // While running, nothing is awaited: three more answers are counted, the run goes on.
    for _ in 0..3 {
        other.send_message(&answer).unwrap();
    }
    r.ctl.poll_rx().unwrap();
    assert_eq!(r.ctl.counters().ignored_frames, 6);
    r.cycles(|_, _| {});
    assert_eq!(
        finish_into(r.ctl, &out).summary.stop_reason,
        StopReason::Completed.to_string()
    );
}

#[test]
fn a_node_that_never_enables_is_named_with_its_drive_state() {
    let out = out_dir("startup-enable");
    let faults = Faults {
        never_enable: true,
        ..Faults::default()
    };
    let mut r = rig(SHORT_PLAN, &classical_1khz(), faults, &out);
    let err = r.startup().unwrap_err();
    // The double takes the controlwords but its drives stay in Switch on disabled: the walk
    // names the axis, the state (the double's statusword: bits 6, 5 and 9) and the command.
    assert_eq!(
        err.to_string(),
        "stage node: axis 0 is in Switch on disabled (statusword 0x0260) after Shutdown \
         (controlword 0x0006), not in Ready to switch on"
    );
}
