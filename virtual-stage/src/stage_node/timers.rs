//! The node's timers: the heartbeat it produces, the controller heartbeat it consumes (and its
//! timeout), the command watchdog's time, the readings held back by the delay injection, and
//! which of them is due next ([`Timers::next_event`]). They hold times, not actions: the node
//! asks what is due and does it.

use std::collections::VecDeque;
use std::time::Duration;

use can_driver::Frame;
use can_driver::protocol::Parameter;

use crate::config::NodeConfig;

/// The command watchdog time: a number of loop periods (the config) or seconds (written).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Watchdog {
    Periods(u32),
    Seconds(f64),
}

/// A timed event of the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Timed {
    /// Send the heartbeat.
    Heartbeat,
    /// A command watchdog runs out.
    Watchdog,
    /// The controller's heartbeat is overdue.
    HeartbeatTimeout,
    /// A delayed reading goes out.
    Delayed,
}

/// The node's clocks of things to do.
#[derive(Debug)]
pub(crate) struct Timers {
    loop_rate_hz: f64,
    watchdog: Watchdog,
    heartbeat_period: Duration,
    next_heartbeat: Duration,
    heartbeat_timeout: Option<Duration>,
    last_controller_heartbeat: Option<Duration>,
    /// Readings held back, each with the time it goes out (in time order).
    delayed: VecDeque<(Duration, Frame)>,
}

impl Timers {
    /// The timers of `config`, the first heartbeat due at `now`.
    pub(crate) fn new(config: &NodeConfig, now: Duration) -> Self {
        Self {
            loop_rate_hz: config.loop_rate_hz,
            watchdog: Watchdog::Periods(config.command_watchdog_periods),
            heartbeat_period: Duration::from_secs_f64(config.heartbeat_period_s),
            next_heartbeat: now,
            heartbeat_timeout: config.heartbeat_timeout_s.map(Duration::from_secs_f64),
            last_controller_heartbeat: None,
            delayed: VecDeque::new(),
        }
    }

    /// The command watchdog time: `periods / loop_rate_hz` or the seconds written.
    pub(crate) fn watchdog_time(&self) -> Duration {
        let s = match self.watchdog {
            Watchdog::Periods(n) => f64::from(n) / self.loop_rate_hz,
            Watchdog::Seconds(s) => s,
        };
        Duration::from_secs_f64(s)
    }

    /// After the boot-up heartbeat at `now`: the next one is a period later.
    pub(crate) fn booted(&mut self, now: Duration) {
        self.next_heartbeat = now + self.heartbeat_period;
    }

    /// The heartbeat due was sent at `at`: the next is a period after it was due, or a period
    /// after `at` when that is already past.
    pub(crate) fn heartbeat_sent(&mut self, at: Duration) {
        self.next_heartbeat += self.heartbeat_period;
        if self.next_heartbeat <= at {
            self.next_heartbeat = at + self.heartbeat_period;
        }
    }

    /// The controller's heartbeat arrived at `t`.
    pub(crate) fn controller_heartbeat(&mut self, t: Duration) {
        self.last_controller_heartbeat = Some(t);
    }

    /// The controller's heartbeat timed out at `at`: its silence, and it is forgotten (the
    /// timeout fires once).
    pub(crate) fn heartbeat_timed_out(&mut self, at: Duration) -> Duration {
        let silence = self
            .last_controller_heartbeat
            .map_or(Duration::ZERO, |l| at.saturating_sub(l));
        self.last_controller_heartbeat = None;
        silence
    }

    /// At reset: no controller heartbeat seen.
    pub(crate) fn forget_controller(&mut self) {
        self.last_controller_heartbeat = None;
    }

    /// Holds `frame` back until `at`.
    pub(crate) fn delay(&mut self, at: Duration, frame: Frame) {
        self.delayed.push_back((at, frame));
    }

    /// The oldest delayed frame (due now).
    pub(crate) fn take_delayed(&mut self) -> Option<Frame> {
        self.delayed.pop_front().map(|(_, f)| f)
    }

    /// The earliest event and its time: the heartbeat once `booted`; when `operational`, the
    /// watchdog (`oldest_command` + watchdog time) and the controller heartbeat timeout; the
    /// first delayed reading. On a tie the first of that order.
    pub(crate) fn next_event(
        &self,
        booted: bool,
        operational: bool,
        oldest_command: Option<Duration>,
    ) -> Option<(Duration, Timed)> {
        let watchdog = if operational {
            let wd = self.watchdog_time();
            oldest_command.map(|t| t + wd)
        } else {
            None
        };
        let heartbeat_timeout = match (operational, self.heartbeat_timeout) {
            (true, Some(to)) => self.last_controller_heartbeat.map(|last| last + to),
            _ => None,
        };
        [
            (booted.then_some(self.next_heartbeat), Timed::Heartbeat),
            (watchdog, Timed::Watchdog),
            (heartbeat_timeout, Timed::HeartbeatTimeout),
            (self.delayed.front().map(|d| d.0), Timed::Delayed),
        ]
        .into_iter()
        .filter_map(|(t, e)| t.map(|t| (t, e)))
        .fold(None, |best, (t, e)| match best {
            Some((b, _)) if t >= b => best,
            _ => Some((t, e)),
        })
    }

    /// Writes a node-wide parameter at `t` (a new heartbeat period starts at `t`).
    pub(crate) fn apply(&mut self, p: Parameter, t: Duration) {
        match p {
            Parameter::LoopRate { rate_hz } => self.loop_rate_hz = rate_hz,
            Parameter::CommandWatchdog { timeout_s } => {
                self.watchdog = Watchdog::Seconds(timeout_s);
            }
            Parameter::HeartbeatPeriod { period_s } => {
                self.heartbeat_period = Duration::from_secs_f64(period_s);
                self.next_heartbeat = t + self.heartbeat_period;
            }
            Parameter::HeartbeatTimeout { timeout_s } => {
                self.heartbeat_timeout = Some(Duration::from_secs_f64(timeout_s));
            }
            _ => {}
        }
    }

    /// The node-wide parameters with the values in effect: loop rate, command watchdog (the
    /// written time, else the periods at the loop rate now), heartbeat period, and the
    /// controller heartbeat timeout only once set (it is not watched until then).
    pub(crate) fn in_effect(&self) -> Vec<Parameter> {
        let mut list = vec![
            Parameter::LoopRate {
                rate_hz: self.loop_rate_hz,
            },
            Parameter::CommandWatchdog {
                timeout_s: self.watchdog_time().as_secs_f64(),
            },
            Parameter::HeartbeatPeriod {
                period_s: self.heartbeat_period.as_secs_f64(),
            },
        ];
        if let Some(timeout) = self.heartbeat_timeout {
            list.push(Parameter::HeartbeatTimeout {
                timeout_s: timeout.as_secs_f64(),
            });
        }
        list
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    fn timers() -> Timers {
        // 2 kHz loop, 10 periods of watchdog (5 ms), heartbeat every 100 ms.
        Timers::new(&NodeConfig::default(), ms(0))
    }

    /// CiA 301's heartbeat producer keeps its period: a heartbeat sent late (at 130 ms, due at
    /// 100 ms) is followed by the next at 200 ms, on the grid; one sent more than a period late
    /// (at 320 ms, due at 200 ms) starts a new grid, 420 ms.
    #[test]
    fn a_late_heartbeat_keeps_the_grid_unless_it_is_a_period_late() {
        let mut t = timers();
        t.booted(ms(0));
        let next = |t: &Timers| t.next_event(true, false, None).map(|e| e.0);
        assert_eq!(next(&t), Some(ms(100)));
        t.heartbeat_sent(ms(130));
        assert_eq!(next(&t), Some(ms(200)));
        t.heartbeat_sent(ms(320));
        assert_eq!(next(&t), Some(ms(420)));
    }

    #[test]
    fn the_watchdog_time_is_periods_over_the_loop_rate_until_seconds_are_written() {
        let mut t = timers();
        assert_eq!(t.watchdog_time(), ms(5));
        t.apply(Parameter::LoopRate { rate_hz: 1000.0 }, ms(0));
        assert_eq!(t.watchdog_time(), ms(10));
        t.apply(Parameter::CommandWatchdog { timeout_s: 0.002 }, ms(0));
        assert_eq!(t.watchdog_time(), ms(2));
    }

    #[test]
    fn the_values_in_effect_follow_the_loop_rate_until_a_watchdog_time_is_written() {
        let mut t = timers();
        // The config's defaults: 2 kHz, 10 periods = 5 ms, heartbeat 100 ms, no timeout.
        let defaults = vec![
            Parameter::LoopRate { rate_hz: 2000.0 },
            Parameter::CommandWatchdog { timeout_s: 0.005 },
            Parameter::HeartbeatPeriod { period_s: 0.1 },
        ];
        assert_eq!(t.in_effect(), defaults);
        t.apply(Parameter::LoopRate { rate_hz: 1000.0 }, ms(0));
        t.apply(Parameter::HeartbeatTimeout { timeout_s: 0.05 }, ms(0));
        assert_eq!(
            t.in_effect(),
            vec![
                Parameter::LoopRate { rate_hz: 1000.0 },
                Parameter::CommandWatchdog { timeout_s: 0.01 },
                Parameter::HeartbeatPeriod { period_s: 0.1 },
                Parameter::HeartbeatTimeout { timeout_s: 0.05 },
            ]
        );
        t.apply(Parameter::CommandWatchdog { timeout_s: 0.002 }, ms(0));
        t.apply(Parameter::LoopRate { rate_hz: 4000.0 }, ms(0));
        assert_eq!(
            t.in_effect()[1],
            Parameter::CommandWatchdog { timeout_s: 0.002 },
            "a written time stays"
        );
    }

    #[test]
    fn the_next_event_is_the_earliest_and_the_heartbeat_on_a_tie() {
        let mut t = timers();
        assert_eq!(t.next_event(false, true, None), None, "nothing before boot");
        t.booted(ms(0));
        assert_eq!(
            t.next_event(true, false, Some(ms(1))),
            Some((ms(100), Timed::Heartbeat))
        );
        // Operational, last command at 3 ms: the watchdog at 3 + 5 ms.
        assert_eq!(
            t.next_event(true, true, Some(ms(3))),
            Some((ms(8), Timed::Watchdog))
        );
        // A watchdog due at the heartbeat's time: the heartbeat first.
        assert_eq!(
            t.next_event(true, true, Some(ms(95))),
            Some((ms(100), Timed::Heartbeat))
        );
        t.apply(Parameter::HeartbeatTimeout { timeout_s: 0.05 }, ms(0));
        assert_eq!(
            t.next_event(true, true, None),
            Some((ms(100), Timed::Heartbeat))
        );
        t.controller_heartbeat(ms(20));
        assert_eq!(
            t.next_event(true, true, None),
            Some((ms(70), Timed::HeartbeatTimeout))
        );
        assert_eq!(
            t.next_event(true, false, None),
            Some((ms(100), Timed::Heartbeat))
        );
        t.delay(
            ms(60),
            Frame::new(can_driver::CanId::standard(0x181).expect("id"), &[]).expect("frame"),
        );
        assert_eq!(
            t.next_event(true, true, None),
            Some((ms(60), Timed::Delayed))
        );
    }

    #[test]
    fn a_late_heartbeat_is_rescheduled_a_period_after_it_went_out() {
        let mut t = timers();
        t.booted(ms(0));
        t.heartbeat_sent(ms(100));
        assert_eq!(
            t.next_event(true, false, None),
            Some((ms(200), Timed::Heartbeat))
        );
        t.heartbeat_sent(ms(350));
        assert_eq!(
            t.next_event(true, false, None),
            Some((ms(450), Timed::Heartbeat))
        );
    }

    #[test]
    fn the_heartbeat_timeout_reports_the_silence_once() {
        let mut t = timers();
        t.apply(Parameter::HeartbeatTimeout { timeout_s: 0.05 }, ms(0));
        t.controller_heartbeat(ms(20));
        assert_eq!(t.heartbeat_timed_out(ms(71)), ms(51));
        assert_eq!(t.next_event(false, true, None), None);
        assert_eq!(t.heartbeat_timed_out(ms(80)), Duration::ZERO);
    }
}
