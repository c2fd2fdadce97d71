//! The checks before motion refuse with the limit, the value and the axis.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use manipulator::kinematics::PlanarKinematics;
use manipulator::planner::{Plan, PlanError, plan_motion};
use manipulator::runtime::{
    BusLayout, DEFAULT_JERK_PSD, LawDefaults, PreflightError, RuntimeConfig, Sampling, prepare,
};
use manipulator::stage::PlanarStage;

const SHORT: &str = r#"
name = "short"
[[segment]]
type = "quintic"
to = { x_m = 5e-6 }
duration_s = 0.02
"#;

#[test]
fn an_infeasible_plan_is_refused_naming_limit_axis_and_value() {
    let stage = PlanarStage::shipped().unwrap();
    // 5 mm is far beyond any axis's stroke.
    let plan = Plan::from_toml_str(
        "[[segment]]\ntype = \"quintic\"\nto = { x_m = 5e-3 }\nduration_s = 0.02\n",
    )
    .unwrap();
    let cfg = RuntimeConfig {
        rate_hz: 1000.0,
        ..RuntimeConfig::default()
    };
    let err = prepare(&plan, &stage, &cfg).unwrap_err();
    let PreflightError::Plan(PlanError::Infeasible(inf)) = &err else {
        panic!("expected an infeasible plan, got {err}");
    };
    let msg = err.to_string();
    assert!(msg.contains(&format!("{} limit", inf.limit)), "{msg}");
    assert!(msg.contains(&inf.axis), "{msg}");
    // The streaming check refuses exactly as the storing planner does.
    let kin = PlanarKinematics::new(&stage);
    let stored = plan_motion(&plan, &stage, &kin, cfg.rate_hz).unwrap_err();
    assert_eq!(stored, PlanError::Infeasible(inf.clone()));
}

#[test]
fn references_computed_per_cycle_equal_the_stored_plan_bit_for_bit() {
    let stage = PlanarStage::shipped().unwrap();
    let kin = PlanarKinematics::new(&stage);
    let plan = Plan::from_toml_str(include_str!("../../models/plans/spiral_25um.toml")).unwrap();
    let cfg = RuntimeConfig::default();
    let prep = prepare(&plan, &stage, &cfg).unwrap();
    let m = plan_motion(&plan, &stage, &kin, cfg.rate_hz).unwrap();
    let n = m.axes.q.len();
    assert_eq!(prep.motion.stats, m.stats);
    for k in 0..prep.total_cycles() + 3 {
        let i = (k as usize).min(n - 1);
        let held = k as usize >= n;
        let refs = prep.axis_references(k);
        for (axis, r) in refs.iter().enumerate() {
            let (v, a) = if held {
                (0.0, 0.0)
            } else {
                (m.axes.qd[i][axis], m.axes.qdd[i][axis])
            };
            let want = [m.axes.q[i][axis], v, a].map(f64::to_bits);
            assert_eq!(
                [r.x, r.v, r.a].map(f64::to_bits),
                want,
                "cycle {k} axis {axis}"
            );
            assert_eq!(prep.axis_reference(axis, k), *r);
        }
        let p = m.tool.pose[i];
        assert_eq!(prep.tool_reference(k), [p.x, p.y, p.z]);
    }
}

#[test]
fn bus_load_is_refused_with_the_numbers() {
    let stage = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT).unwrap();
    // 3 axes, classical CAN at 1 Mbit/s: the bus budget (README: 1183 Hz) tops out
    // near 1.2 kHz.
    let cfg = RuntimeConfig {
        rate_hz: 2000.0,
        bitrate_bps: 1e6,
        layout: BusLayout::Classical,
        ..RuntimeConfig::default()
    };
    let err = prepare(&plan, &stage, &cfg).unwrap_err();
    let PreflightError::BusLoad {
        load_percent,
        max_rate_hz,
        ..
    } = err
    else {
        panic!("expected a bus-load refusal, got {err}");
    };
    assert!((1100.0..1300.0).contains(&max_rate_hz), "{max_rate_hz}");
    assert!((load_percent - 2000.0 / max_rate_hz * 100.0).abs() < 1e-6);
    let msg = err.to_string();
    assert!(
        msg.contains("2000 Hz") && msg.contains("1000000 bit/s"),
        "{msg}"
    );
    // CAN FD packed frames carry the same cycle at 2 kHz.
    let fd = RuntimeConfig {
        layout: BusLayout::Fd {
            data_bitrate_bps: 5e6,
        },
        ..cfg
    };
    assert!(prepare(&plan, &stage, &fd).is_ok());
}

#[test]
fn an_unstable_rate_is_refused_naming_the_condition_and_the_axis() {
    let stage = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT).unwrap();
    // The default law (jerk density 20 V²/s³, 300 Hz target) is stable at 2 kHz but not at
    // 1 kHz, where classical CAN fits.
    let cfg = RuntimeConfig {
        rate_hz: 1000.0,
        layout: BusLayout::Classical,
        ..RuntimeConfig::default()
    };
    assert_eq!(cfg.sampling.disturbance_jerk_psd, DEFAULT_JERK_PSD);
    let err = prepare(&plan, &stage, &cfg).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, PreflightError::Unstable { .. }), "{msg}");
    assert!(
        msg.contains(&format!("axis `{}`", stage.legs[0].actuator)),
        "{msg}"
    );
    assert!(msg.contains("spectral radius"), "{msg}");
    assert!(msg.contains("1000 Hz"), "{msg}");
}

#[test]
fn the_law_comes_from_the_urdf_constants_with_the_documented_proportions() {
    let stage = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT).unwrap();
    let cfg = RuntimeConfig {
        rate_hz: 2000.0,
        ..RuntimeConfig::default()
    };
    let prep = prepare(&plan, &stage, &cfg).unwrap();
    assert!(
        prepare(&plan, &stage, &RuntimeConfig::default()).is_ok(),
        "the defaults run"
    );
    // The shipped URDF: k = 5e5 V/m, b = 20 V·s/m, m = 5e-4 V·s²/m, x0 = 50 µm, −20..120 V.
    for law in &prep.laws {
        assert_eq!(law.estimate.k, 5.0e5);
        assert_eq!(law.estimate.b, 20.0);
        assert_eq!(law.estimate.m, 5.0e-4);
        // ±30 % on the constants, Table I's δv_h, a hysteresis slope of 0.9 k̂.
        assert!((law.bounds.dk - 1.5e5).abs() < 1e-6);
        assert!((law.bounds.db - 6.0).abs() < 1e-12);
        assert!((law.bounds.dm - 1.5e-4).abs() < 1e-15);
        assert_eq!(law.bounds.dvh, 20.0);
        assert!((law.bounds.dvh_slope - 4.5e5).abs() < 1e-6);
        assert!((law.target.omega_n_rad_s - 2.0 * std::f64::consts::PI * 300.0).abs() < 1e-9);
        assert!((law.bias_v - 25.0).abs() < 1e-9);
        assert_eq!((law.limits.v_min, law.limits.v_max), (-20.0, 120.0));
        assert!((law.ks - 500.0 / 4e-4 * 5e-4).abs() < 1e-9);
    }
    assert_eq!(LawDefaults::default().dk_fraction, 0.3);
    assert!(prep.stability_radius.iter().all(|r| *r < 1.0));
}

#[test]
fn invalid_settings_are_refused() {
    let stage = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT).unwrap();
    let cfg = RuntimeConfig {
        rate_hz: 1000.0,
        max_tracking_error_m: -1.0,
        ..RuntimeConfig::default()
    };
    let msg = prepare(&plan, &stage, &cfg).unwrap_err().to_string();
    assert!(msg.contains("max_tracking_error_m = -1"), "{msg}");
}

#[test]
fn missed_readings_ridden_through_fit_the_cycle_number() {
    let stage = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT).unwrap();
    let with = |n| RuntimeConfig {
        max_consecutive_missed: n,
        ..RuntimeConfig::default()
    };
    // 126 + 1 = 127 cycles: the most an i8 distance between 8-bit cycle numbers reaches.
    if let Err(e) = prepare(&plan, &stage, &with(126)) {
        panic!("126 refused: {e}");
    }
    let msg = prepare(&plan, &stage, &with(127)).unwrap_err().to_string();
    assert!(
        msg.contains("max_consecutive_missed = 127") && msg.contains("<= 126"),
        "{msg}"
    );
}

#[test]
fn moving_and_rest_follow_the_reference() {
    use manipulator::runtime::Phase;
    let stage = PlanarStage::shipped().unwrap();
    // 1 kHz: quintic 0–20 ms, dwell 20 ms (20–40), quintic 40–60 ms, then the 100 ms hold.
    let plan = Plan::from_toml_str(
        "[[segment]]\ntype = \"quintic\"\nto = { x_m = 5e-6 }\nduration_s = 0.02\n\
         [[segment]]\ntype = \"dwell\"\nduration_s = 0.02\n\
         [[segment]]\ntype = \"quintic\"\nto = { x_m = 0.0 }\nduration_s = 0.02\n",
    )
    .unwrap();
    let mut cfg = RuntimeConfig {
        rate_hz: 1000.0,
        layout: BusLayout::Classical,
        sampling: Sampling {
            disturbance_jerk_psd: 1.0,
            ..Sampling::default()
        },
        ..RuntimeConfig::default()
    };
    cfg.law.target.omega_n_rad_s = 2.0 * std::f64::consts::PI * 250.0;
    let prep = prepare(&plan, &stage, &cfg).unwrap();
    assert_eq!(prep.total_cycles(), 61 + 100);
    let count = |p: Phase, r: std::ops::Range<u64>| r.filter(|&k| prep.phase(k) == p).count();
    // Inside the moves the reference velocity is non-zero (its ends are at rest).
    assert_eq!(count(Phase::Moving, 1..20), 19);
    assert_eq!(count(Phase::Moving, 41..60), 19);
    assert_eq!(prep.phase(0), Phase::Settling);
    // The 20 ms dwell (samples 20–40 stationary) is shorter than twice the 50 ms window:
    // its second half is at rest.
    assert_eq!(count(Phase::Rest, 20..41), 10);
    assert_eq!(count(Phase::Rest, 31..41), 10);
    // The final stretch (60 ms of plan end + 100 ms hold = samples 60–160): the last 50.
    assert_eq!(count(Phase::Rest, 60..161), 50);
    assert_eq!(count(Phase::Rest, 111..161), 50);
}
