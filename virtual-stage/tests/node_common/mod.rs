//! A small controller stand-in for the virtual node's tests: it plays the demo loop's part over
//! the in-process bus with a `ManualClock` (per cycle k: clock to k·T, SYNC, node poll, read the
//! readings, send commands, node poll), and records every frame the node sends.
#![allow(dead_code)]

use std::sync::Arc;
use std::time::Duration;

use can_driver::protocol::{AxisCommand, AxisReading, Heartbeat, Nmt, NmtCommand, SdoFrame, Sync};
use can_driver::{
    AxisIndex, BusConfig, BusEndpoint, Clock, InProcessBus, ManualClock, Message, NodeId, Transport,
};
use models::pea::PeaParams;
use virtual_stage::{AxisDrive, NodeConfig, StageNode, StagePhysics, UncoupledStage};
use virtual_stage::{NodeHysteresis, PeaAxis};

/// Amplifier range of the test axes, V.
pub const V_MIN: f64 = -20.0;
/// Amplifier range of the test axes, V.
pub const V_MAX: f64 = 120.0;
/// Rest voltage of the test axes: k·x₀ = 5e5 · 50 µm, V.
pub const V_REST: f64 = 25.0;

/// Three paper-Table-I axes (k 5e5 V/m, b 20 V·s/m, m 5e-4 V·s²/m), x₀ = 50 µm.
pub fn axes() -> [PeaAxis; 3] {
    [PeaAxis {
        pea: PeaParams {
            m: 5e-4,
            b: 20.0,
            k: 5e5,
        },
        rest_extension_m: 50e-6,
    }; 3]
}

/// The drives of [`axes`]: −20 … 120 V, rest 25 V.
pub fn drives() -> Vec<AxisDrive> {
    vec![
        AxisDrive {
            hardware_min_v: V_MIN,
            hardware_max_v: V_MAX,
            rest_voltage_v: V_REST,
        };
        3
    ]
}

/// A noiseless config at 2 kHz.
pub fn quiet_config() -> NodeConfig {
    let mut c = NodeConfig::default();
    c.sensor.noise_rms_m = 0.0;
    c.sensor.quantum_m = 0.0;
    c
}

/// A received frame, decoded, with its bus timestamp.
#[derive(Debug, Clone, Copy)]
pub struct Seen {
    pub at: Duration,
    pub message: Message,
}

pub struct Harness<P: StagePhysics> {
    pub clock: Arc<ManualClock>,
    pub bus: InProcessBus,
    pub ctl: BusEndpoint,
    pub node: StageNode<BusEndpoint, P>,
    pub period: Duration,
    pub cycle: u32,
    pub seen: Vec<Seen>,
    pub cmd_seq: [u8; 3],
    pub node_id: NodeId,
}

impl Harness<UncoupledStage> {
    /// A node on uncoupled Table-I axes without hysteresis.
    pub fn uncoupled(config: NodeConfig) -> Self {
        Self::with_physics(
            UncoupledStage::new(&axes(), NodeHysteresis::None),
            &drives(),
            config,
        )
    }
}

impl<P: StagePhysics> Harness<P> {
    pub fn with_physics(physics: P, drives: &[AxisDrive], config: NodeConfig) -> Self {
        let clock = ManualClock::new();
        let bus = InProcessBus::new(BusConfig::default(), clock.clone()).expect("bus");
        let ctl = bus.endpoint();
        let node_id = NodeId::new(config.node_id).expect("node id");
        let period = Duration::from_secs_f64(1.0 / config.loop_rate_hz);
        let node = StageNode::new(bus.endpoint(), physics, drives, config).expect("node");
        Self {
            clock,
            bus,
            ctl,
            node,
            period,
            cycle: 0,
            seen: Vec::new(),
            cmd_seq: [0; 3],
            node_id,
        }
    }

    /// Receives everything the node sent that is due now.
    pub fn drain(&mut self) -> Vec<Seen> {
        let mut out = Vec::new();
        while let Some(rx) = self.ctl.try_recv().expect("recv") {
            if let Some(f) = rx.frame() {
                let message = Message::decode(f).expect("node frames decode");
                out.push(Seen {
                    at: rx.timestamp,
                    message,
                });
            }
        }
        self.seen.extend(out.iter().copied());
        out
    }

    pub fn send(&self, m: Message) {
        self.ctl.send_message(&m).expect("send");
    }

    pub fn now(&self) -> Duration {
        self.period * self.cycle
    }

    /// Polls the node at the current cycle time and collects its output.
    pub fn poll(&mut self) -> Vec<Seen> {
        let now = self.clock.now();
        self.node.poll(now).expect("poll");
        self.drain()
    }

    /// Boot, NMT start, and the walk of all three axes to Operation enabled by SDO (at
    /// cycle time 0), each write confirmed.
    pub fn start_and_enable(&mut self) {
        self.clock.set(self.now());
        self.poll();
        self.send(Message::Nmt(Nmt {
            command: NmtCommand::Start,
            target: Some(self.node_id),
        }));
        self.poll();
        for request in enable_requests(self.node_id, 3) {
            let Message::SdoRequest(f) = request else {
                unreachable!("SDO requests only")
            };
            let [_, lo, hi, ..] = f.data;
            assert_eq!(self.sdo(f.data), [[0x60, lo, hi, 0, 0, 0, 0, 0]]);
        }
    }

    /// Writes controlword `cw` to axis `axis` by SDO and returns the node's answer.
    pub fn controlword(&mut self, axis: u8, cw: u16) -> Vec<[u8; 8]> {
        self.sdo(controlword_request(axis, cw))
    }

    pub fn command(&mut self, axis: u8, voltage_v: f64) {
        let a = usize::from(axis);
        self.send(Message::AxisCommand(AxisCommand {
            node: self.node_id,
            axis: AxisIndex::new(axis).expect("axis"),
            seq: self.cmd_seq[a],
            voltage_v,
            controlword: AxisCommand::ENABLE_OPERATION,
        }));
        self.cmd_seq[a] = self.cmd_seq[a].wrapping_add(1);
    }

    /// One demo-loop cycle: clock to k·T, SYNC k, poll (readings), then the commands (if any),
    /// poll again. Returns what the node sent in the cycle.
    pub fn cycle(&mut self, commands: Option<[f64; 3]>) -> Vec<Seen> {
        self.clock.set(self.now());
        self.send(Message::Sync(Sync::PLAIN));
        let mut out = self.poll();
        if let Some(v) = commands {
            for (i, v) in v.iter().enumerate() {
                self.command(i as u8, *v);
            }
        }
        out.extend(self.poll());
        self.cycle += 1;
        out
    }

    /// Sends one SDO request to the node and polls it: its SDO answers.
    pub fn sdo(&mut self, request: [u8; 8]) -> Vec<[u8; 8]> {
        self.send(Message::SdoRequest(SdoFrame {
            node: self.node_id,
            data: request,
        }));
        sdo_answers(&self.poll())
    }

    /// Writes the error behaviour on a communication error, `0x1029:01` = `behaviour`, by an
    /// expedited 1-byte download (`2F 29 10 01 bb 00 00 00`), and checks its confirmation
    /// (`60 29 10 01 00 00 00 00`).
    pub fn error_behaviour(&mut self, behaviour: u8) {
        let answers = self.sdo([0x2F, 0x29, 0x10, 0x01, behaviour, 0, 0, 0]);
        assert_eq!(answers, [[0x60, 0x29, 0x10, 0x01, 0, 0, 0, 0]]);
    }

    /// Sends the controller heartbeat.
    pub fn controller_heartbeat(&self) {
        self.send(Message::Heartbeat(Heartbeat {
            node: NodeId::CONTROLLER,
            state: can_driver::protocol::NodeState::Operational,
        }));
    }
}

/// A node whose command watchdog (2 periods, 1 ms) ran out with every output at rest, so the
/// fault reaction ended at once: every axis in Fault (13, 14), three EMCYs `0xFF01` sent
/// (axis 0 first), and the node, by its default error behaviour (`0x1029:01` = 0), in
/// pre-operational.
pub fn faulted_by_the_watchdog() -> Harness<UncoupledStage> {
    let mut c = quiet_config();
    c.command_watchdog_periods = 2;
    let mut h = Harness::uncoupled(c);
    h.start_and_enable();
    h.cycle(Some([V_REST; 3]));
    for _ in 0..4 {
        h.cycle(None);
    }
    h
}

/// An expedited download of controlword `cw` to axis `axis` (`0x6040 + 0x800·a`, 2 bytes:
/// `2B 40 hh 00 cc cc 00 00`).
pub fn controlword_request(axis: u8, cw: u16) -> [u8; 8] {
    let [lo, hi] = (0x6040 + 0x800 * u16::from(axis)).to_le_bytes();
    let [c0, c1] = cw.to_le_bytes();
    [0x2B, lo, hi, 0x00, c0, c1, 0, 0]
}

/// A master's walk of `axes` axes of `node` to Operation enabled, as SDO requests: Shutdown
/// `0x0006`, Switch on `0x0007`, Enable operation `0x000F` (CiA 402 transitions 2, 3, 4).
pub fn enable_requests(node: NodeId, axes: u8) -> Vec<Message> {
    (0..axes)
        .flat_map(|a| [0x0006, 0x0007, 0x000F].map(|cw| (a, cw)))
        .map(|(a, cw)| {
            Message::SdoRequest(SdoFrame {
                node,
                data: controlword_request(a, cw),
            })
        })
        .collect()
}

/// The SDO answers among `seen`.
pub fn sdo_answers(seen: &[Seen]) -> Vec<[u8; 8]> {
    seen.iter()
        .filter_map(|s| match s.message {
            Message::SdoResponse(f) => Some(f.data),
            _ => None,
        })
        .collect()
}

/// The readings among `seen`, by axis order.
pub fn readings(seen: &[Seen]) -> Vec<AxisReading> {
    seen.iter()
        .filter_map(|s| match s.message {
            Message::AxisReading(r) => Some(r),
            _ => None,
        })
        .collect()
}

/// The heartbeats among `seen`, with their times.
pub fn heartbeats(seen: &[Seen]) -> Vec<(Duration, Heartbeat)> {
    seen.iter()
        .filter_map(|s| match s.message {
            Message::Heartbeat(h) => Some((s.at, h)),
            _ => None,
        })
        .collect()
}
