//! The virtual node on the in-process bus in simulated time: NMT, heartbeat, readings at SYNC
//! with the one-sample command delay (checked against an independently driven copy of the
//! physics), the drives' controlwords, SDO (the configuration parameters, the dictionary, the
//! SDO timeout), voltage clamping and malformed frames. SDO frames are written out by hand
//! from CiA 301 §7.2.4.3 (command bytes as listed in `can_driver::sdo`'s module docs: 0x23 / 0x2B
//! expedited download of 4 / 2 bytes, 0x60 its response, 0x40 upload, 0x43 / 0x4B its
//! expedited response of 4 / 2 bytes, 0x80 abort with the code little-endian in bytes 4–7).

mod node_common;

use std::time::Duration;

use can_driver::protocol::{AxisStatus, Nmt, NmtCommand, NodeState};
use can_driver::sdo::{ClientStep, ObjectAddress, SdoClient};
use can_driver::{AxisIndex, CanId, Clock, Frame, Message, Transport};
use node_common::*;
use virtual_stage::{NodeHysteresis, SDO_TIMEOUT_S, StagePhysics, UncoupledStage};

/// The SDO frames among `seen` (on `0x580 + node`).
/// Runs a whole transfer of `client`, from its first request, one answer per request.
fn transfer(h: &mut Harness<UncoupledStage>, client: &mut SdoClient, first: [u8; 8]) -> ClientStep {
    let mut request = first;
    loop {
        let answers = h.sdo(request);
        assert_eq!(answers.len(), 1, "one answer per request");
        match client.on_response(&answers[0], h.clock.now().as_secs_f64()) {
            ClientStep::Send(next) => request = next,
            done => return done,
        }
    }
}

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
        assert!(r.status().contains(AxisStatus::SENSOR_VALID));
        assert!(!r.status().contains(AxisStatus::OUTPUT_ENABLED));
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
fn heartbeat_comes_every_configured_period() {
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
        assert_eq!(b.state, NodeState::Operational);
    }
}

#[test]
fn sdo_writes_of_the_parameters_are_answered_and_reads_give_the_value_in_effect() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // Loop rate 5000 Hz = 0x1388 to 0x5000:00, then read back.
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0x88, 0x13, 0x00, 0x00]),
        vec![[0x60, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]]
    );
    assert_eq!(
        h.sdo([0x40, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x43, 0x00, 0x50, 0x00, 0x88, 0x13, 0x00, 0x00]]
    );
    // Command watchdog 2 ms = 2000 µs = 0x07D0 to 0x5001:00.
    assert_eq!(
        h.sdo([0x23, 0x01, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00]),
        vec![[0x60, 0x01, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]]
    );
    // Heartbeat 50 ms = 0x0032 to the UNSIGNED16 0x1017:00 (2 bytes: 0x2B), read back (0x4B).
    assert_eq!(
        h.sdo([0x2B, 0x17, 0x10, 0x00, 0x32, 0x00, 0x00, 0x00]),
        vec![[0x60, 0x17, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00]]
    );
    assert_eq!(
        h.sdo([0x40, 0x17, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x4B, 0x17, 0x10, 0x00, 0x32, 0x00, 0x00, 0x00]]
    );
    // Axis 1's voltage max (0x2802:02) 150 V = 150 000 000 µV = 0x08F0D180: beyond the
    // 120 V amplifier, abort 0x06040043; 120 V = 0x07270E00 stays in effect.
    assert_eq!(
        h.sdo([0x23, 0x02, 0x28, 0x02, 0x80, 0xD1, 0xF0, 0x08]),
        vec![[0x80, 0x02, 0x28, 0x02, 0x43, 0x00, 0x04, 0x06]]
    );
    assert_eq!(
        h.sdo([0x40, 0x02, 0x28, 0x02, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x43, 0x02, 0x28, 0x02, 0x00, 0x0E, 0x27, 0x07]]
    );
    // 30 V = 0x01C9C380 is taken and read back.
    assert_eq!(
        h.sdo([0x23, 0x02, 0x28, 0x02, 0x80, 0xC3, 0xC9, 0x01]),
        vec![[0x60, 0x02, 0x28, 0x02, 0x00, 0x00, 0x00, 0x00]]
    );
    assert_eq!(
        h.sdo([0x40, 0x02, 0x28, 0x02, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x43, 0x02, 0x28, 0x02, 0x80, 0xC3, 0xC9, 0x01]]
    );
    // Axis 4's rest voltage (0x4002:05): the node has 3 axes, no such object (0x06020000).
    assert_eq!(
        h.sdo([0x23, 0x02, 0x40, 0x05, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x80, 0x02, 0x40, 0x05, 0x00, 0x00, 0x02, 0x06]]
    );
    assert_eq!(h.node.stats().sdo_responses_sent, 10);
}

#[test]
fn sdo_refusals_carry_the_abort_code_of_each_limit_from_both_sides() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    let ok = |index: u16, sub: u8| {
        let [lo, hi] = index.to_le_bytes();
        vec![[0x60, lo, hi, sub, 0, 0, 0, 0]]
    };
    // The loop rate's range 1 ..= 100 000 Hz (0x000186A0): 0 and 100 001 are refused with
    // 0x06090032 / 0x06090031, 1 and 100 000 taken; 2000 Hz (0x07D0) again at the end.
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x80, 0x00, 0x50, 0x00, 0x32, 0x00, 0x09, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0x01, 0x00, 0x00, 0x00]),
        ok(0x5000, 0)
    );
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0xA0, 0x86, 0x01, 0x00]),
        ok(0x5000, 0)
    );
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0xA1, 0x86, 0x01, 0x00]),
        vec![[0x80, 0x00, 0x50, 0x00, 0x31, 0x00, 0x09, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00]),
        ok(0x5000, 0)
    );
    // Lengths: 2 bytes to the 4-byte 0x5000 (0x06070013), 4 to the 2-byte 0x1017 (0x06070012).
    assert_eq!(
        h.sdo([0x2B, 0x00, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00]),
        vec![[0x80, 0x00, 0x50, 0x00, 0x13, 0x00, 0x07, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x17, 0x10, 0x00, 0x64, 0x00, 0x00, 0x00]),
        vec![[0x80, 0x17, 0x10, 0x00, 0x12, 0x00, 0x07, 0x06]]
    );
    // The controller heartbeat watched for 500 ms (0x01F4) from node 0x10: not the
    // controller (0x7F), 0x06090030; from 0x7F taken.
    assert_eq!(
        h.sdo([0x23, 0x16, 0x10, 0x01, 0xF4, 0x01, 0x10, 0x00]),
        vec![[0x80, 0x16, 0x10, 0x01, 0x30, 0x00, 0x09, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x16, 0x10, 0x01, 0xF4, 0x01, 0x7F, 0x00]),
        ok(0x1016, 1)
    );
    // Axis 0's voltage min (0x2002:01) against the amplifier (−20 … 120 V, rest 25 V):
    // −20 V (0xFECED300) taken, −20.000001 V (0xFECED2FF) below the hardware; 25 V
    // (0x017D7840, the rest) taken, 25.000001 V (0x017D7841) above the rest.
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x01, 0xFF, 0xD2, 0xCE, 0xFE]),
        vec![[0x80, 0x02, 0x20, 0x01, 0x43, 0x00, 0x04, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x01, 0x00, 0xD3, 0xCE, 0xFE]),
        ok(0x2002, 1)
    );
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x01, 0x41, 0x78, 0x7D, 0x01]),
        vec![[0x80, 0x02, 0x20, 0x01, 0x43, 0x00, 0x04, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x01, 0x40, 0x78, 0x7D, 0x01]),
        ok(0x2002, 1)
    );
    // Axis 0's rest voltage (0x2002:05) now within [25, 120] V: 24.999999 V (0x017D783F)
    // refused, 120 V (0x07270E00) taken, 120.000001 V (0x07270E01) refused.
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x05, 0x3F, 0x78, 0x7D, 0x01]),
        vec![[0x80, 0x02, 0x20, 0x05, 0x43, 0x00, 0x04, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x05, 0x01, 0x0E, 0x27, 0x07]),
        vec![[0x80, 0x02, 0x20, 0x05, 0x43, 0x00, 0x04, 0x06]]
    );
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x05, 0x00, 0x0E, 0x27, 0x07]),
        ok(0x2002, 5)
    );
    assert_eq!(h.node.rest_voltages_v(), vec![120.0, V_REST, V_REST]);
}

#[test]
fn a_parameter_write_while_stopped_is_refused_with_0x08000022() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    let nmt = |h: &Harness<UncoupledStage>, command| {
        h.send(Message::Nmt(Nmt {
            command,
            target: Some(h.node_id),
        }));
    };
    nmt(&h, NmtCommand::Stop);
    h.poll();
    assert_eq!(h.node.state(), NodeState::Stopped);
    // 2000 → 1000 Hz (0x03E8) refused: "cannot be stored because of the present device state".
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0xE8, 0x03, 0x00, 0x00]),
        vec![[0x80, 0x00, 0x50, 0x00, 0x22, 0x00, 0x00, 0x08]]
    );
    assert_eq!(
        h.sdo([0x40, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x43, 0x00, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00]],
        "still 2000 Hz, and reads are served"
    );
    // Operational again: the same write is taken.
    nmt(&h, NmtCommand::Start);
    h.poll();
    assert_eq!(
        h.sdo([0x23, 0x00, 0x50, 0x00, 0xE8, 0x03, 0x00, 0x00]),
        vec![[0x60, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00]]
    );
}

#[test]
fn the_device_name_and_the_identity_are_read_from_the_dictionary() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // 0x1018:02 product code 0x4653_0192, expedited.
    assert_eq!(
        h.sdo([0x40, 0x18, 0x10, 0x02, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x43, 0x18, 0x10, 0x02, 0x92, 0x01, 0x53, 0x46]]
    );
    // 0x1008 "flexstage stage node", 20 bytes: a segmented upload with the size (0x41,
    // 0x14), then 7 + 7 + 6 bytes, toggling 0, 1, 0; the last with n = 1, c = 1 (0x03).
    assert_eq!(
        h.sdo([0x40, 0x08, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x41, 0x08, 0x10, 0x00, 0x14, 0x00, 0x00, 0x00]]
    );
    assert_eq!(
        h.sdo([0x60, 0, 0, 0, 0, 0, 0, 0]),
        vec![[0x00, b'f', b'l', b'e', b'x', b's', b't', b'a']]
    );
    assert_eq!(
        h.sdo([0x70, 0, 0, 0, 0, 0, 0, 0]),
        vec![[0x10, b'g', b'e', b' ', b's', b't', b'a', b'g']]
    );
    assert_eq!(
        h.sdo([0x60, 0, 0, 0, 0, 0, 0, 0]),
        vec![[0x03, b'e', b' ', b'n', b'o', b'd', b'e', 0x00]]
    );
    // The same with the SDO client.
    let mut client = SdoClient::new(1.0).expect("client");
    let first = client
        .start_read(ObjectAddress::new(0x1008, 0), 0.0)
        .expect("idle");
    assert_eq!(
        transfer(&mut h, &mut client, first),
        ClientStep::Read(b"flexstage stage node".to_vec())
    );
}

#[test]
fn a_segmented_write_to_the_dictionary_goes_to_the_store() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // Axis 2's m̂ (0x3010:01, REAL64): 8 bytes, so the client downloads in segments.
    let m_hat = ObjectAddress::new(0x3010, 1);
    let bytes = 6.25e-4f64.to_le_bytes();
    let mut client = SdoClient::new(1.0).expect("client");
    let first = client.start_write(m_hat, &bytes, 0.0).expect("idle");
    assert_eq!(first[0], 0x21, "segmented, size indicated");
    assert_eq!(transfer(&mut h, &mut client, first), ClientStep::Written);
    let first = client.start_read(m_hat, 0.0).expect("idle");
    assert_eq!(
        transfer(&mut h, &mut client, first),
        ClientStep::Read(bytes.to_vec())
    );
    // Initiate, 2 segments (7 + 1 bytes); initiate, 2 segments.
    assert_eq!(h.node.stats().sdo_responses_sent, 6);
}

#[test]
fn a_silent_segmented_transfer_is_aborted_after_the_sdo_timeout() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // The segmented upload of 0x1008 begins at t = 0 and no segment request follows.
    assert_eq!(
        h.sdo([0x40, 0x08, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00]),
        vec![[0x41, 0x08, 0x10, 0x00, 0x14, 0x00, 0x00, 0x00]]
    );
    let timeout = Duration::from_secs_f64(SDO_TIMEOUT_S);
    assert_eq!(timeout, Duration::from_secs(1));
    h.clock.set(timeout);
    assert_eq!(
        sdo_answers(&h.poll()),
        Vec::<[u8; 8]>::new(),
        "exactly 1 s: not late"
    );
    h.clock.set(timeout + Duration::from_micros(1));
    assert_eq!(
        sdo_answers(&h.poll()),
        vec![[0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05]],
        "abort 0x05040000, SDO protocol timed out"
    );
    // The transfer is over: a segment request now has none (0x05040001, object 0x0000:00).
    assert_eq!(
        h.sdo([0x60, 0, 0, 0, 0, 0, 0, 0]),
        vec![[0x80, 0x00, 0x00, 0x00, 0x01, 0x00, 0x04, 0x05]]
    );
    assert_eq!(h.node.stats().sdo_responses_sent, 3);
}

#[test]
fn a_disabled_axis_ramps_to_a_newly_written_rest_voltage() {
    let mut c = quiet_config();
    c.safe_stop_ramp_v_per_s = 2000.0;
    let mut h = Harness::uncoupled(c);
    h.poll();
    // Axis 0's rest voltage (0x2002:05) 30 V = 30 000 000 µV = 0x01C9C380.
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x05, 0x80, 0xC3, 0xC9, 0x01]),
        vec![[0x60, 0x02, 0x20, 0x05, 0x00, 0x00, 0x00, 0x00]]
    );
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
    assert!(r[0].status().contains(AxisStatus::VOLTAGE_LIMIT));
    assert!(r[1].status().contains(AxisStatus::VOLTAGE_LIMIT));
    assert!(!r[2].status().contains(AxisStatus::VOLTAGE_LIMIT));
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
    // Disable voltage (0x0000) of axis 0, Quick stop (0x0002) of axis 1, by SDO.
    for (axis, cw) in [(0, 0x0000), (1, 0x0002)] {
        h.send(Message::SdoRequest(can_driver::protocol::SdoFrame {
            node: h.node_id,
            data: controlword_request(axis, cw),
        }));
    }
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
    assert!(r[1].status().contains(AxisStatus::SAFE_STOP));
    assert!(!r[0].status().contains(AxisStatus::OUTPUT_ENABLED));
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
        Frame::new(id(0x77F), &[0x08]).expect("frame"), // controller heartbeat, state reserved
        Frame::new(id(0x601), &[0x40, 0x00, 0x10, 0, 0, 0, 0]).expect("frame"), // SDO of 7 bytes
        Frame::new(id(0x000), &[0x03, 0]).expect("frame"), // unknown NMT command
    ];
    for f in &bad {
        h.ctl.send(f).expect("send");
    }
    let out = h.poll();
    assert!(out.is_empty(), "no answer to malformed frames: {out:?}");
    assert_eq!(h.node.stats().malformed_frames, bad.len() as u64);
    // A SYNC of 2 bytes is no SYNC either (0x1019 = 0 asks for none): EMCY 0x8240 (unexpected
    // SYNC data length) of the whole node, data the length.
    h.ctl
        .send(&Frame::new(id(0x080), &[1, 2]).expect("frame"))
        .expect("send");
    let out = h.poll();
    let [
        Seen {
            message: Message::Emergency(e),
            ..
        },
    ] = out.as_slice()
    else {
        panic!("one EMCY for the SYNC of 2 bytes: {out:?}");
    };
    assert_eq!((e.code.0, e.axis, e.data), (0x8240, None, 2));
    assert_eq!(h.node.stats().syncs, 0, "a SYNC of 2 bytes is not a SYNC");
    assert_eq!(h.node.stats().sync_errors, 1);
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
        controlword: can_driver::protocol::AxisCommand::ENABLE_OPERATION,
    }));
    h.cycle(None);
    h.cycle(None);
    assert_eq!(h.node.output_voltages_v(), vec![V_REST; 3]);
    // Operational but no axis enabled: a command for axis 0 is counted as ignored.
    let mut h = Harness::uncoupled(quiet_config());
    h.clock.set(h.now());
    h.poll();
    h.send(Message::Nmt(Nmt {
        command: NmtCommand::Start,
        target: Some(h.node_id),
    }));
    h.poll();
    h.command(0, 80.0);
    h.cycle(None);
    let s = h.node.stats();
    assert_eq!((s.commands_ignored, s.commands_received), (1, 0));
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
        h.send(Message::Sync(can_driver::protocol::Sync::PLAIN));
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
    // The packed stream's own sequence: 30 then 33 misses 31 and 32; the per-axis streams
    // had no gap.
    assert_eq!(h.node.stats().command_seq_missed, 0);
    packed(&h, 30, 35.0);
    packed(&h, 33, 35.0);
    h.poll();
    assert_eq!(h.node.stats().command_seq_missed, 2);
}

/// A safe-stop ramp written by SDO (`0x2002:04`, 0.01 V/s) is the one in effect: it reads
/// back, and a quick stop from 30 V above the rest voltage falls at it (20 V/s: 0.1 V in 5 ms;
/// the default 1000 V/s would be 5 V).
#[test]
fn a_safe_stop_ramp_written_by_sdo_is_the_one_a_quick_stop_takes() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    assert_eq!(
        h.sdo([0x23, 0x02, 0x20, 0x04, 0xD0, 0x07, 0, 0]),
        [[0x60, 0x02, 0x20, 0x04, 0, 0, 0, 0]]
    );
    assert_eq!(
        h.sdo([0x40, 0x02, 0x20, 0x04, 0, 0, 0, 0]),
        [[0x43, 0x02, 0x20, 0x04, 0xD0, 0x07, 0, 0]]
    );
    h.cycle(Some([V_REST + 30.0, V_REST, V_REST]));
    h.cycle(None);
    assert_eq!(h.node.output_voltages_v()[0], V_REST + 30.0);
    assert_eq!(h.sdo(controlword_request(0, 0x0002)).len(), 1);
    for _ in 0..10 {
        h.cycle(None);
    }
    let v = h.node.output_voltages_v()[0];
    assert!(
        (v - (V_REST + 29.9)).abs() < 0.02,
        "{v} V after 5 ms at 20 V/s"
    );
}

#[test]
fn pdo_parameters_are_written_only_when_not_operational() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    // RPDO 1's transmission type (0x1400:02, UNSIGNED8: one byte, command 0x2F) = 1.
    let write = [0x2F, 0x00, 0x14, 0x02, 0x01, 0x00, 0x00, 0x00];
    let refused = vec![[0x80, 0x00, 0x14, 0x02, 0x22, 0x00, 0x00, 0x08]];
    assert_eq!(
        h.sdo(write),
        vec![[0x60, 0x00, 0x14, 0x02, 0x00, 0x00, 0x00, 0x00]],
        "pre-operational"
    );
    h.start_and_enable();
    assert_eq!(h.sdo(write), refused, "operational");
    // One command, then silence: the watchdog (10 periods) faults the axes, and the default
    // error behaviour (0x1029:01 = 0) puts the node in pre-operational, where a master may
    // write the PDO parameters again.
    h.cycle(Some([V_REST; 3]));
    for _ in 0..20 {
        h.cycle(None);
    }
    assert_eq!(h.node.state(), NodeState::PreOperational);
    assert_eq!(
        h.sdo(write),
        vec![[0x60, 0x00, 0x14, 0x02, 0x00, 0x00, 0x00, 0x00]],
        "pre-operational after the communication error"
    );
}

/// A third-party master's SYNC (CiA 301 §7.2.5: no data, or a 1-byte counter once the
/// synchronous counter overflow value `0x1019` is 2–240) samples and answers as flexstage's
/// own does: one reading per axis, the RPDOs before it applied. `0x1019` = 240 is written in
/// pre-operational after the cycle period `0x1006` = 0 (`23 06 10 00 …`, `2F 19 10 00 F0 …`).
#[test]
fn a_cia_301_sync_with_its_counter_is_a_sync_once_0x1019_asks_for_it() {
    let mut h = Harness::uncoupled(quiet_config());
    h.poll();
    assert_eq!(
        h.sdo([0x23, 0x06, 0x10, 0x00, 0, 0, 0, 0]),
        [[0x60, 0x06, 0x10, 0x00, 0, 0, 0, 0]]
    );
    assert_eq!(
        h.sdo([0x2F, 0x19, 0x10, 0x00, 240, 0, 0, 0]),
        [[0x60, 0x19, 0x10, 0x00, 0, 0, 0, 0]]
    );
    h.start_and_enable();
    for (k, counter) in [1, 2, 240].into_iter().enumerate() {
        h.command(0, 30.0 + k as f64);
        h.poll();
        h.clock.set(h.now());
        h.send(Message::Sync(can_driver::protocol::Sync {
            counter: Some(counter),
        }));
        let r = readings(&h.poll());
        assert_eq!(r.len(), 3, "{counter}");
        assert_eq!(h.node.output_voltages_v()[0], 30.0 + k as f64, "{counter}");
        h.cycle += 1;
    }
    assert_eq!(h.node.stats().sync_errors, 0);
}

#[test]
fn foreign_frames_and_bus_errors_are_counted_apart_from_malformed_ones() {
    let mut h = Harness::uncoupled(quiet_config());
    h.start_and_enable();
    let id = |raw| CanId::standard(raw).expect("id");
    // Frames the node's filters pass (low 7 bits 1 or 65) that are not for it: an id of no
    // protocol message (0x781), NMT start of node 2, the heartbeat of node 65 (0x741). A
    // frame on one of its own transmit ids is an ID collision (`node_collisions.rs`).
    for f in [
        Frame::new(id(0x781), &[1]).expect("frame"),
        Frame::new(id(0x000), &[0x01, 2]).expect("frame"),
        Frame::new(id(0x741), &[0x05]).expect("frame"),
    ] {
        h.ctl.send(&f).expect("send");
    }
    h.bus.inject_bus_error(can_driver::BusError::bus_off());
    h.bus.inject_bus_error(can_driver::BusError::rx_overflow());
    // A remote frame on the node's heartbeat id (CiA 301 node guarding, which the node does
    // not do) is foreign too.
    h.bus.inject_remote(id(0x701), 1);
    let out = h.poll();
    assert!(out.is_empty(), "{out:?}");
    let s = h.node.stats();
    assert_eq!(
        (
            s.foreign_frames,
            s.bus_errors,
            s.malformed_frames,
            s.id_collisions
        ),
        (4, 2, 0, 0)
    );
}
