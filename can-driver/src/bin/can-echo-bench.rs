//! Round-trip latency over a SocketCAN interface: the driver's echo against a raw
//! socket echo of the same frames, in one run.
//!
//! ```text
//! can-echo-bench [--iface vcan0] [--count 20000] [--block 500] [--allow-skip]
//! ```
//!
//! A client (a plain blocking `socketcan::CanSocket`) sends AXIS_COMMAND frames and
//! waits for each reply. Three echo servers run at once, on their own threads:
//!
//! * **driver**: `SocketCanTransport::recv_timeout` → `Message::decode` → build an
//!   AXIS_READING with the same sequence number → `Message::encode` → `Transport::send`
//!   (node 1: 0x201 in, 0x181 out);
//! * **raw**: a plain blocking `socketcan::CanSocket` that reads and writes the same
//!   bytes back under the reply id, without decoding (node 2: 0x202 in, 0x182 out);
//! * **driver, busy-poll**: the driver echo with `SocketCanConfig::busy_poll` = 1 ms
//!   (node 3: 0x203 in, 0x183 out).
//!
//! The client alternates blocks of `--block` round trips between the servers, so both see
//! the same machine conditions, and prints p50 / p99 / max and the ratio.
//! Without the interface nothing is measured: it says so (`skipped: no vcan0`, and how to
//! create it) on stderr and exits with status 77, so a script cannot mistake a skip for a
//! measurement. With `--allow-skip` (for callers that run it where vcan may be missing) it
//! prints the same line on stdout and exits 0 — unless `FLEXSTAGE_REQUIRE_VCAN=1` (as in the CI
//! VM), which makes a missing interface a failure (status 1) whatever the flags.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use can_driver::protocol::{AxisCommand, AxisReading, AxisStatus, Statusword};
use can_driver::transport::socket::interface_exists;
use can_driver::{
    AxisIndex, FdMode, Message, MessageKind, NodeId, ReceiveFilter, SocketCanConfig,
    SocketCanTransport, Transport,
};
use socketcan::{
    CanDataFrame, CanFilter, CanFrame, EmbeddedFrame, Frame as _, Socket, SocketOptions, StandardId,
};

struct Args {
    iface: String,
    count: usize,
    block: usize,
    allow_skip: bool,
}

/// Exit status of a skipped run (no interface, `--allow-skip` not given); 77 is the
/// conventional "skipped" status of automake-style test drivers.
const SKIPPED: u8 = 77;

const USAGE: &str =
    "usage: can-echo-bench [--iface vcan0] [--count 20000] [--block 500] [--allow-skip]";

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        iface: "vcan0".into(),
        count: 20_000,
        block: 500,
        allow_skip: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut v = || it.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--iface" => a.iface = v()?,
            "--count" => a.count = v()?.parse().map_err(|e| format!("--count: {e}"))?,
            "--block" => a.block = v()?.parse().map_err(|e| format!("--block: {e}"))?,
            "--allow-skip" => a.allow_skip = true,
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if a.count == 0 || a.block == 0 {
        return Err("--count and --block must be positive".into());
    }
    Ok(a)
}

fn sid(raw: u16) -> Result<StandardId, String> {
    StandardId::new(raw).ok_or(format!("bad id {raw:#x}"))
}

fn driver_echo(
    iface: &str,
    node: u8,
    busy_poll: Duration,
    kernel_timestamps: bool,
    stop: Arc<AtomicBool>,
    ready: std::sync::mpsc::Sender<()>,
) -> Result<u64, String> {
    let mut cfg = SocketCanConfig::new(iface);
    cfg.fd = FdMode::Off;
    cfg.busy_poll = busy_poll;
    cfg.kernel_timestamps = kernel_timestamps;
    cfg.filters = vec![ReceiveFilter::exact(
        can_driver::CanId::standard(0x200 + u16::from(node)).ok_or("id")?,
    )];
    let t = SocketCanTransport::open_with(cfg).map_err(|e| e.to_string())?;
    let _ = ready.send(());
    let mut n = 0;
    while !stop.load(Ordering::Relaxed) {
        let Some(rx) = t
            .recv_timeout(Duration::from_millis(100))
            .map_err(|e| e.to_string())?
        else {
            continue;
        };
        let Some(f) = rx.frame() else { continue };
        if let Ok(Message::AxisCommand(c)) = Message::decode(f) {
            let reply = Message::AxisReading(AxisReading {
                node: c.node,
                axis: c.axis,
                seq: c.seq,
                statusword: Statusword::from_status(AxisStatus::from_bits(
                    AxisStatus::SENSOR_VALID | AxisStatus::OUTPUT_ENABLED,
                )),
                applied_seq: c.seq,
                position_m: c.voltage_v * 1e-6,
            });
            t.send_message(&reply).map_err(|e| e.to_string())?;
            n += 1;
        }
    }
    Ok(n)
}

fn raw_echo(
    iface: &str,
    node: u8,
    stop: Arc<AtomicBool>,
    ready: std::sync::mpsc::Sender<()>,
) -> Result<u64, String> {
    let s = socketcan::CanSocket::open(iface).map_err(|e| e.to_string())?;
    s.set_filters(&[CanFilter::new(0x200 + u32::from(node), 0x7FF)])
        .map_err(|e| e.to_string())?;
    s.set_read_timeout(Duration::from_millis(100))
        .map_err(|e| e.to_string())?;
    let reply_id = sid(0x180 + u16::from(node))?;
    let _ = ready.send(());
    let mut n = 0;
    while !stop.load(Ordering::Relaxed) {
        match s.read_frame() {
            Ok(CanFrame::Data(d)) => {
                let out = CanDataFrame::new(reply_id, d.data()).ok_or("frame")?;
                s.write_frame(&out).map_err(|e| e.to_string())?;
                n += 1;
            }
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(n)
}

/// The sequence number of a reply: byte 6 of an AXIS_READING (the driver echoes), byte 4 of
/// the AXIS_COMMAND the raw echo sends back as it came.
fn reply_seq(data: &[u8]) -> Option<u8> {
    match data.len() {
        8 => data.get(6).copied(),
        _ => data.get(4).copied(),
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The echo servers: node (request id 0x200 + node, axis 0's RPDO1; reply 0x180 + node, its TPDO1)
/// and kind.
const SERVERS: [(u8, &str); 3] = [
    (1, "driver (recv, decode, encode, send)"),
    (2, "raw socket (read, write)"),
    (3, "driver, busy_poll 1 ms"),
];
const RAW: usize = 1;

fn run(a: &Args) -> Result<(), String> {
    let stop = Arc::new(AtomicBool::new(false));
    let (rtx, rrx) = std::sync::mpsc::channel();
    let mut servers = Vec::new();
    for (i, (node, _)) in SERVERS.iter().enumerate() {
        let (iface, stop, r, node) = (a.iface.clone(), stop.clone(), rtx.clone(), *node);
        servers.push(std::thread::spawn(move || match i {
            RAW => raw_echo(&iface, node, stop, r),
            0 => driver_echo(&iface, node, Duration::ZERO, true, stop, r),
            _ => driver_echo(&iface, node, Duration::from_millis(1), true, stop, r),
        }));
    }
    drop(rtx);
    for _ in 0..SERVERS.len() {
        rrx.recv_timeout(Duration::from_secs(5))
            .map_err(|_| "echo server did not start")?;
    }
    let client = socketcan::CanSocket::open(&a.iface).map_err(|e| e.to_string())?;
    client
        .set_filters(&[CanFilter::new(0x180, 0x7F0)])
        .map_err(|e| e.to_string())?;
    client
        .set_read_timeout(Duration::from_millis(500))
        .map_err(|e| e.to_string())?;
    let axis = AxisIndex::new(0).ok_or("axis")?;
    let n = SERVERS.len();
    let mut rtt: Vec<Vec<f64>> = (0..n).map(|_| Vec::with_capacity(a.count)).collect();
    let mut lost = vec![0usize; n];
    let mut done = vec![0usize; n];
    let warmup = a.block.min(200);
    let total = a.count + warmup;
    let mut which = 0usize;
    let mut seq = 0u8;
    while done.iter().any(|d| *d < total) {
        let node = NodeId::new(SERVERS[which].0).ok_or("node")?;
        for _ in 0..a.block {
            if done[which] >= total {
                break;
            }
            seq = seq.wrapping_add(1);
            // The same payload for every server: an AXIS_COMMAND as the driver encodes it.
            let cmd = Message::AxisCommand(AxisCommand {
                node,
                axis,
                seq,
                voltage_v: 1.25,
                controlword: AxisCommand::ENABLE_OPERATION,
            })
            .encode()
            .map_err(|e| e.to_string())?;
            let out_id = MessageKind::AxisCommand.axis_can_id(node, axis).raw() as u16;
            let back_id = MessageKind::AxisReading.axis_can_id(node, axis).raw();
            let frame = CanDataFrame::new(sid(out_id)?, cmd.data()).ok_or("frame")?;
            let t0 = Instant::now();
            client.write_frame(&frame).map_err(|e| e.to_string())?;
            let ok = loop {
                match client.read_frame() {
                    Ok(CanFrame::Data(d))
                        if d.raw_id() == back_id && reply_seq(d.data()) == Some(seq) =>
                    {
                        break true;
                    }
                    Ok(_) => continue,
                    Err(_) => break false,
                }
            };
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            if ok {
                if done[which] >= warmup {
                    rtt[which].push(dt);
                }
            } else {
                lost[which] += 1;
            }
            done[which] += 1;
        }
        which = (which + 1) % n;
    }
    stop.store(true, Ordering::Relaxed);
    for s in servers {
        match s.join() {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(format!("echo server: {e}")),
            Err(_) => return Err("echo server panicked".into()),
        }
    }
    let mut stats = Vec::new();
    for v in &mut rtt {
        v.sort_by(f64::total_cmp);
        stats.push((
            percentile(v, 0.5),
            percentile(v, 0.99),
            v.last().copied().unwrap_or(f64::NAN),
        ));
    }
    println!(
        "round trip over {} ({} per server after {warmup} warm-up, in alternating blocks of {}):",
        a.iface, a.count, a.block
    );
    println!(
        "{:<38} {:>10} {:>10} {:>10} {:>6} {:>10} {:>10}",
        "echo", "p50 us", "p99 us", "max us", "lost", "p50/raw", "p99/raw"
    );
    for (i, (_, name)) in SERVERS.iter().enumerate() {
        println!(
            "{:<38} {:>10.1} {:>10.1} {:>10.1} {:>6} {:>9.2}x {:>9.2}x",
            name,
            stats[i].0,
            stats[i].1,
            stats[i].2,
            lost[i],
            stats[i].0 / stats[RAW].0,
            stats[i].1 / stats[RAW].1
        );
    }
    let r50 = stats[0].0 / stats[RAW].0;
    println!(
        "driver/raw p50 ratio {r50:.2}x (goal <= 1.30x): {}",
        if r50 <= 1.3 { "met" } else { "NOT met" }
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let required = std::env::var("FLEXSTAGE_REQUIRE_VCAN").is_ok_and(|v| v == "1");
    if !interface_exists(&args.iface) {
        let hint = can_driver::errors::VCAN_HINT;
        let iface = &args.iface;
        if required {
            eprintln!(
                "can-echo-bench: FLEXSTAGE_REQUIRE_VCAN=1 but there is no {iface}, nothing \
                 measured ({hint})"
            );
            return ExitCode::FAILURE;
        }
        if args.allow_skip {
            println!("skipped: no {iface} ({hint})");
            return ExitCode::SUCCESS;
        }
        eprintln!(
            "can-echo-bench: skipped: no {iface}, nothing measured ({hint}); exit status \
             {SKIPPED}. Pass --allow-skip to exit 0 where the interface may be missing."
        );
        return ExitCode::from(SKIPPED);
    }
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("can-echo-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
