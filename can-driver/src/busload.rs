//! Worst-case CAN bus load of a control-cycle layout.
//!
//! # Frame lengths
//!
//! Bit counts include the 3-bit intermission (IFS), so back-to-back frames are counted
//! exactly. Worst-case stuffing assumes a stuff bit after the first 5 bits of the
//! stuffed region and then after every 4 (the worst pattern), i.e.
//! `floor((L − 1) / 4)` stuff bits for a stuffed region of `L` bits.
//!
//! **Classical CAN**, `n` data bytes (ISO 11898-1):
//!
//! | id       | bits without stuffing | stuffed region `L` | worst case                         |
//! |----------|-----------------------|--------------------|------------------------------------|
//! | 11-bit   | `8n + 47`             | `8n + 34`          | `8n + 47 + floor((8n + 33) / 4)`   |
//! | 29-bit   | `8n + 67`             | `8n + 54`          | `8n + 67 + floor((8n + 53) / 4)`   |
//!
//! An 8-byte standard frame is 111 bits without stuffing and at most 135 with it:
//! 1 Mbit/s carries at most 7,407 such frames per second.
//!
//! **CAN FD**: the arbitration phase (SOF, id, RRS/SRR, IDE, FDF, res, BRS: 17 bits with
//! an 11-bit id, 36 with a 29-bit id) and the ACK slot, ACK delimiter, EOF and IFS
//! (12 bits) run at the arbitration bit rate. The data phase runs at the data bit rate:
//! ESI, DLC (5 bits), the data (`8n`), the stuff count (4), the CRC (17 bits for
//! `n ≤ 16`, else 21) with its fixed stuff bits (6, resp. 7) and the CRC delimiter (1).
//! Dynamic stuffing covers SOF through the data; of its worst-case stuff bits,
//! `floor((A − 1) / 4)` are counted in the arbitration phase (A = arbitration bits) and
//! the rest in the data phase, which is the slower, conservative split.
//!
//! # Cycle layouts
//!
//! * **Classical** (no FD data rate given): per cycle one SYNC (0 bytes, CiA 301's without counter) and, per axis,
//!   one AXIS_COMMAND (7 bytes) and one AXIS_READING (8 bytes).
//! * **CAN FD packed** (FD data rate given): per cycle one SYNC (classical) and, per node
//!   of up to 6 axes, one PACKED_COMMANDS (32 bytes) and one PACKED_READINGS (48 bytes),
//!   with bit-rate switching.
//!
//! Heartbeats, EMCY and configuration traffic are sporadic and not part of the cycle;
//! keep headroom for them.

use core::fmt;

use crate::errors::Error;
use crate::ids::{MAX_AXES, MessageKind, NodeId};

/// CAN id format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdFormat {
    /// 11-bit id.
    Standard,
    /// 29-bit id.
    Extended,
}

/// Bit-stuffing assumption.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stuffing {
    /// No stuff bits (best case).
    None,
    /// The worst case.
    WorstCase,
}

/// Bits of a classical frame with `data_len ≤ 8` bytes, including the 3-bit IFS.
pub fn classical_frame_bits(
    id: IdFormat,
    data_len: usize,
    stuffing: Stuffing,
) -> Result<u32, Error> {
    if data_len > 8 {
        return Err(Error::InvalidArgument {
            name: "data_len",
            reason: format!("{data_len} bytes: a classical frame carries at most 8"),
        });
    }
    let n = data_len as u32 * 8;
    let (fixed, stuffed) = match id {
        IdFormat::Standard => (47, 34),
        IdFormat::Extended => (67, 54),
    };
    let stuff = match stuffing {
        Stuffing::None => 0,
        Stuffing::WorstCase => (stuffed + n - 1) / 4,
    };
    Ok(n + fixed + stuff)
}

/// Worst-case bits of a CAN FD frame, split by bit-rate phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FdFrameBits {
    /// Bits at the arbitration (nominal) bit rate, including stuff bits and IFS.
    pub arbitration: u32,
    /// Bits at the data bit rate, including stuff bits.
    pub data: u32,
}

impl FdFrameBits {
    /// Duration of the frame, s, at the given bit rates (bit/s).
    pub fn time_s(&self, arbitration_bps: f64, data_bps: f64) -> f64 {
        f64::from(self.arbitration) / arbitration_bps + f64::from(self.data) / data_bps
    }
}

/// Worst-case bits of a CAN FD frame with `data_len` bytes (a valid FD length).
pub fn fd_frame_bits(id: IdFormat, data_len: usize) -> Result<FdFrameBits, Error> {
    if !crate::frame::is_valid_fd_len(data_len) {
        return Err(Error::InvalidArgument {
            name: "data_len",
            reason: format!("{data_len} bytes is not a CAN FD length"),
        });
    }
    let n = data_len as u32 * 8;
    let arb = match id {
        IdFormat::Standard => 17,
        IdFormat::Extended => 36,
    };
    let dynamic_region = arb + 5 + n;
    let stuff_total = (dynamic_region - 1) / 4;
    let stuff_arb = (arb - 1) / 4;
    let (crc, fixed_stuff) = if data_len <= 16 { (17, 6) } else { (21, 7) };
    Ok(FdFrameBits {
        arbitration: arb + stuff_arb + 12,
        data: 5 + n + (stuff_total - stuff_arb) + 4 + crc + fixed_stuff + 1,
    })
}

/// What [`bus_load`] evaluates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoadConfig {
    /// Number of axes on the bus (over all nodes), ≥ 1.
    pub axes: usize,
    /// Control cycle (SYNC) rate, Hz.
    pub rate_hz: f64,
    /// Arbitration (nominal) bit rate, bit/s.
    pub bitrate_bps: f64,
    /// CAN FD data bit rate, bit/s; `Some` selects the CAN FD packed layout.
    pub fd_data_bitrate_bps: Option<f64>,
}

/// One message line of a [`BusLoadReport`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameLoad {
    /// The message.
    pub kind: MessageKind,
    /// Frames of this message per cycle.
    pub per_cycle: usize,
    /// Data bytes per frame.
    pub data_len: usize,
    /// Worst-case duration of one frame, s.
    pub frame_time_s: f64,
}

/// The worst-case load of a cycle layout; `Display` prints a small table.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoadReport {
    /// The configuration evaluated.
    pub config: BusLoadConfig,
    /// The frames of one cycle.
    pub frames: Vec<FrameLoad>,
    /// Worst-case bus time of one cycle, s.
    pub cycle_time_s: f64,
    /// Fraction of the bus used at `rate_hz` (1.0 = 100 %).
    pub load: f64,
    /// Whether the cycle fits (`load ≤ 1`).
    pub fits: bool,
    /// The highest cycle rate that fits, Hz (`1 / cycle_time_s`).
    pub max_rate_hz: f64,
}

fn positive(name: &'static str, v: f64) -> Result<(), Error> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            name,
            reason: format!("{v} must be a positive finite number"),
        })
    }
}

/// Evaluates the worst-case bus load of a cycle layout (see the module docs).
pub fn bus_load(config: &BusLoadConfig) -> Result<BusLoadReport, Error> {
    let max_axes = MAX_AXES * usize::from(NodeId::MAX);
    if config.axes == 0 || config.axes > max_axes {
        return Err(Error::InvalidArgument {
            name: "axes",
            reason: format!("{} must be in 1..={max_axes}", config.axes),
        });
    }
    positive("rate_hz", config.rate_hz)?;
    positive("bitrate_bps", config.bitrate_bps)?;
    let nominal = config.bitrate_bps;
    let classical = |kind: MessageKind, per_cycle: usize| -> Result<FrameLoad, Error> {
        let bits = classical_frame_bits(IdFormat::Standard, kind.data_len(), Stuffing::WorstCase)?;
        Ok(FrameLoad {
            kind,
            per_cycle,
            data_len: kind.data_len(),
            frame_time_s: f64::from(bits) / nominal,
        })
    };
    let mut frames = vec![classical(MessageKind::Sync, 1)?];
    match config.fd_data_bitrate_bps {
        None => {
            frames.push(classical(MessageKind::AxisCommand, config.axes)?);
            frames.push(classical(MessageKind::AxisReading, config.axes)?);
        }
        Some(data_bps) => {
            positive("fd_data_bitrate_bps", data_bps)?;
            if data_bps < nominal {
                return Err(Error::InvalidArgument {
                    name: "fd_data_bitrate_bps",
                    reason: format!(
                        "{data_bps} bit/s is below the arbitration bit rate {nominal} bit/s; \
                         the CAN FD data phase runs at least as fast"
                    ),
                });
            }
            let nodes = config.axes.div_ceil(MAX_AXES);
            for kind in [MessageKind::PackedCommands, MessageKind::PackedReadings] {
                let bits = fd_frame_bits(IdFormat::Standard, kind.data_len())?;
                frames.push(FrameLoad {
                    kind,
                    per_cycle: nodes,
                    data_len: kind.data_len(),
                    frame_time_s: bits.time_s(nominal, data_bps),
                });
            }
        }
    }
    let cycle_time_s: f64 = frames
        .iter()
        .map(|f| f.per_cycle as f64 * f.frame_time_s)
        .sum();
    let load = cycle_time_s * config.rate_hz;
    Ok(BusLoadReport {
        config: *config,
        frames,
        cycle_time_s,
        load,
        fits: load <= 1.0,
        max_rate_hz: 1.0 / cycle_time_s,
    })
}

impl fmt::Display for BusLoadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.config;
        match c.fd_data_bitrate_bps {
            None => writeln!(
                f,
                "bus load: {} axes at {} Hz, {} bit/s, classical CAN, worst-case bit stuffing",
                c.axes, c.rate_hz, c.bitrate_bps
            )?,
            Some(d) => writeln!(
                f,
                "bus load: {} axes at {} Hz, CAN FD {} / {} bit/s (arbitration / data), packed layout, worst-case bit stuffing",
                c.axes, c.rate_hz, c.bitrate_bps, d
            )?,
        }
        writeln!(
            f,
            "{:<16} {:>12} {:>6} {:>12} {:>12}",
            "message", "frames/cycle", "bytes", "us/frame", "us/cycle"
        )?;
        for l in &self.frames {
            writeln!(
                f,
                "{:<16} {:>12} {:>6} {:>12.3} {:>12.3}",
                l.kind.name(),
                l.per_cycle,
                l.data_len,
                l.frame_time_s * 1e6,
                l.frame_time_s * 1e6 * l.per_cycle as f64
            )?;
        }
        write!(
            f,
            "cycle {:.3} us of {:.3} us: load {:.1} % -> {} (max rate {:.1} Hz)",
            self.cycle_time_s * 1e6,
            1e6 / c.rate_hz,
            self.load * 100.0,
            if self.fits { "fits" } else { "DOES NOT FIT" },
            self.max_rate_hz
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Expected values are derived by hand from ISO 11898-1 field lengths.
    use super::*;

    #[test]
    fn a_data_phase_slower_than_arbitration_is_refused() {
        let e = bus_load(&BusLoadConfig {
            axes: 3,
            rate_hz: 1000.0,
            bitrate_bps: 1e6,
            fd_data_bitrate_bps: Some(5e5),
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid argument fd_data_bitrate_bps: 500000 bit/s is below the arbitration bit rate \
             1000000 bit/s; the CAN FD data phase runs at least as fast"
        );
    }

    #[test]
    fn classical_standard_8_bytes_is_111_to_135_bits() {
        // 1+11+1+1+1+4 + 64 + 15 + 1+2+7 + 3 = 111; stuffed region 34+64 = 98 → 97/4 = 24.
        assert_eq!(
            classical_frame_bits(IdFormat::Standard, 8, Stuffing::None).unwrap(),
            111
        );
        assert_eq!(
            classical_frame_bits(IdFormat::Standard, 8, Stuffing::WorstCase).unwrap(),
            135
        );
        // 0 bytes: 47 + floor(33/4) = 55.
        assert_eq!(
            classical_frame_bits(IdFormat::Standard, 0, Stuffing::WorstCase).unwrap(),
            55
        );
        assert!(classical_frame_bits(IdFormat::Standard, 9, Stuffing::None).is_err());
    }

    #[test]
    fn classical_extended_8_bytes_is_131_to_160_bits() {
        // 1+11+1+1+18+1+2+4 + 64 + 15 + 1+2+7 + 3 = 131; region 54+64 = 118 → 117/4 = 29.
        assert_eq!(
            classical_frame_bits(IdFormat::Extended, 8, Stuffing::None).unwrap(),
            131
        );
        assert_eq!(
            classical_frame_bits(IdFormat::Extended, 8, Stuffing::WorstCase).unwrap(),
            160
        );
    }

    #[test]
    fn one_mbit_carries_about_7400_worst_case_frames() {
        let fps = 1e6
            / f64::from(classical_frame_bits(IdFormat::Standard, 8, Stuffing::WorstCase).unwrap());
        assert!((fps - 7407.4).abs() < 0.1, "{fps}");
        let fps =
            1e6 / f64::from(classical_frame_bits(IdFormat::Standard, 8, Stuffing::None).unwrap());
        assert!((fps - 9009.0).abs() < 0.1, "{fps}");
    }

    #[test]
    fn fd_64_bytes_at_1_and_5_mbit() {
        // Arbitration: 17 + floor(16/4)=4 + 12 = 33 bits. Dynamic region 17+5+512 = 534
        // → 133 stuff bits, 129 in the data phase. Data: 5+512+129+4+21+7+1 = 679 bits.
        let b = fd_frame_bits(IdFormat::Standard, 64).unwrap();
        assert_eq!(
            b,
            FdFrameBits {
                arbitration: 33,
                data: 679
            }
        );
        let t = b.time_s(1e6, 5e6);
        assert!((t - 168.8e-6).abs() < 1e-12, "{t}");
    }

    #[test]
    fn fd_8_bytes_uses_crc17() {
        // Dynamic region 17+5+64 = 86 → 21 stuff bits, 17 in data. Data 5+64+17+4+17+6+1 = 114.
        let b = fd_frame_bits(IdFormat::Standard, 8).unwrap();
        assert_eq!(
            b,
            FdFrameBits {
                arbitration: 33,
                data: 114
            }
        );
        // Extended: arbitration 36 + floor(35/4)=8 + 12 = 56; region 36+5+64 = 105 → 26,
        // 18 in data: 5+64+18+4+17+6+1 = 115.
        let b = fd_frame_bits(IdFormat::Extended, 8).unwrap();
        assert_eq!(
            b,
            FdFrameBits {
                arbitration: 56,
                data: 115
            }
        );
        assert!(fd_frame_bits(IdFormat::Standard, 9).is_err());
    }

    #[test]
    fn three_axes_classical_top_out_near_1200_hz() {
        // SYNC 0 B (CiA 301's, no counter): 0+47+floor(33/4)=55; command 7 B:
        // 56+47+floor(89/4)=125; reading 8 B: 135. Cycle 55 + 3*(125+135) = 835 bits =
        // 835 us at 1 Mbit/s.
        let r = bus_load(&BusLoadConfig {
            axes: 3,
            rate_hz: 1000.0,
            bitrate_bps: 1e6,
            fd_data_bitrate_bps: None,
        })
        .unwrap();
        assert!((r.cycle_time_s - 835e-6).abs() < 1e-12);
        assert!((r.load - 0.835).abs() < 1e-9);
        assert!(r.fits);
        // 1 / 835 us = 1197.605 Hz.
        assert!(
            (r.max_rate_hz - 1197.605).abs() < 0.001,
            "{}",
            r.max_rate_hz
        );
        let text = r.to_string();
        assert!(text.contains("load 83.5 % -> fits"), "{text}");
        let r2 = bus_load(&BusLoadConfig {
            rate_hz: 1200.0,
            ..r.config
        })
        .unwrap();
        assert!(!r2.fits);
        assert!(r2.to_string().contains("DOES NOT FIT"));
    }

    #[test]
    fn six_axes_fd_packed() {
        // SYNC 55 bits at 1 Mbit/s = 55 us. PACKED_COMMANDS 32 B: region 17+5+256 = 278
        // → 69 stuff, 65 in data; arb 33 bits; data 5+256+65+4+21+7+1 = 359 bits.
        // PACKED_READINGS 48 B: region 406 → 101, 97 in data; data 5+384+97+4+21+7+1 = 519.
        // At 1 / 5 Mbit/s: 55 + (33 + 71.8) + (33 + 103.8) = 296.6 us.
        let r = bus_load(&BusLoadConfig {
            axes: 6,
            rate_hz: 2000.0,
            bitrate_bps: 1e6,
            fd_data_bitrate_bps: Some(5e6),
        })
        .unwrap();
        assert!(
            (r.cycle_time_s - 296.6e-6).abs() < 1e-12,
            "{}",
            r.cycle_time_s
        );
        assert!(r.fits);
        // Seven axes need a second node: two packed pairs.
        let r7 = bus_load(&BusLoadConfig {
            axes: 7,
            ..r.config
        })
        .unwrap();
        assert_eq!(r7.frames[1].per_cycle, 2);
    }

    #[test]
    fn invalid_arguments_are_refused() {
        let ok = BusLoadConfig {
            axes: 1,
            rate_hz: 1.0,
            bitrate_bps: 1e6,
            fd_data_bitrate_bps: None,
        };
        assert!(bus_load(&BusLoadConfig { axes: 0, ..ok }).is_err());
        assert!(bus_load(&BusLoadConfig { rate_hz: 0.0, ..ok }).is_err());
        assert!(
            bus_load(&BusLoadConfig {
                bitrate_bps: f64::NAN,
                ..ok
            })
            .is_err()
        );
        assert!(
            bus_load(&BusLoadConfig {
                fd_data_bitrate_bps: Some(-1.0),
                ..ok
            })
            .is_err()
        );
    }
}
