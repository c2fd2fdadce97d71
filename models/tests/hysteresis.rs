//! Hysteresis loops against hand-derived values, and the Prandtl–Ishlinskii inverse.

use models::hysteresis::{PolynomialBranches, PrandtlIshlinskii};
use proptest::prelude::*;

#[test]
fn paper_loop_range_matches_the_hand_derivation() {
    // Forward branch (33): g·(0.6 x − 8000 x² − c) peaks where 0.6 = 16000 x, x = 37.5 µm,
    // at (22.5 − 11.25 − 5) µm·1e6 = 6.25 V. Backward: g·(−0.5 x + 14000 x² − c) is lowest at
    // x = 0.5/28000 = 17.857 µm, at −(0.25²/14000·1e6... ) = −4.4643 − 5 = −9.4643 V.
    let p = PolynomialBranches::default();
    let n = 50_000;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..=n {
        let x = 50e-6 * i as f64 / n as f64;
        for dir in [1.0, -1.0] {
            let v = p.voltage(x, dir);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    assert!((hi - 6.25).abs() < 1e-6, "max {hi}");
    let min_exact = -(0.5f64 * 0.5 / (4.0 * 14000.0)) * 1e6 - 5.0;
    assert!((lo - min_exact).abs() < 1e-6, "min {lo} vs {min_exact}");
    assert!((min_exact + 9.4643).abs() < 1e-4);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Kuhnen's inverse composed with the operator is the identity on any input history.
    #[test]
    fn prandtl_ishlinskii_inverse_is_exact(xs in proptest::collection::vec(-60e-6f64..60e-6, 1..200)) {
        let mut fwd = PrandtlIshlinskii { linear_weight: 4e5, ..PrandtlIshlinskii::default() };
        let mut inv = fwd.inverse().unwrap();
        for x in xs {
            let y = fwd.apply(x);
            let back = inv.apply(y);
            prop_assert!((back - x).abs() < 1e-15 + 1e-9 * x.abs(), "x = {x}, back = {back}");
        }
    }
}

#[test]
fn prandtl_ishlinskii_loop_has_the_expected_width() {
    // A single play of half-width r and weight w, driven 0 → A → 0, returns w·(A − 2r)·… at
    // x = 0 on the way back: the play output is A − r going up, then stays until x < A − 2r.
    let mut p = PrandtlIshlinskii {
        linear_weight: 0.0,
        thresholds: vec![1.0],
        weights: vec![2.0],
        state: vec![],
    };
    assert_eq!(p.apply(5.0), 8.0);
    assert_eq!(p.apply(3.5), 8.0);
    assert_eq!(p.apply(0.0), 2.0);
}
