//! The bring-up handshake as a sans-IO state machine: what the controller receives from the
//! stage node goes in ([`Startup::heartbeat`], [`Startup::config_ack`], [`Startup::fault`]),
//! and each [`Startup::step`] returns the messages to send. It never calls back into the
//! controller, which sends them and owns the transport.
//!
//! Steps: wait for the node's heartbeat (`discover_timeout`); CONFIG_WRITE the loop rate, the
//! command watchdog and each axis's voltage range, safe-stop ramp and rest voltage, and wait
//! for every CONFIG_ACK; wait for the outputs to settle at their rest voltages; NMT start and
//! wait for an operational heartbeat; CONTROL enable and wait for a heartbeat with all axes
//! enabled (each within `step_timeout`).

use std::time::Duration;

use can_driver::protocol::{
    AckStatus, ConfigAck, ConfigWrite, Control, ControlRequest, Heartbeat, Nmt, NmtCommand,
    NodeState, Parameter,
};
use can_driver::{AxisIndex, AxisMask, Message, NodeId};

use super::preflight::Prepared;
use super::stop::RuntimeError;

/// Request tokens (CONFIG_WRITE, CONTROL): 1, 2, …, 255, 1, … (0 is never used).
#[derive(Debug, Clone)]
pub(crate) struct Tokens {
    next: u8,
}

impl Tokens {
    /// Tokens from 1.
    pub(crate) fn new() -> Self {
        Self { next: 1 }
    }

    /// The next token.
    pub(crate) fn take(&mut self) -> u8 {
        let t = self.next;
        self.next = self.next.wrapping_add(1).max(1);
        t
    }
}

#[derive(Debug, Clone)]
enum Step {
    Discover {
        since: Duration,
    },
    Configure {
        since: Duration,
        pending: Vec<(u8, Parameter)>,
    },
    Settle {
        until: Duration,
    },
    Start {
        since: Duration,
    },
    Enable {
        since: Duration,
    },
    Done,
}

/// The bring-up of one stage node.
#[derive(Debug)]
pub(crate) struct Startup {
    step: Step,
    node: NodeId,
    axes: AxisMask,
    configuration: Vec<Parameter>,
    settle: Duration,
    discover_timeout: Duration,
    step_timeout: Duration,
    last_heartbeat: Option<Heartbeat>,
    error: Option<RuntimeError>,
}

impl Startup {
    /// The bring-up of the node of `prep`, its axes `axes`, starting at `now`.
    pub(crate) fn new(prep: &Prepared, axes: AxisMask, now: Duration) -> Self {
        Self {
            step: Step::Discover { since: now },
            node: prep.config.node,
            axes,
            configuration: configuration(prep),
            settle: rest_settle_time(prep),
            discover_timeout: prep.config.discover_timeout,
            step_timeout: prep.config.step_timeout,
            last_heartbeat: None,
            error: None,
        }
    }

    /// A heartbeat of the stage node.
    pub(crate) fn heartbeat(&mut self, h: Heartbeat) {
        self.last_heartbeat = Some(h);
    }

    /// A CONFIG_ACK of the stage node; `false` when none is awaited (the frame is ignored). A
    /// refusal is returned by the next [`Startup::step`].
    pub(crate) fn config_ack(&mut self, a: &ConfigAck) -> bool {
        let Step::Configure { pending, .. } = &mut self.step else {
            return false;
        };
        if let Some(pos) = pending.iter().position(|(t, _)| *t == a.token) {
            let (_, p) = pending.remove(pos);
            if a.status != AckStatus::Accepted && self.error.is_none() {
                self.error = Some(RuntimeError::ConfigRefused {
                    parameter: p.name(),
                    value: p.value(),
                    unit: p.unit(),
                    status: a.status.name(),
                });
            }
        }
        true
    }

    /// A fault the node reported during bring-up (EMCY); the first one is returned by the next
    /// [`Startup::step`].
    pub(crate) fn fault(&mut self, e: RuntimeError) {
        self.error.get_or_insert(e);
    }

    /// One step at `now`: appends the messages to send to `out` (numbered from `tokens`) and
    /// returns whether the node is operational with every axis enabled.
    pub(crate) fn step(
        &mut self,
        now: Duration,
        tokens: &mut Tokens,
        out: &mut Vec<Message>,
    ) -> Result<bool, RuntimeError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let waited = |since: Duration| now.saturating_sub(since);
        match self.step.clone() {
            Step::Discover { since } => self.discover(now, since, tokens, out)?,
            Step::Configure { since, pending } => {
                if pending.is_empty() {
                    self.step = Step::Settle {
                        until: now + self.settle,
                    };
                } else if waited(since) > self.step_timeout {
                    let missing: Vec<&str> = pending.iter().map(|(_, p)| p.name()).collect();
                    return Err(RuntimeError::StartupTimeout {
                        step: "the configuration acknowledgements",
                        waited_s: self.step_timeout.as_secs_f64(),
                        detail: format!(" (missing: {})", missing.join(", ")),
                    });
                }
            }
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
                    out.push(Message::Control(Control {
                        node: self.node,
                        request: ControlRequest::Enable,
                        axes: self.axes,
                        token: tokens.take(),
                    }));
                    self.last_heartbeat = None;
                    self.step = Step::Enable { since: now };
                } else if waited(since) > self.step_timeout {
                    return Err(self.timeout("an operational heartbeat after NMT start"));
                }
            }
            Step::Enable { since } => {
                let mask = self.axes.bits();
                if self
                    .last_heartbeat
                    .is_some_and(|h| h.enabled.bits() & mask == mask)
                {
                    self.step = Step::Done;
                    return Ok(true);
                } else if waited(since) > self.step_timeout {
                    return Err(self.timeout("a heartbeat with all axes enabled"));
                }
            }
            Step::Done => return Ok(true),
        }
        Ok(false)
    }

    /// Discovery: the node's first heartbeat (refused in state fault) sends the configuration
    /// writes, one token each; none within the discover timeout is an error.
    fn discover(
        &mut self,
        now: Duration,
        since: Duration,
        tokens: &mut Tokens,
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
        if h.state == NodeState::Fault {
            return Err(RuntimeError::NodeFault(format!(
                "node {} heartbeats in state fault (error register 0x{:02X})",
                self.node,
                h.error_register.bits()
            )));
        }
        let mut pending = Vec::with_capacity(self.configuration.len());
        for &parameter in &self.configuration {
            let token = tokens.take();
            out.push(Message::ConfigWrite(ConfigWrite {
                node: self.node,
                token,
                parameter,
            }));
            pending.push((token, parameter));
        }
        self.step = Step::Configure {
            since: now,
            pending,
        };
        Ok(())
    }

    fn timeout(&self, step: &'static str) -> RuntimeError {
        let detail = self.last_heartbeat.map_or_else(
            || " (no heartbeat since the request)".into(),
            |h| {
                format!(
                    " (last heartbeat: state {}, enabled 0x{:02X})",
                    h.state.name(),
                    h.enabled.bits()
                )
            },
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
mod tests {
    use can_driver::protocol::ErrorRegister;

    use super::*;
    use crate::planner::Plan;
    use crate::runtime::{RuntimeConfig, prepare};
    use crate::stage::PlanarStage;

    const PLAN: &str = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 1e-6 }\nduration_s = 0.02\n";
    const MS: Duration = Duration::from_millis(1);

    fn startup() -> (Startup, Prepared) {
        let stage = PlanarStage::shipped().unwrap();
        let prep = prepare(
            &Plan::from_toml_str(PLAN).unwrap(),
            &stage,
            &RuntimeConfig::default(),
        )
        .unwrap();
        let axes = AxisMask::new(0b111).unwrap();
        (Startup::new(&prep, axes, Duration::ZERO), prep)
    }

    fn heartbeat(state: NodeState, enabled: u8) -> Heartbeat {
        Heartbeat {
            node: NodeId::DEFAULT,
            state,
            counter: 0,
            enabled: AxisMask::new(enabled).unwrap(),
            error_register: ErrorRegister::new(0).unwrap(),
        }
    }

    fn step(s: &mut Startup, now: Duration, t: &mut Tokens) -> (bool, Vec<Message>) {
        let mut out = Vec::new();
        let done = s.step(now, t, &mut out).unwrap();
        (done, out)
    }

    #[test]
    fn the_handshake_sends_each_frame_once_in_order() {
        let (mut s, prep) = startup();
        let mut t = Tokens::new();
        // No heartbeat yet: nothing to send.
        assert_eq!(step(&mut s, MS, &mut t), (false, vec![]));
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        let (done, writes) = step(&mut s, 2 * MS, &mut t);
        assert!(!done);
        // Loop rate, watchdog, then 4 parameters for each of the 3 axes: 14 writes, tokens 1..=14.
        assert_eq!(writes.len(), 2 + 4 * 3);
        let mut acks = Vec::new();
        for (k, m) in writes.iter().enumerate() {
            let Message::ConfigWrite(w) = m else {
                panic!("expected CONFIG_WRITE, got {m:?}");
            };
            assert_eq!(usize::from(w.token), k + 1);
            acks.push(ConfigAck {
                node: w.node,
                token: w.token,
                status: AckStatus::Accepted,
                parameter: w.parameter,
            });
        }
        let Message::ConfigWrite(rate) = &writes[0] else {
            unreachable!()
        };
        assert_eq!(rate.parameter, Parameter::LoopRate { rate_hz: 2000.0 });
        // The watchdog: 10 periods of 0.5 ms.
        let Message::ConfigWrite(dog) = &writes[1] else {
            unreachable!()
        };
        assert_eq!(
            dog.parameter,
            Parameter::CommandWatchdog { timeout_s: 5e-3 }
        );
        for a in &acks[..13] {
            assert!(s.config_ack(a));
        }
        assert_eq!(
            step(&mut s, 3 * MS, &mut t),
            (false, vec![]),
            "one ack missing"
        );
        assert!(s.config_ack(&acks[13]));
        assert_eq!(
            step(&mut s, 4 * MS, &mut t),
            (false, vec![]),
            "settling begins"
        );
        // The outputs settle: the widest range (-20..120 V) at the ramp rate, plus 10 ms.
        let law = prep.laws[0];
        let settle = (law.limits.v_max - law.limits.v_min) / prep.config.rest_ramp_v_per_s + 0.01;
        let until = 4 * MS + Duration::from_secs_f64(settle);
        assert_eq!(step(&mut s, until - MS, &mut t), (false, vec![]));
        let (_, start) = step(&mut s, until, &mut t);
        assert_eq!(
            start,
            vec![Message::Nmt(Nmt {
                command: NmtCommand::Start,
                target: Some(NodeId::DEFAULT)
            })]
        );
        // A heartbeat from before the start does not count; an operational one does.
        assert_eq!(step(&mut s, until + MS, &mut t), (false, vec![]));
        s.heartbeat(heartbeat(NodeState::Operational, 0));
        let (_, enable) = step(&mut s, until + 2 * MS, &mut t);
        assert_eq!(
            enable,
            vec![Message::Control(Control {
                node: NodeId::DEFAULT,
                request: ControlRequest::Enable,
                axes: AxisMask::new(0b111).unwrap(),
                token: 15,
            })]
        );
        // Two of three axes enabled is not enough.
        s.heartbeat(heartbeat(NodeState::Operational, 0b011));
        assert_eq!(step(&mut s, until + 3 * MS, &mut t), (false, vec![]));
        s.heartbeat(heartbeat(NodeState::Operational, 0b111));
        assert_eq!(step(&mut s, until + 4 * MS, &mut t), (true, vec![]));
        assert_eq!(step(&mut s, until + 5 * MS, &mut t), (true, vec![]));
    }

    #[test]
    fn a_refusal_a_fault_and_the_timeouts_are_errors() {
        let mut t = Tokens::new();
        // A refused write names the parameter.
        let (mut s, _) = startup();
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        let (_, writes) = step(&mut s, MS, &mut t);
        let Message::ConfigWrite(w) = writes[0] else {
            unreachable!()
        };
        s.config_ack(&ConfigAck {
            node: w.node,
            token: w.token,
            status: AckStatus::OutOfRange,
            parameter: w.parameter,
        });
        let e = s.step(2 * MS, &mut t, &mut Vec::new()).unwrap_err();
        assert!(
            matches!(e, RuntimeError::ConfigRefused { parameter, .. } if parameter == w.parameter.name())
        );
        // A node in fault is refused at once.
        let (mut s, _) = startup();
        s.heartbeat(heartbeat(NodeState::Fault, 0));
        assert!(matches!(
            s.step(MS, &mut t, &mut Vec::new()),
            Err(RuntimeError::NodeFault(_))
        ));
        // No heartbeat: waits exactly discover_timeout (3 s), then refuses.
        let (mut s, _) = startup();
        let timeout = RuntimeConfig::default().discover_timeout;
        assert_eq!(step(&mut s, timeout, &mut t), (false, vec![]));
        assert!(matches!(
            s.step(timeout + MS, &mut t, &mut Vec::new()),
            Err(RuntimeError::NoHeartbeat { node: 1, .. })
        ));
        // Acks missing past step_timeout (1 s) name what is missing.
        let (mut s, _) = startup();
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        step(&mut s, MS, &mut t);
        let e = s
            .step(MS + Duration::from_secs(1) + MS, &mut t, &mut Vec::new())
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("(missing: LoopRate, CommandWatchdog, VoltageMin"),
            "{e}"
        );
        // An ack that answers nothing awaited is ignored.
        let (mut s, _) = startup();
        assert!(!s.config_ack(&ConfigAck {
            node: NodeId::DEFAULT,
            token: 1,
            status: AckStatus::Accepted,
            parameter: Parameter::LoopRate { rate_hz: 2000.0 },
        }));
    }

    /// Heartbeat, writes at 1 ms, every write acknowledged, settling from 2 ms: returns when
    /// the outputs have settled (NMT start is sent at that instant).
    fn configured(s: &mut Startup, prep: &Prepared, t: &mut Tokens) -> Duration {
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        let (_, writes) = step(s, MS, t);
        for m in &writes {
            let Message::ConfigWrite(w) = m else {
                unreachable!()
            };
            s.config_ack(&ConfigAck {
                node: w.node,
                token: w.token,
                status: AckStatus::Accepted,
                parameter: w.parameter,
            });
        }
        step(s, 2 * MS, t);
        2 * MS + rest_settle_time(prep)
    }

    #[test]
    fn each_wait_ends_exactly_at_its_timeout() {
        let mut t = Tokens::new();
        let timeout = RuntimeConfig::default().step_timeout;
        assert_eq!(timeout, Duration::from_secs(1));
        let failed_step =
            |s: &mut Startup, now, t: &mut Tokens| match s.step(now, t, &mut Vec::new()) {
                Err(RuntimeError::StartupTimeout { step, detail, .. }) => (step, detail),
                other => panic!("expected a startup timeout, got {other:?}"),
            };
        // The acknowledgements: written at 1 ms, still awaited at 1 ms + 1 s, refused after.
        let (mut s, _) = startup();
        s.heartbeat(heartbeat(NodeState::PreOperational, 0));
        step(&mut s, MS, &mut t);
        assert_eq!(step(&mut s, MS + timeout, &mut t), (false, vec![]));
        let (what, _) = failed_step(&mut s, 2 * MS + timeout, &mut t);
        assert_eq!(what, "the configuration acknowledgements");
        // NMT start sent at `until`: an operational heartbeat is awaited for 1 s.
        let (mut s, prep) = startup();
        let until = configured(&mut s, &prep, &mut t);
        assert_eq!(step(&mut s, until, &mut t).1.len(), 1, "NMT start");
        assert_eq!(step(&mut s, until + timeout, &mut t), (false, vec![]));
        let (what, detail) = failed_step(&mut s, until + timeout + MS, &mut t);
        assert_eq!(what, "an operational heartbeat after NMT start");
        assert_eq!(detail, " (no heartbeat since the request)");
        // Enable sent at `until + 1 ms`: a heartbeat with every axis enabled, for 1 s.
        let (mut s, prep) = startup();
        let until = configured(&mut s, &prep, &mut t);
        step(&mut s, until, &mut t);
        s.heartbeat(heartbeat(NodeState::Operational, 0));
        assert_eq!(
            step(&mut s, until + MS, &mut t).1.len(),
            1,
            "CONTROL enable"
        );
        s.heartbeat(heartbeat(NodeState::Operational, 0b001));
        assert_eq!(step(&mut s, until + MS + timeout, &mut t), (false, vec![]));
        let (what, detail) = failed_step(&mut s, until + 2 * MS + timeout, &mut t);
        assert_eq!(what, "a heartbeat with all axes enabled");
        assert!(detail.ends_with("enabled 0x01)"), "{detail}");
    }

    #[test]
    fn the_first_fault_of_the_bring_up_is_returned_once() {
        let mut t = Tokens::new();
        let (mut s, _) = startup();
        s.fault(RuntimeError::NodeFault("first".into()));
        s.fault(RuntimeError::NodeFault("second".into()));
        match s.step(MS, &mut t, &mut Vec::new()) {
            Err(RuntimeError::NodeFault(d)) => assert_eq!(d, "first"),
            other => panic!("expected the first fault, got {other:?}"),
        }
        assert_eq!(step(&mut s, 2 * MS, &mut t), (false, vec![]));
    }

    #[test]
    fn tokens_skip_zero() {
        let mut t = Tokens::new();
        let seen: Vec<u8> = (0..256).map(|_| t.take()).collect();
        assert_eq!(seen[0], 1);
        assert_eq!(seen[254], 255);
        assert_eq!(seen[255], 1);
        assert!(!seen.contains(&0));
    }
}
