//! The product's sampled-data sliding-mode law, for 1–20 kHz loops with a transport delay and
//! position-only measurement.
//!
//! # Why not just sample (29)
//! Inside its boundary layer the paper's law makes σ a first-order loop with pole
//! −(k_s + d/Δ)/m ≈ −1.4e6 rad/s (Table I). Held over a period T it is stable only while
//! T (k_s + d/Δ)/m̂ < 2, i.e. above ~1 MHz. CAN loops run at 1–10 kHz, where the plant itself
//! (ω ≈ 31,600 rad/s, ζ ≈ 0.63) settles within one period. The law below is designed in
//! discrete time instead, keeping the paper's structure.
//!
//! # The law, per sample n
//! The command computed at n is applied over [(n+D)T, (n+D+1)T) (D = transport delay, ≥ 0);
//! the reading that arrives at n is x((n−S)T) (S = sensor delay).
//!
//! 1. **Model.** The exact ZOH discretization of (8) with the estimates m̂, b̂ and a
//!    *gain-centred* stiffness k_c = 2 k_lo k_hi / (k_lo + k_hi), the harmonic mean of the ends
//!    of the incremental-stiffness range [k_lo, k_hi] = [k̂ − δk, k̂ + δk + δv_h′] the bounds
//!    admit ([`crate::Bounds::stiffness_range`]; with δv_h′ = 0 this is (k̂² − δk²)/k̂). The true
//!    static gain 1/k over the nominal 1/k_c then lies in [k_c/k_hi, k_c/k_lo], whose ends sum
//!    to 2: the widest interval a one-step (dead-beat) reaching law tolerates symmetrically.
//!    Everything the model does not hold — hysteresis v_h, f_e and the model error
//!    (k − k_c)x + Δb ẋ + Δm ẍ — is one lumped disturbance w (V), modelled as a ramp (w, ẇ)
//!    within each period.
//! 2. **Estimation (how velocity is obtained).** A steady-state Kalman filter on that model
//!    estimates x, ẋ, w and ẇ from position alone. Velocity is therefore a model-based estimate
//!    (not a finite difference): the filter weighs the measurement noise `sensor_noise_m`
//!    against the disturbance jerk density `disturbance_jerk_psd`. The filter is then run
//!    forward S + D periods with the commands already in flight (prediction, Xu 2015).
//! 3. **Target performance and sliding variable.** The continuous target (11), chosen by ζ, w_n
//!    through (31)–(32), maps to discrete poles z = e^{sT}: e_{n+1} − β₁ e_n + β₀ e_{n−1} = 0.
//!    The sliding variable is its residual, σ_n = e_n − β₁ e_{n−1} + β₀ e_{n−2} (the two past
//!    errors play the role of the compensator state ξ of (13)–(14)); σ ≡ 0 is exactly the
//!    target performance.
//! 4. **Reaching law and equivalent control.** The command makes the predicted
//!    σ_{n+D+1} = λ σ_{n+D}, with λ = e^{−k_s T/m̂}, the discrete image of the paper's
//!    reaching rate k_s/m in (27) (Gao, Wang & Homaifa 1995). Solving the model for the command
//!    gives a discrete equivalent control with the predicted disturbance cancelled, whose
//!    error band is O(T²) for a smooth disturbance (Su, Drakunov & Özgüner 2000).
//! 5. **Robust term from the bounds (12).** The disturbance estimate used by the command is
//!    confined to what (12) allows: |ŵ − f_e| ≤ δv_h + δk_c|x̂| + δb|ẋ̂| + δm|ẍ_d|, with
//!    δk_c = max|k − k_c| over [k_lo, k_hi]; a transient estimate beyond the bound cannot drive the
//!    stage harder than the physics can.
//! 6. **Output.** The voltage is clamped to the amplifier range and slew-limited; the filter is
//!    fed the voltage actually sent.
//!
//! [`crate::stability::check_sampled`] must accept a configuration before it runs.

use crate::Reference;
use crate::config::LawConfig;
use crate::error::{ConfigError, in_range, positive};
use crate::linalg::{Mat, identity, mul, mul_vec, transpose, zoh_second_order};
use crate::output::OutputStage;
use crate::{Command, SampledController};

/// Longest supported transport + sensor delay, samples.
pub const MAX_DELAY_SAMPLES: usize = 8;

/// Configuration of the sampled law: the paper's configuration plus what sampling adds.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct SampledConfig {
    /// Loop rate, Hz (1–20 kHz is the design range; any rate the stability check accepts runs).
    pub rate_hz: f64,
    /// Transport delay D, samples: the command computed at sample n acts from n + D. Default 1.
    pub transport_delay_samples: usize,
    /// Sensor delay S, samples: the reading arriving at n was taken at n − S. Default 0.
    pub sensor_delay_samples: usize,
    /// RMS sensor noise the filter assumes, m. Default 5e-11 (0.05 nm); floored at 1 pm.
    pub sensor_noise_m: f64,
    /// Spectral density of the lumped disturbance's jerk, V²/s³: the filter's tuning knob.
    /// Larger tracks changing hysteresis faster but passes more noise and leaves less robustness
    /// margin; the stability check guards the upper end. Default 50, which with the default 0.05 nm
    /// noise keeps every vertex of Table I's box stable at 2 and 5 kHz.
    pub disturbance_jerk_psd: f64,
}

impl Default for SampledConfig {
    fn default() -> Self {
        Self {
            rate_hz: 2000.0,
            transport_delay_samples: 1,
            sensor_delay_samples: 0,
            sensor_noise_m: 5e-11,
            disturbance_jerk_psd: 50.0,
        }
    }
}

impl SampledConfig {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range("rate_hz", self.rate_hz, "Hz", 1.0, 1e7)?;
        let total = self.transport_delay_samples + self.sensor_delay_samples;
        if total > MAX_DELAY_SAMPLES {
            return Err(ConfigError::OutOfRange {
                field: "transport_delay_samples + sensor_delay_samples",
                value: total as f64,
                unit: "samples",
                min: f64::NEG_INFINITY,
                max: MAX_DELAY_SAMPLES as f64,
            });
        }
        in_range("sensor_noise_m", self.sensor_noise_m, "m", 0.0, 1e-3)?;
        positive("disturbance_jerk_psd", self.disturbance_jerk_psd, "V²/s³")?;
        Ok(())
    }
}

/// Observer state dimension: x, ẋ, w, ẇ.
const NQ: usize = 4;
/// Ring length for past commands, references and errors.
const HIST: usize = MAX_DELAY_SAMPLES + 4;

/// The design quantities computed once from the configuration.
#[derive(Debug, Clone, Copy)]
struct Design {
    dt: f64,
    /// Observer transition in scaled coordinates (x̃ = k_c x, ṽ = k_c ẋ/ω_c, w, r̃ = ẇ T).
    f: Mat<NQ>,
    /// Input column of the observer, scaled.
    g: [f64; NQ],
    /// Steady-state Kalman (filter-form) gain, scaled.
    kalman: [f64; NQ],
    /// Physical ZOH position row: x_{n+1} = φ11 x + φ12 ẋ + γ1 (u − w̄).
    phi11: f64,
    phi12: f64,
    gamma1: f64,
    k_c: f64,
    omega_c: f64,
    beta1: f64,
    beta0: f64,
    lambda: f64,
    dk_c: f64,
}

/// The sampled-data sliding-mode law (see the module docs).
#[derive(Debug, Clone)]
pub struct SampledLaw {
    law: LawConfig,
    cfg: SampledConfig,
    d: Design,
    /// Observer prior for the index n − S (scaled).
    q_prior: [f64; NQ],
    /// Past commands without bias (law volts), newest first: u_{n−1}, u_{n−2}, …
    u_hist: [f64; HIST],
    /// Past reference targets x_d(j + D + 1) for j = n−1, n−2, …, newest first, m.
    xd_hist: [f64; HIST],
    /// Posterior errors at indices n−S−1, n−S−2 (the compensator memory), m.
    e_past: [f64; 2],
    out: OutputStage,
}

/// Discrete target poles: z² − β₁ z + β₀ from s² + 2ζω s + ω² = 0 under z = e^{sT}.
fn target_poly(zeta: f64, w: f64, dt: f64) -> (f64, f64) {
    let beta0 = libm::exp(-2.0 * zeta * w * dt);
    let beta1 = if zeta < 1.0 {
        2.0 * libm::exp(-zeta * w * dt) * libm::cos(w * libm::sqrt(1.0 - zeta * zeta) * dt)
    } else {
        let r = w * libm::sqrt(zeta * zeta - 1.0);
        libm::exp((-zeta * w + r) * dt) + libm::exp((-zeta * w - r) * dt)
    };
    (beta1, beta0)
}

impl Design {
    fn new(law: &LawConfig, cfg: &SampledConfig) -> Result<Self, ConfigError> {
        let dt = 1.0 / cfg.rate_hz;
        let est = law.estimate;
        let (k_lo, k_hi) = law.bounds.stiffness_range(est.k);
        let k_c = 2.0 * k_lo * k_hi / (k_lo + k_hi);
        let omega_c = libm::sqrt(k_c / est.m);
        let (phi, gamma) = zoh_second_order(est.m, est.b, k_c, dt);
        if gamma[0].is_nan() || gamma[0] <= 0.0 {
            return Err(ConfigError::Design {
                what: "the discretized model has no position response to the command",
            });
        }
        // Physical augmented model, state [x, ẋ, w, ẇ]:
        //   [x, ẋ]⁺ = Φ [x, ẋ] + Γ (u − w − ẇ T/2),  w⁺ = w + T ẇ,  ẇ⁺ = ẇ.
        let mut fp = [[0.0; NQ]; NQ];
        for i in 0..2 {
            fp[i][0] = phi[i][0];
            fp[i][1] = phi[i][1];
            fp[i][2] = -gamma[i];
            fp[i][3] = -gamma[i] * dt * 0.5;
        }
        fp[2][2] = 1.0;
        fp[2][3] = dt;
        fp[3][3] = 1.0;
        let gp = [gamma[0], gamma[1], 0.0, 0.0];
        // Scaling S: physical = S · scaled.
        let s = [1.0 / k_c, omega_c / k_c, 1.0, 1.0 / dt];
        let mut f = [[0.0; NQ]; NQ];
        for i in 0..NQ {
            for j in 0..NQ {
                f[i][j] = fp[i][j] * s[j] / s[i];
            }
        }
        let g = [gp[0] / s[0], gp[1] / s[1], 0.0, 0.0];
        let r_meas = {
            let sigma = cfg.sensor_noise_m.max(1e-12) * k_c;
            sigma * sigma
        };
        // r̃ = ẇ T; its per-sample increment has variance psd · T · T².
        let q_rate = cfg.disturbance_jerk_psd * dt * dt * dt;
        let kalman = steady_state_gain(&f, r_meas, q_rate)?;
        let (beta1, beta0) = target_poly(law.target.zeta, law.target.omega_n_rad_s, dt);
        let lambda = libm::exp(-law.ks * dt / est.m);
        let dk_c = (k_hi - k_c).max(k_c - k_lo);
        Ok(Self {
            dt,
            f,
            g,
            kalman,
            phi11: phi[0][0],
            phi12: phi[0][1],
            gamma1: gamma[0],
            k_c,
            omega_c,
            beta1,
            beta0,
            lambda,
            dk_c,
        })
    }
}

/// Steady-state Kalman gain for measurement y = q[0] (scaled), process noise on q[3] only, by
/// iterating the Riccati recursion until it stops changing.
fn steady_state_gain(f: &Mat<NQ>, r_meas: f64, q_rate: f64) -> Result<[f64; NQ], ConfigError> {
    let ft = transpose(f);
    let mut p: Mat<NQ> = identity();
    for v in p.iter_mut().flatten() {
        *v *= q_rate.max(r_meas).max(1.0);
    }
    let mut k = [0.0; NQ];
    for _ in 0..20_000 {
        // Measurement update.
        let s = p[0][0] + r_meas;
        let mut k_new = [0.0; NQ];
        for (i, ki) in k_new.iter_mut().enumerate() {
            *ki = p[i][0] / s;
        }
        let mut post = p;
        for i in 0..NQ {
            for j in 0..NQ {
                post[i][j] -= k_new[i] * p[0][j];
            }
        }
        // Time update.
        let mut next = mul(&mul(f, &post), &ft);
        next[3][3] += q_rate;
        // Symmetrize against round-off.
        for i in 0..NQ {
            for j in 0..i {
                let a = 0.5 * (next[i][j] + next[j][i]);
                next[i][j] = a;
                next[j][i] = a;
            }
        }
        let change = k_new
            .iter()
            .zip(&k)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let size = k_new.iter().map(|a| a.abs()).fold(0.0, f64::max);
        p = next;
        k = k_new;
        if change <= 1e-13 * size.max(1e-300) {
            return Ok(k);
        }
    }
    if k.iter().all(|v| v.is_finite()) {
        Ok(k)
    } else {
        Err(ConfigError::Design {
            what: "the disturbance observer's Riccati recursion did not converge",
        })
    }
}

impl SampledLaw {
    /// Validates both configurations and designs the filter and the law. Run
    /// [`crate::stability::check_sampled`] before using it on hardware.
    pub fn new(law: LawConfig, cfg: SampledConfig) -> Result<Self, ConfigError> {
        law.validate()?;
        cfg.validate()?;
        let d = Design::new(&law, &cfg)?;
        let out = OutputStage::new(law.limits, d.dt, law.bias_v);
        Ok(Self {
            law,
            cfg,
            d,
            q_prior: [0.0; NQ],
            u_hist: [0.0; HIST],
            xd_hist: [0.0; HIST],
            e_past: [0.0; 2],
            out,
        })
    }

    /// Starts from a held state instead of power-up: the axis rests at `position_m` under the
    /// voltage `voltage_v` (including the bias), as a stage does when a loop takes it over.
    /// The observer starts at that equilibrium of its model, x̂ = y₀, ẋ̂ = 0,
    /// ŵ = (u₀ − bias) − k_c y₀ (the static balance of (8) with the lumped disturbance), the
    /// command history at u₀ and the reference history at y₀, so a first step with the
    /// reference at y₀ commands u₀ again: the takeover is bumpless however far the model's
    /// k_c·y₀ is from the voltage that really holds the axis there.
    pub fn start_from_hold(&mut self, position_m: f64, voltage_v: f64) {
        let u0 = voltage_v - self.law.bias_v;
        let x0 = self.d.k_c * position_m;
        self.q_prior = [x0, 0.0, u0 - x0, 0.0];
        self.u_hist = [u0; HIST];
        self.xd_hist = [position_m; HIST];
        self.e_past = [0.0; 2];
        self.out = OutputStage::new(self.law.limits, self.d.dt, voltage_v);
    }

    /// The paper's part of the configuration.
    pub fn law_config(&self) -> &LawConfig {
        &self.law
    }

    /// The sampling part of the configuration.
    pub fn config(&self) -> &SampledConfig {
        &self.cfg
    }

    /// The gain-centred stiffness k_c = 2 k_lo k_hi / (k_lo + k_hi) used by the model, V/m.
    pub fn centred_stiffness(&self) -> f64 {
        self.d.k_c
    }

    /// The discrete target polynomial's (β₁, β₀).
    pub fn target_coefficients(&self) -> (f64, f64) {
        (self.d.beta1, self.d.beta0)
    }

    fn delays(&self) -> (usize, usize) {
        (
            self.cfg.transport_delay_samples,
            self.cfg.sensor_delay_samples,
        )
    }

    /// Number of state entries [`SampledLaw::state`] writes.
    pub(crate) fn state_len(&self) -> usize {
        let (dd, ss) = self.delays();
        NQ + (dd + ss) + 2 + (dd + ss + 3) + 1
    }

    /// The law's internal state, for linearization: observer prior, command history, past
    /// errors, reference history, last output.
    pub(crate) fn state(&self, out: &mut [f64]) {
        let (dd, ss) = self.delays();
        let mut i = 0;
        for v in self.q_prior {
            out[i] = v;
            i += 1;
        }
        for v in &self.u_hist[..dd + ss] {
            out[i] = *v;
            i += 1;
        }
        for v in self.e_past {
            out[i] = v;
            i += 1;
        }
        for v in &self.xd_hist[..dd + ss + 3] {
            out[i] = *v;
            i += 1;
        }
        out[i] = self.out.last();
    }

    /// Overwrites the internal state (layout of [`SampledLaw::state`]).
    pub(crate) fn set_state(&mut self, s: &[f64]) {
        let (dd, ss) = self.delays();
        let mut i = 0;
        for v in self.q_prior.iter_mut() {
            *v = s[i];
            i += 1;
        }
        for v in self.u_hist[..dd + ss].iter_mut() {
            *v = s[i];
            i += 1;
        }
        for v in self.e_past.iter_mut() {
            *v = s[i];
            i += 1;
        }
        for v in self.xd_hist[..dd + ss + 3].iter_mut() {
            *v = s[i];
            i += 1;
        }
        self.out = OutputStage::new(self.law.limits, self.d.dt, s[i]);
    }

    /// Perturbation scales matching [`SampledLaw::state`] (1 nm, 1 mV and their scaled forms).
    pub(crate) fn state_scales(&self, out: &mut [f64]) {
        let (dd, ss) = self.delays();
        let nm = 1e-9;
        let volt = 1e-3;
        let mut i = 0;
        for v in [nm * self.d.k_c, nm * self.d.k_c, volt, volt] {
            out[i] = v;
            i += 1;
        }
        for _ in 0..dd + ss {
            out[i] = volt;
            i += 1;
        }
        for _ in 0..2 + dd + ss + 3 {
            out[i] = nm;
            i += 1;
        }
        out[i] = volt;
    }
}

fn push_front(h: &mut [f64; HIST], v: f64) {
    h.copy_within(0..HIST - 1, 1);
    h[0] = v;
}

impl SampledController for SampledLaw {
    fn step(&mut self, y: f64, r: &Reference) -> Command {
        let d = self.d;
        let (dd, ss) = self.delays();
        // Reference at index j (relative to the measurement index n − S = 0): the target passed
        // at step n − i was x_d(n − i + D + 1), i.e. index S + D + 1 − i.
        let xd_at = |idx: usize, hist: &[f64; HIST]| -> f64 {
            // idx in 0..=S+D; lag i = S + D + 1 − idx ≥ 1 → hist[i − 1].
            hist[ss + dd - idx]
        };
        // 1. Measurement update at index n − S.
        let innov = d.k_c * y - self.q_prior[0];
        let mut q = self.q_prior;
        for (qi, ki) in q.iter_mut().zip(d.kalman) {
            *qi += ki * innov;
        }
        // Errors along the chain n−S … n+D (physical, m).
        let mut e_chain = [0.0; MAX_DELAY_SAMPLES + 1];
        e_chain[0] = q[0] / d.k_c - xd_at(0, &self.xd_hist);
        let sigma_now = e_chain[0] - d.beta1 * self.e_past[0] + d.beta0 * self.e_past[1];
        // 2. Prediction with the commands in flight: index j uses the command applied over
        //    [j, j+1), computed at j − D, i.e. u_hist[S + D − 1 − j].
        let mut qp = q;
        for j in 0..ss + dd {
            let u = self.u_hist[ss + dd - 1 - j];
            let mut next = mul_vec(&d.f, &qp);
            for (ni, gi) in next.iter_mut().zip(d.g) {
                *ni += gi * u;
            }
            qp = next;
            if j == 0 {
                self.q_prior = qp;
            }
            e_chain[j + 1] = qp[0] / d.k_c - xd_at(j + 1, &self.xd_hist);
        }
        let h = ss + dd;
        // Errors at n+D, n+D−1, n+D−2 (from the chain or the posterior memory).
        let e_at = |back: usize| -> f64 {
            if back <= h {
                e_chain[h - back]
            } else {
                self.e_past[back - h - 1]
            }
        };
        let (e0, e1, e2) = (e_at(0), e_at(1), e_at(2));
        let sigma_pred = e0 - d.beta1 * e1 + d.beta0 * e2;
        // 3–4. Target error at n+D+1 from σ_{n+D+1} = λ σ_{n+D}.
        let e_target = d.beta1 * e0 - d.beta0 * e1 + d.lambda * sigma_pred;
        let x_target = r.x + e_target;
        let x_hat = qp[0] / d.k_c;
        let v_hat = qp[1] * d.omega_c / d.k_c;
        // 5. Disturbance over the next interval, confined to the bounds (12).
        let w_bar = qp[2] + 0.5 * qp[3];
        let b = &self.law.bounds;
        let bound = b.dvh + d.dk_c * x_hat.abs() + b.db * v_hat.abs() + b.dm * r.a.abs();
        let w_used = w_bar.clamp(self.law.f_e_v - bound, self.law.f_e_v + bound);
        let u_law = w_used + (x_target - d.phi11 * x_hat - d.phi12 * v_hat) / d.gamma1;
        // 6. Output stage; the filter is fed what was actually sent.
        let (voltage_v, limited) = self.out.apply(u_law + self.law.bias_v);
        if dd + ss == 0 {
            // Command acts immediately: the prior for the next index includes it.
            let mut next = mul_vec(&d.f, &q);
            for (ni, gi) in next.iter_mut().zip(d.g) {
                *ni += gi * (voltage_v - self.law.bias_v);
            }
            self.q_prior = next;
        }
        push_front(&mut self.u_hist, voltage_v - self.law.bias_v);
        push_front(&mut self.xd_hist, r.x);
        self.e_past = [e_chain[0], self.e_past[0]];
        Command {
            voltage_v,
            sigma: sigma_now,
            limited,
        }
    }

    fn reference_lead_samples(&self) -> usize {
        self.cfg.transport_delay_samples + 1
    }

    fn reset(&mut self) {
        self.q_prior = [0.0; NQ];
        self.u_hist = [0.0; HIST];
        self.xd_hist = [0.0; HIST];
        self.e_past = [0.0; 2];
        self.out.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::target_poly;

    /// β₁ and β₀ of z² − β₁z + β₀ by hand, at w = 1000 rad/s and T = 1 ms, on each side of
    /// ζ = 1 and at it. Overdamped ζ = 1.25: √(ζ²−1) = 0.75, poles −500 and −2000 /s, so
    /// β₁ = e^−0.5 + e^−2 and β₀ = e^−2.5. Underdamped ζ = 0.6: √(1−ζ²) = 0.8, so
    /// β₁ = 2e^−0.6 cos 0.8 and β₀ = e^−1.2. Critical: β₁ = 2e^−1, β₀ = e^−2.
    #[test]
    fn target_poles_by_hand_on_both_sides_of_critical_damping() {
        let cases = [
            (1.25, 0.741_865_942_949_246_1, 0.082_084_998_623_898_8),
            (0.6, 0.764_721_498_069_006_2, 0.301_194_211_912_202_1),
            (1.0, 0.735_758_882_342_884_7, 0.135_335_283_236_612_7),
        ];
        for (zeta, beta1, beta0) in cases {
            let (b1, b0) = target_poly(zeta, 1000.0, 1e-3);
            assert!((b1 - beta1).abs() < 1e-15, "ζ = {zeta}: β₁ {b1} vs {beta1}");
            assert!((b0 - beta0).abs() < 1e-15, "ζ = {zeta}: β₀ {b0} vs {beta0}");
        }
    }
}
