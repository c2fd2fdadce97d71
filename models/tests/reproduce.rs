//! The reproduction against the paper's claims (Section VII) and the sampled law against its
//! goals at CAN rates.

use models::reproduce::{LawKind, RunSettings, run};
use models::scenario::Scenario;

#[test]
fn continuous_law_reproduces_the_papers_claims() {
    let s = Scenario::liaw2005().unwrap();
    let o = run(&s, LawKind::Continuous, RunSettings::default()).unwrap();
    let m = &o.summary;
    // "the position tracking error was confined within 1 µm during motion ... over 50 µm"
    assert!(
        m.moving_max_abs_error_m.unwrap() < 1e-6,
        "moving max {}",
        m.moving_max_abs_error_m.unwrap()
    );
    // "the steady-state error was almost zero": below 2 % of the 1 µm bound.
    assert!(
        m.rest_max_abs_error_m.unwrap() < 2e-8,
        "rest max {}",
        m.rest_max_abs_error_m.unwrap()
    );
    // "v_h fluctuated from approximately −10 V to 6 V"
    assert!(
        m.v_h_min_v > -10.0 && m.v_h_min_v < -9.0,
        "v_h min {}",
        m.v_h_min_v
    );
    assert!(
        m.v_h_max_v > 5.5 && m.v_h_max_v < 6.5,
        "v_h max {}",
        m.v_h_max_v
    );
    // "v_in ranged from 0 to 35 V"
    assert!(
        m.v_in_min_v > -0.5 && m.v_in_min_v < 0.5,
        "v_in min {}",
        m.v_in_min_v
    );
    assert!(
        m.v_in_max_v > 34.0 && m.v_in_max_v < 36.0,
        "v_in max {}",
        m.v_in_max_v
    );
    // The actuator reaches 50 µm.
    let top = o.rows.iter().map(|r| r.x).fold(0.0, f64::max);
    assert!((top - 50e-6).abs() < 1e-6);
}

#[test]
fn zoh_at_10_khz_is_refused_before_simulating() {
    let s = Scenario::liaw2005().unwrap();
    let err = run(
        &s,
        LawKind::Zoh,
        RunSettings {
            rate_hz: Some(10_000.0),
            ..RunSettings::default()
        },
    )
    .unwrap_err();
    // the error and its causes, as the CLI prints them
    let mut msg = err.to_string();
    let mut cause = std::error::Error::source(&err);
    while let Some(c) = cause {
        msg += &format!(": {c}");
        cause = c.source();
    }
    assert!(
        msg.contains("refused before simulating") && msg.contains("T*(ks + d/Delta)/m_hat < 2"),
        "{msg}"
    );
}

#[test]
fn sampled_law_meets_its_goals_at_2_and_5_khz() {
    let s = Scenario::liaw2005().unwrap();
    for (rate, moving_goal) in [(2000.0, 200e-9), (5000.0, 50e-9)] {
        let settings = RunSettings {
            rate_hz: Some(rate),
            delay_samples: Some(1),
            noise_m: Some(5e-11),
        };
        let o = run(&s, LawKind::Sampled, settings).unwrap();
        let m = &o.summary;
        assert!(
            m.moving_max_abs_error_m.unwrap() <= moving_goal,
            "{rate} Hz moving max {}",
            m.moving_max_abs_error_m.unwrap()
        );
        assert!(
            m.rest_max_abs_error_m.unwrap() <= 0.5e-9,
            "{rate} Hz rest max {}",
            m.rest_max_abs_error_m.unwrap()
        );
        assert!(
            m.voltage_within_limits,
            "{rate} Hz voltage {}..{}",
            m.v_in_min_v, m.v_in_max_v
        );
    }
}

#[test]
fn sampled_law_predicts_over_a_sensor_delay_too() {
    // One sample of sensor delay on top of the transport delay: the law predicts over both.
    let mut s = Scenario::liaw2005().unwrap();
    s.sensor.delay_samples = 1;
    s.sampled.sensor_delay_samples = 1;
    let settings = RunSettings {
        rate_hz: Some(5000.0),
        delay_samples: Some(1),
        noise_m: Some(5e-11),
    };
    let m = run(&s, LawKind::Sampled, settings).unwrap().summary;
    assert!(
        m.moving_max_abs_error_m.unwrap() < 100e-9,
        "moving max {}",
        m.moving_max_abs_error_m.unwrap()
    );
    assert!(
        m.rest_max_abs_error_m.unwrap() < 0.5e-9,
        "rest max {}",
        m.rest_max_abs_error_m.unwrap()
    );
    // A law told the wrong sensor delay is refused before anything runs.
    s.sampled.sensor_delay_samples = 0;
    let err = run(&s, LawKind::Sampled, settings).unwrap_err().to_string();
    assert!(
        err.contains("sampled.sensor_delay_samples = 0 differs from sensor.delay_samples = 1"),
        "{err}"
    );
}
