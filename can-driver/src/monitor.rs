//! Live traffic monitor: one human-readable line per received frame.
//!
//! [`run`] reads a [`Transport`] until stopped (a flag, a frame count or a time limit)
//! and writes one line per item: the receive time, the frame in `candump` notation,
//! and its meaning (message, node, axis, values with units). Sequence gaps, duplicates
//! and stale frames (per stream, [`SequenceTracker`]), SYNC cycle gaps, undecodable
//! frames and bus error frames are flagged with `!!`. [`monitor_iface`] does this on a
//! SocketCAN interface, for `flexstage monitor --iface IFACE`.
//!
//! The formatting is pure: [`format_message`] and [`format_line`] depend only on their
//! arguments; [`Monitor`] adds the sequence bookkeeping.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::errors::Error;
use crate::protocol::{
    Message, NodeState, PackedCommands, PackedReadings, Parameter, StreamId, Sync,
};
use crate::sdo::{InitiateData, ObjectAddress, SdoRequest, SdoResponse};
use crate::sequence::SequenceTracker;
use crate::transport::socket::SocketCanTransport;
use crate::transport::{Received, RxEvent, Transport};

/// When [`run`] stops.
#[derive(Debug, Clone, Default)]
pub struct MonitorOptions {
    /// Stop after this many received items (frames and error frames).
    pub max_frames: Option<u64>,
    /// Stop after this long (on the transport's clock).
    pub duration: Option<Duration>,
    /// Stop when this flag becomes `true` (e.g. set by a Ctrl-C handler); checked at
    /// least every 100 ms.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Counters of a monitor run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MonitorSummary {
    /// Items received (data frames, remote frames and error frames).
    pub received: u64,
    /// Data frames decoded.
    pub decoded: u64,
    /// Data frames that did not decode.
    pub undecodable: u64,
    /// Sequence anomalies (gaps, duplicates, stale), including SYNC cycle gaps.
    pub sequence_anomalies: u64,
    /// Frames missing according to sequence numbers.
    pub missed: u64,
    /// Bus error frames.
    pub bus_errors: u64,
}

impl std::fmt::Display for MonitorSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} received, {} decoded, {} undecodable, {} sequence anomalies ({} frames missing), {} bus errors",
            self.received,
            self.decoded,
            self.undecodable,
            self.sequence_anomalies,
            self.missed,
            self.bus_errors
        )
    }
}

fn signed(v: f64, decimals: usize) -> String {
    format!("{v:+.decimals$}")
}

fn um(position_m: f64) -> String {
    // 6 decimals of a micrometre = 1 pm, the wire resolution.
    format!("{} um", signed(position_m * 1e6, 6))
}

fn volts(v: f64) -> String {
    format!("{} V", signed(v, 6))
}

/// The meaning of a message, on one line. Pure.
pub fn format_message(m: &Message) -> String {
    match m {
        Message::Nmt(n) => format!(
            "NMT {:?} node {}",
            n.command,
            n.target.map_or_else(|| "all".to_owned(), |n| n.to_string())
        ),
        Message::Sync(x) => match x.counter {
            Some(c) => format!("SYNC counter {c}"),
            None => "SYNC".to_owned(),
        },
        Message::Emergency(e) => format!(
            "EMCY node {} {} code {} register {:#04x} data {:#010x}",
            e.node,
            e.axis
                .map_or_else(|| "node-wide".to_owned(), |a| format!("axis {a}")),
            e.code,
            e.error_register.bits(),
            e.data
        ),
        Message::AxisReading(r) => format!(
            "AXIS_READING node {} axis {} seq {} position {} statusword {:#06x} status {} applied-seq {}",
            r.node,
            r.axis,
            r.seq,
            um(r.position_m),
            r.statusword.0,
            r.status(),
            r.applied_seq
        ),
        Message::AxisCommand(c) => format!(
            "AXIS_COMMAND node {} axis {} seq {} voltage {} controlword {:#06x}",
            c.node,
            c.axis,
            c.seq,
            volts(c.voltage_v),
            c.controlword
        ),
        Message::PackedReadings(p) => format_packed_readings(p),
        Message::PackedCommands(p) => format_packed_commands(p),
        Message::SdoRequest(f) => format!(
            "SDO_REQUEST node {} {}",
            f.node,
            format_sdo_request(&f.data)
        ),
        Message::SdoResponse(f) => {
            format!(
                "SDO_RESPONSE node {} {}",
                f.node,
                format_sdo_response(&f.data)
            )
        }
        Message::Heartbeat(h) => format!("HEARTBEAT node {} {}", h.node, h.state.name()),
    }
}

/// The header, then ` | axis i <position> <status>` for each axis present.
fn format_packed_readings(p: &PackedReadings) -> String {
    let mut s = format!(
        "PACKED_READINGS node {} seq {} applied-seq {}",
        p.node, p.seq, p.applied_seq
    );
    for (i, sample) in p.samples.iter().enumerate() {
        if let Some(sample) = sample {
            // Writing to a String cannot fail.
            let _ = write!(s, " | axis {i} {} {}", um(sample.position_m), sample.status);
        }
    }
    s
}

/// The header, then ` | axis i <voltage>` for each axis commanded.
fn format_packed_commands(p: &PackedCommands) -> String {
    let mut s = format!("PACKED_COMMANDS node {} seq {}", p.node, p.seq);
    for (i, v) in p.voltages_v.iter().enumerate() {
        if let Some(v) = v {
            // Writing to a String cannot fail.
            let _ = write!(s, " | axis {i} {}", volts(*v));
        }
    }
    s
}

/// An expedited value: the parameter it sets when `addr` holds one, else its bytes.
fn format_expedited(addr: ObjectAddress, data: &InitiateData) -> String {
    match data {
        InitiateData::Expedited(e) => match Parameter::from_object(addr, e.as_bytes()) {
            Some(Ok(p)) => format_parameter(&p),
            _ => format!("{:02X?}", e.as_bytes()),
        },
        InitiateData::ExpeditedUnsized(b) => format!("{b:02X?} (size not indicated)"),
        InitiateData::Segmented { size: Some(n) } => format!("segmented, {n} bytes"),
        InitiateData::Segmented { size: None } => "segmented, size not indicated".to_owned(),
    }
}

fn format_sdo_request(d: &[u8]) -> String {
    match SdoRequest::decode(d) {
        Ok(SdoRequest::InitiateDownload { addr, data }) => {
            format!("write {addr} {}", format_expedited(addr, &data))
        }
        Ok(SdoRequest::InitiateUpload { addr }) => format!("read {addr}"),
        Ok(SdoRequest::DownloadSegment { toggle, data, last }) => format!(
            "download segment t={} {:02X?}{}",
            u8::from(toggle),
            data.as_bytes(),
            if last { " last" } else { "" }
        ),
        Ok(SdoRequest::UploadSegment { toggle }) => {
            format!("upload segment t={}", u8::from(toggle))
        }
        Ok(SdoRequest::Abort { addr, code }) => format!("abort {addr} {code}: {}", code.meaning()),
        Err(e) => format!("undecodable: {e}"),
    }
}

fn format_sdo_response(d: &[u8]) -> String {
    match SdoResponse::decode(d) {
        Ok(SdoResponse::InitiateDownload { addr }) => format!("written {addr}"),
        Ok(SdoResponse::InitiateUpload { addr, data }) => {
            format!("value {addr} {}", format_expedited(addr, &data))
        }
        Ok(SdoResponse::DownloadSegment { toggle }) => {
            format!("segment taken t={}", u8::from(toggle))
        }
        Ok(SdoResponse::UploadSegment { toggle, data, last }) => format!(
            "upload segment t={} {:02X?}{}",
            u8::from(toggle),
            data.as_bytes(),
            if last { " last" } else { "" }
        ),
        Ok(SdoResponse::Abort { addr, code }) => format!("abort {addr} {code}: {}", code.meaning()),
        Err(e) => format!("undecodable: {e}"),
    }
}

fn format_parameter(p: &Parameter) -> String {
    let scope = p
        .axis()
        .map_or_else(|| "node".to_owned(), |a| format!("axis {a}"));
    format!("{} ({scope}) = {} {}", p.name(), p.value(), p.unit())
}

/// One monitor line. Pure: the time, the raw item, its decoding (for data frames) and
/// any sequence note.
pub fn format_line(
    rx: &Received,
    decoded: Option<&Result<Message, Error>>,
    note: Option<&str>,
) -> String {
    let t = rx.timestamp.as_secs_f64();
    let mut s = format!("{t:>12.6}  ");
    match (&rx.event, decoded) {
        (RxEvent::Frame(f), Some(Ok(m))) => {
            let _ = write!(s, "{:<24} {}", f.to_string(), format_message(m));
        }
        (RxEvent::Frame(f), Some(Err(e))) => {
            let _ = write!(s, "{:<24} !! undecodable: {e}", f.to_string());
        }
        (RxEvent::Frame(f), None) => {
            let _ = write!(s, "{:<24}", f.to_string());
        }
        (RxEvent::BusError(e), _) => {
            let _ = write!(s, "{:<24} !! BUS ERROR: {e}", "ERROR-FRAME");
        }
        (RxEvent::Remote { id, dlc }, _) => {
            let _ = write!(
                s,
                "{:<24} remote request (not used by the protocol)",
                format!("{id}#R{dlc}")
            );
        }
    }
    if let Some(n) = note {
        let _ = write!(s, "  !! {n}");
    }
    s
}

/// Sequence bookkeeping for the monitor.
#[derive(Debug, Default)]
pub struct Monitor {
    trackers: HashMap<StreamId, SequenceTracker>,
    /// The counter of the last SYNC (`None` after one without).
    last_counter: Option<u8>,
    summary: MonitorSummary,
}

impl Monitor {
    /// A monitor that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// The line for one received item, updating the sequence state and counters.
    pub fn line(&mut self, rx: &Received) -> String {
        self.summary.received += 1;
        match &rx.event {
            RxEvent::Frame(f) => {
                let decoded = Message::decode(f);
                let note = match &decoded {
                    Ok(m) => {
                        self.summary.decoded += 1;
                        self.sequence_note(m)
                    }
                    Err(_) => {
                        self.summary.undecodable += 1;
                        None
                    }
                };
                format_line(rx, Some(&decoded), note.as_deref())
            }
            RxEvent::BusError(_) => {
                self.summary.bus_errors += 1;
                format_line(rx, None, None)
            }
            RxEvent::Remote { .. } => format_line(rx, None, None),
        }
    }

    fn sequence_note(&mut self, m: &Message) -> Option<String> {
        if let Message::Sync(s) = m {
            // Only a SYNC with counter (1 ..= 240, then 1 again) shows a gap.
            let note = match (self.last_counter, s.counter) {
                (Some(last), Some(c)) => {
                    let max = Sync::COUNTER_MAX;
                    let expected = if last >= max { 1 } else { last + 1 };
                    let missed =
                        (u16::from(c) + u16::from(max) - u16::from(expected)) % u16::from(max);
                    (missed != 0).then(|| {
                        self.summary.sequence_anomalies += 1;
                        self.summary.missed += u64::from(missed);
                        format!("SYNC GAP: expected counter {expected}, got {c} ({missed} missing)")
                    })
                }
                _ => None,
            };
            self.last_counter = s.counter;
            return note;
        }
        if let Message::Heartbeat(h) = m
            && h.state == NodeState::Boot
        {
            // A boot-up heartbeat: the node restarted, its streams start afresh.
            let node = h.node;
            self.trackers.retain(|k, _| k.node != node);
        }
        let (stream, seq) = m.sequence()?;
        let t = self.trackers.entry(stream).or_default();
        match t.observe(seq) {
            Ok(_) => None,
            Err(e) => {
                self.summary.sequence_anomalies += 1;
                if let Error::SequenceGap { missed, .. } = e {
                    self.summary.missed += u64::from(missed);
                }
                Some(format!("SEQUENCE: {e}"))
            }
        }
    }

    /// The counters so far.
    pub fn summary(&self) -> MonitorSummary {
        self.summary
    }
}

/// Reads `transport` and writes one line per item to `out` until a stop condition of
/// `options` holds; returns the counters.
pub fn run(
    transport: &dyn Transport,
    options: &MonitorOptions,
    out: &mut dyn Write,
) -> Result<MonitorSummary, Error> {
    const POLL: Duration = Duration::from_millis(100);
    let mut mon = Monitor::new();
    let start = transport.now();
    let write_err = |e: std::io::Error| Error::Io {
        iface: "monitor output".into(),
        during: "writing a line",
        source: Arc::new(e),
    };
    loop {
        if options
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            break;
        }
        if options
            .max_frames
            .is_some_and(|n| mon.summary().received >= n)
        {
            break;
        }
        let mut wait = POLL;
        if let Some(d) = options.duration {
            let elapsed = transport.now().saturating_sub(start);
            if elapsed >= d {
                break;
            }
            wait = wait.min(d - elapsed);
        }
        if let Some(rx) = transport.recv_timeout(wait)? {
            writeln!(out, "{}", mon.line(&rx)).map_err(write_err)?;
        }
    }
    out.flush().map_err(write_err)?;
    Ok(mon.summary())
}

/// [`run`] on a SocketCAN interface with default settings (all frames, error frames on).
pub fn monitor_iface(
    iface: &str,
    options: &MonitorOptions,
    out: &mut dyn Write,
) -> Result<MonitorSummary, Error> {
    let t = SocketCanTransport::open(iface)?;
    run(&t, options, out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::frame::Frame;
    use crate::ids::CanId;
    use crate::transport::BusError;

    fn rx(id: u16, data: &[u8], t_us: u64) -> Received {
        Received {
            event: RxEvent::Frame(Frame::new(CanId::standard(id).unwrap(), data).unwrap()),
            timestamp: Duration::from_micros(t_us),
            kernel_time: None,
        }
    }

    #[test]
    fn reading_line_shows_meaning_with_units() {
        let mut m = Monitor::new();
        // Axis 5 (TPDO6, 0x2C1), statusword 0x0737 (Operation enabled, sensor valid),
        // 1_500_000 pm, seq 16, applied 15.
        let line = m.line(&rx(0x2C1, &[0x37, 0x07, 0x60, 0xE3, 0x16, 0, 16, 15], 1500));
        assert_eq!(
            line,
            "    0.001500  2C1#370760E31600100F     AXIS_READING node 1 axis 5 seq 16 position +1.500000 um statusword 0x0737 status SensorValid|OutputEnabled applied-seq 15"
        );
    }

    #[test]
    fn command_config_heartbeat_lines() {
        let mut m = Monitor::new();
        // Axis 2 of node 2 (RPDO3, 0x402): 12.345678 V, seq 7, controlword 0x000F.
        let l = m.line(&rx(0x402, &[0x4E, 0x61, 0xBC, 0, 7, 0x0F, 0], 0));
        assert!(
            l.ends_with("AXIS_COMMAND node 2 axis 2 seq 7 voltage +12.345678 V controlword 0x000f"),
            "{l}"
        );
        // An expedited SDO download of 10 kHz (0x2710) to 0x5000:00, its answer, an abort.
        let l = m.line(&rx(0x601, &[0x23, 0x00, 0x50, 0, 0x10, 0x27, 0, 0], 0));
        assert!(
            l.ends_with("SDO_REQUEST node 1 write 0x5000:00 LoopRate (node) = 10000 Hz"),
            "{l}"
        );
        let l = m.line(&rx(0x581, &[0x60, 0x00, 0x50, 0, 0, 0, 0, 0], 0));
        assert!(l.ends_with("SDO_RESPONSE node 1 written 0x5000:00"), "{l}");
        let l = m.line(&rx(0x581, &[0x80, 0x00, 0x50, 0, 0x31, 0, 0x09, 0x06], 0));
        assert!(
            l.ends_with("SDO_RESPONSE node 1 abort 0x5000:00 0x06090031: value of parameter written too high (download only)"),
            "{l}"
        );
        let l = m.line(&rx(0x601, &[0x40, 0x08, 0x10, 0, 0, 0, 0, 0], 0));
        assert!(l.ends_with("SDO_REQUEST node 1 read 0x1008:00"), "{l}");
        let l = m.line(&rx(0x722, &[5], 0));
        assert!(l.ends_with("HEARTBEAT node 34 operational"), "{l}");
        let l = m.line(&rx(0x081, &[0x01, 0xFF, 0x81, 0xFF, 0xE8, 3, 0, 0], 0));
        assert!(l.ends_with("EMCY node 1 node-wide code 0xFF01 (command watchdog expired) register 0x81 data 0x000003e8"), "{l}");
    }

    #[test]
    fn packed_lines_list_the_axes_present() {
        use crate::ids::NodeId;
        use crate::protocol::AxisSample;
        let node = NodeId::new(1).unwrap();
        let commands = Message::PackedCommands(PackedCommands {
            node,
            seq: 3,
            voltages_v: [Some(1e-6), None, Some(-2.5), None, None, None],
        });
        assert_eq!(
            format_message(&commands),
            "PACKED_COMMANDS node 1 seq 3 | axis 0 +0.000001 V | axis 2 -2.500000 V"
        );
        let mut samples = [None; crate::ids::MAX_AXES];
        samples[4] = Some(AxisSample {
            status: crate::protocol::AxisStatus::from_bits(0x01),
            position_m: -2e-12,
        });
        let readings = Message::PackedReadings(PackedReadings {
            node,
            seq: 200,
            applied_seq: 199,
            samples,
        });
        assert_eq!(
            format_message(&readings),
            "PACKED_READINGS node 1 seq 200 applied-seq 199 | axis 4 -0.000002 um SensorValid"
        );
    }

    #[test]
    fn sequence_gaps_and_sync_gaps_are_flagged() {
        let mut m = Monitor::new();
        let cmd = |seq: u8| rx(0x201, &[0, 0, 0, 0, seq, 0x0F, 0], 0);
        assert!(!m.line(&cmd(1)).contains("!!"));
        assert!(!m.line(&cmd(2)).contains("!!"));
        let l = m.line(&cmd(5));
        assert!(
            l.ends_with("!! SEQUENCE: sequence gap: expected 3, got 5 (2 frames missing)"),
            "{l}"
        );
        let l = m.line(&cmd(5));
        assert!(l.contains("duplicate sequence number 5"), "{l}");
        // Another axis is a separate stream.
        assert!(
            !m.line(&rx(0x301, &[0, 0, 0, 0, 9, 0x0F, 0], 0))
                .contains("!!")
        );
        m.line(&rx(0x080, &[10], 0));
        let l = m.line(&rx(0x080, &[13], 0));
        assert!(
            l.ends_with("!! SYNC GAP: expected counter 11, got 13 (2 missing)"),
            "{l}"
        );
        let s = m.summary();
        assert_eq!((s.sequence_anomalies, s.missed), (3, 4));
        // 240 is followed by 1 (CiA 301 §7.2.5.2); 239, then 2, missed 240 and 1.
        let mut w = Monitor::new();
        w.line(&rx(0x080, &[240], 0));
        assert!(!w.line(&rx(0x080, &[1], 0)).contains("!!"));
        w.line(&rx(0x080, &[239], 0));
        let l = w.line(&rx(0x080, &[2], 0));
        assert!(
            l.ends_with("expected counter 240, got 2 (2 missing)"),
            "{l}"
        );
        // A SYNC without counter shows none, nor the one with counter after it.
        assert!(!w.line(&rx(0x080, &[], 0)).contains("!!"));
        assert!(!w.line(&rx(0x080, &[9], 0)).contains("!!"));
        let s = w.summary();
        // 1 -> 239 was a gap too (237 missing).
        assert_eq!((s.sequence_anomalies, s.missed), (2, 237 + 2));
    }

    #[test]
    fn bus_errors_and_undecodable_frames_are_flagged() {
        let mut m = Monitor::new();
        let e = Received {
            event: RxEvent::BusError(BusError::bus_off()),
            timestamp: Duration::ZERO,
            kernel_time: None,
        };
        assert!(
            m.line(&e)
                .ends_with("ERROR-FRAME              !! BUS ERROR: bus-off")
        );
        let l = m.line(&rx(0x181, &[0; 3], 0));
        assert!(
            l.contains("!! undecodable: AXIS_READING: wrong data length 3 bytes, expected 8"),
            "{l}"
        );
        assert_eq!(m.summary().bus_errors, 1);
        assert_eq!(m.summary().undecodable, 1);
    }

    #[test]
    fn run_stops_after_max_frames() {
        use crate::transport::clock::ManualClock;
        use crate::transport::inproc::{BusConfig, InProcessBus};
        let bus = InProcessBus::new(BusConfig::default(), ManualClock::new()).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        for counter in 1..=5u8 {
            let sync = crate::protocol::Sync {
                counter: Some(counter),
            };
            a.send_message(&Message::Sync(sync)).unwrap();
        }
        let mut out = Vec::new();
        let s = run(
            &b,
            &MonitorOptions {
                max_frames: Some(3),
                ..Default::default()
            },
            &mut out,
        )
        .unwrap();
        assert_eq!(s.received, 3);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(text.lines().nth(2).unwrap().ends_with("SYNC counter 3"));
    }
}
