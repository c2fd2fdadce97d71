//! The disturbance estimate is confined to the bounds (12): a constant disturbance inside
//! them is cancelled (the stage settles on the reference), one far outside them is not (the
//! law does not trust an estimate the model says is impossible, so the stage is pushed off).
//! Checked by simulating the law on the nominal plant with RK4, the disturbance added to the
//! applied voltage.

mod common;
use common::rk4_plant;

use axis_control::{LawConfig, Reference, SampledConfig, SampledController, SampledLaw};

/// Position after `n` samples at 10 kHz (D = 1) with a constant disturbance `dist_v`.
fn settle(dist_v: f64, n: usize) -> f64 {
    let cfg = LawConfig::default();
    let sc = SampledConfig {
        rate_hz: 10_000.0,
        ..SampledConfig::default()
    };
    let mut law = SampledLaw::new(cfg, sc).unwrap();
    let p = cfg.estimate;
    let (mut x, mut v, mut inflight) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..n {
        let u = law.step(x, &Reference::default()).voltage_v - cfg.bias_v;
        let applied = std::mem::replace(&mut inflight, u) + dist_v;
        rk4_plant((p.m, p.b, p.k), applied, &mut x, &mut v, 1e-4, 64);
    }
    x
}

#[test]
fn a_disturbance_inside_the_bounds_is_cancelled_one_outside_is_not() {
    // At rest the bound on |w − f_e| is δv_h = 20 V (default bounds, f_e = 0) plus terms that
    // vanish with x̂, v̂, ẍ_d.
    for d in [-15.0, -5.0, 10.0, 19.0] {
        let x = settle(d, 2000);
        assert!(
            x.abs() < 1e-15,
            "{d} V is inside the bound: cancelled, x = {x:e}"
        );
    }
    // Outside it, only δv_h of it is cancelled: the stage is pushed the way the disturbance
    // acts, in proportion to |D| − δv_h (measured: 24.7 µm at −30 V, 98.9 µm at −60 V). So
    // the ratios are exact: (60 − 20)/(30 − 20) = 4, (40 − 20)/(30 − 20) = 2.
    let x30 = settle(-30.0, 2000);
    let x60 = settle(-60.0, 2000);
    let x40 = settle(40.0, 2000);
    assert!(
        x30 < -1e-6 && x60 < -1e-6 && x40 > 1e-6,
        "{x30:e} {x60:e} {x40:e}"
    );
    assert!((x60 / x30 - 4.0).abs() < 1e-6, "{}", x60 / x30);
    assert!((-x40 / x30 - 2.0).abs() < 1e-6, "{}", -x40 / x30);
    // Settled: the same 2000 samples later.
    assert!((settle(-30.0, 4000) / x30 - 1.0).abs() < 1e-9);
}
