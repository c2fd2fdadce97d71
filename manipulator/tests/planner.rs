//! Planner: the shipped example plans are feasible and hit their geometry; infeasible plans are
//! refused with the limit, axis, time and value named.

use manipulator::kinematics::PlanarKinematics;
use manipulator::planner::{LimitKind, Plan, PlanError, plan_motion, sample_tool};
use manipulator::stage::PlanarStage;

const QUINTIC: &str = include_str!("../../models/plans/quintic_50um.toml");
const CIRCLE: &str = include_str!("../../models/plans/circle_20um_rotation.toml");
const RASTER: &str = include_str!("../../models/plans/raster_40um.toml");
const SPIRAL: &str = include_str!("../../models/plans/spiral_25um.toml");

fn setup() -> (PlanarStage, PlanarKinematics) {
    let stage = PlanarStage::shipped().expect("stage");
    let kin = PlanarKinematics::new(&stage);
    (stage, kin)
}

fn plan(text: &str) -> Plan {
    Plan::from_toml_str(text).expect("plan parses")
}

#[test]
fn example_plans_are_feasible_and_return_home() {
    let (stage, kin) = setup();
    for text in [QUINTIC, CIRCLE, RASTER, SPIRAL] {
        let p = plan(text);
        let m = plan_motion(&p, &stage, &kin, 10_000.0).expect("feasible");
        let last = m.tool.pose.last().expect("samples");
        assert!(last.amax() < 1e-15, "{}: ends at {last:?}", p.name);
        assert_eq!(m.stats.samples, m.axes.q.len());
        assert!(m.stats.stroke_usage_max > 0.1 && m.stats.stroke_usage_max < 1.0);
        // Sample-to-sample continuity: no position jumps at segment joins.
        let max_step = m
            .tool
            .pose
            .windows(2)
            .map(|w| (w[1] - w[0]).xy().amax())
            .fold(0.0, f64::max);
        assert!(max_step < 1e-6, "{}: jump {max_step:e}", p.name);
    }
}

#[test]
fn quintic_matches_the_closed_form_profile() {
    let p = plan(QUINTIC);
    let rate = 10_000.0;
    let tool = sample_tool(&p, rate).expect("samples");
    // The 50 um move runs from t = 0.05 s to 0.10 s; at its midpoint x = 0 and ẋ = 1.875·D/T.
    let k = (0.075 * rate) as usize;
    assert!(tool.pose[k].x.abs() < 1e-15);
    assert!((tool.vel[k].x - 1.875 * 50e-6 / 0.05).abs() < 1e-12);
    // Peak acceleration 5.7735·D/T² at τ = 0.2113.
    let amax = tool
        .t
        .iter()
        .zip(&tool.acc)
        .filter(|(t, _)| **t > 0.05 && **t < 0.1)
        .map(|(_, a)| a.x.abs())
        .fold(0.0, f64::max);
    assert!(
        (amax - 5.773_502_7 * 50e-6 / 0.0025).abs() < 1e-3 * amax,
        "{amax}"
    );
    let t_end = tool.t.last().copied().unwrap_or(0.0);
    assert!((t_end - 0.15).abs() < 1e-12);
}

#[test]
fn circle_has_the_planned_radius_and_rotation() {
    let p = plan(CIRCLE);
    let tool = sample_tool(&p, 10_000.0).expect("samples");
    let mut rmax: f64 = 0.0;
    let mut rmin: f64 = 1.0;
    let mut thmax: f64 = 0.0;
    for (t, x) in tool.t.iter().zip(&tool.pose) {
        if *t > 0.041 && *t < tool.t[tool.t.len() - 1] - 0.041 {
            let r = x.xy().norm();
            rmax = rmax.max(r);
            rmin = rmin.min(r);
        }
        thmax = thmax.max(x.z.abs());
    }
    assert!((rmax - 20e-6).abs() < 1e-15 && (rmin - 20e-6).abs() < 1e-15);
    assert!((thmax - 1e-3).abs() < 1e-6, "{thmax}");
    // The speed limit of 1 mm/s holds.
    let vmax = tool.vel.iter().map(|v| v.xy().norm()).fold(0.0, f64::max);
    assert!(vmax <= 1e-3 * (1.0 + 1e-12), "{vmax}");
}

#[test]
fn plan_scaled_beyond_the_workspace_is_refused_with_the_limit_named() {
    let (stage, kin) = setup();
    let p = plan(QUINTIC).scaled(3.0);
    match plan_motion(&p, &stage, &kin, 10_000.0) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Stroke, "{inf}");
            assert_eq!(inf.axis, "act_1");
            assert!(inf.value.abs() > 50e-6 && inf.value.abs() < 51e-6, "{inf}");
            assert!(inf.time_s > 0.0 && inf.time_s < 0.03, "{inf}");
            let msg = inf.to_string();
            assert!(msg.contains("stroke") && msg.contains("act_1") && msg.contains("t = "));
        }
        other => panic!("expected an infeasible plan, got {other:?}"),
    }
    let p = plan(RASTER).scaled(10.0);
    assert!(matches!(
        plan_motion(&p, &stage, &kin, 10_000.0),
        Err(PlanError::Infeasible(inf)) if matches!(inf.limit, LimitKind::Stroke | LimitKind::Workspace)
    ));
}

#[test]
fn too_fast_plans_name_velocity_acceleration_or_voltage() {
    let (stage, kin) = setup();
    // 50 um in 2 ms: peak axis speed ~47 mm/s > 33 mm/s.
    let fast = QUINTIC.replace("duration_s = 0.05", "duration_s = 0.002");
    match plan_motion(&plan(&fast), &stage, &kin, 100_000.0) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Velocity, "{inf}");
            assert!(inf.value.abs() > 0.033);
        }
        other => panic!("expected velocity limit, got {other:?}"),
    }
    // A small but violent move: 1 um in 50 us (peak 2300 m/s² > 1000 m/s²).
    let violent = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 1e-6 }\nduration_s = 5e-5\n";
    match plan_motion(&plan(violent), &stage, &kin, 1_000_000.0) {
        Err(PlanError::Infeasible(inf)) => assert_eq!(inf.limit, LimitKind::Acceleration, "{inf}"),
        other => panic!("expected acceleration limit, got {other:?}"),
    }
    // Voltage: the same move on a stage whose amplifier tops out at 30 V (k·x at +25 um is 37.5 V).
    let low_v = manipulator::stage::FLEXSTAGE_3PRR_URDF
        .replace("voltage_max_v=\"120\"", "voltage_max_v=\"30\"");
    let stage_lv = PlanarStage::from_urdf_str(&low_v).expect("stage");
    match plan_motion(&plan(QUINTIC), &stage_lv, &kin, 10_000.0) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Voltage, "{inf}");
            assert!(inf.value > 30.0 && inf.unit == "V");
        }
        other => panic!("expected voltage limit, got {other:?}"),
    }
}

#[test]
fn malformed_plans_are_parse_or_segment_errors() {
    assert!(matches!(
        Plan::from_toml_str("[[segment]]\ntype = \"teleport\"\n"),
        Err(PlanError::Parse(_))
    ));
    assert!(matches!(
        Plan::from_toml_str("[[segment]]\ntype = \"dwell\"\nduration_s = 1.0\nspeed = 3\n"),
        Err(PlanError::Parse(_))
    ));
    let (stage, kin) = setup();
    let p = plan("[[segment]]\ntype = \"dwell\"\nduration_s = -1.0\n");
    assert!(matches!(
        plan_motion(&p, &stage, &kin, 1000.0),
        Err(PlanError::InvalidSegment { segment: 1, .. })
    ));
    assert!(matches!(
        plan_motion(&plan(QUINTIC), &stage, &kin, 0.0),
        Err(PlanError::InvalidRate { .. })
    ));
}

#[test]
fn axis_references_are_the_ik_of_the_tool_path() {
    let (stage, kin) = setup();
    let m = plan_motion(&plan(SPIRAL), &stage, &kin, 5_000.0).expect("feasible");
    for k in (0..m.tool.t.len()).step_by(97) {
        let q = kin.inverse(&m.tool.pose[k]).expect("ik");
        assert_eq!(q, m.axes.q[k]);
        let back = kin.forward(&m.axes.q[k]).expect("fk");
        assert!((back - m.tool.pose[k]).xy().amax() < 1e-17);
    }
}
