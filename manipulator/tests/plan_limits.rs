//! Limits that cannot be slipped between samples: the planner's continuous-time check against
//! a second method (the same trajectory sampled a hundred times finer than any loop rate), the
//! issue's cases (a quintic too fast for the velocity limit, refused at every rate by `plan`
//! and by the runtime's preflight alike), the rate's own conditions, plans without motion, and
//! a property test that `plan` and the preflight agree on random plans at random rates.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use manipulator::kinematics::PlanarKinematics;
use manipulator::planner::{
    LimitKind, MIN_PERIODS_PER_MOVE, Plan, PlanError, PlanSampler, check_continuous, plan_motion,
};
use manipulator::runtime::{PreflightError, RuntimeConfig, prepare};
use manipulator::stage::PlanarStage;
use proptest::prelude::*;

fn setup() -> (PlanarStage, PlanarKinematics) {
    let stage = PlanarStage::shipped().unwrap();
    let kin = PlanarKinematics::new(&stage);
    (stage, kin)
}

fn quintic(dx_m: f64, duration_s: f64, dwell_s: f64) -> Plan {
    Plan::from_toml_str(&format!(
        "name = \"q\"\n[[segment]]\ntype = \"quintic\"\nto = {{ x_m = {dx_m:e} }}\n\
         duration_s = {duration_s:e}\n[[segment]]\ntype = \"dwell\"\nduration_s = {dwell_s:e}\n"
    ))
    .unwrap()
}

/// The largest |q̇|, |q̈| and the voltage range over every sample at `rate_hz`: the second
/// method (brute force) the continuous check is compared with.
fn dense_extrema(
    plan: &Plan,
    stage: &PlanarStage,
    kin: &PlanarKinematics,
    rate_hz: f64,
) -> [f64; 4] {
    let sampler = PlanSampler::new(plan, rate_hz).unwrap();
    let mut out = [0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY];
    for s in sampler.iter() {
        let a = kin.inverse_full(&s.pose, &s.vel, &s.acc).unwrap();
        for (i, leg) in stage.legs.iter().enumerate() {
            out[0] = f64::max(out[0], a.qd[i].abs());
            out[1] = f64::max(out[1], a.qdd[i].abs());
            let v = leg.drive.voltage_estimate_v(a.q[i], a.qd[i], a.qdd[i]);
            out[2] = out[2].min(v);
            out[3] = out[3].max(v);
        }
    }
    out
}

#[test]
fn continuous_extrema_match_a_hundredfold_finer_sampling_on_every_shipped_plan() {
    let (stage, kin) = setup();
    for text in [
        include_str!("../../models/plans/quintic_50um.toml"),
        include_str!("../../models/plans/circle_20um_rotation.toml"),
        include_str!("../../models/plans/raster_40um.toml"),
        include_str!("../../models/plans/spiral_25um.toml"),
    ] {
        let plan = Plan::from_toml_str(text).unwrap();
        let sampler = PlanSampler::new(&plan, 10_000.0).unwrap();
        let e = check_continuous(&sampler, &stage, &kin).unwrap();
        // 1 MHz: one hundred samples per period of the fastest loop (10 kHz).
        let d = dense_extrema(&plan, &stage, &kin, 1e6);
        // The continuous extremum is never below a sampled one (up to round-off) …
        let tol = 1e-9;
        assert!(
            e.max_axis_velocity_m_per_s >= d[0] * (1.0 - tol),
            "{}",
            plan.name
        );
        assert!(
            e.max_axis_acceleration_m_per_s2 >= d[1] * (1.0 - tol),
            "{}",
            plan.name
        );
        assert!(e.voltage_range_v.0 <= d[2] + tol && e.voltage_range_v.1 >= d[3] - tol);
        // … and, on these smooth paths, within 1e-6 of the 1 MHz sampling (1 µs steps).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(1e-12);
        assert!(
            close(e.max_axis_velocity_m_per_s, d[0]),
            "{}: {e:?} vs {d:?}",
            plan.name
        );
        assert!(
            close(e.voltage_range_v.1, d[3]),
            "{}: {e:?} vs {d:?}",
            plan.name
        );
        // Accelerations step at the trapezoids' corners, so the finest sampling reaches the
        // one-sided value to within a sample step of the corner.
        assert!(
            (e.max_axis_acceleration_m_per_s2 - d[1]).abs() <= 1e-3 * d[1],
            "{}: {e:?} vs {d:?}",
            plan.name
        );
    }
}

/// The quintic's peak tool speed 1.875·Δx/T and, through the Jacobian at home, the peak
/// speed of the first axis: refused by the velocity limit at t = T/2 at every rate.
#[test]
fn a_quintic_too_fast_for_its_limits_is_refused_at_every_rate_by_plan_and_preflight() {
    let (stage, kin) = setup();
    // 10 µm in 0.4 ms, then a 50 ms dwell (the case a user found: run at 2 kHz, its peak at
    // 0.2 ms fell between the samples at 0 and 0.5 ms, and the run reported 0 nm error).
    let plan = quintic(10e-6, 0.4e-3, 0.05);
    let peak_tool = 1.875 * 10e-6 / 0.4e-3;
    let vmax = stage.legs[0].velocity_limit_m_per_s;
    assert!(
        peak_tool > vmax,
        "the case must exceed the limit by hand: {peak_tool}"
    );
    let mut first: Option<PlanError> = None;
    for rate in [20.0, 2_000.0, 2_500.0, 10_000.0, 20_000.0] {
        let err = plan_motion(&plan, &stage, &kin, rate).unwrap_err();
        let PlanError::Infeasible(inf) = &err else {
            panic!("{rate} Hz: expected the velocity limit, got {err}");
        };
        assert_eq!(inf.limit, LimitKind::Velocity, "{rate} Hz: {err}");
        // act_1 slides along −x, so its speed is −ẋ: the peak −1.875·Δx/T at T/2 …
        assert!((inf.value + peak_tool).abs() < 1e-12, "{rate} Hz: {err}");
        assert!((inf.peak_time_s - 0.2e-3).abs() < 1e-12, "{rate} Hz: {err}");
        // … first above 33 mm/s where 30·(Δx/T)·τ²(1 − τ)² = 33 mm/s: τ(1 − τ) = 0.20976,
        // τ = 0.29940, t = 0.11976 ms.
        assert!((inf.time_s - 0.119_76e-3).abs() < 1e-8, "{rate} Hz: {err}");
        assert_eq!(inf.segment, 1);
        let msg = err.to_string();
        for key in [
            "velocity limit",
            "segment 1",
            "quintic",
            "-46.88 mm/s",
            "t = 0.2000 ms",
        ] {
            assert!(msg.contains(key), "{key:?} missing in {msg}");
        }
        // The runtime's preflight (demo and run) refuses with the same error.
        let cfg = RuntimeConfig {
            rate_hz: rate,
            ..RuntimeConfig::default()
        };
        match prepare(&plan, &stage, &cfg) {
            Err(PreflightError::Plan(e)) => assert_eq!(e, err, "{rate} Hz"),
            other => panic!("{rate} Hz: preflight gave {:?}", other.map(|_| ())),
        }
        // The same error, word for word, at every rate.
        match &first {
            None => first = Some(err),
            Some(f) => assert_eq!(f, &err),
        }
    }
    // 10 µm in 1 µs: peak speed 18.75 m/s and acceleration 5.8e7 m/s², far beyond the
    // limits; before, at 10 kHz, the only sample inside the move was its start, and the plan
    // passed with "max axis speed 0". The acceleration limit is crossed first.
    let err = plan_motion(&quintic(10e-6, 1e-6, 0.05), &stage, &kin, 10_000.0).unwrap_err();
    assert!(
        matches!(&err, PlanError::Infeasible(i) if i.limit == LimitKind::Acceleration),
        "{err}"
    );
}

/// The shipped quintic's largest axis acceleration is its first move's, 25 µm in 30 ms on
/// act_1 (which slides along −x, so q̈₁ = −ẍ): the quintic's peak (10/√3)·Δx/T², by hand.
#[test]
fn the_reported_peak_acceleration_is_the_quintics_closed_form_peak() {
    let (stage, kin) = setup();
    let plan = Plan::from_toml_str(include_str!("../../models/plans/quintic_50um.toml")).unwrap();
    let hand = 10.0 / 3f64.sqrt() * 25e-6 / (0.03 * 0.03);
    for rate in [1_000.0, 2_000.0, 10_000.0] {
        let m = plan_motion(&plan, &stage, &kin, rate).unwrap();
        let got = m.stats.max_axis_acceleration_m_per_s2;
        assert!(
            (got - hand).abs() <= 1e-9 * hand,
            "{rate} Hz: {got} vs {hand}"
        );
    }
}

#[test]
fn a_move_shorter_than_four_periods_or_a_segment_shorter_than_one_is_refused_for_the_rate() {
    let (stage, kin) = setup();
    // A gentle 1 nm move in 4 ms: within every limit.
    let plan = quintic(1e-9, 4e-3, 0.05);
    assert!(plan_motion(&plan, &stage, &kin, 1_000.0).is_ok());
    // At 500 Hz it spans 2 periods (< 4): refused naming segment, duration and limit.
    let err = plan_motion(&plan, &stage, &kin, 500.0).unwrap_err();
    let PlanError::TooShort {
        segment,
        duration_s,
        min_duration_s,
        ..
    } = err
    else {
        panic!("expected TooShort, got {err}");
    };
    assert_eq!(segment, 1);
    assert_eq!(duration_s, 4e-3);
    assert!((min_duration_s - MIN_PERIODS_PER_MOVE / 500.0).abs() < 1e-15);
    let msg = err.to_string();
    for key in ["segment 1 (quintic)", "4.000 ms", "8.000 ms", "500 Hz"] {
        assert!(msg.contains(key), "{key:?} missing in {msg}");
    }
    // A dwell shorter than one period is refused as the segment (2 ms at 250 Hz: 4 ms).
    let plan = quintic(1e-9, 0.02, 2e-3);
    let err = plan_motion(&plan, &stage, &kin, 250.0).unwrap_err();
    assert!(
        matches!(err, PlanError::TooShort { segment: 2, .. }),
        "{err}"
    );
    // Exactly four periods is accepted (0.4 ms at 10 kHz, gentle).
    assert!(plan_motion(&quintic(1e-10, 0.4e-3, 0.01), &stage, &kin, 10_000.0).is_ok());
}

#[test]
fn plans_without_motion_are_refused() {
    let (stage, kin) = setup();
    for text in [
        "",
        "name = \"empty\"\n",
        "[[segment]]\ntype = \"dwell\"\nduration_s = 0.1\n",
        "[[segment]]\ntype = \"quintic\"\nto = { x_m = 0.0 }\nduration_s = 0.1\n",
    ] {
        let plan = Plan::from_toml_str(text).unwrap();
        let err = plan_motion(&plan, &stage, &kin, 2_000.0).unwrap_err();
        assert!(matches!(err, PlanError::NoMotion { .. }), "{text:?}: {err}");
        assert!(err.to_string().contains("no motion"), "{err}");
        let cfg = RuntimeConfig::default();
        assert!(matches!(
            prepare(&plan, &stage, &cfg),
            Err(PreflightError::Plan(PlanError::NoMotion { .. }))
        ));
    }
}

#[test]
fn an_unreachable_target_names_the_pose_and_the_leg_not_a_discriminant() {
    let (stage, kin) = setup();
    let err = plan_motion(&quintic(1.0, 0.1, 0.01), &stage, &kin, 2_000.0).unwrap_err();
    let msg = err.to_string();
    assert!(!msg.contains("discriminant"), "{msg}");
    assert!(msg.contains("µm") && msg.contains("segment 1"), "{msg}");
}

#[test]
fn a_plan_too_long_for_the_sampler_blames_its_duration() {
    let (stage, kin) = setup();
    let err = plan_motion(&quintic(1e-6, 0.1, 1e9), &stage, &kin, 10_000.0).unwrap_err();
    assert!(matches!(err, PlanError::TooLong { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("plan lasts") && msg.contains("shorten"),
        "{msg}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// For random quintic plans at random rates, `plan` (stored) and the runtime's preflight
    /// (`demo` and `run`) agree on accept or refuse, with the same error; an accepted plan
    /// stays within every limit when sampled at 200 kHz.
    #[test]
    fn plan_and_preflight_agree_and_accepted_plans_stay_within_limits(
        dx in -60e-6f64..60e-6,
        dy in -30e-6f64..30e-6,
        duration in 1e-4f64..0.05,
        dwell in 1e-4f64..0.02,
        rate in prop::sample::select(vec![20.0, 250.0, 1_000.0, 2_000.0, 2_500.0, 10_000.0]),
    ) {
        let (stage, kin) = setup();
        let plan = Plan::from_toml_str(&format!(
            "[[segment]]\ntype = \"quintic\"\nto = {{ x_m = {dx:e}, y_m = {dy:e} }}\n\
             duration_s = {duration:e}\n[[segment]]\ntype = \"dwell\"\nduration_s = {dwell:e}\n"
        )).unwrap();
        let planned = plan_motion(&plan, &stage, &kin, rate);
        let cfg = RuntimeConfig { rate_hz: rate, ..RuntimeConfig::default() };
        match (&planned, prepare(&plan, &stage, &cfg)) {
            (Ok(_), Err(PreflightError::Plan(e))) => panic!("plan accepts, preflight refuses: {e}"),
            (Err(a), Err(PreflightError::Plan(b))) => prop_assert_eq!(a, &b),
            (Err(a), Ok(_)) => panic!("plan refuses, preflight accepts: {a}"),
            // The preflight may refuse for the bus or the law at this rate, not for the plan.
            _ => {}
        }
        if planned.is_ok() {
            let d = dense_extrema(&plan, &stage, &kin, 2e5);
            for leg in &stage.legs {
                prop_assert!(d[0] <= leg.velocity_limit_m_per_s);
                prop_assert!(d[1] <= leg.drive.max_acceleration_m_per_s2);
                prop_assert!(d[2] >= leg.drive.voltage_min_v && d[3] <= leg.drive.voltage_max_v);
            }
        }
    }
}

/// The sample pass is a check of its own (it also runs where the continuous one did not): a
/// move past the stroke is refused as a stroke limit of the actuator, in metres.
#[test]
fn the_sample_pass_names_a_stroke_violation_as_such() {
    use manipulator::planner::check_each_sample;
    let (stage, kin) = setup();
    // Leg 1 lies along −x: a 60 µm move in x retracts act_1 by 60 µm, past its ±50 µm.
    let sampler = PlanSampler::new(&quintic(60e-6, 0.1, 0.01), 1000.0).unwrap();
    match check_each_sample(&sampler, &stage, &kin, no_extrema(), |_, _| {}) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Stroke, "{inf:?}");
            assert_eq!((inf.axis.as_str(), inf.unit), ("act_1", "m"), "{inf:?}");
            assert!(inf.value < -50e-6 && inf.value > -60e-6, "{inf:?}");
        }
        other => panic!("{other:?}"),
    }
}

/// A segment of exactly one sample period is long enough; half a period is not. At 10 kHz a
/// dwell of 1e-4 s (which in binary is a hair off 1/10 000) must pass, 5e-5 s must not.
#[test]
fn a_segment_of_exactly_one_period_passes_the_rate_check_and_half_of_one_does_not() {
    use manipulator::planner::check_rate;
    let ok = PlanSampler::new(&quintic(1e-6, 1e-2, 1e-4), 10_000.0).unwrap();
    assert!(check_rate(&ok).is_ok(), "{:?}", check_rate(&ok));
    let short = PlanSampler::new(&quintic(1e-6, 1e-2, 5e-5), 10_000.0).unwrap();
    match check_rate(&short) {
        Err(PlanError::TooShort {
            segment,
            duration_s,
            min_duration_s,
            ..
        }) => {
            assert_eq!(segment, 2, "the dwell is the second segment");
            assert_eq!((duration_s, min_duration_s), (5e-5, 1e-4));
        }
        other => panic!("{other:?}"),
    }
}

/// The sample pass on its own refuses the too-fast quintic (10 µm in 0.4 ms) at the sample
/// where act_1 passes its ±33 mm/s: at 20 kHz the 0.2 ms peak of −46.88 mm/s is a sample.
#[test]
fn the_sample_pass_alone_refuses_a_velocity() {
    use manipulator::planner::check_each_sample;
    let (stage, kin) = setup();
    let fast = PlanSampler::new(&quintic(10e-6, 4e-4, 0.05), 20_000.0).unwrap();
    match check_each_sample(&fast, &stage, &kin, no_extrema(), |_, _| {}) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Velocity, "{inf:?}");
            assert_eq!((inf.axis.as_str(), inf.unit), ("act_1", "m/s"), "{inf:?}");
            assert!(inf.value < -0.033 && inf.value > -0.047, "{inf:?}");
        }
        other => panic!("{other:?}"),
    }
}

/// Extrema that let every plan through to the sample pass.
fn no_extrema() -> manipulator::planner::Extrema {
    manipulator::planner::Extrema {
        max_axis_velocity_m_per_s: 0.0,
        max_axis_acceleration_m_per_s2: 0.0,
        stroke_usage_max: 0.0,
        voltage_range_v: (0.0, 0.0),
        notable_times_s: Vec::new(),
    }
}

/// The sample pass on its own refuses an acceleration the velocity limit lets through, and
/// names the allowed range, ± the URDF's limit. A 0.5 µm quintic in x in 50 µs, sampled at
/// 100 kHz: act_1 (along −x) peaks at 1.875 · 0.5 µm / 50 µs = 18.75 mm/s (below 33 mm/s)
/// and at 5.774 · 0.5 µm / (50 µs)² = 1155 m/s² (above 1000); the sample at τ = 0.2 has
/// (60τ − 180τ² + 120τ³) · d / T² = 5.76 · 200 m/s² = 1152 m/s², retracting.
#[test]
fn the_sample_pass_alone_refuses_an_acceleration_and_names_both_limits() {
    use manipulator::planner::check_each_sample;
    let (stage, kin) = setup();
    let sampler = PlanSampler::new(&quintic(0.5e-6, 5e-5, 0.01), 100_000.0).unwrap();
    match check_each_sample(&sampler, &stage, &kin, no_extrema(), |_, _| {}) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Acceleration, "{inf:?}");
            assert_eq!((inf.axis.as_str(), inf.unit), ("act_1", "m/s²"), "{inf:?}");
            assert!(inf.value < -1000.0 && inf.value > -1155.0, "{inf:?}");
            assert_eq!(inf.allowed, (-1000.0, 1000.0), "{inf:?}");
        }
        other => panic!("{other:?}"),
    }
    // The velocity refusal's range is ± 33 mm/s.
    let fast = PlanSampler::new(&quintic(10e-6, 4e-4, 0.05), 20_000.0).unwrap();
    match check_each_sample(&fast, &stage, &kin, no_extrema(), |_, _| {}) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Velocity, "{inf:?}");
            assert_eq!(inf.allowed, (-0.033, 0.033), "{inf:?}");
        }
        other => panic!("{other:?}"),
    }
}

/// The sample pass refuses a voltage above the drive's range. The shipped drives cannot reach
/// it within their stroke and rates, so act_1's maximum is lowered to 25.2 V: at rest (q = 0)
/// it needs its rest voltage, k · 50 µm = 25 V; a slow 1 µm move in −x extends it by 1 µm,
/// k · 51 µm = 25.5 V at the end (velocity and acceleration terms below 2 mV).
#[test]
fn the_sample_pass_refuses_a_voltage_beyond_the_drives_range() {
    use manipulator::planner::check_each_sample;
    let (mut stage, kin) = setup();
    stage.legs[0].drive.voltage_max_v = 25.2;
    let sampler = PlanSampler::new(&quintic(-1e-6, 0.01, 0.01), 1000.0).unwrap();
    match check_each_sample(&sampler, &stage, &kin, no_extrema(), |_, _| {}) {
        Err(PlanError::Infeasible(inf)) => {
            assert_eq!(inf.limit, LimitKind::Voltage, "{inf:?}");
            assert_eq!((inf.axis.as_str(), inf.unit), ("act_1", "V"), "{inf:?}");
            assert!(inf.value > 25.2 && inf.value < 25.51, "{inf:?}");
            assert_eq!(inf.allowed, (-20.0, 25.2), "{inf:?}");
        }
        other => panic!("{other:?}"),
    }
    // Within the range (the shipped 120 V), the same plan passes.
    let (stage, _) = setup();
    assert!(check_each_sample(&sampler, &stage, &kin, no_extrema(), |_, _| {}).is_ok());
}

/// The inverse condition number is taken every 64th sample and at the last one. A 50 ms quintic
/// to (20 µm, −15 µm, 0.5 mrad) at 1 kHz has 51 samples (0 … 50), so only the first (home) and
/// the last (the end pose, farthest from home) are looked at: the reported minimum is the
/// end pose's, the worse of the two, computed here from the kinematics directly.
#[test]
fn the_inverse_condition_is_that_of_home_or_the_end_pose() {
    use manipulator::kinematics::ToolVector;
    use manipulator::planner::check_samples;
    let (stage, kin) = setup();
    let plan = Plan::from_toml_str(
        "name = \"c\"\n[[segment]]\ntype = \"quintic\"\n\
         to = { x_m = 20e-6, y_m = -15e-6, theta_rad = 5e-4 }\nduration_s = 0.05\n",
    )
    .unwrap();
    let sampler = PlanSampler::new(&plan, 1000.0).unwrap();
    assert_eq!(sampler.len(), 51);
    let stats = check_samples(&sampler, &stage, &kin, |_, _| {}).unwrap();
    let at = |p: ToolVector| kin.conditioning(&p).unwrap().inverse_condition;
    let home = at(ToolVector::zeros());
    let end = at(ToolVector::new(20e-6, -15e-6, 5e-4));
    assert!(
        end < home,
        "the end pose is the worse conditioned: {end} vs {home}"
    );
    assert_eq!(stats.inverse_condition_min, end);
}
