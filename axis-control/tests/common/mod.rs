//! The plant of the tests: a fine RK4 of the PEA model (8), m ẍ + b ẋ + k x = u, written
//! independently of the laws' own discretizations.

/// Advances (x, ẋ) of m ẍ + b ẋ + k x = u over `dt` seconds with `u` (V) held, in `sub` RK4
/// steps.
pub fn rk4_plant(
    (m, b, k): (f64, f64, f64),
    u: f64,
    x: &mut f64,
    v: &mut f64,
    dt: f64,
    sub: usize,
) {
    let f = |x: f64, v: f64| (v, (u - b * v - k * x) / m);
    let h = dt / sub as f64;
    for _ in 0..sub {
        let (k1x, k1v) = f(*x, *v);
        let (k2x, k2v) = f(*x + 0.5 * h * k1x, *v + 0.5 * h * k1v);
        let (k3x, k3v) = f(*x + 0.5 * h * k2x, *v + 0.5 * h * k2v);
        let (k4x, k4v) = f(*x + h * k3x, *v + h * k3v);
        *x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        *v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
}
