//! Planner: the shipped example plans are feasible and hit their geometry; infeasible plans are
//! refused with the limit, axis, time and value named, by the storing planner and the
//! streaming check alike; the streaming sampler gives the stored samples bit for bit.

use manipulator::kinematics::{PlanarKinematics, ToolVector};
use manipulator::planner::{
    LimitKind, Plan, PlanError, PlanSampler, PlannedMotion, ToolSample, check_motion,
    check_samples, plan_motion, sample_tool,
};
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

/// Plans with stored samples ([`plan_motion`]) and checks streaming ([`check_motion`]): both
/// must agree, on the figures or on the error. Returns the stored plan.
fn plan_both(
    p: &Plan,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    rate_hz: f64,
) -> Result<PlannedMotion, PlanError> {
    let stored = plan_motion(p, stage, kin, rate_hz);
    let streamed = check_motion(p, stage, kin, rate_hz);
    match (&stored, &streamed) {
        (Ok(m), Ok(c)) => {
            assert_eq!(m.stats, c.stats, "{}", p.name);
            assert_eq!(c.sampler.len(), m.tool.t.len(), "{}", p.name);
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "{}", p.name),
        (a, b) => panic!(
            "{}: stored ok = {}, streamed ok = {}",
            p.name,
            a.is_ok(),
            b.is_ok()
        ),
    }
    stored
}

fn bits(v: &ToolVector) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

fn assert_same_sample(a: &ToolSample, tool: &manipulator::planner::ToolTrajectory, k: usize) {
    assert_eq!(a.t.to_bits(), tool.t[k].to_bits(), "t at {k}");
    assert_eq!(bits(&a.pose), bits(&tool.pose[k]), "pose at {k}");
    assert_eq!(bits(&a.vel), bits(&tool.vel[k]), "vel at {k}");
    assert_eq!(bits(&a.acc), bits(&tool.acc[k]), "acc at {k}");
}

#[test]
fn streaming_sampler_equals_the_stored_samples_bit_for_bit() {
    for text in [QUINTIC, CIRCLE, RASTER, SPIRAL] {
        let p = plan(text);
        for rate in [2000.0, 10_000.0, 3_333.3] {
            let tool = sample_tool(&p, rate).expect("samples");
            let sampler = PlanSampler::new(&p, rate).expect("sampler");
            let n = sampler.len();
            assert_eq!(n, tool.t.len(), "{} at {rate} Hz", p.name);
            assert_eq!(sampler.iter().len(), n);
            assert_eq!(sampler.duration_s(), tool.t[n - 1]);
            // Random access in order, backwards and strided, and the cursor of the iterator.
            for k in (0..n).chain((0..n).rev()).chain((0..n).step_by(37)) {
                assert_same_sample(&sampler.sample(k), &tool, k);
            }
            for (k, s) in sampler.iter().enumerate() {
                assert_same_sample(&s, &tool, k);
            }
        }
    }
}

#[test]
fn streamed_and_stored_checks_give_the_same_axis_references() {
    let (stage, kin) = setup();
    for text in [QUINTIC, CIRCLE, RASTER, SPIRAL] {
        let p = plan(text);
        let m = plan_both(&p, &stage, &kin, 5_000.0).expect("feasible");
        let sampler = PlanSampler::new(&p, 5_000.0).expect("sampler");
        let mut k = 0;
        let stats = check_samples(&sampler, &stage, &kin, |s, a| {
            assert_eq!(s.t.to_bits(), m.axes.t[k].to_bits());
            assert_eq!(
                (a.q, a.qd, a.qdd),
                (m.axes.q[k], m.axes.qd[k], m.axes.qdd[k])
            );
            k += 1;
        })
        .expect("feasible");
        assert_eq!(k, m.axes.q.len());
        assert_eq!(stats, m.stats);
    }
}

#[test]
fn example_plans_are_feasible_and_return_home() {
    let (stage, kin) = setup();
    for text in [QUINTIC, CIRCLE, RASTER, SPIRAL] {
        let p = plan(text);
        let m = plan_both(&p, &stage, &kin, 10_000.0).expect("feasible");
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
    match plan_both(&p, &stage, &kin, 10_000.0) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Stroke, "{inf}");
            assert_eq!(inf.axis, "act_1");
            // act_1 slides along −x: on a pure x translation its position is −x, so the peak
            // is the scaled target's 75 µm, at the end of the first quintic (30 ms) …
            assert!((inf.value - 75e-6).abs() < 1e-12, "{inf}");
            assert!((inf.peak_time_s - 0.03).abs() < 1e-9, "{inf}");
            // … and the 50 µm stroke is first crossed where the quintic 75·s(τ) µm reaches 50:
            // s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ = 2/3 at τ = 0.59087 (solved by bisection), t = 17.726 ms.
            assert!((inf.time_s - 0.017_726).abs() < 1e-6, "{inf}");
            let msg = inf.to_string();
            assert!(msg.contains("stroke") && msg.contains("act_1") && msg.contains("t = "));
        }
        other => panic!("expected an infeasible plan, got {other:?}"),
    }
    let p = plan(RASTER).scaled(10.0);
    assert!(matches!(
        plan_both(&p, &stage, &kin, 10_000.0),
        Err(PlanError::Infeasible(inf)) if matches!(inf.limit, LimitKind::Stroke | LimitKind::Workspace)
    ));
}

#[test]
fn too_fast_plans_name_velocity_acceleration_or_voltage() {
    let (stage, kin) = setup();
    // 50 um in 2 ms: peak axis speed ~47 mm/s > 33 mm/s.
    let fast = QUINTIC.replace("duration_s = 0.05", "duration_s = 0.002");
    match plan_both(&plan(&fast), &stage, &kin, 100_000.0) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Velocity, "{inf}");
            assert!(inf.value.abs() > 0.033);
        }
        other => panic!("expected velocity limit, got {other:?}"),
    }
    // A small but violent move: 1 um in 50 us (peak 2300 m/s² > 1000 m/s²).
    let violent = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 1e-6 }\nduration_s = 5e-5\n";
    match plan_both(&plan(violent), &stage, &kin, 1_000_000.0) {
        Err(PlanError::Infeasible(inf)) => assert_eq!(inf.limit, LimitKind::Acceleration, "{inf}"),
        other => panic!("expected acceleration limit, got {other:?}"),
    }
    // Voltage: the same move on a stage whose amplifier tops out at 30 V (k·x at +25 um is 37.5 V).
    let low_v = manipulator::stage::FLEXSTAGE_3PRR_URDF
        .replace("voltage_max_v=\"120\"", "voltage_max_v=\"30\"");
    let stage_lv = PlanarStage::from_urdf_str(&low_v).expect("stage");
    match plan_both(&plan(QUINTIC), &stage_lv, &kin, 10_000.0) {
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
        plan_both(&p, &stage, &kin, 1000.0),
        Err(PlanError::InvalidSegment { segment: 1, .. })
    ));
    assert!(matches!(
        plan_both(&plan(QUINTIC), &stage, &kin, 0.0),
        Err(PlanError::InvalidRate { .. })
    ));
}

#[test]
fn axis_references_are_the_ik_of_the_tool_path() {
    let (stage, kin) = setup();
    let m = plan_both(&plan(SPIRAL), &stage, &kin, 5_000.0).expect("feasible");
    for k in (0..m.tool.t.len()).step_by(97) {
        let q = kin.inverse(&m.tool.pose[k]).expect("ik");
        assert_eq!(q, m.axes.q[k]);
        let back = kin.forward(&m.axes.q[k]).expect("fk");
        assert!((back - m.tool.pose[k]).xy().amax() < 1e-17);
    }
}
