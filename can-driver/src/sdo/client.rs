//! The SDO client (CiA 301 §7.2.4): reads and writes one object of one server at a time.
//!
//! Sans-IO: [`SdoClient::start_read`] / [`SdoClient::start_write`] give the first request
//! frame (to send on `0x600 + node`); each response frame (received on `0x580 + node`)
//! goes to [`SdoClient::on_response`], which gives the next frame to send or the end of the
//! transfer as a [`ClientStep`]; [`SdoClient::poll`] ends a transfer whose server has been
//! silent for longer than the timeout.
//!
//! Data of 1 to 4 bytes are written expedited, others (0 bytes, or more than 4) segmented
//! with the size indicated. Reads take what the server chooses.
//!
//! | The client refuses                                   | Abort code it sends  |
//! |------------------------------------------------------|----------------------|
//! | a frame that does not decode (length ≠ 8, scs 5–7)   | `0x05040001`         |
//! | a response of the wrong kind for the transfer's step (wrong scs) | `0x05040001` |
//! | a segment response with the wrong toggle bit         | `0x05030000`         |
//! | an initiate response for another object (CiA 301 names no code; `0x06040043`, as CANopenNode) | `0x06040043` |
//! | an upload larger than [`SdoClient::max_upload`]      | `0x05040005`         |
//! | upload segments with more or fewer bytes than the indicated size | `0x06070010` |
//! | no response for longer than the timeout              | `0x05040000`         |
//!
//! An abort from the server ends the transfer without an answer.

use super::{
    AbortCode, Expedited, FRAME_LEN, InitiateData, ObjectAddress, SdoConfigError, SdoRequest,
    SdoResponse, Segment, abort_frame, check_timeout,
};

/// Why an SDO transfer of the client failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SdoError {
    /// The server aborted the transfer.
    #[error("SDO abort {code} on {addr}: {}", .code.meaning())]
    ServerAbort {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// The server's abort code.
        code: AbortCode,
    },
    /// The client refused a response and aborted the transfer.
    #[error("SDO transfer of {addr} aborted by the client with {code}: {}", .code.meaning())]
    ClientAbort {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// The abort code sent.
        code: AbortCode,
    },
    /// The server answered for another object; the client aborted with `0x06040043`.
    #[error(
        "SDO response for {got} in the transfer of {addr}: aborted with {}",
        AbortCode::PARAMETER_INCOMPATIBLE
    )]
    WrongObject {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// The object the response named.
        got: ObjectAddress,
    },
    /// The server did not answer within the timeout; the client aborted with `0x05040000`.
    #[error("SDO timeout on {addr}: no response for more than {timeout_s} s (abort {}: {})", AbortCode::TIMED_OUT, AbortCode::TIMED_OUT.meaning())]
    Timeout {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// The timeout, s.
        timeout_s: f64,
    },
    /// A transfer was started while another one is in progress.
    #[error("SDO transfer of {in_progress} in progress: cannot start one on {addr}")]
    Busy {
        /// The object of the refused transfer.
        addr: ObjectAddress,
        /// The object of the transfer in progress.
        in_progress: ObjectAddress,
    },
    /// The data to write do not fit the 32-bit size of a segmented transfer.
    #[error("SDO download of {len} bytes to {addr}: at most {max} bytes")]
    TooLong {
        /// The object.
        addr: ObjectAddress,
        /// The data's length, bytes.
        len: usize,
        /// The largest size an initiate frame carries, bytes.
        max: u64,
    },
}

impl SdoError {
    /// The object of the failed transfer.
    pub fn addr(&self) -> ObjectAddress {
        match self {
            Self::ServerAbort { addr, .. }
            | Self::ClientAbort { addr, .. }
            | Self::WrongObject { addr, .. }
            | Self::Timeout { addr, .. }
            | Self::Busy { addr, .. }
            | Self::TooLong { addr, .. } => *addr,
        }
    }

    /// The abort code of the transfer, sent by either side; `None` for a transfer that
    /// never began.
    pub fn abort_code(&self) -> Option<AbortCode> {
        match self {
            Self::ServerAbort { code, .. } | Self::ClientAbort { code, .. } => Some(*code),
            Self::WrongObject { .. } => Some(AbortCode::PARAMETER_INCOMPATIBLE),
            Self::Timeout { .. } => Some(AbortCode::TIMED_OUT),
            Self::Busy { .. } | Self::TooLong { .. } => None,
        }
    }
}

/// What the client does after a response frame.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientStep {
    /// Send this request frame; the transfer goes on.
    Send([u8; FRAME_LEN]),
    /// The read is complete: the object's value.
    Read(Vec<u8>),
    /// The write is complete.
    Written,
    /// The transfer failed and is over; send `send`, the client's abort frame, if any.
    Failed {
        /// Why.
        error: SdoError,
        /// The abort frame to send (`None` when the server aborted).
        send: Option<[u8; FRAME_LEN]>,
    },
    /// No transfer is in progress; the frame was not for this client.
    Ignored,
}

#[derive(Debug, Clone)]
struct Transfer {
    addr: ObjectAddress,
    /// The toggle bit of the segment request in flight (the first one's is 0).
    toggle: bool,
    /// Time of the last request sent, s.
    last_s: f64,
    /// Whether the initiate response has come.
    initiated: bool,
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    Download {
        data: Vec<u8>,
        /// Bytes sent so far, the segment in flight included.
        sent: usize,
        segmented: bool,
        /// Whether the last segment has been sent.
        last_sent: bool,
    },
    Upload {
        received: Vec<u8>,
        size: Option<u32>,
    },
}

/// The client's next move inside a transfer.
enum Next {
    Send([u8; FRAME_LEN]),
    Done(ClientStep),
}

/// An SDO client of one server: one transfer at a time, time from the caller.
#[derive(Debug, Clone)]
pub struct SdoClient {
    timeout_s: f64,
    max_upload: usize,
    transfer: Option<Transfer>,
}

impl SdoClient {
    /// The largest upload accepted by default, bytes.
    pub const DEFAULT_MAX_UPLOAD: usize = 65_536;

    /// A client that gives up a transfer when the server has been silent for longer than
    /// `timeout_s` (s, finite, above 0) and takes uploads of up to
    /// [`Self::DEFAULT_MAX_UPLOAD`] bytes.
    pub fn new(timeout_s: f64) -> Result<Self, SdoConfigError> {
        Ok(Self {
            timeout_s: check_timeout(timeout_s)?,
            max_upload: Self::DEFAULT_MAX_UPLOAD,
            transfer: None,
        })
    }

    /// The same client with another limit on uploads, bytes.
    pub fn with_max_upload(mut self, max_bytes: usize) -> Self {
        self.max_upload = max_bytes;
        self
    }

    /// The largest upload accepted, bytes.
    pub fn max_upload(&self) -> usize {
        self.max_upload
    }

    /// The object of the transfer in progress, if any.
    pub fn transfer(&self) -> Option<ObjectAddress> {
        self.transfer.as_ref().map(|t| t.addr)
    }

    /// Begins reading `addr` at `now_s` (s); the initiate upload request to send.
    pub fn start_read(
        &mut self,
        addr: ObjectAddress,
        now_s: f64,
    ) -> Result<[u8; FRAME_LEN], SdoError> {
        self.check_idle(addr)?;
        self.begin(
            addr,
            now_s,
            Kind::Upload {
                received: Vec::new(),
                size: None,
            },
        );
        Ok(SdoRequest::InitiateUpload { addr }.encode())
    }

    /// Begins writing `data` to `addr` at `now_s` (s); the initiate download request to
    /// send (expedited for 1 to 4 bytes, else segmented with the size).
    pub fn start_write(
        &mut self,
        addr: ObjectAddress,
        data: &[u8],
        now_s: f64,
    ) -> Result<[u8; FRAME_LEN], SdoError> {
        self.check_idle(addr)?;
        let (initiate, segmented) = match Expedited::new(data) {
            Ok(expedited) => (InitiateData::Expedited(expedited), false),
            Err(_) => {
                let size = u32::try_from(data.len()).map_err(|_| SdoError::TooLong {
                    addr,
                    len: data.len(),
                    max: u64::from(u32::MAX),
                })?;
                (InitiateData::Segmented { size: Some(size) }, true)
            }
        };
        self.begin(
            addr,
            now_s,
            Kind::Download {
                data: data.to_vec(),
                sent: 0,
                segmented,
                last_sent: false,
            },
        );
        Ok(SdoRequest::InitiateDownload {
            addr,
            data: initiate,
        }
        .encode())
    }

    /// Ends the transfer in progress on the caller's wish; the abort frame to send with
    /// `code`, or `None` if there was no transfer.
    pub fn abort(&mut self, code: AbortCode) -> Option<[u8; FRAME_LEN]> {
        self.transfer.take().map(|t| abort_frame(t.addr, code))
    }

    /// Ends a transfer whose server has been silent for longer than the timeout at `now_s`
    /// (s): [`ClientStep::Failed`] with [`SdoError::Timeout`] and the abort frame
    /// (`0x05040000`) to send. `None` if there is no transfer or it is not late (exactly the
    /// timeout is not late).
    pub fn poll(&mut self, now_s: f64) -> Option<ClientStep> {
        let transfer = self.transfer.as_ref()?;
        if now_s - transfer.last_s > self.timeout_s {
            let addr = transfer.addr;
            self.transfer = None;
            Some(self.timed_out(addr))
        } else {
            None
        }
    }

    /// Takes one response frame (the data of a frame received on `0x580 + node`) received
    /// at `now_s` (s). A response after the timeout ends the transfer as
    /// [`poll`](Self::poll) would have.
    pub fn on_response(&mut self, data: &[u8], now_s: f64) -> ClientStep {
        if let Some(step) = self.poll(now_s) {
            return step;
        }
        let Some(mut transfer) = self.transfer.take() else {
            return ClientStep::Ignored;
        };
        let addr = transfer.addr;
        let next = match SdoResponse::decode(data) {
            Err(e) => Err(SdoError::ClientAbort {
                addr,
                code: e.abort_code(),
            }),
            Ok(SdoResponse::Abort { code, .. }) => {
                return ClientStep::Failed {
                    error: SdoError::ServerAbort { addr, code },
                    send: None,
                };
            }
            Ok(response) => self.step(&mut transfer, response),
        };
        match next {
            Ok(Next::Send(frame)) => {
                transfer.last_s = now_s;
                self.transfer = Some(transfer);
                ClientStep::Send(frame)
            }
            Ok(Next::Done(step)) => step,
            Err(error) => {
                let send = error.abort_code().map(|code| abort_frame(addr, code));
                ClientStep::Failed { error, send }
            }
        }
    }

    fn check_idle(&self, addr: ObjectAddress) -> Result<(), SdoError> {
        match self.transfer() {
            Some(in_progress) => Err(SdoError::Busy { addr, in_progress }),
            None => Ok(()),
        }
    }

    fn begin(&mut self, addr: ObjectAddress, now_s: f64, kind: Kind) {
        self.transfer = Some(Transfer {
            addr,
            toggle: false,
            last_s: now_s,
            initiated: false,
            kind,
        });
    }

    fn timed_out(&self, addr: ObjectAddress) -> ClientStep {
        ClientStep::Failed {
            error: SdoError::Timeout {
                addr,
                timeout_s: self.timeout_s,
            },
            send: Some(abort_frame(addr, AbortCode::TIMED_OUT)),
        }
    }

    /// The next move after a response that is not an abort.
    fn step(&self, t: &mut Transfer, response: SdoResponse) -> Result<Next, SdoError> {
        let addr = t.addr;
        let refuse = |code| Err(SdoError::ClientAbort { addr, code });
        let check_object = |got: ObjectAddress| {
            if got == addr {
                Ok(())
            } else {
                Err(SdoError::WrongObject { addr, got })
            }
        };
        match (response, t.initiated, &mut t.kind) {
            (SdoResponse::InitiateDownload { addr: got }, false, Kind::Download { .. }) => {
                check_object(got)?;
                t.initiated = true;
                Ok(next_download(t))
            }
            (SdoResponse::DownloadSegment { toggle }, true, Kind::Download { .. }) => {
                if toggle != t.toggle {
                    return refuse(AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
                }
                t.toggle = !t.toggle;
                Ok(next_download(t))
            }
            (SdoResponse::InitiateUpload { addr: got, data }, false, Kind::Upload { size, .. }) => {
                check_object(got)?;
                t.initiated = true;
                match data {
                    InitiateData::Expedited(data) => {
                        Ok(Next::Done(ClientStep::Read(data.as_bytes().to_vec())))
                    }
                    InitiateData::ExpeditedUnsized(bytes) => {
                        Ok(Next::Done(ClientStep::Read(bytes.to_vec())))
                    }
                    InitiateData::Segmented { size: indicated } => {
                        if indicated.is_some_and(|s| u64::from(s) > self.max_upload as u64) {
                            return refuse(AbortCode::OUT_OF_MEMORY);
                        }
                        *size = indicated;
                        Ok(Next::Send(
                            SdoRequest::UploadSegment { toggle: false }.encode(),
                        ))
                    }
                }
            }
            (
                SdoResponse::UploadSegment { toggle, data, last },
                true,
                Kind::Upload { received, size },
            ) => {
                if toggle != t.toggle {
                    return refuse(AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
                }
                take_upload(&data, last, *size, received, self.max_upload)
                    .map_err(|code| SdoError::ClientAbort { addr, code })?;
                if last {
                    return Ok(Next::Done(ClientStep::Read(std::mem::take(received))));
                }
                t.toggle = !t.toggle;
                Ok(Next::Send(
                    SdoRequest::UploadSegment { toggle: t.toggle }.encode(),
                ))
            }
            _ => refuse(AbortCode::INVALID_COMMAND),
        }
    }
}

/// After the initiate response or a segment response of a download: the next segment,
/// or done once the expedited initiate or the last segment is acknowledged. `t.toggle` is
/// the toggle bit of the next segment.
fn next_download(t: &mut Transfer) -> Next {
    let Kind::Download {
        data,
        sent,
        segmented: true,
        last_sent: last_sent @ false,
    } = &mut t.kind
    else {
        return Next::Done(ClientStep::Written);
    };
    // The first segment goes out after the initiate response even for 0 bytes.
    let end = data.len().min(*sent + Segment::MAX);
    let segment = Segment::from_chunk(data.get(*sent..end).unwrap_or_default());
    *sent = end;
    *last_sent = end == data.len();
    Next::Send(
        SdoRequest::DownloadSegment {
            toggle: t.toggle,
            data: segment,
            last: *last_sent,
        }
        .encode(),
    )
}

/// Takes one upload segment into `received`, checking the limit and the indicated size.
fn take_upload(
    data: &Segment,
    last: bool,
    size: Option<u32>,
    received: &mut Vec<u8>,
    max_upload: usize,
) -> Result<(), AbortCode> {
    received.extend_from_slice(data.as_bytes());
    if received.len() > max_upload {
        return Err(AbortCode::OUT_OF_MEMORY);
    }
    if let Some(size) = size {
        let got = received.len() as u64;
        let size = u64::from(size);
        if got > size || (last && got < size) {
            return Err(AbortCode::LENGTH_MISMATCH);
        }
    }
    Ok(())
}
