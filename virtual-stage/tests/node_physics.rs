//! The virtual node's physics against hand-derived and static values: the uncoupled PEA (8)
//! against the closed-form step response, its hysteresis balance, and the coupled rapier model
//! settling where the static stiffness model ([`tool_stiffness`]) puts it.

use manipulator::kinematics::{AxisVector, PlanarKinematics};
use manipulator::mechanism::{DynamicsConfig, tool_force, tool_stiffness};
use manipulator::stage::PlanarStage;
use models::hysteresis::BoucWen;
use models::pea::PeaParams;
use virtual_stage::{
    CoupledConfig, CoupledStage, NodeHysteresis, PeaAxis, StagePhysics, UncoupledStage,
};

fn table_i_axis() -> PeaAxis {
    PeaAxis {
        pea: PeaParams {
            m: 5e-4,
            b: 20.0,
            k: 5e5,
        },
        rest_extension_m: 50e-6,
    }
}

#[test]
fn uncoupled_step_response_matches_the_closed_form() {
    // m ẍ + b ẋ + k x = v from x(0) = x₀ = 50 µm at rest, v = 35 V: x_ss = 70 µm,
    // x(t) = x_ss + (x₀ − x_ss) e^{−ζωt} (cos ω_d t + ζ/√(1−ζ²) sin ω_d t).
    let a = table_i_axis();
    let mut s = UncoupledStage::new(&[a], NodeHysteresis::None);
    let (w, z) = (a.pea.omega_n(), a.pea.zeta());
    let wd = w * (1.0 - z * z).sqrt();
    let (x0, xss) = (50e-6, 35.0 / a.pea.k);
    let dt = 5e-5;
    let mut worst: f64 = 0.0;
    for n in 1..=200 {
        s.advance(&[35.0], dt);
        let t = n as f64 * dt;
        let x = xss
            + (x0 - xss)
                * (-z * w * t).exp()
                * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin());
        worst = worst.max((s.position_m(0) + a.rest_extension_m - x).abs());
    }
    println!("uncoupled step: worst |x − x_closed_form| = {worst:.3e} m");
    assert!(worst < 2e-10, "{worst:e} (1e-5 of the 20 µm step)");
    assert!(
        (s.position_m(0) - 20e-6).abs() < 1e-12,
        "settled at (35 V)/k − x₀ = 20 µm"
    );
}

#[test]
fn a_20_us_rk4_substep_stays_within_ten_nanometres_of_the_default() {
    // With Bouc-Wen, a 20 µm step then a ramp back, sampled every 0.5 ms as at a 2 kHz SYNC:
    // the cheaper substep the test VM's `flexstage sim --rk4-substep 2e-5` uses. Measured:
    // 5.5 nm worst, mostly the hysteresis state's integration error (10 µs: 0.6 nm).
    let a = table_i_axis();
    let hy = NodeHysteresis::BoucWen(BoucWen::default());
    let mut fine = UncoupledStage::new(&[a], hy);
    let mut coarse = UncoupledStage::new(&[a], hy).with_max_substep(2e-5);
    let mut worst: f64 = 0.0;
    for n in 0..400 {
        let v = if n < 200 {
            35.0
        } else {
            35.0 - 10.0 * f64::from(n - 200) / 200.0
        };
        fine.advance(&[v], 5e-4);
        coarse.advance(&[v], 5e-4);
        worst = worst.max((fine.position_m(0) - coarse.position_m(0)).abs());
    }
    println!("20 us against 5 us substeps: worst |dq| = {worst:.3e} m");
    assert!(worst < 1e-8, "{worst:e}");
}

#[test]
fn uncoupled_hysteresis_balances_statically_and_opens_a_loop() {
    let a = table_i_axis();
    let bw = BoucWen::default();
    let mut s = UncoupledStage::new(&[a], NodeHysteresis::BoucWen(bw));
    let ramp = |s: &mut UncoupledStage, from: f64, to: f64| {
        for n in 1..=2000 {
            let v = from + (to - from) * n as f64 / 2000.0;
            s.advance(&[v], 1e-5);
        }
        for _ in 0..2000 {
            s.advance(&[to], 1e-5);
        }
    };
    ramp(&mut s, 25.0, 45.0);
    ramp(&mut s, 45.0, 35.0);
    let q_down = s.position_m(0);
    let h_down = s.hysteresis_v(0);
    // Static balance of (8): k x + h = v.
    assert!((a.pea.k * (q_down + 50e-6) + h_down - 35.0).abs() < 1e-6);
    let mut up = UncoupledStage::new(&[a], NodeHysteresis::BoucWen(bw));
    ramp(&mut up, 25.0, 35.0);
    let q_up = up.position_m(0);
    assert!((a.pea.k * (q_up + 50e-6) + up.hysteresis_v(0) - 35.0).abs() < 1e-6);
    // Rising, h > 0 holds the axis back; coming down, h has fallen: q_up < q_down.
    assert!(q_up < q_down, "{q_up} vs {q_down}");
    for h in [h_down, up.hysteresis_v(0)] {
        assert!(h.abs() <= bw.saturation_v() + 1e-12);
    }
    println!(
        "hysteresis at 35 V: rising q = {q_up:.4e} m (h {:.3} V), falling q = {q_down:.4e} m (h {h_down:.3} V)",
        up.hysteresis_v(0)
    );
}

/// Static prediction of the coupled model: the augmented stage's tool stiffness under the PEA
/// forces `f = T (v − h) − k_z x₀`.
fn static_prediction(stage: &PlanarStage, pea_v: [f64; 3], h: [f64; 3]) -> AxisVector {
    let pea = CoupledStage::pea_force_models(stage, None);
    let aug = CoupledStage::augmented_stage(stage, &pea, 0.02);
    let k = tool_stiffness(&aug).expect("K");
    let f = AxisVector::from_fn(|i, _| {
        pea[i].transduction_n_per_v * (pea_v[i] - h[i])
            - pea[i].stiffness_n_per_m * pea[i].rest_extension_m
    });
    let x = k
        .lu()
        .solve(&tool_force(&aug, &f).expect("F"))
        .expect("solve");
    PlanarKinematics::new(stage).inverse(&x).expect("ik")
}

#[test]
fn coupled_transduction_comes_from_the_urdf_effort() {
    let stage = PlanarStage::shipped().expect("stage");
    let pea = CoupledStage::pea_force_models(&stage, None);
    // Hand: T = 1000 N / (5e5 V/m · 100 µm) = 20 N/V; k_z = 1e7 N/m; b_z = 400; m_z = 10 g.
    for p in pea {
        assert!((p.transduction_n_per_v - 20.0).abs() < 1e-9);
        assert!((p.stiffness_n_per_m - 1e7).abs() < 1e-3);
        assert!((p.damping_n_s_per_m - 400.0).abs() < 1e-9);
        assert!((p.mass_kg - 0.01).abs() < 1e-12);
    }
}

#[test]
fn coupled_stage_settles_where_the_static_model_says() {
    let stage = PlanarStage::shipped().expect("stage");
    let config = CoupledConfig {
        hysteresis: NodeHysteresis::None,
        ..CoupledConfig::default()
    };
    let mut s = CoupledStage::new(&stage, &config).expect("model");
    let v = [35.0, 25.0, 20.0];
    let steps = 400;
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        s.advance(&v, 1e-4);
    }
    let per_step = t0.elapsed().as_secs_f64() / steps as f64;
    let pred = static_prediction(&stage, v, [0.0; 3]);
    let q = [0, 1, 2].map(|i| s.position_m(i));
    println!(
        "coupled static: q = {q:?}, predicted {:?}, loop gap {:.2e} m, {:.1} µs per 1e-4 s step \
         ({:.2} ms per 2 kHz cycle)",
        pred.as_slice(),
        s.mechanism().loop_gap_m(),
        per_step * 1e6,
        per_step * 5.0 * 1e3
    );
    // Hand bound: axis 0 alone would move T·10 V / (k_z + k_guide) = 200/1.0106e7 = 19.79 µm;
    // the other legs and hinges add a little stiffness.
    assert!(q[0] > 19.0e-6 && q[0] < 19.8e-6, "{}", q[0]);
    for i in 0..3 {
        assert!(s.velocity_m_per_s(i).abs() < 1e-6, "settled");
        assert!(
            (q[i] - pred[i]).abs() < 1e-3 * pred.amax() + 1e-10,
            "axis {i}: {} vs static {}",
            q[i],
            pred[i]
        );
    }
}

#[test]
fn coupled_stage_with_hysteresis_is_stable_at_the_voltage_limits_and_balances() {
    let stage = PlanarStage::shipped().expect("stage");
    let config = CoupledConfig {
        dynamics: DynamicsConfig::default(),
        ..CoupledConfig::default()
    };
    let mut s = CoupledStage::new(&stage, &config).expect("model");
    // Full-range steps, the harshest input the amplifier allows.
    for v in [
        [120.0, -20.0, 25.0],
        [-20.0, 120.0, 60.0],
        [40.0, 30.0, 30.0],
    ] {
        for _ in 0..300 {
            s.advance(&v, 1e-4);
            for i in 0..3 {
                assert!(s.position_m(i).is_finite() && s.position_m(i).abs() < 1e-3);
            }
        }
    }
    let h = [0, 1, 2].map(|i| s.hysteresis_v(i));
    let pred = static_prediction(&stage, [40.0, 30.0, 30.0], h);
    for i in 0..3 {
        let q = s.position_m(i);
        assert!(h[i].abs() <= BoucWen::default().saturation_v() + 1e-9);
        assert!(
            (q - pred[i]).abs() < 1e-3 * pred.amax() + 1e-10,
            "axis {i}: {q} vs static {}",
            pred[i]
        );
    }
}

#[test]
fn uncoupled_cost_per_cycle() {
    let mut s = UncoupledStage::for_stage(
        &PlanarStage::shipped().expect("stage"),
        NodeHysteresis::default(),
    );
    let n = 2000;
    let t0 = std::time::Instant::now();
    for k in 0..n {
        s.advance(&[25.0 + (k % 10) as f64, 25.0, 25.0], 5e-4);
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    println!("uncoupled: {:.1} µs per 2 kHz cycle (3 axes)", per * 1e6);
    assert!(s.position_m(0).is_finite());
}
