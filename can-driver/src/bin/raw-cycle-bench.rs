//! The controller's cycle latency against a raw socket doing the same cycle.
//!
//! ```text
//! raw-cycle-bench respond --iface vcan1 [--node 1] [--rate 1000] [--cycles 1000] [--warmup 0]
//! raw-cycle-bench wire [--node 1] CAPTURE.log...
//! ```
//!
//! **respond**: the reference for `flexstage run`'s latency. One plain blocking
//! `socketcan::CanFdSocket`, no driver, no decoding, runs the controller's cycle against a
//! stage node (`flexstage sim --start-operational --packed-readings`), paced as the runtime
//! paces (a start over a period late re-phases the schedule). Per cycle k: sleep to the
//! boundary, drop what arrived since the last deadline (stale), write SYNC(k), read until
//! the node's PACKED_READINGS frame (id `0x3C0 + node`, kernel filter) of cycle k arrives or
//! 0.8 of the period has passed (the runtime's deadline), and write a PACKED_COMMANDS frame
//! (id `0x440 + node`, seq k, a fixed payload encoded once) at once. It waits as the driver
//! does: `ppoll` for what is left until the deadline, then the read. A reading's cycle comes
//! from its seq (byte 0) as in the runtime: the first reading fixes the offset, and one that
//! maps to a cycle not yet started fixes it again. It times the interval the controller
//! times: from right after the read returned to right after the write returned, on the
//! monotonic clock. It first sends NMT start to the node; the node's axes are not enabled,
//! so it ignores the commands. Prints
//! `raw-self n=… missed=… late=… stale=… overruns=… p50_us=… p99_us=… max_us=…`; fails when
//! fewer than a tenth of the cycles (or 20) got their reading (a broken measurement).
//!
//! **wire**: the same interval for any responder, seen from the bus. Reads `candump -L`
//! captures (kernel receive timestamps, µs; several are pooled) and pairs, per cycle, the
//! SYNC, the node's last reading frame after it and the first command frame after that:
//! SYNC → reading is the node's answer time, reading → command the responder's. Prints
//! `wire syncs=… readings=… commands=… pairs=… p50_us=… p99_us=… max_us=…
//! sync_reading_p50_us=… sync_reading_p99_us=…`; fails without pairs.

use std::io::BufRead;
use std::os::fd::AsFd;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use can_driver::protocol::PackedCommands;
use can_driver::transport::socket::{CANFD_MTU, interface_exists, interface_mtu};
use can_driver::{MAX_AXES, Message, MessageKind, NodeId};
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, CanFilter, EmbeddedFrame, Frame as _,
    Socket, SocketOptions, StandardId,
};

const USAGE: &str = "usage: raw-cycle-bench respond --iface IFACE [--node 1] [--rate 1000] \
                     [--cycles 1000] [--warmup 0]\n       raw-cycle-bench wire [--node 1] CAPTURE.log...";

/// Ids of the cycle's frames (see can-driver's protocol table).
// The protocol's COB-ID bases, from the driver's table (the responder itself does not decode).
const SYNC_ID: u32 = MessageKind::Sync.base() as u32;
const NMT_ID: u32 = MessageKind::Nmt.base() as u32;
const PACKED_READINGS: u32 = MessageKind::PackedReadings.base() as u32;
const PACKED_COMMANDS: u32 = MessageKind::PackedCommands.base() as u32;

struct Args {
    mode: String,
    iface: String,
    node: u8,
    rate_hz: f64,
    cycles: usize,
    warmup: usize,
    captures: Vec<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mode = it.next().ok_or(USAGE)?;
    if mode != "respond" && mode != "wire" {
        return Err(USAGE.into());
    }
    let mut a = Args {
        mode,
        iface: String::new(),
        node: 1,
        rate_hz: 1000.0,
        cycles: 1000,
        warmup: 0,
        captures: Vec::new(),
    };
    while let Some(k) = it.next() {
        let mut v = || it.next().ok_or(format!("{k} needs a value"));
        match k.as_str() {
            "--iface" => a.iface = v()?,
            "--node" => a.node = v()?.parse().map_err(|e| format!("--node: {e}"))?,
            "--rate" => a.rate_hz = v()?.parse().map_err(|e| format!("--rate: {e}"))?,
            "--cycles" => a.cycles = v()?.parse().map_err(|e| format!("--cycles: {e}"))?,
            "--warmup" => a.warmup = v()?.parse().map_err(|e| format!("--warmup: {e}"))?,
            "-h" | "--help" => return Err(USAGE.into()),
            p if !p.starts_with('-') && a.mode == "wire" => a.captures.push(p.into()),
            other => return Err(format!("unknown argument {other}\n{USAGE}")),
        }
    }
    NodeId::new(a.node).ok_or(format!("--node {} is outside 1..=127", a.node))?;
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0) || a.cycles == 0 {
        return Err("--rate and --cycles must be positive".into());
    }
    if a.mode == "respond" && a.iface.is_empty() {
        return Err(format!("respond needs --iface\n{USAGE}"));
    }
    if a.mode == "wire" && a.captures.is_empty() {
        return Err(format!("wire needs a candump -L capture\n{USAGE}"));
    }
    Ok(a)
}

/// Nearest-rank percentile of sorted values (NaN when empty).
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

fn sid(raw: u32) -> Result<StandardId, String> {
    u16::try_from(raw)
        .ok()
        .and_then(StandardId::new)
        .ok_or(format!("bad id {raw:#x}"))
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

fn respond(a: &Args) -> Result<(), String> {
    if !interface_exists(&a.iface) {
        return Err(format!("no interface {}", a.iface));
    }
    if interface_mtu(&a.iface) != Some(CANFD_MTU) {
        return Err(format!(
            "{} is not CAN FD capable (ip link set {} mtu 72)",
            a.iface, a.iface
        ));
    }
    let node = u32::from(a.node);
    let s = CanFdSocket::open(&a.iface).map_err(|e| format!("{}: {e}", a.iface))?;
    s.set_filters(&[CanFilter::new(PACKED_READINGS + node, 0x7FF)])
        .map_err(|e| e.to_string())?;
    let period = Duration::from_secs_f64(1.0 / a.rate_hz);
    let deadline_after = period.mul_f64(0.8);
    // Only a guard: ppoll said a frame is there before every blocking read.
    s.set_read_timeout(period).map_err(|e| e.to_string())?;
    // The command payload, encoded once: 25 V (the shipped stage's rest) on three axes.
    let mut voltages_v = [None; MAX_AXES];
    for v in voltages_v.iter_mut().take(3) {
        *v = Some(25.0);
    }
    let template = Message::PackedCommands(PackedCommands {
        node: NodeId::new(a.node).ok_or("node")?,
        seq: 0,
        voltages_v,
    })
    .encode()
    .map_err(|e| e.to_string())?;
    let mut payload = template.data().to_vec();
    let flags = if template.is_brs() {
        FdFlags::BRS
    } else {
        FdFlags::empty()
    };
    let cmd_id = sid(PACKED_COMMANDS + node)?;
    let sync_id = sid(SYNC_ID)?;
    // As every CANopen master: NMT start of the node first (a run's stop leaves it
    // pre-operational, where it sends no readings). Its heartbeat is filtered out.
    let start = CanDataFrame::new(sid(NMT_ID)?, &[0x01, a.node]).ok_or("NMT frame")?;
    s.write_frame(&start)
        .map_err(|e| format!("writing NMT start: {e}"))?;

    let total = a.warmup + a.cycles;
    let mut latency_us = Vec::with_capacity(a.cycles);
    let mut missed = 0usize;
    let mut late = 0usize;
    let mut stale = 0usize;
    let mut offset: Option<u8> = None;
    let mut overruns = 0usize;
    let mut boundary = Instant::now() + period;
    for k in 0..total {
        if k > 0 {
            boundary += period;
        }
        let now = Instant::now();
        if now < boundary {
            std::thread::sleep(boundary - now);
        }
        // As the runtime's real-time loop: a start over a period late re-phases the schedule.
        let start = Instant::now();
        if start.saturating_duration_since(boundary) > period {
            overruns += 1;
            boundary = start;
        }
        // As the runtime's begin_cycle: what arrived since the last deadline is stale.
        s.set_nonblocking(true).map_err(|e| e.to_string())?;
        loop {
            match s.read_frame() {
                Ok(_) => stale += 1,
                Err(e) if is_timeout(&e) => break,
                Err(e) => return Err(format!("reading: {e}")),
            }
        }
        s.set_nonblocking(false).map_err(|e| e.to_string())?;
        // CiA 301's SYNC without counter, as the controller sends it.
        let sync = CanDataFrame::new(sync_id, &[]).ok_or("SYNC frame")?;
        s.write_frame(&sync)
            .map_err(|e| format!("writing SYNC: {e}"))?;
        let deadline = boundary + deadline_after;
        let got = loop {
            let now = Instant::now();
            if now >= deadline {
                break None;
            }
            // As the driver does: ppoll for what is left until the deadline, then the read.
            let mut fds = [PollFd::new(s.as_fd(), PollFlags::POLLIN)];
            match ppoll(
                &mut fds,
                Some(TimeSpec::from_duration(deadline - now)),
                None,
            ) {
                Ok(0) | Err(nix::errno::Errno::EINTR) => continue,
                Ok(_) => {}
                Err(e) => return Err(format!("waiting for a frame: {e}")),
            }
            match s.read_frame() {
                Ok(CanAnyFrame::Fd(f)) if f.raw_id() == PACKED_READINGS + node => {
                    let rx_at = Instant::now();
                    // Byte 0 is the node's packed seq. As in the runtime: the first one fixes
                    // its offset to k, and one that maps to a cycle not yet started (up to 6
                    // ahead: the first reading was late) fixes it again.
                    let seq = f.data().first().copied().unwrap_or(0);
                    let cur = k as u8;
                    let off = *offset.get_or_insert(seq.wrapping_sub(cur));
                    let ahead = seq.wrapping_sub(off).wrapping_sub(cur) as i8;
                    if ahead == 0 {
                        break Some(rx_at);
                    }
                    if (1..=6).contains(&ahead) {
                        offset = Some(seq.wrapping_sub(cur));
                        break Some(rx_at);
                    }
                    late += 1;
                }
                Ok(_) => {}
                Err(e) if is_timeout(&e) => break None,
                Err(e) => return Err(format!("reading: {e}")),
            }
        };
        let Some(rx_at) = got else {
            if k >= a.warmup {
                missed += 1;
            }
            continue;
        };
        payload[0] = k as u8;
        let cmd = CanFdFrame::with_flags(cmd_id, &payload, flags).ok_or("command frame")?;
        s.write_frame(&cmd)
            .map_err(|e| format!("writing the command: {e}"))?;
        let tx_at = Instant::now();
        if k >= a.warmup {
            latency_us.push((tx_at - rx_at).as_secs_f64() * 1e6);
        }
    }
    latency_us.sort_by(f64::total_cmp);
    let (p50, p99) = (percentile(&latency_us, 0.5), percentile(&latency_us, 0.99));
    let max = latency_us.last().copied().unwrap_or(f64::NAN);
    println!(
        "raw responder on {} at {} Hz: {} cycles after {} warm-up, {} with a reading, {} missed, {late} late, {stale} stale, {overruns} overruns; \
         latency (read returned -> command written) p50 {p50:.1} us, p99 {p99:.1} us, max {max:.1} us",
        a.iface,
        a.rate_hz,
        a.cycles,
        a.warmup,
        latency_us.len(),
        missed
    );
    println!(
        "raw-self n={} missed={missed} late={late} stale={stale} overruns={overruns} p50_us={p50:.1} p99_us={p99:.1} max_us={max:.1}",
        latency_us.len()
    );
    if latency_us.len() < (a.cycles / 10).max(20) {
        return Err(format!(
            "only {} of {} cycles got their reading (a broken measurement): is `flexstage sim \
             --iface {} --start-operational --packed-readings` running?",
            latency_us.len(),
            a.cycles,
            a.iface
        ));
    }
    Ok(())
}

/// One `candump -L` line: kernel timestamp (µs) and CAN id; `None` for other lines.
fn parse_line(line: &str) -> Option<(i64, u32)> {
    let rest = line.trim().strip_prefix('(')?;
    let (ts, rest) = rest.split_once(')')?;
    let (sec, usec) = ts.split_once('.')?;
    let t_us = sec.parse::<i64>().ok()? * 1_000_000 + usec.parse::<i64>().ok()?;
    let frame = rest.split_whitespace().nth(1)?;
    let (id, _) = frame.split_once('#')?;
    Some((t_us, u32::from_str_radix(id, 16).ok()?))
}

fn wire(a: &Args) -> Result<(), String> {
    let node = u32::from(a.node);
    let (mut syncs, mut readings, mut commands) = (0usize, 0usize, 0usize);
    let mut answer_us = Vec::new();
    let mut response_us = Vec::new();
    for path in &a.captures {
        let file = std::fs::File::open(path).map_err(|e| format!("{path}: {e}"))?;
        let mut sync_at: Option<i64> = None;
        let mut reading_at: Option<i64> = None;
        for line in std::io::BufReader::new(file).lines() {
            let line = line.map_err(|e| format!("{path}: {e}"))?;
            let Some((t, id)) = parse_line(&line) else {
                continue;
            };
            if id == SYNC_ID {
                syncs += 1;
                sync_at = Some(t);
                reading_at = None;
            } else if is_kind(
                id,
                node,
                &[MessageKind::PackedReadings, MessageKind::AxisReading],
            ) {
                readings += 1;
                reading_at = Some(t);
            } else if is_kind(
                id,
                node,
                &[MessageKind::PackedCommands, MessageKind::AxisCommand],
            ) {
                commands += 1;
                if let Some(r) = reading_at.take() {
                    response_us.push((t - r) as f64);
                    if let Some(s) = sync_at.take() {
                        answer_us.push((r - s) as f64);
                    }
                }
            }
        }
    }
    response_us.sort_by(f64::total_cmp);
    answer_us.sort_by(f64::total_cmp);
    let max = response_us.last().copied().unwrap_or(f64::NAN);
    println!(
        "wire syncs={syncs} readings={readings} commands={commands} pairs={} p50_us={:.1} \
         p99_us={:.1} max_us={max:.1} sync_reading_p50_us={:.1} sync_reading_p99_us={:.1}",
        response_us.len(),
        percentile(&response_us, 0.5),
        percentile(&response_us, 0.99),
        percentile(&answer_us, 0.5),
        percentile(&answer_us, 0.99)
    );
    if response_us.is_empty() {
        return Err(format!(
            "{}: no reading frame of node {} followed by a command frame",
            a.captures.join(", "),
            a.node
        ));
    }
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
    let result = if args.mode == "respond" {
        respond(&args)
    } else {
        wire(&args)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("raw-cycle-bench: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Whether the standard id `id` is one of `kinds` for node `node` (any axis).
fn is_kind(id: u32, node: u32, kinds: &[MessageKind]) -> bool {
    let Some(c) = u16::try_from(id)
        .ok()
        .and_then(can_driver::CanId::standard)
        .and_then(MessageKind::classify)
    else {
        return false;
    };
    kinds.contains(&c.kind) && c.node.map(|n| u32::from(n.get())) == Some(node)
}
