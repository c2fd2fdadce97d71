//! The node's PDOs as its dictionary maps them (CiA 301 §7.2.2, §7.4.8): a mapping written
//! by SDO in pre-operational is the one on the wire after the NMT start, and an RPDO of the
//! wrong length is answered by EMCY, as is a SYNC of a length the synchronous counter
//! overflow value does not ask for (§7.5.2.22). Every frame is written out by hand: the SDO requests
//! from CiA 301 §7.2.4.3 (0x23 / 0x2F expedited download of 4 / 1 bytes, 0x60 the
//! response), the EMCY from §7.2.7 (code LE, error register, then flexstage's axis byte and
//! data LE), the PDO data from the mapping in each test.

mod node_common;

use can_driver::protocol::{Nmt, NmtCommand, SdoFrame, Sync};
use can_driver::{CanId, Clock, Frame, Message, Transport};
use node_common::*;
use virtual_stage::{StagePhysics, UncoupledStage};

/// Every raw frame the node sent that is due now: (CAN id, data).
fn raw(h: &mut Harness<UncoupledStage>) -> Vec<(u32, Vec<u8>)> {
    let now = h.clock.now();
    h.node.poll(now).expect("poll");
    let mut out = Vec::new();
    while let Some(rx) = h.ctl.try_recv().expect("recv") {
        if let Some(f) = rx.frame() {
            out.push((f.id().raw(), f.data().to_vec()));
        }
    }
    out
}

fn send_raw(h: &Harness<UncoupledStage>, id: u16, data: &[u8]) {
    let frame = Frame::new(CanId::standard(id).expect("id"), data).expect("frame");
    h.ctl.send(&frame).expect("send");
}

/// An expedited SDO download to node 1, answered with 0x60.
fn download(h: &mut Harness<UncoupledStage>, request: [u8; 8]) {
    h.send(Message::SdoRequest(SdoFrame {
        node: h.node_id,
        data: request,
    }));
    let answers = raw(h);
    let want = vec![0x60, request[1], request[2], request[3], 0, 0, 0, 0];
    assert_eq!(answers, vec![(0x581, want)], "{request:02X?}");
}

/// SYNC at the next cycle; the node's frames.
fn sync(h: &mut Harness<UncoupledStage>) -> Vec<(u32, Vec<u8>)> {
    h.cycle += 1;
    h.clock.set(h.now());
    h.send(Message::Sync(Sync::PLAIN));
    raw(h)
}

/// Node 1 booted and in pre-operational (its boot-up heartbeat drained).
fn booted() -> Harness<UncoupledStage> {
    let mut h = Harness::uncoupled(quiet_config());
    h.clock.set(h.now());
    let boot = raw(&mut h);
    assert_eq!(boot, vec![(0x701, vec![0x00])], "boot-up");
    h
}

/// NMT start and the controlword walk of all three axes to Operation enabled (the
/// harness's), frames drained.
fn start(h: &mut Harness<UncoupledStage>) {
    h.start_and_enable();
    let _ = raw(h);
}

#[test]
fn a_mapping_written_in_pre_operational_is_the_one_on_the_wire() {
    let mut h = booted();
    // TPDO1: invalid, unmapped, position actual value (0x6064, 32 bits) then statusword
    // (0x6041, 16), every 2nd SYNC, valid again.
    download(&mut h, [0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x80]);
    download(&mut h, [0x2F, 0x00, 0x1A, 0x00, 0, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x1A, 0x01, 0x20, 0x00, 0x64, 0x60]);
    download(&mut h, [0x23, 0x00, 0x1A, 0x02, 0x10, 0x00, 0x41, 0x60]);
    download(&mut h, [0x2F, 0x00, 0x1A, 0x00, 2, 0, 0, 0]);
    download(&mut h, [0x2F, 0x00, 0x18, 0x02, 2, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x18, 0x01, 0x81, 0x01, 0x00, 0x00]);
    // RPDO1: invalid, target voltage (0x2000, 32) alone, on COB-ID 0x211 (not one of node
    // 1's pre-defined ids).
    download(&mut h, [0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0x00, 0x80]);
    download(&mut h, [0x2F, 0x00, 0x16, 0x00, 0, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x16, 0x01, 0x20, 0x00, 0x00, 0x20]);
    download(&mut h, [0x2F, 0x00, 0x16, 0x00, 1, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x14, 0x01, 0x11, 0x02, 0x00, 0x00]);
    start(&mut h);

    // SYNC 1: TPDO1 is not due (type 2); axes 1 and 2 send their default TPDOs.
    let first = sync(&mut h);
    let ids: Vec<u32> = first.iter().map(|(id, _)| *id).collect();
    assert_eq!(ids, [0x281, 0x381]);
    // SYNC 2: TPDO1 is 6 bytes, the position first. Noiseless sensor, no delay: the sample
    // is the physics' position at the SYNC, the time the node has reached.
    let second = sync(&mut h);
    let x_pm = (h.node.physics().position_m(0) / 1e-12).round() as i32;
    let mut want = x_pm.to_le_bytes().to_vec();
    // Operation enabled, target reached, sensor valid.
    want.extend_from_slice(&[0x37, 0x07]);
    assert_eq!(second[0], (0x181, want));
    assert_eq!(second.len(), 3);

    // 30 V = 30_000_000 µV = 0x01C9C380 on the new COB-ID: applied at the next SYNC. The
    // mapping has no sequence: each RPDO counts as the one after the newest, 0 first, so the
    // applied sequence 0x2004 read by SDO is 0, then 1.
    let applied = |h: &mut Harness<UncoupledStage>| h.sdo([0x40, 0x04, 0x20, 0, 0, 0, 0, 0]);
    for k in 0..2u8 {
        send_raw(&h, 0x211, &[0x80, 0xC3, 0xC9, 0x01]);
        let _ = sync(&mut h);
        assert_eq!(h.node.output_voltages_v()[0], 30.0);
        assert_eq!(applied(&mut h), [[0x4F, 0x04, 0x20, 0, k, 0, 0, 0]]);
    }
    // The old id is no RPDO now: a command there is not taken.
    send_raw(&h, 0x201, &[0x00, 0x5A, 0x62, 0x02, 9, 0x0F, 0x00]);
    let foreign = h.node.stats().foreign_frames;
    let _ = sync(&mut h);
    assert_eq!(h.node.output_voltages_v()[0], 30.0);
    assert_eq!(h.node.stats().foreign_frames, foreign + 1);
}

#[test]
fn an_rpdo_of_the_wrong_length_is_answered_by_emcy() {
    let mut h = booted();
    start(&mut h);
    let before = h.node.output_voltages_v()[0];
    // RPDO1 maps 7 bytes. 3 and 6 bytes: not processed, EMCY 0x8210 with the length;
    // error register 0, the whole node (axis byte 0xFF).
    for short in [vec![0, 0, 1], vec![9, 0, 0, 0, 0, 0]] {
        send_raw(&h, 0x201, &short);
        let len = short.len() as u8;
        assert_eq!(
            raw(&mut h),
            vec![(0x081, vec![0x10, 0x82, 0x00, 0xFF, len, 0, 0, 0])]
        );
    }
    let _ = sync(&mut h);
    assert_eq!(h.node.output_voltages_v()[0], before, "nothing applied");
    // 8 bytes: 35 V (0x02160EC0 µV), seq 0, Enable operation, one byte too many: processed,
    // EMCY 0x8220 with the length.
    send_raw(&h, 0x201, &[0xC0, 0x0E, 0x16, 0x02, 0, 0x0F, 0x00, 0xEE]);
    assert_eq!(
        raw(&mut h),
        vec![(0x081, vec![0x20, 0x82, 0x00, 0xFF, 8, 0, 0, 0])]
    );
    let _ = sync(&mut h);
    assert_eq!(h.node.output_voltages_v()[0], 35.0);
    assert_eq!(h.node.stats().pdo_errors, 3);
    assert_eq!(h.node.state(), can_driver::protocol::NodeState::Operational);
    // NMT pre-operational, then start: the PDOs are read again, the count is kept.
    for command in [NmtCommand::EnterPreOperational, NmtCommand::Start] {
        h.send(Message::Nmt(Nmt {
            command,
            target: Some(h.node_id),
        }));
        let _ = raw(&mut h);
    }
    assert_eq!(h.node.state(), can_driver::protocol::NodeState::Operational);
    assert_eq!(h.node.stats().pdo_errors, 3, "kept across the new read");
}

/// An expedited download to node 1 refused with `code` (`80 ii ii ss cc cc cc cc`).
fn refused(h: &mut Harness<UncoupledStage>, request: [u8; 8], code: u32) {
    let answers = h.sdo(request);
    let [c0, c1, c2, c3] = code.to_le_bytes();
    let want = [0x80, request[1], request[2], request[3], c0, c1, c2, c3];
    assert_eq!(answers, [want], "{request:02X?}");
}

/// CiA 301 §7.5.2.22: while `0x1019` is 0 a SYNC has no data, while it is 2–240 one byte (the
/// counter). Any other SYNC is not processed (no TPDO, nothing applied) and gets EMCY
/// `0x8240` (unexpected SYNC data length, CiA 301 Table 21) with its length, recorded in
/// `0x1003`; the node stays operational. `0x1019` changes only while the communication cycle
/// period `0x1006` is 0, and 1 is reserved.
#[test]
fn a_sync_of_a_length_0x1019_does_not_ask_for_is_answered_by_emcy_and_not_processed() {
    let mut h = booted();
    // 0x1019 = 5 while 0x1006 is 500 µs: 0x08000022. 1: 0x06090030. 241: 0x06090031.
    refused(&mut h, [0x2F, 0x19, 0x10, 0x00, 5, 0, 0, 0], 0x0800_0022);
    refused(&mut h, [0x2F, 0x19, 0x10, 0x00, 1, 0, 0, 0], 0x0609_0030);
    refused(&mut h, [0x2F, 0x19, 0x10, 0x00, 241, 0, 0, 0], 0x0609_0031);
    start(&mut h);
    assert_eq!(sync(&mut h).len(), 3, "a SYNC without data: three TPDOs");
    let syncs = h.node.stats().syncs;
    // 0x1019 = 0: a SYNC with counter 3, then one of 2 bytes.
    for bad in [vec![3], vec![3, 4]] {
        send_raw(&h, 0x080, &bad);
        let len = bad.len() as u8;
        assert_eq!(
            raw(&mut h),
            vec![(0x081, vec![0x40, 0x82, 0x00, 0xFF, len, 0, 0, 0])]
        );
    }
    assert_eq!(h.node.stats().syncs, syncs, "neither SYNC processed");
    assert_eq!(h.node.stats().sync_errors, 2);
    assert_eq!(h.node.state(), can_driver::protocol::NodeState::Operational);
    // 0x1003:01, the newest error: 0x8240 of the whole node (axis 0xFF in bits 16–23).
    let newest = h.sdo([0x40, 0x03, 0x10, 0x01, 0, 0, 0, 0]);
    assert_eq!(newest, [[0x43, 0x03, 0x10, 0x01, 0x40, 0x82, 0xFF, 0x00]]);

    // 0x1006 = 0, then 0x1019 = 5: a SYNC carries a counter.
    download(&mut h, [0x23, 0x06, 0x10, 0x00, 0, 0, 0, 0]);
    download(&mut h, [0x2F, 0x19, 0x10, 0x00, 5, 0, 0, 0]);
    h.send(Message::Sync(Sync::PLAIN));
    assert_eq!(
        raw(&mut h),
        vec![(0x081, vec![0x40, 0x82, 0x00, 0xFF, 0, 0, 0, 0])],
        "a SYNC without data"
    );
    h.cycle += 1;
    h.clock.set(h.now());
    h.send(Message::Sync(Sync { counter: Some(1) }));
    let ids: Vec<u32> = raw(&mut h).iter().map(|(id, _)| *id).collect();
    assert_eq!(ids, [0x181, 0x281, 0x381], "a SYNC with counter 1");
    assert_eq!(h.node.stats().syncs, syncs + 1);
    assert_eq!(h.node.stats().sync_errors, 3);
    // The value held may be written again while 0x1006 is not 0 (a configuration download
    // writes every object); another is refused.
    download(&mut h, [0x23, 0x06, 0x10, 0x00, 0xF4, 0x01, 0, 0]);
    download(&mut h, [0x2F, 0x19, 0x10, 0x00, 5, 0, 0, 0]);
    refused(&mut h, [0x2F, 0x19, 0x10, 0x00, 6, 0, 0, 0], 0x0800_0022);
    // A stopped node counts a SYNC of the wrong length but sends no EMCY (CiA 301 Table 84).
    h.send(Message::Nmt(can_driver::protocol::Nmt {
        command: can_driver::protocol::NmtCommand::Stop,
        target: Some(h.node_id),
    }));
    let _ = raw(&mut h);
    send_raw(&h, 0x080, &[]);
    assert_eq!(raw(&mut h), vec![], "stopped: no EMCY");
    assert_eq!(h.node.stats().sync_errors, 4);
}

/// CiA 402's position actual value `0x6064` and flexstage's reading sequence `0x2003` read by
/// SDO are those of the last SYNC's reading, as its TPDO1 carried them (bytes 2–5 and 6); the
/// statusword `0x6041` is the drive's state at the request. Before the first SYNC they are the
/// dictionary's defaults (0).
#[test]
fn an_sdo_upload_of_the_sampled_objects_reads_the_last_syncs_reading() {
    let mut h = booted();
    let upload = |h: &mut Harness<UncoupledStage>, lo: u8, hi: u8| {
        let answers = h.sdo([0x40, lo, hi, 0x00, 0, 0, 0, 0]);
        assert_eq!(answers.len(), 1, "{answers:02X?}");
        let a = answers[0];
        (a[0], [a[4], a[5], a[6], a[7]])
    };
    assert_eq!(
        upload(&mut h, 0x64, 0x60),
        (0x43, [0; 4]),
        "before any SYNC"
    );
    start(&mut h);
    // 30 V on axis 0: its position moves from SYNC to SYNC.
    let mut positions = Vec::new();
    for _ in 0..3 {
        h.command(0, 30.0);
        let tpdos = sync(&mut h);
        let (_, tpdo1) = tpdos.iter().find(|(id, _)| *id == 0x181).expect("TPDO1");
        let (scs, position) = upload(&mut h, 0x64, 0x60);
        assert_eq!(
            (scs, position),
            (0x43, [tpdo1[2], tpdo1[3], tpdo1[4], tpdo1[5]])
        );
        assert_eq!(upload(&mut h, 0x03, 0x20), (0x4F, [tpdo1[6], 0, 0, 0]));
        positions.push(i32::from_le_bytes(position));
    }
    assert!(
        positions[0] < positions[1] && positions[1] < positions[2],
        "{positions:?}"
    );
    let (_, tpdo1) = sync(&mut h)
        .into_iter()
        .find(|(id, _)| *id == 0x181)
        .expect("TPDO1");
    assert_eq!(tpdo1[6], 3, "the fourth reading");
    // Quick stop by SDO: the statusword read next is Quick stop active, ramping from 30 V
    // (0x0217, target not reached), not the last TPDO's Operation enabled.
    assert_eq!(h.sdo(controlword_request(0, 0x0002)).len(), 1);
    assert_eq!(upload(&mut h, 0x41, 0x60), (0x4B, [0x17, 0x02, 0, 0]));
}

#[test]
fn an_rpdo_of_the_controlword_alone_drives_the_axis_and_a_voltage_beyond_500_v_is_refused() {
    let mut h = booted();
    // RPDO1: invalid, the controlword (0x6040, 16 bits) alone, valid again on 0x201.
    download(&mut h, [0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0x00, 0x80]);
    download(&mut h, [0x2F, 0x00, 0x16, 0x00, 0, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x16, 0x01, 0x10, 0x00, 0x40, 0x60]);
    download(&mut h, [0x2F, 0x00, 0x16, 0x00, 1, 0, 0, 0]);
    download(&mut h, [0x23, 0x00, 0x14, 0x01, 0x01, 0x02, 0x00, 0x00]);
    // In pre-operational a PDO does nothing: the controlword is ignored and counted.
    send_raw(&h, 0x201, &[0x02, 0x00]);
    let _ = raw(&mut h);
    assert_eq!(h.node.stats().commands_ignored, 1);
    start(&mut h);
    // Quick stop (0x0002) by RPDO1: at the next SYNC axis 0's TPDO1 statusword is Quick
    // stop active at rest (0x0617: 0x0217 with bit 10, target reached, the output never
    // left its rest voltage) with bit 8, sensor valid: 0x0717; the others still Operation
    // enabled (0x0737).
    send_raw(&h, 0x201, &[0x02, 0x00]);
    let frames = sync(&mut h);
    let words: Vec<(u32, [u8; 2])> = frames.iter().map(|(id, d)| (*id, [d[0], d[1]])).collect();
    assert_eq!(
        words,
        [
            (0x181, [0x17, 0x07]),
            (0x281, [0x37, 0x07]),
            (0x381, [0x37, 0x07])
        ]
    );
    assert_eq!(h.node.stats().commands_ignored, 1, "taken in operational");
    // RPDO2 (the default mapping) with 500.000001 V = 500_000_001 µV = 0x1DCD6501: beyond
    // the wire's range, refused as malformed, nothing applied.
    let before = h.node.output_voltages_v()[1];
    let malformed = h.node.stats().malformed_frames;
    send_raw(&h, 0x301, &[0x01, 0x65, 0xCD, 0x1D, 0, 0x0F, 0x00]);
    let _ = sync(&mut h);
    assert_eq!(h.node.stats().malformed_frames, malformed + 1);
    assert_eq!(h.node.output_voltages_v()[1], before);
}
