//! Regression: `prepare` held the whole sampled plan (about 150 bytes a sample, 200 MB for ten
//! minutes at 2 kHz). Now what it keeps, and what it allocates on the way, does not depend on
//! the plan's duration. Measured with a counting global allocator (this file is its own test
//! binary, with a single test, so no other test allocates concurrently).
#![allow(clippy::unwrap_used, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};

use manipulator::planner::Plan;
use manipulator::runtime::{RuntimeConfig, prepare};
use manipulator::stage::PlanarStage;

struct Counting;

static LIVE_BYTES: AtomicIsize = AtomicIsize::new(0);
static PEAK_BYTES: AtomicIsize = AtomicIsize::new(0);

fn grow(by: isize) {
    let live = LIVE_BYTES.fetch_add(by, Ordering::Relaxed) + by;
    PEAK_BYTES.fetch_max(live, Ordering::Relaxed);
}

// SAFETY: forwards to the system allocator unchanged and only counts the bytes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grow(layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        grow(-(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        grow(new_size as isize - layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The shipped 50 µm quintic plan followed by a dwell to `total_s` seconds.
fn quintic_then_dwell(total_s: f64) -> Plan {
    let text = format!(
        "{}\n[[segment]]\ntype = \"dwell\"\nduration_s = {}\n",
        include_str!("../../models/plans/quintic_50um.toml"),
        total_s - 0.15
    );
    Plan::from_toml_str(&text).unwrap()
}

/// Bytes `prepare` keeps, and the most it had allocated at once, for `plan`.
fn prepare_bytes(plan: &Plan, stage: &PlanarStage, cfg: &RuntimeConfig) -> (isize, isize) {
    let before = LIVE_BYTES.load(Ordering::Relaxed);
    PEAK_BYTES.store(before, Ordering::Relaxed);
    let prep = prepare(plan, stage, cfg).unwrap();
    let kept = LIVE_BYTES.load(Ordering::Relaxed) - before;
    let peak = PEAK_BYTES.load(Ordering::Relaxed) - before;
    // Every cycle's references are there, through the last.
    let last = prep.total_cycles() - 1;
    assert!(prep.axis_reference(0, last).x.abs() < 1e-12);
    drop(prep);
    (kept, peak)
}

#[test]
fn prepare_keeps_the_same_memory_for_ten_seconds_and_ten_minutes() {
    let stage = PlanarStage::shipped().unwrap();
    // The demo's configuration: 2 kHz.
    let cfg = RuntimeConfig::default();
    let (short_kept, short_peak) = prepare_bytes(&quintic_then_dwell(10.0), &stage, &cfg);
    let (long_kept, long_peak) = prepare_bytes(&quintic_then_dwell(600.0), &stage, &cfg);
    println!(
        "prepare: 10 s kept {short_kept} B (peak {short_peak} B), 10 min kept {long_kept} B (peak {long_peak} B)"
    );
    // 1.2 million samples: stored, the references alone would be about 190 MB.
    assert!(
        long_kept <= short_kept + 256,
        "kept {short_kept} B for 10 s, {long_kept} B for 10 min"
    );
    assert!(
        long_peak <= short_peak + 256,
        "peak {short_peak} B for 10 s, {long_peak} B for 10 min"
    );
    assert!(long_peak < 1 << 20, "peak {long_peak} B");
}
