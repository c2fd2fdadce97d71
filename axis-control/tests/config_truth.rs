//! The gains (17), (30), (32) by hand for a target that is not the default (ζ ≠ 1, α ≠ −1, so
//! ζ and 1/ζ, α and 1/α differ), and the sign rule on α.
#![allow(clippy::unwrap_used)]

use axis_control::{ConfigError, LawConfig, TargetPerformance};

#[test]
fn gains_by_hand_for_zeta_0_7_and_alpha_minus_4() {
    let cfg = LawConfig {
        target: TargetPerformance {
            zeta: 0.7,
            omega_n_rad_s: 1000.0,
            alpha_per_s: -4.0,
            e_pss_m: 2e-7,
        },
        ..LawConfig::default()
    };
    cfg.validate().unwrap();
    let g = cfg.gains();
    // (32): m_d = 1, b_d = 2 ζ w_n = 1400, k_d = w_n² = 1e6.
    assert_eq!(g.m_d, 1.0);
    assert!((g.b_d - 1400.0).abs() < 1e-9, "{}", g.b_d);
    assert!((g.k_d - 1e6).abs() < 1e-6, "{}", g.k_d);
    // (17): k_p = k_d/m_d = 1e6, k_v = b_d/m_d + α = 1396.
    assert!((g.k_p - 1e6).abs() < 1e-6, "{}", g.k_p);
    assert!((g.k_v - 1396.0).abs() < 1e-9, "{}", g.k_v);
    assert_eq!(g.alpha, -4.0);
    // (30): Δ = −k_d e_pss/(m_d α) = 1e6 · 2e-7 / 4 = 0.05 m/s.
    assert!((g.delta - 0.05).abs() < 1e-12, "{}", g.delta);
}

#[test]
fn alpha_must_be_negative_not_zero_nor_positive() {
    for alpha in [0.0, 1e-300, 1.0] {
        let cfg = LawConfig {
            target: TargetPerformance {
                alpha_per_s: alpha,
                ..TargetPerformance::default()
            },
            ..LawConfig::default()
        };
        match cfg.validate() {
            Err(e @ ConfigError::NotNegative { field, value, .. }) => {
                assert_eq!((field, value), ("target.alpha_per_s", alpha));
                // The name a configuration file's line is found by.
                assert_eq!(e.field(), Some("target.alpha_per_s"));
            }
            other => panic!("alpha = {alpha}: {other:?}"),
        }
    }
    let cfg = LawConfig {
        target: TargetPerformance {
            alpha_per_s: -1e-3,
            ..TargetPerformance::default()
        },
        ..LawConfig::default()
    };
    assert!(cfg.validate().is_ok());
}

#[test]
fn underdamped_discrete_target_poles_by_a_second_method() {
    use axis_control::{SampledConfig, SampledLaw};
    // ζ = 0.5, w = 1000 rad/s, T = 1e-4 s: the poles are z = e^{sT}, s = −ζw ± i w √(1 − ζ²),
    // so β₁ = 2 Re z = 1.8953290860910275 and β₀ = |z|² = e^{−0.1} = 0.9048374180359599
    // (computed with complex exponentials, not the code's cos/exp formula).
    let cfg = LawConfig {
        target: TargetPerformance {
            zeta: 0.5,
            omega_n_rad_s: 1000.0,
            ..TargetPerformance::default()
        },
        ..LawConfig::default()
    };
    let law = SampledLaw::new(
        cfg,
        SampledConfig {
            rate_hz: 10_000.0,
            ..SampledConfig::default()
        },
    )
    .unwrap();
    let (b1, b0) = law.target_coefficients();
    assert!((b1 - 1.895_329_086_091_027_5).abs() < 1e-12, "{b1}");
    assert!((b0 - 0.904_837_418_035_959_9).abs() < 1e-12, "{b0}");
}

#[test]
fn the_total_delay_may_reach_eight_samples_not_nine() {
    use axis_control::SampledConfig;
    // MAX_DELAY_SAMPLES = 8 bounds D + S (module docs): 8 + 0 and 4 + 4 are valid, 9 + 0 and
    // 5 + 4 are not.
    let with = |d, s| SampledConfig {
        transport_delay_samples: d,
        sensor_delay_samples: s,
        ..SampledConfig::default()
    };
    assert!(with(8, 0).validate().is_ok());
    assert!(with(4, 4).validate().is_ok());
    assert!(with(0, 8).validate().is_ok());
    assert!(with(9, 0).validate().is_err());
    assert!(with(5, 4).validate().is_err());
}

#[test]
fn the_output_stage_remembers_the_voltage_it_sent() {
    use axis_control::{OutputLimits, OutputStage};
    // Slew 1e5 V/s at 1 kHz: at most 100 V per step; range [−20, 120] V.
    let mut o = OutputStage::new(OutputLimits::default(), 1e-3, 5.0);
    assert_eq!(o.last(), 5.0);
    assert_eq!(o.apply(37.5), (37.5, false));
    assert_eq!(o.last(), 37.5);
    assert_eq!(o.apply(500.0), (120.0, true), "clamped to v_max");
    assert_eq!(o.last(), 120.0);
    assert_eq!(o.apply(-20.0), (20.0, true), "slewed: 120 − 100");
    assert_eq!(o.last(), 20.0);
    o.reset();
    assert_eq!(o.last(), 5.0);
}

#[test]
fn paper_law_terms_by_hand() {
    use axis_control::{PaperLaw, Reference, paper::Switching};
    let law = PaperLaw::new(LawConfig::default()).unwrap();
    // (21) with the default bounds: d = δm |ẍ_eq| + δb |ẋ| + δk |x| + δv_h + ε
    // = 2e-4·10 + 8·1e-3 + 2e5·1e-6 + 20 + 1 = 21.21 V.
    let d = law.robust_gain(-1e-6, 1e-3, -10.0);
    assert!((d - 21.21).abs() < 1e-12, "{d}");
    // On a moving reference (x = x_d, ẋ = ẋ_d = 1 mm/s, ξ = 0) the errors are 0, so σ = 0
    // and the switching term is 0 in both forms: sign(0) = 0 and sat(0) = 0.
    let r = Reference {
        x: 2e-6,
        v: 1e-3,
        a: 0.0,
    };
    let disc = law.output(2e-6, 1e-3, 0.0, &r, Switching::Discontinuous);
    let bl = law.output(2e-6, 1e-3, 0.0, &r, Switching::BoundaryLayer);
    assert_eq!(disc.sigma, 0.0);
    assert_eq!(disc.law_v, bl.law_v, "sign(0) must be 0");
    // And on either side the discontinuous term is ∓d.
    let up = law.output(2e-6, 1e-3 + 1e-9, 0.0, &r, Switching::Discontinuous);
    let down = law.output(2e-6, 1e-3 - 1e-9, 0.0, &r, Switching::Discontinuous);
    assert!(up.sigma > 0.0 && down.sigma < 0.0);
    let mid = 0.5 * (up.law_v + down.law_v);
    assert!(
        ((down.law_v - up.law_v) - (up.d + down.d)).abs() < 1e-5,
        "the jump across σ = 0 is 2d: {} vs {}",
        down.law_v - up.law_v,
        up.d + down.d
    );
    assert!((mid - disc.law_v).abs() < 1e-6);
    // With σ = 0 (and ξ = 0, so ẍ_eq = ẍ_d = 0), (19) is the model term alone:
    // m̂ ẍ_eq + b̂ ẋ + k̂ x + f_e = 0 + 16 · 1e-3 + 4e5 · 2e-6 + 3 = 3.816 V for f_e = 3 V.
    let law = PaperLaw::new(LawConfig {
        f_e_v: 3.0,
        ..LawConfig::default()
    })
    .unwrap();
    let o = law.output(2e-6, 1e-3, 0.0, &r, Switching::BoundaryLayer);
    assert_eq!(o.sigma, 0.0);
    assert!((o.law_v - 3.816).abs() < 1e-12, "{}", o.law_v);
}

/// The bounds (12) with Table I's numbers by hand: m̂ = 4e-4 ± 2e-4, b̂ = 16 ± 8, k̂ = 4e5 ± 2e5.
#[test]
fn bound_violations_by_hand_on_both_sides_of_each_bound() {
    use axis_control::{Bounds, Coefficient, PlantEstimate, bound_violations};
    let est = PlantEstimate::default();
    let bounds = Bounds::default();
    let plant = |m: f64, b: f64, k: f64| PlantEstimate { m, b, k };
    // The estimate itself and the interval's corners are inside.
    for p in [
        est,
        plant(2e-4, 8.0, 2e5),
        plant(6e-4, 24.0, 6e5),
        plant(6e-4, 8.0, 6e5),
    ] {
        let v = bound_violations(&p, &est, &bounds);
        assert!(v.is_empty(), "{p:?}: {:?}", v.iter().collect::<Vec<_>>());
        assert_eq!(v.iter().count(), 0);
    }
    // 1 % past one end of one coefficient: that one, with its excess.
    for (p, c, excess) in [
        (plant(6.02e-4, 16.0, 4e5), Coefficient::M, 2e-6),
        (plant(4e-4, 7.92, 4e5), Coefficient::B, 0.08),
        (plant(4e-4, 16.0, 6.02e5), Coefficient::K, 2e3),
        (plant(4e-4, 16.0, 1.98e5), Coefficient::K, 2e3),
    ] {
        let v = bound_violations(&p, &est, &bounds);
        assert!(!v.is_empty(), "{p:?}");
        assert_eq!(v.len(), 1, "{p:?}");
        let got = v.iter().next().unwrap();
        assert_eq!(got.coefficient, c);
        assert!(
            (got.excess - excess).abs() < 1e-9 * excess,
            "{p:?}: {}",
            got.excess
        );
    }
    // All three outside: reported m, b, k in that order.
    let v = bound_violations(&plant(1e-3, 30.0, 1e5), &est, &bounds);
    let order: Vec<_> = v.iter().map(|b| b.coefficient).collect();
    assert_eq!(order, [Coefficient::M, Coefficient::B, Coefficient::K]);
    assert_eq!(v.len(), 3);
    // A NaN coefficient is outside, not silently inside.
    assert_eq!(
        bound_violations(&plant(f64::NAN, 16.0, 4e5), &est, &bounds).len(),
        1
    );
}

/// The bounds (12) leave room for a plant at the end of an interval drawn in floating point:
/// a slack of 8 ε · (|estimate| + |bound|), here 8 ε · 6e5 ≈ 1.07e-9 V/m for k. Half of it past
/// k̂ + δk is inside; twice it is outside.
#[test]
fn the_bound_slack_is_eight_epsilon_of_estimate_plus_bound() {
    use axis_control::{Bounds, PlantEstimate, bound_violations};
    let est = PlantEstimate::default();
    let bounds = Bounds::default();
    let slack = 8.0 * f64::EPSILON * (4e5 + 2e5);
    let at = |k: f64| bound_violations(&PlantEstimate { k, ..est }, &est, &bounds).len();
    assert_eq!(at(6e5 + 0.5 * slack), 0);
    assert_eq!(at(2e5 - 0.5 * slack), 0);
    assert_eq!(at(6e5 + 2.0 * slack), 1);
    assert_eq!(at(2e5 - 2.0 * slack), 1);
}

/// δm ≥ m̂ or δk ≥ k̂ would admit a plant with no mass or no stiffness: refused, equality too.
#[test]
fn bounds_as_large_as_their_estimate_are_refused() {
    let mut cfg = LawConfig::default();
    cfg.bounds.dm = cfg.estimate.m;
    assert_eq!(cfg.validate().unwrap_err().field(), Some("bounds.dm"));
    let mut cfg = LawConfig::default();
    cfg.bounds.dk = cfg.estimate.k;
    assert_eq!(cfg.validate().unwrap_err().field(), Some("bounds.dk"));
    let mut cfg = LawConfig::default();
    cfg.bounds.dk = cfg.estimate.k.next_down();
    assert!(cfg.validate().is_ok());
}
