//! The controlword (0x6040) and the decode of its command bits into a [`DriveCommand`]
//! (CiA 402-2 Table 27, command coding; bit layout in the [module docs](super)).

use super::state::DriveState;

/// The controlword, object 0x6040 (0x6040 + 0x800·i for axis i of a multi-axis node), as
/// received: all 65 536 values are valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Controlword(pub u16);

impl Controlword {
    /// Bit 0, switch on.
    pub const SWITCH_ON: u16 = 0x0001;
    /// Bit 1, enable voltage.
    pub const ENABLE_VOLTAGE: u16 = 1 << 1;
    /// Bit 2, quick stop, active low: 0 requests a quick stop.
    pub const QUICK_STOP: u16 = 1 << 2;
    /// Bit 3, enable operation.
    pub const ENABLE_OPERATION: u16 = 1 << 3;
    /// Bits 4–6 and 9, operation mode specific.
    pub const MODE_SPECIFIC: u16 = 0x0270;
    /// Bit 7, fault reset; a command on its rising edge only.
    pub const FAULT_RESET: u16 = 1 << 7;
    /// Bit 8, halt.
    pub const HALT: u16 = 1 << 8;
    /// Bit 10, reserved.
    pub const RESERVED: u16 = 1 << 10;
    /// Bits 11–15, manufacturer specific.
    pub const MANUFACTURER: u16 = 0xF800;

    /// The word's 16 bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Bit 0, switch on.
    pub const fn switch_on(self) -> bool {
        self.0 & Self::SWITCH_ON != 0
    }

    /// Bit 1, enable voltage.
    pub const fn enable_voltage(self) -> bool {
        self.0 & Self::ENABLE_VOLTAGE != 0
    }

    /// Whether a quick stop is requested: bit 2 is active low, so true when bit 2 is 0.
    pub const fn quick_stop_requested(self) -> bool {
        self.0 & Self::QUICK_STOP == 0
    }

    /// Bit 3, enable operation.
    pub const fn enable_operation(self) -> bool {
        self.0 & Self::ENABLE_OPERATION != 0
    }

    /// Bit 7, fault reset, as a level (the edge is the state machine's business).
    pub const fn fault_reset(self) -> bool {
        self.0 & Self::FAULT_RESET != 0
    }

    /// Bit 8, halt.
    pub const fn halt(self) -> bool {
        self.0 & Self::HALT != 0
    }

    /// Bits 4–6 and 9 in place (the word masked with [`Controlword::MODE_SPECIFIC`]).
    pub const fn mode_specific(self) -> u16 {
        self.0 & Self::MODE_SPECIFIC
    }

    /// Bits 11–15 as a number, 0–31.
    pub const fn manufacturer(self) -> u16 {
        (self.0 & Self::MANUFACTURER) >> 11
    }

    /// The command the word codes, read in `state` (CiA 402-2 Table 27, command coding; bits
    /// 7, 3, 2, 1, 0, x = either value):
    ///
    /// | command | 7 | 3 | 2 | 1 | 0 |
    /// |---|---|---|---|---|---|
    /// | Shutdown | 0 | x | 1 | 1 | 0 |
    /// | Switch on | 0 | 0 | 1 | 1 | 1 |
    /// | Switch on + enable operation | 0 | 1 | 1 | 1 | 1 |
    /// | Disable voltage | 0 | x | x | 0 | x |
    /// | Quick stop | 0 | x | 0 | 1 | x |
    /// | Disable operation | 0 | 0 | 1 | 1 | 1 |
    /// | Enable operation | 0 | 1 | 1 | 1 | 1 |
    /// | Fault reset | 0 → 1 | x | x | x | x |
    ///
    /// Every word codes exactly one row, except that Switch on and Disable operation share
    /// 0111, and Switch on + enable operation and Enable operation share 1111; the state picks
    /// the one that names what the word asks there: 0111 is Disable operation in Operation
    /// enabled and Quick stop active, Switch on elsewhere; 1111 is Enable operation in Switched
    /// on, Operation enabled and Quick stop active, Switch on + enable operation elsewhere.
    ///
    /// [`DriveCommand::FaultReset`] is returned whenever bit 7 is set (the table's other rows
    /// all need bit 7 = 0); [`crate::DriveStateMachine`] acts on it only on the bit's rising
    /// edge.
    pub const fn command(self, state: DriveState) -> DriveCommand {
        let operating = matches!(
            state,
            DriveState::OperationEnabled | DriveState::QuickStopActive
        );
        if self.fault_reset() {
            DriveCommand::FaultReset
        } else if !self.enable_voltage() {
            DriveCommand::DisableVoltage
        } else if self.quick_stop_requested() {
            DriveCommand::QuickStop
        } else if !self.switch_on() {
            DriveCommand::Shutdown
        } else if !self.enable_operation() {
            if operating {
                DriveCommand::DisableOperation
            } else {
                DriveCommand::SwitchOn
            }
        } else if operating || matches!(state, DriveState::SwitchedOn) {
            DriveCommand::EnableOperation
        } else {
            DriveCommand::SwitchOnAndEnable
        }
    }
}

/// A device control command coded in the controlword (CiA 402-2 Table 27), with the
/// transitions of the state diagram it can cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DriveCommand {
    /// Shutdown, `0x110`: transitions 2, 6, 8.
    Shutdown,
    /// Switch on, `00111`: transition 3.
    SwitchOn,
    /// Switch on + enable operation, `01111`: transition 3, then 4 at once.
    SwitchOnAndEnable,
    /// Disable voltage, `0xx0x`: transitions 7, 9, 10, 12.
    DisableVoltage,
    /// Quick stop, `0x01x`: transitions 7, 10, 11.
    QuickStop,
    /// Disable operation, `00111`: transition 5.
    DisableOperation,
    /// Enable operation, `01111`: transitions 4, 16.
    EnableOperation,
    /// Fault reset, bit 7 rising: transition 15.
    FaultReset,
}

impl DriveCommand {
    /// The controlword a master writes for this command: Table 27's bits with every "x" 0
    /// (Shutdown `0x0006`, Switch on and Disable operation `0x0007`, Switch on + enable
    /// operation and Enable operation `0x000F`, Disable voltage `0x0000`, Quick stop
    /// `0x0002`, Fault reset `0x0080`). A fault reset acts on the rising edge of bit 7: the
    /// word before it must have bit 7 clear.
    pub const fn word(self) -> Controlword {
        Controlword(match self {
            DriveCommand::Shutdown => 0x0006,
            DriveCommand::SwitchOn | DriveCommand::DisableOperation => 0x0007,
            DriveCommand::SwitchOnAndEnable | DriveCommand::EnableOperation => 0x000F,
            DriveCommand::DisableVoltage => 0x0000,
            DriveCommand::QuickStop => 0x0002,
            DriveCommand::FaultReset => 0x0080,
        })
    }
}
