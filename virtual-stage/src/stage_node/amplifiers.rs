//! The node's amplifiers: per axis, the voltage range, the rest voltage, the output and the
//! ramp it follows toward its target, the command waiting for the next SYNC, the watchdog
//! latch and the axis's CiA 402 drive state machine ([`DriveStateMachine`]), which decides
//! whether the output follows the commands, ramps to rest or is off. [`Amplifiers::step`]
//! gives the output over time (and ends a stop ramp, transitions 12 and 14); the other methods
//! are the state changes the services and the fault decisions ask for. They never see the bus
//! or the node.
//!
//! # What each drive state does to the output
//!
//! | state | output | commands |
//! |-------|--------|----------|
//! | Operation enabled | follows the commands (entered: holds its voltage until the first) | taken |
//! | Quick stop active, Fault reaction active | ramps to the rest voltage at the safe-stop ramp; then 12 to Switch on disabled, 14 to Fault | ignored |
//! | every other state | at the rest voltage (left from Operation enabled by 5, 8 or 9: at once) | ignored |

mod drive;

use std::time::Duration;

use axis_control::drive_state::{DriveCommand, DriveState, DriveStateMachine, Transition};
use can_driver::protocol::Parameter;
use can_driver::{AxisIndex, AxisMask, SequenceTracker};

use crate::NodeError;
use crate::config::NodeConfig;

/// One axis's amplifier: hardware range and rest voltage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisDrive {
    /// Lowest output the amplifier can produce, V.
    pub hardware_min_v: f64,
    /// Highest output the amplifier can produce, V.
    pub hardware_max_v: f64,
    /// Voltage of the PEA at rest (safe-stop target), V.
    pub rest_voltage_v: f64,
}

/// A command stored for the next SYNC.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingCommand {
    seq: u8,
    voltage_v: f64,
    clamped: bool,
    packed: bool,
}

/// Which frame a command came in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CommandFrame {
    /// The axis's RPDO, with its controlword (`0x6040`) when its mapping carries one.
    Axis {
        /// The controlword the RPDO carries.
        controlword: Option<u16>,
    },
    /// The packed CAN FD frame (no controlword).
    Packed,
}

/// What became of a received command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CommandOutcome {
    /// Not taken: unknown axis, node not operational, axis not enabled, safe-stopping or
    /// faulted.
    Ignored,
    /// Stored for the next SYNC; `clamped` when it was clamped to the voltage range.
    Accepted { clamped: bool },
}

/// Why the amplifiers refused a parameter (the SDO server answers it with an abort code,
/// `objects.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// The value does not fit the axis's other settings: a limit beyond the hardware range, a
    /// minimum at or above the maximum, a range that leaves out the rest voltage, a rest
    /// voltage outside the range.
    Incompatible,
    /// Not an axis parameter, or an axis the node does not have.
    Rejected,
}

/// One axis's amplifier state.
#[derive(Debug)]
pub(crate) struct Amplifier {
    index: AxisIndex,
    hardware_min_v: f64,
    hardware_max_v: f64,
    /// Configured voltage range, V.
    v_min: f64,
    v_max: f64,
    /// Rest (safe-stop target) voltage, V.
    rest_v: f64,
    safe_ramp_v_per_s: f64,
    slew_v_per_s: Option<f64>,
    /// The axis's CiA 402 power drive state machine.
    drive: DriveStateMachine,
    /// The last controlword written (`0x6040`), as read back.
    controlword: u16,
    watchdog_expired: bool,
    /// Output now, V.
    output_v: f64,
    /// Where the output ramps to, V, at `rate_v_per_s` (V/s, ∞ = at once).
    target_v: f64,
    rate_v_per_s: f64,
    pending: Option<PendingCommand>,
    /// The controlword of the last RPDO, taking effect at the next SYNC.
    pending_controlword: Option<u16>,
    applied_seq: u8,
    clamped: bool,
    /// Receive time of the last command taken (arms the watchdog).
    last_command: Option<Duration>,
    /// The axis's command sequence numbers (single-axis commands).
    commands: SequenceTracker,
}

impl Amplifier {
    /// The amplifier of axis `index`, at rest, disabled; the range is the config's or the
    /// hardware's and must hold the rest voltage.
    pub(crate) fn new(
        index: AxisIndex,
        d: &AxisDrive,
        config: &NodeConfig,
    ) -> Result<Self, NodeError> {
        let v_min = config.voltage_min_v.unwrap_or(d.hardware_min_v);
        let v_max = config.voltage_max_v.unwrap_or(d.hardware_max_v);
        let range = format!(
            "must be within the amplifier range [{}, {}] V",
            d.hardware_min_v, d.hardware_max_v
        );
        if v_min < d.hardware_min_v || v_min >= d.hardware_max_v {
            return Err(NodeError::Config {
                field: "voltage_min_v",
                value: v_min.to_string(),
                limit: range,
            });
        }
        if v_max > d.hardware_max_v || v_max <= v_min {
            return Err(NodeError::Config {
                field: "voltage_max_v",
                value: v_max.to_string(),
                limit: format!("{range} and above voltage_min_v = {v_min}"),
            });
        }
        if !(d.rest_voltage_v >= v_min && d.rest_voltage_v <= v_max) {
            return Err(NodeError::Config {
                field: "rest_voltage_v",
                value: d.rest_voltage_v.to_string(),
                limit: format!("must be within the voltage range [{v_min}, {v_max}] V"),
            });
        }
        Ok(Self {
            index,
            hardware_min_v: d.hardware_min_v,
            hardware_max_v: d.hardware_max_v,
            v_min,
            v_max,
            rest_v: d.rest_voltage_v,
            safe_ramp_v_per_s: config.safe_stop_ramp_v_per_s,
            slew_v_per_s: config.slew_limit_v_per_s,
            drive: DriveStateMachine::new(),
            controlword: 0,
            watchdog_expired: false,
            output_v: d.rest_voltage_v,
            target_v: d.rest_voltage_v,
            rate_v_per_s: f64::INFINITY,
            pending: None,
            pending_controlword: None,
            applied_seq: 0,
            clamped: false,
            last_command: None,
            commands: SequenceTracker::new(),
        })
    }

    /// Moves the output toward `target` at `rate` (∞ = at once).
    fn set_target(&mut self, target: f64, rate_v_per_s: f64) {
        self.target_v = target;
        self.rate_v_per_s = rate_v_per_s;
        if rate_v_per_s.is_infinite() {
            self.output_v = target;
        }
    }

    fn ramp_to_rest(&mut self) {
        self.pending = None;
        self.set_target(self.rest_v, self.safe_ramp_v_per_s);
    }

    /// The output `dt_s` seconds from now, V: the ramp toward the target, ending there.
    fn output_after(&self, dt_s: f64) -> f64 {
        let step = self.rate_v_per_s * dt_s;
        let d = self.target_v - self.output_v;
        if d.abs() <= step {
            self.target_v
        } else {
            self.output_v + step.copysign(d)
        }
    }

    /// Writes a per-axis parameter (the axis is this one).
    fn apply(&mut self, p: Parameter) -> Result<(), Refusal> {
        match p {
            Parameter::VoltageMin { voltage_v, .. } => {
                if voltage_v < self.hardware_min_v
                    || voltage_v >= self.v_max
                    || voltage_v > self.rest_v
                {
                    return Err(Refusal::Incompatible);
                }
                self.v_min = voltage_v;
            }
            Parameter::VoltageMax { voltage_v, .. } => {
                if voltage_v > self.hardware_max_v
                    || voltage_v <= self.v_min
                    || voltage_v < self.rest_v
                {
                    return Err(Refusal::Incompatible);
                }
                self.v_max = voltage_v;
            }
            Parameter::SlewLimit { rate_v_per_s, .. } => self.slew_v_per_s = Some(rate_v_per_s),
            Parameter::SafeStopRamp { rate_v_per_s, .. } => {
                self.safe_ramp_v_per_s = rate_v_per_s;
            }
            Parameter::RestVoltage { voltage_v, .. } => {
                if voltage_v < self.v_min || voltage_v > self.v_max {
                    return Err(Refusal::Incompatible);
                }
                self.rest_v = voltage_v;
                // An axis whose output is off holds its rest voltage: it ramps to the new one.
                if !self.output_enabled() {
                    self.ramp_to_rest();
                }
            }
            _ => return Err(Refusal::Rejected),
        }
        Ok(())
    }

    /// This axis's parameters with the values in effect; the slew limit only once set (it is
    /// off until then).
    fn in_effect(&self) -> Vec<Parameter> {
        let axis = self.index;
        let mut list = vec![
            Parameter::VoltageMin {
                axis,
                voltage_v: self.v_min,
            },
            Parameter::VoltageMax {
                axis,
                voltage_v: self.v_max,
            },
        ];
        if let Some(rate_v_per_s) = self.slew_v_per_s {
            list.push(Parameter::SlewLimit { axis, rate_v_per_s });
        }
        list.push(Parameter::SafeStopRamp {
            axis,
            rate_v_per_s: self.safe_ramp_v_per_s,
        });
        list.push(Parameter::RestVoltage {
            axis,
            voltage_v: self.rest_v,
        });
        list
    }
}

/// One reading's amplifier part: the axis, its status bits and the seq of the command in
/// effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct AmplifierStatus {
    pub(crate) axis: AxisIndex,
    /// The statusword ([`Amplifier::statusword`]), without the sample's bits.
    pub(crate) statusword: u16,
    pub(crate) applied_seq: u8,
}

/// The amplifiers of every axis of the node.
#[derive(Debug)]
pub(crate) struct Amplifiers {
    axes: Vec<Amplifier>,
    /// Mean output of each axis over the last [`Amplifiers::step`], V.
    mean_v: Vec<f64>,
    /// The packed command stream's sequence numbers.
    packed_commands: SequenceTracker,
    /// Seq of the last packed command that took effect.
    packed_applied_seq: u8,
}

impl Amplifiers {
    /// The amplifiers `axes` (axis i at index i).
    pub(crate) fn new(axes: Vec<Amplifier>) -> Self {
        Self {
            mean_v: vec![0.0; axes.len()],
            axes,
            packed_commands: SequenceTracker::new(),
            packed_applied_seq: 0,
        }
    }

    /// Number of axes.
    pub(crate) fn len(&self) -> usize {
        self.axes.len()
    }

    /// Output of each axis now, V.
    pub(crate) fn outputs_v(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.output_v).collect()
    }

    /// Rest voltage of each axis, V.
    pub(crate) fn rests_v(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.rest_v).collect()
    }

    /// The enabled axes.
    pub(crate) fn enabled(&self) -> AxisMask {
        self.axes
            .iter()
            .filter(|a| a.output_enabled())
            .fold(AxisMask::NONE, |m, a| m.with(a.index))
    }

    /// Every axis of the node.
    pub(crate) fn all(&self) -> AxisMask {
        self.axes
            .iter()
            .fold(AxisMask::NONE, |m, a| m.with(a.index))
    }

    /// Whether an output is still ramping toward its target.
    pub(crate) fn ramping(&self) -> bool {
        self.axes.iter().any(|a| a.output_v != a.target_v)
    }

    /// Advances every output by `dt_s` seconds along its ramp and returns each one's mean over
    /// that time, V (the trapezoid of its start and end).
    pub(crate) fn step(&mut self, dt_s: f64) -> &[f64] {
        for (v, a) in self.mean_v.iter_mut().zip(self.axes.iter_mut()) {
            let end = a.output_after(dt_s);
            *v = 0.5 * (a.output_v + end);
            a.output_v = end;
            a.end_ramp();
        }
        &self.mean_v
    }

    /// Receive time of the oldest last command among the axes taking commands: the watchdog
    /// runs from it.
    pub(crate) fn oldest_command(&self) -> Option<Duration> {
        self.axes
            .iter()
            .filter(|a| a.accepting())
            .filter_map(|a| a.last_command)
            .min()
    }

    /// The axes taking commands whose last command is `watchdog` or more before `at`, each with
    /// its silence.
    pub(crate) fn silent_since(
        &self,
        at: Duration,
        watchdog: Duration,
    ) -> Vec<(AxisIndex, Duration)> {
        self.axes
            .iter()
            .filter_map(|a| match a.last_command {
                Some(last) if a.accepting() && last + watchdog <= at => {
                    Some((a.index, at.saturating_sub(last)))
                }
                _ => None,
            })
            .collect()
    }

    /// Counts a packed command frame's sequence number.
    pub(crate) fn observe_packed(&mut self, seq: u8) {
        // Duplicates and stale numbers are counted by the tracker; the frame still counts.
        let _ = self.packed_commands.observe(seq);
    }

    /// A command for `axis` received at `t` in `frame`, stored for the next SYNC when the
    /// node is `operational`: an RPDO's controlword always, its voltage (clamped to the
    /// voltage range) when the axis takes commands.
    pub(crate) fn command(
        &mut self,
        axis: AxisIndex,
        seq: u8,
        voltage_v: f64,
        t: Duration,
        frame: CommandFrame,
        operational: bool,
    ) -> CommandOutcome {
        let Some(a) = self.axes.get_mut(usize::from(axis.get())) else {
            return CommandOutcome::Ignored;
        };
        let packed = frame == CommandFrame::Packed;
        if !packed {
            // Gaps, duplicates and stale numbers are counted by the tracker (see `seq_missed`).
            let _ = a.commands.observe(seq);
        }
        if !operational {
            return CommandOutcome::Ignored;
        }
        if let CommandFrame::Axis {
            controlword: Some(cw),
        } = frame
        {
            a.pending_controlword = Some(cw);
        }
        if !a.accepting() {
            return CommandOutcome::Ignored;
        }
        let v = voltage_v.clamp(a.v_min, a.v_max);
        let clamped = v != voltage_v;
        a.pending = Some(PendingCommand {
            seq,
            voltage_v: v,
            clamped,
            packed,
        });
        a.last_command = Some(t);
        CommandOutcome::Accepted { clamped }
    }

    /// The command sequence after the newest `axis` received (0 before any): the sequence of
    /// an RPDO whose mapping carries none.
    pub(crate) fn next_seq(&self, axis: AxisIndex) -> u8 {
        self.axes
            .get(usize::from(axis.get()))
            .and_then(|a| a.commands.newest())
            .map_or(0, |n| n.wrapping_add(1))
    }

    /// A controlword from an RPDO that carries no voltage for `axis`: stored for the next
    /// SYNC when the node is `operational`, as a command's is; whether it was.
    pub(crate) fn rpdo_controlword(&mut self, axis: AxisIndex, cw: u16, operational: bool) -> bool {
        match self.axes.get_mut(usize::from(axis.get())) {
            Some(a) if operational => {
                a.pending_controlword = Some(cw);
                true
            }
            _ => false,
        }
    }

    /// Makes the stored commands take effect (at a SYNC): each axis's controlword first (the
    /// transition it asks for, with the output following), then its voltage if the axis
    /// takes commands; returns how many voltages did.
    pub(crate) fn apply_pending(&mut self) -> u64 {
        let mut applied = 0;
        for a in &mut self.axes {
            if let Some(cw) = a.pending_controlword.take() {
                a.on_controlword(cw);
            }
            if let Some(p) = a.pending.take()
                && a.accepting()
            {
                let rate = a.slew_v_per_s.unwrap_or(f64::INFINITY);
                a.set_target(p.voltage_v, rate);
                a.applied_seq = p.seq;
                if p.packed {
                    self.packed_applied_seq = p.seq;
                }
                a.clamped = p.clamped;
                applied += 1;
            }
        }
        applied
    }

    /// Seq of the last packed command that took effect.
    pub(crate) fn packed_applied_seq(&self) -> u8 {
        self.packed_applied_seq
    }

    /// Each axis's status for a reading.
    pub(crate) fn statuses(&self) -> Vec<AmplifierStatus> {
        self.axes
            .iter()
            .map(|a| AmplifierStatus {
                axis: a.index,
                statusword: a.statusword(),
                applied_seq: a.applied_seq,
            })
            .collect()
    }

    /// Command sequence numbers missed (gaps), all axes and the packed stream.
    pub(crate) fn seq_missed(&self) -> u64 {
        self.axes
            .iter()
            .map(|a| a.commands.stats().missed)
            .sum::<u64>()
            + self.packed_commands.stats().missed
    }

    /// Whether an axis of `mask` is faulted (Fault reaction active or Fault).
    pub(crate) fn any_faulted(&self, mask: AxisMask) -> bool {
        self.axes
            .iter()
            .any(|a| mask.contains(a.index) && a.faulted())
    }

    /// The node has initialised: each axis's transition 1, to Switch on disabled.
    pub(crate) fn boot_done(&mut self) {
        for a in &mut self.axes {
            a.drive.boot_done();
        }
    }

    /// The drive state of each axis.
    pub(crate) fn drive_states(&self) -> Vec<DriveState> {
        self.axes.iter().map(|a| a.drive.state()).collect()
    }

    /// A controlword for `axis` (a write of `0x6040 + 0x800·axis`): the transition taken;
    /// `None` for an axis the node does not have.
    pub(crate) fn controlword(&mut self, axis: usize, cw: u16) -> Option<Transition> {
        self.axes.get_mut(axis).map(|a| a.on_controlword(cw))
    }

    /// The last controlword of `axis` (`0x6040`) and its statusword (`0x6041`).
    pub(crate) fn words(&self, axis: usize) -> Option<(u16, u16)> {
        self.axes.get(axis).map(|a| (a.controlword, a.statusword()))
    }

    /// A safe stop of the axes of `mask`: Quick stop (11 from Operation enabled: the output
    /// ramps to rest; 7 or 10 from the states without output).
    pub(crate) fn safe_stop(&mut self, mask: AxisMask) {
        for a in self.of(mask) {
            a.request(DriveCommand::QuickStop.word());
        }
    }

    /// A fault (transition 13, with CiA 301 emergency error code `code`) on the axes of
    /// `faulted`, and the watchdog flag on those of `watchdog`.
    pub(crate) fn latch(&mut self, faulted: AxisMask, watchdog: AxisMask, code: u16) {
        for a in &mut self.axes {
            if watchdog.contains(a.index) {
                a.watchdog_expired = true;
            }
            if faulted.contains(a.index) {
                a.fault(code);
            }
        }
    }

    /// Leaving NMT operational (stop, pre-operational): a quick stop of every axis, as
    /// CiA 402's abort connection option 3 does (11 from Operation enabled: the output ramps
    /// to rest, then 12; 7 or 10 from the states without output; a fault or a stop already
    /// running stays).
    pub(crate) fn disable_all(&mut self) {
        for a in &mut self.axes {
            a.pending_controlword = None;
            a.request(DriveCommand::QuickStop.word());
        }
    }

    /// A reset (NMT reset node or communication): every drive back to power-up (transition
    /// 0, Not ready to switch on, until [`Amplifiers::boot_done`]), the watchdog latch
    /// cleared, the last commands forgotten.
    pub(crate) fn clear_latches(&mut self) {
        for a in &mut self.axes {
            a.drive = DriveStateMachine::new();
            a.controlword = 0;
            a.pending_controlword = None;
            a.watchdog_expired = false;
            a.last_command = None;
        }
    }

    /// Writes a per-axis parameter; [`Refusal::Rejected`] for an axis the node does not have.
    pub(crate) fn apply(&mut self, axis: AxisIndex, p: Parameter) -> Result<(), Refusal> {
        self.axes
            .get_mut(usize::from(axis.get()))
            .map_or(Err(Refusal::Rejected), |a| a.apply(p))
    }

    /// Every axis's parameters with the values in effect, in axis order (a slew limit only
    /// once set).
    pub(crate) fn in_effect(&self) -> Vec<Parameter> {
        self.axes.iter().flat_map(Amplifier::in_effect).collect()
    }

    fn of(&mut self, mask: AxisMask) -> impl Iterator<Item = &mut Amplifier> {
        self.axes.iter_mut().filter(move |a| mask.contains(a.index))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_driver::protocol::{AxisStatus, Statusword};

    const DRIVE: AxisDrive = AxisDrive {
        hardware_min_v: 0.0,
        hardware_max_v: 100.0,
        rest_voltage_v: 25.0,
    };

    /// An RPDO's frame with Enable operation, as a running master sends.
    const ENABLE: CommandFrame = CommandFrame::Axis {
        controlword: Some(0x000F),
    };

    fn axis(i: u8) -> AxisIndex {
        AxisIndex::new(i).expect("axis")
    }

    /// The master's walk of the axes of `mask` to Operation enabled by controlword:
    /// Shutdown, Switch on, Enable operation (CiA 402 transitions 2, 3, 4).
    fn enable(amps: &mut Amplifiers, mask: AxisMask) {
        for a in mask.iter() {
            for cw in [0x0006, 0x0007, 0x000F] {
                amps.controlword(usize::from(a.get()), cw);
            }
        }
    }

    /// A fault reset of `axis` by controlword (bit 7 clear, then set: 15 from Fault); whether
    /// an axis is still faulted.
    fn fault_reset(amps: &mut Amplifiers, axis: AxisIndex) -> bool {
        for cw in [0x0000, 0x0080] {
            amps.controlword(usize::from(axis.get()), cw);
        }
        amps.any_faulted(AxisMask::ALL)
    }

    fn amplifiers(config: &NodeConfig) -> Amplifiers {
        let axes = (0..2)
            .map(|i| Amplifier::new(axis(i), &DRIVE, config).expect("valid"))
            .collect();
        let mut amps = Amplifiers::new(axes);
        amps.boot_done();
        amps
    }

    #[test]
    fn a_range_that_leaves_out_the_rest_voltage_is_refused() {
        let config = NodeConfig {
            voltage_min_v: Some(30.0),
            ..NodeConfig::default()
        };
        let err = Amplifier::new(axis(0), &DRIVE, &config).expect_err("25 V is below 30 V");
        assert!(err.to_string().contains("rest_voltage_v"), "{err}");
    }

    #[test]
    fn a_command_is_taken_only_when_operational_and_enabled_and_clamped_to_the_range() {
        let mut amps = amplifiers(&NodeConfig::default());
        let t = Duration::from_millis(1);
        assert_eq!(
            amps.command(axis(0), 1, 40.0, t, ENABLE, true),
            CommandOutcome::Ignored
        );
        enable(&mut amps, AxisMask::single(axis(0)));
        assert_eq!(
            amps.command(axis(0), 2, 40.0, t, ENABLE, false),
            CommandOutcome::Ignored
        );
        assert_eq!(
            amps.command(axis(0), 3, 140.0, t, ENABLE, true),
            CommandOutcome::Accepted { clamped: true }
        );
        assert_eq!(
            amps.command(axis(5), 4, 40.0, t, ENABLE, true),
            CommandOutcome::Ignored
        );
        assert_eq!(amps.oldest_command(), Some(t));
        assert_eq!(amps.apply_pending(), 1);
        assert_eq!(
            amps.outputs_v(),
            vec![100.0, 25.0],
            "no slew limit: at once"
        );
        // Enable operation in Operation enabled changes nothing: its output holds.
        amps.controlword(0, 0x000F);
        assert_eq!(amps.outputs_v(), vec![100.0, 25.0]);
        assert_eq!(amps.drive_states()[0], DriveState::OperationEnabled);
        let status = amps.statuses()[0];
        assert_eq!(status.applied_seq, 3);
        // Operation enabled at its target (0x0637) with internal limit active (bit 11).
        assert_eq!(status.statusword, 0x0E37);
        assert_eq!(
            Statusword(status.statusword).status().bits(),
            AxisStatus::OUTPUT_ENABLED | AxisStatus::VOLTAGE_LIMIT
        );
    }

    #[test]
    fn a_slew_limited_output_ramps_and_its_mean_is_the_trapezoid() {
        let config = NodeConfig {
            slew_limit_v_per_s: Some(1000.0),
            ..NodeConfig::default()
        };
        let mut amps = amplifiers(&config);
        enable(&mut amps, AxisMask::single(axis(0)));
        let _ = amps.command(axis(0), 1, 35.0, Duration::ZERO, ENABLE, true);
        amps.apply_pending();
        assert!(amps.ramping());
        // 1000 V/s for 4 ms: 25 → 29 V, mean 27 V; then 6 ms more reach 35 V (mean 32 V
        // over that step), and the ramp stops there.
        assert_eq!(amps.step(0.004)[0], 27.0);
        // Ramping: Operation enabled 0x0237 (target not reached) with bit 12, slew limit.
        assert_eq!(amps.statuses()[0].statusword, 0x1237);
        assert_eq!(amps.step(0.008)[0], 0.5 * (29.0 + 35.0));
        assert_eq!(amps.outputs_v()[0], 35.0);
        assert!(!amps.ramping());
        assert_eq!(amps.statuses()[0].statusword, 0x0637, "at its target");
    }

    #[test]
    fn only_the_axis_commands_go_through_the_axis_sequence_trackers() {
        let mut amps = amplifiers(&NodeConfig::default());
        enable(&mut amps, AxisMask::ALL);
        let t = Duration::ZERO;
        // Axis 0's RPDOs 1 then 4: 2 missing (2 and 3).
        let _ = amps.command(axis(0), 1, 30.0, t, ENABLE, true);
        let _ = amps.command(axis(0), 4, 30.0, t, ENABLE, true);
        assert_eq!(amps.seq_missed(), 2);
        // Packed frames are counted by the packed tracker (observe_packed), not by the
        // axis's: a packed 9 after the RPDO's 4 is no gap of axis 0's.
        let _ = amps.command(axis(0), 9, 30.0, t, CommandFrame::Packed, true);
        assert_eq!(amps.seq_missed(), 2);
    }

    #[test]
    fn a_latched_fault_stops_commands_and_a_fault_reset_clears_it() {
        let mut amps = amplifiers(&NodeConfig::default());
        enable(&mut amps, AxisMask::ALL);
        let _ = amps.command(axis(1), 1, 30.0, Duration::from_millis(2), ENABLE, true);
        let silent = amps.silent_since(Duration::from_millis(7), Duration::from_millis(5));
        assert_eq!(silent, vec![(axis(1), Duration::from_millis(5))]);
        amps.latch(AxisMask::single(axis(1)), AxisMask::single(axis(1)), 0xFF01);
        amps.safe_stop(AxisMask::ALL);
        assert!(amps.any_faulted(AxisMask::single(axis(1))));
        assert_eq!(amps.oldest_command(), None);
        // Axis 1 in Fault reaction active (13), axis 0 in Quick stop active (11): both
        // ramping, so both outputs still driven.
        assert_eq!(
            amps.drive_states(),
            vec![DriveState::QuickStopActive, DriveState::FaultReactionActive]
        );
        let flags = |amps: &Amplifiers| Statusword(amps.statuses()[1].statusword).status().bits();
        let bits = flags(&amps);
        assert_eq!(
            bits,
            AxisStatus::OUTPUT_ENABLED
                | AxisStatus::SAFE_STOP
                | AxisStatus::AXIS_FAULT
                | AxisStatus::WATCHDOG_EXPIRED
        );
        // A fault reset during the reaction does nothing: 15 leaves Fault only.
        assert!(fault_reset(&mut amps, axis(1)));
        // Both outputs are at rest (the command never took effect): the ramps end at the
        // next step, 12 to Switch on disabled (option 2) and 14 to Fault.
        amps.step(0.001);
        assert_eq!(
            amps.drive_states(),
            vec![DriveState::SwitchOnDisabled, DriveState::Fault]
        );
        assert_eq!(
            flags(&amps),
            AxisStatus::AXIS_FAULT | AxisStatus::WATCHDOG_EXPIRED
        );
        assert_eq!(amps.enabled(), AxisMask::NONE);
        assert!(!fault_reset(&mut amps, axis(1)));
        assert_eq!(flags(&amps), 0, "the watchdog latch cleared too");
        assert_eq!(amps.drive_states()[1], DriveState::SwitchOnDisabled);
    }

    #[test]
    fn per_axis_parameters_are_checked_against_the_range_and_the_rest_voltage() {
        // DRIVE: hardware 0 … 100 V, rest 25 V. Each limit from both sides, 1 µV apart, in an
        // order where only the limit under test can refuse.
        let mut amps = amplifiers(&NodeConfig::default());
        let a = axis(1);
        let min = |v| Parameter::VoltageMin {
            axis: a,
            voltage_v: v,
        };
        let max = |v| Parameter::VoltageMax {
            axis: a,
            voltage_v: v,
        };
        let rest = |v| Parameter::RestVoltage {
            axis: a,
            voltage_v: v,
        };
        let bad = Err(Refusal::Incompatible);
        // Minimum: not below the hardware, not above the rest voltage.
        assert_eq!(amps.apply(a, min(-0.000_001)), bad);
        assert_eq!(amps.apply(a, min(0.0)), Ok(()));
        assert_eq!(amps.apply(a, min(25.000_001)), bad, "above the rest");
        // Maximum: not above the hardware, not below the rest voltage.
        assert_eq!(amps.apply(a, max(100.000_001)), bad);
        assert_eq!(amps.apply(a, max(100.0)), Ok(()));
        assert_eq!(amps.apply(a, max(24.999_999)), bad, "below the rest");
        assert_eq!(amps.apply(a, max(25.0)), Ok(()));
        // Minimum below the maximum (25 V = rest = max: only `min < max` refuses).
        assert_eq!(amps.apply(a, min(25.0)), bad, "not below the maximum");
        assert_eq!(amps.apply(a, min(24.999_999)), Ok(()));
        // Maximum above the minimum (min = rest = 25 V: only `max > min` refuses).
        assert_eq!(amps.apply(a, max(30.0)), Ok(()));
        assert_eq!(amps.apply(a, min(25.0)), Ok(()));
        assert_eq!(amps.apply(a, max(25.0)), bad, "not above the minimum");
        assert_eq!(amps.apply(a, max(25.000_001)), Ok(()));
        // Rest voltage within [min, max] = [25, 25.000001] V.
        assert_eq!(amps.apply(a, rest(24.999_999)), bad);
        assert_eq!(amps.apply(a, rest(25.000_002)), bad);
        assert_eq!(amps.apply(a, rest(25.000_001)), Ok(()));
        assert_eq!(amps.apply(a, rest(25.0)), Ok(()));
        // Not an axis parameter, or an axis the node (2 axes) does not have.
        let rejected = Err(Refusal::Rejected);
        assert_eq!(amps.apply(axis(2), min(5.0)), rejected);
        assert_eq!(
            amps.apply(a, Parameter::LoopRate { rate_hz: 1000.0 }),
            rejected
        );
        // In effect: axis 0 untouched (no slew limit set: left out), axis 1 as written.
        let axis1 = |p: &Parameter| p.axis() == Some(a);
        let written: Vec<_> = amps.in_effect().into_iter().filter(axis1).collect();
        assert_eq!(
            written,
            vec![
                min(25.0),
                max(25.000_001),
                Parameter::SafeStopRamp {
                    axis: a,
                    rate_v_per_s: 1000.0, // the config's default
                },
                rest(25.0),
            ]
        );
        assert_eq!(amps.in_effect().len(), 8, "4 per axis without a slew limit");
        let rest = Parameter::RestVoltage {
            axis: axis(0),
            voltage_v: 30.0,
        };
        assert_eq!(amps.apply(axis(0), rest), Ok(()));
        // Disabled: the output ramps to the new rest voltage at the safe-stop rate.
        assert!(amps.ramping());
        assert_eq!(amps.rests_v(), vec![30.0, 25.0]);
    }
}
