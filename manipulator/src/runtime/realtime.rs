//! The real-time loop: the same [`Controller`] calls as the simulated-time demo, paced by
//! the transport's monotonic clock.
//!
//! Per cycle k: sleep until the boundary t₀ + k·T, [`Controller::begin_cycle`] (SYNC), wait
//! with `recv_timeout` for the readings until they are all in or the cycle deadline
//! t₀ + k·T + `deadline_fraction`·T has passed, then [`Controller::finish_cycle`]
//! (commands). A cycle that starts more than one period after its boundary is counted as an
//! overrun, and the schedule is re-phased to its actual start: the boundaries that passed
//! during the stall are not made up by a burst of back-to-back SYNCs (whose reading deadlines
//! would all have passed, so that one stall longer than `max_consecutive_missed` periods
//! would stop the run as sensor silence). The trajectory clock counts cycles, so the plan
//! takes that much longer.

use std::time::Duration;

use can_driver::Transport;

use super::controller::Controller;
use super::stop::RuntimeError;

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
    /// Cycles that started more than one period after their boundary (each re-phases the
    /// schedule).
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
    let mut boundary = ctl.transport().now() + period;
    let mut report = PacingReport::default();
    while ctl.is_running() {
        let now = ctl.transport().now();
        if now < boundary {
            std::thread::sleep(boundary - now);
        }
        let start = ctl.transport().now();
        let delay = start.saturating_sub(boundary);
        report.max_start_delay_s = report.max_start_delay_s.max(delay.as_secs_f64());
        if delay > period {
            report.overruns += 1;
            boundary = start;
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
        boundary += period;
    }
    Ok(report)
}
