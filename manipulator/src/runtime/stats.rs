//! Run statistics with O(1) memory: running max/RMS, a fixed-bin latency histogram and a
//! decimating buffer for plots.

use std::time::Duration;

use super::phases::Phase;

/// Running maximum of |e| (with the time it occurred), RMS of e, and the count.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ErrorStat {
    max_abs: f64,
    max_at_s: f64,
    sum_sq: f64,
    /// Samples seen.
    pub count: u64,
}

impl ErrorStat {
    /// Adds one sample `e` taken at run time `t_s` (s); a non-finite `e` is not counted.
    pub fn add(&mut self, e: f64, t_s: f64) {
        if e.is_finite() {
            if self.count == 0 || e.abs() > self.max_abs {
                self.max_abs = e.abs();
                self.max_at_s = t_s;
            }
            self.sum_sq += e * e;
            self.count += 1;
        }
    }

    /// Largest |e| (in the unit of e), `None` without samples.
    pub fn max_abs(&self) -> Option<f64> {
        (self.count > 0).then_some(self.max_abs)
    }

    /// Run time of the largest |e|, s (`None` without samples).
    pub fn max_at_s(&self) -> Option<f64> {
        (self.count > 0).then_some(self.max_at_s)
    }

    /// Root mean square, `None` without samples.
    pub fn rms(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.sum_sq / self.count as f64).sqrt())
    }
}

/// One [`ErrorStat`] per phase of the run ([`Phase::ALL`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseErrors([ErrorStat; 4]);

impl PhaseErrors {
    /// Adds `e` at `t_s` to `phase`'s statistic.
    pub fn add(&mut self, phase: Phase, e: f64, t_s: f64) {
        self.0[phase.index()].add(e, t_s);
    }

    /// The statistic of one phase.
    pub fn phase(&self, phase: Phase) -> &ErrorStat {
        &self.0[phase.index()]
    }

    /// The whole run's largest |e|: the value, its phase and its time (s); `None` without
    /// samples. A tie goes to the phase listed first in [`Phase::ALL`].
    pub fn whole_run_max(&self) -> Option<(f64, Phase, f64)> {
        let mut best: Option<(f64, Phase, f64)> = None;
        for p in Phase::ALL {
            let st = self.phase(p);
            if let (Some(v), Some(t)) = (st.max_abs(), st.max_at_s())
                && best.is_none_or(|(b, _, _)| v > b)
            {
                best = Some((v, p, t));
            }
        }
        best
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

#[cfg(test)]
mod tests {
    use super::{ErrorStat, Phase, PhaseErrors};

    #[test]
    fn an_empty_window_has_no_figures_not_zeros() {
        let e = ErrorStat::default();
        assert_eq!((e.max_abs(), e.rms(), e.max_at_s()), (None, None, None));
        assert_eq!(PhaseErrors::default().whole_run_max(), None);
        // A non-finite sample is not counted.
        let mut e = ErrorStat::default();
        e.add(f64::NAN, 1.0);
        assert_eq!(e.max_abs(), None);
    }

    #[test]
    fn figures_by_hand() {
        let mut e = ErrorStat::default();
        for (v, t) in [(3.0, 0.1), (-4.0, 0.2), (4.0, 0.3), (0.0, 0.4)] {
            e.add(v, t);
        }
        assert_eq!(e.max_abs(), Some(4.0));
        // The first occurrence of the largest |e| keeps its time.
        assert_eq!(e.max_at_s(), Some(0.2));
        // RMS of (3, −4, 4, 0): √(41/4).
        assert_eq!(e.rms(), Some((41.0f64 / 4.0).sqrt()));
        assert_eq!(e.count, 4);
    }

    #[test]
    fn the_whole_run_maximum_names_its_phase_and_time() {
        let mut p = PhaseErrors::default();
        p.add(Phase::Moving, 2e-7, 0.05);
        p.add(Phase::Rest, 1e-9, 0.09);
        p.add(Phase::Settling, -2.2e-6, 0.021);
        p.add(Phase::Approach, 5e-7, -0.01);
        assert_eq!(p.whole_run_max(), Some((2.2e-6, Phase::Settling, 0.021)));
        assert_eq!(p.phase(Phase::Moving).max_abs(), Some(2e-7));
        assert_eq!(p.phase(Phase::Rest).count, 1);
    }
}
