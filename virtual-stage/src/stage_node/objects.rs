//! The node's object dictionary as its SDO server sees it: [`NodeObjects`], the
//! [`ObjectAccess`] under the sampled objects (`pdos.rs`'s `SampleObjects`: position actual
//! value `0x6064`, reading and applied sequences `0x2003`/`0x2004` as of the last SYNC) that
//! `StageNode` hands its [`can_driver::sdo::SdoServer`] for one request.
//! The configuration parameters (CiA 301 objects `0x1016:01`, `0x1017` and the manufacturer
//! objects, table in `can_driver::protocol::Parameter`'s module) are held in effect by the
//! timers and the amplifiers; every other object (identity, names, PDO parameters, CiA 402
//! objects) by the [`ObjectStore`] of the node's dictionary, with CiA 301's write rules.
//!
//! | Object | Read (upload) | Write (download) |
//! |--------|---------------|------------------|
//! | `0x5000:00` loop rate, `0x5001:00` command watchdog, `0x1017:00` heartbeat period, `0x1016:01` controller heartbeat timeout | the value in effect ([`Timers::in_effect`]); `0x1016:01` reads 0 (not watched) until set | [`Timers::apply`] |
//! | `0x2002 + 0x800·a`, subs 1–5: voltage min / max, slew limit, safe-stop ramp, rest voltage of axis *a* | the value in effect ([`Amplifiers::in_effect`]); the slew limit reads 0 (off) until set | [`Amplifiers::apply`] |
//! | `0x6040 + 0x800·a` controlword of axis *a* | the last word written (0 after boot) | the axis's CiA 402 state machine ([`Amplifiers::controlword`]); see below |
//! | `0x6041 + 0x800·a` statusword | the axis's drive state and flags ([`Amplifiers::words`]) | read-only (`0x06010002`) |
//! | `0x6060 + 0x800·a` modes of operation | the store | `0` (none) or `-1` (the cyclic voltage mode) into the store; any other mode `0x06090030` (CSP, 8, is defined but not run yet) |
//! | `0x6061 + 0x800·a` modes of operation display | `-1`: the cyclic voltage mode is the one the node runs, also while `0x6060` is 0 | read-only |
//! | `0x1001` error register, `0x1003` pre-defined error field | the store, which the node sets with each EMCY it sends (the register it carries; its error code, and axis in bits 16–23, newest at sub 1) | `0x1001` read-only; `0x1003:00` 0 clears the field |
//! | `0x1029:01` error behaviour | the store | 0, 1 or 2 into the store (read at each communication error); above 2 `0x06090031` |
//! | `0x1019:00` synchronous counter overflow value | the store | 0 or 2–240 into the store (the SYNC length the node then takes: 0 or 1 byte); 1 (reserved) `0x06090030`; another value than the one held while the communication cycle period `0x1006` is not 0, `0x08000022` (CiA 301 §7.5.2.22); above 240 `0x06090031` |
//! | any other | the store | the store ([`ObjectStore`]'s rules and abort codes) |
//!
//! After every parameter written the store takes the values in effect
//! ([`sync_store`]), as it does when the node is built, so the dictionary shows what the node
//! runs with.
//!
//! # What a parameter write is refused with (CiA 301 §7.2.4.3, Table 22)
//!
//! In this order; the first that applies answers.
//!
//! | Case | Abort code |
//! |------|------------|
//! | an axis the node does not have (its objects are not in the dictionary) | `0x06020000` |
//! | more / fewer bytes than the object (4; `0x1017`: 2) | `0x06070012` / `0x06070013` |
//! | raw value above / below the parameter's range (`Parameter`'s table) | `0x06090031` / `0x06090032` |
//! | `0x1016:01` naming another producer than the controller (node 127) in bits 16–23 | `0x06090030` |
//! | node stopped or booting | `0x08000022` |
//! | the amplifier refuses it ([`Refusal::Incompatible`]: a limit beyond the hardware range, minimum not below maximum, a range without the rest voltage, a rest voltage outside the range) | `0x06040043` |
//! | the amplifiers reject it ([`Refusal::Rejected`]; not reached, the first row answers first) | `0x06090030` |
//!
//! A write in pre-operational or operational is applied at once, as the old
//! CONFIG_WRITE was (the store's own rule, node parameters only when not operational, does
//! not apply to them here).
//!
//! # The controlword by SDO
//!
//! A controlword takes the transition CiA 402 gives it in the axis's state, or none (a
//! command the state does not allow is not executed, and the write still succeeds, as
//! CiA 402 drives answer; the statusword shows the state). Refused: a length other than 2
//! bytes (`0x06070012` / `0x06070013`), and a command that would enter Operation enabled
//! (Enable operation, Switch on + enable operation) while the node is not NMT operational
//! (`0x08000022`). A fault reset (15) of the last faulted axis clears the error register
//! and sends EMCY `0x0000` ([`NodeObjects::fault_reset`] tells the node); the NMT state
//! stays as it is.

use std::time::Duration;

use axis_control::drive_state::{Controlword, DriveCommand, DriveState};
use can_driver::Error;
use can_driver::dictionary::communication::{
    COMMUNICATION_CYCLE_PERIOD, ERROR_BEHAVIOUR, ERROR_BEHAVIOUR_STOPPED, SYNC_COUNTER_MAX,
    SYNC_COUNTER_OVERFLOW,
};
use can_driver::dictionary::drive::{
    CONTROLWORD, MODE_CYCLIC_VOLTAGE, MODES_DISPLAY, MODES_OF_OPERATION, STATUSWORD,
};
use can_driver::dictionary::store::ObjectStore;
use can_driver::dictionary::{AXIS_OFFSET, axis_index};
use can_driver::protocol::{NodeState, Parameter};
use can_driver::sdo::{AbortCode, ObjectAccess, ObjectAddress};

use super::amplifiers::{Amplifiers, Refusal};
use super::timers::Timers;

/// The node's objects for one SDO request: the store, and the timers and amplifiers that hold
/// the parameters in effect, at the request's time and NMT state.
pub(crate) struct NodeObjects<'a> {
    /// The dictionary's values.
    pub(crate) store: &'a mut ObjectStore,
    /// The node-wide parameters in effect.
    pub(crate) timers: &'a mut Timers,
    /// The per-axis parameters in effect.
    pub(crate) amps: &'a mut Amplifiers,
    /// The node's NMT state at the request.
    pub(crate) state: NodeState,
    /// Receive time of the request (a new heartbeat period starts then).
    pub(crate) now: Duration,
    /// Set when a controlword write took transition 15 (fault reset): the node then checks
    /// whether every fault is over.
    pub(crate) fault_reset: bool,
}

/// The CiA 402 objects of an axis the node serves itself, by their base index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DriveObject {
    Controlword,
    Statusword,
    Mode,
    ModeDisplay,
}

/// The axis and the drive object at `addr` (sub 0 of `0x6040/41/60/61 + 0x800·a`), if any.
fn drive_object(addr: ObjectAddress, axes: usize) -> Option<(usize, DriveObject)> {
    if addr.sub != 0 || addr.index < CONTROLWORD {
        return None;
    }
    let axis = usize::from((addr.index - CONTROLWORD) / AXIS_OFFSET);
    let object = match addr.index - axis_index(0, axis) {
        CONTROLWORD => DriveObject::Controlword,
        STATUSWORD => DriveObject::Statusword,
        MODES_OF_OPERATION => DriveObject::Mode,
        MODES_DISPLAY => DriveObject::ModeDisplay,
        _ => return None,
    };
    (axis < axes).then_some((axis, object))
}

impl NodeObjects<'_> {
    /// The parameter in effect held at `addr`, if any.
    fn in_effect(&self, addr: ObjectAddress) -> Option<Parameter> {
        self.timers
            .in_effect()
            .into_iter()
            .chain(self.amps.in_effect())
            .find(|p| p.address() == addr)
    }

    /// Decodes, checks and applies a parameter write (refusals in the module docs' order).
    fn write_parameter(
        &mut self,
        addr: ObjectAddress,
        decoded: Result<Parameter, Error>,
    ) -> Result<(), AbortCode> {
        // An axis the node does not have: its objects are not in the dictionary.
        self.store.size_of(addr)?;
        let p = decoded.map_err(|e| decode_abort(&e))?;
        if matches!(self.state, NodeState::Stopped | NodeState::Boot) {
            return Err(AbortCode::CANNOT_STORE_DEVICE_STATE);
        }
        match p.axis() {
            Some(axis) => self.amps.apply(axis, p).map_err(refusal_abort)?,
            None => self.timers.apply(p, self.now),
        }
        sync_store(self.store, self.timers, self.amps).map_err(|(_, code)| code)
    }

    /// A controlword for `axis` (the refusals are in the module docs).
    fn write_controlword(&mut self, axis: usize, data: &[u8]) -> Result<(), AbortCode> {
        let cw = match *data {
            [lo, hi] => u16::from_le_bytes([lo, hi]),
            [_, _, _, ..] => return Err(AbortCode::LENGTH_TOO_HIGH),
            _ => return Err(AbortCode::LENGTH_TOO_LOW),
        };
        let state = *self
            .amps
            .drive_states()
            .get(axis)
            .ok_or(AbortCode::NO_OBJECT)?;
        let enables = matches!(
            Controlword(cw).command(state),
            DriveCommand::EnableOperation | DriveCommand::SwitchOnAndEnable
        ) && state != DriveState::OperationEnabled;
        if enables && self.state != NodeState::Operational {
            return Err(AbortCode::CANNOT_STORE_DEVICE_STATE);
        }
        let transition = self
            .amps
            .controlword(axis, cw)
            .ok_or(AbortCode::NO_OBJECT)?;
        if state == DriveState::Fault && transition.to() == Some(DriveState::SwitchOnDisabled) {
            self.fault_reset = true;
        }
        Ok(())
    }

    /// Reads a drive object of `axis`.
    fn read_drive(&mut self, axis: usize, object: DriveObject) -> Result<Vec<u8>, AbortCode> {
        let (control, status) = self.amps.words(axis).ok_or(AbortCode::NO_OBJECT)?;
        Ok(match object {
            DriveObject::Controlword => control.to_le_bytes().to_vec(),
            DriveObject::Statusword => status.to_le_bytes().to_vec(),
            DriveObject::ModeDisplay => MODE_CYCLIC_VOLTAGE.to_le_bytes().to_vec(),
            DriveObject::Mode => return self.store.read(axis_addr(MODES_OF_OPERATION, axis)),
        })
    }

    /// Writes a drive object of `axis`.
    fn write_drive(
        &mut self,
        addr: ObjectAddress,
        axis: usize,
        object: DriveObject,
        data: &[u8],
    ) -> Result<(), AbortCode> {
        match object {
            DriveObject::Controlword => self.write_controlword(axis, data),
            DriveObject::Statusword | DriveObject::ModeDisplay => Err(AbortCode::READ_ONLY),
            DriveObject::Mode => match *data {
                [m] if m as i8 == 0 || m as i8 == MODE_CYCLIC_VOLTAGE => {
                    self.store.write(addr, data)
                }
                [_] => Err(AbortCode::INVALID_VALUE),
                _ => self.store.write(addr, data),
            },
        }
    }
}

impl NodeObjects<'_> {
    /// CiA 301 §7.5.2.22's rules for a new synchronous counter overflow value `value`: 1 is
    /// reserved, and the value changes only while the communication cycle period is 0 (the
    /// value held may be written again, as a configuration download does). A value above 240
    /// is left to the store's range (`0x06090031`).
    fn check_sync_counter_overflow(&self, value: u8) -> Result<(), AbortCode> {
        if value == 1 {
            return Err(AbortCode::INVALID_VALUE);
        }
        let period = self.store.integer(COMMUNICATION_CYCLE_PERIOD, 0);
        let held = self.store.integer(SYNC_COUNTER_OVERFLOW, 0);
        if value <= SYNC_COUNTER_MAX
            && held != Some(i64::from(value))
            && period.is_some_and(|p| p != 0)
        {
            return Err(AbortCode::CANNOT_STORE_DEVICE_STATE);
        }
        Ok(())
    }
}

/// Sub 0 of `base + 0x800·axis`.
fn axis_addr(base: u16, axis: usize) -> ObjectAddress {
    ObjectAddress {
        index: axis_index(base, axis),
        sub: 0,
    }
}

impl ObjectAccess for NodeObjects<'_> {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        if let Some((axis, object)) = drive_object(addr, self.amps.len()) {
            return self.read_drive(axis, object);
        }
        match self.in_effect(addr) {
            // A value its object cannot hold (a watchdog of fewer than 100 µs, from few
            // periods at a high loop rate): the device's state does not fit its dictionary.
            Some(p) => p
                .object_bytes()
                .map_err(|_| AbortCode::INTERNAL_INCOMPATIBLE),
            None => self.store.read(addr),
        }
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        if let Some((axis, object)) = drive_object(addr, self.amps.len()) {
            return self.write_drive(addr, axis, object, data);
        }
        // The error behaviour: CiA 301 defines 0–2; the node has no other.
        if addr == ObjectAddress::new(ERROR_BEHAVIOUR, 1)
            && let [b] = *data
            && b > ERROR_BEHAVIOUR_STOPPED
        {
            return Err(AbortCode::VALUE_TOO_HIGH);
        }
        if addr == ObjectAddress::new(SYNC_COUNTER_OVERFLOW, 0)
            && let [value] = *data
        {
            self.check_sync_counter_overflow(value)?;
        }
        match Parameter::from_object(addr, data) {
            Some(decoded) => self.write_parameter(addr, decoded),
            None => self.store.write(addr, data),
        }
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        // The parameters' objects are read-write entries of their own length in the store.
        self.store.size_of(addr)
    }
}

/// Writes the parameters in effect into `store` (bypassing its access rules, within each
/// object's type). A value its object cannot hold (see [`NodeObjects`]'s read) is left as
/// it was. An `Err` names the entry the store refused and its code; the node's values are
/// within their objects' types, so it does not happen.
pub(crate) fn sync_store(
    store: &mut ObjectStore,
    timers: &Timers,
    amps: &Amplifiers,
) -> Result<(), (ObjectAddress, AbortCode)> {
    for p in timers.in_effect().into_iter().chain(amps.in_effect()) {
        let Ok(bytes) = p.object_bytes() else {
            continue;
        };
        let addr = p.address();
        store
            .set_integer(addr.index, addr.sub, integer_of(&p, &bytes))
            .map_err(|code| (addr, code))?;
    }
    Ok(())
}

/// The integer an object's bytes hold: `i32` for the voltages, else unsigned (`u16` for
/// `0x1017`, `u32` for the others).
fn integer_of(p: &Parameter, bytes: &[u8]) -> i64 {
    let mut word = [0u8; 4];
    let len = bytes.len().min(4);
    word[..len].copy_from_slice(&bytes[..len]);
    match p {
        Parameter::VoltageMin { .. }
        | Parameter::VoltageMax { .. }
        | Parameter::RestVoltage { .. } => i64::from(i32::from_le_bytes(word)),
        _ => i64::from(u32::from_le_bytes(word)),
    }
}

/// The abort code of a parameter whose bytes do not decode: the length or the raw value
/// against the object's (`0x06070012`/`13`, `0x06090031`/`32`), else (a heartbeat producer
/// other than the controller) `0x06090030`.
fn decode_abort(e: &Error) -> AbortCode {
    match e {
        Error::WrongLength { expected, got, .. } if got > expected => AbortCode::LENGTH_TOO_HIGH,
        Error::WrongLength { .. } => AbortCode::LENGTH_TOO_LOW,
        Error::RawOutOfRange { raw, max, .. } if raw > max => AbortCode::VALUE_TOO_HIGH,
        Error::RawOutOfRange { .. } => AbortCode::VALUE_TOO_LOW,
        _ => AbortCode::INVALID_VALUE,
    }
}

/// The abort code of a parameter the amplifiers refuse.
fn refusal_abort(r: Refusal) -> AbortCode {
    match r {
        Refusal::Incompatible => AbortCode::PARAMETER_INCOMPATIBLE,
        Refusal::Rejected => AbortCode::INVALID_VALUE,
    }
}

#[cfg(test)]
mod tests {
    //! Every byte vector is written out by hand from the table of `Parameter`'s module (the
    //! object, its type, its step) and the abort codes of CiA 301 Table 22; none is computed
    //! by the codec.
    use super::*;
    use crate::config::NodeConfig;
    use can_driver::AxisIndex;
    use can_driver::dictionary::Dictionary;

    use super::super::amplifiers::{Amplifier, AxisDrive};

    /// A 3-axis node's objects: hardware 0 … 100 V, rest 25 V, the config's defaults.
    struct Node {
        store: ObjectStore,
        timers: Timers,
        amps: Amplifiers,
    }

    impl Node {
        fn new(config: &NodeConfig) -> Self {
            let drive = AxisDrive {
                hardware_min_v: 0.0,
                hardware_max_v: 100.0,
                rest_voltage_v: 25.0,
            };
            let amps = Amplifiers::new(
                AxisIndex::all()
                    .take(3)
                    .map(|i| Amplifier::new(i, &drive, config).expect("valid"))
                    .collect(),
            );
            let timers = Timers::new(config, Duration::ZERO);
            let mut store = ObjectStore::new(Dictionary::node(3).expect("3 axes"), 3);
            sync_store(&mut store, &timers, &amps).expect("in step");
            Self {
                store,
                timers,
                amps,
            }
        }

        fn at(&mut self, state: NodeState) -> NodeObjects<'_> {
            NodeObjects {
                store: &mut self.store,
                timers: &mut self.timers,
                amps: &mut self.amps,
                state,
                now: Duration::ZERO,
                fault_reset: false,
            }
        }
    }

    fn at(index: u16, sub: u8) -> ObjectAddress {
        ObjectAddress::new(index, sub)
    }

    #[test]
    fn a_parameter_write_is_refused_while_stopped_or_booting_and_applied_otherwise() {
        let mut node = Node::new(&NodeConfig::default());
        // Command watchdog 2 ms = 2000 µs = 0x07D0 in 0x5001:00.
        let watchdog = at(0x5001, 0);
        let two_ms = [0xD0, 0x07, 0x00, 0x00];
        for state in [NodeState::Boot, NodeState::Stopped] {
            assert_eq!(
                node.at(state).write(watchdog, &two_ms),
                Err(AbortCode::CANNOT_STORE_DEVICE_STATE),
                "{state:?}"
            );
        }
        // Refused: still the default 10 periods at 2 kHz = 5 ms = 5000 µs = 0x1388.
        let mut od = node.at(NodeState::PreOperational);
        assert_eq!(od.read(watchdog), Ok(vec![0x88, 0x13, 0x00, 0x00]));
        for state in [NodeState::PreOperational, NodeState::Operational] {
            assert_eq!(node.at(state).write(watchdog, &two_ms), Ok(()), "{state:?}");
        }
        assert_eq!(node.timers.watchdog_time(), Duration::from_millis(2));
        assert_eq!(
            node.at(NodeState::Stopped).read(watchdog),
            Ok(two_ms.to_vec())
        );
        assert_eq!(
            node.store.integer(0x5001, 0),
            Some(2000),
            "the store in step"
        );
    }

    #[test]
    fn each_limit_of_each_parameter_is_refused_with_its_code_from_both_sides() {
        use AbortCode as A;
        let ok = Ok(());
        // Index, sub-index, the download's bytes, the answer.
        type Case = (u16, u8, &'static [u8], Result<(), AbortCode>);
        let cases: [Case; 36] = [
            // Loop rate, Hz: 1 ..= 100 000 (0x000186A0).
            (0x5000, 0, &[0x00, 0x00, 0x00, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x5000, 0, &[0x01, 0x00, 0x00, 0x00], ok),
            (0x5000, 0, &[0xA0, 0x86, 0x01, 0x00], ok),
            (0x5000, 0, &[0xA1, 0x86, 0x01, 0x00], Err(A::VALUE_TOO_HIGH)),
            (0x5000, 0, &[0xD0, 0x07], Err(A::LENGTH_TOO_LOW)),
            // Command watchdog, µs: 100 (0x64) ..= 10 000 000 (0x00989680).
            (0x5001, 0, &[0x63, 0x00, 0x00, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x5001, 0, &[0x64, 0x00, 0x00, 0x00], ok),
            (0x5001, 0, &[0x80, 0x96, 0x98, 0x00], ok),
            (0x5001, 0, &[0x81, 0x96, 0x98, 0x00], Err(A::VALUE_TOO_HIGH)),
            // Heartbeat period, ms, UNSIGNED16: 1 ..= 60 000 (0xEA60).
            (0x1017, 0, &[0x00, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x1017, 0, &[0x01, 0x00], ok),
            (0x1017, 0, &[0x60, 0xEA], ok),
            (0x1017, 0, &[0x61, 0xEA], Err(A::VALUE_TOO_HIGH)),
            (
                0x1017,
                0,
                &[0x64, 0x00, 0x00, 0x00],
                Err(A::LENGTH_TOO_HIGH),
            ),
            (0x1017, 0, &[0x64], Err(A::LENGTH_TOO_LOW)),
            // Controller heartbeat timeout: ms in bits 0–15, producer 0x7F in 16–23.
            (0x1016, 1, &[0x00, 0x00, 0x7F, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x1016, 1, &[0x01, 0x00, 0x7F, 0x00], ok),
            (0x1016, 1, &[0x60, 0xEA, 0x7F, 0x00], ok),
            (0x1016, 1, &[0x61, 0xEA, 0x7F, 0x00], Err(A::VALUE_TOO_HIGH)),
            (0x1016, 1, &[0xF4, 0x01, 0x7E, 0x00], Err(A::INVALID_VALUE)),
            (0x1016, 1, &[0xF4, 0x01, 0x7F, 0x01], Err(A::INVALID_VALUE)),
            // Axis 0's voltage min: the wire's ±500 V (±0x1DCD6500 µV), then the amplifier's
            // 0 V hardware minimum (0xE2329B00 = −500 V passes the wire, not the amplifier).
            (0x2002, 1, &[0xFF, 0x9A, 0x32, 0xE2], Err(A::VALUE_TOO_LOW)),
            (
                0x2002,
                1,
                &[0x00, 0x9B, 0x32, 0xE2],
                Err(A::PARAMETER_INCOMPATIBLE),
            ),
            (0x2002, 1, &[0x00, 0x00, 0x00, 0x00], ok),
            // Axis 1's voltage max: +500 V passes the wire, not the 100 V hardware.
            (0x2802, 2, &[0x01, 0x65, 0xCD, 0x1D], Err(A::VALUE_TOO_HIGH)),
            (
                0x2802,
                2,
                &[0x00, 0x65, 0xCD, 0x1D],
                Err(A::PARAMETER_INCOMPATIBLE),
            ),
            // Axis 2's slew limit, 0.01 V/s: 1 ..= 1 000 000 000 (0x3B9ACA00).
            (0x3002, 3, &[0x00, 0x00, 0x00, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x3002, 3, &[0x01, 0x00, 0x00, 0x00], ok),
            (0x3002, 3, &[0x00, 0xCA, 0x9A, 0x3B], ok),
            (0x3002, 3, &[0x01, 0xCA, 0x9A, 0x3B], Err(A::VALUE_TOO_HIGH)),
            // Axis 0's safe-stop ramp: the same range.
            (0x2002, 4, &[0x00, 0x00, 0x00, 0x00], Err(A::VALUE_TOO_LOW)),
            (0x2002, 4, &[0x01, 0xCA, 0x9A, 0x3B], Err(A::VALUE_TOO_HIGH)),
            // Axis 1's rest voltage: ±500 V on the wire, then within [0, 100] V (0x05F5E100 =
            // 100 V, 0x05F5E101 one µV above).
            (0x2802, 5, &[0x01, 0x65, 0xCD, 0x1D], Err(A::VALUE_TOO_HIGH)),
            (
                0x2802,
                5,
                &[0x01, 0xE1, 0xF5, 0x05],
                Err(A::PARAMETER_INCOMPATIBLE),
            ),
            (0x2802, 5, &[0x00, 0xE1, 0xF5, 0x05], ok),
            // Axis 3 on a 3-axis node: not in the dictionary, before any value check.
            (0x3802, 5, &[0x00, 0x00, 0x00, 0x00], Err(A::NO_OBJECT)),
        ];
        let mut node = Node::new(&NodeConfig::default());
        for (index, sub, bytes, expected) in cases {
            let got = node
                .at(NodeState::PreOperational)
                .write(at(index, sub), bytes);
            assert_eq!(got, expected, "0x{index:04X}:{sub:02X} {bytes:02X?}");
        }
        // The accepted ones in effect and in the store: the last of each object.
        let in_store = [
            (0x5000, 0, 100_000),
            (0x5001, 0, 10_000_000),
            (0x1017, 0, 60_000),
            (0x1016, 1, 0x007F_EA60),
            (0x2002, 1, 0),
            (0x3002, 3, 1_000_000_000),
            (0x2802, 5, 100_000_000),
        ];
        for (index, sub, value) in in_store {
            assert_eq!(node.store.integer(index, sub), Some(value), "0x{index:04X}");
        }
    }

    #[test]
    fn reads_give_the_values_in_effect_and_other_objects_the_store() {
        let mut node = Node::new(&NodeConfig::default());
        let mut od = node.at(NodeState::PreOperational);
        // Loop rate 1000 Hz (0x03E8): the watchdog's 10 periods become 10 ms = 0x2710 µs.
        assert_eq!(od.write(at(0x5000, 0), &[0xE8, 0x03, 0x00, 0x00]), Ok(()));
        assert_eq!(od.read(at(0x5001, 0)), Ok(vec![0x10, 0x27, 0x00, 0x00]));
        // Never set: the controller heartbeat is not watched, the slew limit is off (0).
        assert_eq!(od.read(at(0x1016, 1)), Ok(vec![0x00; 4]));
        assert_eq!(od.read(at(0x2802, 3)), Ok(vec![0x00; 4]));
        // Heartbeat 100 ms in the UNSIGNED16 0x1017; axis 2's rest 25 V = 0x017D7840 µV.
        assert_eq!(od.read(at(0x1017, 0)), Ok(vec![0x64, 0x00]));
        assert_eq!(od.read(at(0x3002, 5)), Ok(vec![0x40, 0x78, 0x7D, 0x01]));
        // The identity from the store: product code 0x4653_0192; it is read-only.
        assert_eq!(od.read(at(0x1018, 2)), Ok(vec![0x92, 0x01, 0x53, 0x46]));
        assert_eq!(
            od.write(at(0x1018, 2), &[0, 0, 0, 0]),
            Err(AbortCode::READ_ONLY)
        );
        assert_eq!(od.read(at(0x3802, 5)), Err(AbortCode::NO_OBJECT));
        assert_eq!(od.size_of(at(0x1017, 0)), Ok(Some(2)));
        assert_eq!(
            node.store.integer(0x5001, 0),
            Some(10_000),
            "the store in step"
        );
    }

    #[test]
    fn the_store_takes_the_node_s_values_when_it_is_built() {
        let config = NodeConfig {
            slew_limit_v_per_s: Some(1000.0),
            heartbeat_timeout_s: Some(0.5),
            ..NodeConfig::default()
        };
        let node = Node::new(&config);
        // 2000 Hz, 5000 µs, 100 ms, 500 ms watched from node 0x7F, 0 … 100 V, 1000 V/s =
        // 100 000 × 0.01 V/s, safe-stop ramp 1000 V/s, rest 25 V.
        let expected = [
            (0x5000, 0, 2000),
            (0x5001, 0, 5000),
            (0x1017, 0, 100),
            (0x1016, 1, 0x007F_01F4),
            (0x2002, 1, 0),
            (0x2802, 2, 100_000_000),
            (0x3002, 3, 100_000),
            (0x3002, 4, 100_000),
            (0x3002, 5, 25_000_000),
        ];
        for (index, sub, value) in expected {
            assert_eq!(
                node.store.integer(index, sub),
                Some(value),
                "0x{index:04X}:{sub:02X}"
            );
        }
    }

    #[test]
    fn a_watchdog_its_object_cannot_hold_reads_as_an_internal_incompatibility() {
        // 5 periods at 100 kHz = 50 µs, below 0x5001's 100 µs: the store keeps its default.
        let config = NodeConfig {
            loop_rate_hz: 100_000.0,
            command_watchdog_periods: 5,
            ..NodeConfig::default()
        };
        let mut node = Node::new(&config);
        assert_eq!(
            node.at(NodeState::PreOperational).read(at(0x5001, 0)),
            Err(AbortCode::INTERNAL_INCOMPATIBLE)
        );
        assert_eq!(node.store.integer(0x5001, 0), Some(5000));
        assert_eq!(node.store.integer(0x5000, 0), Some(100_000));
    }

    #[test]
    fn decode_errors_and_refusals_map_to_their_codes() {
        let length = |expected, got| Error::WrongLength {
            message: "LoopRate",
            expected,
            got,
        };
        assert_eq!(decode_abort(&length(4, 5)), AbortCode::LENGTH_TOO_HIGH);
        assert_eq!(decode_abort(&length(4, 3)), AbortCode::LENGTH_TOO_LOW);
        let raw = |raw| Error::RawOutOfRange {
            field: "LoopRate",
            raw,
            min: 1,
            max: 100_000,
        };
        assert_eq!(decode_abort(&raw(100_001)), AbortCode::VALUE_TOO_HIGH);
        assert_eq!(decode_abort(&raw(0)), AbortCode::VALUE_TOO_LOW);
        let producer = Error::Reserved {
            field: "HeartbeatProducer",
            raw: 0x10,
        };
        assert_eq!(decode_abort(&producer), AbortCode::INVALID_VALUE);
        assert_eq!(refusal_abort(Refusal::Incompatible), AbortCode(0x0604_0043));
        assert_eq!(refusal_abort(Refusal::Rejected), AbortCode(0x0609_0030));
    }
}
