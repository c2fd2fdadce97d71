//! The closed-loop co-simulation: the controller and the virtual stage node in one process,
//! over the in-process bus, in simulated time (what `flexstage demo` runs).
//!
//! Both sides run their production code paths — the same [`StageNode`] that `flexstage sim`
//! runs and the same [`Controller`] that `flexstage run` runs — and exchange byte-identical
//! frames through [`InProcessBus`] endpoints. A [`ManualClock`] is the only clock: per cycle k
//! the loop sets it to k·T, the controller sends SYNC, the node samples and answers, the
//! controller computes and sends its commands, and the node stores them for SYNC k+1.
//!
//! [`CoSim::new`] plans and checks the run and builds the bus and the node; [`CoSim::run`]
//! brings the node up and runs the loop, streaming the trace and the frame log into the
//! [`RunStreams`] it is given, and returns the run's record. Nothing here draws, prints or
//! writes a file: `flexstage demo` ([`crate::cli::demo`]) does that with the record.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use can_driver::{BusConfig, BusEndpoint, InProcessBus, ManualClock};
use manipulator::planner::Plan;
use manipulator::runtime::{Controller, Prepared, RunRecord, RunStreams, RuntimeConfig, prepare};
use manipulator::stage::PlanarStage;
use virtual_stage::{NodeConfig, StageNode, StagePhysics};

/// Simulated seconds allowed for the bus bring-up before the co-simulation gives up.
pub const STARTUP_LIMIT_S: f64 = 10.0;

/// Cycles between two calls of the progress callback of [`CoSim::run`].
pub const PROGRESS_EVERY_CYCLES: u32 = 256;

/// The interface name the co-simulation writes into `candump.log`.
pub const LOG_IFACE: &str = "inproc0";

/// What a co-simulation runs: the stages on both sides of the bus, the plan, and the
/// configurations of the controller and of the virtual node.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimConfig {
    /// The stage the controller plans with and tunes its laws for.
    pub stage: PlanarStage,
    /// The stage the virtual node simulates: `stage` itself, or another description, to test
    /// the law's robustness against model error.
    pub sim_stage: PlanarStage,
    /// The plan the controller runs.
    pub plan: Plan,
    /// The controller: the loop rate `rate_hz` (Hz; the node's too), the bit rates and frame
    /// layout the bus-load check assumes, the law's derivation and sampling, the limits.
    pub controller: RuntimeConfig,
    /// The virtual node: sensor, hysteresis, physics and faults. Its `loop_rate_hz` is
    /// replaced by the controller's `rate_hz`.
    pub node: NodeConfig,
}

impl CoSimConfig {
    /// `plan` on `stage`, which the node simulates too; the default controller (2 kHz, CAN FD
    /// packed, [`LOG_IFACE`] in the frame log) and the [`coarse_solver_node_config`].
    pub fn new(stage: PlanarStage, plan: Plan) -> Self {
        Self {
            sim_stage: stage.clone(),
            stage,
            plan,
            controller: RuntimeConfig {
                log_iface: LOG_IFACE.into(),
                ..RuntimeConfig::default()
            },
            node: coarse_solver_node_config(),
        }
    }
}

/// The node defaults with an 8 × 4 rapier solver: 8 substeps × 4 PGS iterations are 5× cheaper
/// than the mechanism's 32 × 8 default, with axis positions within 0.01 nm of it (measured on
/// the embedded 3-PRR stage).
pub fn coarse_solver_node_config() -> NodeConfig {
    let mut config = NodeConfig::default();
    config.physics.solver_substeps = 8;
    config.physics.pgs_iterations = 4;
    config
}

/// What a co-simulation returns.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimRun {
    /// The controller's record: the summary and the plot series.
    pub record: RunRecord,
    /// Simulated time from the bus bring-up's start to the loop's end, s.
    pub simulated_s: f64,
    /// The node's physics, as its logs name it (`"coupled rapier"`, `"uncoupled PEA"`).
    pub physics: &'static str,
}

/// The virtual node the co-simulation runs.
type VirtualNode = StageNode<BusEndpoint, Box<dyn StagePhysics>>;

/// A co-simulation ready to run: the checked run, the bus, and the node on it.
#[derive(Debug)]
pub struct CoSim {
    prepared: Prepared,
    bus: InProcessBus,
    lockstep: Lockstep,
}

impl CoSim {
    /// Plans `config.plan` on `config.stage` and checks it (refused as "refused before motion:
    /// …"), then builds the in-process bus and the virtual node on it. Nothing runs yet.
    pub fn new(config: CoSimConfig) -> Result<Self> {
        let CoSimConfig {
            stage,
            sim_stage,
            plan,
            controller,
            mut node,
        } = config;
        let prepared = prepare(&plan, &stage, &controller).context("refused before motion")?;
        let clock = ManualClock::new();
        let bus = InProcessBus::new(BusConfig::default(), clock.clone())
            .context("creating the in-process bus")?;
        node.loop_rate_hz = controller.rate_hz;
        let node = StageNode::for_stage(bus.endpoint(), &sim_stage, node)
            .context("building the virtual stage")?;
        let lockstep = Lockstep {
            clock,
            node,
            period: Duration::from_secs_f64(1.0 / controller.rate_hz),
        };
        Ok(Self {
            prepared,
            bus,
            lockstep,
        })
    }

    /// Cycles of the whole run (approach, plan and final hold), if it completes.
    pub fn total_cycles(&self) -> u64 {
        self.prepared.total_cycles()
    }

    /// Brings the node up and runs the loop until the controller stops, streaming the trace
    /// and the frame log into `streams`; calls `progress` with the controller's cycle every
    /// [`PROGRESS_EVERY_CYCLES`] cycles. A run that stops early (a safe stop) is returned as
    /// well; its summary says why. Errors: the bring-up took longer than [`STARTUP_LIMIT_S`]
    /// of simulated time, or a transport, node or stream failed.
    pub fn run(self, streams: RunStreams, progress: impl FnMut(u64)) -> Result<CoSimRun> {
        let Self {
            prepared,
            bus,
            mut lockstep,
        } = self;
        let mut controller = Controller::new(prepared, bus.endpoint(), streams)?;
        let t0 = lockstep.bring_up(&mut controller)?;
        let end = lockstep.cycles(&mut controller, t0, progress)?;
        let record = controller.finish()?;
        Ok(CoSimRun {
            record,
            simulated_s: end.as_secs_f64(),
            physics: lockstep.node.physics().name(),
        })
    }
}

/// Runs the `run` of `CoSim::new(config)` without progress reports.
pub fn co_simulate(config: CoSimConfig, streams: RunStreams) -> Result<CoSimRun> {
    CoSim::new(config)?.run(streams, |_| {})
}

/// The node and the shared clock, stepped in lockstep with the controller one period at a time.
#[derive(Debug)]
struct Lockstep {
    clock: Arc<ManualClock>,
    node: VirtualNode,
    /// The loop period T, 1 / rate.
    period: Duration,
}

impl Lockstep {
    /// The bring-up (heartbeat, configuration, NMT start, enable) in simulated time, one
    /// period per step; returns the simulated time at which the controller is ready.
    fn bring_up(&mut self, controller: &mut Controller<BusEndpoint>) -> Result<Duration> {
        let mut t = Duration::ZERO;
        while !controller.poll_startup()? {
            self.node.poll(t)?;
            t += self.period;
            self.clock.set(t);
            if t.as_secs_f64() > STARTUP_LIMIT_S {
                bail!(
                    "the virtual stage did not come up within {STARTUP_LIMIT_S} s of simulated \
                     time"
                );
            }
        }
        Ok(t)
    }

    /// The loop from `t0` while the controller runs: cycle k at t0 + k·T; returns the
    /// simulated time after the last cycle.
    fn cycles(
        &mut self,
        controller: &mut Controller<BusEndpoint>,
        t0: Duration,
        mut progress: impl FnMut(u64),
    ) -> Result<Duration> {
        let mut k: u32 = 0;
        while controller.is_running() {
            let now = t0 + self.period * k;
            self.clock.set(now);
            controller.begin_cycle()?;
            self.node.poll(now)?;
            controller.finish_cycle()?;
            self.node.poll(now)?;
            k += 1;
            if k.is_multiple_of(PROGRESS_EVERY_CYCLES) {
                progress(controller.cycle());
            }
        }
        Ok(t0 + self.period * k)
    }
}
