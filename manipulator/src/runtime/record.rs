//! The streamed record of a run: `trace.csv` (one row per cycle) and `candump.log` (every
//! frame sent and received). Both write through a buffer into any [`Write`] and hold no
//! per-cycle state, so an hour-long run does not grow the process.
//!
//! # `trace.csv` columns
//!
//! `cycle`, `t_s`, `phase` (moving / rest / settling), then for each axis `<axis>_ref_m`
//! (x_d at the measurement instant), `<axis>_meas_m` (empty when the reading was missed),
//! `<axis>_err_m` (measured − reference), `<axis>_cmd_v` (voltage sent), `<axis>_sigma_m`
//! (the law's σ), `<axis>_missed` (1 when the reading was missed and the command held), then
//! `tool_x_ref_m`, `tool_y_ref_m`, `tool_theta_ref_rad`, `tool_x_m`, `tool_y_m`,
//! `tool_theta_rad` (forward kinematics of the measured positions), `tool_err_m` (translation
//! error magnitude) and `latency_s` (last reading received → last command sent; empty when
//! no command was computed).
//!
//! # `candump.log`
//!
//! `candump -l` format, which `canplayer -I candump.log` replays:
//! `(seconds.micros) IFACE ID#DATA`, CAN FD frames as `ID##<flags>DATA`; the time is the
//! transport clock's.

use std::fmt::Write as _;
use std::io::{self, BufWriter, Write};
use std::time::Duration;

use can_driver::Frame;

/// One cycle of one axis, as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AxisRecord {
    /// Reference position x_d at the measurement instant, m.
    pub reference_m: f64,
    /// Measured position, m (`None` when the reading was missed).
    pub measured_m: Option<f64>,
    /// Voltage sent, V.
    pub command_v: f64,
    /// The law's sliding variable σ, m.
    pub sigma_m: f64,
}

/// One cycle, as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CycleRecord<'a> {
    /// Cycle number k.
    pub cycle: u64,
    /// Trajectory time k·T, s.
    pub t_s: f64,
    /// Phase name.
    pub phase: &'static str,
    /// The axes, in axis order (as many as the trace's header names).
    pub axes: &'a [AxisRecord],
    /// Planned tool pose (x m, y m, θz rad).
    pub tool_ref: [f64; 3],
    /// Tool pose from the measured axis positions (`None` when a reading was missed or the
    /// forward kinematics failed).
    pub tool_measured: Option<[f64; 3]>,
    /// Latency, s (`None` when no command was computed).
    pub latency_s: Option<f64>,
}

/// Streams [`CycleRecord`]s as CSV rows through a buffer.
#[derive(Debug)]
pub struct TraceWriter<W: Write> {
    out: BufWriter<W>,
    line: String,
    rows: u64,
}

fn push_opt(line: &mut String, v: Option<f64>) {
    if let Some(v) = v {
        let _ = write!(line, "{v:e}");
    }
}

impl<W: Write> TraceWriter<W> {
    /// A writer; writes the header for `axis_names` at once.
    pub fn new(out: W, axis_names: &[String]) -> io::Result<Self> {
        let mut out = BufWriter::with_capacity(1 << 16, out);
        let mut header = String::from("cycle,t_s,phase");
        for a in axis_names {
            for col in ["ref_m", "meas_m", "err_m", "cmd_v", "sigma_m", "missed"] {
                let _ = write!(header, ",{a}_{col}");
            }
        }
        header.push_str(
            ",tool_x_ref_m,tool_y_ref_m,tool_theta_ref_rad,tool_x_m,tool_y_m,tool_theta_rad,tool_err_m,latency_s\n",
        );
        out.write_all(header.as_bytes())?;
        Ok(Self {
            out,
            line: String::with_capacity(512),
            rows: 0,
        })
    }

    /// Writes one row.
    pub fn write(&mut self, r: &CycleRecord) -> io::Result<()> {
        let line = &mut self.line;
        line.clear();
        let _ = write!(line, "{},{:.9},{}", r.cycle, r.t_s, r.phase);
        for a in r.axes {
            let _ = write!(line, ",{:e},", a.reference_m);
            push_opt(line, a.measured_m);
            line.push(',');
            push_opt(line, a.measured_m.map(|m| m - a.reference_m));
            let _ = write!(
                line,
                ",{:.6},{:e},{}",
                a.command_v,
                a.sigma_m,
                u8::from(a.measured_m.is_none())
            );
        }
        for v in r.tool_ref {
            let _ = write!(line, ",{v:e}");
        }
        for i in 0..r.tool_ref.len() {
            line.push(',');
            push_opt(line, r.tool_measured.map(|p| p[i]));
        }
        line.push(',');
        push_opt(
            line,
            r.tool_measured
                .map(|p| (p[0] - r.tool_ref[0]).hypot(p[1] - r.tool_ref[1])),
        );
        line.push(',');
        push_opt(line, r.latency_s);
        line.push('\n');
        self.out.write_all(line.as_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the buffer to the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(self) -> io::Result<W> {
        self.out.into_inner().map_err(|e| e.into_error())
    }
}

/// Streams frames as `candump -l` lines through a buffer.
#[derive(Debug)]
pub struct CandumpLog<W: Write> {
    out: BufWriter<W>,
    iface: String,
    line: String,
    frames: u64,
}

impl<W: Write> CandumpLog<W> {
    /// A log whose lines name `iface`.
    pub fn new(out: W, iface: &str) -> Self {
        Self {
            out: BufWriter::with_capacity(1 << 16, out),
            iface: iface.to_string(),
            line: String::with_capacity(200),
            frames: 0,
        }
    }

    /// Appends one frame seen at `at` (transport clock).
    pub fn log(&mut self, at: Duration, frame: &Frame) -> io::Result<()> {
        self.line.clear();
        let _ = writeln!(
            self.line,
            "({}.{:06}) {} {}",
            at.as_secs(),
            at.subsec_micros(),
            self.iface,
            frame
        );
        self.out.write_all(self.line.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// Frames logged.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flushes the buffer to the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(self) -> io::Result<W> {
        self.out.into_inner().map_err(|e| e.into_error())
    }
}

/// Parses one `candump -l` line back into (time, interface, frame); `None` if it is not one.
pub fn parse_candump_line(line: &str) -> Option<(Duration, String, Frame)> {
    let line = line.trim();
    let rest = line.strip_prefix('(')?;
    let (time, rest) = rest.split_once(") ")?;
    let (secs, micros) = time.split_once('.')?;
    let at = Duration::from_secs(secs.parse().ok()?) + Duration::from_micros(micros.parse().ok()?);
    let (iface, text) = rest.split_once(' ')?;
    let (id_text, data_text) = text.split_once('#')?;
    let raw = u32::from_str_radix(id_text, 16).ok()?;
    let id = if id_text.len() > 3 {
        can_driver::CanId::extended(raw)?
    } else {
        can_driver::CanId::standard(u16::try_from(raw).ok()?)?
    };
    let hex = |s: &str| -> Option<Vec<u8>> {
        if !s.len().is_multiple_of(2) {
            return None;
        }
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(s.get(i..i + 2)?, 16).ok())
            .collect()
    };
    let frame = if let Some(fd) = data_text.strip_prefix('#') {
        let flags = u8::from_str_radix(fd.get(..1)?, 16).ok()?;
        Frame::new_fd(id, &hex(fd.get(1..)?)?, flags & 1 == 1).ok()?
    } else {
        Frame::new(id, &hex(data_text)?).ok()?
    };
    Some((at, iface.to_string(), frame))
}
