//! One axis's power drive state machine: events in, the [`Transition`] taken out, and what the
//! node may do in the state it is in (the transitions and the choices made where the standard
//! leaves room are in the [module docs](super)).

use super::controlword::{Controlword, DriveCommand};
use super::quick_stop::QuickStopOption;
use super::state::{DriveState, Step, Transition};
use super::statusword::{StatusFlags, Statusword};

/// The CiA 402 power drive state machine of one axis, without I/O and without a clock: the node
/// feeds it the controlword and its own events (boot done, fault, ramp done) and asks it what it
/// may do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DriveStateMachine {
    state: DriveState,
    quick_stop_option: QuickStopOption,
    /// A stop ramp is running (in Quick stop active or Fault reaction active).
    ramping: bool,
    /// Bit 7 of the last controlword, for the fault reset's rising edge.
    fault_reset_bit: bool,
    /// The error code of the fault that caused the last fault reaction (0x603F), 0 for none.
    error_code: u16,
}

impl Default for DriveStateMachine {
    fn default() -> Self {
        Self::new()
    }
}

impl DriveStateMachine {
    /// The state machine at power-up (transition 0): Not ready to switch on, quick stop option
    /// 2, no fault, fault reset bit last seen 0.
    pub const fn new() -> Self {
        Self::with_quick_stop_option(QuickStopOption::QuickStopThenDisable)
    }

    /// As [`DriveStateMachine::new`], with quick stop option `option`.
    pub const fn with_quick_stop_option(option: QuickStopOption) -> Self {
        Self {
            state: DriveState::NotReadyToSwitchOn,
            quick_stop_option: option,
            ramping: false,
            fault_reset_bit: false,
            error_code: 0,
        }
    }

    /// The current state.
    pub const fn state(&self) -> DriveState {
        self.state
    }

    /// The quick stop option code in force (0x605A).
    pub const fn quick_stop_option(&self) -> QuickStopOption {
        self.quick_stop_option
    }

    /// Sets the quick stop option code (a write of 0x605A). It takes effect at once, also in
    /// Quick stop active: it decides what [`DriveStateMachine::quick_stop_done`] does while the
    /// ramp runs, and whether Enable operation (16) is taken. A stop already finished stays
    /// finished: with a new option 1 or 2 the state is left by Disable voltage (12).
    pub fn set_quick_stop_option(&mut self, option: QuickStopOption) {
        self.quick_stop_option = option;
    }

    /// The error code (0x603F) of the fault that caused the last fault reaction; 0 when there
    /// was none or after a fault reset.
    pub const fn error_code(&self) -> u16 {
        self.error_code
    }

    /// The node has initialised: transition 1, Not ready to switch on → Switch on disabled.
    /// In any other state, no transition.
    pub fn boot_done(&mut self) -> Transition {
        match self.state {
            DriveState::NotReadyToSwitchOn => self.take(1, DriveState::SwitchOnDisabled),
            _ => Transition::None,
        }
    }

    /// A controlword arrived: applies transitions 2–12, 15 and 16 as the command it codes in
    /// the current state allows ([`Controlword::command`]); any other command leaves the state
    /// as it is and returns [`Transition::None`]. Fault reset acts only when bit 7 was 0 in the
    /// previous controlword.
    pub fn on_controlword(&mut self, cw: Controlword) -> Transition {
        let rising = cw.fault_reset() && !self.fault_reset_bit;
        self.fault_reset_bit = cw.fault_reset();
        let stays = self.quick_stop_option.stays_in_quick_stop();
        match (self.state, cw.command(self.state)) {
            (DriveState::SwitchOnDisabled, DriveCommand::Shutdown) => {
                self.take(2, DriveState::ReadyToSwitchOn)
            }
            (DriveState::ReadyToSwitchOn, DriveCommand::SwitchOn) => {
                self.take(3, DriveState::SwitchedOn)
            }
            (DriveState::ReadyToSwitchOn, DriveCommand::SwitchOnAndEnable) => {
                let first = self.go(3, DriveState::SwitchedOn);
                Transition::Chained(first, self.go(4, DriveState::OperationEnabled))
            }
            (
                DriveState::ReadyToSwitchOn,
                DriveCommand::DisableVoltage | DriveCommand::QuickStop,
            ) => self.take(7, DriveState::SwitchOnDisabled),
            (DriveState::SwitchedOn, DriveCommand::EnableOperation) => {
                self.take(4, DriveState::OperationEnabled)
            }
            (DriveState::SwitchedOn, DriveCommand::Shutdown) => {
                self.take(6, DriveState::ReadyToSwitchOn)
            }
            (DriveState::SwitchedOn, DriveCommand::DisableVoltage | DriveCommand::QuickStop) => {
                self.take(10, DriveState::SwitchOnDisabled)
            }
            (DriveState::OperationEnabled, DriveCommand::DisableOperation) => {
                self.take(5, DriveState::SwitchedOn)
            }
            (DriveState::OperationEnabled, DriveCommand::Shutdown) => {
                self.take(8, DriveState::ReadyToSwitchOn)
            }
            (DriveState::OperationEnabled, DriveCommand::DisableVoltage) => {
                self.take(9, DriveState::SwitchOnDisabled)
            }
            (DriveState::OperationEnabled, DriveCommand::QuickStop) => self.start_quick_stop(),
            (DriveState::QuickStopActive, DriveCommand::EnableOperation) if stays => {
                self.take(16, DriveState::OperationEnabled)
            }
            (DriveState::QuickStopActive, DriveCommand::DisableVoltage) => {
                self.take(12, DriveState::SwitchOnDisabled)
            }
            (DriveState::Fault, DriveCommand::FaultReset) if rising => {
                self.error_code = 0;
                self.take(15, DriveState::SwitchOnDisabled)
            }
            _ => Transition::None,
        }
    }

    /// A fault: transition 13 to Fault reaction active from any state but Fault reaction active
    /// and Fault (where a further fault changes nothing, and the first `code` is kept). The
    /// reaction ramps the output to rest if it was enabled ([`DriveStateMachine::must_ramp`]);
    /// `code` is the error code (0x603F, the CiA 301 emergency error code).
    pub fn fault(&mut self, code: u16) -> Transition {
        match self.state {
            DriveState::FaultReactionActive | DriveState::Fault => Transition::None,
            _ => {
                let was_enabled = self.output_enabled();
                self.error_code = code;
                let t = self.take(13, DriveState::FaultReactionActive);
                self.ramping = was_enabled;
                t
            }
        }
    }

    /// The fault reaction is over (the ramp, if any, has finished): transition 14, Fault
    /// reaction active → Fault. In any other state, no transition.
    pub fn fault_reaction_done(&mut self) -> Transition {
        match self.state {
            DriveState::FaultReactionActive => self.take(14, DriveState::Fault),
            _ => Transition::None,
        }
    }

    /// The quick stop ramp has finished. With options 1 and 2, transition 12 to Switch on
    /// disabled; with options 5 and 6 the state stays Quick stop active, the ramp ends and the
    /// output goes off ([`Transition::None`]). Outside a running quick stop ramp, no transition.
    pub fn quick_stop_done(&mut self) -> Transition {
        if self.state != DriveState::QuickStopActive || !self.ramping {
            Transition::None
        } else if self.quick_stop_option.stays_in_quick_stop() {
            self.ramping = false;
            Transition::None
        } else {
            self.take(12, DriveState::SwitchOnDisabled)
        }
    }

    /// Whether the node may drive the axis's output: in Operation enabled, and in Quick stop
    /// active and Fault reaction active while their ramp to rest runs. Off in every other state
    /// (and in Quick stop active once a stay-in-quick-stop option has stopped).
    pub const fn output_enabled(&self) -> bool {
        match self.state {
            DriveState::OperationEnabled => true,
            DriveState::QuickStopActive | DriveState::FaultReactionActive => self.ramping,
            _ => false,
        }
    }

    /// Whether the node must ramp the output to rest now instead of following the commands:
    /// while the ramp of Quick stop active (on [`QuickStopOption::ramp`]) or of Fault reaction
    /// active (on the quick stop ramp) runs. The node calls
    /// [`DriveStateMachine::quick_stop_done`] or [`DriveStateMachine::fault_reaction_done`]
    /// when it has finished.
    pub const fn must_ramp(&self) -> bool {
        match self.state {
            DriveState::QuickStopActive | DriveState::FaultReactionActive => self.ramping,
            _ => false,
        }
    }

    /// The statusword for the current state with the node's `flags`
    /// ([`Statusword::compose`]).
    pub fn statusword(&self, flags: StatusFlags) -> Statusword {
        Statusword::compose(self.state, flags)
    }

    /// Quick stop from Operation enabled: transition 11 with a ramp, or 11 then 12 at once for
    /// option 0, which has none.
    fn start_quick_stop(&mut self) -> Transition {
        let first = self.go(11, DriveState::QuickStopActive);
        if self.quick_stop_option.ramp().is_some() {
            self.ramping = true;
            Transition::Taken(first)
        } else {
            Transition::Chained(first, self.go(12, DriveState::SwitchOnDisabled))
        }
    }

    /// Transition `number` to `to`, as one [`Transition`].
    fn take(&mut self, number: u8, to: DriveState) -> Transition {
        Transition::Taken(self.go(number, to))
    }

    /// Transition `number` to `to`: the state changes and any ramp stops.
    fn go(&mut self, number: u8, to: DriveState) -> Step {
        let step = Step::new(number, self.state, to);
        self.state = to;
        self.ramping = false;
        step
    }
}
