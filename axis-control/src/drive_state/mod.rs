//! The CiA 402 power drive state machine of one axis (CiA 402-2 / IEC 61800-7-201, the power
//! drive system finite state automaton, PDS FSA), as values: no I/O, no clock.
//!
//! A flexstage node runs one CiA 402 drive per piezo axis (1 to 6 per node; the objects of
//! axis i, 0-based, are at index + 0x800·i). The node feeds each axis's [`DriveStateMachine`]
//! the controlword (0x6040) and its own events, drives the output as
//! [`DriveStateMachine::output_enabled`] and [`DriveStateMachine::must_ramp`] say, and sends
//! [`DriveStateMachine::statusword`] (0x6041).
//!
//! # Controlword, 0x6040 (UNSIGNED16)
//!
//! | bit | name | |
//! |---|---|---|
//! | 0 | switch on | |
//! | 1 | enable voltage | |
//! | 2 | quick stop | active low: 0 requests a quick stop |
//! | 3 | enable operation | |
//! | 4–6 | operation mode specific | |
//! | 7 | fault reset | a command on its rising edge 0 → 1 |
//! | 8 | halt | |
//! | 9 | operation mode specific | |
//! | 10 | reserved | |
//! | 11–15 | manufacturer specific | |
//!
//! Bits 7 and 3–0 code the command, CiA 402-2 Table 27 (command coding); x = either value. The
//! decode is [`Controlword::command`].
//!
//! | command | 7 | 3 | 2 | 1 | 0 | transitions |
//! |---|---|---|---|---|---|---|
//! | Shutdown | 0 | x | 1 | 1 | 0 | 2, 6, 8 |
//! | Switch on | 0 | 0 | 1 | 1 | 1 | 3 |
//! | Switch on + enable operation | 0 | 1 | 1 | 1 | 1 | 3 + 4 |
//! | Disable voltage | 0 | x | x | 0 | x | 7, 9, 10, 12 |
//! | Quick stop | 0 | x | 0 | 1 | x | 7, 10, 11 |
//! | Disable operation | 0 | 0 | 1 | 1 | 1 | 5 |
//! | Enable operation | 0 | 1 | 1 | 1 | 1 | 4, 16 |
//! | Fault reset | 0 → 1 | x | x | x | x | 15 |
//!
//! # Statusword, 0x6041 (UNSIGNED16)
//!
//! | bit | name | |
//! |---|---|---|
//! | 0 | ready to switch on | state |
//! | 1 | switched on | state |
//! | 2 | operation enabled | state |
//! | 3 | fault | state |
//! | 4 | voltage enabled | [`StatusFlags`] |
//! | 5 | quick stop | state; active low: 0 in Quick stop active |
//! | 6 | switch on disabled | state |
//! | 7 | warning | [`StatusFlags`] |
//! | 8 | manufacturer specific | 0 |
//! | 9 | remote | [`StatusFlags`] |
//! | 10 | target reached | [`StatusFlags`] |
//! | 11 | internal limit active | [`StatusFlags`] |
//! | 12–13 | operation mode specific | [`StatusFlags`] |
//! | 14–15 | manufacturer specific | [`StatusFlags`] |
//!
//! The state coding (the standard's statusword state table; bits 6–0, x = either value), read
//! by [`Statusword::state`] as `word & mask == value`:
//!
//! | state | 6 5 4 3 2 1 0 | mask | value |
//! |---|---|---|---|
//! | Not ready to switch on | 0 x x 0 0 0 0 | 0x4F | 0x00 |
//! | Switch on disabled | 1 x x 0 0 0 0 | 0x4F | 0x40 |
//! | Ready to switch on | 0 1 x 0 0 0 1 | 0x6F | 0x21 |
//! | Switched on | 0 1 x 0 0 1 1 | 0x6F | 0x23 |
//! | Operation enabled | 0 1 x 0 1 1 1 | 0x6F | 0x27 |
//! | Quick stop active | 0 0 x 0 1 1 1 | 0x6F | 0x07 |
//! | Fault reaction active | 0 x x 1 1 1 1 | 0x4F | 0x0F |
//! | Fault | 0 x x 1 0 0 0 | 0x4F | 0x08 |
//!
//! A node sets bit 5 in every state but Quick stop active ([`Statusword::compose`]).
//!
//! # Transitions (the state diagram's numbers)
//!
//! | # | from | to | event | here |
//! |---|---|---|---|---|
//! | 0 | (power-up) | Not ready to switch on | reset | [`DriveStateMachine::new`] |
//! | 1 | Not ready to switch on | Switch on disabled | initialised | [`DriveStateMachine::boot_done`] |
//! | 2 | Switch on disabled | Ready to switch on | Shutdown | controlword |
//! | 3 | Ready to switch on | Switched on | Switch on (or + enable: then 4) | controlword |
//! | 4 | Switched on | Operation enabled | Enable operation | controlword |
//! | 5 | Operation enabled | Switched on | Disable operation | controlword |
//! | 6 | Switched on | Ready to switch on | Shutdown | controlword |
//! | 7 | Ready to switch on | Switch on disabled | Quick stop or Disable voltage | controlword |
//! | 8 | Operation enabled | Ready to switch on | Shutdown | controlword |
//! | 9 | Operation enabled | Switch on disabled | Disable voltage | controlword |
//! | 10 | Switched on | Switch on disabled | Quick stop or Disable voltage | controlword |
//! | 11 | Operation enabled | Quick stop active | Quick stop | controlword |
//! | 12 | Quick stop active | Switch on disabled | ramp done (options 1, 2; at once for 0), or Disable voltage | [`DriveStateMachine::quick_stop_done`], controlword |
//! | 13 | any but the two fault states | Fault reaction active | fault | [`DriveStateMachine::fault`] |
//! | 14 | Fault reaction active | Fault | reaction done | [`DriveStateMachine::fault_reaction_done`] |
//! | 15 | Fault | Switch on disabled | Fault reset (bit 7 rising) | controlword |
//! | 16 | Quick stop active | Operation enabled | Enable operation (options 5, 6) | controlword |
//!
//! Every other command in every state is no transition ([`Transition::None`]); nothing here
//! panics.
//!
//! # Quick stop option code, 0x605A (INTEGER16)
//!
//! | code | quick stop | then | [`QuickStopOption`] |
//! |---|---|---|---|
//! | 0 | disable the drive function (no ramp) | Switch on disabled | `DisableDrive` |
//! | 1 | slow down ramp | Switch on disabled | `SlowDownThenDisable` |
//! | 2 (default) | quick stop ramp | Switch on disabled | `QuickStopThenDisable` |
//! | 5 | slow down ramp | stay in Quick stop active | `SlowDownAndStay` |
//! | 6 | quick stop ramp | stay in Quick stop active | `QuickStopAndStay` |
//!
//! 3, 4, 7, 8 (stops on the current or voltage limit), the reserved and the manufacturer codes
//! are refused ([`QuickStopOptionError`]).
//!
//! # Choices where the standard leaves room
//!
//! - The output is enabled in Operation enabled, and in Quick stop active and Fault reaction
//!   active only while their ramp to rest runs; Switched on keeps the output off (the drive
//!   function is disabled there). Once a stay option (5, 6) has stopped, Quick stop active
//!   holds the output off until Enable operation (16) or Disable voltage (12).
//! - Fault reaction active ramps (on the quick stop ramp, the fault reaction option 0x605E's
//!   default 2) only if the output was enabled when the fault came; otherwise there is nothing
//!   to ramp and the node may call [`DriveStateMachine::fault_reaction_done`] at once.
//! - Disable voltage leaves Quick stop active by 12 with every option (the power goes off at
//!   once, ramp or not); Enable operation (16) is taken with options 5 and 6, also while the
//!   ramp runs.
//! - A fault reset (15) is taken on the rising edge alone; if the cause of the fault persists
//!   the node signals it again ([`DriveStateMachine::fault`], transition 13). Bit 7 held at 1
//!   is no command (the table's other commands all need bit 7 = 0).

mod controlword;
mod machine;
mod quick_stop;
mod state;
mod statusword;

pub use controlword::{Controlword, DriveCommand};
pub use machine::DriveStateMachine;
pub use quick_stop::{
    QuickStopOption, QuickStopOptionError, SUPPORTED_QUICK_STOP_OPTIONS, StopRamp,
};
pub use state::{DriveState, Step, Transition};
pub use statusword::{StatusFlags, Statusword};
