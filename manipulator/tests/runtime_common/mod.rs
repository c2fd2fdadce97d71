//! A test-double stage node for the runtime tests, and the simulated-time loop that drives a
//! controller against it. The plant is static: each axis reads x = (v − bias)/k for the
//! voltage v in effect over the previous period, commands apply at the SYNC after they
//! arrive (one sample of delay). Faults are injected by the fields of [`Faults`].
// The double indexes parallel per-axis arrays, which reads clearest with an index.
#![allow(
    dead_code,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::needless_range_loop
)]

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use axis_control::{Controlword, DriveState, DriveStateMachine, StatusFlags};
use can_driver::dictionary::Dictionary;
use can_driver::dictionary::store::ObjectStore;
use can_driver::protocol::{
    AxisReading, AxisSample, AxisStatus, Emergency, ErrorRegister, FaultCode, Heartbeat,
    NmtCommand, NodeState, PackedReadings, SdoFrame, Statusword,
};
use can_driver::sdo::{AbortCode, ObjectAccess, ObjectAddress, SdoServer};
use can_driver::{
    AxisIndex, AxisMask, BusConfig, BusEndpoint, CanId, Clock, Frame, InProcessBus, MAX_AXES,
    ManualClock, Message, NodeId, Transport,
};
use manipulator::planner::Plan;
use manipulator::runtime::{
    BusLayout, Controller, RunRecord, RunStreams, RunSummary, RuntimeConfig, RuntimeError, prepare,
};
use manipulator::stage::PlanarStage;

/// Faults the double injects.
#[derive(Debug, Clone, Default)]
pub struct Faults {
    /// (axis, cycle) pairs whose reading is not sent.
    pub drop: BTreeSet<(usize, u32)>,
    /// From this cycle on, no readings at all.
    pub silent_from: Option<u32>,
    /// Send one malformed frame (AXIS_READING id, 3 bytes) every cycle.
    pub malformed_every_cycle: bool,
    /// Send EMCY (sensor fault) at this cycle.
    pub emcy_at: Option<u32>,
    /// Heartbeat state pre-operational from this cycle on (a communication error's default
    /// error behaviour).
    pub pre_operational_from: Option<u32>,
    /// Added to every reported position from cycle `offset_from` on, m.
    pub offset_m: f64,
    /// First cycle of `offset_m` (0: from the start, so the loop takes over with it).
    pub offset_from: u32,
    /// True stiffness = estimate × this (1 = exact).
    pub k_factor: f64,
    /// Never answer heartbeats (a missing node).
    pub absent: bool,
    /// Refuse SDO writes of this object with this abort code.
    pub refuse_write: Option<(ObjectAddress, AbortCode)>,
    /// Answer SDO reads of this object with these bytes instead of its value.
    pub misread: Option<(ObjectAddress, Vec<u8>)>,
    /// Never answer SDO requests.
    pub sdo_silent: bool,
    /// Never enable the axes.
    pub never_enable: bool,
    /// Readings of cycle k sent only during the next cycle (late).
    pub late_from: Option<u32>,
    /// The reading of this one cycle sent only during the next cycle.
    pub late_once: Option<u32>,
    /// Reading seq = (k + this) mod 256 (a node that answered SYNCs before this run).
    pub seq_offset: u8,
}

/// The double's object dictionary: the node's [`ObjectStore`] (CiA 301 write rules) with
/// the SDO faults of [`Faults`] in front of it, and a CiA 402 drive state machine per axis
/// behind the controlword (`0x6040 + 0x800·a`) and the statusword (`0x6041 + 0x800·a`).
pub struct NodeObjects {
    pub store: ObjectStore,
    refuse_write: Option<(ObjectAddress, AbortCode)>,
    misread: Option<(ObjectAddress, Vec<u8>)>,
    /// Each axis's drive.
    pub drives: [DriveStateMachine; 3],
    /// Controlwords are taken but change no state (a drive that never enables).
    never_enable: bool,
}

impl NodeObjects {
    /// The axis whose object `base` is at `addr` (sub 0), if one of the three.
    fn axis_of(addr: ObjectAddress, base: u16) -> Option<usize> {
        (0..3).find(|&a| addr.sub == 0 && addr.index == base + 0x800 * a as u16)
    }

    /// The axes whose drive is in Operation enabled.
    pub fn enabled(&self) -> AxisMask {
        (0..3u8)
            .filter(|&a| self.drives[usize::from(a)].state() == DriveState::OperationEnabled)
            .fold(AxisMask::NONE, |m, a| m.with(AxisIndex::new(a).unwrap()))
    }
}

impl ObjectAccess for NodeObjects {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        if let Some(a) = Self::axis_of(addr, 0x6041) {
            let flags = StatusFlags {
                remote: true,
                ..StatusFlags::default()
            };
            return Ok(self.drives[a].statusword(flags).0.to_le_bytes().to_vec());
        }
        match &self.misread {
            Some((at, bytes)) if *at == addr => Ok(bytes.clone()),
            _ => self.store.read(addr),
        }
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        match self.refuse_write {
            Some((at, code)) if at == addr => return Err(code),
            _ => {}
        }
        if let (Some(a), &[lo, hi]) = (Self::axis_of(addr, 0x6040), data) {
            let cw = u16::from_le_bytes([lo, hi]);
            if !self.never_enable {
                self.drives[a].on_controlword(Controlword(cw));
            }
        }
        self.store.write(addr, data)
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        self.store.size_of(addr)
    }
}

/// One SDO frame the double received or sent, in the order it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoSeen {
    /// A request of the controller (on `0x601`).
    Request([u8; 8]),
    /// The double's answer (on `0x581`).
    Response([u8; 8]),
}

/// A test-double stage node on the in-process bus.
pub struct TestStage {
    pub ep: BusEndpoint,
    pub node: NodeId,
    pub faults: Faults,
    bias_v: [f64; 3],
    k_true: [f64; 3],
    pending_v: [f64; 3],
    applied_v: [f64; 3],
    pub state: NodeState,
    pub enabled: AxisMask,
    counter: u8,
    next_hb: Duration,
    pub hb_period: Duration,
    /// Every command voltage received, per axis.
    pub commands: [Vec<f64>; 3],
    /// Every true position reported (before the offset), per axis, with its cycle.
    pub positions: [Vec<(u32, f64)>; 3],
    /// NMT enter pre-operational received after NMT start: the controller's stop of a run.
    pub safe_stop_received: bool,
    /// NMT start received.
    started: bool,
    pub rx_frames: Vec<Frame>,
    pub tx_frames: Vec<Frame>,
    pub fd: bool,
    delayed: Vec<Message>,
    pub last_sync: Option<u32>,
    /// SYNCs received (the next one is this cycle).
    pub syncs: u32,
    /// The SDO server of the double's dictionary (3 axes).
    sdo: SdoServer,
    pub objects: NodeObjects,
    /// SDO requests received in this poll, answered at its end: a controller that sent a
    /// second request before the first answer shows as two requests in a row in `sdo_seen`.
    sdo_pending: Vec<[u8; 8]>,
    pub sdo_seen: Vec<SdoSeen>,
}

impl TestStage {
    pub fn new(ep: BusEndpoint, stage: &PlanarStage, faults: Faults, fd: bool) -> Self {
        let kf = if faults.k_factor == 0.0 {
            1.0
        } else {
            faults.k_factor
        };
        let d = |i: usize| &stage.legs[i].drive;
        let bias_v = [0, 1, 2].map(|i| d(i).k_v_per_m * d(i).rest_extension_m);
        Self {
            ep,
            node: NodeId::DEFAULT,
            bias_v,
            k_true: [0, 1, 2].map(|i| d(i).k_v_per_m * kf),
            pending_v: bias_v,
            applied_v: bias_v,
            state: NodeState::PreOperational,
            enabled: AxisMask::NONE,
            counter: 0,
            next_hb: Duration::ZERO,
            hb_period: Duration::from_millis(10),
            commands: Default::default(),
            positions: Default::default(),
            safe_stop_received: false,
            started: false,
            rx_frames: Vec::new(),
            tx_frames: Vec::new(),
            fd,
            delayed: Vec::new(),
            last_sync: None,
            syncs: 0,
            sdo: SdoServer::new(1.0).unwrap(),
            objects: NodeObjects {
                store: ObjectStore::new(Dictionary::node(3).unwrap(), NodeId::DEFAULT.get()),
                refuse_write: faults.refuse_write,
                misread: faults.misread.clone(),
                drives: std::array::from_fn(|_| {
                    let mut d = DriveStateMachine::new();
                    d.boot_done();
                    d
                }),
                never_enable: faults.never_enable,
            },
            sdo_pending: Vec::new(),
            sdo_seen: Vec::new(),
            faults,
        }
    }

    fn send(&mut self, m: &Message) {
        let f = m.encode().unwrap();
        self.ep.send(&f).unwrap();
        self.tx_frames.push(f);
    }

    fn send_frame(&mut self, f: Frame) {
        self.ep.send(&f).unwrap();
        self.tx_frames.push(f);
    }

    fn heartbeat(&mut self) {
        let hb = Message::Heartbeat(Heartbeat {
            node: self.node,
            state: self.state,
        });
        self.counter = self.counter.wrapping_add(1);
        self.send(&hb);
    }

    /// Handles everything received, then sends a heartbeat if due.
    pub fn poll(&mut self) {
        while let Some(rx) = self.ep.try_recv().unwrap() {
            let Some(frame) = rx.frame().copied() else {
                continue;
            };
            self.rx_frames.push(frame);
            let Ok(msg) = Message::decode(&frame) else {
                continue;
            };
            self.handle(msg);
        }
        self.answer_sdo();
        if self.faults.absent {
            return;
        }
        let now = self.ep.now();
        if now >= self.next_hb {
            self.next_hb = now + self.hb_period;
            self.heartbeat();
        }
    }

    fn handle(&mut self, msg: Message) {
        if self.faults.absent {
            return;
        }
        match msg {
            Message::SdoRequest(f) if f.node == self.node => {
                self.sdo_seen.push(SdoSeen::Request(f.data));
                self.sdo_pending.push(f.data);
            }
            Message::Nmt(n)
                if n.target.is_none_or(|t| t == self.node) && n.command == NmtCommand::Start =>
            {
                self.state = NodeState::Operational;
                self.started = true;
                self.objects.store.set_operational(true);
                self.heartbeat();
            }
            Message::Nmt(n)
                if n.target.is_none_or(|t| t == self.node)
                    && n.command == NmtCommand::EnterPreOperational =>
            {
                // Before NMT start it is the bring-up's (a node found operational); after
                // it, the run's stop.
                self.safe_stop_received |= self.started;
                self.state = NodeState::PreOperational;
                self.objects.store.set_operational(false);
                self.heartbeat();
            }
            Message::AxisCommand(c) if c.node == self.node => {
                let i = usize::from(c.axis.get());
                if i < 3 && !self.safe_stop_received {
                    self.commands[i].push(c.voltage_v);
                    self.pending_v[i] = c.voltage_v;
                }
            }
            Message::PackedCommands(p) if p.node == self.node => {
                for i in 0..3 {
                    if let Some(v) = p.voltages_v[i]
                        && !self.safe_stop_received
                    {
                        self.commands[i].push(v);
                        self.pending_v[i] = v;
                    }
                }
            }
            Message::Sync(_) => {
                let k = self.syncs;
                self.syncs += 1;
                self.on_sync(k)
            }
            _ => {}
        }
    }

    /// Answers the SDO requests of this poll, in order (none when `sdo_silent`).
    fn answer_sdo(&mut self) {
        let now_s = self.ep.now().as_secs_f64();
        for data in std::mem::take(&mut self.sdo_pending) {
            if self.faults.sdo_silent {
                continue;
            }
            if let Some(answer) = self.sdo.on_request(&data, now_s, &mut self.objects) {
                self.sdo_seen.push(SdoSeen::Response(answer));
                self.send(&Message::SdoResponse(SdoFrame {
                    node: self.node,
                    data: answer,
                }));
            }
        }
        self.enabled = self.objects.enabled();
    }

    fn on_sync(&mut self, k: u32) {
        self.last_sync = Some(k);
        for m in std::mem::take(&mut self.delayed) {
            self.send(&m);
        }
        let f = self.faults.clone();
        if f.emcy_at == Some(k) {
            self.send(&Message::Emergency(Emergency {
                node: self.node,
                code: FaultCode::SENSOR_FAULT,
                error_register: ErrorRegister::new(ErrorRegister::GENERIC).unwrap(),
                axis: AxisIndex::new(1),
                data: 7,
            }));
        }
        if f.pre_operational_from.is_some_and(|c| k >= c) && self.state != NodeState::PreOperational
        {
            self.state = NodeState::PreOperational;
            self.heartbeat();
        }
        if self.faults.malformed_every_cycle {
            let id = CanId::standard(0x181).unwrap();
            self.send_frame(Frame::new(id, &[0, 1, 2]).unwrap());
        }
        // Sample at SYNC (the voltage in effect over the last period), then apply the command
        // received during the last cycle.
        let mut pos = [0.0; 3];
        for i in 0..3 {
            pos[i] = (self.applied_v[i] - self.bias_v[i]) / self.k_true[i];
            self.positions[i].push((k, pos[i]));
            self.applied_v[i] = self.pending_v[i];
        }
        if self.faults.silent_from.is_some_and(|c| k >= c) {
            return;
        }
        let late =
            self.faults.late_from.is_some_and(|c| k >= c) || self.faults.late_once == Some(k);
        let offset = if k >= self.faults.offset_from {
            self.faults.offset_m
        } else {
            0.0
        };
        let status = AxisStatus::from_bits(AxisStatus::SENSOR_VALID | AxisStatus::OUTPUT_ENABLED);
        let seq = (k as u8).wrapping_add(self.faults.seq_offset);
        if self.fd {
            let mut samples = [None; MAX_AXES];
            for i in 0..3 {
                if !self.faults.drop.contains(&(i, k)) {
                    samples[i] = Some(AxisSample {
                        status,
                        position_m: pos[i] + offset,
                    });
                }
            }
            let m = Message::PackedReadings(PackedReadings {
                node: self.node,
                seq,
                applied_seq: seq.wrapping_sub(1),
                samples,
            });
            if late {
                self.delayed.push(m)
            } else {
                self.send(&m)
            }
            return;
        }
        for i in 0..3 {
            if self.faults.drop.contains(&(i, k)) {
                continue;
            }
            let m = Message::AxisReading(AxisReading {
                node: self.node,
                axis: AxisIndex::new(i as u8).unwrap(),
                seq,
                statusword: Statusword::from_status(status),
                applied_seq: seq.wrapping_sub(1),
                position_m: pos[i] + offset,
            });
            if late {
                self.delayed.push(m)
            } else {
                self.send(&m)
            }
        }
    }
}

/// A short plan: 5 µm quintic along x in 20 ms, dwell 100 ms, back in 20 ms.
/// 1 kHz on classical CAN (three axes fit up to ~1.14 kHz at 1 Mbit/s), with the observer
/// density and target the law needs at that rate (the 2 kHz defaults are unstable at 1 kHz;
/// 1 V²/s³ with a 250 Hz target is stable).
pub fn classical_1khz() -> RuntimeConfig {
    let mut cfg = RuntimeConfig {
        rate_hz: 1000.0,
        layout: BusLayout::Classical,
        sampling: manipulator::runtime::Sampling {
            disturbance_jerk_psd: 1.0,
            ..manipulator::runtime::Sampling::default()
        },
        ..RuntimeConfig::default()
    };
    cfg.law.target.omega_n_rad_s = 2.0 * std::f64::consts::PI * 250.0;
    cfg
}

pub const SHORT_PLAN: &str = r#"
name = "short"
[[segment]]
type = "quintic"
to = { x_m = 5e-6 }
duration_s = 0.02
[[segment]]
type = "dwell"
duration_s = 0.1
[[segment]]
type = "quintic"
to = { x_m = 0.0 }
duration_s = 0.02
"#;

pub struct Rig {
    pub ctl: Controller<BusEndpoint>,
    /// Where the run's files go.
    pub out: std::path::PathBuf,
    pub stage: TestStage,
    pub clock: Arc<ManualClock>,
    pub bus: InProcessBus,
}

pub fn rig(plan: &str, cfg: &RuntimeConfig, faults: Faults, out: &Path) -> Rig {
    let stage_desc = PlanarStage::shipped().unwrap();
    let plan = Plan::from_toml_str(plan).unwrap();
    let prep = prepare(&plan, &stage_desc, cfg).unwrap();
    let clock = ManualClock::new();
    let fd = matches!(cfg.layout, manipulator::runtime::BusLayout::Fd { .. });
    let bus = InProcessBus::new(
        BusConfig {
            fd,
            ..BusConfig::default()
        },
        clock.clone(),
    )
    .unwrap();
    let ctl = Controller::new(prep, bus.endpoint(), file_streams(out)).unwrap();
    let stage = TestStage::new(bus.endpoint(), &stage_desc, faults, fd);
    Rig {
        ctl,
        out: out.to_path_buf(),
        stage,
        clock,
        bus,
    }
}

impl Rig {
    /// Startup in simulated time: 1 ms steps.
    pub fn startup(&mut self) -> Result<(), RuntimeError> {
        for _ in 0..100_000 {
            self.stage.poll();
            if self.ctl.poll_startup()? {
                return Ok(());
            }
            self.stage.poll();
            self.clock.advance(Duration::from_millis(1));
        }
        panic!("startup neither finished nor failed");
    }

    /// The demo loop: per cycle set the clock, SYNC, node, commands, node.
    /// `each_cycle` runs before each cycle with the cycle number.
    pub fn cycles(&mut self, mut each_cycle: impl FnMut(&mut Self, u64)) {
        let t0 = self.clock.now();
        let period = Duration::from_secs_f64(self.ctl.prepared().config.period_s());
        while self.ctl.is_running() {
            let k = self.ctl.cycle();
            each_cycle(self, k);
            self.clock.set(t0 + period * u32::try_from(k).unwrap());
            self.ctl.begin_cycle().unwrap();
            self.stage.poll();
            self.ctl.finish_cycle().unwrap();
            self.stage.poll();
            assert!(k < 10_000_000, "runaway loop");
        }
    }

    pub fn run(mut self) -> (RunSummary, TestStage) {
        self.startup().unwrap();
        self.cycles(|_, _| {});
        let summary = finish_into(self.ctl, &self.out).summary;
        (summary, self.stage)
    }
}

/// The run's streams as files in `out` (created): `trace.csv` and `candump.log`.
pub fn file_streams(out: &Path) -> RunStreams {
    std::fs::create_dir_all(out).unwrap();
    let file = |name: &str| Box::new(std::fs::File::create(out.join(name)).unwrap());
    RunStreams {
        trace: file("trace.csv"),
        candump: file("candump.log"),
    }
}

/// Ends the run and writes its `summary.json` beside the streams in `out`.
pub fn finish_into<T: Transport>(ctl: Controller<T>, out: &Path) -> RunRecord {
    let record = ctl.finish().unwrap();
    let json = serde_json::to_string_pretty(&record.summary).unwrap();
    std::fs::write(out.join("summary.json"), json).unwrap();
    record
}

pub fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir()
        .join(format!("flexstage-runtime-tests-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}
