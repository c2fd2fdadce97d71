//! SDO decoder and state-machine robustness, seeded and reproducible.
//!
//! * `server_survives_arbitrary_requests`: exactly [`SERVER_FRAMES`] frames into one
//!   [`SdoServer`]: arbitrary frames (lengths 0..=8, byte 0 arbitrary, bytes 1–3 often an
//!   object of the dictionary so that the deep paths run), bit-flipped and re-lengthed
//!   copies of valid requests, and the frames of valid transfers a [`SdoClient`] runs in
//!   between (with jumps of the clock past the SDO timeout). No panic; the server's answers
//!   are counted from what it returned, and must add up to the frames sent: every frame gets
//!   an answer except a client abort, which gets none. Every frame that does not decode gets
//!   abort `0x05040001`, and the abort codes seen are exactly the server's own
//!   ([`SdoServer::OWN_ABORT_CODES`]) and those of the test's dictionary.
//! * `client_survives_arbitrary_responses`: exactly [`CLIENT_FRAMES`] arbitrary and mutated
//!   response frames into clients in every step of reads and writes; no panic, every step
//!   counted, and the client's abort frames carry exactly the codes its docs list.
//!
//! Both counts are 10⁶ in every profile: about 1 s and 5 s in can-driver's debug profile on
//! a 2-core machine (each test prints its time).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod sdo_common;

use std::collections::BTreeSet;
use std::time::Instant;

use can_driver::sdo::{
    AbortCode, ClientStep, ObjectAddress, SdoClient, SdoRequest, SdoResponse, SdoServer,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use sdo_common::*;

const SERVER_FRAMES: usize = 1_000_000;
const CLIENT_FRAMES: usize = 1_000_000;
const TIMEOUT_S: f64 = 0.5;

const OBJECTS: [ObjectAddress; 6] = [
    HEARTBEAT_TIME,
    DEVICE_NAME,
    DOMAIN,
    WORD,
    WRITE_ONLY,
    MISSING,
];

/// An arbitrary frame of 0..=8 bytes, half of them 8 bytes long.
fn random_frame(rng: &mut StdRng) -> Vec<u8> {
    let len = if rng.random_bool(0.5) {
        8
    } else {
        rng.random_range(0..=8)
    };
    let mut frame: Vec<u8> = (0..len).map(|_| rng.random()).collect();
    if len >= 4 && rng.random_bool(0.5) {
        let addr = OBJECTS[rng.random_range(0..OBJECTS.len())];
        frame[1..3].copy_from_slice(&addr.index.to_le_bytes());
        frame[3] = addr.sub;
    }
    if len == 8 && rng.random_bool(0.5) {
        // A small size or value, so that sizes near the objects' lengths come up.
        frame[4..8].copy_from_slice(&rng.random_range(0u32..80).to_le_bytes());
    }
    frame
}

/// `valid` with one to three bits flipped, or cut or lengthened by a few bytes.
fn mutate(rng: &mut StdRng, valid: &[u8; 8]) -> Vec<u8> {
    let mut frame = valid.to_vec();
    if rng.random_bool(0.25) {
        frame.resize(rng.random_range(0..=8), 0);
        return frame;
    }
    for _ in 0..rng.random_range(1..=3) {
        let bit = rng.random_range(0..64);
        frame[bit / 8] ^= 1 << (bit % 8);
    }
    frame
}

/// Whether `frame` is a client abort, from its bytes: 8 bytes, ccs = 4 (CiA 301 §7.2.4.3).
fn is_client_abort(frame: &[u8]) -> bool {
    frame.len() == 8 && frame[0] >> 5 == 4
}

/// What the server returned, counted.
#[derive(Debug, Default)]
struct Tally {
    sent: usize,
    answered: usize,
    aborted: usize,
    silent: usize,
    client_aborts_sent: usize,
    undecodable: usize,
    undecodable_aborted: usize,
    codes: BTreeSet<AbortCode>,
}

impl Tally {
    /// Sends `frame` and counts the answer; returns it.
    fn send(
        &mut self,
        server: &mut SdoServer,
        od: &mut Dictionary,
        frame: &[u8],
        now_s: f64,
    ) -> Option<[u8; 8]> {
        self.sent += 1;
        self.client_aborts_sent += usize::from(is_client_abort(frame));
        let undecodable = SdoRequest::decode(frame).is_err();
        self.undecodable += usize::from(undecodable);
        let answer = server.on_request(frame, now_s, od);
        match answer.map(|a| SdoResponse::decode(&a)) {
            None => self.silent += 1,
            Some(Ok(SdoResponse::Abort { code, .. })) => {
                self.aborted += 1;
                self.codes.insert(code);
                if undecodable && code == AbortCode::INVALID_COMMAND {
                    self.undecodable_aborted += 1;
                }
            }
            Some(Ok(_)) => self.answered += 1,
            Some(Err(e)) => panic!("the server sent a frame it cannot read: {e}"),
        }
        answer
    }
}

/// A client running valid transfers against the server, one frame at a time.
struct Driver {
    client: SdoClient,
    /// The request the client wants sent next.
    next: Option<[u8; 8]>,
    completed: usize,
    valid_frames: Vec<[u8; 8]>,
}

impl Driver {
    fn start(&mut self, rng: &mut StdRng, now_s: f64) {
        let addr = [DOMAIN, DEVICE_NAME, WORD][rng.random_range(0..3)];
        let frame = if rng.random_bool(0.5) {
            self.client.start_read(addr, now_s)
        } else {
            let data: Vec<u8> = (0..rng.random_range(0..30)).map(|_| rng.random()).collect();
            self.client.start_write(addr, &data, now_s)
        };
        self.next = Some(frame.unwrap());
    }

    /// Sends the client's next frame and gives it the server's answer.
    fn step(
        &mut self,
        rng: &mut StdRng,
        tally: &mut Tally,
        server: &mut SdoServer,
        od: &mut Dictionary,
        now_s: f64,
    ) {
        if self.client.transfer().is_none() {
            self.start(rng, now_s);
        }
        let Some(frame) = self.next.take() else {
            return;
        };
        if self.valid_frames.len() < 4096 {
            self.valid_frames.push(frame);
        }
        let Some(answer) = tally.send(server, od, &frame, now_s) else {
            return;
        };
        match self.client.on_response(&answer, now_s) {
            ClientStep::Send(next) => self.next = Some(next),
            ClientStep::Read(_) | ClientStep::Written => self.completed += 1,
            ClientStep::Failed {
                send: Some(abort), ..
            } => {
                tally.send(server, od, &abort, now_s);
            }
            ClientStep::Failed { send: None, .. } | ClientStep::Ignored => {}
        }
    }
}

#[test]
fn server_survives_arbitrary_requests() {
    let start = Instant::now();
    let mut rng = StdRng::seed_from_u64(0x05D0_5E4E);
    let mut server = SdoServer::new(TIMEOUT_S).unwrap().with_max_download(64);
    let mut od = dictionary();
    let mut tally = Tally::default();
    let mut driver = Driver {
        client: SdoClient::new(TIMEOUT_S).unwrap(),
        next: None,
        completed: 0,
        valid_frames: Vec::new(),
    };
    let mut now_s = 0.0;
    let mut timeouts = 0;
    while tally.sent < SERVER_FRAMES {
        now_s += 1e-3;
        match rng.random_range(0..100) {
            0 => {
                // Past the timeout: the server's transfer, if any, is aborted by poll.
                now_s += 1.0;
                if let Some(abort) = server.poll(now_s) {
                    assert_eq!(
                        SdoResponse::decode(&abort).map(|r| matches!(
                            r,
                            SdoResponse::Abort {
                                code: AbortCode::TIMED_OUT,
                                ..
                            }
                        )),
                        Ok(true)
                    );
                    timeouts += 1;
                    tally.codes.insert(AbortCode::TIMED_OUT);
                }
            }
            1..=40 => driver.step(&mut rng, &mut tally, &mut server, &mut od, now_s),
            41..=60 if !driver.valid_frames.is_empty() => {
                let valid = driver.valid_frames[rng.random_range(0..driver.valid_frames.len())];
                let frame = mutate(&mut rng, &valid);
                tally.send(&mut server, &mut od, &frame, now_s);
            }
            _ => {
                let frame = random_frame(&mut rng);
                tally.send(&mut server, &mut od, &frame, now_s);
            }
        }
    }
    let elapsed = start.elapsed();
    println!(
        "{tally:?}\ncompleted valid transfers: {}, poll timeouts: {timeouts}, {elapsed:?}",
        driver.completed
    );
    assert_eq!(tally.sent, SERVER_FRAMES);
    assert_eq!(tally.answered + tally.aborted + tally.silent, tally.sent);
    assert_eq!(tally.silent, tally.client_aborts_sent);
    assert_eq!(tally.undecodable_aborted, tally.undecodable);
    let mut expected: BTreeSet<AbortCode> = SdoServer::OWN_ABORT_CODES.into_iter().collect();
    expected.extend(DICTIONARY_CODES);
    assert_eq!(tally.codes, expected);
}

/// A client part-way through a transfer: `steps` valid responses into a read or a write of
/// `len` bytes of DOMAIN.
fn client_in_some_step(rng: &mut StdRng, valid: &mut Vec<[u8; 8]>) -> SdoClient {
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    let mut server = SdoServer::new(TIMEOUT_S).unwrap();
    let mut od = dictionary();
    let len = rng.random_range(0..30);
    let data: Vec<u8> = (0..len).map(|_| rng.random()).collect();
    let mut frame = if rng.random_bool(0.5) {
        od.entries.get_mut(&DOMAIN).unwrap().value = data;
        client.start_read(DOMAIN, 0.0).unwrap()
    } else {
        client.start_write(DOMAIN, &data, 0.0).unwrap()
    };
    for _ in 0..rng.random_range(0..4) {
        let answer = server.on_request(&frame, 0.0, &mut od).unwrap();
        if valid.len() < 4096 {
            valid.push(answer);
        }
        match client.on_response(&answer, 0.0) {
            ClientStep::Send(next) => frame = next,
            _ => break,
        }
    }
    client
}

#[test]
fn client_survives_arbitrary_responses() {
    let start = Instant::now();
    let mut rng = StdRng::seed_from_u64(0x00C1_1E57);
    let client_codes: BTreeSet<AbortCode> = [
        AbortCode::TOGGLE_BIT_NOT_ALTERNATED,
        AbortCode::TIMED_OUT,
        AbortCode::INVALID_COMMAND,
        AbortCode::OUT_OF_MEMORY,
        AbortCode::PARAMETER_INCOMPATIBLE,
        AbortCode::LENGTH_MISMATCH,
    ]
    .into();
    let mut valid = vec![[0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0]];
    let (mut sends, mut ends, mut refused, mut server_aborts, mut ignored) = (0, 0, 0, 0, 0);
    let mut seen = BTreeSet::new();
    for i in 0..CLIENT_FRAMES {
        let mut client = client_in_some_step(&mut rng, &mut valid);
        let frame = if i % 2 == 0 {
            random_frame(&mut rng)
        } else {
            let pick = valid[rng.random_range(0..valid.len())];
            mutate(&mut rng, &pick)
        };
        let _ = SdoResponse::decode(&frame);
        // One in ten arrives after the timeout.
        let now_s = if i % 10 == 9 { 1.0 } else { 0.1 };
        match client.on_response(&frame, now_s) {
            ClientStep::Send(_) => sends += 1,
            ClientStep::Read(_) | ClientStep::Written => ends += 1,
            ClientStep::Failed {
                send: Some(abort), ..
            } => {
                refused += 1;
                let Ok(SdoRequest::Abort { code, .. }) = SdoRequest::decode(&abort) else {
                    panic!("not an abort: {abort:02X?}")
                };
                seen.insert(code);
            }
            ClientStep::Failed { send: None, .. } => server_aborts += 1,
            ClientStep::Ignored => ignored += 1,
        }
    }
    println!(
        "sends {sends}, ends {ends}, refused {refused}, server aborts {server_aborts}, ignored {ignored}, codes {seen:?}, {:?}",
        start.elapsed()
    );
    assert_eq!(
        sends + ends + refused + server_aborts + ignored,
        CLIENT_FRAMES
    );
    assert_eq!(seen, client_codes);
}
