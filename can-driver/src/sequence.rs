//! Sequence-number tracking for one stream (one node's axis command or reading stream,
//! or one node's packed stream).
//!
//! Sequence numbers are `u8` and wrap from 255 to 0. For a received number `s` and the
//! newest number seen so far `n`, the forward distance `d = s − n (mod 256)` classifies
//! the frame:
//!
//! | `d`        | meaning                                   | result                         |
//! |------------|-------------------------------------------|--------------------------------|
//! | 1          | in order                                  | `Ok(SeqStatus::InOrder)`       |
//! | 0          | repeated                                  | [`Error::SequenceDuplicate`]   |
//! | 2..=127    | `d − 1` frames lost; tracker moves to `s` | [`Error::SequenceGap`]         |
//! | 128..=255  | `256 − d` behind the newest: reordered or stale; tracker stays | [`Error::SequenceStale`] |
//!
//! A loss of 128 frames or more cannot be told from reordering by the number alone. So a
//! stream that continues in order from a "stale" number for [`RESYNC_AFTER`] frames in a
//! row is taken as a long loss: the tracker resynchronises to it and reports
//! `Ok(SeqStatus::Resynchronised)`. Such a loss is also caught by the receive-timeout
//! watchdog of the layer above, which this tracker does not replace.

use crate::errors::Error;

/// Consecutive in-order frames behind the newest number after which the tracker
/// resynchronises.
pub const RESYNC_AFTER: u8 = 3;

/// The outcome of an accepted sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqStatus {
    /// The first number of the stream.
    First,
    /// The number after the newest one.
    InOrder,
    /// The stream was resynchronised after a long loss (see the module docs).
    Resynchronised,
}

/// Counters kept by a [`SequenceTracker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqStats {
    /// Frames observed (all outcomes).
    pub received: u64,
    /// Frames missing, summed over all gaps.
    pub missed: u64,
    /// Number of gap events.
    pub gaps: u64,
    /// Duplicates observed.
    pub duplicates: u64,
    /// Stale or reordered frames observed.
    pub stale: u64,
    /// Resynchronisations after a long loss.
    pub resyncs: u64,
}

/// Tracks one stream's sequence numbers; see the module docs for the rules.
#[derive(Debug, Clone, Default)]
pub struct SequenceTracker {
    newest: Option<u8>,
    behind_run: Option<(u8, u8)>,
    stats: SeqStats,
}

impl SequenceTracker {
    /// A tracker that has seen nothing.
    pub const fn new() -> Self {
        Self {
            newest: None,
            behind_run: None,
            stats: SeqStats {
                received: 0,
                missed: 0,
                gaps: 0,
                duplicates: 0,
                stale: 0,
                resyncs: 0,
            },
        }
    }

    /// Forgets the stream (for example after the node rebooted); counters are kept.
    pub fn reset(&mut self) {
        self.newest = None;
        self.behind_run = None;
    }

    /// The newest accepted sequence number.
    pub const fn newest(&self) -> Option<u8> {
        self.newest
    }

    /// The counters so far.
    pub const fn stats(&self) -> SeqStats {
        self.stats
    }

    /// Observes a received sequence number.
    ///
    /// A gap is an error (frames were lost) but the number is accepted: the tracker moves
    /// to it, so the next in-order frame is `Ok`. A duplicate or stale number is not
    /// accepted.
    pub fn observe(&mut self, seq: u8) -> Result<SeqStatus, Error> {
        self.stats.received += 1;
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            return Ok(SeqStatus::First);
        };
        let d = seq.wrapping_sub(newest);
        match d {
            1 => {
                self.behind_run = None;
                self.newest = Some(seq);
                Ok(SeqStatus::InOrder)
            }
            0 => {
                self.stats.duplicates += 1;
                Err(Error::SequenceDuplicate { seq })
            }
            2..=127 => {
                self.behind_run = None;
                self.newest = Some(seq);
                self.stats.gaps += 1;
                self.stats.missed += u64::from(d - 1);
                Err(Error::SequenceGap {
                    expected: newest.wrapping_add(1),
                    got: seq,
                    missed: d - 1,
                })
            }
            _ => {
                let run = match self.behind_run {
                    Some((last, n)) if seq == last.wrapping_add(1) => n.saturating_add(1),
                    _ => 1,
                };
                if run >= RESYNC_AFTER {
                    self.behind_run = None;
                    self.newest = Some(seq);
                    self.stats.resyncs += 1;
                    return Ok(SeqStatus::Resynchronised);
                }
                self.behind_run = Some((seq, run));
                self.stats.stale += 1;
                Err(Error::SequenceStale {
                    newest,
                    got: seq,
                    behind: newest.wrapping_sub(seq),
                })
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::errors::ErrorKind;

    #[test]
    fn in_order_across_wrap() {
        let mut t = SequenceTracker::new();
        assert_eq!(t.observe(254).unwrap(), SeqStatus::First);
        assert_eq!(t.observe(255).unwrap(), SeqStatus::InOrder);
        assert_eq!(t.observe(0).unwrap(), SeqStatus::InOrder);
        assert_eq!(t.observe(1).unwrap(), SeqStatus::InOrder);
        assert_eq!(t.stats().missed, 0);
    }

    #[test]
    fn gap_reports_size_and_moves_on() {
        let mut t = SequenceTracker::new();
        t.observe(250).unwrap();
        // 251..=255, 0, 1 missing: 7 frames.
        match t.observe(2) {
            Err(Error::SequenceGap {
                expected,
                got,
                missed,
            }) => assert_eq!((expected, got, missed), (251, 2, 7)),
            other => panic!("{other:?}"),
        }
        assert_eq!(t.observe(3).unwrap(), SeqStatus::InOrder);
        assert_eq!(t.stats().missed, 7);
        assert_eq!(t.stats().gaps, 1);
    }

    #[test]
    fn duplicate_and_stale() {
        let mut t = SequenceTracker::new();
        t.observe(10).unwrap();
        t.observe(11).unwrap();
        assert_eq!(
            t.observe(11).unwrap_err().kind(),
            ErrorKind::SequenceDuplicate
        );
        match t.observe(9) {
            Err(Error::SequenceStale {
                newest,
                got,
                behind,
            }) => {
                assert_eq!((newest, got, behind), (11, 9, 2))
            }
            other => panic!("{other:?}"),
        }
        // Still expecting 12.
        assert_eq!(t.observe(12).unwrap(), SeqStatus::InOrder);
    }

    #[test]
    fn reordered_pair_is_one_gap_then_one_stale() {
        let mut t = SequenceTracker::new();
        t.observe(0).unwrap();
        assert_eq!(t.observe(2).unwrap_err().kind(), ErrorKind::SequenceGap);
        assert_eq!(t.observe(1).unwrap_err().kind(), ErrorKind::SequenceStale);
        assert_eq!(t.observe(3).unwrap(), SeqStatus::InOrder);
    }

    #[test]
    fn long_loss_resynchronises_after_three_in_order() {
        let mut t = SequenceTracker::new();
        t.observe(100).unwrap();
        // 200 frames lost: the stream continues at 100 + 201 = 45 (mod 256), which is
        // 55 behind 100.
        assert_eq!(t.observe(45).unwrap_err().kind(), ErrorKind::SequenceStale);
        assert_eq!(t.observe(46).unwrap_err().kind(), ErrorKind::SequenceStale);
        assert_eq!(t.observe(47).unwrap(), SeqStatus::Resynchronised);
        assert_eq!(t.observe(48).unwrap(), SeqStatus::InOrder);
        assert_eq!(t.stats().resyncs, 1);
    }
}
