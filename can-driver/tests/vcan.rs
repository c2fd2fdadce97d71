//! Integration tests on a real SocketCAN `vcan0` (and `vcan1` for CAN FD, if present).
//!
//! Without `vcan0` each test prints `skipped: no vcan0` and passes, unless
//! `FLEXSTAGE_REQUIRE_VCAN=1` is set (as in the CI VM): then a missing `vcan0`, or a
//! missing `cansend`/`candump`, fails. Create the interface with
//! `sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0`.
//!
//! The tests share the bus, so they take a global lock and run one at a time. Every wait
//! has a timeout; nothing can hang.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime};

use can_driver::errors::VCAN_HINT;
use can_driver::frame::node_filters;
use can_driver::protocol::*;
use can_driver::transport::socket::{interface_exists, interface_mtu};
use can_driver::{
    AxisIndex, FdMode, Frame, Message, MessageKind, NodeId, ReceiveFilter, RxEvent,
    SequenceTracker, SocketCanConfig, SocketCanTransport, Transport,
};

const IFACE: &str = "vcan0";
const RX_TIMEOUT: Duration = Duration::from_secs(2);

static BUS: Mutex<()> = Mutex::new(());

fn lock() -> MutexGuard<'static, ()> {
    BUS.lock().unwrap_or_else(|p| p.into_inner())
}

/// Prints a skip notice that the test harness does not capture (libtest captures only
/// the `print!` family), so it shows in a plain `cargo test` run.
fn notice(msg: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "{msg}");
}

fn required() -> bool {
    std::env::var("FLEXSTAGE_REQUIRE_VCAN").is_ok_and(|v| v == "1")
}

/// Whether `iface` exists; prints the skip message (or fails when vcan is required).
fn have(iface: &str) -> bool {
    if interface_exists(iface) {
        return true;
    }
    assert!(
        !required(),
        "FLEXSTAGE_REQUIRE_VCAN=1 but {iface} does not exist; {VCAN_HINT}"
    );
    notice(&format!("skipped: no {iface}"));
    false
}

/// The path of a can-utils tool; prints the skip message (or fails when required).
fn tool(name: &str) -> Option<PathBuf> {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join(name))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        assert!(
            !required(),
            "FLEXSTAGE_REQUIRE_VCAN=1 but {name} is not on PATH (Debian package can-utils)"
        );
        notice(&format!("skipped: no {name} (install can-utils)"));
    }
    found
}

macro_rules! need {
    ($iface:expr) => {
        if !have($iface) {
            return;
        }
    };
}

fn open(iface: &str, fd: FdMode, filters: Vec<ReceiveFilter>) -> SocketCanTransport {
    let mut cfg = SocketCanConfig::new(iface);
    cfg.fd = fd;
    cfg.filters = filters;
    SocketCanTransport::open_with(cfg).unwrap_or_else(|e| panic!("open {iface}: {e}"))
}

/// The next data frame within `timeout`; bus error events are printed and skipped.
fn next_frame(t: &dyn Transport, timeout: Duration) -> Option<Frame> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return None;
        }
        match t.recv_timeout(left).unwrap()?.event {
            RxEvent::Frame(f) => return Some(f),
            other => println!("(ignoring {other:?})"),
        }
    }
}

fn node(n: u8) -> NodeId {
    NodeId::new(n).unwrap()
}
fn axis(a: u8) -> AxisIndex {
    AxisIndex::new(a).unwrap()
}

fn classical_examples(n: NodeId) -> Vec<Message> {
    vec![
        Message::Nmt(Nmt {
            command: NmtCommand::Start,
            target: Some(n),
        }),
        Message::Sync(Sync {
            counter: Some(0xDE),
        }),
        Message::Emergency(Emergency {
            node: n,
            code: FaultCode::STROKE_LIMIT,
            error_register: ErrorRegister::new(0x81).unwrap(),
            axis: Some(axis(3)),
            data: 2_000_000_000,
        }),
        Message::AxisReading(AxisReading {
            node: n,
            axis: axis(5),
            seq: 200,
            statusword: Statusword::from_status(AxisStatus::from_bits(0x03)),
            applied_seq: 199,
            position_m: -1.234_567_891e-3,
        }),
        Message::AxisCommand(AxisCommand {
            node: n,
            axis: axis(1),
            seq: 17,
            voltage_v: -123.456_789,
            controlword: AxisCommand::ENABLE_OPERATION,
        }),
        // The controller's stop of a run.
        Message::Nmt(Nmt {
            command: NmtCommand::EnterPreOperational,
            target: Some(n),
        }),
        // SDO: an expedited download of 5000 Hz to 0x5000:00, and its answer.
        Message::SdoRequest(SdoFrame {
            node: n,
            data: [0x23, 0x00, 0x50, 0x00, 0x88, 0x13, 0x00, 0x00],
        }),
        Message::SdoResponse(SdoFrame {
            node: n,
            data: [0x60, 0x00, 0x50, 0x00, 0x00, 0x00, 0x00, 0x00],
        }),
        Message::Heartbeat(Heartbeat {
            node: n,
            state: NodeState::Operational,
        }),
    ]
}

fn fd_examples(n: NodeId) -> Vec<Message> {
    let mut samples = [None; can_driver::MAX_AXES];
    samples[0] = Some(AxisSample {
        status: AxisStatus::from_bits(0x01),
        position_m: 1e-6,
    });
    samples[4] = Some(AxisSample {
        status: AxisStatus::from_bits(0x83),
        position_m: -2e-3,
    });
    vec![
        Message::PackedReadings(PackedReadings {
            node: n,
            seq: 9,
            applied_seq: 8,
            samples,
        }),
        Message::PackedCommands(PackedCommands {
            node: n,
            seq: 10,
            voltages_v: [
                Some(1.0),
                Some(-2.0),
                None,
                Some(499.999_999),
                None,
                Some(0.0),
            ],
        }),
    ]
}

/// A CAN FD capable vcan: one with MTU 72; in the CI VM (FLEXSTAGE_REQUIRE_VCAN=1, root)
/// `vcan1` is switched to MTU 72 if needed.
fn fd_iface() -> Option<&'static str> {
    for i in ["vcan0", "vcan1"] {
        if interface_mtu(i) == Some(72) {
            return Some(i);
        }
    }
    if required() && interface_exists("vcan1") {
        let ip = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .status()
                .is_ok_and(|s| s.success())
        };
        let _ = ip(&["link", "set", "dev", "vcan1", "down"]);
        let set = std::fs::write("/sys/class/net/vcan1/mtu", "72").is_ok()
            || ip(&["link", "set", "dev", "vcan1", "mtu", "72"]);
        let _ = ip(&["link", "set", "dev", "vcan1", "up"]);
        if set && interface_mtu("vcan1") == Some(72) {
            return Some("vcan1");
        }
    }
    notice("skipped CAN FD part: no CAN FD capable vcan (ip link set vcan1 mtu 72)");
    None
}

#[test]
fn every_message_type_crosses_between_two_sockets() {
    let _g = lock();
    need!(IFACE);
    let n = node(1);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let rx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let mut kinds = Vec::new();
    for m in classical_examples(n) {
        tx.send_message(&m).unwrap();
        let f =
            next_frame(&rx, RX_TIMEOUT).unwrap_or_else(|| panic!("{:?} not received", m.kind()));
        assert_eq!(f, m.encode().unwrap(), "bytes changed on the way");
        let back = Message::decode(&f).unwrap();
        assert_eq!(back.encode().unwrap(), f);
        assert_eq!(back.kind(), m.kind());
        kinds.push(m.kind());
    }
    if let Some(fd_if) = fd_iface() {
        let tx = open(fd_if, FdMode::Require, vec![ReceiveFilter::accept_all()]);
        let rx = open(fd_if, FdMode::Require, vec![ReceiveFilter::accept_all()]);
        assert!(tx.supports_fd());
        for m in fd_examples(n) {
            tx.send_message(&m).unwrap();
            let f = next_frame(&rx, RX_TIMEOUT)
                .unwrap_or_else(|| panic!("{:?} not received", m.kind()));
            assert!(f.is_fd() && f.is_brs());
            assert_eq!(f, m.encode().unwrap(), "bytes changed on the way");
            assert_eq!(Message::decode(&f).unwrap().encode().unwrap(), f);
            kinds.push(m.kind());
        }
        // A classical message on the FD socket is still a classical frame.
        tx.send_message(&classical_examples(n)[1]).unwrap();
        let f = next_frame(&rx, RX_TIMEOUT).unwrap();
        assert!(!f.is_fd());
    } else {
        // The classical transport refuses CAN FD frames with a typed error.
        let e = tx.send_message(&fd_examples(n)[0]).unwrap_err();
        assert_eq!(e.kind(), can_driver::ErrorKind::FdUnsupported);
    }
    println!("crossed {IFACE}: {kinds:?}");
    let classical: Vec<_> = MessageKind::ALL.iter().filter(|k| !k.is_fd()).collect();
    assert!(classical.iter().all(|k| kinds.contains(k)));
}

#[test]
fn node_filter_drops_other_nodes() {
    let _g = lock();
    need!(IFACE);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let rx = open(IFACE, FdMode::Off, node_filters(&[node(5)]));
    let cmd = |n: u8, seq: u8| {
        Message::AxisCommand(AxisCommand {
            node: node(n),
            axis: axis(0),
            seq,
            voltage_v: 1.0,
            controlword: AxisCommand::ENABLE_OPERATION,
        })
    };
    // Other nodes' frames first, then ours: on a FIFO bus the first frame received must
    // be ours if the kernel filter works. Node 127 is no stage node: its heartbeat.
    for n in [4u8, 6, 7, 63] {
        tx.send_message(&cmd(n, 1)).unwrap();
    }
    tx.send(&Frame::new(can_driver::CanId::standard(0x77F).unwrap(), &[5, 0, 0, 0]).unwrap())
        .unwrap();
    tx.send(&Frame::new(can_driver::CanId::extended(0x205).unwrap(), &[0]).unwrap())
        .unwrap();
    tx.send_message(&cmd(5, 2)).unwrap();
    tx.send_message(&Message::Sync(Sync::PLAIN)).unwrap();
    let f = next_frame(&rx, RX_TIMEOUT).expect("node 5 frame");
    assert_eq!(f.id().raw(), 0x205);
    assert!(!f.id().is_extended());
    let f = next_frame(&rx, RX_TIMEOUT).expect("SYNC passes the broadcast filter");
    assert_eq!(f.id().raw(), 0x080);
    assert!(next_frame(&rx, Duration::from_millis(200)).is_none());
    // Changing the filters at run time works too.
    rx.set_filters(&node_filters(&[node(6)])).unwrap();
    tx.send_message(&cmd(5, 3)).unwrap();
    tx.send_message(&cmd(6, 3)).unwrap();
    assert_eq!(next_frame(&rx, RX_TIMEOUT).unwrap().id().raw(), 0x206);
}

#[test]
fn burst_of_10000_frames_loses_none_or_reports_the_loss() {
    const N: u32 = 10_000;
    let _g = lock();
    need!(IFACE);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let rx = open(IFACE, FdMode::Off, node_filters(&[node(9)]));
    let receiver = std::thread::spawn(move || {
        let mut tracker = SequenceTracker::new();
        let mut got: Vec<u32> = Vec::new();
        let mut undetected = Vec::new();
        while let Some(f) = next_frame(&rx, RX_TIMEOUT) {
            let Ok(Message::AxisCommand(c)) = Message::decode(&f) else {
                continue;
            };
            // The voltage carries the frame index (1 µV per index): independent truth.
            let index = (c.voltage_v / VOLTAGE_LSB_V).round() as u32;
            let outcome = tracker.observe(c.seq);
            if let Some(&prev) = got.last() {
                let true_gap = index.wrapping_sub(prev).wrapping_sub(1);
                // An 8-bit counter cannot see a loss of a multiple of 256 frames.
                let detectable = !true_gap.is_multiple_of(256);
                if detectable && matches!(outcome, Ok(can_driver::SeqStatus::InOrder)) {
                    undetected.push((prev, index));
                }
            }
            got.push(index);
            if index == N - 1 {
                break;
            }
        }
        (got, tracker.stats(), undetected)
    });
    let t0 = Instant::now();
    for i in 0..N {
        let m = Message::AxisCommand(AxisCommand {
            node: node(9),
            axis: axis(0),
            seq: i as u8,
            voltage_v: f64::from(i) * VOLTAGE_LSB_V,
            controlword: AxisCommand::ENABLE_OPERATION,
        });
        tx.send_message(&m).unwrap();
    }
    let send_s = t0.elapsed().as_secs_f64();
    let (got, stats, undetected) = receiver.join().unwrap();
    let first = *got.first().expect("received nothing");
    let last = *got.last().unwrap();
    let lost_inside = u64::from(last - first + 1) - got.len() as u64;
    let lost_edges = u64::from(first) + u64::from(N - 1 - last);
    let largest_gap = got.windows(2).map(|w| w[1] - w[0] - 1).max().unwrap_or(0);
    println!(
        "burst: sent {N} in {send_s:.3} s, received {}, lost {} ({lost_inside} between received frames, largest gap {largest_gap}; {lost_edges} at the ends); sequence tracker: {stats:?}",
        got.len(),
        lost_inside + lost_edges,
    );
    assert!(
        got.windows(2).all(|w| w[0] < w[1]),
        "reordered or duplicated"
    );
    assert!(
        undetected.is_empty(),
        "losses not flagged by sequence numbers: {undetected:?}"
    );
    if largest_gap < 128 {
        // Every gap is within the counter's window: the tracker counts the loss exactly.
        assert_eq!(stats.missed, lost_inside);
    }
    assert_eq!(stats.received, got.len() as u64);
}

#[test]
fn error_frames_on_and_kernel_timestamps_do_not_break_reception() {
    let _g = lock();
    need!(IFACE);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let mut cfg = SocketCanConfig::new(IFACE);
    cfg.fd = FdMode::Off;
    cfg.error_mask = can_driver::transport::bus_error::ERR_MASK_ALL;
    cfg.kernel_timestamps = true;
    let rx = SocketCanTransport::open_with(cfg).unwrap();
    let before = SystemTime::now();
    let m = classical_examples(node(2))[3];
    tx.send_message(&m).unwrap();
    let r = rx.recv_timeout(RX_TIMEOUT).unwrap().expect("frame");
    assert_eq!(r.frame().copied(), Some(m.encode().unwrap()));
    if rx.kernel_timestamps() {
        let k = r.kernel_time.expect("kernel timestamp");
        let age = k.duration_since(before).unwrap_or_default();
        assert!(
            age < Duration::from_secs(1),
            "kernel timestamp {age:?} after send"
        );
    } else {
        println!("note: kernel refused SO_TIMESTAMPNS; monotonic timestamps only");
    }
    assert!(r.timestamp <= rx.now());
    // Non-blocking receive: nothing waiting, then one frame.
    assert!(rx.try_recv().unwrap().is_none());
    tx.send_message(&m).unwrap();
    let deadline = Instant::now() + RX_TIMEOUT;
    let got = loop {
        if let Some(r) = rx.try_recv().unwrap() {
            break Some(r);
        }
        if Instant::now() > deadline {
            break None;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(
        got.and_then(|r| r.frame().copied()),
        Some(m.encode().unwrap())
    );
}

fn wait_child(mut child: Child, timeout: Duration) -> Option<String> {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => {
                let mut out = String::new();
                if let Some(mut s) = child.stdout.take() {
                    let _ = s.read_to_string(&mut out);
                }
                return Some(out);
            }
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
        }
    }
}

#[test]
fn cansend_frame_is_decoded_by_the_driver() {
    let _g = lock();
    need!(IFACE);
    let Some(cansend) = tool("cansend") else {
        return;
    };
    let rx = open(IFACE, FdMode::Off, node_filters(&[node(1)]));
    // Documented layout: axis 2's AXIS_COMMAND is RPDO3, node 1 = id 0x401; 12.345678 V =
    // 12_345_678 µV = 0x00BC614E little-endian, seq 7, controlword 0x000F.
    let status = Command::new(&cansend)
        .args([IFACE, "401#4E61BC00070F00"])
        .status()
        .expect("run cansend");
    assert!(status.success());
    let f = next_frame(&rx, RX_TIMEOUT).expect("frame from cansend");
    let Message::AxisCommand(c) = Message::decode(&f).unwrap() else {
        panic!("{f}")
    };
    assert_eq!((c.node.get(), c.axis.get(), c.seq), (1, 2, 7));
    assert_eq!(c.controlword, 0x000F);
    assert!((c.voltage_v - 12.345_678).abs() < 1e-9);
    if let Some(fd_if) = fd_iface() {
        let rx = open(fd_if, FdMode::Require, node_filters(&[node(1)]));
        // PACKED_COMMANDS node 1 (0x441): seq 3, mask axis 0, axis 0 = 1 µV; 32 bytes.
        let mut hex = String::from("0301000001000000");
        hex.push_str(&"00".repeat(24));
        let status = Command::new(&cansend)
            .args([fd_if, &format!("441##1{hex}")])
            .status()
            .expect("run cansend");
        assert!(status.success());
        let f = next_frame(&rx, RX_TIMEOUT).expect("FD frame from cansend");
        let Message::PackedCommands(p) = Message::decode(&f).unwrap() else {
            panic!("{f}")
        };
        assert_eq!(p.seq, 3);
        assert!(p.voltages_v[0].is_some_and(|v| (v - 1e-6).abs() < 1e-12));
        assert!(p.voltages_v[1..].iter().all(Option::is_none));
    }
}

fn candump_once(iface: &str, filter: &str, send: &dyn Fn()) -> String {
    let candump = tool("candump").expect("checked by caller");
    let child = Command::new(candump)
        .args(["-L", "-n", "1", &format!("{iface},{filter}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn candump");
    // candump needs a moment to bind; resend until it has caught one frame.
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut child = Some(child);
    while Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
        send();
        let c = child.as_mut().unwrap();
        if let Ok(Some(_)) = c.try_wait() {
            break;
        }
    }
    wait_child(child.take().unwrap(), Duration::from_secs(1))
        .expect("candump printed nothing within 5 s")
}

#[test]
fn driver_frame_shows_in_candump_with_documented_bytes() {
    let _g = lock();
    need!(IFACE);
    if tool("candump").is_none() {
        return;
    }
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    // Axis 5's AXIS_READING is TPDO6, node 1 = id 0x2C1: statusword 0x0737 (Operation
    // enabled, sensor valid), 1.5 µm = 1_500_000 pm = 0x0016E360 little-endian, seq 16,
    // applied 15.
    let m = Message::AxisReading(AxisReading {
        node: node(1),
        axis: axis(5),
        seq: 16,
        statusword: Statusword(0x0737),
        applied_seq: 15,
        position_m: 1.5e-6,
    });
    let out = candump_once(IFACE, "2C1:7FF", &|| tx.send_message(&m).unwrap());
    println!("candump: {}", out.trim());
    // candump -L: "(seconds.micros) vcan0 2C1#370760E31600100F"
    let fields: Vec<&str> = out.split_whitespace().collect();
    assert_eq!(fields.get(1), Some(&IFACE), "{out}");
    assert_eq!(fields.get(2), Some(&"2C1#370760E31600100F"), "{out}");
    if let Some(fd_if) = fd_iface() {
        let tx = open(fd_if, FdMode::Require, vec![ReceiveFilter::accept_all()]);
        let m = Message::PackedCommands(PackedCommands {
            node: node(1),
            seq: 3,
            voltages_v: [Some(1e-6), None, None, None, None, None],
        });
        let out = candump_once(fd_if, "441:7FF", &|| tx.send_message(&m).unwrap());
        println!("candump: {}", out.trim());
        // candump prints CAN FD as ID##<flags nibble><data>; the flags nibble has BRS
        // (bit 0) set, and FDF (bit 2) too on kernels that mark CAN FD frames.
        let field = out.split_whitespace().nth(2).unwrap_or_default().to_owned();
        let (id, rest) = field.split_once("##").unwrap_or_else(|| panic!("{out}"));
        assert_eq!(id, "441", "{out}");
        let flags = u8::from_str_radix(&rest[..1], 16).unwrap();
        assert_eq!(flags & 1, 1, "BRS: {out}");
        let want = format!("{}{}", "0301000001000000", "00".repeat(24));
        assert_eq!(&rest[1..], want, "{out}");
    }
}

#[test]
fn monitor_decodes_live_traffic() {
    let _g = lock();
    need!(IFACE);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let rx = open(IFACE, FdMode::Off, node_filters(&[node(3)]));
    let sender = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(100));
        for seq in [0u8, 1, 4] {
            tx.send_message(&Message::AxisCommand(AxisCommand {
                node: node(3),
                axis: axis(0),
                seq,
                voltage_v: 2.5,
                controlword: AxisCommand::ENABLE_OPERATION,
            }))
            .unwrap();
        }
    });
    let mut out = Vec::new();
    let opts = can_driver::monitor::MonitorOptions {
        max_frames: Some(3),
        duration: Some(Duration::from_secs(5)),
        stop: None,
    };
    let s = can_driver::monitor::run(&rx, &opts, &mut out).unwrap();
    sender.join().unwrap();
    let text = String::from_utf8(out).unwrap();
    print!("{text}");
    assert_eq!(s.received, 3);
    assert_eq!(s.missed, 2);
    assert!(text.contains("AXIS_COMMAND node 3 axis 0 seq 0 voltage +2.500000 V"));
    assert!(text.contains("sequence gap: expected 2, got 4 (2 frames missing)"));
}

#[test]
fn recv_timeout_waits_its_timeout_and_no_longer() {
    let _g = lock();
    need!(IFACE);
    // A filter that matches nothing on the test bus: only the timeout can end the wait.
    let rx = open(IFACE, FdMode::Off, vec![]);
    for wait in [Duration::from_millis(30), Duration::from_millis(120)] {
        let t0 = Instant::now();
        assert!(rx.recv_timeout(wait).unwrap().is_none());
        let took = t0.elapsed();
        println!("recv_timeout({wait:?}) returned None after {took:?}");
        assert!(took >= wait, "returned early: {took:?} < {wait:?}");
        assert!(took < wait + Duration::from_millis(500), "{took:?}");
    }
    // Below a scheduler tick as well: SO_RCVTIMEO alone counts in ticks and waited about
    // 8 ms for any of these on a HZ=250 kernel; the wait is ppoll's high-resolution timer.
    for wait in [Duration::from_micros(300), Duration::from_millis(2)] {
        let mut took: Vec<Duration> = (0..11)
            .map(|_| {
                let t0 = Instant::now();
                assert!(rx.recv_timeout(wait).unwrap().is_none());
                t0.elapsed()
            })
            .collect();
        took.sort();
        println!(
            "recv_timeout({wait:?}): min {:?}, median {:?}, max {:?}",
            took[0], took[5], took[10]
        );
        assert!(took[0] >= wait, "returned early: {:?} < {wait:?}", took[0]);
        assert!(took[5] < wait + Duration::from_millis(2), "{:?}", took[5]);
    }
    // A zero timeout never waits.
    let t0 = Instant::now();
    assert!(rx.recv_timeout(Duration::ZERO).unwrap().is_none());
    assert!(rx.try_recv().unwrap().is_none());
    assert!(t0.elapsed() < Duration::from_millis(100));
}

#[cfg(feature = "tokio")]
#[test]
fn blocking_calls_inside_an_async_runtime() {
    let _g = lock();
    need!(IFACE);
    let tx = open(IFACE, FdMode::Off, vec![ReceiveFilter::accept_all()]);
    let rx = open(IFACE, FdMode::Off, node_filters(&[node(4)]));
    let m = classical_examples(node(4))[4];
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        // recv_timeout would block the runtime's thread: refused with a typed error.
        let e = rx.recv_timeout(RX_TIMEOUT).unwrap_err();
        assert_eq!(e.kind(), can_driver::ErrorKind::InsideAsyncRuntime);
        // send does not wait inside a runtime; with room in the queue it just sends.
        tx.send_message(&m).unwrap();
    });
    let f = next_frame(&rx, RX_TIMEOUT).expect("frame sent from inside the runtime");
    assert_eq!(f, m.encode().unwrap());
}

#[cfg(feature = "tokio")]
#[test]
fn async_transport_crosses_with_the_blocking_one() {
    let _g = lock();
    need!(IFACE);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async_crossing());
}

#[cfg(feature = "tokio")]
async fn async_crossing() {
    use can_driver::AsyncSocketCanTransport;
    let mut cfg = SocketCanConfig::new(IFACE);
    cfg.fd = FdMode::Off;
    cfg.filters = node_filters(&[node(6)]);
    let a = AsyncSocketCanTransport::open_with(cfg).unwrap();
    assert!(!a.supports_fd());
    let b = open(IFACE, FdMode::Off, node_filters(&[node(6)]));
    let m = Message::AxisCommand(AxisCommand {
        node: node(6),
        axis: axis(2),
        seq: 33,
        voltage_v: 4.5,
        controlword: AxisCommand::ENABLE_OPERATION,
    });
    // Blocking → async, with kernel timestamp.
    let before = SystemTime::now();
    b.send_message(&m).unwrap();
    let r = tokio::time::timeout(RX_TIMEOUT, a.recv())
        .await
        .expect("async recv timed out")
        .unwrap();
    assert_eq!(r.frame().copied(), Some(m.encode().unwrap()));
    if a.kernel_timestamps() {
        let k = r.kernel_time.expect("kernel timestamp");
        assert!(k.duration_since(before).unwrap_or_default() < Duration::from_secs(1));
    }
    assert!(r.timestamp <= a.now());
    assert!(a.try_recv().unwrap().is_none());
    // Async → blocking. The blocking transport runs on a plain thread: every thread of a
    // tokio runtime, `spawn_blocking` ones included, counts as async context for it.
    let reply = Message::AxisReading(AxisReading {
        node: node(6),
        axis: axis(2),
        seq: 33,
        statusword: Statusword::from_status(AxisStatus::from_bits(0x01)),
        applied_seq: 33,
        position_m: 2e-6,
    });
    a.send_message(&reply).await.unwrap();
    let got = std::thread::spawn(move || next_frame(&b, RX_TIMEOUT))
        .join()
        .unwrap()
        .expect("frame from the async transport");
    assert_eq!(got, reply.encode().unwrap());
    // Filters at run time, and CAN FD frames refused on a classical socket.
    a.set_filters(&node_filters(&[node(7)])).unwrap();
    let e = a.send_message(&fd_examples(node(6))[0]).await.unwrap_err();
    assert_eq!(e.kind(), can_driver::ErrorKind::FdUnsupported);
    if let Some(fd_if) = fd_iface() {
        let a = AsyncSocketCanTransport::open_with({
            let mut c = SocketCanConfig::new(fd_if);
            c.fd = FdMode::Require;
            c
        })
        .unwrap();
        let b = open(fd_if, FdMode::Require, vec![ReceiveFilter::accept_all()]);
        let m = fd_examples(node(6))[1];
        b.send_message(&m).unwrap();
        let r = tokio::time::timeout(RX_TIMEOUT, a.recv())
            .await
            .expect("async FD recv timed out")
            .unwrap();
        assert_eq!(r.frame().copied(), Some(m.encode().unwrap()));
    }
}
