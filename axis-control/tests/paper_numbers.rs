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

/// (13), (14) and (20) at one state, by hand with the printed gains (w_n = 1256.64 rad/s,
/// ζ = 1, α = −1; from (17) k_p = k_d = 1256.64² = 1 579 144.09 and k_v = b_d + α = 2512.28).
/// e = x − x_d = 3 µm − 1 µm = 2 µm, ė = ẋ − ẋ_d = 1 mm/s − 4 mm/s = −3 mm/s, ξ = 0.5 m/s:
/// σ = ė + ξ = 0.497 m/s; ξ̇ = α ξ + k_p e + k_v ė = −0.5 + 3.158_288 − 7.536_84 = −4.878_552
/// m/s²; ẍ_eq = ẍ_d − ξ̇ = 2 + 4.878_552 m/s².
#[test]
fn compensator_and_switching_function_at_one_state_by_hand() {
    use axis_control::Reference;
    use axis_control::paper::{PaperLaw, Switching};
    let cfg = LawConfig::default();
    let law = PaperLaw::new(cfg).unwrap();
    // The configuration is kept (a non-default one, so a default cannot pass for it).
    let other = LawConfig { ks: 750.0, ..cfg };
    assert_eq!(PaperLaw::new(other).unwrap().config(), &other);
    let r = Reference {
        x: 1e-6,
        v: 4e-3,
        a: 2.0,
    };
    let out = law.output(3e-6, 1e-3, 0.5, &r, Switching::BoundaryLayer);
    let k_p = 1256.64f64 * 1256.64;
    let xi_dot = -0.5 + k_p * 2e-6 + 2512.28 * -3e-3;
    assert!(
        (xi_dot - -4.878_551_821).abs() < 1e-6,
        "hand value {xi_dot}"
    );
    assert!((out.sigma - 0.497).abs() < 1e-12, "σ = {}", out.sigma);
    assert!((out.xi_dot - xi_dot).abs() < 1e-9, "ξ̇ = {}", out.xi_dot);
    assert!(
        (out.x_eq_ddot - (2.0 - xi_dot)).abs() < 1e-9,
        "ẍ_eq = {}",
        out.x_eq_ddot
    );
    assert!((law.xi_dot(0.5, 2e-6, -3e-3) - xi_dot).abs() < 1e-9);
}
