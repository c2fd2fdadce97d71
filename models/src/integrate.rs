//! ODE integrators over fixed-size states.
//!
//! - [`Dopri5`]: Dormand–Prince 5(4) with adaptive steps (Hairer, Nørsett & Wanner, *Solving
//!   ODEs I*, II.5), the "RK45" the paper's Simulink run used. The step is accepted when the
//!   scaled error max_i |eᵢ| / (atolᵢ + rtol·|yᵢ|) ≤ 1.
//! - [`rk4_substeps`]: classical RK4 with n equal substeps, for a plant under a zero-order hold.

/// Adaptive-step settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance<const N: usize> {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per component, in that component's unit.
    pub atol: [f64; N],
    /// Largest step, s.
    pub h_max: f64,
    /// Smallest step before giving up, s.
    pub h_min: f64,
}

/// The integration could not proceed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IntegrateError {
    /// The step size fell below `h_min` (a stiff or discontinuous right-hand side).
    #[error("step size {h:e} s fell below h_min = {h_min:e} s at t = {t} s")]
    StepTooSmall {
        /// Time reached, s.
        t: f64,
        /// The step that was rejected, s.
        h: f64,
        /// The configured minimum, s.
        h_min: f64,
    },
    /// The state became NaN or infinite.
    #[error("state became non-finite at t = {t} s")]
    NotFinite {
        /// Time reached, s.
        t: f64,
    },
}

/// Counters over an integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub evaluations: u64,
}

// Dormand–Prince tableau.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// 5th-order weights (= last row of A: first-same-as-last).
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
/// 4th-order weights.
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// Dormand–Prince 5(4) integrator that keeps its step size between calls.
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    tol: Tolerance<N>,
    h: f64,
    /// Counters since construction.
    pub stats: Stats,
}

impl<const N: usize> Dopri5<N> {
    /// A new integrator; the first step tried is `h_max / 100`.
    pub fn new(tol: Tolerance<N>) -> Self {
        Self {
            h: tol.h_max * 1e-2,
            tol,
            stats: Stats::default(),
        }
    }

    /// Advances `y` from `t` to `t_end`. `f(t, y)` is the right-hand side; `on_step(t, y)`
    /// runs after every accepted step (for state that changes only between steps, such as
    /// play operators).
    pub fn advance(
        &mut self,
        f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        on_step: &mut impl FnMut(f64, &[f64; N]),
    ) -> Result<(), IntegrateError> {
        while *t < t_end {
            let remaining = t_end - *t;
            let last = self.h >= remaining;
            let h = if last {
                remaining
            } else {
                self.h.min(self.tol.h_max)
            };
            let mut k = [[0.0; N]; 7];
            for s in 0..7 {
                let mut ys = *y;
                for (j, kj) in k.iter().enumerate().take(s) {
                    let a = A[s][j];
                    if a != 0.0 {
                        for i in 0..N {
                            ys[i] += h * a * kj[i];
                        }
                    }
                }
                k[s] = f(*t + C[s] * h, &ys);
            }
            self.stats.evaluations += 7;
            let mut y5 = *y;
            let mut err: f64 = 0.0;
            for i in 0..N {
                let mut d5 = 0.0;
                let mut d4 = 0.0;
                for s in 0..7 {
                    d5 += B5[s] * k[s][i];
                    d4 += B4[s] * k[s][i];
                }
                y5[i] += h * d5;
                let scale = self.tol.atol[i] + self.tol.rtol * y[i].abs().max(y5[i].abs());
                err = err.max((h * (d5 - d4)).abs() / scale);
            }
            if !err.is_finite() {
                return Err(IntegrateError::NotFinite { t: *t });
            }
            let factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if err <= 1.0 {
                *t = if last { t_end } else { *t + h };
                *y = y5;
                self.stats.accepted += 1;
                on_step(*t, y);
                if !last || factor < 1.0 {
                    self.h = (h * factor).min(self.tol.h_max);
                }
            } else {
                self.stats.rejected += 1;
                self.h = h * factor.min(1.0);
                if self.h < self.tol.h_min {
                    return Err(IntegrateError::StepTooSmall {
                        t: *t,
                        h: self.h,
                        h_min: self.tol.h_min,
                    });
                }
            }
        }
        Ok(())
    }
}

/// Classical RK4 over `dt` in `n` equal substeps; `on_substep(t, y)` runs after each.
pub fn rk4_substeps<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t0: f64,
    y: &mut [f64; N],
    dt: f64,
    n: usize,
    on_substep: &mut impl FnMut(f64, &[f64; N]),
) {
    let h = dt / n.max(1) as f64;
    let axpy = |y: &[f64; N], k: &[f64; N], s: f64| -> [f64; N] {
        let mut o = *y;
        for i in 0..N {
            o[i] += s * k[i];
        }
        o
    };
    for j in 0..n.max(1) {
        let t = t0 + j as f64 * h;
        let k1 = f(t, y);
        let k2 = f(t + 0.5 * h, &axpy(y, &k1, 0.5 * h));
        let k3 = f(t + 0.5 * h, &axpy(y, &k2, 0.5 * h));
        let k4 = f(t + h, &axpy(y, &k3, h));
        for i in 0..N {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        on_substep(t + h, y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dopri5_solves_a_damped_oscillator_to_tolerance() {
        // ẍ + 2ζω ẋ + ω² x = 0, x(0) = 1, ẋ(0) = 0; closed form for ζ < 1.
        let (w, z) = (50.0f64, 0.1f64);
        let wd = w * (1.0 - z * z).sqrt();
        let exact = |t: f64| (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        let tol = Tolerance {
            rtol: 1e-10,
            atol: [1e-12, 1e-10],
            h_max: 1e-2,
            h_min: 1e-12,
        };
        let mut ig = Dopri5::new(tol);
        let mut f = |_t: f64, y: &[f64; 2]| [y[1], -2.0 * z * w * y[1] - w * w * y[0]];
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        ig.advance(&mut f, &mut t, &mut y, 1.0, &mut |_, _| {})
            .unwrap();
        assert_eq!(t, 1.0);
        assert!(
            (y[0] - exact(1.0)).abs() < 1e-8,
            "{} vs {}",
            y[0],
            exact(1.0)
        );
        assert!(ig.stats.rejected < ig.stats.accepted);
    }

    #[test]
    fn rk4_is_fourth_order() {
        // ẏ = y: error at t = 1 shrinks 16x when the step halves.
        let err = |n| {
            let mut y = [1.0];
            rk4_substeps(
                &mut |_t: f64, y: &[f64; 1]| [y[0]],
                0.0,
                &mut y,
                1.0,
                n,
                &mut |_, _| {},
            );
            (y[0] - 1f64.exp()).abs()
        };
        let ratio = err(20) / err(40);
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }
}
