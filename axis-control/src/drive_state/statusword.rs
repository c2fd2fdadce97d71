//! The statusword (0x6041): the state bits and the others, composed by the node and read back
//! by a master (bit layout and the state coding table in the [module docs](super)).

use super::state::DriveState;

/// The statusword, object 0x6041 (0x6041 + 0x800·i for axis i of a multi-axis node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Statusword(pub u16);

/// The statusword bits that are not the state: what the node knows of its power stage, its
/// limits and its mode of operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusFlags {
    /// Bit 4, voltage enabled: the high voltage is applied to the power stage.
    pub voltage_enabled: bool,
    /// Bit 7, warning: a condition that is not a fault (e.g. a temperature near its limit).
    pub warning: bool,
    /// Bit 9, remote: the controlword is processed (false while the node runs locally).
    pub remote: bool,
    /// Bit 10, target reached (its meaning depends on the mode of operation).
    pub target_reached: bool,
    /// Bit 11, internal limit active: an internal limit (voltage, stroke) is in force.
    pub internal_limit_active: bool,
    /// Bits 12–13, operation mode specific, as a number 0–3 (higher bits are ignored).
    pub mode_specific: u8,
    /// Bits 14–15, manufacturer specific, as a number 0–3 (higher bits are shifted out).
    pub manufacturer: u8,
}

impl Statusword {
    /// Bit 0, ready to switch on.
    pub const READY_TO_SWITCH_ON: u16 = 0x0001;
    /// Bit 1, switched on.
    pub const SWITCHED_ON: u16 = 1 << 1;
    /// Bit 2, operation enabled.
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    /// Bit 3, fault.
    pub const FAULT: u16 = 1 << 3;
    /// Bit 4, voltage enabled.
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Bit 5, quick stop, active low: 0 while a quick stop is active.
    pub const QUICK_STOP: u16 = 1 << 5;
    /// Bit 6, switch on disabled.
    pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
    /// Bit 7, warning.
    pub const WARNING: u16 = 1 << 7;
    /// Bit 9, remote.
    pub const REMOTE: u16 = 1 << 9;
    /// Bit 10, target reached.
    pub const TARGET_REACHED: u16 = 1 << 10;
    /// Bit 11, internal limit active.
    pub const INTERNAL_LIMIT_ACTIVE: u16 = 1 << 11;
    /// Bits 12–13, operation mode specific.
    pub const MODE_SPECIFIC: u16 = 0x3000;
    /// Bits 14–15, manufacturer specific (bit 8 is manufacturer specific too: flexstage's node
    /// sets it in a TPDO whose position sample is valid, `can_driver::protocol::Statusword`).
    pub const MANUFACTURER: u16 = 0xC000;

    /// The (mask, value) by which `state` is read from a statusword: `word & mask == value`
    /// (the standard's state coding table; mask 0x4F where bit 5 is free, 0x6F where it counts).
    pub const fn pattern(state: DriveState) -> (u16, u16) {
        match state {
            DriveState::NotReadyToSwitchOn => (0x4F, 0x00),
            DriveState::SwitchOnDisabled => (0x4F, 0x40),
            DriveState::ReadyToSwitchOn => (0x6F, 0x21),
            DriveState::SwitchedOn => (0x6F, 0x23),
            DriveState::OperationEnabled => (0x6F, 0x27),
            DriveState::QuickStopActive => (0x6F, 0x07),
            DriveState::FaultReactionActive => (0x4F, 0x0F),
            DriveState::Fault => (0x4F, 0x08),
        }
    }

    /// The state the word shows, or `None` when its bits 0–3, 5, 6 match no state's pattern
    /// (the patterns are disjoint, so at most one matches).
    pub fn state(self) -> Option<DriveState> {
        DriveState::ALL.into_iter().find(|&s| {
            let (mask, value) = Self::pattern(s);
            self.0 & mask == value
        })
    }

    /// The word a node in `state` sends: the state's pattern, bit 5 (quick stop, active low)
    /// set in every state but Quick stop active, and the `flags`.
    pub fn compose(state: DriveState, flags: StatusFlags) -> Self {
        let bit = |on: bool, mask: u16| if on { mask } else { 0 };
        let quick_stop = bit(state != DriveState::QuickStopActive, Self::QUICK_STOP);
        Self(
            Self::pattern(state).1
                | quick_stop
                | bit(flags.voltage_enabled, Self::VOLTAGE_ENABLED)
                | bit(flags.warning, Self::WARNING)
                | bit(flags.remote, Self::REMOTE)
                | bit(flags.target_reached, Self::TARGET_REACHED)
                | bit(flags.internal_limit_active, Self::INTERNAL_LIMIT_ACTIVE)
                | ((u16::from(flags.mode_specific) << 12) & Self::MODE_SPECIFIC)
                | (u16::from(flags.manufacturer) << 14),
        )
    }

    /// The word's 16 bits.
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Bit 3, fault.
    pub const fn fault(self) -> bool {
        self.0 & Self::FAULT != 0
    }

    /// Bit 4, voltage enabled.
    pub const fn voltage_enabled(self) -> bool {
        self.0 & Self::VOLTAGE_ENABLED != 0
    }

    /// Whether a quick stop is active: bit 5 is active low, so true when bit 5 is 0.
    pub const fn quick_stop_active(self) -> bool {
        self.0 & Self::QUICK_STOP == 0
    }

    /// Bit 7, warning.
    pub const fn warning(self) -> bool {
        self.0 & Self::WARNING != 0
    }

    /// Bit 9, remote.
    pub const fn remote(self) -> bool {
        self.0 & Self::REMOTE != 0
    }

    /// Bit 10, target reached.
    pub const fn target_reached(self) -> bool {
        self.0 & Self::TARGET_REACHED != 0
    }

    /// Bit 11, internal limit active.
    pub const fn internal_limit_active(self) -> bool {
        self.0 & Self::INTERNAL_LIMIT_ACTIVE != 0
    }

    /// Bits 12–13 as a number, 0–3.
    pub const fn mode_specific(self) -> u8 {
        ((self.0 & Self::MODE_SPECIFIC) >> 12) as u8
    }

    /// Bits 14–15 as a number, 0–3.
    pub const fn manufacturer(self) -> u8 {
        ((self.0 & Self::MANUFACTURER) >> 14) as u8
    }
}
