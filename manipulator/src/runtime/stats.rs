//! Run statistics with O(1) memory: running max/RMS, a fixed-bin latency histogram and a
//! decimating buffer for plots.

use std::time::Duration;

/// Running maximum of |e| and RMS of e.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStat {
    /// Largest |e| seen (in the unit of e).
    pub max_abs: f64,
    sum_sq: f64,
    /// Samples seen.
    pub count: u64,
}

impl ErrorStat {
    /// Adds one sample.
    pub fn add(&mut self, e: f64) {
        if e.is_finite() {
            self.max_abs = self.max_abs.max(e.abs());
            self.sum_sq += e * e;
            self.count += 1;
        }
    }

    /// Root mean square (0 without samples).
    pub fn rms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.sum_sq / self.count as f64).sqrt()
        }
    }
}

/// Width of one latency bin, s.
pub const LATENCY_BIN_S: f64 = 1e-6;
/// Number of latency bins (1 µs each, 0–20 ms); longer latencies fall into an overflow bin.
pub const LATENCY_BINS: usize = 20_000;

/// Latency histogram: 1 µs bins up to 20 ms plus an overflow bin; the exact maximum is kept.
/// Percentiles are bin upper edges (1 µs resolution); in the overflow bin, the maximum.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Box<[u64]>,
    overflow: u64,
    count: u64,
    max_s: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; LATENCY_BINS].into_boxed_slice(),
            overflow: 0,
            count: 0,
            max_s: 0.0,
        }
    }
}

impl LatencyHistogram {
    /// Adds one latency.
    pub fn add(&mut self, latency: Duration) {
        let s = latency.as_secs_f64();
        self.max_s = self.max_s.max(s);
        self.count += 1;
        let bin = (s / LATENCY_BIN_S).floor();
        if bin < LATENCY_BINS as f64 {
            self.bins[bin as usize] += 1;
        } else {
            self.overflow += 1;
        }
    }

    /// Number of latencies added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest latency, s.
    pub fn max_s(&self) -> f64 {
        self.max_s
    }

    /// The `q`-quantile (0..=1), s: the upper edge of the bin holding it (0 without samples).
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                // A bin whose samples are all zero latency reports 0, not the bin edge.
                if i == 0 && self.max_s == 0.0 {
                    return 0.0;
                }
                return ((i + 1) as f64 * LATENCY_BIN_S).min(self.max_s);
            }
        }
        self.max_s
    }
}

/// Keeps at most `capacity` points of a long series for plotting: when full, every other
/// point is dropped and the stride doubles. Memory is fixed.
#[derive(Debug, Clone)]
pub struct Decimator {
    points: Vec<(f64, f64)>,
    capacity: usize,
    stride: u64,
    seen: u64,
}

impl Decimator {
    /// A buffer of at most `capacity` (≥ 2) points.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            points: Vec::with_capacity(capacity),
            capacity,
            stride: 1,
            seen: 0,
        }
    }

    /// Offers one point.
    pub fn push(&mut self, x: f64, y: f64) {
        if self.seen.is_multiple_of(self.stride) {
            if self.points.len() == self.capacity {
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
                if !self.seen.is_multiple_of(self.stride) {
                    self.seen += 1;
                    return;
                }
            }
            self.points.push((x, y));
        }
        self.seen += 1;
    }

    /// The kept points, in order.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }

    /// Points offered so far.
    pub fn seen(&self) -> u64 {
        self.seen
    }
}
