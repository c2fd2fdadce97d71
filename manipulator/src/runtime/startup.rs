//! The bring-up handshake as a sans-IO state machine: what the controller receives from the
//! stage node goes in ([`Startup::heartbeat`], [`Startup::sdo_response`], [`Startup::fault`]),
//! and each [`Startup::step`] returns the messages to send. It never calls back into the
//! controller, which sends them and owns the transport.
//!
//! Steps, as CiA 302's boot-up of a slave orders them: wait for the node's heartbeat
//! (`discover_timeout`); a node found operational or stopped is sent NMT enter
//! pre-operational and its pre-operational heartbeat awaited; check its identity (device
//! type, vendor, product code, major revision) against the EDS, then write the loop rate,
//! the command watchdog and each axis's voltage range, safe-stop ramp and rest voltage to
//! their objects by SDO, one transfer at a time, and read each one back ([`super::configure`]); write each axis's TPDO and RPDO
//! (COB-ID, transmission type, mapping) and read them back; wait for the outputs to settle at
//! their rest voltages; NMT start and wait for an operational heartbeat; walk every axis's
//! CiA 402 drive to Operation enabled by SDO (mode -1, then Shutdown, Switch on, Enable
//! operation, each statusword read back and checked). Each step within `step_timeout`, the
//! configuration and the walk as a whole too.

use std::time::Duration;

use can_driver::protocol::{Heartbeat, Nmt, NmtCommand, NodeState, Parameter};
use can_driver::sdo::FRAME_LEN;
use can_driver::{AxisIndex, Message, NodeId};

use super::configure::Configurator;
use super::preflight::Prepared;
use super::stop::RuntimeError;

#[derive(Debug, Clone)]
enum Step {
    Discover { since: Duration },
    PreOperational { since: Duration },
    Configure { since: Duration },
    Pdos { since: Duration },
    Settle { until: Duration },
    Start { since: Duration },
    Enable { since: Duration },
    Done,
}

/// The bring-up of one stage node.
#[derive(Debug)]
pub(crate) struct Startup {
    step: Step,
    node: NodeId,
    configure: Configurator,
    pdos: Configurator,
    enable: Configurator,
    settle: Duration,
    discover_timeout: Duration,
    step_timeout: Duration,
    last_heartbeat: Option<Heartbeat>,
    error: Option<RuntimeError>,
}

impl Startup {
    /// The bring-up of the node of `prep`, starting at `now`. A configuration value outside
    /// its object's range, or a step timeout of 0 s, is refused.
    pub(crate) fn new(prep: &Prepared, now: Duration) -> Result<Self, RuntimeError> {
        let node = prep.config.node;
        let (axes, timeout) = (prep.axis_count(), prep.config.step_timeout);
        Ok(Self {
            step: Step::Discover { since: now },
            node,
            configure: Configurator::new(node, axes, &configuration(prep), timeout)?,
            pdos: Configurator::pdo_mapping(node, axes, timeout)?,
            enable: Configurator::drive_walk(node, axes, timeout)?,
            // After `configure`: the ramp is in its object's range (0.01 V/s and up) and the
            // voltage limits in theirs, so the settle time is finite.
            settle: rest_settle_time(prep),
            discover_timeout: prep.config.discover_timeout,
            step_timeout: prep.config.step_timeout,
            last_heartbeat: None,
            error: None,
        })
    }

    /// A heartbeat of the stage node.
    pub(crate) fn heartbeat(&mut self, h: Heartbeat) {
        self.last_heartbeat = Some(h);
    }

    /// An SDO response of the stage node (the 8 bytes of a frame on `0x580 + node`) at `now`;
    /// `false` when it answers no transfer of the configuration (another client's, or none
    /// in progress: the frame is ignored). A failed transfer is returned by the next
    /// [`Startup::step`].
    pub(crate) fn sdo_response(&mut self, data: &[u8; FRAME_LEN], now: Duration) -> bool {
        let sequence = match self.step {
            Step::Configure { .. } => &mut self.configure,
            Step::Pdos { .. } => &mut self.pdos,
            Step::Enable { .. } => &mut self.enable,
            _ => return false,
        };
        match sequence.response(data, now) {
            Ok(taken) => taken,
            Err(e) => {
                self.error.get_or_insert(e);
                true
            }
        }
    }

    /// A fault the node reported during bring-up (EMCY); the first one is returned by the next
    /// [`Startup::step`].
    pub(crate) fn fault(&mut self, e: RuntimeError) {
        self.error.get_or_insert(e);
    }

    /// One step at `now`: appends the messages to send to `out` and returns whether the node
    /// is operational with every axis in Operation enabled. On an error `out` may hold the
    /// abort of an SDO transfer, still to be sent.
    pub(crate) fn step(
        &mut self,
        now: Duration,
        out: &mut Vec<Message>,
    ) -> Result<bool, RuntimeError> {
        if let Some(e) = self.error.take() {
            self.configure.drain(out);
            self.pdos.drain(out);
            self.enable.drain(out);
            return Err(e);
        }
        let waited = |since: Duration| now.saturating_sub(since);
        match self.step.clone() {
            Step::Discover { since } => self.discover(now, since, out)?,
            Step::PreOperational { since } => {
                if self
                    .last_heartbeat
                    .is_some_and(|h| h.state == NodeState::PreOperational)
                {
                    self.step = Step::Configure { since: now };
                    self.configure_step(now, now, out)?;
                } else if waited(since) > self.step_timeout {
                    return Err(
                        self.timeout("a pre-operational heartbeat after NMT enter pre-operational")
                    );
                }
            }
            Step::Configure { since } => self.configure_step(now, since, out)?,
            Step::Pdos { since } => self.pdo_step(now, since, out)?,
            Step::Settle { until } => {
                if now >= until {
                    out.push(Message::Nmt(Nmt {
                        command: NmtCommand::Start,
                        target: Some(self.node),
                    }));
                    self.last_heartbeat = None;
                    self.step = Step::Start { since: now };
                }
            }
            Step::Start { since } => {
                if self
                    .last_heartbeat
                    .is_some_and(|h| h.state == NodeState::Operational)
                {
                    self.step = Step::Enable { since: now };
                    return self.enable_step(now, now, out);
                } else if waited(since) > self.step_timeout {
                    return Err(self.timeout("an operational heartbeat after NMT start"));
                }
            }
            Step::Enable { since } => return self.enable_step(now, since, out),
            Step::Done => return Ok(true),
        }
        Ok(false)
    }

    /// Discovery: the node's first heartbeat begins the
    /// configuration, whose first write goes out at once; none within the discover timeout
    /// is an error. A node found operational or stopped is first sent NMT enter
    /// pre-operational (CiA 301 lets PDO parameters change only there), and the
    /// configuration begins with its first pre-operational heartbeat.
    fn discover(
        &mut self,
        now: Duration,
        since: Duration,
        out: &mut Vec<Message>,
    ) -> Result<(), RuntimeError> {
        let Some(h) = self.last_heartbeat.take() else {
            if now.saturating_sub(since) > self.discover_timeout {
                return Err(RuntimeError::NoHeartbeat {
                    node: self.node.get(),
                    waited_s: self.discover_timeout.as_secs_f64(),
                });
            }
            return Ok(());
        };
        // A boot-up message (state boot) means pre-operational next (CiA 301 §7.3.2).
        if matches!(h.state, NodeState::Operational | NodeState::Stopped) {
            out.push(Message::Nmt(Nmt {
                command: NmtCommand::EnterPreOperational,
                target: Some(self.node),
            }));
            self.step = Step::PreOperational { since: now };
            return Ok(());
        }
        self.step = Step::Configure { since: now };
        self.configure_step(now, now, out)
    }

    /// The configuration: the next SDO transfer, the SDO timeout, the step's timeout over
    /// all of it (which aborts the transfer in progress); when every parameter is written
    /// and read back, the PDO mapping begins, its first write at once.
    fn configure_step(
        &mut self,
        now: Duration,
        since: Duration,
        out: &mut Vec<Message>,
    ) -> Result<(), RuntimeError> {
        let waited = now.saturating_sub(since);
        let within = (waited, self.step_timeout);
        if !self
            .configure
            .run(now, within, "the configuration by SDO", out)?
        {
            return Ok(());
        }
        self.step = Step::Pdos { since: now };
        self.pdo_step(now, now, out)
    }

    /// The PDO mapping ([`Configurator::pdo_mapping`]), with the step's timeout over all of
    /// it; when every PDO parameter is written and read back, the settling begins.
    fn pdo_step(
        &mut self,
        now: Duration,
        since: Duration,
        out: &mut Vec<Message>,
    ) -> Result<(), RuntimeError> {
        let within = (now.saturating_sub(since), self.step_timeout);
        if !self.pdos.run(now, within, "the PDO mapping by SDO", out)? {
            return Ok(());
        }
        self.step = Step::Settle {
            until: now + self.settle,
        };
        Ok(())
    }

    /// The walk of the drives to Operation enabled: the next SDO transfer, the SDO timeout,
    /// the step's timeout over all of it; `true` when every axis is enabled.
    fn enable_step(
        &mut self,
        now: Duration,
        since: Duration,
        out: &mut Vec<Message>,
    ) -> Result<bool, RuntimeError> {
        let within = (now.saturating_sub(since), self.step_timeout);
        let name = "the walk of the drives to Operation enabled by SDO";
        if !self.enable.run(now, within, name, out)? {
            return Ok(false);
        }
        self.step = Step::Done;
        Ok(true)
    }

    fn timeout(&self, step: &'static str) -> RuntimeError {
        let detail = self.last_heartbeat.map_or_else(
            || " (no heartbeat since the request)".into(),
            |h| format!(" (last heartbeat: state {})", h.state.name()),
        );
        RuntimeError::StartupTimeout {
            step,
            waited_s: self.step_timeout.as_secs_f64(),
            detail,
        }
    }
}

/// What bring-up writes to the node: the loop rate and command watchdog, then per axis its
/// voltage range, safe-stop ramp and rest voltage (the law's bias: the node holds and
/// safe-stops to it, so the loop takes over from a known voltage, see
/// [`axis_control::SampledLaw::start_from_hold`]).
fn configuration(prep: &Prepared) -> Vec<Parameter> {
    let cfg = &prep.config;
    let mut params = vec![
        Parameter::LoopRate {
            rate_hz: cfg.rate_hz.round(),
        },
        Parameter::CommandWatchdog {
            timeout_s: (cfg.period_s() * f64::from(cfg.watchdog_periods)).clamp(1e-4, 10.0),
        },
    ];
    for (i, law) in prep.laws.iter().enumerate() {
        let Some(axis) = u8::try_from(i).ok().and_then(AxisIndex::new) else {
            continue;
        };
        params.extend([
            Parameter::VoltageMin {
                axis,
                voltage_v: law.limits.v_min,
            },
            Parameter::VoltageMax {
                axis,
                voltage_v: law.limits.v_max,
            },
            Parameter::SafeStopRamp {
                axis,
                rate_v_per_s: cfg.rest_ramp_v_per_s,
            },
            Parameter::RestVoltage {
                axis,
                voltage_v: law.bias_v,
            },
        ]);
    }
    params
}

/// How long the node's outputs may take to ramp to the configured rest voltages from
/// anywhere in their range, plus 10 ms for the mechanics to settle.
fn rest_settle_time(prep: &Prepared) -> Duration {
    let span = prep
        .laws
        .iter()
        .map(|l| l.limits.v_max - l.limits.v_min)
        .fold(0.0, f64::max);
    Duration::from_secs_f64(span / prep.config.rest_ramp_v_per_s + 0.01)
}

#[cfg(test)]
mod tests;
