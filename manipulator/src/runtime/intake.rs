//! Reading intake: which cycle a reading belongs to, and whether it is taken.
//!
//! Each reading stream (one per axis on classical CAN, the packed stream on CAN FD) has a
//! [`SequenceTracker`] (duplicates and stale numbers are refused, gaps counted) and an offset
//! between its `seq` and the cycle number mod 256, fixed by its first reading and fixed again
//! when a reading maps to a cycle not yet started (see [`cycle_of`]). A sample is taken
//! when it belongs to the current cycle, its sensor is valid and its position finite; the
//! verdict says why not otherwise. The intake never calls back into the controller: the
//! controller counts the verdicts and stops on the faults.

use std::time::Duration;

use can_driver::protocol::{AxisReading, AxisStatus, PackedReadings};
use can_driver::{SeqStatus, SequenceTracker};

/// What became of one axis's sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// Stored as the axis's reading of the current cycle.
    Taken,
    /// Not of the current cycle, or a duplicate or stale sequence number.
    Late,
    /// Sensor not valid, or a position that is not a finite number.
    Invalid,
    /// The node reports an axis fault.
    AxisFault,
    /// The node has the axis in safe stop (while running); whether its watchdog expired.
    SafeStop {
        /// The command watchdog expired (rather than a requested safe stop).
        watchdog_expired: bool,
    },
    /// While running, the node says the axis's output is not driven, with no fault and no
    /// safe stop: its CiA 402 drive left Operation enabled (a controlword of another master,
    /// an NMT state change), not by this controller's request. An AXIS_READING names the
    /// drive state in its statusword (`0x6041`); a packed reading carries only the flags.
    OutputDisabled {
        /// The statusword the reading carried.
        statusword: Option<u16>,
    },
}

/// One reading stream: its sequence tracker and the offset between its `seq` and the cycle
/// number mod 256 (fixed by its first reading).
#[derive(Debug, Clone, Default)]
struct ReadingStream {
    tracker: SequenceTracker,
    offset: Option<u8>,
}

/// The intake of a run's readings: one stream per axis and the packed one.
#[derive(Debug, Clone)]
pub(crate) struct Intake {
    /// The AXIS_READING stream of each axis of the run, in axis order.
    axis_streams: Vec<ReadingStream>,
    /// The PACKED_READINGS stream (CAN FD).
    packed_stream: ReadingStream,
    /// Each axis's reading of the current cycle: position m and receive time.
    readings: Vec<Option<(f64, Duration)>>,
    /// Cycles ahead that mark an offset fixed by a late first reading:
    /// `max_consecutive_missed + 1`.
    window: u32,
    resyncs: u64,
}

/// The cycle the controller is in: its number mod 256 while a cycle is open, and whether the
/// run is past its startup (a safe stop only counts then).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Now {
    /// `Some(k mod 256)` inside cycle k, `None` between cycles or before the first.
    pub cycle: Option<u8>,
    /// The run is running (not starting).
    pub running: bool,
}

impl Intake {
    /// An intake for `axes` axes that rides through up to `max_consecutive_missed` missed
    /// readings.
    pub(crate) fn new(axes: usize, max_consecutive_missed: u32) -> Self {
        Self {
            axis_streams: vec![ReadingStream::default(); axes],
            packed_stream: ReadingStream::default(),
            readings: vec![None; axes],
            window: max_consecutive_missed.saturating_add(1),
            resyncs: 0,
        }
    }

    /// Forgets the readings of the last cycle (at each SYNC).
    pub(crate) fn begin_cycle(&mut self) {
        self.readings.fill(None);
    }

    /// The readings of the current cycle: position m and receive time, per axis.
    pub(crate) fn readings(&self) -> &[Option<(f64, Duration)>] {
        &self.readings
    }

    /// Whether every axis's reading of the current cycle is in.
    pub(crate) fn complete(&self) -> bool {
        self.readings.iter().all(Option::is_some)
    }

    /// Sequence gaps seen over all streams.
    pub(crate) fn gaps(&self) -> u64 {
        self.axis_streams
            .iter()
            .chain([&self.packed_stream])
            .map(|s| s.tracker.stats().gaps)
            .sum()
    }

    /// Offsets fixed again (see [`cycle_of`]).
    pub(crate) fn resyncs(&self) -> u64 {
        self.resyncs
    }

    /// One AXIS_READING; `None` for an axis this run does not drive (ignored).
    pub(crate) fn axis_reading(
        &mut self,
        r: &AxisReading,
        now: Now,
        at: Duration,
    ) -> Option<Verdict> {
        let i = usize::from(r.axis.get());
        let stream = self.axis_streams.get_mut(i)?;
        if !accepted(stream.tracker.observe(r.seq)) {
            return Some(Verdict::Late);
        }
        let cycle = cycle_of(stream, r.seq, now.cycle, self.window, &mut self.resyncs);
        Some(
            match self.take(i, cycle, now, r.status(), r.position_m, at) {
                Verdict::OutputDisabled { .. } => Verdict::OutputDisabled {
                    statusword: Some(r.statusword.0),
                },
                v => v,
            },
        )
    }

    /// One PACKED_READINGS: a verdict per axis it carries, or one [`Verdict::Late`] for the
    /// frame when its sequence number is refused.
    pub(crate) fn packed(
        &mut self,
        p: &PackedReadings,
        now: Now,
        at: Duration,
    ) -> Vec<(usize, Verdict)> {
        let stream = &mut self.packed_stream;
        if !accepted(stream.tracker.observe(p.seq)) {
            return vec![(0, Verdict::Late)];
        }
        let cycle = cycle_of(stream, p.seq, now.cycle, self.window, &mut self.resyncs);
        let mut out = Vec::with_capacity(self.readings.len());
        for (i, s) in p.samples.iter().enumerate().take(self.readings.len()) {
            if let Some(s) = s {
                out.push((i, self.take(i, cycle, now, s.status, s.position_m, at)));
            }
        }
        out
    }

    fn take(
        &mut self,
        i: usize,
        cycle: Option<u8>,
        now: Now,
        status: AxisStatus,
        position_m: f64,
        at: Duration,
    ) -> Verdict {
        if status.contains(AxisStatus::AXIS_FAULT) {
            return Verdict::AxisFault;
        }
        let watchdog_expired = status.contains(AxisStatus::WATCHDOG_EXPIRED);
        if now.running && (watchdog_expired || status.contains(AxisStatus::SAFE_STOP)) {
            return Verdict::SafeStop { watchdog_expired };
        }
        if now.running && !status.contains(AxisStatus::OUTPUT_ENABLED) {
            return Verdict::OutputDisabled { statusword: None };
        }
        if cycle.is_none() || cycle != now.cycle {
            return Verdict::Late;
        }
        if !status.contains(AxisStatus::SENSOR_VALID) || !position_m.is_finite() {
            return Verdict::Invalid;
        }
        self.readings[i] = Some((position_m, at));
        Verdict::Taken
    }
}

/// The cycle (mod 256) a reading of `stream` with `seq` belongs to; `None` outside a cycle.
///
/// A reading cannot answer a SYNC that has not been sent: one that maps up to `window`
/// (`max_consecutive_missed + 1`) cycles *ahead* of the current cycle shows that the offset
/// was fixed by a late first reading (which answered an earlier SYNC than the one it arrived
/// after). The offset is then fixed again on this reading, which belongs to the current
/// cycle, and `resyncs` counts it; otherwise every later on-time reading would count as late.
fn cycle_of(
    stream: &mut ReadingStream,
    seq: u8,
    current: Option<u8>,
    window: u32,
    resyncs: &mut u64,
) -> Option<u8> {
    let now = current?;
    let offset = *stream.offset.get_or_insert(seq.wrapping_sub(now));
    let rel = seq.wrapping_sub(offset);
    let ahead = rel.wrapping_sub(now) as i8;
    if ahead > 0 && u32::from(ahead.unsigned_abs()) <= window {
        stream.offset = Some(seq.wrapping_sub(now));
        *resyncs += 1;
        return Some(now);
    }
    Some(rel)
}

/// Whether a sequence number was accepted: in order, first, resynchronised, or after a gap
/// (frames lost before it); duplicates and stale numbers are not.
fn accepted(r: Result<SeqStatus, can_driver::Error>) -> bool {
    match r {
        Ok(_) => true,
        Err(e) => e.kind() == can_driver::ErrorKind::SequenceGap,
    }
}

#[cfg(test)]
mod tests {
    use can_driver::protocol::{AxisSample, Statusword};
    use can_driver::{AxisIndex, MAX_AXES, NodeId};

    use super::*;

    const VALID: u8 = AxisStatus::SENSOR_VALID | AxisStatus::OUTPUT_ENABLED;
    const T: Duration = Duration::from_micros(300);

    fn reading(axis: u8, seq: u8, status: u8, position_m: f64) -> AxisReading {
        AxisReading {
            node: NodeId::DEFAULT,
            axis: AxisIndex::new(axis).unwrap(),
            seq,
            statusword: Statusword::from_status(AxisStatus::from_bits(status)),
            applied_seq: 0,
            position_m,
        }
    }

    fn running(cycle: u8) -> Now {
        Now {
            cycle: Some(cycle),
            running: true,
        }
    }

    #[test]
    fn a_node_that_counts_from_elsewhere_is_followed_and_a_late_reading_is_refused() {
        let mut intake = Intake::new(3, 5);
        // The node answered 7 SYNCs before this run: seq = k + 7.
        for k in 0..3u8 {
            intake.begin_cycle();
            let v = intake.axis_reading(&reading(0, k + 7, VALID, 1e-6), running(k), T);
            assert_eq!(v, Some(Verdict::Taken), "cycle {k}");
            assert_eq!(intake.readings()[0], Some((1e-6, T)));
        }
        // Cycle 3's reading is missed; it arrives during cycle 4, then cycle 4's own.
        intake.begin_cycle();
        assert_eq!(intake.readings()[0], None);
        let late = intake.axis_reading(&reading(0, 10, VALID, 1e-6), running(4), T);
        assert_eq!(late, Some(Verdict::Late));
        let own = intake.axis_reading(&reading(0, 11, VALID, 2e-6), running(4), T);
        assert_eq!(own, Some(Verdict::Taken));
        // The same number again is a duplicate.
        let dup = intake.axis_reading(&reading(0, 11, VALID, 2e-6), running(4), T);
        assert_eq!(dup, Some(Verdict::Late));
        assert_eq!((intake.gaps(), intake.resyncs()), (0, 0));
        assert!(!intake.complete(), "axes 1 and 2 have no reading");
    }

    #[test]
    fn a_late_first_reading_is_corrected_by_the_next_on_time_one() {
        let mut intake = Intake::new(3, 5);
        // Cycle 0's reading (seq 0) arrives only in cycle 1: the offset is fixed one off.
        intake.begin_cycle();
        assert_eq!(
            intake.axis_reading(&reading(0, 0, VALID, 0.0), running(1), T),
            Some(Verdict::Taken)
        );
        // Cycle 2's reading (seq 2) maps to cycle 3, not yet started: the offset is fixed
        // again and the reading is cycle 2's.
        intake.begin_cycle();
        assert_eq!(
            intake.axis_reading(&reading(0, 2, VALID, 0.0), running(2), T),
            Some(Verdict::Taken)
        );
        assert_eq!(intake.resyncs(), 1);
        // seq 1 was never seen: one gap.
        assert_eq!(intake.gaps(), 1);
        // From here on the mapping holds: seq 3 is cycle 3's.
        intake.begin_cycle();
        assert_eq!(
            intake.axis_reading(&reading(0, 3, VALID, 0.0), running(3), T),
            Some(Verdict::Taken)
        );
        assert_eq!(intake.resyncs(), 1);
    }

    #[test]
    fn the_resync_window_is_max_missed_plus_one_cycles() {
        // max_consecutive_missed 5: a reading 6 cycles ahead is a wrong offset, 7 is late.
        for (ahead, verdict, resyncs) in [(6u8, Verdict::Taken, 1), (7, Verdict::Late, 0)] {
            let mut intake = Intake::new(3, 5);
            intake.axis_reading(&reading(0, 100, VALID, 0.0), running(10), T);
            let v = intake.axis_reading(&reading(0, 101 + ahead, VALID, 0.0), running(11), T);
            assert_eq!(
                (v, intake.resyncs()),
                (Some(verdict), resyncs),
                "{ahead} ahead"
            );
        }
    }

    #[test]
    fn statuses_outside_a_cycle_and_foreign_axes() {
        let mut intake = Intake::new(3, 5);
        let fault = AxisStatus::AXIS_FAULT | VALID;
        assert_eq!(
            intake.axis_reading(&reading(0, 0, fault, 0.0), running(0), T),
            Some(Verdict::AxisFault)
        );
        let stop = AxisStatus::SAFE_STOP | VALID;
        assert_eq!(
            intake.axis_reading(&reading(1, 0, stop, 0.0), running(0), T),
            Some(Verdict::SafeStop {
                watchdog_expired: false
            })
        );
        let dog = AxisStatus::WATCHDOG_EXPIRED | VALID;
        assert_eq!(
            intake.axis_reading(&reading(2, 0, dog, 0.0), running(0), T),
            Some(Verdict::SafeStop {
                watchdog_expired: true
            })
        );
        // Before the run, a safe stop is where the node rests: the reading is taken.
        let mut intake = Intake::new(3, 5);
        let starting = Now {
            cycle: Some(0),
            running: false,
        };
        assert_eq!(
            intake.axis_reading(&reading(0, 0, stop, 0.0), starting, T),
            Some(Verdict::Taken)
        );
        assert_eq!(
            intake.axis_reading(
                &reading(1, 0, AxisStatus::OUTPUT_ENABLED, 0.0),
                running(0),
                T
            ),
            Some(Verdict::Invalid),
            "sensor not valid"
        );
        // A valid reading of an axis whose output is not driven, while running: the drive
        // left Operation enabled. Before the run it is where the axis rests: taken.
        let off = AxisStatus::SENSOR_VALID;
        // Statusword::from_status: Switch on disabled 0x0240 with sensor valid 0x0100.
        assert_eq!(
            intake.axis_reading(&reading(1, 1, off, 0.0), running(1), T),
            Some(Verdict::OutputDisabled {
                statusword: Some(0x0340)
            })
        );
        let mut fresh = Intake::new(3, 5);
        assert_eq!(
            fresh.axis_reading(&reading(1, 0, off, 0.0), starting, T),
            Some(Verdict::Taken)
        );
        assert_eq!(
            intake.axis_reading(&reading(2, 0, VALID, f64::NAN), running(0), T),
            Some(Verdict::Invalid)
        );
        let between = Now {
            cycle: None,
            running: true,
        };
        assert_eq!(
            intake.axis_reading(&reading(2, 1, VALID, 0.0), between, T),
            Some(Verdict::Late)
        );
        assert_eq!(
            intake.axis_reading(&reading(3, 0, VALID, 0.0), running(0), T),
            None
        );
    }

    #[test]
    fn a_packed_frame_gives_one_verdict_per_axis_it_carries() {
        let mut intake = Intake::new(3, 5);
        let sample = |status, position_m| {
            Some(AxisSample {
                status: AxisStatus::from_bits(status),
                position_m,
            })
        };
        let mut samples = [None; MAX_AXES];
        samples[0] = sample(VALID, 1e-6);
        samples[2] = sample(AxisStatus::OUTPUT_ENABLED, 3e-6);
        samples[4] = sample(VALID, 5e-6);
        let p = PackedReadings {
            node: NodeId::DEFAULT,
            seq: 40,
            applied_seq: 0,
            samples,
        };
        assert_eq!(
            intake.packed(&p, running(0), T),
            vec![(0, Verdict::Taken), (2, Verdict::Invalid)],
            "axis 4 is not one of the run's three"
        );
        assert_eq!(intake.readings()[0], Some((1e-6, T)));
        assert_eq!(
            intake.packed(&p, running(0), T),
            vec![(0, Verdict::Late)],
            "duplicate"
        );
    }

    #[test]
    fn one_to_six_axes_each_have_their_stream() {
        for axes in [1usize, 6] {
            let mut intake = Intake::new(axes, 5);
            intake.begin_cycle();
            for a in 0..axes as u8 {
                // Each axis's node counts from elsewhere: its own offset.
                let v =
                    intake.axis_reading(&reading(a, 10 * a, VALID, f64::from(a)), running(0), T);
                assert_eq!(v, Some(Verdict::Taken), "{axes} axes, axis {a}");
                assert_eq!(intake.complete(), usize::from(a) + 1 == axes);
            }
            assert_eq!(intake.readings().len(), axes);
            assert_eq!(intake.readings()[axes - 1], Some(((axes - 1) as f64, T)));
            if axes < MAX_AXES {
                let beyond = reading(axes as u8, 0, VALID, 0.0);
                assert_eq!(intake.axis_reading(&beyond, running(0), T), None);
            }
            // The next cycle: every stream advances by one from its own offset.
            intake.begin_cycle();
            assert!(!intake.complete());
            for a in 0..axes as u8 {
                let v = intake.axis_reading(&reading(a, 10 * a + 1, VALID, 0.0), running(1), T);
                assert_eq!(v, Some(Verdict::Taken));
            }
            assert!(intake.complete());
            assert_eq!((intake.gaps(), intake.resyncs()), (0, 0));
        }
    }
}
