//! The SDO steps of the bring-up, as CiA 302's boot-up of a slave orders them (CiA 301
//! v4.2 §7.2.4, expedited transfers): the **identity check** (device type `0x1000`, vendor
//! id and product code `0x1018:01/02` and the major version of the revision `0x1018:03`
//! read and compared with the EDS), then the **configuration** (each [`Parameter`] written
//! to its object, then read back and compared with what was sent), the **PDO mapping**
//! (each axis's TPDO and RPDO given the default COB-ID, transmission type and mapping by
//! CiA 301 §7.3.3's procedure, [`Configurator::pdo_mapping`], then read back), and, once
//! the node is operational, the **walk of every axis's CiA 402 drive to Operation
//! enabled** (the mode of operation `0x6060 = -1`, then Shutdown, Switch on and Enable
//! operation written to the controlword `0x6040`, the statusword `0x6041` read after each
//! and its state checked).
//! Sans-IO, like [`super::startup`], which drives it: responses go in
//! ([`Configurator::response`]), each [`Configurator::step`] returns the requests to send.
//!
//! # The transfers, one at a time
//!
//! An SDO server runs one transfer at a time, so the next request goes out only once the
//! answer to the last one is in: for the configuration, read 1…4 (identity), write 1, …,
//! write n, read-back 1, …, read-back n; for the PDO mapping, every write of every PDO, then
//! every read-back; for the walk, per axis the mode, then each
//! controlword and its statusword. Every object has 1 to 4 bytes, so every transfer is
//! expedited. Bytes `ii ii` are the object's index (little-endian), `ss` its subindex, `vv`
//! the value as [`Parameter::object_bytes`] gives it, `cc` the abort code
//! ([`can_driver::sdo`] has the command bytes):
//!
//! | Transfer  | Request (`0x600 + node`)   | Answer (`0x580 + node`)      |
//! |-----------|----------------------------|------------------------------|
//! | write     | `23 ii ii ss vv vv vv vv` (`2B` for 2 bytes, `2F` for 1: the mode, a transmission type, a mapping count) | `60 ii ii ss 00 00 00 00` |
//! | read      | `40 ii ii ss 00 00 00 00`  | `43 ii ii ss vv vv vv vv` (`4B` for 2 bytes: the statusword) |
//! | refused   |                            | `80 ii ii ss cc cc cc cc`    |
//! | timed out | `80 ii ii ss 00 00 04 05` (abort `0x05040000`) |              |
//!
//! A node whose identity differs is refused before anything is written
//! ([`RuntimeError::IdentityMismatch`]); a drive whose statusword does not code the state a
//! command asks for ends the bring-up naming the axis, the command, the state it is in and
//! the statusword ([`RuntimeError::DriveState`]).
//!
//! # Responses that are someone else's
//!
//! Another tool on the bus may use the node's SDO channel too. A response that names an
//! object (initiate responses and aborts, bytes 1–3) answers this controller only if it
//! names the object of its transfer in progress and, for an initiate response, its
//! direction (download response for a write, upload response for a read); any other, and
//! any response while no transfer is in progress, is not for this controller and is left to
//! the caller to count ([`Configurator::response`] returns `Ok(false)`). Segment responses
//! name no object and go to the SDO client, which refuses them inside an expedited transfer.

use std::time::Duration;

use axis_control::{DriveCommand, DriveState, Statusword};
use can_driver::dictionary::Identity;
use can_driver::dictionary::axis_index;
use can_driver::dictionary::communication::{DEVICE_TYPE_MULTIPLE, DEVICE_TYPE_SERVO};
use can_driver::dictionary::drive::{
    CONTROLWORD, MODE_CYCLIC_VOLTAGE, MODES_OF_OPERATION, STATUSWORD,
};
use can_driver::dictionary::drive::{receive_mapping, transmit_mapping};
use can_driver::pdo::PdoId;
use can_driver::pdo::communication::COB_ID_INVALID;
use can_driver::protocol::{Parameter, SdoFrame};
use can_driver::sdo::{
    AbortCode, ClientStep, FRAME_LEN, ObjectAddress, SdoClient, SdoError, SdoResponse,
};
use can_driver::{AxisIndex, Message, MessageKind, NodeId};

use super::stop::RuntimeError;

/// How long the controller waits for the node's answer to one SDO request before it aborts
/// the transfer with `0x05040000` (CiA 301 leaves the SDO timeout to the application): half
/// the default step timeout of 1 s, so that a silent node is reported with the object it
/// did not answer for, before the step gives up. The client waits the shorter of this and
/// the configured step timeout, never longer than the step.
pub(crate) const SDO_TIMEOUT: Duration = Duration::from_millis(500);

/// One parameter to configure: its value and the bytes of its object.
#[derive(Debug, Clone)]
struct Planned {
    parameter: Parameter,
    bytes: Vec<u8>,
}

/// The walk of one axis to Operation enabled: each command and the state it must enter
/// (CiA 402 transitions 2, 3 and 4).
const WALK: [(DriveCommand, &str, DriveState); 3] = [
    (
        DriveCommand::Shutdown,
        "Shutdown (controlword 0x0006)",
        DriveState::ReadyToSwitchOn,
    ),
    (
        DriveCommand::SwitchOn,
        "Switch on (controlword 0x0007)",
        DriveState::SwitchedOn,
    ),
    (
        DriveCommand::EnableOperation,
        "Enable operation (controlword 0x000F)",
        DriveState::OperationEnabled,
    ),
];

/// One SDO transfer of the bring-up and what it checks.
#[derive(Debug, Clone)]
enum Transfer {
    /// Read an identity object: its bits `mask` must be those of `want`.
    Identity {
        addr: ObjectAddress,
        name: &'static str,
        want: u32,
        mask: u32,
        compared: &'static str,
    },
    /// Write a configuration parameter.
    Write(Planned),
    /// Read a configuration parameter back: it must be the bytes sent.
    ReadBack(Planned),
    /// Write an object of the bring-up: a PDO parameter, an axis's mode of operation or
    /// controlword.
    Object {
        addr: ObjectAddress,
        bytes: Vec<u8>,
        what: String,
    },
    /// Read an object: it must hold `want` (a PDO parameter read back).
    Check {
        addr: ObjectAddress,
        want: u32,
        what: String,
    },
    /// Read an axis's statusword: it must code `want`.
    State {
        axis: u8,
        addr: ObjectAddress,
        want: DriveState,
        after: &'static str,
    },
}

impl Transfer {
    fn addr(&self) -> ObjectAddress {
        match self {
            Transfer::Write(p) | Transfer::ReadBack(p) => p.parameter.address(),
            Transfer::Identity { addr, .. }
            | Transfer::Object { addr, .. }
            | Transfer::Check { addr, .. }
            | Transfer::State { addr, .. } => *addr,
        }
    }

    /// The bytes a write sends; `None` for a read.
    fn written(&self) -> Option<&[u8]> {
        match self {
            Transfer::Write(p) => Some(&p.bytes),
            Transfer::Object { bytes, .. } => Some(bytes),
            _ => None,
        }
    }

    /// What the transfer does, for an error or a timeout's detail.
    fn describe(&self) -> String {
        let addr = self.addr();
        match self {
            Transfer::Identity { name, .. } => format!("reading the {name} at {addr}"),
            Transfer::Write(p) => format!("writing {} at {addr}", p.parameter.name()),
            Transfer::ReadBack(p) => format!("reading back {} at {addr}", p.parameter.name()),
            Transfer::Object { what, .. } => format!("writing {what} at {addr}"),
            Transfer::Check { what, .. } => format!("reading back {what} at {addr}"),
            Transfer::State { axis, after, .. } => {
                format!("reading the statusword of axis {axis} at {addr} after {after}")
            }
        }
    }
}

/// Sub 0 of `base + 0x800·axis`.
fn axis_addr(base: u16, axis: usize) -> ObjectAddress {
    ObjectAddress::new(axis_index(base, axis), 0)
}

/// A sequence of SDO transfers of the bring-up, one at a time: the identity check and the
/// configuration ([`Configurator::new`]), or the walk of every axis to Operation enabled
/// ([`Configurator::drive_walk`]).
#[derive(Debug)]
pub(crate) struct Configurator {
    node: NodeId,
    transfers: Vec<Transfer>,
    client: SdoClient,
    /// When the transfer in progress began: the client's clock counts from there, so that
    /// its timeout ends exactly at its limit (differences of large f64 seconds round).
    epoch: Duration,
    /// Transfers completed.
    done: usize,
    /// Frames to send at the next [`Configurator::step`] (the client's aborts).
    queued: Vec<Message>,
}

impl Configurator {
    /// The identity check and the configuration `parameters` of `node`, a node of `axes`
    /// axes: its device type (`0x1000`), vendor id and product code (`0x1018:01/02`) and
    /// the major version of its revision (`0x1018:03` bits 16–31) read and compared with the
    /// EDS ([`Identity::flexstage`]), then every parameter written, then every one read
    /// back. The SDO client times out after the shorter of [`SDO_TIMEOUT`] and
    /// `step_timeout`. A value outside its object's range is refused here, before anything is
    /// sent.
    pub(crate) fn new(
        node: NodeId,
        axes: usize,
        parameters: &[Parameter],
        step_timeout: Duration,
    ) -> Result<Self, RuntimeError> {
        let planned = parameters
            .iter()
            .map(|&parameter| {
                let bytes =
                    parameter
                        .object_bytes()
                        .map_err(|source| RuntimeError::ConfigValue {
                            parameter: parameter.name(),
                            source,
                        })?;
                Ok(Planned { parameter, bytes })
            })
            .collect::<Result<Vec<_>, RuntimeError>>()?;
        let mut transfers = identity_checks(axes);
        transfers.extend(planned.iter().cloned().map(Transfer::Write));
        transfers.extend(planned.into_iter().map(Transfer::ReadBack));
        Self::with(node, transfers, step_timeout)
    }

    /// The walk of the `axes` axes of `node` to Operation enabled (CiA 402), axis by axis:
    /// the mode of operation set to the cyclic voltage mode (`0x6060 = -1`), then Shutdown,
    /// Switch on and Enable operation written to the controlword (`0x6040`), the statusword
    /// (`0x6041`) read after each and its state checked.
    pub(crate) fn drive_walk(
        node: NodeId,
        axes: usize,
        step_timeout: Duration,
    ) -> Result<Self, RuntimeError> {
        let mut transfers = Vec::new();
        for axis in 0..axes {
            let a = u8::try_from(axis).unwrap_or(u8::MAX);
            transfers.push(Transfer::Object {
                addr: axis_addr(MODES_OF_OPERATION, axis),
                bytes: MODE_CYCLIC_VOLTAGE.to_le_bytes().to_vec(),
                what: format!("the mode of operation -1 (cyclic voltage) of axis {axis}"),
            });
            for (command, name, want) in WALK {
                transfers.push(Transfer::Object {
                    addr: axis_addr(CONTROLWORD, axis),
                    bytes: command.word().0.to_le_bytes().to_vec(),
                    what: format!("{name} to axis {axis}"),
                });
                transfers.push(Transfer::State {
                    axis: a,
                    addr: axis_addr(STATUSWORD, axis),
                    want,
                    after: name,
                });
            }
        }
        Self::with(node, transfers, step_timeout)
    }

    /// The PDO mapping of the `axes` axes of `node` (CiA 302's configuration of a slave's
    /// PDOs, by CiA 301 §7.3.3's procedure): for each axis *a*, TPDO *a+1* and RPDO *a+1*
    /// get their default COB-ID, transmission type 1 (every SYNC) and mapping
    /// (`can_driver::dictionary::communication`): COB-ID marked not valid (bit 31), the
    /// transmission type, sub 0 of the mapping = 0, each mapping word, sub 0 = the count,
    /// the COB-ID valid; then every value read back. So the node sends and takes the frames
    /// this controller decodes, whatever mapping another tool left in it.
    pub(crate) fn pdo_mapping(
        node: NodeId,
        axes: usize,
        step_timeout: Duration,
    ) -> Result<Self, RuntimeError> {
        let mut writes = Vec::new();
        let mut checks = Vec::new();
        for (axis, a) in AxisIndex::all().take(axes).enumerate() {
            let number = u16::from(a.get()) + 1;
            let pdos = [
                (
                    PdoId::tpdo(number),
                    MessageKind::AxisReading,
                    transmit_mapping(axis),
                ),
                (
                    PdoId::rpdo(number),
                    MessageKind::AxisCommand,
                    receive_mapping(axis),
                ),
            ];
            for (pdo, kind, words) in pdos {
                let cob = kind.axis_can_id(node, a).raw();
                let (w, c) = pdo_transfers(pdo, cob, &words);
                writes.extend(w);
                checks.extend(c);
            }
        }
        writes.extend(checks);
        Self::with(node, writes, step_timeout)
    }

    fn with(
        node: NodeId,
        transfers: Vec<Transfer>,
        step_timeout: Duration,
    ) -> Result<Self, RuntimeError> {
        let client = SdoClient::new(SDO_TIMEOUT.min(step_timeout).as_secs_f64())?;
        Ok(Self {
            node,
            transfers,
            client,
            epoch: Duration::ZERO,
            done: 0,
            queued: Vec::new(),
        })
    }

    /// The SDO client's time at `now`: s since its transfer began.
    fn client_time(&self, now: Duration) -> f64 {
        now.saturating_sub(self.epoch).as_secs_f64()
    }

    fn request(&self, data: [u8; FRAME_LEN]) -> Message {
        Message::SdoRequest(SdoFrame {
            node: self.node,
            data,
        })
    }

    /// The error of the failed transfer in progress (or that failed to start).
    fn failed(&self, source: SdoError) -> RuntimeError {
        match self.transfers.get(self.done) {
            None => RuntimeError::WrongState("configuring with every transfer done"),
            Some(t @ (Transfer::Write(p) | Transfer::ReadBack(p))) => {
                let p = p.parameter;
                RuntimeError::ConfigTransfer {
                    action: if matches!(t, Transfer::ReadBack(_)) {
                        "reading back"
                    } else {
                        "writing"
                    },
                    parameter: p.name(),
                    value: p.value(),
                    unit: p.unit(),
                    source,
                }
            }
            Some(t) => RuntimeError::BringUpTransfer {
                what: t.describe(),
                source,
            },
        }
    }

    /// Whether `data`, a response frame, can answer the transfer in progress (see the module
    /// docs).
    fn answers_transfer(&self, data: &[u8; FRAME_LEN]) -> bool {
        let Some(addr) = self.client.transfer() else {
            return false;
        };
        let reading = self
            .transfers
            .get(self.done)
            .is_some_and(|t| t.written().is_none());
        match SdoResponse::decode(data) {
            Ok(SdoResponse::InitiateDownload { addr: got }) => !reading && got == addr,
            Ok(SdoResponse::InitiateUpload { addr: got, .. }) => reading && got == addr,
            Ok(SdoResponse::Abort { addr: got, .. }) => got == addr,
            Ok(SdoResponse::DownloadSegment { .. } | SdoResponse::UploadSegment { .. })
            | Err(_) => true,
        }
    }

    /// A response of the node (the data of a frame on `0x580 + node`) at `now`. `Ok(false)`
    /// when it does not answer this controller's transfer (ignored); an error when it ends
    /// the transfer in failure (an abort, a value read back that is not the one sent).
    pub(crate) fn response(
        &mut self,
        data: &[u8; FRAME_LEN],
        now: Duration,
    ) -> Result<bool, RuntimeError> {
        if !self.answers_transfer(data) {
            return Ok(false);
        }
        match self.client.on_response(data, self.client_time(now)) {
            ClientStep::Ignored => return Ok(false),
            ClientStep::Send(frame) => {
                let m = self.request(frame);
                self.queued.push(m);
            }
            ClientStep::Written => self.done += 1,
            ClientStep::Read(bytes) => {
                self.check_read(&bytes)?;
                self.done += 1;
            }
            ClientStep::Failed { error, send } => {
                if let Some(frame) = send {
                    let m = self.request(frame);
                    self.queued.push(m);
                }
                return Err(self.failed(error));
            }
        }
        Ok(true)
    }

    /// What a read of the current transfer gave must be what it checks for.
    fn check_read(&self, read: &[u8]) -> Result<(), RuntimeError> {
        match self.transfers.get(self.done) {
            Some(Transfer::ReadBack(planned)) => check_read_back(planned, read),
            Some(&Transfer::Identity {
                addr,
                name,
                want,
                mask,
                compared,
            }) => {
                let value = u32_of(read);
                if value & mask == want & mask {
                    return Ok(());
                }
                Err(RuntimeError::IdentityMismatch {
                    name,
                    object: addr,
                    expected: want & mask,
                    read: value & mask,
                    compared,
                })
            }
            Some(Transfer::Check { addr, want, what }) => {
                let value = u32_of(read);
                if value == *want {
                    return Ok(());
                }
                Err(RuntimeError::PdoMismatch {
                    what: what.clone(),
                    object: *addr,
                    expected: *want,
                    read: value,
                })
            }
            Some(&Transfer::State {
                axis, want, after, ..
            }) => {
                let word = Statusword(u16::try_from(u32_of(read) & 0xFFFF).unwrap_or(0));
                if word.state() == Some(want) {
                    return Ok(());
                }
                Err(RuntimeError::DriveState {
                    axis,
                    command: after,
                    expected: want,
                    state: word
                        .state()
                        .map_or_else(|| "no state".to_string(), |s| s.to_string()),
                    statusword: word.0,
                })
            }
            _ => Ok(()),
        }
    }

    /// One step at `now`: appends the requests to send to `out` (the client's aborts first,
    /// then the next transfer's request when none is in progress) and returns whether every
    /// parameter is written and read back. A transfer unanswered for longer than the SDO
    /// timeout is an error (its abort frame is in `out`).
    pub(crate) fn step(
        &mut self,
        now: Duration,
        out: &mut Vec<Message>,
    ) -> Result<bool, RuntimeError> {
        self.drain(out);
        if let Some(ClientStep::Failed { error, send }) = self.client.poll(self.client_time(now)) {
            out.extend(send.map(|frame| self.request(frame)));
            return Err(self.failed(error));
        }
        if self.client.transfer().is_some() {
            return Ok(false);
        }
        let Some(transfer) = self.transfers.get(self.done) else {
            return Ok(true);
        };
        let addr = transfer.addr();
        let started = match transfer.written().map(<[u8]>::to_vec) {
            None => self.client.start_read(addr, 0.0),
            Some(bytes) => self.client.start_write(addr, &bytes, 0.0),
        };
        let frame = started.map_err(|e| self.failed(e))?;
        self.epoch = now;
        out.push(self.request(frame));
        Ok(false)
    }

    /// A step of the whole sequence at `now`, `(waited, timeout)` since it began: `true` once
    /// every transfer is done. Waited past its timeout with a transfer still to do, the one in
    /// progress is aborted (its frame in `out`) and the sequence fails as the startup step
    /// `name`, with the progress in the detail.
    pub(crate) fn run(
        &mut self,
        now: Duration,
        (waited, timeout): (Duration, Duration),
        name: &'static str,
        out: &mut Vec<Message>,
    ) -> Result<bool, RuntimeError> {
        if self.finished() {
            return Ok(true);
        }
        if waited > timeout {
            out.extend(self.abort());
            return Err(RuntimeError::StartupTimeout {
                step: name,
                waited_s: timeout.as_secs_f64(),
                detail: self.progress(),
            });
        }
        self.step(now, out)
    }

    /// Appends the frames still to send (the client's aborts) to `out`.
    pub(crate) fn drain(&mut self, out: &mut Vec<Message>) {
        out.append(&mut self.queued);
    }

    /// Whether every transfer is done.
    pub(crate) fn finished(&self) -> bool {
        self.done >= self.transfers.len()
    }

    /// Ends the transfer in progress (the step's timeout): its abort frame (`0x05040000`).
    pub(crate) fn abort(&mut self) -> Option<Message> {
        self.client
            .abort(AbortCode::TIMED_OUT)
            .map(|frame| self.request(frame))
    }

    /// Where the sequence is, for a timeout's detail: the transfer in progress and the
    /// count, e.g. ` (writing VoltageMin at 0x2002:01; 6 of 35 transfers done)`.
    pub(crate) fn progress(&self) -> String {
        let current = self
            .transfers
            .get(self.done)
            .map_or_else(String::new, |t| format!("{}; ", t.describe()));
        format!(
            " ({current}{} of {} transfers done)",
            self.done.min(self.transfers.len()),
            self.transfers.len()
        )
    }
}

/// The writes and the read-backs that give `pdo` the COB-ID `cob` (11 bits), transmission
/// type 1 and the mapping `words` (see [`Configurator::pdo_mapping`]).
fn pdo_transfers(pdo: PdoId, cob: u32, words: &[u32]) -> (Vec<Transfer>, Vec<Transfer>) {
    let comm = |sub| ObjectAddress::new(pdo.communication_index(), sub);
    let map = |sub| ObjectAddress::new(pdo.mapping_index(), sub);
    let count = u8::try_from(words.len()).unwrap_or(u8::MAX);
    let write = |addr, bytes: &[u8], what: String| Transfer::Object {
        addr,
        bytes: bytes.to_vec(),
        what: format!("{pdo}'s {what}"),
    };
    let check = |addr, want, what: &str| Transfer::Check {
        addr,
        want,
        what: format!("{pdo}'s {what}"),
    };
    let mut writes = vec![
        write(
            comm(1),
            &(cob | COB_ID_INVALID).to_le_bytes(),
            format!("COB-ID 0x{cob:03X} marked not valid"),
        ),
        write(comm(2), &[1], "transmission type 1".into()),
        write(map(0), &[0], "mapping count 0".into()),
    ];
    let mut checks = vec![
        check(comm(1), cob, "COB-ID"),
        check(comm(2), 1, "transmission type"),
        check(map(0), u32::from(count), "mapping count"),
    ];
    for (sub, &word) in (1u8..).zip(words) {
        writes.push(write(
            map(sub),
            &word.to_le_bytes(),
            format!("mapping word {sub} 0x{word:08X}"),
        ));
        checks.push(check(map(sub), word, "mapping word"));
    }
    writes.push(write(map(0), &[count], format!("mapping count {count}")));
    writes.push(write(
        comm(1),
        &cob.to_le_bytes(),
        format!("COB-ID 0x{cob:03X} valid"),
    ));
    (writes, checks)
}

/// The identity objects the bring-up compares with the EDS, for a node of `axes` axes.
fn identity_checks(axes: usize) -> Vec<Transfer> {
    let id = Identity::flexstage();
    let device_type = if axes == 1 {
        DEVICE_TYPE_SERVO
    } else {
        DEVICE_TYPE_MULTIPLE
    };
    let check = |index, sub, name, want, mask, compared| Transfer::Identity {
        addr: ObjectAddress::new(index, sub),
        name,
        want,
        mask,
        compared,
    };
    vec![
        check(0x1000, 0, "device type", device_type, u32::MAX, ""),
        check(0x1018, 1, "vendor id", id.vendor_id, u32::MAX, ""),
        check(0x1018, 2, "product code", id.product_code, u32::MAX, ""),
        check(
            0x1018,
            3,
            "revision number",
            id.revision,
            0xFFFF_0000,
            " (major version, bits 16–31)",
        ),
    ]
}

/// The value read back of `planned`: it must decode ([`Parameter::from_object`]) and be the
/// value sent, at the object's resolution (the bytes sent).
fn check_read_back(planned: &Planned, read: &[u8]) -> Result<(), RuntimeError> {
    let sent = planned.parameter;
    let object = sent.address();
    let decoded = Parameter::from_object(object, read);
    if let Some(Err(source)) = decoded {
        return Err(RuntimeError::ConfigReadBack {
            parameter: sent.name(),
            object,
            bytes: read.to_vec(),
            source,
        });
    }
    if read == planned.bytes.as_slice() {
        return Ok(());
    }
    Err(RuntimeError::ConfigMismatch {
        parameter: sent.name(),
        object,
        sent: sent.value(),
        read: decoded.and_then(Result::ok).map_or(f64::NAN, |p| p.value()),
        unit: sent.unit(),
    })
}

/// An upload's bytes as an unsigned number (little-endian, at most 4 bytes taken).
fn u32_of(read: &[u8]) -> u32 {
    let mut word = [0u8; 4];
    for (w, b) in word.iter_mut().zip(read) {
        *w = *b;
    }
    u32::from_le_bytes(word)
}
