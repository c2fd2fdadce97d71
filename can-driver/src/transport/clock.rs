//! Clocks that timestamp received frames and, on the in-process bus, decide when a
//! frame is delivered.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A monotonic time source. Times are [`Duration`]s since the clock's own epoch.
pub trait Clock: Send + Sync + fmt::Debug {
    /// The current time since the clock's epoch.
    fn now(&self) -> Duration;

    /// Whether time only moves when the caller advances it ([`ManualClock`]).
    ///
    /// A transport on a simulated clock never waits in real time: a receive timeout
    /// cannot elapse while the call blocks, so `recv_timeout` returns what is
    /// deliverable at the current simulated time and otherwise `Ok(None)` at once.
    fn is_simulated(&self) -> bool;
}

/// The real monotonic clock (`std::time::Instant`), with its epoch at creation.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    epoch: Instant,
}

impl MonotonicClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }

    /// The clock's epoch.
    pub fn epoch(&self) -> Instant {
        self.epoch
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    fn is_simulated(&self) -> bool {
        false
    }
}

/// A simulated clock that only moves when [`ManualClock::advance`] or
/// [`ManualClock::set`] is called. Resolution 1 ns; starts at zero.
#[derive(Debug, Default)]
pub struct ManualClock {
    nanos: AtomicU64,
}

impl ManualClock {
    /// A clock at time zero, shared.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    /// Moves the clock forward by `dt` (saturating at about 584 years).
    pub fn advance(&self, dt: Duration) {
        let add = u64::try_from(dt.as_nanos()).unwrap_or(u64::MAX);
        let _ = self
            .nanos
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                Some(n.saturating_add(add))
            });
    }

    /// Moves the clock to `t` if that is later than now; a clock never runs backwards.
    pub fn set(&self, t: Duration) {
        let t = u64::try_from(t.as_nanos()).unwrap_or(u64::MAX);
        self.nanos.fetch_max(t, Ordering::AcqRel);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        Duration::from_nanos(self.nanos.load(Ordering::Acquire))
    }

    fn is_simulated(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manual_clock_moves_only_forward() {
        let c = ManualClock::new();
        assert_eq!(c.now(), Duration::ZERO);
        c.advance(Duration::from_micros(100));
        assert_eq!(c.now(), Duration::from_micros(100));
        c.set(Duration::from_micros(50));
        assert_eq!(c.now(), Duration::from_micros(100));
        c.set(Duration::from_millis(1));
        assert_eq!(c.now(), Duration::from_millis(1));
        assert!(c.is_simulated());
    }

    #[test]
    fn monotonic_clock_advances() {
        let c = MonotonicClock::new();
        let a = c.now();
        std::thread::sleep(Duration::from_millis(2));
        assert!(c.now() >= a + Duration::from_millis(2));
        assert!(!c.is_simulated());
    }
}
