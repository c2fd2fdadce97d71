//! The coupling of an amplifier to its axis's CiA 402 drive state machine: which states take
//! commands and drive the output, the output following each transition (the table in the
//! [parent module's docs](super)), the controlwords the master and the node ask for, faults,
//! the end of a stop ramp, and the statusword (`0x6041`).

use axis_control::drive_state::{Controlword, DriveState, StatusFlags, Transition};

use super::Amplifier;

impl Amplifier {
    /// Whether commands are taken: in Operation enabled.
    pub(super) fn accepting(&self) -> bool {
        self.drive.state() == DriveState::OperationEnabled
    }

    /// Whether the output is driven (Operation enabled, or a stop ramp running).
    pub(super) fn output_enabled(&self) -> bool {
        self.drive.output_enabled()
    }

    /// Whether the axis is in Fault reaction active or Fault.
    pub(super) fn faulted(&self) -> bool {
        matches!(
            self.drive.state(),
            DriveState::FaultReactionActive | DriveState::Fault
        )
    }

    /// The output after the drive state left `before` (see the module docs' table): entering
    /// Operation enabled holds the output for the first command; a stop ramp starting ramps
    /// to rest; leaving Operation enabled for a state without output puts it at rest at once;
    /// leaving Fault (15) clears the watchdog latch.
    pub(super) fn follow_state(&mut self, before: DriveState, was_enabled: bool) {
        let now = self.drive.state();
        if before == DriveState::Fault && now != before {
            self.watchdog_expired = false;
            self.last_command = None;
        }
        if now == DriveState::OperationEnabled && before != now {
            self.pending = None;
            self.last_command = None;
            self.clamped = false;
            self.target_v = self.output_v;
        } else if self.drive.must_ramp() && !matches!(before, DriveState::QuickStopActive) {
            self.ramp_to_rest();
        } else if was_enabled && !self.output_enabled() {
            self.pending = None;
            self.set_target(self.rest_v, f64::INFINITY);
        }
    }

    /// A controlword written to `0x6040` (kept, as read back): the transition it takes.
    pub(super) fn on_controlword(&mut self, cw: u16) -> Transition {
        self.controlword = cw;
        self.request(Controlword(cw))
    }

    /// A controlword of the node's own (a fault, NMT): the transition it takes, with
    /// the output following the new state. `0x6040` still reads the master's last word.
    pub(super) fn request(&mut self, cw: Controlword) -> Transition {
        let (before, was_enabled) = (self.drive.state(), self.output_enabled());
        let t = self.drive.on_controlword(cw);
        self.follow_state(before, was_enabled);
        t
    }

    /// A fault with CiA 301 emergency error code `code` (transition 13): the output ramps to
    /// rest if it was driven, else the reaction is over at once (14).
    pub(super) fn fault(&mut self, code: u16) {
        let (before, was_enabled) = (self.drive.state(), self.output_enabled());
        if self.drive.fault(code) == Transition::None {
            return;
        }
        self.follow_state(before, was_enabled);
        if !self.drive.must_ramp() {
            self.drive.fault_reaction_done();
        }
    }

    /// Ends a stop ramp whose output has reached the rest voltage: 12 (quick stop, options 1
    /// and 2) or 14 (fault reaction).
    pub(super) fn end_ramp(&mut self) {
        if !self.drive.must_ramp() || self.output_v != self.target_v {
            return;
        }
        match self.drive.state() {
            DriveState::QuickStopActive => self.drive.quick_stop_done(),
            _ => self.drive.fault_reaction_done(),
        };
    }

    /// The statusword (`0x6041`): the drive state with voltage enabled (the output is
    /// driven), remote (the controlword is processed, always), target reached (the output
    /// is at its target), internal limit active (the command in effect was clamped), and
    /// flexstage's bit 12 slew limit (taking commands, the output still ramping to one) and
    /// bit 14 watchdog expired ([`can_driver::protocol::Statusword`]). Bits 8 and 13 (sensor valid, over-range)
    /// are the sample's: a reading sets them ([`super::readings`]).
    pub(super) fn statusword(&self) -> u16 {
        let slewing = self.accepting() && self.output_v != self.target_v;
        let flags = StatusFlags {
            voltage_enabled: self.output_enabled(),
            remote: true,
            target_reached: self.output_v == self.target_v,
            internal_limit_active: self.clamped && self.accepting(),
            // Bits 12 and 14: Statusword::SLEW_LIMIT and WATCHDOG_EXPIRED.
            mode_specific: u8::from(slewing),
            manufacturer: u8::from(self.watchdog_expired),
            ..StatusFlags::default()
        };
        self.drive.statusword(flags).0
    }
}
