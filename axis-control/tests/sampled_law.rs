//! The sampled law's behaviour on a plant simulated independently (fine RK4 of (8), not the
//! law's own discretization).

use axis_control::{
    LawConfig, OutputLimits, OutputStage, Reference, SampledConfig, SampledController, SampledLaw,
};

/// Fine RK4 of m ẍ + b ẋ + k x + w = u over `dt`.
fn plant_step(p: (f64, f64, f64), w: f64, u: f64, x: &mut [f64; 2], dt: f64) {
    let (m, b, k) = p;
    let f = |x: [f64; 2]| [x[1], (u - w - b * x[1] - k * x[0]) / m];
    let n = 400;
    let h = dt / n as f64;
    for _ in 0..n {
        let k1 = f(*x);
        let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]]);
        let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]]);
        let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
        x[0] += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
        x[1] += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
    }
}

/// Runs the law against plant `p` with constant disturbance `w` (V) and a 1 µm step at sample
/// `step_at`; returns the true position at each sample.
fn run(
    cfg: LawConfig,
    s: SampledConfig,
    p: (f64, f64, f64),
    w: f64,
    step_at: usize,
    n: usize,
) -> Vec<f64> {
    let mut law = SampledLaw::new(cfg, s).unwrap();
    let dt = 1.0 / s.rate_hz;
    let lead = law.reference_lead_samples();
    let mut x = [0.0; 2];
    let mut in_flight =
        std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
    let mut xs = Vec::new();
    for i in 0..n {
        xs.push(x[0]);
        let target = if i + lead >= step_at { 1e-6 } else { 0.0 };
        let c = law.step(
            x[0],
            &Reference {
                x: target,
                v: 0.0,
                a: 0.0,
            },
        );
        in_flight.push_back(c.voltage_v);
        let applied = in_flight.pop_front().unwrap();
        plant_step(p, w, applied - cfg.bias_v, &mut x, dt);
    }
    xs
}

#[test]
fn on_the_design_model_the_error_follows_the_discrete_target_performance() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let law = SampledLaw::new(cfg, s).unwrap();
    let k_c = law.centred_stiffness();
    let (b1, b0) = law.target_coefficients();
    // Hand values at 2 kHz: k_c = (4e5² − 2e5²)/4e5 = 3e5; p = e^{−1256.64/2000}; β₁ = 2p, β₀ = p².
    assert!((k_c - 3e5).abs() < 1e-6);
    let p = (-1256.64f64 / 2000.0).exp();
    assert!((b1 - 2.0 * p).abs() < 1e-12 && (b0 - p * p).abs() < 1e-12);
    let xs = run(
        cfg,
        s,
        (cfg.estimate.m, cfg.estimate.b, k_c),
        -5.0,
        400,
        480,
    );
    let e: Vec<f64> = xs
        .iter()
        .enumerate()
        .map(|(i, x)| x - if i >= 400 { 1e-6 } else { 0.0 })
        .collect();
    // Before the step the disturbance is learnt: at rest to well under a nanometre.
    assert!(
        e[300..400].iter().all(|v| v.abs() < 1e-12),
        "rest before the step: {:e}",
        e[399]
    );
    // After the step the residual of the target polynomial, σ_n = e_n − β₁ e_{n−1} + β₀ e_{n−2},
    // vanishes: the error decays with the target's poles.
    for n in 403..480 {
        let sigma = e[n] - b1 * e[n - 1] + b0 * e[n - 2];
        assert!(sigma.abs() < 1e-11, "σ_{n} = {sigma:e}");
    }
    assert!(e[479].abs() < 1e-12);
}

#[test]
fn at_every_vertex_of_the_bounds_a_constant_disturbance_is_rejected() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let (e, b) = (cfg.estimate, cfg.bounds);
    for m in [e.m - b.dm, e.m + b.dm] {
        for k in [e.k - b.dk, e.k + b.dk] {
            for bb in [e.b - b.db, e.b + b.db] {
                let xs = run(cfg, s, (m, bb, k), 12.0, 200, 2000);
                let last = (xs[1999] - 1e-6).abs();
                assert!(last < 1e-12, "m {m} b {bb} k {k}: error {last:e}");
            }
        }
    }
}

#[test]
fn output_stage_clamps_and_slew_limits_by_hand() {
    let lim = OutputLimits {
        v_min: -10.0,
        v_max: 100.0,
        slew_v_per_s: 1000.0,
    };
    let mut o = OutputStage::new(lim, 1e-3, 0.0);
    // 1000 V/s over 1 ms: at most 1 V per sample.
    assert_eq!(o.apply(50.0), (1.0, true));
    assert_eq!(o.apply(1.5), (1.5, false));
    assert_eq!(o.apply(f64::NAN), (0.5, true));
    let mut o = OutputStage::new(
        OutputLimits {
            slew_v_per_s: 1e9,
            ..lim
        },
        1e-3,
        0.0,
    );
    assert_eq!(o.apply(500.0), (100.0, true));
    assert_eq!(o.apply(-500.0), (-10.0, true));
}

#[test]
fn the_hysteresis_slope_bound_widens_the_centred_and_checked_stiffness() {
    use axis_control::stability::plants_to_check;
    let s = SampledConfig::default();
    // Table I: k̂ = 4e5, δk = 2e5. Without a slope bound, k_c = (k̂² − δk²)/k̂ = 3e5 V/m.
    let cfg0 = LawConfig::default();
    let law0 = SampledLaw::new(cfg0, s).unwrap();
    assert!((law0.centred_stiffness() - 3.0e5).abs() < 1e-6);
    // δv_h′ = 3.6e5 V/m: the range is [2e5, 9.6e5] and k_c its harmonic mean,
    // 2 · 2e5 · 9.6e5 / 1.16e6 = 331,034.48 V/m.
    let mut cfg = cfg0;
    cfg.bounds.dvh_slope = 3.6e5;
    assert_eq!(cfg.bounds.stiffness_range(cfg.estimate.k), (2.0e5, 9.6e5));
    let law = SampledLaw::new(cfg, s).unwrap();
    assert!((law.centred_stiffness() - 331_034.482_758_6).abs() < 1e-3);
    let ks: Vec<f64> = plants_to_check(&cfg)
        .iter()
        .skip(1)
        .map(|(p, _)| p.k)
        .collect();
    assert!(ks.iter().all(|k| *k == 2.0e5 || *k == 9.6e5), "{ks:?}");
    assert_eq!(ks.iter().filter(|k| **k == 9.6e5).count(), 4);
    // A negative slope bound is refused, naming the field.
    cfg.bounds.dvh_slope = -1.0;
    let err = SampledLaw::new(cfg, s).unwrap_err().to_string();
    assert!(err.contains("bounds.dvh_slope"), "{err}");
    // On the stiffest plant the bounds admit, the widened law still rejects a constant
    // disturbance (plant simulated independently).
    cfg.bounds.dvh_slope = 3.6e5;
    for m in [
        cfg.estimate.m - cfg.bounds.dm,
        cfg.estimate.m + cfg.bounds.dm,
    ] {
        let xs = run(cfg, s, (m, cfg.estimate.b, 9.6e5), 12.0, 200, 2000);
        let last = (xs[1999] - 1e-6).abs();
        assert!(last < 1e-12, "m {m}: error {last:e}");
    }
}

#[test]
fn a_loop_started_from_a_held_axis_takes_over_without_a_bump() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let dt = 1.0 / s.rate_hz;
    // The true plant is 30 % stiffer than k̂ and holds y0 = 10 µm under u0 = k·y0 above the bias.
    let p = (cfg.estimate.m, cfg.estimate.b, 1.3 * cfg.estimate.k);
    let y0 = 10e-6;
    let u0 = cfg.bias_v + p.2 * y0;
    let hold = |law: &mut SampledLaw, x: &mut [f64; 2], target: f64, n: usize| {
        let mut in_flight = std::collections::VecDeque::from(vec![u0; s.transport_delay_samples]);
        let mut worst = (0.0f64, 0.0f64);
        for _ in 0..n {
            let r = Reference {
                x: target,
                v: 0.0,
                a: 0.0,
            };
            let c = law.step(x[0], &r);
            worst = (
                worst.0.max((c.voltage_v - u0).abs()),
                worst.1.max((x[0] - target).abs()),
            );
            in_flight.push_back(c.voltage_v);
            plant_step(p, 0.0, in_flight.pop_front().unwrap() - cfg.bias_v, x, dt);
        }
        worst
    };
    let mut x = [y0, 0.0];
    let mut law = SampledLaw::new(cfg, s).unwrap();
    law.start_from_hold(y0, u0);
    let (dv, dx) = hold(&mut law, &mut x, y0, 200);
    assert!(dv < 1e-9, "command moved by {dv} V");
    assert!(dx < 1e-15, "axis moved by {dx} m");
    // From power-up state the same takeover kicks the axis: the first command is the bias.
    let mut x = [y0, 0.0];
    let mut cold = SampledLaw::new(cfg, s).unwrap();
    let (dv_cold, dx_cold) = hold(&mut cold, &mut x, y0, 200);
    assert!(dv_cold > 1.0 && dx_cold > 1e-6, "{dv_cold} V, {dx_cold} m");
    // After the bumpless takeover the loop still tracks: a move to 0 settles.
    let mut x = [y0, 0.0];
    law.start_from_hold(y0, u0);
    hold(&mut law, &mut x, 0.0, 1500);
    assert!(x[0].abs() < 1e-12, "settled at {:e} m", x[0]);
}

/// The σ a step reports is the discrete target polynomial of the errors at its measurement
/// instant, σ_n = e_n − β₁ e_{n−1} + β₀ e_{n−2} (the errors of the true positions: on the
/// design model the observer's posterior is the truth once the disturbance is learnt, and it
/// knows the limited command that was applied). Across a 1 µm step that a 100 V/s slew limit
/// (0.05 V a sample; the step needs k_c · 1 µm = 0.3 V) keeps the law from following at
/// once, so σ is of the order of the step for several samples.
#[test]
fn the_reported_sigma_is_the_target_polynomial_of_the_errors() {
    let mut cfg = LawConfig::default();
    cfg.limits.slew_v_per_s = 100.0;
    let s = SampledConfig::default();
    let mut law = SampledLaw::new(cfg, s).unwrap();
    let (b1, b0) = law.target_coefficients();
    let k_c = law.centred_stiffness();
    let dt = 1.0 / s.rate_hz;
    let lead = law.reference_lead_samples();
    let target = |j: usize| if j >= 400 { 1e-6 } else { 0.0 };
    let mut x = [0.0; 2];
    let mut in_flight =
        std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
    let (mut xs, mut sigmas) = (Vec::new(), Vec::new());
    for i in 0..480 {
        xs.push(x[0]);
        let c = law.step(
            x[0],
            &Reference {
                x: target(i + lead),
                v: 0.0,
                a: 0.0,
            },
        );
        sigmas.push(c.sigma);
        in_flight.push_back(c.voltage_v);
        let applied = in_flight.pop_front().unwrap();
        plant_step(
            (cfg.estimate.m, cfg.estimate.b, k_c),
            -5.0,
            applied - cfg.bias_v,
            &mut x,
            dt,
        );
    }
    let e = |j: usize| xs[j] - target(j);
    let mut largest = 0.0f64;
    for (n, &reported) in sigmas.iter().enumerate().skip(300) {
        let want = e(n) - b1 * e(n - 1) + b0 * e(n - 2);
        largest = largest.max(want.abs());
        assert!(
            (reported - want).abs() < 1e-12,
            "σ_{n}: reported {reported:e}, from the errors {want:e}"
        );
    }
    // The slewing step makes |σ| reach 0.83 µm (measured 8.33e-7 m): the comparison is not
    // of two zeros.
    assert!(largest > 8e-7, "{largest:e}");
}

/// The law keeps the configurations it was built with (both differ from the defaults here).
#[test]
fn the_law_keeps_the_configurations_it_was_built_with() {
    let cfg = LawConfig {
        ks: 750.0,
        ..LawConfig::default()
    };
    let s = SampledConfig {
        rate_hz: 4000.0,
        ..SampledConfig::default()
    };
    let law = SampledLaw::new(cfg, s).unwrap();
    assert_eq!(law.law_config(), &cfg);
    assert_eq!(law.config(), &s);
}

/// The slew-limited 1 µm step of the σ test above, with law `cfg`: each step's σ and whether
/// its command was limited.
fn slewing_step(cfg: LawConfig) -> Vec<(f64, bool)> {
    let s = SampledConfig::default();
    let mut law = SampledLaw::new(cfg, s).unwrap();
    let k_c = law.centred_stiffness();
    let dt = 1.0 / s.rate_hz;
    let lead = law.reference_lead_samples();
    let target = |j: usize| if j >= 400 { 1e-6 } else { 0.0 };
    let mut x = [0.0; 2];
    let mut in_flight =
        std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
    let mut out = Vec::new();
    for i in 0..480 {
        let c = law.step(
            x[0],
            &Reference {
                x: target(i + lead),
                v: 0.0,
                a: 0.0,
            },
        );
        out.push((c.sigma, c.limited));
        in_flight.push_back(c.voltage_v);
        let applied = in_flight.pop_front().unwrap();
        plant_step(
            (cfg.estimate.m, cfg.estimate.b, k_c),
            -5.0,
            applied - cfg.bias_v,
            &mut x,
            dt,
        );
    }
    out
}

/// With k_s = m̂ ln 2 / T the law's reaching factor λ = e^(−k_s T / m̂) is exactly ½ (the
/// shipped k_s makes it e^(−625)): once the slew limit lets go, σ halves every sample,
/// σ_{n+1} = ½ σ_n, from the predicted σ at n + D (the transport delay) onward.
#[test]
fn with_lambda_one_half_sigma_halves_each_sample_once_the_slew_ends() {
    let mut cfg = LawConfig::default();
    cfg.limits.slew_v_per_s = 100.0;
    cfg.ks = cfg.estimate.m * std::f64::consts::LN_2 * SampledConfig::default().rate_hz;
    let run = slewing_step(cfg);
    let last_limited = run.iter().rposition(|&(_, limited)| limited).unwrap();
    // The delay chain (D = 1) flushes one sample after the last limited command.
    let start = last_limited + 2;
    let mut checked = 0;
    for n in start..start + 12 {
        let (now, next) = (run[n].0, run[n + 1].0);
        assert!(now.abs() > 1e-13, "σ_{n} = {now:e} is too small to compare");
        assert!(
            (next / now - 0.5).abs() < 1e-6,
            "σ_{}/σ_{n} = {}",
            n + 1,
            next / now
        );
        checked += 1;
    }
    assert_eq!(checked, 12);
    // With the shipped k_s the same σ is gone one sample later (λ ≈ e^(−625); measured
    // |σ| ≈ 1e-20 m from last_limited + 3 on, against 1.7e-9 m at + 2).
    let mut shipped = LawConfig::default();
    shipped.limits.slew_v_per_s = 100.0;
    let run = slewing_step(shipped);
    let last_limited = run.iter().rposition(|&(_, limited)| limited).unwrap();
    for (n, &(sigma, _)) in run.iter().enumerate().skip(last_limited + 3).take(10) {
        assert!(sigma.abs() < 1e-18, "σ_{n} = {sigma:e}");
    }
}

/// `reset` returns a law that has run to the state of a fresh one: the same inputs give the
/// same commands, bit for bit.
#[test]
fn reset_returns_the_law_to_its_fresh_state() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let inputs: Vec<(f64, f64)> = (0..200)
        .map(|i| {
            let t = f64::from(i) * 5e-4;
            (1e-6 * (30.0 * t).sin(), 1.2e-6 * (30.0 * t + 0.1).sin())
        })
        .collect();
    // Whole commands: the voltage, and σ, which also reads the compensator's memory.
    let commands = |law: &mut SampledLaw| -> Vec<axis_control::Command> {
        inputs
            .iter()
            .map(|&(y, xd)| {
                law.step(
                    y,
                    &Reference {
                        x: xd,
                        v: 0.0,
                        a: 0.0,
                    },
                )
            })
            .collect()
    };
    let mut fresh = SampledLaw::new(cfg, s).unwrap();
    let want = commands(&mut fresh);
    let mut used = SampledLaw::new(cfg, s).unwrap();
    let first = commands(&mut used);
    assert_eq!(first, want);
    // Run on, so the state differs, then reset.
    let _ = commands(&mut used);
    used.reset();
    assert_eq!(commands(&mut used), want);
}

/// A disturbance that ramps (100 V/s: the observer's model holds w and its rate ẇ) is
/// compensated with its mean over the next interval, w + ½ ẇ T: on the design model the rest
/// error goes to zero. Taking w − ½ ẇ T instead would leave ẇ T / k_c = 100 · 5e-4 / 3e5 ≈
/// 0.17 nm. The plant integrates the ramp continuously (RK4 with w(t) inside each step); over
/// 0.2 s w goes from −10 V to +10 V, inside the hysteresis bound δv_h = 20 V that the
/// estimate is confined to, and the command inside its 0–35 V range.
#[test]
fn a_ramping_disturbance_is_compensated_with_its_mean_over_the_interval() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let mut law = SampledLaw::new(cfg, s).unwrap();
    let k_c = law.centred_stiffness();
    let (m, b) = (cfg.estimate.m, cfg.estimate.b);
    let dt = 1.0 / s.rate_hz;
    let rate_v_per_s = 100.0;
    let mut x = [0.0f64; 2];
    let mut t = 0.0f64;
    let mut in_flight =
        std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
    let mut errors = Vec::new();
    for _ in 0..400 {
        errors.push(x[0]);
        let c = law.step(
            x[0],
            &Reference {
                x: 0.0,
                v: 0.0,
                a: 0.0,
            },
        );
        in_flight.push_back(c.voltage_v);
        let u = in_flight.pop_front().unwrap() - cfg.bias_v;
        let f = |tau: f64, x: [f64; 2]| {
            let w = -10.0 + rate_v_per_s * tau;
            [x[1], (u - w - b * x[1] - k_c * x[0]) / m]
        };
        let n = 400;
        let h = dt / f64::from(n);
        for i in 0..n {
            let tau = t + f64::from(i) * h;
            let k1 = f(tau, x);
            let k2 = f(
                tau + 0.5 * h,
                [x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]],
            );
            let k3 = f(
                tau + 0.5 * h,
                [x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]],
            );
            let k4 = f(tau + h, [x[0] + h * k3[0], x[1] + h * k3[1]]);
            x[0] += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            x[1] += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        }
        t += dt;
    }
    let worst = errors[250..].iter().fold(0.0f64, |a, e| a.max(e.abs()));
    assert!(
        worst < 2e-12,
        "rest error under a 100 V/s disturbance ramp: {worst:e} m"
    );
}

/// At the largest delay the configuration takes (8 samples: 5 of transport, 3 of sensor;
/// 9 is refused), the law still runs its whole prediction chain: on the design model, with
/// the plant's measurement and command delayed as configured, a 1 µm step settles to the
/// reference (the predictor makes the delays exact).
#[test]
fn the_largest_delay_accepted_runs_its_whole_prediction_chain() {
    let cfg = LawConfig::default();
    let s = SampledConfig {
        transport_delay_samples: 5,
        sensor_delay_samples: 3,
        ..SampledConfig::default()
    };
    let too_long = SampledConfig {
        sensor_delay_samples: 4,
        ..s
    };
    assert!(SampledLaw::new(cfg, too_long).is_err());
    let mut law = SampledLaw::new(cfg, s).unwrap();
    let k_c = law.centred_stiffness();
    let dt = 1.0 / s.rate_hz;
    let lead = law.reference_lead_samples();
    let target = |j: usize| if j >= 400 { 1e-6 } else { 0.0 };
    let mut x = [0.0f64; 2];
    let mut commands =
        std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
    let mut measured = std::collections::VecDeque::from(vec![0.0; s.sensor_delay_samples]);
    let mut xs = Vec::new();
    for i in 0..900 {
        xs.push(x[0]);
        measured.push_back(x[0]);
        let y = measured.pop_front().unwrap();
        let c = law.step(
            y,
            &Reference {
                x: target(i + lead),
                v: 0.0,
                a: 0.0,
            },
        );
        assert!(c.voltage_v.is_finite());
        commands.push_back(c.voltage_v);
        let applied = commands.pop_front().unwrap();
        plant_step(
            (cfg.estimate.m, cfg.estimate.b, k_c),
            -5.0,
            applied - cfg.bias_v,
            &mut x,
            dt,
        );
    }
    let rest = xs[800..]
        .iter()
        .fold(0.0f64, |a, x| a.max((x - 1e-6).abs()));
    assert!(
        rest < 1e-12,
        "rest error after the step at 8 samples of delay: {rest:e} m"
    );
}

/// The disturbance estimate is confined to the bound (12), δv_h + δk|x| + δb|ẋ| + δm|ẍ_d|
/// (here with x ≈ 0 and at rest: δv_h + δm|ẍ_d|). A constant 21 V disturbance is beyond δv_h =
/// 20 V: with ẍ_d = 0 the estimate is held at the bound and a micrometre rest error remains;
/// with the reference's ẍ_d = 10⁴ m/s² (the law reads ẍ_d only in this bound) the
/// bound is 20 + 2·10⁻⁴·10⁴ = 22 V and the disturbance is compensated to < 1 pm.
#[test]
fn the_disturbance_bound_widens_with_the_reference_acceleration() {
    let cfg = LawConfig::default();
    let s = SampledConfig::default();
    let rest_error = |a: f64| {
        let mut law = SampledLaw::new(cfg, s).unwrap();
        let k_c = law.centred_stiffness();
        let mut x = [0.0f64; 2];
        let mut in_flight =
            std::collections::VecDeque::from(vec![cfg.bias_v; s.transport_delay_samples]);
        for _ in 0..600 {
            let c = law.step(x[0], &Reference { x: 0.0, v: 0.0, a });
            in_flight.push_back(c.voltage_v);
            let applied = in_flight.pop_front().unwrap();
            plant_step(
                (cfg.estimate.m, cfg.estimate.b, k_c),
                21.0,
                applied - cfg.bias_v,
                &mut x,
                1.0 / s.rate_hz,
            );
        }
        (x[0], k_c)
    };
    let (held, k_c) = rest_error(0.0);
    // 1 V beyond δv_h: the plant settles below the reference, by less than 1 V / k_c = 3.3 µm
    // because the bound's δk|x| term takes part of the volt back (measured −2.74 µm).
    assert!(
        held < -2e-6 && held > -1.0 / k_c,
        "with ẍ_d = 0: {held:e} m"
    );
    let (compensated, _) = rest_error(1e4);
    assert!(
        compensated.abs() < 1e-12,
        "with ẍ_d = 1e4 m/s²: {compensated:e} m"
    );
}
