//! Classification of the run's cycles into moving, rest and settling, kept as run-length
//! intervals: memory is O(phase changes), independent of the run's duration.

/// Classification of a reference sample for the error statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The reference velocity of some axis or of the tool is non-zero.
    Moving,
    /// Within the last `rest_window_s` (at most the second half) of a stationary stretch that
    /// follows a motion.
    Rest,
    /// Stationary, outside the rest windows (settling, or before the first motion).
    Settling,
    /// The approach from where the loop found the stage to the plan's start
    /// ([`super::Approach`]), before the plan's first cycle.
    Approach,
}

impl Phase {
    /// Every phase, in the order the summary lists them.
    pub const ALL: [Phase; 4] = [Phase::Moving, Phase::Rest, Phase::Settling, Phase::Approach];

    /// The phase's position in [`Phase::ALL`].
    pub const fn index(self) -> usize {
        match self {
            Phase::Moving => 0,
            Phase::Rest => 1,
            Phase::Settling => 2,
            Phase::Approach => 3,
        }
    }

    /// A short name for the trace.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Moving => "moving",
            Phase::Rest => "rest",
            Phase::Settling => "settling",
            Phase::Approach => "approach",
        }
    }
}

/// The phase of every cycle of a run, as `(first_cycle, phase)` intervals.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct PhaseMap {
    /// Starts of the intervals (ascending, the first at 0) and their phases; an interval runs
    /// to the next one's start.
    intervals: Vec<(u64, Phase)>,
    /// Cycles of the run.
    total: u64,
}

impl PhaseMap {
    /// Cycles of the run.
    pub(crate) fn total_cycles(&self) -> u64 {
        self.total
    }

    /// The phase of cycle `k` (the last phase past the end; settling for an empty run).
    pub(crate) fn phase(&self, k: u64) -> Phase {
        let i = self.intervals.partition_point(|&(first, _)| first <= k);
        self.intervals
            .get(i.wrapping_sub(1))
            .map_or(Phase::Settling, |&(_, p)| p)
    }
}

/// Builds a [`PhaseMap`] from one "moving?" flag per plan sample, in order, then the final
/// hold. A stationary stretch that follows a motion has its last `rest_window` cycles (at most
/// its second half) at rest, the rest settling; a stationary stretch from cycle 0 settles.
#[derive(Debug, Clone)]
pub(crate) struct PhaseBuilder {
    rest_window: u64,
    /// Cycles seen so far.
    next: u64,
    /// First cycle of the current stretch, and whether it is moving (`None` before the first).
    stretch: Option<(u64, bool)>,
    map: PhaseMap,
}

impl PhaseBuilder {
    /// A builder whose rest windows are `rest_window` cycles long.
    pub(crate) fn new(rest_window: u64) -> Self {
        Self {
            rest_window,
            next: 0,
            stretch: None,
            map: PhaseMap::default(),
        }
    }

    /// Adds the next plan sample.
    pub(crate) fn push(&mut self, moving: bool) {
        self.extend(moving, 1);
    }

    /// Adds `hold` stationary cycles after the plan's last sample (none after an empty plan)
    /// and returns the map.
    pub(crate) fn finish(mut self, hold: u64) -> PhaseMap {
        if self.next > 0 {
            self.extend(false, hold);
        }
        self.close_stretch();
        self.map.total = self.next;
        self.map
    }

    /// Adds `count` cycles that are all moving or all stationary.
    fn extend(&mut self, moving: bool, count: u64) {
        if count == 0 {
            return;
        }
        if self.stretch.is_none_or(|(_, m)| m != moving) {
            self.close_stretch();
            self.stretch = Some((self.next, moving));
        }
        self.next += count;
    }

    /// Emits the intervals of the stretch that ends at `self.next`.
    fn close_stretch(&mut self) {
        let end = self.next;
        match self.stretch {
            None => {}
            Some((first, true)) => self.emit(first, Phase::Moving),
            Some((first, false)) => {
                // At most the second half: the settling right after a move is never rest.
                let window = if first > 0 {
                    self.rest_window.min((end - first) / 2)
                } else {
                    0
                };
                if end - window > first {
                    self.emit(first, Phase::Settling);
                }
                if window > 0 {
                    self.emit(end - window, Phase::Rest);
                }
            }
        }
    }

    fn emit(&mut self, first: u64, phase: Phase) {
        if self.map.intervals.last().is_none_or(|&(_, p)| p != phase) {
            self.map.intervals.push((first, phase));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::PlanarKinematics;
    use crate::planner::{Plan, PlannedMotion, plan_motion};
    use crate::stage::PlanarStage;

    const PLANS: [&str; 4] = [
        include_str!("../../../models/plans/quintic_50um.toml"),
        include_str!("../../../models/plans/circle_20um_rotation.toml"),
        include_str!("../../../models/plans/raster_40um.toml"),
        include_str!("../../../models/plans/spiral_25um.toml"),
    ];

    /// The per-sample classification the runtime used before [`PhaseMap`]: the reference.
    fn classify(motion: &PlannedMotion, hold: usize, rest_window: usize) -> Vec<Phase> {
        let n = motion.axes.qd.len();
        let total = n + if n > 0 { hold } else { 0 };
        let mut moving = Vec::with_capacity(total);
        for i in 0..total {
            let m = i < n
                && (motion.axes.qd[i].amax() > 0.0
                    || motion.tool.vel.get(i).is_some_and(|v| v.amax() > 0.0));
            moving.push(m);
        }
        let mut phases: Vec<Phase> = moving
            .iter()
            .map(|&m| if m { Phase::Moving } else { Phase::Settling })
            .collect();
        let mut i = 0;
        while i < total {
            if moving[i] {
                i += 1;
                continue;
            }
            let start = i;
            while i < total && !moving[i] {
                i += 1;
            }
            if start > 0 {
                let window = rest_window.min((i - start) / 2);
                for p in &mut phases[i - window..i] {
                    *p = Phase::Rest;
                }
            }
        }
        phases
    }

    fn streamed(motion: &PlannedMotion, hold: u64, rest_window: u64) -> PhaseMap {
        let mut b = PhaseBuilder::new(rest_window);
        for (qd, vel) in motion.axes.qd.iter().zip(&motion.tool.vel) {
            b.push(qd.amax() > 0.0 || vel.amax() > 0.0);
        }
        b.finish(hold)
    }

    #[test]
    fn run_length_phases_equal_the_per_sample_classification_on_the_shipped_plans() {
        let stage = PlanarStage::shipped().expect("stage");
        let kin = PlanarKinematics::new(&stage);
        for text in PLANS {
            let plan = Plan::from_toml_str(text).expect("plan");
            for rate in [1000.0, 2000.0] {
                let motion = plan_motion(&plan, &stage, &kin, rate).expect("feasible");
                for (hold, window) in [(200, 100), (0, 100), (200, 0), (0, 0), (7, 1_000_000)] {
                    let old = classify(&motion, hold, window);
                    let new = streamed(&motion, hold as u64, window as u64);
                    assert_eq!(new.total_cycles(), old.len() as u64, "{}", plan.name);
                    for (k, p) in old.iter().enumerate() {
                        assert_eq!(new.phase(k as u64), *p, "{} cycle {k}", plan.name);
                    }
                    // Past the end: the last phase.
                    assert_eq!(new.phase(u64::MAX), *old.last().expect("cycles"));
                    assert!(new.intervals.len() < 64, "{}", new.intervals.len());
                }
            }
        }
    }

    #[test]
    fn phases_of_hand_made_flag_sequences_equal_the_reference() {
        // Patterns with stretches of 0, 1, 2 and many samples, starting moving and stationary.
        let patterns: [&[bool]; 5] = [
            &[false, true, true, false, false, false, false, true, false],
            &[true, false, true, false, false, true],
            &[false, false, false],
            &[true],
            &[
                true, true, false, false, false, false, false, false, false, false,
            ],
        ];
        for flags in patterns {
            for (hold, window) in [(0, 0), (0, 2), (3, 1), (5, 100)] {
                let mut b = PhaseBuilder::new(window);
                for &m in flags {
                    b.push(m);
                }
                let new = b.finish(hold);
                let old = classify_flags(flags, hold as usize, window as usize);
                let got: Vec<Phase> = (0..new.total_cycles()).map(|k| new.phase(k)).collect();
                assert_eq!(got, old, "{flags:?} hold {hold} window {window}");
            }
        }
        assert_eq!(PhaseBuilder::new(5).finish(10).total_cycles(), 0);
        assert_eq!(PhaseMap::default().phase(3), Phase::Settling);
    }

    /// [`classify`] on bare flags (the plan samples' "moving?"), for hand-made patterns.
    fn classify_flags(flags: &[bool], hold: usize, rest_window: usize) -> Vec<Phase> {
        let n = flags.len();
        let mut motion = PlannedMotion {
            tool: Default::default(),
            axes: Default::default(),
            stats: crate::planner::PlanStats {
                duration_s: 0.0,
                samples: n,
                rate_hz: 1.0,
                max_axis_velocity_m_per_s: 0.0,
                max_axis_acceleration_m_per_s2: 0.0,
                stroke_usage_max: 0.0,
                voltage_range_v: (0.0, 0.0),
                inverse_condition_min: 1.0,
                notable_times_s: Vec::new(),
            },
        };
        for &m in flags {
            let v = if m { 1.0 } else { 0.0 };
            motion
                .axes
                .qd
                .push(crate::kinematics::AxisVector::new(v, 0.0, 0.0));
        }
        classify(&motion, hold, rest_window)
    }
}
