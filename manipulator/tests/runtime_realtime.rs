//! The real-time loop over the in-process bus on the monotonic clock, with the test-double
//! stage in its own thread: the same controller calls as the simulated-time loop.
#![allow(clippy::unwrap_used)]

mod runtime_common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use can_driver::{BusConfig, InProcessBus, MonotonicClock};
use manipulator::planner::Plan;
use manipulator::runtime::{
    Controller, RealtimeConfig, RunState, RuntimeConfig, StopReason, prepare, run_realtime,
};
use manipulator::stage::PlanarStage;
use runtime_common::{
    Faults, SHORT_PLAN, TestStage, classical_1khz, file_streams, finish_into, out_dir,
};

#[test]
fn the_realtime_loop_runs_the_plan_to_the_end() {
    let stage_desc = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(SHORT_PLAN).unwrap();
    let cfg = RuntimeConfig {
        // Scheduling on a loaded test machine is not what this test is about.
        max_consecutive_missed: 100,
        ..classical_1khz()
    };
    let prep = prepare(&plan, &stage_desc, &cfg).unwrap();
    let bus = InProcessBus::new(BusConfig::default(), Arc::new(MonotonicClock::new())).unwrap();
    let out = out_dir("realtime");
    let mut ctl = Controller::new(prep, bus.endpoint(), file_streams(&out)).unwrap();
    let mut stage = TestStage::new(bus.endpoint(), &stage_desc, Faults::default(), false);
    let stop = Arc::new(AtomicBool::new(false));
    let node_stop = Arc::clone(&stop);
    // The node keeps polling after the loop returns until it has read the safe stop (or 2 s
    // have passed), so a loaded machine cannot end the test before the last frame is handled.
    let node = std::thread::spawn(move || {
        let mut stopped_at = None;
        loop {
            stage.poll();
            if node_stop.load(Ordering::Relaxed) {
                let t = *stopped_at.get_or_insert_with(Instant::now);
                if stage.safe_stop_received || t.elapsed() > Duration::from_secs(2) {
                    break;
                }
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        stage
    });
    let mut progress = 0;
    let report = run_realtime(&mut ctl, &RealtimeConfig::default(), |k| progress = k);
    stop.store(true, Ordering::Relaxed);
    let stage = node.join().unwrap();
    report.unwrap();
    assert_eq!(ctl.state(), &RunState::Stopped(StopReason::Completed));
    assert_eq!(progress, ctl.total_cycles());
    let s = finish_into(ctl, &out).summary;
    println!("{}", s.table());
    assert!(s.completed, "{}", s.stop_reason);
    assert!(stage.safe_stop_received);
    // Real time: reading in → command out takes some time, and less than a period. A completed
    // run had readings (100 missed in a row would have been sensor silence), so it measured.
    assert!(
        s.missed_cycles < s.planned_cycles,
        "{} missed",
        s.missed_cycles
    );
    assert!(s.latency_max_s > 0.0, "{}", s.latency_max_s);
    assert!(s.latency_p50_s < 1e-3, "{}", s.latency_p50_s);
}
