//! The rapier cross-check of `flexstage plan`: the plan's tool path stepped through the rapier
//! model of the same URDF, its axis positions compared with the analytic inverse kinematics.
//!
//! Rapier steps in sequence at the sample period (about 0.3 ms a step in a release build), so
//! the cost of checking every sample grows with the plan. Up to [`FULL_CHECK_SAMPLES`] samples
//! (and always with `--mapper rapier`, whose axis references are rapier's) every sample is
//! stepped and compared. A longer plan is checked on **windows**: before each checked instant
//! the model is moved, over [`TRANSITION_STEPS`] steps linear in pose, to the path
//! [`WINDOW_SAMPLES`] samples earlier, stepped along the path from there, and compared at the
//! instant. The instants are every piece's start and end, the peaks of every axis position
//! within a piece ([`manipulator::planner::PlanStats::notable_times_s`]), and [`EVEN_SPREAD`]
//! instants evenly spread over the plan. The loop gap is taken over every step.

use std::time::Instant;

use anyhow::Result;

use manipulator::kinematics::{AxisVector, ToolVector};
use manipulator::mechanism::{RapierMapper, SolverConfig};
use manipulator::stage::PlanarStage;

/// Plans with at most this many samples are stepped and compared at every sample.
pub const FULL_CHECK_SAMPLES: usize = 100_000;
/// Evenly spread instants checked in a longer plan.
pub const EVEN_SPREAD: usize = 1000;
/// Samples of the real path stepped before each checked instant.
pub const WINDOW_SAMPLES: usize = 20;
/// Steps of the linear move to the start of a window (and of the lead-in from home).
pub const TRANSITION_STEPS: usize = 100;

/// The sizes of a cross-check (defaults: the constants above).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// [`FULL_CHECK_SAMPLES`].
    pub full_check_samples: usize,
    /// [`EVEN_SPREAD`].
    pub even_spread: usize,
    /// [`WINDOW_SAMPLES`].
    pub window_samples: usize,
    /// [`TRANSITION_STEPS`].
    pub transition_steps: usize,
}

impl Default for Budget {
    fn default() -> Self {
        Self {
            full_check_samples: FULL_CHECK_SAMPLES,
            even_spread: EVEN_SPREAD,
            window_samples: WINDOW_SAMPLES,
            transition_steps: TRANSITION_STEPS,
        }
    }
}

/// The running cross-check.
pub struct CrossCheck {
    mapper: RapierMapper,
    budget: Budget,
    /// Sample indices compared (ascending); `None`: every sample.
    checked: Option<Vec<usize>>,
    next: usize,
    last_stepped: Option<usize>,
    disagreement_max_m: f64,
    loop_gap_max_m: f64,
    steps: usize,
    compared: usize,
    started: Instant,
}

/// The figures of a cross-check.
#[derive(Debug, Clone, Copy)]
pub struct CrossCheckReport {
    /// Largest |q_rapier − q_analytic| over the compared samples, m.
    pub disagreement_max_m: f64,
    /// Largest loop-closure gap after any step, m.
    pub loop_gap_max_m: f64,
    /// Wall time per rapier step, s.
    pub seconds_per_step: f64,
    /// Samples compared.
    pub compared: usize,
}

impl CrossCheck {
    /// A cross-check of a plan of `samples` samples at `rate_hz`; `every` forces a comparison
    /// at every sample. `notable_s` are the plan's notable instants (s).
    pub fn new(
        stage: &PlanarStage,
        solver: &SolverConfig,
        rate_hz: f64,
        samples: usize,
        notable_s: &[f64],
        every: bool,
        budget: Budget,
    ) -> Result<Self> {
        let checked = (!every && samples > budget.full_check_samples).then(|| {
            let last = samples - 1;
            let spread = budget.even_spread.max(1);
            let mut idx: Vec<usize> = notable_s
                .iter()
                .map(|t| ((t * rate_hz).round().max(0.0) as usize).min(last))
                .chain((0..=spread).map(|i| i * last / spread))
                .collect();
            idx.sort_unstable();
            idx.dedup();
            idx
        });
        Ok(Self {
            mapper: RapierMapper::new(stage, solver, 1.0 / rate_hz)?,
            budget,
            checked,
            next: 0,
            last_stepped: None,
            disagreement_max_m: 0.0,
            loop_gap_max_m: 0.0,
            steps: 0,
            compared: 0,
            started: Instant::now(),
        })
    }

    fn step(&mut self, pose: &ToolVector) -> AxisVector {
        let q = self.mapper.step_to(pose);
        self.steps += 1;
        self.loop_gap_max_m = self.loop_gap_max_m.max(self.mapper.loop_gap_m());
        q
    }

    /// Moves the model from its last pose (home at first) to `pose` in
    /// [`Budget::transition_steps`] steps linear in pose.
    fn transition(&mut self, from: ToolVector, pose: &ToolVector) {
        if from == *pose {
            return;
        }
        let n = self.budget.transition_steps.max(1);
        for j in 1..=n {
            self.step(&(from + (pose - from) * (j as f64 / n as f64)));
        }
    }

    /// Sample `k` at `pose`, with the analytic axis positions `analytic_q`. Returns rapier's
    /// axis positions and velocities where the sample was stepped.
    pub fn sample(
        &mut self,
        k: usize,
        pose: &ToolVector,
        analytic_q: &AxisVector,
    ) -> Option<(AxisVector, AxisVector)> {
        let compare = match &self.checked {
            None => true,
            Some(idx) => {
                while self.next < idx.len() && idx[self.next] < k {
                    self.next += 1;
                }
                let &c = idx.get(self.next)?;
                if c > k + self.budget.window_samples {
                    return None;
                }
                c == k
            }
        };
        if self.last_stepped.is_none_or(|l| l + 1 != k) {
            // The first sample starts from home; a window from wherever the model is.
            self.transition(self.mapper.last_pose(), pose);
        }
        let q = self.step(pose);
        self.last_stepped = Some(k);
        if compare {
            self.compared += 1;
            self.disagreement_max_m = self.disagreement_max_m.max((q - analytic_q).amax());
        }
        Some((q, self.mapper.axis_velocities()))
    }

    /// The figures.
    pub fn report(&self) -> CrossCheckReport {
        CrossCheckReport {
            disagreement_max_m: self.disagreement_max_m,
            loop_gap_max_m: self.loop_gap_max_m,
            seconds_per_step: self.started.elapsed().as_secs_f64() / self.steps.max(1) as f64,
            compared: self.compared,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Budget, CrossCheck};
    use manipulator::kinematics::PlanarKinematics;
    use manipulator::mechanism::SolverConfig;
    use manipulator::planner::{Plan, PlanSampler, check_plan};
    use manipulator::stage::PlanarStage;

    /// Runs the cross-check over the circle plan at 10 kHz; `offset` is added to the analytic
    /// q of act_1 at sample `at` (a deliberate error the check must see).
    fn circle(budget: Budget, offset: Option<(usize, f64)>) -> super::CrossCheckReport {
        let stage = PlanarStage::shipped().unwrap();
        let kin = PlanarKinematics::new(&stage);
        let text = include_str!("../../../../models/plans/circle_20um_rotation.toml");
        let plan = Plan::from_toml_str(text).unwrap();
        let sampler = PlanSampler::new(&plan, 10_000.0).unwrap();
        let extrema = check_plan(&sampler, &stage, &kin).unwrap();
        let solver = SolverConfig::default();
        let n = sampler.len();
        let mut c = CrossCheck::new(
            &stage,
            &solver,
            10_000.0,
            n,
            &extrema.notable_times_s,
            false,
            budget,
        )
        .unwrap();
        for (k, s) in sampler.iter().enumerate() {
            let mut q = kin.inverse(&s.pose).unwrap();
            if let Some((at, d)) = offset
                && at == k
            {
                q[0] += d;
            }
            c.sample(k, &s.pose, &q);
        }
        c.report()
    }

    #[test]
    fn windows_agree_with_the_full_pass_and_see_a_planted_error() {
        let full = circle(Budget::default(), None);
        assert_eq!(full.compared, 2078);
        let windows = Budget {
            full_check_samples: 500,
            even_spread: 10,
            ..Budget::default()
        };
        let w = circle(windows, None);
        // 11 evenly spread instants and the notable ones (ends and axis peaks of 3 pieces),
        // far fewer than every sample.
        assert!(w.compared >= 11 && w.compared < 60, "{}", w.compared);
        // The windowed check finds the same agreement as stepping every sample (both at
        // round-off, ~1e-15 m), far below the 0.01 nm the mapping is trusted to.
        assert!(full.disagreement_max_m < 1e-12, "{full:?}");
        assert!(w.disagreement_max_m < 1e-12, "{w:?}");
        // A 1 nm error planted at an evenly spread instant (sample 2077·5/10 = 1038) is seen.
        let planted = circle(windows, Some((1038, 1e-9)));
        assert!(
            (planted.disagreement_max_m - 1e-9).abs() < 1e-12,
            "{planted:?}"
        );
        // … and one planted between the checked instants is not: the check is a subset.
        let missed = circle(windows, Some((1100, 1e-9)));
        assert!(missed.disagreement_max_m < 1e-12, "{missed:?}");
    }
}
