//! `flexstage monitor` and `flexstage bus-load`: the CAN driver's tools on the command line.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use can_driver::{BusLoadConfig, MonitorOptions, bus_load, monitor_iface};

/// Arguments of `flexstage monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// CAN interface, e.g. vcan0 or can0.
    #[arg(long, value_name = "IFACE")]
    pub iface: String,
    /// Stop after this many frames.
    #[arg(long, value_name = "N", value_parser = super::at_least::<u64>(1), allow_hyphen_values = true)]
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub seconds: Option<f64>,
}

/// Arguments of `flexstage bus-load`.
#[derive(Debug, clap::Args)]
pub struct BusLoadArgs {
    /// Axes on the stage node.
    #[arg(long, value_name = "N", value_parser = super::at_least::<usize>(1), allow_hyphen_values = true)]
    pub axes: usize,
    /// Control-loop rate, Hz.
    #[arg(long, value_name = "HZ", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub rate: f64,
    /// Nominal (arbitration) bit rate, bit/s.
    #[arg(long, value_name = "BPS", default_value_t = 1_000_000.0, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub bitrate: f64,
    /// CAN FD data-phase bit rate, bit/s: selects the packed FD layout (at least `--bitrate`).
    #[arg(long = "fd-data-bitrate", value_name = "BPS", value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub fd_data_bitrate: Option<f64>,
}

/// Runs `flexstage monitor` until Ctrl-C or a limit.
pub fn monitor(args: &MonitorArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;
    let options = MonitorOptions {
        max_frames: args.frames,
        duration: args.seconds.map(Duration::from_secs_f64),
        stop: Some(stop),
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let summary = monitor_iface(&args.iface, &options, &mut out)
        .with_context(|| format!("monitoring {}", args.iface))?;
    out.flush()?;
    eprintln!(
        "{}: {} frames, {} decoded, {} undecodable, {} sequence anomalies ({} frames missed), {} bus errors",
        args.iface,
        summary.received,
        summary.decoded,
        summary.undecodable,
        summary.sequence_anomalies,
        summary.missed,
        summary.bus_errors
    );
    Ok(())
}

/// Runs `flexstage bus-load`: prints the table, fails when the layout does not fit.
pub fn bus_load_cmd(args: &BusLoadArgs) -> Result<()> {
    if let Some(fd) = args.fd_data_bitrate {
        super::check_fd_bitrates(args.bitrate, fd)?;
    }
    let report = bus_load(&BusLoadConfig {
        axes: args.axes,
        rate_hz: args.rate,
        bitrate_bps: args.bitrate,
        fd_data_bitrate_bps: args.fd_data_bitrate,
    })?;
    println!("{report}");
    if !report.fits {
        anyhow::bail!(
            "the cycle does not fit: load {:.1} % at {} Hz; the highest rate that fits is {:.0} Hz",
            report.load * 100.0,
            args.rate,
            report.max_rate_hz
        );
    }
    Ok(())
}
