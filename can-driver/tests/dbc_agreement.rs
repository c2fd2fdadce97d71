//! Keeps `flexstage.dbc` (the published spec) and the Rust codec in agreement.
//!
//! The test packs and unpacks signals *generically* from the parsed DBC (start bit,
//! length, byte order, signedness, factor, offset, multiplexing) and compares:
//!
//! * Rust → DBC: random Rust messages are encoded by the crate and every DBC signal is
//!   read back from the bytes; the values must equal the message's fields (in SI units,
//!   converted from the DBC unit) within one LSB, and bytes no signal covers must be 0.
//! * DBC → Rust: random raw values inside each signal's DBC range (and value table) are
//!   packed by the DBC description; the crate must decode the frame and give the same
//!   values. A raw value one step beyond the DBC range must be refused.
//! * The set of ids (and names) is the same on both sides.
//!
//! The only protocol knowledge here is the mapping from DBC signal names to Rust
//! fields, and two cross-signal validity rules that the DBC states in its comments. SDO
//! frames are carried whole by `Message` and decoded by `can_driver::sdo`: their fields are
//! read through that decoder, and a frame the DBC calls invalid must be refused by it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};

use can_dbc::{ByteOrder, Dbc, MessageId, MultiplexIndicator, NumericValue, Signal, ValueType};
use can_driver::protocol::*;
use can_driver::sdo;
use can_driver::{AxisIndex, CanId, Frame, MAX_AXES, Message, MessageKind, NodeId};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const DBC_TEXT: &str = include_str!("../flexstage.dbc");
const ROUNDS: usize = 2_000;

fn dbc() -> Dbc {
    Dbc::try_from(DBC_TEXT).expect("flexstage.dbc parses with can-dbc")
}

// ---------------------------------------------------------------- generic DBC codec

/// Absolute bit positions of a signal, least significant bit first.
fn bit_positions(s: &Signal) -> Vec<usize> {
    let len = s.size as usize;
    let start = s.start_bit as usize;
    match s.byte_order {
        ByteOrder::LittleEndian => (start..start + len).collect(),
        ByteOrder::BigEndian => {
            // Start bit is the MSB in the DBC "sawtooth" numbering.
            let mut msb_first = Vec::with_capacity(len);
            let mut pos = start;
            for _ in 0..len {
                msb_first.push(pos);
                pos = if pos.is_multiple_of(8) {
                    pos + 15
                } else {
                    pos - 1
                };
            }
            msb_first.reverse();
            msb_first
        }
    }
}

fn extract_raw(data: &[u8], s: &Signal) -> i64 {
    let mut v: u64 = 0;
    for (k, pos) in bit_positions(s).into_iter().enumerate() {
        let bit = (data[pos / 8] >> (pos % 8)) & 1;
        v |= u64::from(bit) << k;
    }
    match s.value_type {
        ValueType::Unsigned => v as i64,
        ValueType::Signed => {
            let shift = 64 - s.size;
            ((v << shift) as i64) >> shift
        }
    }
}

fn insert_raw(data: &mut [u8], s: &Signal, raw: i64) {
    let v = raw as u64;
    for (k, pos) in bit_positions(s).into_iter().enumerate() {
        let bit = ((v >> k) & 1) as u8;
        data[pos / 8] = (data[pos / 8] & !(1 << (pos % 8))) | (bit << (pos % 8));
    }
}

fn num(v: &NumericValue) -> f64 {
    match v {
        NumericValue::Uint(u) => *u as f64,
        NumericValue::Int(i) => *i as f64,
        NumericValue::Double(d) => *d,
    }
}

/// Factor from the DBC unit to SI.
fn si_factor(unit: &str) -> f64 {
    match unit {
        "" | "V" | "Hz" | "V/s" => 1.0,
        "nm" => 1e-9,
        "us" => 1e-6,
        "ms" => 1e-3,
        other => panic!("DBC unit {other:?} unknown to this test"),
    }
}

fn physical_si(s: &Signal, raw: i64) -> f64 {
    (raw as f64 * s.factor + s.offset) * si_factor(&s.unit)
}

fn lsb_si(s: &Signal) -> f64 {
    s.factor.abs() * si_factor(&s.unit)
}

fn raw_range(s: &Signal) -> (i64, i64) {
    let lo = ((num(&s.min) - s.offset) / s.factor).round() as i64;
    let hi = ((num(&s.max) - s.offset) / s.factor).round() as i64;
    (lo.min(hi), lo.max(hi))
}

fn bit_range(s: &Signal) -> (i64, i64) {
    match s.value_type {
        ValueType::Unsigned => (0, ((1u128 << s.size) - 1) as i64),
        ValueType::Signed => (-(1i64 << (s.size - 1)), (1i64 << (s.size - 1)) - 1),
    }
}

struct DbcMessage<'a> {
    msg: &'a can_dbc::Message,
    fd: bool,
}

fn messages(db: &Dbc) -> Vec<DbcMessage<'_>> {
    db.messages
        .iter()
        .map(|m| {
            let fd = matches!(
                db.message_attribute(m.id, "VFrameFormat"),
                Some(can_dbc::AttributeValue::Uint(14 | 15))
                    | Some(can_dbc::AttributeValue::Int(14 | 15))
            );
            DbcMessage { msg: m, fd }
        })
        .collect()
}

fn mux_signal(m: &can_dbc::Message) -> Option<&Signal> {
    m.signals
        .iter()
        .find(|s| s.multiplexer_indicator == MultiplexIndicator::Multiplexor)
}

/// Signals that apply for the multiplexor value `mux`.
fn active(m: &can_dbc::Message, mux: Option<i64>) -> Vec<&Signal> {
    m.signals
        .iter()
        .filter(|s| match s.multiplexer_indicator {
            MultiplexIndicator::MultiplexedSignal(v) => Some(v as i64) == mux,
            _ => true,
        })
        .collect()
}

fn unpack(m: &can_dbc::Message, data: &[u8]) -> BTreeMap<String, (f64, f64)> {
    let mux = mux_signal(m).map(|s| extract_raw(data, s));
    active(m, mux)
        .into_iter()
        .map(|s| {
            let raw = extract_raw(data, s);
            (s.name.clone(), (physical_si(s, raw), lsb_si(s)))
        })
        .collect()
}

// ---------------------------------------------------------------- Rust side

/// The statusword bits of AXIS_READING_A*i* (bit 15 is reserved), by DBC signal name.
const STATUSWORD_BITS: [&str; 15] = [
    "ReadyToSwitchOn",
    "SwitchedOn",
    "OperationEnabled",
    "Fault",
    "VoltageEnabled",
    "QuickStop",
    "SwitchOnDisabled",
    "Warning",
    "SensorValid",
    "Remote",
    "TargetReached",
    "VoltageLimit",
    "SlewLimit",
    "SensorOverrange",
    "WatchdogExpired",
];

const STATUS_BITS: [(&str, u8); 8] = [
    ("SensorValid", AxisStatus::SENSOR_VALID),
    ("OutputEnabled", AxisStatus::OUTPUT_ENABLED),
    ("VoltageLimit", AxisStatus::VOLTAGE_LIMIT),
    ("SlewLimit", AxisStatus::SLEW_LIMIT),
    ("SensorOverrange", AxisStatus::SENSOR_OVERRANGE),
    ("AxisFault", AxisStatus::AXIS_FAULT),
    ("SafeStop", AxisStatus::SAFE_STOP),
    ("WatchdogExpired", AxisStatus::WATCHDOG_EXPIRED),
];

const ERR_BITS: [(&str, u8); 7] = [
    ("ErrGeneric", ErrorRegister::GENERIC),
    ("ErrCurrent", ErrorRegister::CURRENT),
    ("ErrVoltage", ErrorRegister::VOLTAGE),
    ("ErrTemperature", ErrorRegister::TEMPERATURE),
    ("ErrCommunication", ErrorRegister::COMMUNICATION),
    ("ErrDeviceProfile", ErrorRegister::DEVICE_PROFILE),
    ("ErrManufacturer", ErrorRegister::MANUFACTURER),
];

fn flag(bits: u8, mask: u8) -> f64 {
    f64::from(u8::from(bits & mask != 0))
}

/// The message's fields by DBC signal name, in SI units.
fn rust_signals(m: &Message) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let mut put = |k: &str, v: f64| {
        out.insert(k.to_owned(), v);
    };
    let axis_or_node = |a: Option<AxisIndex>| a.map_or(255.0, |a| f64::from(a.get()));
    match m {
        Message::Nmt(n) => {
            put("Command", f64::from(n.command as u8));
            put("Node", n.target.map_or(0.0, |n| f64::from(n.get())));
        }
        Message::Sync(_) => {}
        Message::Emergency(e) => {
            put("Code", f64::from(e.code.0));
            for (name, b) in ERR_BITS {
                put(name, flag(e.error_register.bits(), b));
            }
            put("Axis", axis_or_node(e.axis));
            put("Data", f64::from(e.data));
        }
        Message::AxisReading(r) => {
            for (bit, name) in STATUSWORD_BITS.iter().enumerate() {
                put(name, f64::from((r.statusword.0 >> bit) & 1));
            }
            put("Seq", f64::from(r.seq));
            put("AppliedSeq", f64::from(r.applied_seq));
            put("Position", r.position_m);
        }
        Message::AxisCommand(c) => {
            put("Seq", f64::from(c.seq));
            put("Voltage", c.voltage_v);
            put("Controlword", f64::from(c.controlword));
        }
        Message::PackedReadings(p) => {
            put("Seq", f64::from(p.seq));
            put("AppliedSeq", f64::from(p.applied_seq));
            let mut mask = 0u8;
            for i in 0..MAX_AXES {
                let (bits, pos) = match p.samples[i] {
                    Some(s) => {
                        mask |= 1 << i;
                        (s.status.bits(), s.position_m)
                    }
                    None => (0, 0.0),
                };
                for (name, b) in STATUS_BITS {
                    put(&format!("{name}_{i}"), flag(bits, b));
                }
                put(&format!("Position_{i}"), pos);
            }
            put("AxisMask", f64::from(mask));
        }
        Message::PackedCommands(p) => {
            put("Seq", f64::from(p.seq));
            let mut mask = 0u8;
            for i in 0..MAX_AXES {
                if p.voltages_v[i].is_some() {
                    mask |= 1 << i;
                }
                put(&format!("Voltage_{i}"), p.voltages_v[i].unwrap_or(0.0));
            }
            put("AxisMask", f64::from(mask));
        }
        Message::SdoRequest(f) => sdo_request_signals(&f.data, &mut put),
        Message::SdoResponse(f) => sdo_response_signals(&f.data, &mut put),
        Message::Heartbeat(h) => put("State", f64::from(h.state as u8)),
        other => panic!("message kind {:?} not mapped in this test", other.kind()),
    }
    out
}

fn random_axis(rng: &mut StdRng) -> AxisIndex {
    AxisIndex::new(rng.random_range(0..MAX_AXES as u8)).unwrap()
}

fn random_err(rng: &mut StdRng) -> ErrorRegister {
    ErrorRegister::new(rng.random::<u8>() & !0x40).unwrap()
}

fn random_message(kind: MessageKind, rng: &mut StdRng) -> Message {
    let node = NodeId::DEFAULT;
    let pos = |rng: &mut StdRng| rng.random_range(-2.147e-3..=2.147e-3);
    let volt = |rng: &mut StdRng| rng.random_range(-500.0..=500.0);
    match kind {
        MessageKind::Nmt => Message::Nmt(Nmt {
            command: [
                NmtCommand::Start,
                NmtCommand::Stop,
                NmtCommand::EnterPreOperational,
                NmtCommand::ResetNode,
                NmtCommand::ResetCommunication,
            ][rng.random_range(0..5)],
            target: NodeId::new(rng.random_range(0..=127)),
        }),
        MessageKind::Sync => Message::Sync(Sync::PLAIN),
        MessageKind::Emergency => Message::Emergency(Emergency {
            node,
            code: FaultCode(rng.random()),
            error_register: random_err(rng),
            axis: rng.random_bool(0.8).then(|| random_axis(rng)),
            data: rng.random(),
        }),
        MessageKind::AxisReading => Message::AxisReading(AxisReading {
            node,
            axis: random_axis(rng),
            seq: rng.random(),
            statusword: Statusword(rng.random::<u16>() & !Statusword::RESERVED),
            applied_seq: rng.random(),
            position_m: pos(rng),
        }),
        MessageKind::AxisCommand => Message::AxisCommand(AxisCommand {
            node,
            axis: random_axis(rng),
            seq: rng.random(),
            voltage_v: volt(rng),
            controlword: rng.random(),
        }),
        MessageKind::PackedReadings => {
            let mut samples = [None; MAX_AXES];
            for s in &mut samples {
                if rng.random_bool(0.7) {
                    *s = Some(AxisSample {
                        status: AxisStatus::from_bits(rng.random()),
                        position_m: pos(rng),
                    });
                }
            }
            Message::PackedReadings(PackedReadings {
                node,
                seq: rng.random(),
                applied_seq: rng.random(),
                samples,
            })
        }
        MessageKind::PackedCommands => {
            let mut voltages_v = [None; MAX_AXES];
            for v in &mut voltages_v {
                if rng.random_bool(0.7) {
                    *v = Some(volt(rng));
                }
            }
            Message::PackedCommands(PackedCommands {
                node,
                seq: rng.random(),
                voltages_v,
            })
        }
        MessageKind::SdoRequest => Message::SdoRequest(SdoFrame {
            node,
            data: random_sdo_request(rng).encode(),
        }),
        MessageKind::SdoResponse => Message::SdoResponse(SdoFrame {
            node,
            data: random_sdo_response(rng).encode(),
        }),
        MessageKind::Heartbeat => Message::Heartbeat(Heartbeat {
            node,
            state: [
                NodeState::Boot,
                NodeState::Stopped,
                NodeState::Operational,
                NodeState::PreOperational,
            ][rng.random_range(0..4)],
        }),
        other => panic!("message kind {other:?} not generated by this test"),
    }
}

fn assert_same(
    context: &str,
    dbc_vals: &BTreeMap<String, (f64, f64)>,
    rust_vals: &BTreeMap<String, f64>,
) {
    let dk: BTreeSet<_> = dbc_vals.keys().collect();
    let rk: BTreeSet<_> = rust_vals.keys().collect();
    assert_eq!(dk, rk, "{context}: DBC signals vs Rust fields");
    for (name, (dv, lsb)) in dbc_vals {
        let rv = rust_vals[name];
        // Within one LSB (plus f64 round-off on large magnitudes).
        let tol = lsb * 1.000_001 + rv.abs() * 1e-12;
        assert!(
            (dv - rv).abs() <= tol,
            "{context}: signal {name}: DBC {dv} vs Rust {rv} (LSB {lsb})"
        );
    }
}

fn covered_bits(m: &can_dbc::Message, mux: Option<i64>) -> BTreeSet<usize> {
    active(m, mux).into_iter().flat_map(bit_positions).collect()
}

// ---------------------------------------------------------------- tests

#[test]
fn ids_and_names_agree_both_ways() {
    let db = dbc();
    let dbc_ids: BTreeMap<u32, (String, u64, bool)> = messages(&db)
        .iter()
        .map(|m| {
            let MessageId::Standard(id) = m.msg.id else {
                panic!("{} has an extended id", m.msg.name)
            };
            (u32::from(id), (m.msg.name.clone(), m.msg.size, m.fd))
        })
        .collect();
    let mut rust_ids: BTreeMap<u32, (String, u64, bool)> = BTreeMap::new();
    for k in MessageKind::ALL {
        let axes: Vec<Option<AxisIndex>> = if k.is_per_axis() {
            AxisIndex::all().map(Some).collect()
        } else {
            vec![None]
        };
        for a in axes {
            let id = k.axis_can_id(NodeId::DEFAULT, a.unwrap_or(AxisIndex::FIRST));
            let entry = (kind_name(k, a), k.data_len() as u64, k.is_fd());
            assert!(rust_ids.insert(id.raw(), entry).is_none(), "{id} twice");
        }
    }
    // The controller's own heartbeat, a HEARTBEAT from node 127 (0x77F).
    let hb = MessageKind::Heartbeat;
    rust_ids.insert(
        hb.can_id(NodeId::CONTROLLER).raw(),
        ("CONTROLLER_HEARTBEAT".into(), hb.data_len() as u64, false),
    );
    assert_eq!(dbc_ids, rust_ids);
}

#[test]
fn rust_encoding_reads_back_through_the_dbc() {
    let db = dbc();
    let msgs = messages(&db);
    let mut rng = StdRng::seed_from_u64(0xF1E5_57A6);
    let mut checked = 0usize;
    for kind in MessageKind::ALL {
        for _ in 0..ROUNDS {
            let m = random_message(kind, &mut rng);
            let dm = msgs
                .iter()
                .find(|d| d.msg.name == dbc_name(&m))
                .expect("message in DBC");
            let f = m.encode().unwrap_or_else(|e| panic!("{m:?}: {e}"));
            assert_eq!(f.len() as u64, dm.msg.size, "{}", kind.name());
            assert_eq!(f.is_fd(), dm.fd, "{}", kind.name());
            let vals = unpack(dm.msg, f.data());
            assert_same(kind.name(), &vals, &rust_signals(&m));
            // Bytes that no active signal covers are reserved: zero.
            let mux = mux_signal(dm.msg).map(|s| extract_raw(f.data(), s));
            let covered = covered_bits(dm.msg, mux);
            for bit in 0..f.len() * 8 {
                if !covered.contains(&bit) {
                    assert_eq!(
                        (f.data()[bit / 8] >> (bit % 8)) & 1,
                        0,
                        "{}: uncovered bit {bit} set",
                        kind.name()
                    );
                }
            }
            checked += 1;
        }
    }
    println!("Rust -> DBC: {checked} random messages agree");
}

/// The value table of a signal, if it has one (then only those values are valid).
fn table(db: &Dbc, id: MessageId, s: &Signal) -> Option<Vec<i64>> {
    db.value_descriptions_for_signal(id, &s.name)
        .map(|v| v.iter().map(|d| d.id).collect())
}

fn random_raw(db: &Dbc, id: MessageId, s: &Signal, rng: &mut StdRng) -> i64 {
    if let Some(t) = table(db, id, s) {
        return t[rng.random_range(0..t.len())];
    }
    let (lo, hi) = raw_range(s);
    match rng.random_range(0..10) {
        0 => lo,
        1 => hi,
        _ => rng.random_range(lo..=hi),
    }
}

/// Packs random valid raw values for every signal of `m`, following the two
/// cross-signal rules the DBC comments state.
fn random_dbc_frame(
    db: &Dbc,
    m: &can_dbc::Message,
    rng: &mut StdRng,
) -> (Vec<u8>, BTreeMap<String, i64>) {
    let mut data = vec![0u8; m.size as usize];
    let mux_sig = mux_signal(m);
    let mux = mux_sig.map(|s| random_raw(db, m.id, s, rng));
    let mut raws = BTreeMap::new();
    for s in active(m, mux) {
        let raw = if Some(s) == mux_sig {
            mux.unwrap_or(0)
        } else {
            random_raw(db, m.id, s, rng)
        };
        raws.insert(s.name.clone(), raw);
    }
    // Rule 1 (PACKED_*): signals of axis i are 0 unless AxisMask bit i is set.
    if let Some(&mask) = raws.get("AxisMask")
        && m.name.starts_with("PACKED_")
    {
        for (name, raw) in raws.iter_mut() {
            if let Some((_, i)) = name.rsplit_once('_')
                && let Ok(i) = i.parse::<u32>()
                && mask & (1 << i) == 0
            {
                *raw = 0;
            }
        }
    }
    // Rule 2 (SDO_*): the fields the SDO layer ignores are 0 (CiA 301 sends them as 0):
    // Toggle outside the segments, the unused count unless expedited with size indicated,
    // and the bytes past the data.
    if m.name.starts_with("SDO_") {
        sdo_rule(m.name == "SDO_REQUEST", mux.unwrap_or(0), &mut raws);
    }
    for s in active(m, mux) {
        insert_raw(&mut data, s, raws[&s.name]);
    }
    (data, raws)
}

fn frame_for(dm: &DbcMessage<'_>, data: &[u8]) -> Frame {
    let MessageId::Standard(id) = dm.msg.id else {
        panic!()
    };
    let id = CanId::standard(id).unwrap();
    if dm.fd {
        Frame::new_fd(id, data, true).unwrap()
    } else {
        Frame::new(id, data).unwrap()
    }
}

#[test]
fn dbc_packing_decodes_in_rust() {
    let db = dbc();
    let mut rng = StdRng::seed_from_u64(0xDBC0_0001);
    let mut checked = 0usize;
    for dm in messages(&db) {
        for _ in 0..ROUNDS {
            let (data, _) = random_dbc_frame(&db, dm.msg, &mut rng);
            let f = frame_for(&dm, &data);
            let m = Message::decode(&f)
                .unwrap_or_else(|e| panic!("{}: {f} refused by Rust: {e}", dm.msg.name));
            assert_eq!(dbc_name(&m), dm.msg.name);
            assert_same(&dm.msg.name, &unpack(dm.msg, &data), &rust_signals(&m));
            // And the Rust encoding of what it decoded is the same bytes.
            assert_eq!(m.encode().unwrap(), f, "{}", dm.msg.name);
            checked += 1;
        }
    }
    println!("DBC -> Rust: {checked} random frames agree");
}

#[test]
fn one_step_beyond_the_dbc_range_is_refused() {
    let db = dbc();
    let mut rng = StdRng::seed_from_u64(7);
    let mut checked = 0usize;
    for dm in messages(&db) {
        for s in &dm.msg.signals {
            let (lo, hi) = raw_range(s);
            let (blo, bhi) = bit_range(s);
            for beyond in [lo.checked_sub(1), hi.checked_add(1)].into_iter().flatten() {
                if beyond < blo || beyond > bhi {
                    continue;
                }
                // Keep the frame valid except for this one signal.
                for _ in 0..20 {
                    let (mut data, raws) = random_dbc_frame(&db, dm.msg, &mut rng);
                    if !raws.contains_key(&s.name) {
                        continue;
                    }
                    if s.name == "AxisMask"
                        || s.name.ends_with(char::is_numeric)
                            && dm.msg.name.starts_with("PACKED_")
                            && raws["AxisMask"] != 0x3F
                    {
                        // Per-axis signals only count when their axis is present.
                        continue;
                    }
                    insert_raw(&mut data, s, beyond);
                    let f = frame_for(&dm, &data);
                    assert!(
                        refused(&f),
                        "{}.{} = raw {beyond} (DBC range {lo}..={hi}) was accepted",
                        dm.msg.name,
                        s.name
                    );
                    checked += 1;
                    break;
                }
            }
        }
    }
    assert!(checked > 20, "{checked}");
    println!("{checked} out-of-range signal values refused");
}

#[test]
fn enum_names_agree() {
    let db = dbc();
    let norm = |s: &str| s.replace('-', "_").to_lowercase();
    let lookup = |msg: &str, sig: &str, raw: i64| -> String {
        let m = db.messages.iter().find(|m| m.name == msg).unwrap();
        let d = db.value_descriptions_for_signal(m.id, sig).unwrap();
        d.iter().find(|d| d.id == raw).unwrap().description.clone()
    };
    for s in [
        NodeState::Boot,
        NodeState::Stopped,
        NodeState::Operational,
        NodeState::PreOperational,
    ] {
        assert_eq!(lookup("HEARTBEAT", "State", s as i64), norm(s.name()));
    }
    // CiA 301 §7.2.4.3: ccs 1 initiate download, 2 initiate upload, 0 / 3 the segments,
    // 4 abort; scs 3 initiate download, 2 initiate upload, 1 / 0 the segments, 4 abort.
    let abort = sdo::ObjectAddress::new(0x1000, 0);
    let code = sdo::AbortCode::NO_OBJECT;
    let requests = [
        (
            sdo::SdoRequest::InitiateUpload { addr: abort },
            "initiate_upload",
        ),
        (
            sdo::SdoRequest::UploadSegment { toggle: false },
            "upload_segment",
        ),
        (sdo::SdoRequest::Abort { addr: abort, code }, "abort"),
    ];
    for (r, name) in requests {
        let ccs = i64::from(r.encode()[0] >> 5);
        assert_eq!(lookup("SDO_REQUEST", "CCS", ccs), name);
    }
    let responses = [
        (
            sdo::SdoResponse::InitiateDownload { addr: abort },
            "initiate_download",
        ),
        (
            sdo::SdoResponse::DownloadSegment { toggle: true },
            "download_segment",
        ),
        (sdo::SdoResponse::Abort { addr: abort, code }, "abort"),
    ];
    for (r, name) in responses {
        let scs = i64::from(r.encode()[0] >> 5);
        assert_eq!(lookup("SDO_RESPONSE", "SCS", scs), name);
    }
}

#[test]
fn dbc_documents_every_message_and_signal() {
    let db = dbc();
    for m in &db.messages {
        assert!(
            db.message_comment(m.id).is_some_and(|c| !c.is_empty()),
            "{} has no comment",
            m.name
        );
        for s in &m.signals {
            assert!(
                db.signal_comment(m.id, &s.name)
                    .is_some_and(|c| !c.is_empty()),
                "{}.{} has no comment",
                m.name,
                s.name
            );
        }
    }
    assert!(DBC_TEXT.contains("describes node id 1"));
}

/// The EMCY comment lists the codes the codec names, each as "0xCODE name", and no other: a
/// code the node gained (`0x8220`, `0x8240`) is not left out of the published spec.
#[test]
fn the_emcy_comment_lists_every_named_fault_code() {
    let db = dbc();
    let emcy = db.messages.iter().find(|m| m.name == "EMCY").expect("EMCY");
    let comment = db.message_comment(emcy.id).expect("EMCY comment");
    for code in FaultCode::NAMED {
        let name = code.name().expect("named");
        let entry = format!("0x{:04X} {name}", code.0);
        assert!(comment.contains(&entry), "EMCY comment lacks {entry:?}");
    }
    let mut listed = Vec::new();
    let mut rest = comment;
    while let Some(at) = rest.find("0x") {
        let hex: String = rest[at + 2..]
            .chars()
            .take_while(char::is_ascii_hexdigit)
            .collect();
        rest = &rest[at + 2 + hex.len()..];
        // A code is four digits and its name ("0x080 + node" is the id; "0x1019, …" the
        // object a code refers to).
        let named = rest
            .strip_prefix(' ')
            .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_alphabetic()));
        if hex.len() == 4 && named {
            listed.push(u16::from_str_radix(&hex, 16).expect("hex"));
        }
    }
    let named: Vec<u16> = FaultCode::NAMED.iter().map(|c| c.0).collect();
    assert_eq!(listed, named, "the comment's codes, in order");
}

/// The ids a message's comment names for node 1: each "id 0xBASE + node" is BASE + 1, each
/// "TPDOn" / "RPDOn" is the CiA 301 pre-defined id of PDO n (n ≤ 4: 0x180 / 0x200 +
/// 0x100·(n − 1) + node), each "node + 64's TPDOn id" that id of node 65.
fn ids_named_in(comment: &str) -> Vec<(String, u32)> {
    let mut named = Vec::new();
    let mut rest = comment;
    while let Some(at) = rest.find("id 0x") {
        let hex: String = rest[at + 5..]
            .chars()
            .take_while(char::is_ascii_hexdigit)
            .collect();
        let after = &rest[at + 5 + hex.len()..];
        if after.starts_with(" + node") {
            let base = u32::from_str_radix(&hex, 16).expect("hex");
            named.push((format!("id 0x{hex} + node"), base + 1));
        }
        rest = after;
    }
    for (kind, base) in [("TPDO", 0x180), ("RPDO", 0x200)] {
        let mut rest = comment;
        while let Some(at) = rest.find(kind) {
            let n = rest[at + 4..].chars().next().and_then(|c| c.to_digit(10));
            let upper = rest[..at].ends_with("node + 64's ");
            match n {
                Some(n @ 1..=4) => {
                    let node = if upper { 65 } else { 1 };
                    named.push((format!("{kind}{n}"), base + 0x100 * (n - 1) + node));
                }
                Some(n @ 5..=6) => {
                    named.push((format!("{kind}{n}"), base + 0x40 + 0x100 * (n - 5) + 1))
                }
                _ => {}
            }
            rest = &rest[at + 4..];
        }
    }
    named
}

/// Every id a message's comment names is the message's own (a comment copied from another
/// axis's message is caught here).
#[test]
fn each_message_comment_names_its_own_id() {
    let db = dbc();
    let mut checked = 0;
    for m in &db.messages {
        let MessageId::Standard(id) = m.id else {
            continue;
        };
        let comment = db.message_comment(m.id).unwrap_or_default();
        // The file's own comment names node 1's ids: every message but the broadcasts and
        // the controller's heartbeat is node 1's.
        for (what, want) in ids_named_in(comment) {
            assert_eq!(u32::from(id), want, "{}: its comment names {what}", m.name);
            checked += 1;
        }
    }
    assert!(checked >= 24, "only {checked} ids named");
}

/// `candump -L … | cantools decode flexstage.dbc` works on frames the crate encodes
/// (classical and CAN FD). Skipped when python3 with cantools is not installed, unless
/// `FLEXSTAGE_REQUIRE_CANTOOLS=1` (as in CI), where a missing cantools is a failure.
#[test]
fn cantools_decodes_candump_lines_of_rust_frames() {
    use std::io::Write as _;
    use std::process::{Command, Stdio};
    let has_cantools = Command::new("python3")
        .args(["-c", "import cantools"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !has_cantools {
        assert!(
            std::env::var("FLEXSTAGE_REQUIRE_CANTOOLS").as_deref() != Ok("1"),
            "FLEXSTAGE_REQUIRE_CANTOOLS=1 but python3 cannot import cantools"
        );
        println!("skipped: cantools not installed (pip install cantools)");
        return;
    }
    let reading = Message::AxisReading(AxisReading {
        node: NodeId::DEFAULT,
        axis: AxisIndex::new(5).unwrap(),
        seq: 16,
        statusword: Statusword(0x0737),
        applied_seq: 15,
        position_m: 1.5e-6,
    });
    let packed = Message::PackedCommands(PackedCommands {
        node: NodeId::DEFAULT,
        seq: 3,
        voltages_v: [None, Some(-12.5), None, None, None, None],
    });
    let controller = Message::Heartbeat(Heartbeat {
        node: NodeId::CONTROLLER,
        state: NodeState::Operational,
    });
    let input = format!(
        "(1700000000.000000) vcan0 {}\n(1700000000.000100) vcan0 {}\n(1700000000.000200) vcan0 {}\n",
        reading.encode().unwrap(),
        packed.encode().unwrap(),
        controller.encode().unwrap()
    );
    let dbc = concat!(env!("CARGO_MANIFEST_DIR"), "/flexstage.dbc");
    let mut child = Command::new("python3")
        .args(["-m", "cantools", "decode", dbc])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(out.status.success());
    assert!(text.contains("AXIS_READING_A5("), "{text}");
    assert!(text.contains("Position: 1500.0 nm"), "{text}");
    assert!(text.contains("SensorValid: 1"), "{text}");
    assert!(text.contains("PACKED_COMMANDS("), "{text}");
    assert!(text.contains("Voltage_1: -12.5 V"), "{text}");
    assert!(text.contains("AxisMask: 2"), "{text}");
    assert!(text.contains("CONTROLLER_HEARTBEAT("), "{text}");
    assert!(text.contains("State: operational"), "{text}");
}

#[test]
fn every_bit_no_dbc_signal_covers_is_refused_when_set() {
    // The DBC is the truth for where the reserved bits are: any bit that no active signal
    // covers must be 0, and a frame with it set must be refused (not decoded, not ignored).
    // For PACKED_* frames the bits of an absent axis must be 0 as well (DBC comment, rule 1).
    let db = dbc();
    let mut rng = StdRng::seed_from_u64(0xDBC0_0003);
    let mut refused = 0usize;
    // SDO frames are exempt: CiA 301 has their unused bits sent as 0 and ignored on
    // receive (tests/sdo_frames.rs checks that they are ignored).
    for dm in messages(&db)
        .into_iter()
        .filter(|m| !m.msg.name.starts_with("SDO_"))
    {
        for _ in 0..8 {
            let (data, raws) = random_dbc_frame(&db, dm.msg, &mut rng);
            let mux = mux_signal(dm.msg).map(|s| extract_raw(&data, s));
            let mut must_be_zero: BTreeSet<usize> = (0..data.len() * 8).collect();
            for s in active(dm.msg, mux) {
                let absent_axis = dm.msg.name.starts_with("PACKED_")
                    && s.name.rsplit_once('_').is_some_and(|(_, i)| {
                        i.parse::<u32>()
                            .is_ok_and(|i| raws["AxisMask"] & (1 << i) == 0)
                    });
                if !absent_axis {
                    for b in bit_positions(s) {
                        must_be_zero.remove(&b);
                    }
                }
            }
            for bit in must_be_zero {
                let mut d = data.clone();
                d[bit / 8] |= 1 << (bit % 8);
                let f = frame_for(&dm, &d);
                assert!(
                    Message::decode(&f).is_err(),
                    "{}: bit {bit} (byte {}) is reserved but {f} was accepted",
                    dm.msg.name,
                    bit / 8
                );
                refused += 1;
            }
        }
    }
    // PACKED_READINGS alone has 15 reserved bytes (3, 10-11, 36-47) = 120 bits per frame.
    assert!(refused >= 8 * 120, "{refused}");
    println!("{refused} frames with a reserved bit set, all refused");
}

/// The DBC signals of an SDO request, from `can_driver::sdo`'s decoding of the bytes.
fn sdo_request_signals(d: &[u8; 8], put: &mut impl FnMut(&str, f64)) {
    use sdo::SdoRequest as R;
    let r = R::decode(d).expect("a valid SDO request");
    put("Toggle", 0.0);
    match r {
        R::InitiateDownload { addr, data } => {
            put("CCS", 1.0);
            put_initiate("Download", addr, &data, put);
        }
        R::DownloadSegment { toggle, data, last } => {
            put("CCS", 0.0);
            put_segment(toggle, data.as_bytes(), last, put);
        }
        R::InitiateUpload { addr } => {
            put("CCS", 2.0);
            put("UploadIndex", f64::from(addr.index));
            put("UploadSubIndex", f64::from(addr.sub));
        }
        R::UploadSegment { toggle } => {
            put("CCS", 3.0);
            put("Toggle", f64::from(u8::from(toggle)));
        }
        R::Abort { addr, code } => {
            put("CCS", 4.0);
            put_abort(addr, code, put);
        }
    }
}

/// The DBC signals of an SDO response, from `can_driver::sdo`'s decoding of the bytes.
fn sdo_response_signals(d: &[u8; 8], put: &mut impl FnMut(&str, f64)) {
    use sdo::SdoResponse as R;
    let r = R::decode(d).expect("a valid SDO response");
    put("Toggle", 0.0);
    match r {
        R::InitiateDownload { addr } => {
            put("SCS", 3.0);
            put("WrittenIndex", f64::from(addr.index));
            put("WrittenSubIndex", f64::from(addr.sub));
        }
        R::DownloadSegment { toggle } => {
            put("SCS", 1.0);
            put("Toggle", f64::from(u8::from(toggle)));
        }
        R::InitiateUpload { addr, data } => {
            put("SCS", 2.0);
            put_initiate("Upload", addr, &data, put);
        }
        R::UploadSegment { toggle, data, last } => {
            put("SCS", 0.0);
            put_segment(toggle, data.as_bytes(), last, put);
        }
        R::Abort { addr, code } => {
            put("SCS", 4.0);
            put_abort(addr, code, put);
        }
    }
}

fn put_initiate(
    dir: &str,
    addr: sdo::ObjectAddress,
    data: &sdo::InitiateData,
    put: &mut impl FnMut(&str, f64),
) {
    put(&format!("{dir}Index"), f64::from(addr.index));
    put(&format!("{dir}SubIndex"), f64::from(addr.sub));
    let word = |b: &[u8]| {
        let mut w = [0u8; 4];
        w[..b.len()].copy_from_slice(b);
        f64::from(u32::from_le_bytes(w))
    };
    let (expedited, sized, unused, value) = match data {
        sdo::InitiateData::Expedited(e) => (1.0, 1.0, 4 - e.as_bytes().len(), word(e.as_bytes())),
        sdo::InitiateData::ExpeditedUnsized(b) => (1.0, 0.0, 0, word(b)),
        sdo::InitiateData::Segmented { size: Some(n) } => (0.0, 1.0, 0, f64::from(*n)),
        sdo::InitiateData::Segmented { size: None } => (0.0, 0.0, 0, 0.0),
    };
    put(&format!("{dir}Expedited"), expedited);
    put(&format!("{dir}SizeIndicated"), sized);
    put(&format!("{dir}Unused"), unused as f64);
    put(&format!("{dir}Data"), value);
}

fn put_segment(toggle: bool, bytes: &[u8], last: bool, put: &mut impl FnMut(&str, f64)) {
    put("Toggle", f64::from(u8::from(toggle)));
    put("SegmentUnused", (7 - bytes.len()) as f64);
    put("SegmentLast", f64::from(u8::from(last)));
    for k in 1..=7 {
        put(
            &format!("SegmentByte{k}"),
            f64::from(bytes.get(k - 1).copied().unwrap_or(0)),
        );
    }
}

fn put_abort(addr: sdo::ObjectAddress, code: sdo::AbortCode, put: &mut impl FnMut(&str, f64)) {
    put("AbortIndex", f64::from(addr.index));
    put("AbortSubIndex", f64::from(addr.sub));
    put("AbortCode", f64::from(code.get()));
}

/// DBC rule 2 on random raw values of an SDO frame with command specifier `cs`.
fn sdo_rule(request: bool, cs: i64, raws: &mut BTreeMap<String, i64>) {
    let segment = if request {
        matches!(cs, 0 | 3)
    } else {
        matches!(cs, 0 | 1)
    };
    if !segment {
        raws.insert("Toggle".into(), 0);
    }
    for dir in ["Download", "Upload"] {
        let (e, s) = (format!("{dir}Expedited"), format!("{dir}SizeIndicated"));
        let (Some(&exp), Some(&sized)) = (raws.get(&e), raws.get(&s)) else {
            continue;
        };
        let unused = format!("{dir}Unused");
        if exp == 1 && sized == 1 {
            // Only the first 4 − n bytes of the data are data.
            let n = raws[&unused];
            let keep = 8 * (4 - n) as u32;
            let data = raws.get_mut(&format!("{dir}Data")).expect("data");
            *data &= if keep == 32 { -1 } else { (1i64 << keep) - 1 };
        } else {
            raws.insert(unused, 0);
            if exp == 0 && sized == 0 {
                raws.insert(format!("{dir}Data"), 0);
            }
        }
    }
    if let Some(&n) = raws.get("SegmentUnused") {
        for k in (8 - n)..=7 {
            raws.insert(format!("SegmentByte{k}"), 0);
        }
    }
}

fn random_address(rng: &mut StdRng) -> sdo::ObjectAddress {
    sdo::ObjectAddress::new(rng.random(), rng.random())
}

fn random_initiate(rng: &mut StdRng) -> sdo::InitiateData {
    match rng.random_range(0..4) {
        0 => {
            let len = rng.random_range(1..=4);
            let bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            sdo::InitiateData::Expedited(sdo::Expedited::new(&bytes).unwrap())
        }
        1 => sdo::InitiateData::ExpeditedUnsized(rng.random()),
        2 => sdo::InitiateData::Segmented {
            size: Some(rng.random()),
        },
        _ => sdo::InitiateData::Segmented { size: None },
    }
}

fn random_segment(rng: &mut StdRng) -> sdo::Segment {
    let len = rng.random_range(0..=7);
    let bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
    sdo::Segment::new(&bytes).unwrap()
}

fn random_sdo_request(rng: &mut StdRng) -> sdo::SdoRequest {
    use sdo::SdoRequest as R;
    match rng.random_range(0..5) {
        0 => R::InitiateDownload {
            addr: random_address(rng),
            data: random_initiate(rng),
        },
        1 => R::DownloadSegment {
            toggle: rng.random(),
            data: random_segment(rng),
            last: rng.random(),
        },
        2 => R::InitiateUpload {
            addr: random_address(rng),
        },
        3 => R::UploadSegment {
            toggle: rng.random(),
        },
        _ => R::Abort {
            addr: random_address(rng),
            code: sdo::AbortCode(rng.random()),
        },
    }
}

fn random_sdo_response(rng: &mut StdRng) -> sdo::SdoResponse {
    use sdo::SdoResponse as R;
    match rng.random_range(0..5) {
        0 => R::InitiateDownload {
            addr: random_address(rng),
        },
        1 => R::DownloadSegment {
            toggle: rng.random(),
        },
        2 => R::InitiateUpload {
            addr: random_address(rng),
            data: random_initiate(rng),
        },
        3 => R::UploadSegment {
            toggle: rng.random(),
            data: random_segment(rng),
            last: rng.random(),
        },
        _ => R::Abort {
            addr: random_address(rng),
            code: sdo::AbortCode(rng.random()),
        },
    }
}

/// Whether a frame the DBC calls invalid is refused: by `Message::decode`, or for SDO
/// frames (which `Message` carries whole) by the SDO layer's decoder.
fn refused(f: &Frame) -> bool {
    match Message::decode(f) {
        Err(_) => true,
        Ok(Message::SdoRequest(s)) => sdo::SdoRequest::decode(&s.data).is_err(),
        Ok(Message::SdoResponse(s)) => sdo::SdoResponse::decode(&s.data).is_err(),
        Ok(_) => false,
    }
}

/// The DBC message a decoded message is: its kind's name, and CONTROLLER_HEARTBEAT for the
/// heartbeat of node 127.
/// The DBC message of `m`: the per-axis PDOs are one message per axis (`AXIS_READING_A3`),
/// the controller's heartbeat its own.
fn dbc_name(m: &Message) -> String {
    match m {
        Message::Heartbeat(h) if h.node == NodeId::CONTROLLER => "CONTROLLER_HEARTBEAT".into(),
        _ => kind_name(m.kind(), m.axis()),
    }
}

fn kind_name(kind: MessageKind, axis: Option<AxisIndex>) -> String {
    match axis {
        Some(a) if kind.is_per_axis() => format!("{}_A{a}", kind.name()),
        _ => kind.name().to_owned(),
    }
}
