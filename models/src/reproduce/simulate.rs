//! The closed-loop simulation of one axis: plant (8) + hysteresis + sensor + a law.

use std::collections::VecDeque;
use std::time::Instant;

use crate::field::FieldError;
use crate::hysteresis::{HysteresisSpec, PrandtlIshlinskii};
use crate::integrate::{Dopri5, IntegrateError, Tolerance, rk4_substeps};
use crate::pea::PeaParams;
use crate::scenario::Scenario;
use crate::sensor::Sensor;
use crate::trajectory::Trajectory;
use axis_control::paper::Switching;
use axis_control::stability::{StabilityError, check_sampled, check_zoh};
use axis_control::{ConfigError, PaperLaw, SampledController, SampledLaw, ZohLaw};

use super::metrics::{Summary, error_figures, voltage_ranges};
use super::trace::Row;

/// Which realization of the law to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// The paper's law (29), integrated continuously with adaptive RK45.
    Continuous,
    /// The paper's law (29) evaluated at the rate and held (naive).
    Zoh,
    /// The product's sampled-data sliding-mode law.
    Sampled,
}

impl LawKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Continuous => "continuous",
            Self::Zoh => "zoh",
            Self::Sampled => "sampled",
        }
    }
}

/// Overrides of the scenario from the command line.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunSettings {
    /// Loop rate, Hz (sampled laws); default `sampled.rate_hz`.
    pub rate_hz: Option<f64>,
    /// Transport delay, samples; default `sampled.transport_delay_samples`.
    pub delay_samples: Option<usize>,
    /// Sensor noise RMS, m; sets `sensor.noise_rms_m` and the law's assumption.
    pub noise_m: Option<f64>,
}

/// A run's trace and figures.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Every recorded row.
    pub rows: Vec<Row>,
    /// The figures.
    pub summary: Summary,
    /// Start of the first move, s (the end of the initial rest).
    pub first_move_s: f64,
}

/// Why a run could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// The configuration is invalid.
    #[error("invalid configuration")]
    Config(#[from] ConfigError),
    /// The stability check refused the law at this rate; nothing was simulated.
    #[error("refused before simulating")]
    Unstable(#[from] StabilityError),
    /// The ODE solver failed.
    #[error("integration failed")]
    Integrate(#[from] IntegrateError),
    /// A scenario field (or a command-line override of one) is out of its range.
    #[error("{0}")]
    Field(#[from] FieldError),
    /// The closed loop left the physical range during the run.
    #[error("the closed loop diverged at t = {t_s} s: |x| = {x_m:e} m")]
    Diverged {
        /// Time, s.
        t_s: f64,
        /// Position, m.
        x_m: f64,
    },
}

/// Plant hysteresis at run time.
struct Plant {
    pea: PeaParams,
    hyst: HysteresisSpec,
    pi: PrandtlIshlinskii,
    f_e: f64,
}

impl Plant {
    fn new(s: &Scenario) -> Self {
        let pi = match &s.hysteresis {
            HysteresisSpec::PrandtlIshlinskii(p) => p.clone(),
            _ => PrandtlIshlinskii {
                linear_weight: 0.0,
                thresholds: vec![],
                weights: vec![],
                state: vec![],
            },
        };
        Self {
            pea: s.plant,
            hyst: s.hysteresis.clone(),
            pi,
            f_e: s.law.f_e_v,
        }
    }

    /// v_h at time `t` with actuator position `x` and Bouc-Wen state `h`.
    fn v_h(&self, traj: &Trajectory, t: f64, x: f64, h: f64) -> f64 {
        match &self.hyst {
            HysteresisSpec::None => 0.0,
            HysteresisSpec::Polynomial(p) => p.voltage(traj.at(t).x, traj.direction(t)),
            HysteresisSpec::BoucWen(_) => h,
            HysteresisSpec::PrandtlIshlinskii(_) => self.pi.peek(x),
        }
    }

    fn h_dot(&self, x_dot: f64, h: f64) -> f64 {
        match &self.hyst {
            HysteresisSpec::BoucWen(bw) => bw.h_dot(x_dot, h),
            _ => 0.0,
        }
    }

    fn commit(&mut self, x: f64) {
        if matches!(self.hyst, HysteresisSpec::PrandtlIshlinskii(_)) {
            self.pi.apply(x);
        }
    }
}

/// A run that has passed every check: the scenario with the overrides applied and validated,
/// and, for the sampled laws, the stability check. Nothing has been simulated yet.
#[derive(Debug, Clone)]
pub struct Prepared {
    scenario: Scenario,
    law: LawKind,
    radius: Option<f64>,
}

impl Prepared {
    /// The resolved scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }
}

/// Applies `settings` to `scenario`, validates it, and runs the stability check for the
/// sampled laws, which refuses an unstable configuration with the failing condition.
pub fn prepare(
    scenario: &Scenario,
    law: LawKind,
    settings: RunSettings,
) -> Result<Prepared, ReproduceError> {
    let mut s = scenario.clone();
    if let Some(n) = settings.noise_m {
        s.sensor.noise_rms_m = n;
        s.sampled.sensor_noise_m = n;
    }
    if let Some(r) = settings.rate_hz {
        s.sampled.rate_hz = r;
    }
    if let Some(d) = settings.delay_samples {
        s.sampled.transport_delay_samples = d;
    }
    s.validate()?;
    let radius = match law {
        LawKind::Continuous => None,
        LawKind::Zoh => Some(
            check_zoh(&s.law, s.sampled.rate_hz, s.sampled.transport_delay_samples)?.worst_radius,
        ),
        LawKind::Sampled => Some(check_sampled(&s.law, &s.sampled)?.worst_radius),
    };
    Ok(Prepared {
        scenario: s,
        law,
        radius,
    })
}

/// Runs `law` on `scenario` with `settings`: [`prepare`], then [`simulate`].
pub fn run(
    scenario: &Scenario,
    law: LawKind,
    settings: RunSettings,
) -> Result<Outcome, ReproduceError> {
    simulate(&prepare(scenario, law, settings)?, None)
}

/// Simulates a prepared run, on `plant` instead of the scenario's plant if given (the law and
/// its check do not depend on the plant).
pub fn simulate(p: &Prepared, plant: Option<PeaParams>) -> Result<Outcome, ReproduceError> {
    let owned;
    let s = match plant {
        Some(plant) => {
            owned = Scenario {
                plant,
                ..p.scenario.clone()
            };
            &owned
        }
        None => &p.scenario,
    };
    let law = p.law;
    let radius = p.radius;
    let started = Instant::now();
    let rows = match law {
        LawKind::Continuous => run_continuous(s)?,
        LawKind::Zoh => run_sampled(s, &mut ZohLaw::new(s.law, s.sampled.rate_hz)?)?,
        LawKind::Sampled => run_sampled(s, &mut SampledLaw::new(s.law, s.sampled)?)?,
    };
    let wall_s = started.elapsed().as_secs_f64();
    let errors = error_figures(&rows, &s.reference, s.simulation.rest_window_s);
    let [vin_lo, vin_hi, vh_lo, vh_hi] = voltage_ranges(&rows);
    let lim = s.law.limits;
    let sampled = law != LawKind::Continuous;
    let summary = Summary {
        law: law.name().into(),
        rate_hz: sampled.then_some(s.sampled.rate_hz),
        delay_samples: sampled.then_some(s.sampled.transport_delay_samples),
        noise_rms_m: s.sensor.noise_rms_m,
        moving_max_abs_error_m: errors.moving.map(|m| m.0),
        moving_rms_error_m: errors.moving.map(|m| m.1),
        rest_max_abs_error_m: errors.rest.map(|m| m.0),
        max_abs_error_m: errors.peak.map(|p| p.0),
        max_error_t_s: errors.peak.map(|p| p.1),
        max_error_phase: errors.peak.map(|p| p.2),
        v_in_min_v: vin_lo,
        v_in_max_v: vin_hi,
        v_h_min_v: vh_lo,
        v_h_max_v: vh_hi,
        voltage_within_limits: vin_lo > lim.v_min && vin_hi < lim.v_max,
        stability_worst_radius: radius,
        simulated_s: s.reference.duration_s,
        wall_s,
        rows: rows.len(),
    };
    let first_move_s = s.reference.moves.first().map_or(0.0, |m| m.start_s);
    Ok(Outcome {
        rows,
        summary,
        first_move_s,
    })
}

/// Largest |x| before a run is declared diverged, m (far beyond any PEA stroke).
const DIVERGED_M: f64 = 1e-3;

fn run_continuous(s: &Scenario) -> Result<Vec<Row>, ReproduceError> {
    let law = PaperLaw::new(s.law)?;
    let mut plant = Plant::new(s);
    let traj = &s.reference;
    let w = s.plant.omega_n();
    let a = s.simulation.atol_m;
    let tol = Tolerance {
        rtol: s.simulation.rtol,
        atol: [a, a * w, a * w, 1e-9],
        h_max: s.simulation.h_max_s,
        h_min: 1e-15,
    };
    let mut ig = Dopri5::<4>::new(tol);
    let limits = s.law.limits;
    let bias = s.law.bias_v;
    // State [x, ẋ, ξ, h].
    let eval = |plant: &Plant, t: f64, y: &[f64; 4]| {
        let r = traj.at(t);
        let o = law.output(y[0], y[1], y[2], &r, Switching::BoundaryLayer);
        let v_in = limits.clamp(o.v_in);
        let v_h = plant.v_h(traj, t, y[0], y[3]);
        (o, v_in, v_h)
    };
    let mut y = [0.0f64; 4];
    let mut t = 0.0;
    let mut rows = Vec::new();
    let dt = s.simulation.trace_interval_s;
    let n = (traj.duration_s / dt).round() as usize;
    for i in 0..=n {
        let t_next = (i as f64 * dt).min(traj.duration_s);
        {
            let plant_ref = &plant;
            let mut f = |t: f64, y: &[f64; 4]| {
                let (o, v_in, v_h) = eval(plant_ref, t, y);
                let acc = plant_ref
                    .pea
                    .acceleration(y[0], y[1], v_in - bias, v_h, plant_ref.f_e);
                [y[1], acc, o.xi_dot, plant_ref.h_dot(y[1], y[3])]
            };
            let mut commits = Vec::new();
            ig.advance(&mut f, &mut t, &mut y, t_next, &mut |_, y| {
                commits.push(y[0])
            })?;
            for x in commits {
                plant.commit(x);
            }
        }
        if y[0].is_nan() || y[0].abs() >= DIVERGED_M {
            return Err(ReproduceError::Diverged { t_s: t, x_m: y[0] });
        }
        let (o, v_in, v_h) = eval(&plant, t, &y);
        let x_d = traj.at(t).x;
        rows.push(Row {
            t,
            x_d,
            x: y[0],
            e: y[0] - x_d,
            v_in,
            v_h,
            sigma: o.sigma,
        });
    }
    Ok(rows)
}

fn run_sampled(s: &Scenario, law: &mut impl SampledController) -> Result<Vec<Row>, ReproduceError> {
    let mut plant = Plant::new(s);
    let traj = &s.reference;
    let dt = 1.0 / s.sampled.rate_hz;
    let substeps = (dt / s.simulation.max_substep_s).ceil().max(1.0) as usize;
    let mut sensor = Sensor::new(s.sensor, 0.0)?;
    let bias = s.law.bias_v;
    let delay = s.sampled.transport_delay_samples;
    let lead = law.reference_lead_samples() as f64;
    let mut in_flight: VecDeque<f64> = std::iter::repeat_n(bias, delay).collect();
    let n = (traj.duration_s / dt).floor() as usize;
    let mut rows = Vec::with_capacity(n + 1);
    // State [x, ẋ, h].
    let mut y = [0.0f64; 3];
    for i in 0..=n {
        let t = i as f64 * dt;
        if y[0].is_nan() || y[0].abs() >= DIVERGED_M {
            return Err(ReproduceError::Diverged { t_s: t, x_m: y[0] });
        }
        let reading = sensor.sample(y[0]);
        let cmd = law.step(reading, &traj.at(t + lead * dt));
        in_flight.push_back(cmd.voltage_v);
        let applied = in_flight.pop_front().unwrap_or(bias);
        let x_d = traj.at(t).x;
        let v_h = plant.v_h(traj, t, y[0], y[2]);
        rows.push(Row {
            t,
            x_d,
            x: y[0],
            e: y[0] - x_d,
            v_in: applied,
            v_h,
            sigma: cmd.sigma,
        });
        if i == n {
            break;
        }
        let plant_ref = &plant;
        let mut f = |t: f64, y: &[f64; 3]| {
            let v_h = plant_ref.v_h(traj, t, y[0], y[2]);
            let acc = plant_ref
                .pea
                .acceleration(y[0], y[1], applied - bias, v_h, plant_ref.f_e);
            [y[1], acc, plant_ref.h_dot(y[1], y[2])]
        };
        let mut commits = Vec::with_capacity(substeps);
        rk4_substeps(&mut f, t, &mut y, dt, substeps, &mut |_, y| {
            commits.push(y[0])
        });
        for x in commits {
            plant.commit(x);
        }
    }
    Ok(rows)
}
