//! The approach: the first cycles of a run move each axis from where the loop found it to the
//! plan's start, on a quintic (rest to rest), before the plan's clock starts.
//!
//! The stage node holds every axis at its rest voltage (the controller configures it to each
//! law's bias k̂·x₀) until the loop takes over. A stage whose true stiffness differs from k̂
//! sits off the plan's start there; the laws start from that held state
//! ([`axis_control::SampledLaw::start_from_hold`]) and the approach closes the gap at bounded
//! velocity and acceleration instead of as a step.
//!
//! For an offset Δ over T_a the quintic 10τ³ − 15τ⁴ + 6τ⁵ has peak velocity 1.875 Δ/T_a and
//! peak acceleration 5.7735 Δ/T_a² (10/√3).

use axis_control::Reference;

/// Peak of the quintic's first derivative, (15/8).
const PEAK_VELOCITY: f64 = 1.875;
/// Peak of the quintic's second derivative, 10/√3.
const PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;

/// One run's approach: from the positions found at cycle 0 to the plan's first references.
#[derive(Debug, Clone, PartialEq)]
pub struct Approach {
    from_m: Vec<f64>,
    to_m: Vec<f64>,
    cycles: u64,
    period_s: f64,
}

impl Approach {
    /// An approach of `cycles` periods of `period_s` from `from_m` to `to_m` (one entry per
    /// axis, m).
    pub fn new(from_m: Vec<f64>, to_m: Vec<f64>, cycles: u64, period_s: f64) -> Self {
        Self {
            from_m,
            to_m,
            cycles,
            period_s,
        }
    }

    /// Its duration, s.
    pub fn duration_s(&self) -> f64 {
        self.cycles as f64 * self.period_s
    }

    /// The largest offset an approach of `duration_s` can close within a velocity limit
    /// `v_max` (m/s) and an acceleration limit `a_max` (m/s²), m.
    pub fn largest_offset_m(duration_s: f64, v_max: f64, a_max: f64) -> f64 {
        (v_max * duration_s / PEAK_VELOCITY)
            .min(a_max * duration_s * duration_s / PEAK_ACCELERATION)
    }

    /// Reference of `axis` at approach cycle `k` (`k ≥ cycles` gives the end, at rest).
    pub fn reference(&self, axis: usize, k: u64) -> Reference {
        let d = self.to_m[axis] - self.from_m[axis];
        if self.cycles == 0 || k >= self.cycles {
            return Reference {
                x: self.to_m[axis],
                v: 0.0,
                a: 0.0,
            };
        }
        let t_a = self.duration_s();
        let tau = k as f64 / self.cycles as f64;
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        let ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau);
        let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
        Reference {
            x: self.from_m[axis] + d * s,
            v: d * ds / t_a,
            a: d * dds / (t_a * t_a),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quintic_runs_rest_to_rest_with_the_stated_peaks() {
        let a = Approach::new(vec![1e-6, 0.0, -2e-6], vec![0.0; 3], 1000, 1e-5);
        let t_a = a.duration_s();
        assert!((t_a - 0.01).abs() < 1e-15);
        let start = a.reference(0, 0);
        assert_eq!((start.x, start.v, start.a), (1e-6, 0.0, 0.0));
        let end = a.reference(2, 1000);
        assert_eq!((end.x, end.v, end.a), (0.0, 0.0, 0.0));
        // Peaks by sampling against the closed forms 1.875 Δ/T and 5.7735 Δ/T².
        let (mut v, mut acc) = (0.0f64, 0.0f64);
        for k in 0..=1000 {
            let r = a.reference(2, k);
            v = v.max(r.v.abs());
            acc = acc.max(r.a.abs());
        }
        assert!((v - 1.875 * 2e-6 / t_a).abs() < 1e-9 * v);
        assert!((acc - 10.0 / 3f64.sqrt() * 2e-6 / (t_a * t_a)).abs() < 1e-3 * acc);
        // Velocity is the derivative of position (central difference).
        let (r0, r1, rm) = (
            a.reference(0, 301),
            a.reference(0, 302),
            a.reference(0, 300),
        );
        assert!(((r1.x - rm.x) / 2e-5 - r0.v).abs() < 1e-4 * r0.v.abs());
    }

    #[test]
    fn the_largest_offset_reaches_the_binding_limit_and_exceeds_neither() {
        // Sampled peaks of an approach over the largest offset, per pair of limits: the
        // binding one is reached (to the sampling), the other is not exceeded.
        let t_a = 0.02;
        let n = 20_000;
        for (v_max, a_max, velocity_binds) in [(1e-3, 1000.0, true), (1.0, 0.1, false)] {
            let d = Approach::largest_offset_m(t_a, v_max, a_max);
            let a = Approach::new(vec![d, 0.0, 0.0], vec![0.0; 3], n, t_a / n as f64);
            let (mut v, mut acc) = (0.0f64, 0.0f64);
            for k in 0..=n {
                let r = a.reference(0, k);
                v = v.max(r.v.abs());
                acc = acc.max(r.a.abs());
            }
            assert!(
                v <= v_max * (1.0 + 1e-9) && acc <= a_max * (1.0 + 1e-9),
                "{v} {acc}"
            );
            let (peak, limit) = if velocity_binds {
                (v, v_max)
            } else {
                (acc, a_max)
            };
            assert!((peak - limit).abs() < 1e-4 * limit, "{peak} vs {limit}");
        }
    }
}
