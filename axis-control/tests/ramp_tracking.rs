//! On the design model (the nominal plant, no disturbance) the sampled law's error obeys the
//! homogeneous target dynamics, so it tracks a ramp with zero steady error at every delay:
//! a reference misaligned by one sample would leave v·T = 100 nm at 10 kHz. Simulated with
//! RK4 on m ẍ + b ẋ + k x = u, the reference fed `reference_lead_samples()` ahead as the
//! trait documents.

mod common;
use common::rk4_plant;

use std::collections::VecDeque;

use axis_control::{LawConfig, Reference, SampledConfig, SampledController, SampledLaw};

fn ramp_error(d: usize, s: usize, n: usize) -> f64 {
    let cfg = LawConfig::default();
    let rate = 10_000.0;
    let dt = 1.0 / rate;
    let sc = SampledConfig {
        rate_hz: rate,
        transport_delay_samples: d,
        sensor_delay_samples: s,
        ..SampledConfig::default()
    };
    let mut law = SampledLaw::new(cfg, sc).unwrap();
    let lead = law.reference_lead_samples();
    let vel = 1e-3; // m/s
    let xd = |k: usize| vel * k as f64 * dt;
    let p = cfg.estimate;
    let mut inflight: VecDeque<f64> = std::iter::repeat_n(0.0, d).collect();
    let mut sensor: VecDeque<f64> = std::iter::repeat_n(0.0, s).collect();
    let (mut x, mut v) = (0.0f64, 0.0f64);
    let mut worst_late = 0.0f64;
    for k in 0..n {
        let y = if s == 0 { x } else { sensor[0] };
        let r = Reference {
            x: xd(k + lead),
            v: vel,
            a: 0.0,
        };
        let u = law.step(y, &r).voltage_v - cfg.bias_v;
        let applied = if d == 0 {
            u
        } else {
            inflight.push_back(u);
            inflight.pop_front().unwrap()
        };
        if s > 0 {
            sensor.push_back(x);
            sensor.pop_front();
        }
        if k > n / 2 {
            worst_late = worst_late.max((x - xd(k)).abs());
        }
        rk4_plant((p.m, p.b, p.k), applied, &mut x, &mut v, dt, 64);
    }
    worst_late
}

#[test]
fn a_ramp_is_tracked_with_no_steady_error_at_every_delay() {
    // Measured: at most 6.5e-19 m over the second half of 1000 samples (rounding); the bound
    // 1e-15 m is far below the 1e-7 m of a one-sample misalignment.
    for (d, s) in [(0, 0), (1, 0), (2, 1), (1, 2), (0, 2), (3, 3)] {
        let e = ramp_error(d, s, 1000);
        assert!(e < 1e-15, "D={d} S={s}: steady ramp error {e:e} m");
    }
}
