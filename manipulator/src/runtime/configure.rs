//! The Configure step of the bring-up: each configuration [`Parameter`] written to its object
//! of the node's dictionary by SDO (CiA 301 v4.2 §7.2.4, expedited download), then read
//! back (upload) and compared with what was sent, as CiA 302's boot-up checks a node's
//! configuration before starting it. Sans-IO, like [`super::startup`], which drives it:
//! responses go in ([`Configurator::response`]), each [`Configurator::step`] returns the
//! requests to send.
//!
//! # The transfers, one at a time
//!
//! An SDO server runs one transfer at a time, so the next request goes out only once the
//! answer to the last one is in: write 1, …, write n, read-back 1, …, read-back n. Every
//! parameter object has 4 bytes (`u32`/`i32`, 2 for `0x1017`), so every transfer is
//! expedited. Bytes `ii ii` are the object's index (little-endian), `ss` its subindex, `vv`
//! the value as [`Parameter::object_bytes`] gives it, `cc` the abort code
//! ([`can_driver::sdo`] has the command bytes):
//!
//! | Transfer  | Request (`0x600 + node`)   | Answer (`0x580 + node`)      |
//! |-----------|----------------------------|------------------------------|
//! | write     | `23 ii ii ss vv vv vv vv` (`2B` for 2 bytes) | `60 ii ii ss 00 00 00 00` |
//! | read-back | `40 ii ii ss 00 00 00 00`  | `43 ii ii ss vv vv vv vv` (`4B` for 2 bytes) |
//! | refused   |                            | `80 ii ii ss cc cc cc cc`    |
//! | timed out | `80 ii ii ss 00 00 04 05` (abort `0x05040000`) |              |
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

use can_driver::protocol::{Parameter, SdoFrame};
use can_driver::sdo::{AbortCode, ClientStep, FRAME_LEN, SdoClient, SdoError, SdoResponse};
use can_driver::{Message, NodeId};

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

/// The SDO configuration of one node: every write, then every read-back.
#[derive(Debug)]
pub(crate) struct Configurator {
    node: NodeId,
    planned: Vec<Planned>,
    client: SdoClient,
    /// When the transfer in progress began: the client's clock counts from there, so that
    /// its timeout ends exactly at its limit (differences of large f64 seconds round).
    epoch: Duration,
    /// Transfers completed: writes `0..n`, then read-backs `n..2n`.
    done: usize,
    /// Frames to send at the next [`Configurator::step`] (the client's aborts).
    queued: Vec<Message>,
}

impl Configurator {
    /// The configuration `parameters` of `node`, its SDO client timing out after the
    /// shorter of [`SDO_TIMEOUT`] and `step_timeout`. A value outside its object's range is
    /// refused here, before anything is sent.
    pub(crate) fn new(
        node: NodeId,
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
        let client = SdoClient::new(SDO_TIMEOUT.min(step_timeout).as_secs_f64())?;
        Ok(Self {
            node,
            planned,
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

    /// The transfer number `k`: its parameter and whether it is a read-back.
    fn transfer(&self, k: usize) -> Option<(&Planned, bool)> {
        let n = self.planned.len();
        match k.checked_sub(n) {
            None => self.planned.get(k).map(|p| (p, false)),
            Some(r) => self.planned.get(r).map(|p| (p, true)),
        }
    }

    fn request(&self, data: [u8; FRAME_LEN]) -> Message {
        Message::SdoRequest(SdoFrame {
            node: self.node,
            data,
        })
    }

    /// The error of the failed transfer in progress (or that failed to start).
    fn failed(&self, source: SdoError) -> RuntimeError {
        let Some((planned, reading)) = self.transfer(self.done) else {
            return RuntimeError::WrongState("configuring with every transfer done");
        };
        let p = planned.parameter;
        RuntimeError::ConfigTransfer {
            action: if reading { "reading back" } else { "writing" },
            parameter: p.name(),
            value: p.value(),
            unit: p.unit(),
            source,
        }
    }

    /// Whether `data`, a response frame, can answer the transfer in progress (see the module
    /// docs).
    fn answers_transfer(&self, data: &[u8; FRAME_LEN]) -> bool {
        let Some(addr) = self.client.transfer() else {
            return false;
        };
        let reading = self.transfer(self.done).is_some_and(|(_, r)| r);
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
                self.check_read_back(&bytes)?;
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

    /// The value read back from the object of the current transfer: it must decode
    /// ([`Parameter::from_object`]) and be the value sent, at the object's resolution (the
    /// bytes sent).
    fn check_read_back(&self, read: &[u8]) -> Result<(), RuntimeError> {
        let Some((planned, _)) = self.transfer(self.done) else {
            return Ok(());
        };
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
        let Some((planned, reading)) = self.transfer(self.done) else {
            return Ok(true);
        };
        let addr = planned.parameter.address();
        let started = if reading {
            self.client.start_read(addr, 0.0)
        } else {
            let bytes = planned.bytes.clone();
            self.client.start_write(addr, &bytes, 0.0)
        };
        let frame = started.map_err(|e| self.failed(e))?;
        self.epoch = now;
        out.push(self.request(frame));
        Ok(false)
    }

    /// Appends the frames still to send (the client's aborts) to `out`.
    pub(crate) fn drain(&mut self, out: &mut Vec<Message>) {
        out.append(&mut self.queued);
    }

    /// Whether every parameter is written and read back.
    pub(crate) fn finished(&self) -> bool {
        self.done >= 2 * self.planned.len()
    }

    /// Ends the transfer in progress (the step's timeout): its abort frame (`0x05040000`).
    pub(crate) fn abort(&mut self) -> Option<Message> {
        self.client
            .abort(AbortCode::TIMED_OUT)
            .map(|frame| self.request(frame))
    }

    /// Where the configuration is, for a timeout's detail: the transfer in progress and the
    /// counts, e.g. ` (writing VoltageMin at 0x2002:01; 2 of 14 written, 0 of 14 read back)`.
    pub(crate) fn progress(&self) -> String {
        let n = self.planned.len();
        let current = self.transfer(self.done).map_or_else(String::new, |(p, r)| {
            format!(
                "{} {} at {}; ",
                if r { "reading back" } else { "writing" },
                p.parameter.name(),
                p.parameter.address()
            )
        });
        format!(
            " ({current}{} of {n} written, {} of {n} read back)",
            self.done.min(n),
            self.done.saturating_sub(n)
        )
    }
}
