//! The virtual node with its default physics (PEAs on the rapier mechanism of the shipped
//! stage, Bouc-Wen hysteresis, default sensor noise and quantisation) in the demo loop.

mod node_common;

use manipulator::stage::PlanarStage;
use node_common::*;
use virtual_stage::{NodeConfig, drives_for_stage, physics_for_stage};

#[test]
fn coupled_node_follows_the_demo_loop_with_one_sample_delay() {
    let stage = PlanarStage::shipped().expect("stage");
    let config = NodeConfig::default();
    let physics = physics_for_stage(&stage, &config.physics).expect("physics");
    let drives = drives_for_stage(&stage, &config);
    assert!(
        drives
            .iter()
            .all(|d| (d.rest_voltage_v - 25.0).abs() < 1e-9),
        "k·x₀ = 25 V"
    );
    let mut h = Harness::with_physics(physics, &drives, config);
    h.start_and_enable();
    let t0 = std::time::Instant::now();
    let mut r = Vec::new();
    let cycles = 120;
    for k in 0..cycles {
        let v = if k >= 10 {
            [35.0, 25.0, 25.0]
        } else {
            [25.0; 3]
        };
        r.push(readings(&h.cycle(Some(v))));
    }
    let per_cycle = t0.elapsed().as_secs_f64() / cycles as f64;
    // Noise 0.1 nm RMS, quantum 0.1 nm: at rest within a few nm of home until SYNC 11.
    for (k, rk) in r.iter().enumerate().take(12) {
        assert!(
            rk[0].position_m.abs() < 2e-9,
            "cycle {k}: {}",
            rk[0].position_m
        );
    }
    assert!(
        r[12][0].position_m > 50e-9,
        "moving after SYNC 11: {}",
        r[12][0].position_m
    );
    let last = &r[cycles - 1];
    // Static: T·10 V against k_z + flexures ≈ 19.7 µm (tests/node_physics.rs), less the
    // hysteresis drop (h ≤ 7.5 V ⇒ at least 10 − 7.5 V of net drive).
    assert!(
        last[0].position_m > 4.9e-6 && last[0].position_m < 19.8e-6,
        "{}",
        last[0].position_m
    );
    println!(
        "coupled node: axis 0 at {:.4e} m after {cycles} cycles (h {:.3} V); {:.2} ms per 2 kHz cycle",
        last[0].position_m,
        h.node.physics().hysteresis_v(0),
        per_cycle * 1e3
    );
}
