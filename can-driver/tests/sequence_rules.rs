//! The sequence tracker against the table of its module docs, at every boundary of the
//! distance d = s − n (mod 256), with every counter checked exactly. Expected values are
//! worked out by hand from the table, not from the code.

use can_driver::sequence::RESYNC_AFTER;
use can_driver::{Error, SeqStats, SeqStatus, SequenceTracker};

// `Error` has no `PartialEq`: outcomes are compared by their `Debug` text, which shows every
// field.
fn obs(t: &mut SequenceTracker, s: u8) -> String {
    format!("{:?}", t.observe(s))
}
fn ok(s: SeqStatus) -> String {
    format!("{:?}", Ok::<SeqStatus, Error>(s))
}
fn err(e: Error) -> String {
    format!("{:?}", Err::<SeqStatus, Error>(e))
}

fn tracker_at(n: u8) -> SequenceTracker {
    let mut t = SequenceTracker::new();
    assert_eq!(obs(&mut t, n), ok(SeqStatus::First));
    t
}

#[test]
fn a_gap_of_127_is_a_gap_of_126_lost_and_128_is_stale() {
    // d = 127 from 200: 200 + 127 = 327 = 71 (mod 256); 126 frames lost, tracker moves.
    let mut t = tracker_at(200);
    assert_eq!(
        obs(&mut t, 71),
        err(Error::SequenceGap {
            expected: 201,
            got: 71,
            missed: 126
        })
    );
    assert_eq!(t.newest(), Some(71));
    assert_eq!(obs(&mut t, 72), ok(SeqStatus::InOrder));
    assert_eq!(
        t.stats(),
        SeqStats {
            received: 3,
            missed: 126,
            gaps: 1,
            ..SeqStats::default()
        }
    );

    // d = 128 from 200: 72 (mod 256) is 128 behind; stale, tracker stays at 200.
    let mut t = tracker_at(200);
    assert_eq!(
        obs(&mut t, 72),
        err(Error::SequenceStale {
            newest: 200,
            got: 72,
            behind: 128
        })
    );
    assert_eq!(t.newest(), Some(200));
    assert_eq!(
        t.stats(),
        SeqStats {
            received: 2,
            stale: 1,
            ..SeqStats::default()
        }
    );
}

#[test]
fn the_smallest_gap_and_the_oldest_stale_number() {
    // d = 2: one frame lost.
    let mut t = tracker_at(255);
    assert_eq!(
        obs(&mut t, 1),
        err(Error::SequenceGap {
            expected: 0,
            got: 1,
            missed: 1
        })
    );
    // d = 255: one behind.
    assert_eq!(
        obs(&mut t, 0),
        err(Error::SequenceStale {
            newest: 1,
            got: 0,
            behind: 1
        })
    );
    // Duplicate of the newest: rejected, not accepted as a move.
    assert_eq!(obs(&mut t, 1), err(Error::SequenceDuplicate { seq: 1 }));
    assert_eq!(t.newest(), Some(1));
    assert_eq!(
        t.stats(),
        SeqStats {
            received: 4,
            missed: 1,
            gaps: 1,
            duplicates: 1,
            stale: 1,
            resyncs: 0
        }
    );
}

#[test]
fn resynchronisation_needs_three_consecutive_numbers_in_a_row() {
    assert_eq!(RESYNC_AFTER, 3, "the module docs and these cases assume 3");
    let mut t = tracker_at(100);
    // 10, 11 (a run of two), then 13 breaks the run: 13 starts a new run of one.
    for s in [10u8, 11, 13] {
        assert!(
            matches!(t.observe(s), Err(Error::SequenceStale { .. })),
            "{s}"
        );
    }
    // 14 is the second of the new run: still stale.
    assert!(matches!(t.observe(14), Err(Error::SequenceStale { .. })));
    assert_eq!(t.newest(), Some(100));
    // 15 is the third in a row: resynchronised to 15, not counted as stale.
    assert_eq!(obs(&mut t, 15), ok(SeqStatus::Resynchronised));
    assert_eq!(t.newest(), Some(15));
    assert_eq!(obs(&mut t, 16), ok(SeqStatus::InOrder));
    assert_eq!(
        t.stats(),
        SeqStats {
            received: 7,
            stale: 4,
            resyncs: 1,
            ..SeqStats::default()
        }
    );
}

#[test]
fn an_in_order_frame_or_a_gap_ends_a_stale_run() {
    let mut t = tracker_at(100);
    assert!(t.observe(10).is_err());
    assert!(t.observe(11).is_err());
    // The stream itself continues: the run of stale numbers must start over.
    assert_eq!(obs(&mut t, 101), ok(SeqStatus::InOrder));
    assert!(
        t.observe(12).is_err(),
        "12 follows 11, but the run was broken"
    );
    assert!(t.observe(13).is_err());
    assert_eq!(t.newest(), Some(101));
    // A gap also breaks it.
    assert!(matches!(t.observe(103), Err(Error::SequenceGap { .. })));
    assert!(t.observe(14).is_err());
    assert!(t.observe(15).is_err());
    assert_eq!(t.newest(), Some(103));
    assert_eq!(obs(&mut t, 16), ok(SeqStatus::Resynchronised));
}

#[test]
fn reset_forgets_the_stream_but_keeps_the_counters() {
    let mut t = tracker_at(5);
    assert!(t.observe(9).is_err()); // 3 lost
    t.reset();
    assert_eq!(t.newest(), None);
    assert_eq!(obs(&mut t, 200), ok(SeqStatus::First));
    assert_eq!(
        t.stats(),
        SeqStats {
            received: 3,
            missed: 3,
            gaps: 1,
            ..SeqStats::default()
        }
    );
    // A stale run before the reset does not count after it.
    assert!(t.observe(100).is_err());
    assert!(t.observe(101).is_err());
    t.reset();
    assert_eq!(obs(&mut t, 150), ok(SeqStatus::First));
    assert!(
        matches!(t.observe(102), Err(Error::SequenceStale { .. })),
        "the third of a run begun before the reset must not resynchronise"
    );
}
