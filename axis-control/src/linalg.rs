//! Small fixed-size linear algebra (no allocation) and the exact zero-order-hold
//! discretization of the second-order PEA model (8).

/// A dense N×N matrix, row-major.
pub type Mat<const N: usize> = [[f64; N]; N];

/// N×N identity.
pub fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

/// Matrix product a·b.
pub fn mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            if aik != 0.0 {
                for j in 0..N {
                    c[i][j] += aik * b[k][j];
                }
            }
        }
    }
    c
}

/// Matrix-vector product a·x.
pub fn mul_vec<const N: usize>(a: &Mat<N>, x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for (yi, row) in y.iter_mut().zip(a) {
        *yi = row.iter().zip(x).map(|(r, v)| r * v).sum();
    }
    y
}

/// Transpose.
pub fn transpose<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let mut t = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            t[j][i] = a[i][j];
        }
    }
    t
}

/// Infinity norm (largest absolute row sum).
pub fn norm_inf<const N: usize>(a: &Mat<N>) -> f64 {
    a.iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Spectral radius ρ(A), by repeated normalised squaring: log ρ = lim 2^-j log‖A^(2^j)‖.
///
/// 40 squarings reach A^(2^40); the estimate's relative error is then below ~N·40/2^40 in log ρ,
/// far finer than any stability decision needs. Returns 0 for a nilpotent matrix and +∞ if the
/// matrix holds a non-finite entry.
pub fn spectral_radius<const N: usize>(a: &Mat<N>) -> f64 {
    if a.iter().flatten().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let mut b = *a;
    let mut log_rho = 0.0;
    let mut weight = 1.0;
    for _ in 0..40 {
        let n = norm_inf(&b);
        if n == 0.0 {
            return 0.0;
        }
        log_rho += weight * libm::log(n);
        for v in b.iter_mut().flatten() {
            *v /= n;
        }
        b = mul(&b, &b);
        weight *= 0.5;
    }
    let n = norm_inf(&b);
    if n == 0.0 {
        return 0.0;
    }
    libm::exp(log_rho + weight * libm::log(n))
}

/// Exact ZOH discretization of m ẍ + b ẋ + k x = u over one period `dt`, u held constant:
/// `[x, ẋ]_{n+1} = Φ [x, ẋ]_n + Γ u_n`.
///
/// Uses the closed form e^{At} = e^{−σt}[(g + σ f) I + f A] with σ = b/(2m), disc = σ² − k/m,
/// f = sin(ωt)/ω, g = cos(ωt) for disc < 0 (ω² = −disc), and the hyperbolic forms for disc > 0,
/// so it is exact for under-, critically and over-damped plants. Γ = A⁻¹(Φ − I)B with
/// B = [0, 1/m]ᵀ. Requires m > 0, k > 0.
pub fn zoh_second_order(m: f64, b: f64, k: f64, dt: f64) -> ([[f64; 2]; 2], [f64; 2]) {
    let a0 = k / m;
    let a1 = b / m;
    let s = 0.5 * a1;
    let disc = s * s - a0;
    // e^{-σt}·f and e^{-σt}·g, computed without overflow for large ωt.
    let (ef, eg) = if disc < 0.0 {
        let w = libm::sqrt(-disc);
        let e = libm::exp(-s * dt);
        (e * libm::sin(w * dt) / w, e * libm::cos(w * dt))
    } else if disc > 0.0 {
        let w = libm::sqrt(disc);
        let ep = libm::exp((w - s) * dt);
        let em = libm::exp(-(w + s) * dt);
        let f = if w * dt < 1e-8 {
            libm::exp(-s * dt) * dt
        } else {
            0.5 * (ep - em) / w
        };
        (f, 0.5 * (ep + em))
    } else {
        let e = libm::exp(-s * dt);
        (e * dt, e)
    };
    // e^{At} = (eg + s·ef) I + ef·A, A = [[0, 1], [−a0, −a1]].
    let c0 = eg + s * ef;
    let phi = [[c0, ef], [-a0 * ef, c0 - a1 * ef]];
    // Γ = A⁻¹ (Φ − I) B, A⁻¹ = [[−a1/a0, −1/a0], [1, 0]], B = [0, 1/m].
    let pb = [phi[0][1] / m, (phi[1][1] - 1.0) / m];
    let gamma = [(-a1 * pb[0] - pb[1]) / a0, pb[0]];
    (phi, gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fine RK4 integration of m ẍ + b ẋ + k x = u from (x0, v0): an independent check of the
    /// closed form.
    fn rk4(m: f64, b: f64, k: f64, x0: f64, v0: f64, u: f64, dt: f64) -> (f64, f64) {
        let f = |x: f64, v: f64| (v, (u - b * v - k * x) / m);
        let n = 200_000;
        let h = dt / n as f64;
        let (mut x, mut v) = (x0, v0);
        for _ in 0..n {
            let (k1x, k1v) = f(x, v);
            let (k2x, k2v) = f(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
            let (k3x, k3v) = f(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
            let (k4x, k4v) = f(x + h * k3x, v + h * k3v);
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        (x, v)
    }

    #[test]
    fn zoh_matches_fine_integration_for_all_damping_cases() {
        // under-damped (Table I), over-damped, and critically damped (b² = 4 m k).
        let cases = [
            (5e-4, 20.0, 5e5),
            (5e-4, 200.0, 5e5),
            (1e-3, 2.0 * (1e-3f64 * 4e5).sqrt(), 4e5),
        ];
        for (m, b, k) in cases {
            let dt = 2e-4;
            let (phi, gamma) = zoh_second_order(m, b, k, dt);
            let (x0, v0, u) = (3e-6, -2e-3, 7.0);
            let x1 = phi[0][0] * x0 + phi[0][1] * v0 + gamma[0] * u;
            let v1 = phi[1][0] * x0 + phi[1][1] * v0 + gamma[1] * u;
            let (xr, vr) = rk4(m, b, k, x0, v0, u, dt);
            assert!(
                (x1 - xr).abs() < 1e-15 + 1e-9 * xr.abs(),
                "m={m} b={b} k={k}: x {x1} vs {xr}"
            );
            assert!(
                (v1 - vr).abs() < 1e-12 + 1e-8 * vr.abs(),
                "m={m} b={b} k={k}: v {v1} vs {vr}"
            );
        }
    }

    #[test]
    fn spectral_radius_of_known_matrices() {
        // Rotation by 0.3 rad scaled by 0.9: eigenvalues 0.9·e^{±0.3i}, ρ = 0.9.
        let (c, s) = (0.9 * libm::cos(0.3), 0.9 * libm::sin(0.3));
        assert!((spectral_radius(&[[c, -s], [s, c]]) - 0.9).abs() < 1e-9);
        // Jordan block with eigenvalue 1.01: ρ = 1.01 despite the off-diagonal growth.
        assert!((spectral_radius(&[[1.01, 50.0], [0.0, 1.01]]) - 1.01).abs() < 1e-6);
        // Nilpotent.
        assert_eq!(spectral_radius(&[[0.0, 1.0], [0.0, 0.0]]), 0.0);
    }
}
