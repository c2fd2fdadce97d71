//! The recorder and the statistics keep O(1) state: a million cycles into a sink allocate
//! nothing that stays. Measured with a counting global allocator (this file is its own test
//! binary, with a single test, so no other test allocates concurrently).
#![allow(clippy::unwrap_used, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::Duration;

use can_driver::{CanId, Frame};
use manipulator::runtime::record::{AxisRecord, CandumpLog, CycleRecord, TraceWriter};
use manipulator::runtime::stats::{Decimator, ErrorStat, LatencyHistogram};

struct Counting;

static LIVE_BYTES: AtomicIsize = AtomicIsize::new(0);

// SAFETY: forwards to the system allocator unchanged and only counts the bytes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE_BYTES.fetch_add(layout.size() as isize, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE_BYTES.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE_BYTES.fetch_add(
            new_size as isize - layout.size() as isize,
            Ordering::Relaxed,
        );
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_million_cycles_of_recording_do_not_grow_memory() {
    let names = ["a".to_string(), "b".to_string(), "c".to_string()];
    let mut trace = TraceWriter::new(std::io::sink(), &names).unwrap();
    let mut dump = CandumpLog::new(std::io::sink(), "vcan0");
    let mut stat = [ErrorStat::default(); 3];
    let mut latency = LatencyHistogram::default();
    let mut plot = Decimator::new(4000);
    let frame = Frame::new(CanId::standard(0x181).unwrap(), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    let mut cycle = |k: u64| {
        let t = k as f64 * 5e-4;
        let e = (t * 7.0).sin() * 1e-9;
        let axes = [AxisRecord {
            reference_m: t * 1e-6,
            measured_m: (!k.is_multiple_of(97)).then_some(t * 1e-6 + e),
            command_v: 25.0 + e * 1e9,
            sigma_m: e,
        }; 3];
        trace
            .write(&CycleRecord {
                cycle: k,
                t_s: t,
                phase: "moving",
                axes: &axes,
                tool_ref: [t, -t, 0.0],
                tool_measured: Some([t + e, -t, 1e-9]),
                latency_s: Some(1e-5),
            })
            .unwrap();
        for _ in 0..7 {
            dump.log(Duration::from_secs_f64(t), &frame).unwrap();
        }
        for s in &mut stat {
            s.add(e, t);
        }
        latency.add(Duration::from_nanos(k % 50_000));
        plot.push(t, e);
    };
    for k in 0..10_000 {
        cycle(k);
    }
    let warm = LIVE_BYTES.load(Ordering::Relaxed);
    for k in 10_000..1_000_000 {
        cycle(k);
    }
    let after = LIVE_BYTES.load(Ordering::Relaxed);
    // Nothing per cycle stays allocated (a few bytes of slack for formatting internals).
    assert!(
        after - warm <= 1024,
        "grew by {} bytes over 990k cycles",
        after - warm
    );
    assert_eq!(trace.rows(), 1_000_000);
    assert_eq!(dump.frames(), 7_000_000);
    assert!(plot.points().len() <= 4000 && plot.points().len() >= 2000);
    assert_eq!(plot.seen(), 1_000_000);
    assert!(latency.quantile_s(0.5) > 0.0 && latency.max_s() < 50e-6);
}
