//! Criterion benches: IK and FK per call, planning a 10 s plan at 10 kHz, and the rapier
//! mapping per sample.
//!
//! `cargo bench -p manipulator --bench kinematics`

use criterion::{Criterion, criterion_group, criterion_main};
use manipulator::kinematics::{PlanarKinematics, ToolVector};
use manipulator::mechanism::{DynamicMechanism, DynamicsConfig, RapierMapper, SolverConfig};
use manipulator::planner::{Plan, plan_motion};
use manipulator::stage::PlanarStage;
use std::hint::black_box;

/// A 10 s plan: ten turns of a 20 um-radius circle at 0.1257 mm/s (~10 s including ramps).
const TEN_SECOND_PLAN: &str = r#"
name = "10 s circle"
limits = { max_speed_m_per_s = 1.2566e-4, max_accel_m_per_s2 = 1.0 }
[[segment]]
type = "quintic"
to = { x_m = 20e-6 }
duration_s = 0.05
[[segment]]
type = "circle"
center = { x_m = 0.0, y_m = 0.0 }
turns = 10.0
rotation_amplitude_rad = 5e-4
"#;

fn setup() -> (PlanarStage, PlanarKinematics) {
    let stage = match PlanarStage::shipped() {
        Ok(s) => s,
        Err(e) => panic!("shipped stage: {e}"),
    };
    let kin = PlanarKinematics::new(&stage);
    (stage, kin)
}

fn kinematics(c: &mut Criterion) {
    let (_, kin) = setup();
    let pose = ToolVector::new(12e-6, -7e-6, 4e-4);
    let q = match kin.inverse(&pose) {
        Ok(q) => q,
        Err(e) => panic!("ik: {e}"),
    };
    c.bench_function("ik_closed_form", |b| {
        b.iter(|| kin.inverse(black_box(&pose)))
    });
    c.bench_function("ik_with_derivatives", |b| {
        let v = ToolVector::new(1e-3, 0.0, 0.01);
        b.iter(|| kin.inverse_full(black_box(&pose), black_box(&v), black_box(&v)))
    });
    c.bench_function("jacobian", |b| b.iter(|| kin.jacobian(black_box(&pose))));
    c.bench_function("fk_newton_from_home", |b| {
        b.iter(|| kin.forward(black_box(&q)))
    });
}

fn planning(c: &mut Criterion) {
    let (stage, kin) = setup();
    let plan = match Plan::from_toml_str(TEN_SECOND_PLAN) {
        Ok(p) => p,
        Err(e) => panic!("plan: {e}"),
    };
    if let Ok(m) = plan_motion(&plan, &stage, &kin, 10_000.0) {
        println!(
            "10 s plan: {} samples, {:.3} s",
            m.stats.samples, m.stats.duration_s
        );
    }
    let mut g = c.benchmark_group("planning");
    g.sample_size(10);
    g.bench_function("plan_10s_at_10kHz", |b| {
        b.iter(|| plan_motion(black_box(&plan), &stage, &kin, 10_000.0))
    });
    g.finish();
}

fn rapier_mapping(c: &mut Criterion) {
    let (stage, _) = setup();
    let mut mapper = match RapierMapper::new(&stage, &SolverConfig::default(), 1e-4) {
        Ok(m) => m,
        Err(e) => panic!("mapper: {e}"),
    };
    let mut k = 0u64;
    let mut g = c.benchmark_group("rapier");
    g.sample_size(20);
    g.bench_function("rapier_mapping_per_sample", |b| {
        b.iter(|| {
            k += 1;
            let phi = k as f64 * 1e-3;
            let pose = ToolVector::new(20e-6 * phi.cos(), 20e-6 * phi.sin(), 5e-4 * phi.sin());
            mapper.step_to(black_box(&pose))
        })
    });
    g.finish();
}

fn rapier_dynamics(c: &mut Criterion) {
    let (stage, _) = setup();
    let mut mech = match DynamicMechanism::new(&stage, &DynamicsConfig::default()) {
        Ok(m) => m,
        Err(e) => panic!("dynamics: {e}"),
    };
    let mut g = c.benchmark_group("rapier");
    g.sample_size(20);
    g.bench_function("rapier_dynamics_per_step", |b| {
        b.iter(|| mech.step(black_box(&[1.0, -0.5, 0.25])))
    });
    g.finish();
}

criterion_group!(
    benches,
    kinematics,
    planning,
    rapier_mapping,
    rapier_dynamics
);
criterion_main!(benches);
