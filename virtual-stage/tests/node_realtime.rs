//! The virtual node's real-time loop (`run_realtime`, as `flexstage sim` runs it) on the
//! in-process bus with the real monotonic clock: a controller thread plays 1 kHz cycles.

mod node_common;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use can_driver::protocol::{AxisCommand, Nmt, NmtCommand, NodeState, Sync};
use can_driver::{AxisIndex, BusConfig, InProcessBus, Message, MonotonicClock, Transport};
use node_common::*;
use virtual_stage::{NodeHysteresis, StageNode, UncoupledStage};

#[test]
fn run_realtime_answers_syncs_and_ends_on_nmt_stop() {
    let bus =
        InProcessBus::new(BusConfig::default(), Arc::new(MonotonicClock::new())).expect("bus");
    let ctl = bus.endpoint();
    let mut config = quiet_config();
    config.loop_rate_hz = 1000.0;
    config.command_watchdog_periods = 50;
    let mut node = StageNode::new(
        bus.endpoint(),
        UncoupledStage::new(&axes(), NodeHysteresis::None),
        &drives(),
        config,
    )
    .expect("node");
    node.set_exit_on_nmt_stop(true);
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let worker = std::thread::spawn(move || {
        let stats = node.run_realtime(&flag).expect("run");
        (stats, node.state())
    });
    let id = can_driver::NodeId::DEFAULT;
    ctl.send_message(&Message::Nmt(Nmt {
        command: NmtCommand::Start,
        target: None,
    }))
    .expect("send");
    for request in node_common::enable_requests(id, 3) {
        ctl.send_message(&request).expect("send");
    }
    std::thread::sleep(Duration::from_millis(20));
    let period = Duration::from_millis(1);
    let start = Instant::now();
    let cycles = 200u32;
    let mut got = 0;
    let mut last_pos = 0.0;
    for k in 0..cycles {
        ctl.send_message(&Message::Sync(Sync::PLAIN)).expect("sync");
        let mut n = 0;
        let deadline = Instant::now() + Duration::from_millis(200);
        while n < 3 && Instant::now() < deadline {
            if let Some(rx) = ctl.recv_timeout(Duration::from_millis(50)).expect("recv")
                && let Some(Message::AxisReading(r)) =
                    rx.frame().and_then(|f| Message::decode(f).ok())
            {
                n += 1;
                if r.axis.get() == 0 {
                    last_pos = r.position_m;
                }
            }
        }
        got += n;
        for a in 0..3u8 {
            ctl.send_message(&Message::AxisCommand(AxisCommand {
                node: id,
                axis: AxisIndex::new(a).expect("axis"),
                seq: k as u8,
                voltage_v: 35.0,
                controlword: AxisCommand::ENABLE_OPERATION,
            }))
            .expect("cmd");
        }
        let next = start + period * (k + 1);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    ctl.send_message(&Message::Nmt(Nmt {
        command: NmtCommand::Stop,
        target: None,
    }))
    .expect("stop");
    let (stats, state) = worker.join().expect("join");
    assert_eq!(got, 3 * cycles as usize, "every SYNC answered");
    assert_eq!(stats.syncs, u64::from(cycles));
    assert_eq!(stats.watchdog_trips, 0);
    assert_eq!(state, NodeState::Stopped);
    // 35 V held for ~0.2 s: settled at (35 V)/k − x₀ = 20 µm.
    assert!((last_pos - 20e-6).abs() < 1e-9, "{last_pos}");
}
