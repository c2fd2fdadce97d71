//! The real-time loop: the same [`Controller`] calls as the simulated-time demo, paced by
//! the transport's monotonic clock.
//!
//! Per cycle k: sleep until the boundary t₀ + k·T, [`Controller::begin_cycle`] (SYNC), wait
//! with `recv_timeout` for the readings until they are all in or the cycle deadline
//! t₀ + k·T + `deadline_fraction`·T has passed, then [`Controller::finish_cycle`]
//! (commands). A cycle that starts more than one period after its boundary is counted as an
//! overrun.

use std::time::Duration;

use can_driver::Transport;

use super::controller::{Controller, RuntimeError};

/// Pacing of the real-time loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealtimeConfig {
    /// Fraction of the period after SYNC by which the readings must have arrived; the
    /// commands go out then at the latest. Default 0.8.
    pub deadline_fraction: f64,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            deadline_fraction: 0.8,
        }
    }
}

/// What the real-time loop measured about its own pacing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PacingReport {
    /// Cycles that started more than one period after their boundary.
    pub overruns: u64,
    /// Largest delay of a cycle start after its boundary, s.
    pub max_start_delay_s: f64,
}

/// Runs the startup handshake, then cycles until the controller stops. `on_cycle` is called
/// after every cycle with the number of cycles done (for a progress bar).
pub fn run_realtime<T: Transport>(
    ctl: &mut Controller<T>,
    pacing: &RealtimeConfig,
    mut on_cycle: impl FnMut(u64),
) -> Result<PacingReport, RuntimeError> {
    ctl.startup_blocking()?;
    let period = Duration::from_secs_f64(ctl.prepared().config.period_s());
    let deadline_after = period.mul_f64(pacing.deadline_fraction.clamp(0.05, 0.98));
    let t0 = ctl.transport().now() + period;
    let mut report = PacingReport::default();
    while ctl.is_running() {
        let k = u32::try_from(ctl.cycle()).unwrap_or(u32::MAX);
        let boundary = t0 + period * k;
        let now = ctl.transport().now();
        if now < boundary {
            std::thread::sleep(boundary - now);
        }
        let delay = ctl.transport().now().saturating_sub(boundary);
        report.max_start_delay_s = report.max_start_delay_s.max(delay.as_secs_f64());
        if delay > period {
            report.overruns += 1;
        }
        ctl.begin_cycle()?;
        let deadline = boundary + deadline_after;
        while ctl.is_running() && !ctl.readings_complete() {
            let now = ctl.transport().now();
            if now >= deadline {
                break;
            }
            if let Some(rx) = ctl.transport().recv_timeout(deadline - now)? {
                ctl.ingest(rx);
            }
        }
        ctl.finish_cycle()?;
        on_cycle(ctl.cycle());
    }
    Ok(report)
}
