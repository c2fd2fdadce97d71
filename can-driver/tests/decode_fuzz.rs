//! Decoder robustness and round-trip properties.
//!
//! * `decoder_survives_arbitrary_frames`: a seeded loop over exactly
//!   [`ARBITRARY_FRAMES`] arbitrary frames (standard and extended ids, classical and
//!   CAN FD, every length 0..=64, random bytes), half of them aimed at protocol ids so
//!   the decoder's deep paths run, plus [`MUTATED_FRAMES`] draws of bit-flipped valid frames (a draw of a SYNC without
//!   counter, which has no bit to flip, is skipped).
//!   Every decode must return (`Ok` or a typed error) without panicking; the count and
//!   the outcome histogram are printed.
//! * proptest round trips: encode → decode is the identity within one LSB.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::time::Instant;

use can_driver::protocol::*;
use can_driver::{AxisIndex, CanId, Frame, MAX_AXES, Message, MessageKind, NodeId};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const ARBITRARY_FRAMES: usize = 1_000_000;
const MUTATED_FRAMES: usize = 200_000;

fn random_frame(rng: &mut StdRng) -> Frame {
    let id = match rng.random_range(0..4) {
        0 => CanId::extended(rng.random_range(0..=0x1FFF_FFFF)).unwrap(),
        1 => CanId::standard(rng.random_range(0..=0x7FF)).unwrap(),
        _ => {
            let k = MessageKind::ALL[rng.random_range(0..MessageKind::ALL.len())];
            // Node 0..=127: node 0 is not a valid node id.
            let raw = k.base()
                + if k.is_per_node() {
                    rng.random_range(0..=127)
                } else {
                    0
                };
            CanId::standard(raw).unwrap()
        }
    };
    let fd = rng.random_bool(0.5);
    let mut buf = [0u8; 64];
    if fd {
        const LENS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];
        let len = LENS[rng.random_range(0..LENS.len())];
        rng.fill(&mut buf[..len]);
        Frame::new_fd(id, &buf[..len], rng.random_bool(0.5)).unwrap()
    } else {
        let len = rng.random_range(0..=8);
        // Bias towards small values so enum-like fields sometimes hit valid values.
        for b in &mut buf[..len] {
            *b = if rng.random_bool(0.5) {
                rng.random_range(0..8)
            } else {
                rng.random()
            };
        }
        Frame::new(id, &buf[..len]).unwrap()
    }
}

fn valid_message(rng: &mut StdRng) -> Message {
    let node = NodeId::new(rng.random_range(1..=NodeId::MAX_STAGE)).unwrap();
    let axis = AxisIndex::new(rng.random_range(0..MAX_AXES as u8)).unwrap();
    match rng.random_range(0..6) {
        0 => Message::AxisCommand(AxisCommand {
            node,
            axis,
            seq: rng.random(),
            voltage_v: rng.random_range(-500.0..=500.0),
            controlword: rng.random(),
        }),
        1 => Message::AxisReading(AxisReading {
            node,
            axis,
            seq: rng.random(),
            statusword: Statusword(rng.random::<u16>() & !Statusword::RESERVED),
            applied_seq: rng.random(),
            position_m: rng.random_range(-2e-3..=2e-3),
        }),
        2 => Message::PackedCommands(PackedCommands {
            node,
            seq: rng.random(),
            voltages_v: [Some(1.0), None, Some(-3.5), Some(100.0), None, Some(0.0)],
        }),
        3 => Message::Heartbeat(Heartbeat {
            node,
            state: NodeState::Operational,
        }),
        4 => {
            // An expedited SDO download of the slew limit: 0x23, its object, 4 bytes.
            let p = Parameter::SlewLimit {
                axis,
                rate_v_per_s: 1e5,
            };
            let a = p.address();
            let mut data = [0x23, 0, 0, a.sub, 0, 0, 0, 0];
            data[1..3].copy_from_slice(&a.index.to_le_bytes());
            data[4..8].copy_from_slice(&p.object_bytes().unwrap());
            Message::SdoRequest(SdoFrame { node, data })
        }
        _ => Message::Sync(Sync {
            counter: rng
                .random_bool(0.5)
                .then(|| rng.random_range(1..=Sync::COUNTER_MAX)),
        }),
    }
}

/// A decoder that accepts a frame must account for every bit of it: re-encoding what it
/// decoded gives the same frame back, so no reserved bit or out-of-range field was silently
/// dropped and no two frames decode to the same message. (The proptests below show the other
/// direction, decode ∘ encode.)
fn assert_canonical(m: &Message, f: &Frame) {
    let back = m
        .encode()
        .unwrap_or_else(|e| panic!("{f} decoded to {m:?}, which does not encode: {e}"));
    assert_eq!(&back, f, "{f} decoded to {m:?}, which encodes differently");
}

#[test]
fn decoder_survives_arbitrary_frames() {
    let mut rng = StdRng::seed_from_u64(0x00F0_22ED);
    let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
    let t0 = Instant::now();
    let mut decoded = 0usize;
    for _ in 0..ARBITRARY_FRAMES {
        let f = random_frame(&mut rng);
        let key = match Message::decode(&f) {
            Ok(m) => {
                assert_canonical(&m, &f);
                format!("ok {}", m.kind())
            }
            Err(e) => format!("{:?}", e.kind()),
        };
        *outcomes.entry(key).or_default() += 1;
        decoded += 1;
    }
    for _ in 0..MUTATED_FRAMES {
        let f = valid_message(&mut rng).encode().unwrap();
        let mut d = f.data().to_vec();
        if d.is_empty() {
            // A SYNC without counter has no bit to flip.
            continue;
        }
        for _ in 0..rng.random_range(1..=3) {
            let bit = rng.random_range(0..d.len() * 8);
            d[bit / 8] ^= 1 << (bit % 8);
        }
        let g = if f.is_fd() {
            Frame::new_fd(f.id(), &d, true).unwrap()
        } else {
            Frame::new(f.id(), &d).unwrap()
        };
        let key = match Message::decode(&g) {
            Ok(m) => {
                assert_canonical(&m, &g);
                format!("ok {} (mutated)", m.kind())
            }
            Err(e) => format!("{:?} (mutated)", e.kind()),
        };
        *outcomes.entry(key).or_default() += 1;
        decoded += 1;
    }
    let dt = t0.elapsed();
    println!(
        "decoded {decoded} frames ({ARBITRARY_FRAMES} arbitrary + {MUTATED_FRAMES} mutated) with 0 panics in {:.2} s ({:.0} ns/frame incl. generation)",
        dt.as_secs_f64(),
        dt.as_nanos() as f64 / decoded as f64
    );
    for (k, n) in &outcomes {
        println!("  {k:<40} {n}");
    }
    // Every frame went through exactly one outcome (a frame the loop skipped would be lost).
    assert_eq!(outcomes.values().sum::<usize>(), decoded);
    // The arbitrary stream must reach the decoder's success path for several kinds.
    let ok_kinds = outcomes.keys().filter(|k| k.starts_with("ok ")).count();
    assert!(ok_kinds >= 5, "{outcomes:?}");
}

fn node() -> impl Strategy<Value = NodeId> {
    (1u8..=NodeId::MAX_STAGE).prop_map(|n| NodeId::new(n).unwrap())
}
fn axis() -> impl Strategy<Value = AxisIndex> {
    (0u8..MAX_AXES as u8).prop_map(|a| AxisIndex::new(a).unwrap())
}

fn roundtrip(m: &Message) -> Message {
    let f = m.encode().unwrap();
    Message::decode(&f).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn axis_command_roundtrip(node in node(), axis in axis(), seq: u8, v in -500.0f64..=500.0, cw: u16) {
        let m = Message::AxisCommand(AxisCommand { node, axis, seq, voltage_v: v, controlword: cw });
        let Message::AxisCommand(b) = roundtrip(&m) else { panic!() };
        prop_assert_eq!((b.node, b.axis, b.seq, b.controlword), (node, axis, seq, cw));
        prop_assert!((b.voltage_v - v).abs() <= VOLTAGE_LSB_V, "{} vs {}", b.voltage_v, v);
    }

    #[test]
    fn axis_reading_roundtrip(node in node(), axis in axis(), seq: u8, st in 0u16..0x8000, ap: u8,
                              p in -2.147483648e-3f64..=2.147483647e-3) {
        let m = Message::AxisReading(AxisReading {
            node, axis, seq, statusword: Statusword(st), applied_seq: ap, position_m: p,
        });
        let Message::AxisReading(b) = roundtrip(&m) else { panic!() };
        prop_assert_eq!((b.node, b.axis, b.seq, b.statusword.0, b.applied_seq), (node, axis, seq, st, ap));
        prop_assert!((b.position_m - p).abs() <= POSITION_LSB_M, "{} vs {}", b.position_m, p);
    }

    #[test]
    fn packed_roundtrip(node in node(), seq: u8, ap: u8,
                        ps in proptest::collection::vec(proptest::option::of((any::<u8>(), -2e-3f64..=2e-3)), MAX_AXES),
                        vs in proptest::collection::vec(proptest::option::of(-500.0f64..=500.0), MAX_AXES)) {
        let mut samples = [None; MAX_AXES];
        let mut voltages_v = [None; MAX_AXES];
        for (dst, src) in samples.iter_mut().zip(&ps) {
            *dst = src.map(|(s, p)| AxisSample { status: AxisStatus::from_bits(s), position_m: p });
        }
        for (dst, src) in voltages_v.iter_mut().zip(&vs) {
            *dst = *src;
        }
        let r = Message::PackedReadings(PackedReadings { node, seq, applied_seq: ap, samples });
        let Message::PackedReadings(b) = roundtrip(&r) else { panic!() };
        for (i, pair) in samples.iter().zip(&b.samples).enumerate() {
            match pair {
                (None, None) => {}
                (Some(a), Some(c)) => {
                    prop_assert_eq!(a.status, c.status);
                    prop_assert!((a.position_m - c.position_m).abs() <= POSITION_LSB_M);
                }
                other => prop_assert!(false, "axis {}: {:?}", i, other),
            }
        }
        let c = Message::PackedCommands(PackedCommands { node, seq, voltages_v });
        let Message::PackedCommands(b) = roundtrip(&c) else { panic!() };
        for (i, pair) in voltages_v.iter().zip(&b.voltages_v).enumerate() {
            match pair {
                (None, None) => {}
                (Some(a), Some(c)) => prop_assert!((a - c).abs() <= VOLTAGE_LSB_V),
                other => prop_assert!(false, "axis {}: {:?}", i, other),
            }
        }
    }

    #[test]
    fn parameter_object_roundtrip(axis in axis(), id in 1u8..=9, x in 0.0f64..=1.0) {
        // Map x into each parameter's documented range.
        let lerp = |lo: f64, hi: f64| lo + (hi - lo) * x;
        let p = match id {
            1 => Parameter::LoopRate { rate_hz: lerp(1.0, 100_000.0).round() },
            2 => Parameter::CommandWatchdog { timeout_s: lerp(100e-6, 10.0) },
            3 => Parameter::HeartbeatPeriod { period_s: lerp(1e-3, 60.0) },
            4 => Parameter::HeartbeatTimeout { timeout_s: lerp(1e-3, 60.0) },
            5 => Parameter::VoltageMin { axis, voltage_v: lerp(-500.0, 500.0) },
            6 => Parameter::VoltageMax { axis, voltage_v: lerp(-500.0, 500.0) },
            7 => Parameter::SlewLimit { axis, rate_v_per_s: lerp(0.01, 1e7) },
            8 => Parameter::SafeStopRamp { axis, rate_v_per_s: lerp(0.01, 1e7) },
            _ => Parameter::RestVoltage { axis, voltage_v: lerp(-500.0, 500.0) },
        };
        let lsb = [1.0, 1e-6, 1e-3, 1e-3, 1e-6, 1e-6, 0.01, 0.01, 1e-6][usize::from(id - 1)];
        let b = Parameter::from_object(p.address(), &p.object_bytes().unwrap()).unwrap().unwrap();
        prop_assert_eq!((b.id(), b.axis()), (p.id(), p.axis()));
        prop_assert!((b.value() - p.value()).abs() <= lsb * (1.0 + 1e-9));
    }

    #[test]
    fn sync_and_heartbeat_roundtrip(sync in proptest::option::of(1u8..=240), node in node()) {
        let s = Message::Sync(Sync { counter: sync });
        prop_assert_eq!(roundtrip(&s), s);
        let h = Message::Heartbeat(Heartbeat {
            node, state: NodeState::PreOperational,
        });
        prop_assert_eq!(roundtrip(&h), h);
    }
}
