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
    use std::time::Duration;

    use super::{Decimator, ErrorStat, LatencyHistogram, Phase, PhaseErrors};

    fn us(x: f64) -> Duration {
        Duration::from_secs_f64(x * 1e-6)
    }

    #[test]
    fn latency_quantiles_by_hand() {
        let h = LatencyHistogram::default();
        assert_eq!((h.count(), h.max_s(), h.quantile_s(0.5)), (0, 0.0, 0.0));

        // 1.5 µs (bin 1, upper edge 2 µs), 2.5 µs (edge 3 µs), 10.2 µs (edge 11 µs) and 25 ms
        // (past the 20 ms of bins: overflow). Rank = ceil(q · 4), at least 1.
        let mut h = LatencyHistogram::default();
        for l in [us(10.2), us(1.5), Duration::from_millis(25), us(2.5)] {
            h.add(l);
        }
        assert_eq!(h.count(), 4);
        assert_eq!(h.max_s(), 0.025);
        let q = |q: f64| (h.quantile_s(q) * 1e9).round() / 1e3; // µs, to the ns
        assert_eq!(q(0.0), 2.0);
        assert_eq!(q(-1.0), 2.0, "q is clamped to [0, 1]");
        assert_eq!(q(0.25), 2.0);
        assert_eq!(q(0.26), 3.0);
        assert_eq!(q(0.5), 3.0);
        assert_eq!(q(0.75), 11.0);
        assert_eq!(q(0.76), 25_000.0, "the overflow bin reports the maximum");
        assert_eq!(q(1.0), 25_000.0);
        assert_eq!(q(2.0), 25_000.0);

        // Just under 20 ms is the last bin (edge 20 ms, capped at the maximum); 20 ms itself
        // overflows.
        let mut h = LatencyHistogram::default();
        h.add(us(19_999.5));
        assert!(
            (h.quantile_s(1.0) - 0.019_999_5).abs() < 1e-12,
            "the bin edge is capped at the maximum"
        );
        h.add(us(19_999.2));
        assert!((h.quantile_s(0.5) - 0.019_999_5).abs() < 1e-12);
        let mut h = LatencyHistogram::default();
        h.add(us(20_000.5));
        h.add(Duration::from_millis(21));
        assert_eq!(h.quantile_s(0.5), 0.021, "past 20 ms is the overflow bin");

        // All-zero latencies report 0, not the first bin's edge.
        let mut h = LatencyHistogram::default();
        for _ in 0..3 {
            h.add(Duration::ZERO);
        }
        assert_eq!((h.quantile_s(0.5), h.quantile_s(1.0)), (0.0, 0.0));
        // A zero and a 0.4 µs sample: both in bin 0, whose edge 1 µs is capped at 0.4 µs.
        h.add(us(0.4));
        assert!((h.quantile_s(1.0) - 0.4e-6).abs() < 1e-15);
    }

    fn decimated(capacity: usize, n: u32) -> (Vec<f64>, u64) {
        let mut d = Decimator::new(capacity);
        for i in 0..n {
            d.push(f64::from(i), -f64::from(i));
        }
        for (x, y) in d.points() {
            assert_eq!(*y, -*x, "x and y stay paired");
        }
        (d.points().iter().map(|p| p.0).collect(), d.seen())
    }

    #[test]
    fn the_decimator_keeps_every_stride_th_point_by_hand() {
        // Capacity 4: full at 0..=3; at 4 it halves to [0, 2] (stride 2) and takes 4; at 8 it
        // halves to [0, 4] (stride 4) and takes 8; at 16 to [0, 8] (stride 8).
        assert_eq!(decimated(4, 4), (vec![0.0, 1.0, 2.0, 3.0], 4));
        assert_eq!(decimated(4, 5), (vec![0.0, 2.0, 4.0], 5));
        assert_eq!(decimated(4, 8), (vec![0.0, 2.0, 4.0, 6.0], 8));
        assert_eq!(decimated(4, 13), (vec![0.0, 4.0, 8.0, 12.0], 13));
        assert_eq!(decimated(4, 17), (vec![0.0, 8.0, 16.0], 17));
        // Capacity 3: at 3 it halves to [0, 2] (stride 2) but 3 is not a multiple of 2, so 3
        // is dropped; at 6 it halves to [0, 4] (stride 4) and 6 is dropped.
        assert_eq!(decimated(3, 4), (vec![0.0, 2.0], 4));
        assert_eq!(decimated(3, 5), (vec![0.0, 2.0, 4.0], 5));
        assert_eq!(decimated(3, 7), (vec![0.0, 4.0], 7));
        assert_eq!(decimated(3, 9), (vec![0.0, 4.0, 8.0], 9));
        // A capacity below 2 is taken as 2.
        assert_eq!(decimated(0, 3), (vec![0.0, 2.0], 3));
    }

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
