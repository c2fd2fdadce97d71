//! The Lyapunov decrease (27), u̇ = m σ σ̇ ≤ −k_s σ² − ε|σ|, for the law (19) on random states,
//! references and plants inside the bounds (12). Independent truth: the plant (8) is written
//! here from the paper, and u̇ is computed from it, not from the law's code.

use axis_control::paper::{PaperLaw, PaperOutput, Switching};
use axis_control::{LawConfig, Reference};
use proptest::prelude::*;

/// u̇ = σ (m ẍ − m ẍ_eq) with ẍ from (8) under v_in (23)–(25); `plant` is (m, b, k, v_h).
fn u_dot(plant: (f64, f64, f64, f64), x: f64, x_dot: f64, o: &PaperOutput) -> f64 {
    let (m, b, k, v_h) = plant;
    let x_ddot = (o.law_v - b * x_dot - k * x - v_h) / m;
    o.sigma * (m * x_ddot - m * o.x_eq_ddot)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]

    #[test]
    fn lyapunov_decrease_27(
        x in -1e-4f64..1e-4, x_dot in -1e-2f64..1e-2, xi in -1.0f64..1.0,
        xd in -1e-4f64..1e-4, vd in -1e-2f64..1e-2, ad in -1.0f64..1.0,
        sm in -1.0f64..1.0, sb in -1.0f64..1.0, sk in -1.0f64..1.0, sh in -1.0f64..1.0,
    ) {
        let cfg = LawConfig::default();
        let law = PaperLaw::new(cfg).unwrap();
        let (e, bd) = (cfg.estimate, cfg.bounds);
        let (m, b, k, v_h) = (e.m + sm * bd.dm, e.b + sb * bd.db, e.k + sk * bd.dk, sh * bd.dvh);
        let r = Reference { x: xd, v: vd, a: ad };
        // (19): everywhere.
        let o = law.output(x, x_dot, xi, &r, Switching::Discontinuous);
        let ud = u_dot((m, b, k, v_h), x, x_dot, &o);
        let bound = -cfg.ks * o.sigma * o.sigma - cfg.epsilon_v * o.sigma.abs();
        prop_assert!(ud <= bound + 1e-9 * bound.abs().max(1e-12), "u̇ = {ud} > {bound}");
        // (29): outside the boundary layer it is the same law.
        let o = law.output(x, x_dot, xi, &r, Switching::BoundaryLayer);
        if o.sigma.abs() >= law.gains().delta {
            let ud = u_dot((m, b, k, v_h), x, x_dot, &o);
            let bound = -cfg.ks * o.sigma * o.sigma - cfg.epsilon_v * o.sigma.abs();
            prop_assert!(ud <= bound + 1e-9 * bound.abs());
        }
    }
}
