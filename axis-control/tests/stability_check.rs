//! The stability check: it must refuse the paper's law (29) with Table I gains held at 10 kHz,
//! accept it where a zero-order hold is fast enough, and accept the sampled law at CAN rates.

use axis_control::stability::{StabilityError, check_sampled, check_zoh};
use axis_control::{LawConfig, SampledConfig};

#[test]
fn zoh_of_the_paper_law_is_refused_at_10_khz_with_the_condition_named() {
    let cfg = LawConfig::default();
    for rate in [10_000.0, 20_000.0, 100_000.0] {
        let err = check_zoh(&cfg, rate, 1).unwrap_err();
        match &err {
            StabilityError::SigmaLoopGain {
                value,
                d_over_delta,
                ..
            } => {
                // Hand value: d at rest = δv_h + ε = 21 V, Δ = 0.15791 m/s, so
                // T (k_s + d/Δ)/m̂ = (500 + 132.98)/(4e-4 · rate).
                let expected = (500.0 + 21.0 / 0.157_913_7) / (4e-4 * rate);
                assert!(
                    (value - expected).abs() < 1e-3 * expected,
                    "{value} vs {expected}"
                );
                assert!((d_over_delta - 132.98).abs() < 0.01);
            }
            other => panic!("expected the sigma-loop condition, got {other}"),
        }
        let msg = err.to_string();
        assert!(msg.contains("T*(ks + d/Delta)/m_hat < 2"), "{msg}");
    }
}

#[test]
fn sampled_law_is_accepted_at_can_rates() {
    let cfg = LawConfig::default();
    // The default observer tuning (psd 50 V²/s³) from 2 to 20 kHz; at 1 kHz the same density
    // is relatively faster and must be lowered.
    for (rate, psd) in [
        (1_000.0, 0.5),
        (2_000.0, 50.0),
        (5_000.0, 50.0),
        (10_000.0, 50.0),
        (20_000.0, 50.0),
    ] {
        let r = check_sampled(
            &cfg,
            &SampledConfig {
                rate_hz: rate,
                disturbance_jerk_psd: psd,
                ..SampledConfig::default()
            },
        )
        .unwrap_or_else(|e| panic!("{rate} Hz refused: {e}"));
        assert!(r.worst_radius < 1.0 && r.nominal_radius <= r.worst_radius);
    }
}

#[test]
fn an_over_aggressive_observer_is_refused_naming_the_plant() {
    let cfg = LawConfig::default();
    let s = SampledConfig {
        rate_hz: 2000.0,
        disturbance_jerk_psd: 1e4,
        ..SampledConfig::default()
    };
    let err = check_sampled(&cfg, &s).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("spectral radius") && msg.contains("2000 Hz") && msg.contains("plant m ="),
        "{msg}"
    );
}
