//! The eight states of the power drive system state machine and the numbered transitions
//! between them (CiA 402-2 / IEC 61800-7-201, the PDS FSA state diagram; the numbers are the
//! diagram's, listed in the [module docs](super)).

use core::fmt;

/// A state of the power drive system finite state automaton (PDS FSA) of CiA 402-2.
///
/// The statusword bits by which each state is read are in [`crate::Statusword::pattern`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriveState {
    /// Not ready to switch on: the node is initialising; the output is off and no command is
    /// served. Entered by transition 0 at power-up, left by transition 1.
    NotReadyToSwitchOn,
    /// Switch on disabled: initialised, the output is off; waits for Shutdown (transition 2).
    SwitchOnDisabled,
    /// Ready to switch on: the output is off; waits for Switch On (transition 3).
    ReadyToSwitchOn,
    /// Switched on: the power stage may be energised but the drive function is disabled, so the
    /// output is off.
    SwitchedOn,
    /// Operation enabled: the drive function runs and the output follows the commands.
    OperationEnabled,
    /// Quick stop active: the quick stop function runs (the output ramps to rest) as the quick
    /// stop option code (0x605A) says.
    QuickStopActive,
    /// Fault reaction active: a fault was signalled and the fault reaction runs (the output
    /// ramps to rest if it was enabled).
    FaultReactionActive,
    /// Fault: the fault reaction is over; the output is off until a fault reset (transition 15).
    Fault,
}

impl DriveState {
    /// The eight states, in the order of the standard's state coding table.
    pub const ALL: [DriveState; 8] = [
        DriveState::NotReadyToSwitchOn,
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];

    /// The state's name as the standard writes it (e.g. "Operation enabled").
    pub const fn name(self) -> &'static str {
        match self {
            DriveState::NotReadyToSwitchOn => "Not ready to switch on",
            DriveState::SwitchOnDisabled => "Switch on disabled",
            DriveState::ReadyToSwitchOn => "Ready to switch on",
            DriveState::SwitchedOn => "Switched on",
            DriveState::OperationEnabled => "Operation enabled",
            DriveState::QuickStopActive => "Quick stop active",
            DriveState::FaultReactionActive => "Fault reaction active",
            DriveState::Fault => "Fault",
        }
    }
}

impl fmt::Display for DriveState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One numbered transition of the state diagram, as taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The transition's number in the state diagram, 0–16.
    pub number: u8,
    /// The state it left.
    pub from: DriveState,
    /// The state it entered.
    pub to: DriveState,
}

impl Step {
    /// Transition `number` from `from` to `to`.
    pub const fn new(number: u8, from: DriveState, to: DriveState) -> Self {
        Self { number, from, to }
    }
}

/// What an event did to the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// No transition: the event has none from the current state, which is kept (the standard:
    /// a command not allowed in a state is not executed).
    None,
    /// One transition.
    Taken(Step),
    /// Two transitions in a row: 3 then 4 (Switch on + enable operation from Ready to switch
    /// on), or 11 then 12 (quick stop with option code 0, which has no ramp).
    Chained(Step, Step),
}

impl Transition {
    /// The state the event ended in, or `None` when no transition was taken.
    pub const fn to(&self) -> Option<DriveState> {
        match self {
            Transition::None => None,
            Transition::Taken(step) | Transition::Chained(_, step) => Some(step.to),
        }
    }
}

impl fmt::Display for Transition {
    /// `no transition`, `transition 4 (Switched on → Operation enabled)`, or
    /// `transitions 3, 4 (Ready to switch on → Switched on → Operation enabled)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Transition::None => f.write_str("no transition"),
            Transition::Taken(s) => write!(f, "transition {} ({} → {})", s.number, s.from, s.to),
            Transition::Chained(a, b) => write!(
                f,
                "transitions {}, {} ({} → {} → {})",
                a.number, b.number, a.from, a.to, b.to
            ),
        }
    }
}
