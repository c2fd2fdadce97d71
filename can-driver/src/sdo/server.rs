//! The SDO server (CiA 301 §7.2.4): answers the requests of one client from an
//! [`ObjectAccess`], one transfer at a time.
//!
//! | Request                          | Answer                                                       |
//! |----------------------------------|--------------------------------------------------------------|
//! | initiate download, expedited     | [`ObjectAccess::write`]; initiate download response, or abort with its code |
//! | initiate download, segmented     | [`ObjectAccess::size_of`] and the size checks; initiate download response, the transfer begins |
//! | download segment                 | toggle and length checks; download segment response; the last one writes |
//! | initiate upload                  | [`ObjectAccess::read`]; 1–4 bytes expedited, else segmented with the size |
//! | upload segment                   | toggle check; the next 7 (or fewer, last) bytes              |
//! | abort                            | the transfer ends; no answer                                 |
//! | a frame that does not decode     | abort `0x05040001`                                           |
//!
//! A new initiate request gives up the transfer in progress (the client has started
//! again). Every refusal ends the transfer in progress.
//!
//! # The abort codes the server sends of its own accord
//!
//! [`SdoServer::OWN_ABORT_CODES`]; every other code it sends comes from the
//! [`ObjectAccess`].
//!
//! | Code         | When                                                                    |
//! |--------------|-------------------------------------------------------------------------|
//! | `0x05030000` | a segment request whose toggle bit is not the expected one              |
//! | `0x05040000` | no request for longer than the SDO timeout in a transfer ([`SdoServer::poll`]) |
//! | `0x05040001` | a frame that does not decode (length ≠ 8, ccs 5–7), a segment request with no transfer of its kind in progress |
//! | `0x05040005` | a segmented download larger than [`SdoServer::max_download`], or an upload over 2³² − 1 bytes |
//! | `0x06070010` | a segmented download whose segments carry more or fewer bytes than its indicated size |
//! | `0x06070012` | a segmented download whose indicated size is above the object's length ([`ObjectAccess::size_of`]) |
//! | `0x06070013` | … below it                                                              |
//!
//! The abort of a frame that does not decode names the object of the transfer in progress,
//! else bytes 1–3 of the frame if it has 4 bytes, else `0x0000:00`; that of a segment
//! request with no transfer names `0x0000:00`.

use super::{
    AbortCode, Expedited, FRAME_LEN, InitiateData, ObjectAccess, ObjectAddress, SdoConfigError,
    SdoRequest, SdoResponse, Segment, abort_frame, check_timeout,
};

/// A transfer in progress.
#[derive(Debug, Clone)]
struct Transfer {
    addr: ObjectAddress,
    /// The toggle bit the next segment request must carry.
    toggle: bool,
    /// Time of the last request of this transfer, s.
    last_s: f64,
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    Download {
        /// The indicated size, bytes.
        size: Option<u32>,
        received: Vec<u8>,
    },
    Upload {
        data: Vec<u8>,
        sent: usize,
    },
}

/// An SDO server: one transfer at a time, time from the caller.
#[derive(Debug, Clone)]
pub struct SdoServer {
    timeout_s: f64,
    max_download: usize,
    transfer: Option<Transfer>,
}

impl SdoServer {
    /// The largest segmented download accepted by default, bytes.
    pub const DEFAULT_MAX_DOWNLOAD: usize = 65_536;

    /// The abort codes the server sends of its own accord, ascending (table in the
    /// [module docs](self)).
    pub const OWN_ABORT_CODES: [AbortCode; 7] = [
        AbortCode::TOGGLE_BIT_NOT_ALTERNATED,
        AbortCode::TIMED_OUT,
        AbortCode::INVALID_COMMAND,
        AbortCode::OUT_OF_MEMORY,
        AbortCode::LENGTH_MISMATCH,
        AbortCode::LENGTH_TOO_HIGH,
        AbortCode::LENGTH_TOO_LOW,
    ];

    /// A server that aborts a transfer silent for longer than `timeout_s` (s, finite,
    /// above 0) and takes segmented downloads of up to [`Self::DEFAULT_MAX_DOWNLOAD`] bytes.
    pub fn new(timeout_s: f64) -> Result<Self, SdoConfigError> {
        Ok(Self {
            timeout_s: check_timeout(timeout_s)?,
            max_download: Self::DEFAULT_MAX_DOWNLOAD,
            transfer: None,
        })
    }

    /// The same server with another limit on segmented downloads, bytes.
    pub fn with_max_download(mut self, max_bytes: usize) -> Self {
        self.max_download = max_bytes;
        self
    }

    /// The SDO timeout, s.
    pub fn timeout_s(&self) -> f64 {
        self.timeout_s
    }

    /// The largest segmented download accepted, bytes.
    pub fn max_download(&self) -> usize {
        self.max_download
    }

    /// The object of the transfer in progress, if any.
    pub fn transfer(&self) -> Option<ObjectAddress> {
        self.transfer.as_ref().map(|t| t.addr)
    }

    /// Answers one request frame (the data of a frame received on `0x600 + node`) received
    /// at `now_s` (s, the caller's monotonic clock). Returns the frame to send on
    /// `0x580 + node`: a response or an abort; `None` only for the client's own abort.
    ///
    /// A segment request that arrives after the transfer has been silent for longer than
    /// the timeout is answered with abort `0x05040000`, as [`poll`](Self::poll) would have.
    pub fn on_request(
        &mut self,
        data: &[u8],
        now_s: f64,
        od: &mut impl ObjectAccess,
    ) -> Option<[u8; FRAME_LEN]> {
        let timed_out = self.expire(now_s);
        let request = match SdoRequest::decode(data) {
            Ok(request) => request,
            Err(e) => {
                let in_progress = timed_out.or(self.transfer.take().map(|t| t.addr));
                let addr = in_progress
                    .or(ObjectAddress::from_frame(data))
                    .unwrap_or_default();
                return Some(abort_frame(addr, e.abort_code()));
            }
        };
        match request {
            SdoRequest::Abort { .. } => {
                self.transfer = None;
                None
            }
            SdoRequest::InitiateDownload { addr, data } => {
                self.transfer = None;
                Some(self.initiate_download(addr, data, now_s, od))
            }
            SdoRequest::InitiateUpload { addr } => {
                self.transfer = None;
                Some(self.initiate_upload(addr, now_s, od))
            }
            SdoRequest::DownloadSegment { .. } | SdoRequest::UploadSegment { .. } => {
                Some(match timed_out {
                    Some(addr) => abort_frame(addr, AbortCode::TIMED_OUT),
                    None => self.segment(request, now_s, od),
                })
            }
        }
    }

    /// The abort frame (`0x05040000`, SDO protocol timed out) to send if the transfer in
    /// progress has had no request for longer than the timeout at `now_s` (s); the transfer
    /// then ends. `None` if there is no transfer or it is not late (exactly the timeout is
    /// not late).
    pub fn poll(&mut self, now_s: f64) -> Option<[u8; FRAME_LEN]> {
        self.expire(now_s)
            .map(|addr| abort_frame(addr, AbortCode::TIMED_OUT))
    }

    /// Ends a transfer silent for longer than the timeout; its object.
    fn expire(&mut self, now_s: f64) -> Option<ObjectAddress> {
        let transfer = self.transfer.as_ref()?;
        if now_s - transfer.last_s > self.timeout_s {
            let addr = transfer.addr;
            self.transfer = None;
            Some(addr)
        } else {
            None
        }
    }

    fn initiate_download(
        &mut self,
        addr: ObjectAddress,
        data: InitiateData,
        now_s: f64,
        od: &mut impl ObjectAccess,
    ) -> [u8; FRAME_LEN] {
        let written = match data {
            InitiateData::Expedited(data) => od.write(addr, data.as_bytes()),
            InitiateData::ExpeditedUnsized(bytes) => match od.size_of(addr) {
                Ok(Some(len)) if len <= bytes.len() => od.write(addr, &bytes[..len]),
                Ok(_) => od.write(addr, &bytes),
                Err(code) => Err(code),
            },
            InitiateData::Segmented { size } => {
                return match self.check_download(addr, size, od) {
                    Ok(()) => {
                        self.transfer = Some(Transfer {
                            addr,
                            toggle: false,
                            last_s: now_s,
                            kind: Kind::Download {
                                size,
                                received: Vec::new(),
                            },
                        });
                        SdoResponse::InitiateDownload { addr }.encode()
                    }
                    Err(code) => abort_frame(addr, code),
                };
            }
        };
        match written {
            Ok(()) => SdoResponse::InitiateDownload { addr }.encode(),
            Err(code) => abort_frame(addr, code),
        }
    }

    /// The checks before a segmented download of `size` bytes (if indicated) begins.
    fn check_download(
        &self,
        addr: ObjectAddress,
        size: Option<u32>,
        od: &mut impl ObjectAccess,
    ) -> Result<(), AbortCode> {
        let object_len = od.size_of(addr)?;
        let Some(size) = size else { return Ok(()) };
        // u32 → u64 is exact; usize ≤ 64 bits on every target Rust supports.
        let size = u64::from(size);
        if size > self.max_download as u64 {
            return Err(AbortCode::OUT_OF_MEMORY);
        }
        match object_len {
            Some(len) if size > len as u64 => Err(AbortCode::LENGTH_TOO_HIGH),
            Some(len) if size < len as u64 => Err(AbortCode::LENGTH_TOO_LOW),
            _ => Ok(()),
        }
    }

    fn initiate_upload(
        &mut self,
        addr: ObjectAddress,
        now_s: f64,
        od: &mut impl ObjectAccess,
    ) -> [u8; FRAME_LEN] {
        let value = match od.read(addr) {
            Ok(value) => value,
            Err(code) => return abort_frame(addr, code),
        };
        if let Ok(data) = Expedited::new(&value) {
            return SdoResponse::InitiateUpload {
                addr,
                data: InitiateData::Expedited(data),
            }
            .encode();
        }
        let Ok(size) = u32::try_from(value.len()) else {
            return abort_frame(addr, AbortCode::OUT_OF_MEMORY);
        };
        self.transfer = Some(Transfer {
            addr,
            toggle: false,
            last_s: now_s,
            kind: Kind::Upload {
                data: value,
                sent: 0,
            },
        });
        SdoResponse::InitiateUpload {
            addr,
            data: InitiateData::Segmented { size: Some(size) },
        }
        .encode()
    }

    /// A download or upload segment request (the transfer, if any, not timed out).
    fn segment(
        &mut self,
        request: SdoRequest,
        now_s: f64,
        od: &mut impl ObjectAccess,
    ) -> [u8; FRAME_LEN] {
        // Taken: every refusal below ends the transfer; a segment that continues it puts
        // it back.
        let Some(mut transfer) = self.transfer.take() else {
            return abort_frame(ObjectAddress::default(), AbortCode::INVALID_COMMAND);
        };
        let addr = transfer.addr;
        let expected = transfer.toggle;
        let step = match (request, &mut transfer.kind) {
            (
                SdoRequest::DownloadSegment { toggle, data, last },
                Kind::Download { size, received },
            ) => check_toggle(toggle, expected)
                .and_then(|()| take_download(&data, last, *size, received, self.max_download))
                .and_then(|done| {
                    if done {
                        od.write(addr, received)?;
                    }
                    Ok((SdoResponse::DownloadSegment { toggle }, done))
                }),
            (SdoRequest::UploadSegment { toggle }, Kind::Upload { data, sent }) => {
                check_toggle(toggle, expected).map(|()| next_upload(toggle, data, sent))
            }
            _ => Err(AbortCode::INVALID_COMMAND),
        };
        match step {
            Ok((response, done)) => {
                if !done {
                    transfer.toggle = !expected;
                    transfer.last_s = now_s;
                    self.transfer = Some(transfer);
                }
                response.encode()
            }
            Err(code) => abort_frame(addr, code),
        }
    }
}

fn check_toggle(toggle: bool, expected: bool) -> Result<(), AbortCode> {
    if toggle == expected {
        Ok(())
    } else {
        Err(AbortCode::TOGGLE_BIT_NOT_ALTERNATED)
    }
}

/// Takes one download segment into `received`; `Ok(true)` when the transfer is complete.
fn take_download(
    data: &Segment,
    last: bool,
    size: Option<u32>,
    received: &mut Vec<u8>,
    max_download: usize,
) -> Result<bool, AbortCode> {
    received.extend_from_slice(data.as_bytes());
    if received.len() > max_download {
        return Err(AbortCode::OUT_OF_MEMORY);
    }
    if let Some(size) = size {
        let got = received.len() as u64;
        let size = u64::from(size);
        if got > size || (last && got < size) {
            return Err(AbortCode::LENGTH_MISMATCH);
        }
    }
    Ok(last)
}

/// The next upload segment of `data` after `sent` bytes, and whether it is the last.
fn next_upload(toggle: bool, data: &[u8], sent: &mut usize) -> (SdoResponse, bool) {
    let end = data.len().min(*sent + Segment::MAX);
    let segment = Segment::from_chunk(data.get(*sent..end).unwrap_or_default());
    *sent = end;
    let last = end == data.len();
    (
        SdoResponse::UploadSegment {
            toggle,
            data: segment,
            last,
        },
        last,
    )
}
