//! The SDO frames here are written out by hand from CiA 301 §7.2.4.3 (the command bytes
//! in `can_driver::sdo`'s module docs) and the object table of
//! `can_driver::protocol::config`, not built by the SDO codec.
use std::collections::BTreeMap;

use can_driver::protocol::SdoFrame;

use super::*;
use crate::planner::Plan;
use crate::runtime::{RuntimeConfig, prepare};
use crate::stage::PlanarStage;

const PLAN: &str = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 1e-6 }\nduration_s = 0.02\n";
const MS: Duration = Duration::from_millis(1);

fn prepared() -> Prepared {
    let stage = PlanarStage::shipped().unwrap();
    prepare(
        &Plan::from_toml_str(PLAN).unwrap(),
        &stage,
        &RuntimeConfig::default(),
    )
    .unwrap()
}

fn startup_of(prep: &Prepared) -> Startup {
    Startup::new(prep, Duration::ZERO).unwrap()
}

fn startup() -> (Startup, Prepared) {
    let prep = prepared();
    (startup_of(&prep), prep)
}

fn heartbeat(state: NodeState, _enabled: u8) -> Heartbeat {
    Heartbeat {
        node: NodeId::DEFAULT,
        state,
    }
}

fn step(s: &mut Startup, now: Duration) -> (bool, Vec<Message>) {
    let mut out = Vec::new();
    let done = s.step(now, &mut out).unwrap();
    (done, out)
}

/// A step that fails: the error's text and what was still to send.
fn failed(s: &mut Startup, now: Duration) -> (String, Vec<Message>) {
    let mut out = Vec::new();
    let e = s.step(now, &mut out).unwrap_err();
    (e.to_string(), out)
}

fn sdo(data: [u8; 8]) -> Message {
    Message::SdoRequest(SdoFrame {
        node: NodeId::DEFAULT,
        data,
    })
}

/// The one SDO request of `out`.
fn request(out: &[Message]) -> [u8; 8] {
    match out {
        [Message::SdoRequest(f)] => {
            assert_eq!(f.node, NodeId::DEFAULT);
            f.data
        }
        other => panic!("expected one SDO request, got {other:?}"),
    }
}

/// The identity the node by hand holds: device type `0xFFFF0192` (several CiA 402
/// drives: additional information 0xFFFF, profile 0x0192 = 402) at `0x1000`, vendor 0,
/// product code `0x46530192` ("FS", 0x0192) and revision `0x00000001` (version 0.1:
/// major 0 in bits 16–31, minor 1) at `0x1018:01–03`.
fn node_objects() -> BTreeMap<[u8; 3], [u8; 4]> {
    BTreeMap::from([
        ([0x00, 0x10, 0x00], [0x92, 0x01, 0xFF, 0xFF]),
        ([0x18, 0x10, 0x01], [0x00, 0x00, 0x00, 0x00]),
        ([0x18, 0x10, 0x02], [0x92, 0x01, 0x53, 0x46]),
        ([0x18, 0x10, 0x03], [0x01, 0x00, 0x00, 0x00]),
    ])
}

/// A node's answer by hand: an expedited download of 4, 2 or 1 bytes (`23`, `2B`, `2F`
/// ii ii ss vv …) is stored and answered `60 ii ii ss 00 00 00 00`; an upload `40 ii ii
/// ss` is answered `43 ii ii ss` and the 4 bytes stored, or `4B` and 2 bytes for a
/// statusword (`0x6041 + 0x800·a`: index bytes `41 60`, `41 68`, `41 70`). A controlword
/// written (`0x6040 + 0x800·a`) sets its axis's statusword as CiA 402 gives it: Shutdown
/// `0x0006` → `0x0621` Ready to switch on, Switch on `0x0007` → `0x0623` Switched on,
/// Enable operation `0x000F` → `0x0637` Operation enabled (with bit 9 remote and bit 10
/// target reached as the node sets them).
fn answer(req: [u8; 8], objects: &mut BTreeMap<[u8; 3], [u8; 4]>) -> [u8; 8] {
    let at = [req[1], req[2], req[3]];
    let statusword = |at: [u8; 3]| at[0] == 0x41 && [0x60, 0x68, 0x70].contains(&at[1]);
    match req[0] {
        0x23 | 0x2B | 0x2F => {
            objects.insert(at, [req[4], req[5], req[6], req[7]]);
            if at[0] == 0x40 && [0x60, 0x68, 0x70].contains(&at[1]) {
                let sw: u16 = match req[4] {
                    0x06 => 0x0621,
                    0x07 => 0x0623,
                    0x0F => 0x0637,
                    other => panic!("unexpected controlword 0x{other:02X}"),
                };
                let [lo, hi] = sw.to_le_bytes();
                objects.insert([0x41, at[1], 0x00], [lo, hi, 0, 0]);
            }
            [0x60, req[1], req[2], req[3], 0, 0, 0, 0]
        }
        0x40 if statusword(at) => {
            let v = objects[&at];
            [0x4B, req[1], req[2], req[3], v[0], v[1], 0, 0]
        }
        0x40 => {
            let v = objects[&at];
            [0x43, req[1], req[2], req[3], v[0], v[1], v[2], v[3]]
        }
        other => panic!("unexpected SDO command byte 0x{other:02X}"),
    }
}

/// The identity check's reads, by hand: `40 ii ii ss 00 00 00 00` of 0x1000:00 and
/// 0x1018:01–03.
fn identity_reads() -> Vec<[u8; 8]> {
    vec![
        [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0],
        [0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0],
        [0x40, 0x18, 0x10, 0x02, 0, 0, 0, 0],
        [0x40, 0x18, 0x10, 0x03, 0, 0, 0, 0],
    ]
}

/// Discovery at 1 ms and the identity check, each read answered by [`answer`] at 1 ms:
/// what the last step sent (the first write's request).
fn begin(s: &mut Startup) -> Vec<Message> {
    let mut objects = node_objects();
    s.heartbeat(heartbeat(NodeState::PreOperational, 0));
    let (_, mut out) = step(s, MS);
    for want in identity_reads() {
        let req = request(&out);
        assert_eq!(req, want);
        assert!(s.sdo_response(&answer(req, &mut objects), MS));
        out = step(s, MS).1;
    }
    out
}

/// The 14 writes of the default configuration at 2000 Hz, by hand: the object
/// (`index` little-endian, subindex; axis a at 0x2002 + 0x800·a) and the value in its
/// step. 2000 Hz = 0x07D0; 5 ms = 5000 µs = 0x1388; −20 V = −20 000 000 µV =
/// 0xFECED300; 120 V = 120 000 000 µV = 0x07270E00; 1000 V/s = 100 000 × 0.01 V/s =
/// 0x000186A0; the rest voltage 5e5 V/m · 50 µm = 25 V = 25 000 000 µV = 0x017D7840.
fn writes_by_hand() -> Vec<[u8; 8]> {
    let mut w = vec![
        [0x23, 0x00, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00],
        [0x23, 0x01, 0x50, 0x00, 0x88, 0x13, 0x00, 0x00],
    ];
    for hi in [0x20, 0x28, 0x30] {
        w.extend([
            [0x23, 0x02, hi, 0x01, 0x00, 0xD3, 0xCE, 0xFE],
            [0x23, 0x02, hi, 0x02, 0x00, 0x0E, 0x27, 0x07],
            [0x23, 0x02, hi, 0x04, 0xA0, 0x86, 0x01, 0x00],
            [0x23, 0x02, hi, 0x05, 0x40, 0x78, 0x7D, 0x01],
        ]);
    }
    w
}

/// The PDO mapping of axis 0 of node 1, by hand (CiA 301 §7.3.3; the mappings of
/// `dictionary/communication.rs`'s table). TPDO1: COB-ID 0x181 with bit 31 (not valid)
/// at 0x1800:01, transmission type 1 at 0x1800:02, 0x1A00:00 = 0, the words 0x60410010
/// (statusword, 16 bits), 0x60640020 (position, 32), 0x20030008 and 0x20040008 (the
/// sequences, 8 each), 0x1A00:00 = 4, the COB-ID 0x181 valid. RPDO1 likewise at
/// 0x1400/0x1600: COB-ID 0x201, the words 0x20000020 (target voltage), 0x20050008
/// (command sequence), 0x60400010 (controlword), count 3.
fn pdo1_writes_by_hand() -> Vec<[u8; 8]> {
    vec![
        [0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x80],
        [0x2F, 0x00, 0x18, 0x02, 0x01, 0x00, 0x00, 0x00],
        [0x2F, 0x00, 0x1A, 0x00, 0x00, 0x00, 0x00, 0x00],
        [0x23, 0x00, 0x1A, 0x01, 0x10, 0x00, 0x41, 0x60],
        [0x23, 0x00, 0x1A, 0x02, 0x20, 0x00, 0x64, 0x60],
        [0x23, 0x00, 0x1A, 0x03, 0x08, 0x00, 0x03, 0x20],
        [0x23, 0x00, 0x1A, 0x04, 0x08, 0x00, 0x04, 0x20],
        [0x2F, 0x00, 0x1A, 0x00, 0x04, 0x00, 0x00, 0x00],
        [0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x00],
        [0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0x00, 0x80],
        [0x2F, 0x00, 0x14, 0x02, 0x01, 0x00, 0x00, 0x00],
        [0x2F, 0x00, 0x16, 0x00, 0x00, 0x00, 0x00, 0x00],
        [0x23, 0x00, 0x16, 0x01, 0x20, 0x00, 0x00, 0x20],
        [0x23, 0x00, 0x16, 0x02, 0x08, 0x00, 0x05, 0x20],
        [0x23, 0x00, 0x16, 0x03, 0x10, 0x00, 0x40, 0x60],
        [0x2F, 0x00, 0x16, 0x00, 0x03, 0x00, 0x00, 0x00],
        [0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0x00, 0x00],
    ]
}

/// TPDO1's read-backs: 0x1800:01, 0x1800:02, 0x1A00:00, 0x1A00:01–04.
fn tpdo1_reads_by_hand() -> Vec<[u8; 8]> {
    [
        (0x18, 1),
        (0x18, 2),
        (0x1A, 0),
        (0x1A, 1),
        (0x1A, 2),
        (0x1A, 3),
        (0x1A, 4),
    ]
    .iter()
    .map(|&(hi, sub)| [0x40, 0x00, hi, sub, 0, 0, 0, 0])
    .collect()
}

/// Heartbeat at 1 ms; each request answered by [`answer`] 1 ms after it went out.
/// Returns when the last read-back is answered and stepped (the settling begins then),
/// and every request in order.
fn configure_all(s: &mut Startup) -> (Duration, Vec<[u8; 8]>) {
    let mut objects = node_objects();
    s.heartbeat(heartbeat(NodeState::PreOperational, 0));
    let (_, mut out) = step(s, MS);
    let mut now = MS;
    let mut requests = Vec::new();
    while let [Message::SdoRequest(f)] = out.as_slice() {
        requests.push(f.data);
        now += MS;
        assert!(s.sdo_response(&answer(f.data, &mut objects), now));
        out = step(s, now).1;
    }
    assert_eq!(out, vec![], "settling sends nothing");
    (now, requests)
}

#[test]
fn the_handshake_writes_and_reads_back_one_transfer_at_a_time_in_order() {
    let (mut s, prep) = startup();
    // No heartbeat yet: nothing to send.
    assert_eq!(step(&mut s, MS), (false, vec![]));
    s.heartbeat(heartbeat(NodeState::PreOperational, 0));
    // The first request: an upload (0x40) of the device type 0x1000:00, to 0x601.
    let (done, out) = step(&mut s, 2 * MS);
    assert!(!done);
    assert_eq!(out, vec![sdo(identity_reads()[0])]);
    assert_eq!(
        Message::SdoRequest(SdoFrame {
            node: NodeId::DEFAULT,
            data: request(&out)
        })
        .encode()
        .unwrap()
        .id()
        .raw(),
        0x601
    );
    // No second request before the first response.
    assert_eq!(step(&mut s, 3 * MS), (false, vec![]));
    assert_eq!(step(&mut s, 4 * MS), (false, vec![]));
    assert!(s.sdo_response(&[0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0xFF, 0xFF], 5 * MS));
    let (_, out) = step(&mut s, 5 * MS);
    assert_eq!(out, vec![sdo(identity_reads()[1])]);
    assert_eq!(step(&mut s, 6 * MS), (false, vec![]));
    // After the identity, the first write: LoopRate 2000 Hz = 0x07D0 to 0x5000:00,
    // expedited with 4 bytes (0x23).
    let (mut s, _) = startup();
    assert_eq!(
        begin(&mut s),
        vec![sdo([0x23, 0x00, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00])]
    );

    // The whole configuration against a node by hand: the 4 identity reads, 14 writes,
    // then 14 read-backs of the same objects in the same order (`40 ii ii ss 00 00 00
    // 00`).
    let (mut s, _) = startup();
    let (configured, requests) = configure_all(&mut s);
    let writes = writes_by_hand();
    let reads: Vec<[u8; 8]> = writes
        .iter()
        .map(|w| [0x40, w[1], w[2], w[3], 0, 0, 0, 0])
        .collect();
    assert_eq!(requests[..4], identity_reads()[..]);
    assert_eq!(requests[4..18], writes[..]);
    assert_eq!(requests[18..32], reads[..]);
    // Then the PDO mapping: 17 writes per axis (TPDO 9, RPDO 8), then 13 read-backs.
    assert_eq!(requests.len(), 32 + 3 * 30);
    assert_eq!(requests[32..49], pdo1_writes_by_hand()[..]);
    let pdo_reads = &requests[32 + 3 * 17..];
    assert_eq!(pdo_reads[..7], tpdo1_reads_by_hand()[..]);
    // 122 transfers, each answered 1 ms after its request at 1 ms, 2 ms, …
    assert_eq!(configured, 123 * MS);
    // The outputs settle: the widest range (-20..120 V) at the ramp rate, plus 10 ms.
    assert_eq!(prep.laws[0].limits.v_min, -20.0);
    assert_eq!(prep.laws[0].limits.v_max, 120.0);
    let settle = 140.0 / prep.config.rest_ramp_v_per_s + 0.01;
    let until = configured + Duration::from_secs_f64(settle);
    assert_eq!(step(&mut s, until - MS), (false, vec![]));
    let (_, start) = step(&mut s, until);
    assert_eq!(
        start,
        vec![Message::Nmt(Nmt {
            command: NmtCommand::Start,
            target: Some(NodeId::DEFAULT)
        })]
    );
    // A heartbeat from before the start does not count; an operational one does.
    assert_eq!(step(&mut s, until + MS), (false, vec![]));
    s.heartbeat(heartbeat(NodeState::Operational, 0));
    // The walk of each axis to Operation enabled, by hand: the mode -1 (`2F 60 60 00
    // FF`, 1 byte), then Shutdown, Switch on and Enable operation (`2B 40 60 00 cw 00`, 2
    // bytes), each followed by a read of the statusword (`40 41 60 00`); axis a's objects
    // at + 0x800·a (index high bytes 0x60, 0x68, 0x70).
    let mut objects = node_objects();
    let at = until + 2 * MS;
    let (mut done, mut out) = step(&mut s, at);
    let mut walk = Vec::new();
    while let [Message::SdoRequest(f)] = out.as_slice() {
        assert!(!done);
        walk.push(f.data);
        assert!(s.sdo_response(&answer(f.data, &mut objects), at));
        (done, out) = step(&mut s, at);
    }
    let mut by_hand = Vec::new();
    for hi in [0x60, 0x68, 0x70] {
        by_hand.push([0x2F, 0x60, hi, 0x00, 0xFF, 0, 0, 0]);
        for cw in [0x06, 0x07, 0x0F] {
            by_hand.push([0x2B, 0x40, hi, 0x00, cw, 0, 0, 0]);
            by_hand.push([0x40, 0x41, hi, 0x00, 0, 0, 0, 0]);
        }
    }
    assert_eq!(walk, by_hand);
    assert!(done);
    assert_eq!(step(&mut s, at + MS), (true, vec![]));
}

#[test]
fn a_drive_that_does_not_take_a_command_is_named_with_its_state() {
    let (mut s, prep) = startup();
    let until = configure_all(&mut s).0 + rest_settle_time(&prep);
    step(&mut s, until);
    s.heartbeat(heartbeat(NodeState::Operational, 0));
    let mut objects = node_objects();
    let mut out = step(&mut s, until).1;
    // The mode and the Shutdown are written; the statusword then reads 0x0660, Switch on
    // disabled (bits 6, 5, 9, 10), not Ready to switch on.
    for _ in 0..2 {
        let req = request(&out);
        assert!(s.sdo_response(&answer(req, &mut objects), until));
        out = step(&mut s, until).1;
    }
    assert_eq!(request(&out), [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]);
    assert!(s.sdo_response(&[0x4B, 0x41, 0x60, 0x00, 0x60, 0x06, 0, 0], until));
    let (e, out) = failed(&mut s, until);
    assert_eq!(
        e,
        "stage node: axis 0 is in Switch on disabled (statusword 0x0660) after Shutdown \
         (controlword 0x0006), not in Ready to switch on"
    );
    assert_eq!(out, vec![]);
}

#[test]
fn a_node_of_another_product_is_refused_before_it_is_configured() {
    /// The bring-up against the identity `objects`, its first `reads` reads answered at 1
    /// ms: the next step's outcome and what it sent.
    fn after_identity(
        objects: &mut BTreeMap<[u8; 3], [u8; 4]>,
        reads: usize,
    ) -> (Result<bool, String>, Vec<Message>) {
        let (mut s, _) = startup();
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        let mut out = step(&mut s, MS).1;
        for k in 0..reads {
            assert!(s.sdo_response(&answer(request(&out), objects), MS));
            if k + 1 < reads {
                out = step(&mut s, MS).1;
            }
        }
        let mut out = Vec::new();
        let done = s.step(MS, &mut out).map_err(|e| e.to_string());
        (done, out)
    }
    // Device type and vendor as the EDS gives them; product code 0x00000192 read: refused
    // with nothing written.
    let mut objects = node_objects();
    objects.insert([0x18, 0x10, 0x02], [0x92, 0x01, 0x00, 0x00]);
    assert_eq!(
        after_identity(&mut objects, 3),
        (
            Err(
                "stage node: product code at 0x1018:02 reads 0x00000192, the flexstage EDS \
                 gives 0x46530192: not a node this controller drives"
                    .to_string()
            ),
            vec![]
        )
    );
    // The revision's minor version is not compared: minor 7 goes on to the first write.
    let mut objects = node_objects();
    objects.insert([0x18, 0x10, 0x03], [0x07, 0x00, 0x00, 0x00]);
    let (done, out) = after_identity(&mut objects, 4);
    assert_eq!(done, Ok(false));
    assert_eq!(request(&out)[..4], [0x23, 0x00, 0x50, 0x00], "configuring");
    // Its major version is: 1.1 read.
    objects.insert([0x18, 0x10, 0x03], [0x01, 0x00, 0x01, 0x00]);
    assert_eq!(
        after_identity(&mut objects, 4).0,
        Err(
            "stage node: revision number at 0x1018:03 reads 0x00010000, the flexstage EDS \
             gives 0x00000000 (major version, bits 16–31): not a node this controller drives"
                .to_string()
        )
    );
}

#[test]
fn responses_that_answer_no_transfer_of_ours_are_ignored() {
    let (mut s, _) = startup();
    let written = [0x60, 0x00, 0x50, 0x00, 0, 0, 0, 0];
    // Before the configuration: nothing is awaited.
    assert!(!s.sdo_response(&written, MS));
    begin(&mut s);
    // During the write of 0x5000:00: another object's download response (0x1017:00), an
    // upload response of 0x5000:00 (a read, not our write), another object's abort, and
    // a download response of 0x5001:00.
    for other in [
        [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0],
        [0x43, 0x00, 0x50, 0x00, 0xD0, 0x07, 0, 0],
        [0x80, 0x01, 0x50, 0x00, 0x31, 0x00, 0x09, 0x06],
        [0x60, 0x01, 0x50, 0x00, 0, 0, 0, 0],
    ] {
        assert!(!s.sdo_response(&other, 2 * MS), "{other:02X?}");
    }
    // Still awaiting its own answer: nothing new is sent, and it is taken.
    assert_eq!(step(&mut s, 2 * MS), (false, vec![]));
    assert!(s.sdo_response(&written, 3 * MS));
    assert_eq!(
        request(&step(&mut s, 3 * MS).1),
        [0x23, 0x01, 0x50, 0x00, 0x88, 0x13, 0x00, 0x00]
    );
    // The same answer again is another client's (ours now awaits 0x5001:00).
    assert!(!s.sdo_response(&written, 4 * MS));
    // After the configuration, nothing is awaited.
    let (mut s, _) = startup();
    let (at, _) = configure_all(&mut s);
    assert!(!s.sdo_response(&[0x43, 0x00, 0x50, 0x00, 0xD0, 0x07, 0, 0], at));
}

#[test]
fn an_abort_ends_the_bring_up_naming_parameter_object_and_code() {
    let (mut s, _) = startup();
    begin(&mut s);
    // Abort 0x06090031 on 0x5000:00: `80 00 50 00` and the code little-endian.
    assert!(s.sdo_response(&[0x80, 0x00, 0x50, 0x00, 0x31, 0x00, 0x09, 0x06], 2 * MS));
    let (e, out) = failed(&mut s, 2 * MS);
    assert_eq!(
        e,
        "stage node: writing LoopRate = 2000 Hz failed: SDO abort 0x06090031 on 0x5000:00: \
         value of parameter written too high (download only)"
    );
    // The server ended the transfer: the client sends no abort of its own.
    assert_eq!(out, vec![]);
    // The fields stay structured.
    let (mut s, _) = startup();
    begin(&mut s);
    s.sdo_response(&[0x80, 0x00, 0x50, 0x00, 0x31, 0x00, 0x09, 0x06], 2 * MS);
    match s.step(2 * MS, &mut Vec::new()) {
        Err(RuntimeError::ConfigTransfer {
            action: "writing",
            parameter: "LoopRate",
            value,
            unit: "Hz",
            source,
        }) => {
            assert_eq!(value, 2000.0);
            assert_eq!(
                source.addr(),
                can_driver::sdo::ObjectAddress::new(0x5000, 0)
            );
            assert_eq!(
                source.abort_code(),
                Some(can_driver::sdo::AbortCode(0x0609_0031))
            );
        }
        other => panic!("expected ConfigTransfer, got {other:?}"),
    }
}

#[test]
fn a_response_the_client_refuses_is_aborted_by_the_client() {
    let (mut s, _) = startup();
    begin(&mut s);
    // A download segment response (`20`, scs 1, t 0) names no object: it goes to the
    // client, which has no segment in an expedited write and aborts with 0x05040001.
    assert!(s.sdo_response(&[0x20, 0, 0, 0, 0, 0, 0, 0], 2 * MS));
    let (e, out) = failed(&mut s, 2 * MS);
    assert_eq!(
        e,
        "stage node: writing LoopRate = 2000 Hz failed: SDO transfer of 0x5000:00 aborted \
         by the client with 0x05040001: client/server command specifier not valid or unknown"
    );
    // Its abort: `80 00 50 00` and 0x05040001 little-endian.
    assert_eq!(
        out,
        vec![sdo([0x80, 0x00, 0x50, 0x00, 0x01, 0x00, 0x04, 0x05])]
    );
}

/// The node of [`answer`], but the read-back of 0x5000:00 gives `value` instead.
fn read_back_with(value: [u8; 4]) -> String {
    let (mut s, _) = startup();
    let mut objects = node_objects();
    let mut out = begin(&mut s);
    for k in 0..14 {
        let req = request(&out);
        assert!(s.sdo_response(&answer(req, &mut objects), MS), "write {k}");
        out = step(&mut s, MS).1;
    }
    assert_eq!(request(&out), [0x40, 0x00, 0x50, 0x00, 0, 0, 0, 0]);
    let [a, b, c, d] = value;
    assert!(s.sdo_response(&[0x43, 0x00, 0x50, 0x00, a, b, c, d], 2 * MS));
    let (e, out) = failed(&mut s, 2 * MS);
    assert_eq!(out, vec![]);
    e
}

#[test]
fn a_value_read_back_that_is_not_the_one_sent_is_an_error() {
    // 1000 Hz = 0x03E8 read back where 2000 Hz was sent.
    assert_eq!(
        read_back_with([0xE8, 0x03, 0, 0]),
        "stage node: LoopRate read back from 0x5000:00 as 1000 Hz, sent 2000 Hz"
    );
    // 2001 Hz, one step off.
    assert_eq!(
        read_back_with([0xD1, 0x07, 0, 0]),
        "stage node: LoopRate read back from 0x5000:00 as 2001 Hz, sent 2000 Hz"
    );
    // 0 Hz is below the object's range: it does not decode.
    assert_eq!(
        read_back_with([0, 0, 0, 0]),
        "stage node: LoopRate read back from 0x5000:00 as [00, 00, 00, 00]: LoopRate: raw \
         value 0 is outside its range [1, 100000]"
    );
}

#[test]
fn a_node_found_operational_is_sent_to_pre_operational_before_it_is_configured() {
    let (mut s, _) = startup();
    s.heartbeat(heartbeat(NodeState::Operational, 0));
    let pre_operational = Message::Nmt(Nmt {
        command: NmtCommand::EnterPreOperational,
        target: Some(NodeId::DEFAULT),
    });
    assert_eq!(step(&mut s, MS), (false, vec![pre_operational]));
    // A heartbeat that crossed the command still says operational: not yet.
    s.heartbeat(heartbeat(NodeState::Operational, 0));
    assert_eq!(step(&mut s, 2 * MS), (false, vec![]));
    s.heartbeat(heartbeat(NodeState::PreOperational, 0));
    let (_, out) = step(&mut s, 3 * MS);
    assert_eq!(out, vec![sdo(identity_reads()[0])]);
    // No pre-operational heartbeat within the step timeout (1 s) is an error.
    let (mut s, _) = startup();
    s.heartbeat(heartbeat(NodeState::Stopped, 0));
    assert_eq!(step(&mut s, MS).1.len(), 1);
    assert_eq!(step(&mut s, MS + Duration::from_secs(1)), (false, vec![]));
    let (e, _) = failed(&mut s, MS + Duration::from_secs(1) + MS);
    assert_eq!(
        e,
        "startup: a pre-operational heartbeat after NMT enter pre-operational did not \
         happen within 1 s (no heartbeat since the request)"
    );
}

#[test]
fn a_pdo_parameter_read_back_that_is_not_the_one_written_names_it() {
    // A node that keeps its own TPDO1 mapping: 0x1A00:02 reads 0x20010020 (voltage
    // actual value, 32 bits) where the bring-up wrote 0x60640020.
    let (mut s, _) = startup();
    let mut objects = node_objects();
    let mut out = begin(&mut s);
    loop {
        let req = request(&out);
        let mut answer = answer(req, &mut objects);
        if req[..4] == [0x40, 0x00, 0x1A, 0x02] {
            answer[4..].copy_from_slice(&0x2001_0020u32.to_le_bytes());
            assert!(s.sdo_response(&answer, MS));
            break;
        }
        assert!(s.sdo_response(&answer, MS));
        out = step(&mut s, MS).1;
    }
    let (e, out) = failed(&mut s, MS);
    assert_eq!(out, vec![]);
    assert_eq!(
        e,
        "stage node: TPDO1's mapping word at 0x1A00:02 reads 0x20010020, the bring-up \
         wrote 0x60640020"
    );
}

#[test]
fn the_sdo_timeout_ends_exactly_at_its_limit() {
    assert_eq!(
        super::super::configure::SDO_TIMEOUT,
        Duration::from_millis(500)
    );
    let sdo_timeout = Duration::from_millis(500);
    let timed_out = "stage node: writing LoopRate = 2000 Hz failed: SDO timeout on \
                     0x5000:00: no response for more than 0.5 s (abort 0x05040000: SDO \
                     protocol timed out)";
    // The abort the client sends: `80 00 50 00` and 0x05040000 little-endian.
    let abort = sdo([0x80, 0x00, 0x50, 0x00, 0x00, 0x00, 0x04, 0x05]);
    // Written at 1 ms, still awaited at 1 ms + 0.5 s, aborted 1 µs later.
    let (mut s, _) = startup();
    begin(&mut s);
    assert_eq!(step(&mut s, MS + sdo_timeout), (false, vec![]));
    let just_past = MS + sdo_timeout + Duration::from_micros(1);
    assert_eq!(failed(&mut s, just_past), (timed_out.into(), vec![abort]));
    // An answer exactly at the limit is taken …
    let written = [0x60, 0x00, 0x50, 0x00, 0, 0, 0, 0];
    let (mut s, _) = startup();
    begin(&mut s);
    assert!(s.sdo_response(&written, MS + sdo_timeout));
    assert_eq!(step(&mut s, MS + sdo_timeout).1.len(), 1);
    // … one just past it ends the transfer as the timeout does.
    let (mut s, _) = startup();
    begin(&mut s);
    assert!(s.sdo_response(&written, just_past));
    assert_eq!(failed(&mut s, just_past), (timed_out.into(), vec![abort]));
}

#[test]
fn the_sdo_client_never_waits_longer_than_the_step() {
    let mut prep = prepared();
    prep.config.step_timeout = Duration::from_millis(200);
    // An answer 200 ms after the request is in time; 201 ms is past the client's
    // timeout, which is the step's 0.2 s, not 0.5 s.
    let written = [0x60, 0x00, 0x50, 0x00, 0, 0, 0, 0];
    let mut s = startup_of(&prep);
    begin(&mut s);
    assert!(s.sdo_response(&written, 201 * MS));
    assert_eq!(step(&mut s, 201 * MS).1.len(), 1);
    let mut s = startup_of(&prep);
    begin(&mut s);
    assert!(s.sdo_response(&written, 202 * MS));
    let (e, _) = failed(&mut s, 202 * MS);
    assert!(e.contains("no response for more than 0.2 s"), "{e}");
    // A step timeout of 0 s leaves no time for any transfer: refused at once.
    prep.config.step_timeout = Duration::ZERO;
    let e = Startup::new(&prep, Duration::ZERO).unwrap_err();
    assert_eq!(
        e.to_string(),
        "SDO client: SDO timeout 0 s: must be finite and above 0 s"
    );
    prep.config.step_timeout = Duration::from_nanos(1);
    assert!(Startup::new(&prep, Duration::ZERO).is_ok());
}

#[test]
fn a_rest_ramp_the_node_cannot_hold_is_refused_not_a_panic() {
    // The settle time divides by the ramp: 0, NaN, a negative ramp and one that rounds to
    // 0 steps of the object's 0.01 V/s are refused by the configuration first.
    for ramp in [0.0, f64::NAN, 0.004, -1.0] {
        let mut prep = prepared();
        prep.config.rest_ramp_v_per_s = ramp;
        assert!(
            matches!(
                Startup::new(&prep, Duration::ZERO),
                Err(RuntimeError::ConfigValue {
                    parameter: "SafeStopRamp",
                    ..
                })
            ),
            "{ramp}"
        );
    }
}

#[test]
fn a_value_outside_its_object_is_refused_before_anything_is_sent() {
    let mut prep = prepared();
    // ±500 V in 1 µV steps: −500 V is the last value in range, −500.000001 V the first
    // one out.
    prep.laws[1].limits.v_min = -500.0;
    assert!(Startup::new(&prep, Duration::ZERO).is_ok());
    prep.laws[1].limits.v_min = -500.000_001;
    match Startup::new(&prep, Duration::ZERO) {
        Err(RuntimeError::ConfigValue {
            parameter: "VoltageMin",
            source: can_driver::Error::OutOfRange { value, .. },
        }) => assert_eq!(value, -500.000_001),
        other => panic!("expected ConfigValue, got {other:?}"),
    }
}

#[test]
fn the_discovery_timeout_is_an_error() {
    // No heartbeat: waits exactly discover_timeout (3 s), then refuses.
    let (mut s, _) = startup();
    let timeout = RuntimeConfig::default().discover_timeout;
    assert_eq!(step(&mut s, timeout), (false, vec![]));
    assert!(matches!(
        s.step(timeout + MS, &mut Vec::new()),
        Err(RuntimeError::NoHeartbeat { node: 1, .. })
    ));
}

#[test]
fn each_wait_ends_exactly_at_its_timeout() {
    let timeout = RuntimeConfig::default().step_timeout;
    assert_eq!(timeout, Duration::from_secs(1));
    let failed_step = |s: &mut Startup, now| match s.step(now, &mut Vec::new()) {
        Err(RuntimeError::StartupTimeout { step, detail, .. }) => (step, detail),
        other => panic!("expected a startup timeout, got {other:?}"),
    };
    // The configuration as a whole: begun at 1 ms, each answer 400 ms after its request
    // (within the SDO timeout), so the third write is in progress at 1 ms + 1 s, still
    // awaited then and given up 1 ms later with its abort
    // (`80 02 20 01 00 00 04 05`: 0x2002:01, 0x05040000).
    let (mut s, _) = startup();
    let mut objects = node_objects();
    let mut out = begin(&mut s);
    for at in [401 * MS, 801 * MS] {
        assert!(s.sdo_response(&answer(request(&out), &mut objects), at));
        out = step(&mut s, at).1;
    }
    assert_eq!(
        request(&out),
        [0x23, 0x02, 0x20, 0x01, 0x00, 0xD3, 0xCE, 0xFE]
    );
    assert_eq!(step(&mut s, MS + timeout), (false, vec![]));
    let (e, out) = failed(&mut s, 2 * MS + timeout);
    assert_eq!(
        e,
        "startup: the configuration by SDO did not happen within 1 s (writing VoltageMin \
         at 0x2002:01; 6 of 32 transfers done)"
    );
    assert_eq!(
        out,
        vec![sdo([0x80, 0x02, 0x20, 0x01, 0x00, 0x00, 0x04, 0x05])]
    );
    // NMT start sent at `until`: an operational heartbeat is awaited for 1 s.
    let (mut s, prep) = startup();
    let until = configure_all(&mut s).0 + rest_settle_time(&prep);
    assert_eq!(step(&mut s, until).1.len(), 1, "NMT start");
    assert_eq!(step(&mut s, until + timeout), (false, vec![]));
    let (what, detail) = failed_step(&mut s, until + timeout + MS);
    assert_eq!(what, "an operational heartbeat after NMT start");
    assert_eq!(detail, " (no heartbeat since the request)");
    // The walk begun at `until + 1 ms`, each answer 400 ms after its request: the third
    // transfer (axis 0's statusword after Shutdown) is in progress at 1 s, given up 1 ms
    // later with its abort (`80 41 60 00 00 00 04 05`).
    let (mut s, prep) = startup();
    let until = configure_all(&mut s).0 + rest_settle_time(&prep);
    step(&mut s, until);
    s.heartbeat(heartbeat(NodeState::Operational, 0));
    let mut objects = node_objects();
    let begun = until + MS;
    let mut out = step(&mut s, begun).1;
    for at in [begun + 400 * MS, begun + 800 * MS] {
        assert!(s.sdo_response(&answer(request(&out), &mut objects), at));
        out = step(&mut s, at).1;
    }
    assert_eq!(request(&out), [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0]);
    assert_eq!(step(&mut s, begun + timeout), (false, vec![]));
    let (e, out) = failed(&mut s, begun + timeout + MS);
    assert_eq!(
        e,
        "startup: the walk of the drives to Operation enabled by SDO did not happen within \
         1 s (reading the statusword of axis 0 at 0x6041:00 after Shutdown (controlword \
         0x0006); 2 of 21 transfers done)"
    );
    assert_eq!(
        out,
        vec![sdo([0x80, 0x41, 0x60, 0x00, 0x00, 0x00, 0x04, 0x05])]
    );
}

#[test]
fn the_first_fault_of_the_bring_up_is_returned_once() {
    let (mut s, _) = startup();
    s.fault(RuntimeError::NodeFault("first".into()));
    s.fault(RuntimeError::NodeFault("second".into()));
    match s.step(MS, &mut Vec::new()) {
        Err(RuntimeError::NodeFault(d)) => assert_eq!(d, "first"),
        other => panic!("expected the first fault, got {other:?}"),
    }
    assert_eq!(step(&mut s, 2 * MS), (false, vec![]));
}
