//! The rapier mechanism against the analytic kinematics: the kinematic-platform mapping on the
//! example plans, and the dynamic model's direction of motion and static deflection.

use manipulator::kinematics::{AxisVector, PlanarKinematics, ToolVector};
use manipulator::mechanism::{
    DynamicMechanism, DynamicsConfig, RapierMapper, SolverConfig, tool_force, tool_stiffness,
};
use manipulator::planner::{Plan, plan_motion};
use manipulator::stage::PlanarStage;

const PLANS: [(&str, &str); 4] = [
    (
        "quintic",
        include_str!("../../models/plans/quintic_50um.toml"),
    ),
    (
        "circle",
        include_str!("../../models/plans/circle_20um_rotation.toml"),
    ),
    (
        "raster",
        include_str!("../../models/plans/raster_40um.toml"),
    ),
    (
        "spiral",
        include_str!("../../models/plans/spiral_25um.toml"),
    ),
];

#[test]
fn rapier_mapping_agrees_with_analytic_ik_on_the_example_plans() {
    let stage = PlanarStage::shipped().expect("stage");
    let kin = PlanarKinematics::new(&stage);
    let rate = 10_000.0;
    for (name, text) in PLANS {
        let plan = Plan::from_toml_str(text).expect("plan");
        let m = plan_motion(&plan, &stage, &kin, rate).expect("feasible");
        let mut mapper =
            RapierMapper::new(&stage, &SolverConfig::default(), 1.0 / rate).expect("model");
        let r = mapper.map(&m.tool.pose, 0);
        let worst =
            r.q.iter()
                .zip(&m.axes.q)
                .map(|(a, b)| (a - b).amax())
                .fold(0.0, f64::max);
        println!(
            "{name}: max |q_rapier - q_analytic| = {worst:.3e} m, loop gap max {:.3e} m, {:.1} us/sample",
            r.loop_gap_max_m,
            r.seconds_per_sample * 1e6
        );
        assert!(worst <= 1e-10, "{name}: disagreement {worst:e} m");
    }
}

#[test]
fn rapier_fk_matches_newton_fk() {
    // Drive the kinematic platform to poses and check that FK of the rapier axis readings
    // gives the pose back.
    let stage = PlanarStage::shipped().expect("stage");
    let kin = PlanarKinematics::new(&stage);
    let mut mapper = RapierMapper::new(&stage, &SolverConfig::default(), 1e-4).expect("model");
    for target in [
        ToolVector::new(30e-6, 0.0, 0.0),
        ToolVector::new(-10e-6, 25e-6, 1e-3),
        ToolVector::new(5e-6, -20e-6, -2e-3),
    ] {
        let mut q = AxisVector::zeros();
        let start = ToolVector::zeros();
        for k in 1..=200 {
            let s = k as f64 / 200.0;
            q = mapper.step_to(&(start + (target - start) * s));
        }
        for _ in 0..10 {
            q = mapper.step_to(&target);
        }
        let x = kin.forward(&q).expect("fk");
        let err = (x - target).xy().amax();
        assert!(err < 1e-10, "FK(q_rapier) = {x:?} vs {target:?}");
        assert!((x.z - target.z).abs() < 1e-8);
        let _ = mapper.step_to(&ToolVector::zeros());
        for _ in 0..50 {
            let _ = mapper.step_to(&ToolVector::zeros());
        }
    }
}

#[test]
fn dynamic_model_moves_the_right_way_and_settles_at_the_static_deflection() {
    let stage = PlanarStage::shipped().expect("stage");
    let cfg = DynamicsConfig {
        damping_ratio: 0.3,
        ..DynamicsConfig::default()
    };
    let mut mech = DynamicMechanism::new(&stage, &cfg).expect("model");
    let f = AxisVector::new(2.0, 0.0, 0.0);
    let k = tool_stiffness(&stage).expect("K");
    let x_pred = k
        .lu()
        .solve(&tool_force(&stage, &f).expect("F"))
        .expect("solve");
    let kin = PlanarKinematics::new(&stage);
    let q_pred = kin.inverse(&x_pred).expect("ik");
    let start = std::time::Instant::now();
    let steps = 600;
    for _ in 0..steps {
        mech.step(&[f.x, f.y, f.z]);
    }
    let per_step = start.elapsed().as_secs_f64() / steps as f64;
    let (q, qd) = mech.axis_state();
    let x = mech.tool_pose();
    println!(
        "dynamic: q = {q:?} (pred {q_pred:?}), x = {x:?} (pred {x_pred:?}), loop gap {:.3e} m, {:.1} us/step",
        mech.loop_gap_m(),
        per_step * 1e6
    );
    // Pushing slider 1 forward moves it forward, and the tool the way J says.
    assert!(q.x > 0.0 && q_pred.x > 0.0);
    assert!(qd.amax() < 1e-6, "not settled: {qd:?}");
    for i in 0..3 {
        assert!(
            (q[i] - q_pred[i]).abs() < 0.02 * q_pred.amax(),
            "axis {i}: {} vs {}",
            q[i],
            q_pred[i]
        );
    }
    assert!((x - x_pred).xy().amax() < 1e-3 * x_pred.xy().amax());
    assert!((x.z - x_pred.z).abs() < 1e-3 * x_pred.z.abs());
}
