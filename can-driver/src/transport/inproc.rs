//! An in-process CAN bus for simulation and fast tests.
//!
//! Every frame one [`BusEndpoint`] sends is delivered to every *other* endpoint whose
//! filters pass it, as on a CAN bus (the sender does not receive its own frames, as
//! with SocketCAN's default `recv_own_msgs = false`). Frames are the same [`Frame`]
//! values the SocketCAN transport carries, byte for byte.
//!
//! Delivery follows a [`Clock`]: a frame sent at time `t` becomes receivable at
//! `t + latency + U(0, jitter)` and is never delivered before a frame sent earlier to
//! the same endpoint (CAN does not reorder). Each delivery is dropped independently
//! with probability `drop_probability`. Jitter and drops come from a seeded generator
//! (SplitMix64), so a run with the same seed, the same clock and the same sequence of
//! calls is reproducible exactly. With a [`ManualClock`](super::ManualClock) the whole
//! bus runs in simulated time and no call ever waits in real time.
//!
//! An endpoint's receive queue holds at most `queue_capacity` items; beyond that frames
//! are dropped and one RX-overflow [`BusError`] is queued after the last frame that fit, as a
//! real controller would report it.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use super::bus_error::BusError;
use super::clock::Clock;
use super::{Received, RxEvent, Transport};
use crate::errors::Error;
use crate::frame::{Frame, ReceiveFilter};
use crate::ids::CanId;

/// Settings of an [`InProcessBus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusConfig {
    /// Fixed delivery latency. Default 0.
    pub latency: Duration,
    /// Extra latency drawn uniformly from `[0, jitter]` per delivery. Default 0.
    pub jitter: Duration,
    /// Probability that one delivery (one frame to one endpoint) is lost, `0..=1`. Default 0.
    pub drop_probability: f64,
    /// Seed of the jitter/drop generator. Default 0.
    pub seed: u64,
    /// Whether the bus carries CAN FD frames. Default `true`.
    pub fd: bool,
    /// Receive queue capacity per endpoint, items. Default 65 536.
    pub queue_capacity: usize,
}

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            latency: Duration::ZERO,
            jitter: Duration::ZERO,
            drop_probability: 0.0,
            seed: 0,
            fd: true,
            queue_capacity: 65_536,
        }
    }
}

/// Counters of an [`InProcessBus`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusStats {
    /// Frames sent by all endpoints.
    pub sent: u64,
    /// Deliveries queued (one per receiving endpoint).
    pub delivered: u64,
    /// Deliveries dropped by the drop probability.
    pub dropped: u64,
    /// Deliveries dropped because a receive queue was full.
    pub overflowed: u64,
}

#[derive(Debug)]
struct Pending {
    at: Duration,
    event: RxEvent,
}

#[derive(Debug)]
struct Slot {
    queue: VecDeque<Pending>,
    filters: Vec<ReceiveFilter>,
    last_at: Duration,
}

#[derive(Debug)]
struct State {
    slots: Vec<Option<Slot>>,
    rng: SplitMix64,
    stats: BusStats,
}

#[derive(Debug)]
struct Shared {
    config: BusConfig,
    clock: Arc<dyn Clock>,
    state: Mutex<State>,
    arrived: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // No code path panics while holding the lock, so a poisoned state is still
        // consistent; recover it rather than propagate a panic.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): small, fast, and fixed forever, so seeded
/// runs stay reproducible across dependency upgrades.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 bits.
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// An in-process CAN bus. Cheap to clone (all clones are the same bus).
#[derive(Debug, Clone)]
pub struct InProcessBus {
    shared: Arc<Shared>,
}

impl InProcessBus {
    /// A bus with `config`, delivering by `clock`.
    pub fn new(config: BusConfig, clock: Arc<dyn Clock>) -> Result<Self, Error> {
        if !(0.0..=1.0).contains(&config.drop_probability) {
            return Err(Error::InvalidArgument {
                name: "drop_probability",
                reason: format!("{} is not in [0, 1]", config.drop_probability),
            });
        }
        if config.queue_capacity == 0 {
            return Err(Error::InvalidArgument {
                name: "queue_capacity",
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self {
            shared: Arc::new(Shared {
                config,
                clock,
                state: Mutex::new(State {
                    slots: Vec::new(),
                    rng: SplitMix64(config.seed),
                    stats: BusStats::default(),
                }),
                arrived: Condvar::new(),
            }),
        })
    }

    /// A new endpoint on the bus, receiving every frame (filter
    /// [`ReceiveFilter::accept_all`]) sent after its creation.
    pub fn endpoint(&self) -> BusEndpoint {
        let mut st = self.shared.lock();
        let slot = Slot {
            queue: VecDeque::new(),
            filters: vec![ReceiveFilter::accept_all()],
            last_at: Duration::ZERO,
        };
        let index = match st.slots.iter().position(Option::is_none) {
            Some(i) => {
                st.slots[i] = Some(slot);
                i
            }
            None => {
                st.slots.push(Some(slot));
                st.slots.len() - 1
            }
        };
        BusEndpoint {
            shared: Arc::clone(&self.shared),
            index,
        }
    }

    /// Queues a bus error event at every endpoint, now (no latency, never dropped).
    pub fn inject_bus_error(&self, error: BusError) {
        self.inject(RxEvent::BusError(error));
    }

    /// Queues a remote frame (RTR) of `id` and data length code `dlc` at every endpoint,
    /// whatever its filters, now: another device's request (CiA 301 node guarding sends
    /// them), which the protocol does not use.
    pub fn inject_remote(&self, id: CanId, dlc: u8) {
        self.inject(RxEvent::Remote { id, dlc });
    }

    /// Queues `event` at every endpoint, now (no latency, never dropped).
    fn inject(&self, event: RxEvent) {
        let now = self.shared.clock.now();
        let cap = self.shared.config.queue_capacity;
        let mut st = self.shared.lock();
        for slot in st.slots.iter_mut().flatten() {
            if slot.queue.len() < cap {
                let at = now.max(slot.last_at);
                slot.last_at = at;
                slot.queue.push_back(Pending { at, event });
            }
        }
        drop(st);
        self.shared.arrived.notify_all();
    }

    /// The bus counters.
    pub fn stats(&self) -> BusStats {
        self.shared.lock().stats
    }

    /// The bus's clock.
    pub fn clock(&self) -> Arc<dyn Clock> {
        Arc::clone(&self.shared.clock)
    }
}

/// One node's connection to an [`InProcessBus`]. Dropping it detaches it from the bus.
#[derive(Debug)]
pub struct BusEndpoint {
    shared: Arc<Shared>,
    index: usize,
}

impl BusEndpoint {
    fn pop_due(&self, st: &mut State, now: Duration) -> Option<Received> {
        let slot = st.slots.get_mut(self.index)?.as_mut()?;
        if slot.queue.front().is_some_and(|p| p.at <= now) {
            slot.queue.pop_front().map(|p| Received {
                event: p.event,
                timestamp: p.at,
                kernel_time: None,
            })
        } else {
            None
        }
    }

    fn next_due(&self, st: &State) -> Option<Duration> {
        st.slots
            .get(self.index)?
            .as_ref()?
            .queue
            .front()
            .map(|p| p.at)
    }

    /// Number of items waiting (due or not yet due).
    pub fn pending(&self) -> usize {
        let st = self.shared.lock();
        st.slots
            .get(self.index)
            .and_then(Option::as_ref)
            .map_or(0, |s| s.queue.len())
    }
}

impl Drop for BusEndpoint {
    fn drop(&mut self) {
        let mut st = self.shared.lock();
        if let Some(slot) = st.slots.get_mut(self.index) {
            *slot = None;
        }
    }
}

impl Transport for BusEndpoint {
    fn send(&self, frame: &Frame) -> Result<(), Error> {
        let cfg = &self.shared.config;
        if frame.is_fd() && !cfg.fd {
            return Err(Error::FdUnsupported {
                transport: self.name(),
            });
        }
        let now = self.shared.clock.now();
        let jitter_ns = u64::try_from(cfg.jitter.as_nanos()).unwrap_or(u64::MAX);
        let mut guard = self.shared.lock();
        let st = &mut *guard;
        st.stats.sent += 1;
        for (i, slot) in st.slots.iter_mut().enumerate() {
            let Some(slot) = slot else { continue };
            if i == self.index || !slot.filters.iter().any(|f| f.matches(frame.id())) {
                continue;
            }
            // Draw both numbers for every delivery so the generator's sequence does
            // not depend on which draws happen to be used.
            let drop_draw = st.rng.next_f64();
            let jitter_draw = st.rng.next_u64();
            if drop_draw < cfg.drop_probability {
                st.stats.dropped += 1;
                continue;
            }
            if slot.queue.len() >= cfg.queue_capacity {
                st.stats.overflowed += 1;
                let already = matches!(
                    slot.queue.back(),
                    Some(Pending { event: RxEvent::BusError(e), .. }) if e.is_rx_overflow()
                );
                if !already {
                    // The report may exceed the capacity by this one item.
                    slot.queue.push_back(Pending {
                        at: now.max(slot.last_at),
                        event: RxEvent::BusError(BusError::rx_overflow()),
                    });
                }
                continue;
            }
            let jitter = if jitter_ns == 0 {
                Duration::ZERO
            } else {
                Duration::from_nanos(jitter_draw % (jitter_ns.saturating_add(1)))
            };
            let at = (now + cfg.latency + jitter).max(slot.last_at);
            slot.last_at = at;
            slot.queue.push_back(Pending {
                at,
                event: RxEvent::Frame(*frame),
            });
            st.stats.delivered += 1;
        }
        drop(guard);
        self.shared.arrived.notify_all();
        Ok(())
    }

    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, Error> {
        let clock = &self.shared.clock;
        let deadline = clock.now().saturating_add(timeout);
        let mut st = self.shared.lock();
        loop {
            let now = clock.now();
            if let Some(r) = self.pop_due(&mut st, now) {
                return Ok(Some(r));
            }
            if clock.is_simulated() || now >= deadline {
                return Ok(None);
            }
            let until = self.next_due(&st).map_or(deadline, |t| t.min(deadline));
            let wait = until.saturating_sub(now).max(Duration::from_micros(1));
            st = self
                .shared
                .arrived
                .wait_timeout(st, wait)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    fn try_recv(&self) -> Result<Option<Received>, Error> {
        let now = self.shared.clock.now();
        let mut st = self.shared.lock();
        Ok(self.pop_due(&mut st, now))
    }

    fn set_filters(&self, filters: &[ReceiveFilter]) -> Result<(), Error> {
        let mut st = self.shared.lock();
        match st.slots.get_mut(self.index).and_then(Option::as_mut) {
            Some(slot) => {
                slot.filters = filters.to_vec();
                Ok(())
            }
            None => Err(Error::Closed),
        }
    }

    fn supports_fd(&self) -> bool {
        self.shared.config.fd
    }

    fn now(&self) -> Duration {
        self.shared.clock.now()
    }

    fn name(&self) -> String {
        format!("in-process bus endpoint #{}", self.index)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::ids::{CanId, NodeId};
    use crate::transport::clock::{ManualClock, MonotonicClock};

    fn frame(id: u16, b: u8) -> Frame {
        Frame::new(CanId::standard(id).unwrap(), &[b]).unwrap()
    }

    #[test]
    fn frames_reach_all_other_endpoints_byte_identical() {
        let bus = InProcessBus::new(BusConfig::default(), ManualClock::new()).unwrap();
        let (a, b, c) = (bus.endpoint(), bus.endpoint(), bus.endpoint());
        let f = Frame::new_fd(CanId::standard(0x281).unwrap(), &[7; 48], true).unwrap();
        a.send(&f).unwrap();
        assert_eq!(b.try_recv().unwrap().unwrap().frame(), Some(&f));
        assert_eq!(c.try_recv().unwrap().unwrap().frame(), Some(&f));
        assert!(a.try_recv().unwrap().is_none(), "no echo to the sender");
    }

    #[test]
    fn latency_follows_the_manual_clock() {
        let clock = ManualClock::new();
        let cfg = BusConfig {
            latency: Duration::from_micros(100),
            ..BusConfig::default()
        };
        let bus = InProcessBus::new(cfg, clock.clone()).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        a.send(&frame(0x181, 1)).unwrap();
        assert!(b.recv_timeout(Duration::from_secs(1)).unwrap().is_none());
        clock.advance(Duration::from_micros(99));
        assert!(b.try_recv().unwrap().is_none());
        clock.advance(Duration::from_micros(1));
        let r = b.try_recv().unwrap().unwrap();
        assert_eq!(r.timestamp, Duration::from_micros(100));
    }

    #[test]
    fn drops_are_seeded_and_reproducible() {
        let run = |seed| {
            let cfg = BusConfig {
                drop_probability: 0.3,
                seed,
                ..BusConfig::default()
            };
            let bus = InProcessBus::new(cfg, ManualClock::new()).unwrap();
            let (a, b) = (bus.endpoint(), bus.endpoint());
            let mut got = Vec::new();
            for i in 0..1000u32 {
                a.send(&frame(0x181, i as u8)).unwrap();
                if let Some(r) = b.try_recv().unwrap() {
                    got.push(i);
                    assert_eq!(r.frame().unwrap().data(), &[i as u8]);
                }
            }
            (got, bus.stats())
        };
        let (g1, s1) = run(42);
        let (g2, s2) = run(42);
        let (g3, _) = run(43);
        assert_eq!(g1, g2);
        assert_eq!(s1, s2);
        assert_ne!(g1, g3);
        // 1000 trials at p = 0.3: mean 300, sd 14.5; ±6 sd.
        assert!((213..=387).contains(&s1.dropped), "{}", s1.dropped);
        assert_eq!(s1.dropped + s1.delivered, 1000);
    }

    #[test]
    fn jitter_never_reorders() {
        let clock = ManualClock::new();
        let cfg = BusConfig {
            latency: Duration::from_micros(50),
            jitter: Duration::from_micros(200),
            seed: 7,
            ..BusConfig::default()
        };
        let bus = InProcessBus::new(cfg, clock.clone()).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        for i in 0..100u8 {
            a.send(&frame(0x181, i)).unwrap();
            clock.advance(Duration::from_micros(10));
        }
        clock.advance(Duration::from_millis(10));
        let mut last = Duration::ZERO;
        for i in 0..100u8 {
            let r = b.try_recv().unwrap().unwrap();
            assert_eq!(r.frame().unwrap().data(), &[i]);
            assert!(r.timestamp >= last);
            last = r.timestamp;
        }
    }

    #[test]
    fn filters_and_bus_errors() {
        let bus = InProcessBus::new(BusConfig::default(), ManualClock::new()).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        b.set_filters(&crate::frame::node_filters(&[NodeId::new(2).unwrap()]))
            .unwrap();
        a.send(&frame(0x181, 0)).unwrap();
        a.send(&frame(0x182, 1)).unwrap();
        a.send(&frame(0x080, 2)).unwrap();
        bus.inject_bus_error(BusError::bus_off());
        let ids: Vec<_> = std::iter::from_fn(|| b.try_recv().unwrap())
            .map(|r| match r.event {
                RxEvent::Frame(f) => f.id().raw(),
                RxEvent::BusError(e) => {
                    assert!(e.is_bus_off());
                    0xFFFF
                }
                RxEvent::Remote { .. } => unreachable!(),
            })
            .collect();
        assert_eq!(ids, vec![0x182, 0x080, 0xFFFF]);
    }

    #[test]
    fn overflow_is_reported() {
        let cfg = BusConfig {
            queue_capacity: 4,
            ..BusConfig::default()
        };
        let bus = InProcessBus::new(cfg, ManualClock::new()).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        for i in 0..10 {
            a.send(&frame(0x181, i)).unwrap();
        }
        let items: Vec<_> = std::iter::from_fn(|| b.try_recv().unwrap()).collect();
        assert_eq!(items.len(), 5);
        assert!(matches!(items[4].event, RxEvent::BusError(e) if e.is_rx_overflow()));
        assert_eq!(bus.stats().overflowed, 6);
    }

    #[test]
    fn real_clock_recv_waits_for_a_frame_from_another_thread() {
        let bus = InProcessBus::new(BusConfig::default(), Arc::new(MonotonicClock::new())).unwrap();
        let (a, b) = (bus.endpoint(), bus.endpoint());
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            a.send(&frame(0x181, 9)).unwrap();
        });
        let r = b.recv_timeout(Duration::from_secs(5)).unwrap().unwrap();
        assert_eq!(r.frame().unwrap().data(), &[9]);
        t.join().unwrap();
        let t0 = std::time::Instant::now();
        assert!(b.recv_timeout(Duration::from_millis(30)).unwrap().is_none());
        assert!(t0.elapsed() >= Duration::from_millis(30));
    }
}
