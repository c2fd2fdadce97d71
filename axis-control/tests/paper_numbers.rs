//! The paper's own numbers (34)–(35) and the boundary layer of Section VI, from (17), (30), (32).

use axis_control::{LawConfig, TargetPerformance};

#[test]
fn gains_34_35_and_boundary_layer_30() {
    // The paper's w_n is 2π·200 Hz, printed as 1256.64 rad/s; its k_d = 1,579,137 is (2π·200)².
    let exact = LawConfig {
        target: TargetPerformance {
            omega_n_rad_s: 2.0 * std::f64::consts::PI * 200.0,
            ..TargetPerformance::default()
        },
        ..LawConfig::default()
    };
    exact.validate().unwrap();
    let g = exact.gains();
    assert_eq!(g.m_d, 1.0);
    assert!((g.b_d - 2513.0).abs() < 0.5, "b_d = {}", g.b_d);
    assert!((g.k_d - 1_579_137.0).abs() < 0.5, "k_d = {}", g.k_d);
    assert!((g.k_p - 1_579_137.0).abs() < 0.5, "k_p = {}", g.k_p);
    assert!((g.k_v - 2512.0).abs() < 0.5, "k_v = {}", g.k_v);
    // (30): σ_ss = −k_d e_pss/(m_d α) = 1,579,137 · 1e-7 = 0.158 m/s, which the paper rounds
    // to Δ = 0.16 m/s.
    assert!((g.delta - 0.1579137).abs() < 1e-6, "Δ = {}", g.delta);
    assert!((g.delta - 0.16).abs() < 0.005);

    // With the printed 1256.64 rad/s the figures agree to the printed precision.
    let printed = LawConfig::default().gains();
    assert!((printed.b_d - 2513.28).abs() < 1e-9);
    assert!((printed.k_d - 1256.64f64 * 1256.64).abs() < 1e-6);
    assert!((printed.k_d / 1_579_137.0 - 1.0).abs() < 1e-5);
}

#[test]
fn invalid_configurations_are_refused_with_the_field_named() {
    let mut c = LawConfig::default();
    c.target.alpha_per_s = 0.5;
    let msg = c.validate().unwrap_err().to_string();
    assert!(
        msg.starts_with("target.alpha_per_s = 0.5 /s must be < 0 ("),
        "{msg}"
    );
    let mut c = LawConfig::default();
    c.bounds.dk = -1.0;
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "bounds.dk = -1 V/m must be > 0"
    );
    let c = LawConfig {
        ks: f64::NAN,
        ..LawConfig::default()
    };
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "ks = NaN is not a finite number"
    );
    let mut c = LawConfig::default();
    c.estimate.m = 0.0;
    assert_eq!(
        c.validate().unwrap_err().kind(),
        axis_control::ErrorKind::NotPositive
    );
    let mut c = LawConfig::default();
    c.limits.v_min = 200.0;
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "limits.v_min = 200 V must be < limits.v_max = 120 V"
    );
    let c = LawConfig {
        bias_v: 500.0,
        ..LawConfig::default()
    };
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "bias_v = 500 V is outside [-20, 120] V"
    );
}
