//! Plot decimation for `flexstage plan` with bounded memory: a min/max envelope per pixel
//! column, so no spike is hidden however long the plan.

/// Every sample is kept up to this many (the plots of the shipped plans keep all of theirs).
pub const KEEP_ALL: usize = 8000;
/// Columns of the envelope past [`KEEP_ALL`] samples: at most 2 points per column and key.
pub const COLUMNS: usize = 2000;

/// A kept candidate: its sample index and point.
type Candidate = (usize, (f64, f64));

/// The points of one plotted series: every point for a short plan; for a long one, in each of
/// [`COLUMNS`] runs of consecutive samples, the points where each key (the y value of a time
/// series; x and y of a path in the plane) is smallest and largest, in sample order.
#[derive(Debug, Clone)]
pub struct Envelope {
    samples: usize,
    keys: usize,
    points: Vec<(f64, f64)>,
    /// The current column and its candidates `(sample, point)`: per key, min then max.
    column: Option<(usize, Vec<Candidate>)>,
}

impl Envelope {
    /// An envelope over `samples` samples that keeps the extremes of `keys` (1: y; 2: x and y).
    pub fn new(samples: usize, keys: usize) -> Self {
        Self {
            samples,
            keys: keys.clamp(1, 2),
            points: Vec::new(),
            column: None,
        }
    }

    /// Offers sample `k`'s point.
    pub fn push(&mut self, k: usize, p: (f64, f64)) {
        if self.samples <= KEEP_ALL {
            self.points.push(p);
            return;
        }
        let col = k.saturating_mul(COLUMNS) / self.samples.max(1);
        let key = |p: (f64, f64), i: usize| if i == 0 && self.keys == 2 { p.0 } else { p.1 };
        match &mut self.column {
            Some((c, cands)) if *c == col => {
                for i in 0..self.keys {
                    let v = key(p, i);
                    if v < key(cands[2 * i].1, i) {
                        cands[2 * i] = (k, p);
                    }
                    if v > key(cands[2 * i + 1].1, i) {
                        cands[2 * i + 1] = (k, p);
                    }
                }
            }
            _ => {
                self.flush();
                self.column = Some((col, vec![(k, p); 2 * self.keys]));
            }
        }
    }

    fn flush(&mut self) {
        if let Some((_, mut cands)) = self.column.take() {
            cands.sort_by_key(|c| c.0);
            cands.dedup_by_key(|c| c.0);
            self.points.extend(cands.into_iter().map(|c| c.1));
        }
    }

    /// The kept points, in sample order.
    pub fn finish(mut self) -> Vec<(f64, f64)> {
        self.flush();
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::{COLUMNS, Envelope, KEEP_ALL};

    #[test]
    fn a_short_series_keeps_every_point() {
        let mut e = Envelope::new(3, 1);
        for k in 0..3 {
            e.push(k, (k as f64, -(k as f64)));
        }
        assert_eq!(e.finish(), vec![(0.0, 0.0), (1.0, -1.0), (2.0, -2.0)]);
    }

    #[test]
    fn a_one_sample_spike_survives_decimation() {
        let n = 100 * KEEP_ALL;
        let mut e = Envelope::new(n, 1);
        for k in 0..n {
            let v = if k == 123_457 { 5.0 } else { 0.0 };
            e.push(k, (k as f64, v));
        }
        let pts = e.finish();
        assert!(pts.len() <= 2 * COLUMNS, "{}", pts.len());
        assert!(pts.contains(&(123_457.0, 5.0)));
        // In sample order.
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn a_path_keeps_its_extent_in_x_and_y() {
        let n = 10 * KEEP_ALL;
        let mut e = Envelope::new(n, 2);
        for k in 0..n {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            e.push(k, (a.cos(), a.sin()));
        }
        let pts = e.finish();
        assert!(pts.len() <= 4 * COLUMNS);
        let max_x = pts.iter().map(|p| p.0).fold(f64::MIN, f64::max);
        let min_y = pts.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!(max_x, 1.0);
        assert!((min_y + 1.0).abs() < 1e-8, "{min_y}");
    }
}
