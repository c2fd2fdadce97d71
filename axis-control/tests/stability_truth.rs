//! The stability check against independent truth: the vertices of the box (12) written out by
//! hand, and the verdicts compared with a second method, a direct simulation of the law on the
//! plant integrated by RK4 (not the check's exact ZOH matrices, not its Jacobian).

mod common;
use common::rk4_plant;

use std::collections::VecDeque;

use axis_control::sampled::MAX_DELAY_SAMPLES;
use axis_control::stability::{StabilityError, check_sampled, check_zoh, plants_to_check};
use axis_control::{
    Bounds, LawConfig, PlantEstimate, Reference, SampledConfig, SampledController, SampledLaw,
    ZohLaw,
};

/// Runs the law in closed loop with the plant m ẍ + b ẋ + k x = u (u = law volts − bias, held
/// over the period, acting `d` samples late; the law reads the position `s` samples old), from
/// rest displaced by `x0`. Returns |x| per sample.
#[allow(clippy::too_many_arguments)]
fn simulate(
    law: &mut impl SampledController,
    p: PlantEstimate,
    bias: f64,
    rate: f64,
    d: usize,
    s: usize,
    x0: f64,
    n: usize,
) -> Vec<f64> {
    let dt = 1.0 / rate;
    let mut inflight: VecDeque<f64> = std::iter::repeat_n(0.0, d).collect();
    let mut sensor: VecDeque<f64> = std::iter::repeat_n(0.0, s).collect();
    let (mut x, mut v) = (x0, 0.0);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let y = if s == 0 { x } else { sensor[0] };
        let u = law.step(y, &Reference::default()).voltage_v - bias;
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
        rk4_plant((p.m, p.b, p.k), applied, &mut x, &mut v, dt, 64);
        out.push(x.abs());
    }
    out
}

/// Decay (or growth) factor per sample of the envelope of |x| between two windows.
fn envelope_rate(xs: &[f64], a: usize, b: usize, w: usize) -> f64 {
    let peak = |i: usize| xs[i..i + w].iter().cloned().fold(0.0, f64::max);
    (peak(b) / peak(a)).powf(1.0 / (b - a) as f64)
}

fn sampled(rate_hz: f64, d: usize, s: usize, psd: f64) -> SampledConfig {
    SampledConfig {
        rate_hz,
        transport_delay_samples: d,
        sensor_delay_samples: s,
        disturbance_jerk_psd: psd,
        ..SampledConfig::default()
    }
}

/// Decay factor per sample measured in the simulation: the least-squares slope of ln |x|'s
/// envelope (peaks of consecutive 40-sample windows) from where the predicted decay ρⁿ is 1e-2
/// (faster modes gone) to where it is 1e-8 (still far above the rounding floor of about
/// 1e-19 m that `voltage − bias` leaves, from 10 nm).
fn simulated_rate(xs: &[f64], predicted: f64) -> f64 {
    let at = |decay: f64| (decay.ln() / predicted.ln()).ceil() as usize;
    let w = 40;
    let pts: Vec<(f64, f64)> = (at(1e-2)..at(1e-8))
        .step_by(w)
        .map(|i| {
            let (j, peak) = xs[i..i + w]
                .iter()
                .enumerate()
                .fold((0, 0.0), |b, (j, &v)| if v > b.1 { (j, v) } else { b });
            ((i + j) as f64, peak.ln())
        })
        .collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mx) * (p.1 - my), a.1 + (p.0 - mx) * (p.0 - mx))
    });
    (sxy / sxx).exp()
}

#[test]
fn the_vertices_are_the_corners_of_the_box_written_out_by_hand() {
    // Defaults: m̂ = 4e-4 ± 2e-4, b̂ = 16 ± 8, k̂ = 4e5 ± 2e5, no hysteresis slope.
    let cfg = LawConfig::default();
    let got = plants_to_check(&cfg);
    assert_eq!(got[0].1, "nominal");
    assert_eq!(
        (got[0].0.m, got[0].0.b, got[0].0.k),
        (4e-4, 16.0, 4e5),
        "the nominal plant first"
    );
    let mut corners: Vec<(f64, f64, f64)> = got[1..]
        .iter()
        .map(|(p, which)| {
            assert_eq!(*which, "vertex of the bounds (12)");
            (p.m, p.b, p.k)
        })
        .collect();
    corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let close = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        (a.0 - b.0).abs() < 1e-12 && a.1 == b.1 && a.2 == b.2
    };
    let want = [
        (2e-4, 8.0, 2e5),
        (2e-4, 8.0, 6e5),
        (2e-4, 24.0, 2e5),
        (2e-4, 24.0, 6e5),
        (6e-4, 8.0, 2e5),
        (6e-4, 8.0, 6e5),
        (6e-4, 24.0, 2e5),
        (6e-4, 24.0, 6e5),
    ];
    for (g, w) in corners.iter().zip(want) {
        assert!(close(*g, w), "{corners:?}");
    }

    // Damping bound wider than b̂: the lower end is clamped at 0 (a plant cannot have negative
    // damping). A hysteresis slope bound of 1e5 V/m widens only the upper stiffness end:
    // k in [4e5 − 2e5, 4e5 + 2e5 + 1e5] = [2e5, 7e5].
    let cfg = LawConfig {
        bounds: Bounds {
            db: 20.0,
            dvh_slope: 1e5,
            ..Bounds::default()
        },
        ..LawConfig::default()
    };
    let got = plants_to_check(&cfg);
    let mut bs: Vec<f64> = got[1..].iter().map(|p| p.0.b).collect();
    let mut ks: Vec<f64> = got[1..].iter().map(|p| p.0.k).collect();
    bs.sort_by(f64::total_cmp);
    ks.sort_by(f64::total_cmp);
    assert_eq!(bs, [0.0, 0.0, 0.0, 0.0, 36.0, 36.0, 36.0, 36.0]);
    assert_eq!(ks, [2e5, 2e5, 2e5, 2e5, 7e5, 7e5, 7e5, 7e5]);
}

/// For a linear loop the envelope of a perturbation decays as ρⁿ, ρ the spectral radius: the
/// radius the check reports for the nominal plant must be the decay rate measured by simulating
/// the law on that plant. Covers the delay and sensor-queue layout (D, S ≠ 1, 0). Measured
/// agreement: within 0.0015 (10 kHz, D = 1: 0.92572 vs 0.92420); the bound is 0.004. (A
/// delay queue that loses a stage, D = 3 acting as D = 1, is off by 0.0064.)
#[test]
fn the_reported_radius_is_the_decay_rate_of_a_direct_simulation() {
    let cfg = LawConfig::default();
    for (rate, d, s) in [
        (10_000.0, 1, 0),
        (10_000.0, 2, 1),
        (10_000.0, 3, 0),
        (10_000.0, 1, 2),
        (10_000.0, 2, 3),
        (20_000.0, 1, 0),
        (5_000.0, 0, 2),
        (2_000.0, 1, 1),
    ] {
        let sc = sampled(rate, d, s, 50.0);
        let r = check_sampled(&cfg, &sc).unwrap_or_else(|e| panic!("{rate} Hz D={d} S={s}: {e}"));
        let mut law = SampledLaw::new(cfg, sc).unwrap();
        let xs = simulate(&mut law, cfg.estimate, cfg.bias_v, rate, d, s, 1e-8, 3000);
        let sim = simulated_rate(&xs, r.nominal_radius);
        println!(
            "{rate} Hz D={d} S={s}: check {} sim {sim}",
            r.nominal_radius
        );
        assert!(
            (sim - r.nominal_radius).abs() < 0.004,
            "{rate} Hz D={d} S={s}: check {} vs simulated {sim}",
            r.nominal_radius
        );
        // And the worst vertex: the same comparison on that plant.
        let mut law = SampledLaw::new(cfg, sc).unwrap();
        let xs = simulate(&mut law, r.worst_plant, cfg.bias_v, rate, d, s, 1e-8, 3000);
        let sim = simulated_rate(&xs, r.worst_radius);
        assert!(r.worst_radius >= r.nominal_radius);
        assert!(
            (sim - r.worst_radius).abs() < 0.004,
            "{rate} Hz D={d} S={s}: worst {:?}: check {} vs simulated {sim}",
            r.worst_plant,
            r.worst_radius
        );
    }
}

/// A box that admits an almost undamped plant (b̂ − δb = 0.1 V·s/m) the law cannot hold at
/// 2 kHz: the nominal plant is stable, that vertex is not. The check must look past the nominal plant and refuse, naming the vertex;
/// the simulation confirms both halves.
#[test]
fn a_vertex_that_diverges_is_refused_although_the_nominal_plant_is_stable() {
    let cfg = LawConfig {
        bounds: Bounds {
            db: 15.9,
            ..Bounds::default()
        },
        ..LawConfig::default()
    };
    let sc = sampled(2_000.0, 1, 0, 50.0);
    let err = check_sampled(&cfg, &sc).unwrap_err();
    let StabilityError::Unstable {
        radius,
        m,
        b,
        k,
        which,
        ..
    } = err
    else {
        panic!("{err}")
    };
    assert_eq!(which, "vertex of the bounds (12)");
    assert!(radius > 1.0);
    let vertex = PlantEstimate { m, b, k };
    assert!(
        (m - 2e-4).abs() < 1e-12 && (b - 0.1).abs() < 1e-9 && k == 2e5,
        "light, undamped, soft: {vertex:?}"
    );

    let mut law = SampledLaw::new(cfg, sc).unwrap();
    let xs = simulate(&mut law, vertex, cfg.bias_v, 2_000.0, 1, 0, 1e-12, 400);
    assert!(
        xs[399] > 1e3 * 1e-12,
        "the vertex diverges: {:?}",
        &xs[390..]
    );
    let mut law = SampledLaw::new(cfg, sc).unwrap();
    let xs = simulate(
        &mut law,
        cfg.estimate,
        cfg.bias_v,
        2_000.0,
        1,
        0,
        1e-12,
        400,
    );
    assert!(
        xs[399] < 1e-3 * 1e-12,
        "the nominal plant settles: {:?}",
        &xs[390..]
    );
}

/// The σ-loop condition T (k_s + d/Δ)/m̂ < 2 by hand: d = δv_h + ε = 21 V, Δ = 0.1579137 m/s,
/// k_s = 500, m̂ = 4e-4, so the lowest rate is (500 + 132.98)/(2 · 4e-4) = 791 2xx Hz. Just
/// above it the ZOH law passes that condition and the closed-loop check runs; just below it is
/// refused.
#[test]
fn the_zoh_sigma_condition_switches_at_the_hand_computed_rate() {
    let cfg = LawConfig::default();
    let min_rate = (500.0 + 21.0 / 0.157_913_7) / (2.0 * 4e-4);
    match check_zoh(&cfg, min_rate * 0.999, 1) {
        Err(StabilityError::SigmaLoopGain {
            value, min_rate_hz, ..
        }) => {
            assert!(
                (min_rate_hz - min_rate).abs() < 1e-5 * min_rate,
                "{min_rate_hz}"
            );
            assert!((value - 2.0 / 0.999).abs() < 1e-4, "{value}");
        }
        other => panic!("{other:?}"),
    }
    let err = check_zoh(&cfg, min_rate * 1.001, 1);
    assert!(
        !matches!(err, Err(StabilityError::SigmaLoopGain { .. })),
        "{err:?}"
    );
}

/// Above the σ-loop limit the ZOH law's closed loop is checked too. A displaced plant does not
/// excite the slowest mode much here (measured decay 0.99940/sample against the radius
/// 0.99975 at 2 MHz), so this only bounds the radius from below by the simulation: no
/// simulated decay may be slower than the reported radius, nor much faster.
#[test]
fn the_zoh_radius_agrees_with_a_simulation_of_the_zoh_law() {
    let cfg = LawConfig::default();
    for (rate, d) in [(2e6, 0), (2e6, 1), (4e6, 2)] {
        let r = check_zoh(&cfg, rate, d).unwrap_or_else(|e| panic!("{rate} Hz D={d}: {e}"));
        let mut law = ZohLaw::new(cfg, rate).unwrap();
        let xs = simulate(&mut law, cfg.estimate, cfg.bias_v, rate, d, 0, 1e-9, 60_000);
        let sim = envelope_rate(&xs, 20_000, 50_000, 2_000);
        println!("zoh {rate} Hz D={d}: check {} sim {sim}", r.nominal_radius);
        assert!(
            sim <= r.nominal_radius + 1e-5 && sim > r.nominal_radius - 1e-3,
            "zoh {rate} Hz D={d}: check {} vs simulated {sim}",
            r.nominal_radius
        );
    }
}

#[test]
fn the_zoh_transport_delay_is_refused_one_past_the_largest() {
    let cfg = LawConfig::default();
    let err = check_zoh(&cfg, 2e6, MAX_DELAY_SAMPLES + 1).unwrap_err();
    assert!(
        matches!(
            err,
            StabilityError::Config(axis_control::ConfigError::OutOfRange {
                field: "transport_delay_samples",
                ..
            })
        ),
        "{err:?}"
    );
    // The largest delay itself is a valid configuration (whatever the verdict).
    let r = check_zoh(&cfg, 2e6, MAX_DELAY_SAMPLES);
    assert!(!matches!(r, Err(StabilityError::Config(_))), "{r:?}");
}
