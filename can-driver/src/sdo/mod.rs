//! The CANopen SDO protocol (CiA 301 v4.2 §7.2.4): expedited and segmented transfers.
//! Block transfer (§7.2.4.3, ccs/scs 5 and 6) is not implemented: a server answers it with
//! abort `0x05040001`.
//!
//! Sans-IO: [`SdoServer`] and [`SdoClient`] take frames and the time in seconds as
//! arguments and return the frames to send; they own no socket and read no clock.
//! [`SdoRequest`] and [`SdoResponse`] are the frames as types.
//!
//! # COB-IDs (the predefined connection set of CiA 301)
//!
//! | COB-ID                       | Direction       | Frames        |
//! |------------------------------|-----------------|---------------|
//! | `0x600 + node` ([`REQUEST_BASE`])  | client → server | [`SdoRequest`]  |
//! | `0x580 + node` ([`RESPONSE_BASE`]) | server → client | [`SdoResponse`] |
//!
//! # Frames (§7.2.4.3)
//!
//! Every SDO frame has 8 data bytes; any other length is refused
//! ([`SdoFrameError::WrongLength`]). Byte 0 is the command byte; in the frames that name an
//! object, bytes 1–2 are its index (`u16` little-endian) and byte 3 its subindex
//! ([`ObjectAddress`]). Bits and bytes marked *x* / *reserved* are sent as 0 and, as CiA 301
//! requires, ignored on receive (a frame is never refused for them).
//!
//! Command byte fields: *ccs* client command specifier, *scs* server command specifier
//! (bits 7–5); *t* toggle bit (alternates per segment, 0 in the first one); *n* number of
//! bytes at the end of the data that carry no data; *e* 1 = expedited transfer; *s* 1 = size
//! indicated; *c* 1 = this is the last segment.
//!
//! | Frame (direction)                         | bit 7–5  | bit 4 | bit 3–2 | bit 1 | bit 0 | Bytes 1–3 | Bytes 4–7 |
//! |-------------------------------------------|----------|-------|---------|-------|-------|-----------|-----------|
//! | initiate download request (c → s)         | ccs = 1  | x     | n       | e     | s     | object    | data (e = 1), size `u32` LE (e = 0, s = 1), reserved (e = 0, s = 0) |
//! | initiate download response (s → c)        | scs = 3  | x     | x       | x     | x     | object    | reserved  |
//! | initiate upload request (c → s)           | ccs = 2  | x     | x       | x     | x     | object    | reserved  |
//! | initiate upload response (s → c)          | scs = 2  | x     | n       | e     | s     | object    | as in the download request |
//! | abort transfer (either)                   | cs = 4   | x     | x       | x     | x     | object    | abort code `u32` LE ([`AbortCode`]) |
//!
//! In an initiate frame *n* counts the bytes of 4–7 without data and is valid only when
//! e = 1 and s = 1: the data are bytes 4 ..= 7 − n (1 to 4 bytes). With e = 1, s = 0 the
//! size is not indicated: all four bytes are sent and the object's own length decides.
//!
//! | Frame (direction)                         | bit 7–5  | bit 4 | bit 3–1 | bit 0 | Bytes 1–7 |
//! |-------------------------------------------|----------|-------|---------|-------|-----------|
//! | download segment request (c → s)          | ccs = 0  | t     | n       | c     | data: bytes 1 ..= 7 − n (0 to 7 bytes) |
//! | download segment response (s → c)         | scs = 1  | t     | x       | x     | reserved  |
//! | upload segment request (c → s)            | ccs = 3  | t     | x       | x     | reserved  |
//! | upload segment response (s → c)           | scs = 0  | t     | n       | c     | data: bytes 1 ..= 7 − n |
//!
//! The command byte of each frame, for reference: initiate download request `0x20 | n<<2 |
//! e<<1 | s` (4 bytes expedited `0x23`, 2 bytes `0x2B`, segmented with size `0x21`); its
//! response `0x60`; initiate upload request `0x40`; its response `0x40 | n<<2 | e<<1 | s`;
//! download segment `t<<4 | n<<1 | c`, its response `0x20 | t<<4`; upload segment request
//! `0x60 | t<<4`, its response `t<<4 | n<<1 | c`; abort `0x80`. The same specifier value
//! means different frames in the two directions (ccs 3 is an upload segment request, scs 3
//! an initiate download response), so a frame is decoded as [`SdoRequest`] or as
//! [`SdoResponse`] by the COB-ID it came on.
//!
//! # Choices this crate makes where CiA 301 leaves them open
//!
//! * Zero bytes cannot be expedited (n has two bits: 1 to 4 bytes), so a transfer of 0 bytes
//!   is segmented: size 0, then one last segment with n = 7.
//! * Both sides keep one transfer at a time; [`SdoServer`] gives up a transfer in progress
//!   when a new initiate request arrives.

pub mod abort;
pub mod client;
pub mod server;

use std::fmt;

pub use abort::AbortCode;
pub use client::{ClientStep, SdoClient, SdoError};
pub use server::SdoServer;

use crate::ids::NodeId;

/// The data length of every SDO frame, bytes.
pub const FRAME_LEN: usize = 8;
/// COB-ID base of client → server frames (requests): `0x600 + node`.
pub const REQUEST_BASE: u16 = 0x600;
/// COB-ID base of server → client frames (responses): `0x580 + node`.
pub const RESPONSE_BASE: u16 = 0x580;

/// The COB-ID on which the SDO server of `node` receives requests: `0x600 + node`.
pub const fn request_cob_id(node: NodeId) -> u16 {
    REQUEST_BASE + node.get() as u16
}

/// The COB-ID on which the SDO server of `node` sends responses: `0x580 + node`.
pub const fn response_cob_id(node: NodeId) -> u16 {
    RESPONSE_BASE + node.get() as u16
}

/// Command specifier values (byte 0, bits 7–5).
mod cs {
    pub(super) const DOWNLOAD_SEGMENT_REQ: u8 = 0;
    pub(super) const INITIATE_DOWNLOAD_REQ: u8 = 1;
    pub(super) const INITIATE_UPLOAD_REQ: u8 = 2;
    pub(super) const UPLOAD_SEGMENT_REQ: u8 = 3;
    pub(super) const UPLOAD_SEGMENT_RESP: u8 = 0;
    pub(super) const DOWNLOAD_SEGMENT_RESP: u8 = 1;
    pub(super) const INITIATE_UPLOAD_RESP: u8 = 2;
    pub(super) const INITIATE_DOWNLOAD_RESP: u8 = 3;
    pub(super) const ABORT: u8 = 4;
}

/// Toggle bit *t* (byte 0, bit 4).
const TOGGLE_BIT: u8 = 0x10;
/// Expedited bit *e* of an initiate frame (byte 0, bit 1).
const EXPEDITED_BIT: u8 = 0x02;
/// Size-indicated bit *s* of an initiate frame (byte 0, bit 0).
const SIZE_BIT: u8 = 0x01;
/// Last-segment bit *c* of a segment frame (byte 0, bit 0).
const LAST_BIT: u8 = 0x01;

/// An object dictionary entry: index and subindex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct ObjectAddress {
    /// Index (frame bytes 1–2, little-endian).
    pub index: u16,
    /// Subindex (frame byte 3).
    pub sub: u8,
}

impl ObjectAddress {
    /// The entry `index:sub`.
    pub const fn new(index: u16, sub: u8) -> Self {
        Self { index, sub }
    }

    /// Bytes 1–3 of a frame, if it has them.
    pub fn from_frame(data: &[u8]) -> Option<Self> {
        match data {
            [_, lo, hi, sub, ..] => Some(Self::new(u16::from_le_bytes([*lo, *hi]), *sub)),
            _ => None,
        }
    }

    fn put(self, frame: &mut [u8; FRAME_LEN]) {
        frame[1..3].copy_from_slice(&self.index.to_le_bytes());
        frame[3] = self.sub;
    }
}

impl fmt::Display for ObjectAddress {
    /// `0x6064:00`: the index in four and the subindex in two hexadecimal digits.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "0x{:04X}:{:02X}", self.index, self.sub)
    }
}

/// The data of an expedited transfer: 1 to 4 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expedited {
    bytes: [u8; 4],
    len: u8,
}

impl Expedited {
    /// Most bytes an expedited transfer carries.
    pub const MAX: usize = 4;

    /// `data` as expedited data; refused unless it has 1 to 4 bytes.
    pub fn new(data: &[u8]) -> Result<Self, SdoFrameError> {
        if data.is_empty() || data.len() > Self::MAX {
            return Err(SdoFrameError::ExpeditedLength {
                len: data.len(),
                max: Self::MAX,
            });
        }
        let mut bytes = [0; 4];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            bytes,
            len: data.len() as u8,
        })
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }
}

/// The data of one segment: 0 to 7 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    bytes: [u8; 7],
    len: u8,
}

impl Segment {
    /// Most bytes a segment carries.
    pub const MAX: usize = 7;

    /// `data` as one segment; refused if it has more than 7 bytes.
    pub fn new(data: &[u8]) -> Result<Self, SdoFrameError> {
        if data.len() > Self::MAX {
            return Err(SdoFrameError::SegmentLength {
                len: data.len(),
                max: Self::MAX,
            });
        }
        let mut bytes = [0; 7];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Self {
            bytes,
            len: data.len() as u8,
        })
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// The first (up to) 7 bytes of `chunk` as a segment.
    fn from_chunk(chunk: &[u8]) -> Self {
        let len = chunk.len().min(Self::MAX);
        let mut bytes = [0; 7];
        bytes[..len].copy_from_slice(&chunk[..len]);
        Self {
            bytes,
            len: len as u8,
        }
    }
}

/// What an initiate download request or an initiate upload response carries in byte 0's
/// *n*, *e*, *s* bits and in bytes 4–7.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitiateData {
    /// e = 1, s = 1: expedited, 1 to 4 bytes, n = 4 − length.
    Expedited(Expedited),
    /// e = 1, s = 0: expedited, size not indicated; all four bytes as sent.
    ExpeditedUnsized([u8; 4]),
    /// e = 0: segmented; s = 1 with the size in bytes 4–7 (`Some`), s = 0 without (`None`).
    Segmented {
        /// The number of bytes the segments will carry, if indicated.
        size: Option<u32>,
    },
}

impl InitiateData {
    /// Writes bytes 4–7 and returns the n, e, s bits of byte 0.
    fn put(&self, frame: &mut [u8; FRAME_LEN]) -> u8 {
        match self {
            Self::Expedited(data) => {
                frame[4..4 + data.as_bytes().len()].copy_from_slice(data.as_bytes());
                let n = (Expedited::MAX - data.as_bytes().len()) as u8;
                n << 2 | EXPEDITED_BIT | SIZE_BIT
            }
            Self::ExpeditedUnsized(bytes) => {
                frame[4..8].copy_from_slice(bytes);
                EXPEDITED_BIT
            }
            Self::Segmented { size: Some(size) } => {
                frame[4..8].copy_from_slice(&size.to_le_bytes());
                SIZE_BIT
            }
            Self::Segmented { size: None } => 0,
        }
    }

    fn take(frame: &[u8; FRAME_LEN]) -> Self {
        let data = [frame[4], frame[5], frame[6], frame[7]];
        match (frame[0] & EXPEDITED_BIT != 0, frame[0] & SIZE_BIT != 0) {
            (true, true) => {
                let len = Expedited::MAX - usize::from(frame[0] >> 2 & 0x03);
                // The bytes past the data are reserved: left 0 (see `take_segment`).
                let mut bytes = [0; 4];
                bytes[..len].copy_from_slice(&data[..len]);
                Self::Expedited(Expedited {
                    bytes,
                    len: len as u8,
                })
            }
            (true, false) => Self::ExpeditedUnsized(data),
            (false, true) => Self::Segmented {
                size: Some(u32::from_le_bytes(data)),
            },
            (false, false) => Self::Segmented { size: None },
        }
    }
}

/// A frame from the SDO client to the server (COB-ID `0x600 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoRequest {
    /// ccs = 1: begin writing `addr`.
    InitiateDownload {
        /// The object.
        addr: ObjectAddress,
        /// Expedited data or the segmented transfer's size.
        data: InitiateData,
    },
    /// ccs = 0: one segment of a download.
    DownloadSegment {
        /// Toggle bit.
        toggle: bool,
        /// The segment's data.
        data: Segment,
        /// c: the last segment.
        last: bool,
    },
    /// ccs = 2: begin reading `addr`.
    InitiateUpload {
        /// The object.
        addr: ObjectAddress,
    },
    /// ccs = 3: ask for the next segment of an upload.
    UploadSegment {
        /// Toggle bit.
        toggle: bool,
    },
    /// cs = 4: the client ends the transfer.
    Abort {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// Why.
        code: AbortCode,
    },
}

/// A frame from the SDO server to the client (COB-ID `0x580 + node`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoResponse {
    /// scs = 3: the download of `addr` is accepted (expedited: done).
    InitiateDownload {
        /// The object.
        addr: ObjectAddress,
    },
    /// scs = 1: a download segment is accepted.
    DownloadSegment {
        /// Toggle bit, that of the request.
        toggle: bool,
    },
    /// scs = 2: the value of `addr` (expedited) or the size of the segmented upload.
    InitiateUpload {
        /// The object.
        addr: ObjectAddress,
        /// Expedited data or the segmented transfer's size.
        data: InitiateData,
    },
    /// scs = 0: one segment of an upload.
    UploadSegment {
        /// Toggle bit, that of the request.
        toggle: bool,
        /// The segment's data.
        data: Segment,
        /// c: the last segment.
        last: bool,
    },
    /// cs = 4: the server ends the transfer.
    Abort {
        /// The object of the transfer.
        addr: ObjectAddress,
        /// Why.
        code: AbortCode,
    },
}

/// Why an SDO frame could not be read, or its data could not be put in one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SdoFrameError {
    /// The frame does not have 8 data bytes.
    #[error("SDO frame of {len} bytes: every SDO frame has {expected}")]
    WrongLength {
        /// The frame's data length.
        len: usize,
        /// [`FRAME_LEN`].
        expected: usize,
    },
    /// A client command specifier (byte 0 bits 7–5) that is not an expedited or segmented
    /// request nor an abort: 5, 6 (block transfer) or 7.
    #[error(
        "SDO request with client command specifier {ccs} (byte 0 = 0x{byte:02X}): not valid or unknown"
    )]
    UnknownRequest {
        /// Byte 0.
        byte: u8,
        /// Its bits 7–5.
        ccs: u8,
    },
    /// A server command specifier that is not an expedited or segmented response nor an
    /// abort: 5, 6 (block transfer) or 7.
    #[error(
        "SDO response with server command specifier {scs} (byte 0 = 0x{byte:02X}): not valid or unknown"
    )]
    UnknownResponse {
        /// Byte 0.
        byte: u8,
        /// Its bits 7–5.
        scs: u8,
    },
    /// Expedited data must have 1 to 4 bytes.
    #[error("{len} bytes cannot be sent expedited: 1 to {max} bytes")]
    ExpeditedLength {
        /// The data's length.
        len: usize,
        /// [`Expedited::MAX`].
        max: usize,
    },
    /// A segment carries 0 to 7 bytes.
    #[error("{len} bytes do not fit one SDO segment: at most {max}")]
    SegmentLength {
        /// The data's length.
        len: usize,
        /// [`Segment::MAX`].
        max: usize,
    },
}

impl SdoFrameError {
    /// The abort code that answers a frame with this error: `0x05040001`, client/server
    /// command specifier not valid or unknown.
    pub const fn abort_code(&self) -> AbortCode {
        AbortCode::INVALID_COMMAND
    }
}

/// Checks the length and returns the 8 bytes.
fn frame8(data: &[u8]) -> Result<&[u8; FRAME_LEN], SdoFrameError> {
    data.try_into().map_err(|_| SdoFrameError::WrongLength {
        len: data.len(),
        expected: FRAME_LEN,
    })
}

fn put_segment(cs: u8, toggle: bool, data: &Segment, last: bool) -> [u8; FRAME_LEN] {
    let mut frame = [0; FRAME_LEN];
    let len = data.as_bytes().len();
    frame[1..1 + len].copy_from_slice(data.as_bytes());
    let n = (Segment::MAX - len) as u8;
    frame[0] = cs << 5 | toggle_bit(toggle) | n << 1 | if last { LAST_BIT } else { 0 };
    frame
}

/// The toggle, data and last bit of a segment frame.
fn take_segment(frame: &[u8; FRAME_LEN]) -> (bool, Segment, bool) {
    let len = Segment::MAX - usize::from(frame[0] >> 1 & 0x07);
    // The bytes past the data are reserved: left 0, so that equal segments compare equal.
    let mut bytes = [0; 7];
    bytes[..len].copy_from_slice(&frame[1..1 + len]);
    let data = Segment {
        bytes,
        len: len as u8,
    };
    (toggled(frame), data, frame[0] & LAST_BIT != 0)
}

fn put_header(cs: u8, flags: u8, addr: ObjectAddress) -> [u8; FRAME_LEN] {
    let mut frame = [0; FRAME_LEN];
    frame[0] = cs << 5 | flags;
    addr.put(&mut frame);
    frame
}

fn put_abort(addr: ObjectAddress, code: AbortCode) -> [u8; FRAME_LEN] {
    let mut frame = put_header(cs::ABORT, 0, addr);
    frame[4..8].copy_from_slice(&code.get().to_le_bytes());
    frame
}

fn put_initiate(cs: u8, addr: ObjectAddress, data: &InitiateData) -> [u8; FRAME_LEN] {
    let mut frame = put_header(cs, 0, addr);
    frame[0] |= data.put(&mut frame);
    frame
}

/// Bytes 1–3 of a frame already checked to be 8 bytes long.
fn addr_of(frame: &[u8; FRAME_LEN]) -> ObjectAddress {
    ObjectAddress::new(u16::from_le_bytes([frame[1], frame[2]]), frame[3])
}

fn code_of(frame: &[u8; FRAME_LEN]) -> AbortCode {
    AbortCode(u32::from_le_bytes([frame[4], frame[5], frame[6], frame[7]]))
}

fn toggled(frame: &[u8; FRAME_LEN]) -> bool {
    frame[0] & TOGGLE_BIT != 0
}

const fn toggle_bit(toggle: bool) -> u8 {
    if toggle { TOGGLE_BIT } else { 0 }
}

impl SdoRequest {
    /// The 8 data bytes of the frame.
    pub fn encode(&self) -> [u8; FRAME_LEN] {
        match self {
            Self::InitiateDownload { addr, data } => {
                put_initiate(cs::INITIATE_DOWNLOAD_REQ, *addr, data)
            }
            Self::DownloadSegment { toggle, data, last } => {
                put_segment(cs::DOWNLOAD_SEGMENT_REQ, *toggle, data, *last)
            }
            Self::InitiateUpload { addr } => put_header(cs::INITIATE_UPLOAD_REQ, 0, *addr),
            Self::UploadSegment { toggle } => put_header(
                cs::UPLOAD_SEGMENT_REQ,
                toggle_bit(*toggle),
                ObjectAddress::default(),
            ),
            Self::Abort { addr, code } => put_abort(*addr, *code),
        }
    }

    /// Reads a request frame. Refuses a length other than 8 and a ccs of 5, 6 or 7;
    /// reserved bits and bytes are ignored.
    pub fn decode(data: &[u8]) -> Result<Self, SdoFrameError> {
        let frame = frame8(data)?;
        Ok(match frame[0] >> 5 {
            cs::DOWNLOAD_SEGMENT_REQ => {
                let (toggle, data, last) = take_segment(frame);
                Self::DownloadSegment { toggle, data, last }
            }
            cs::INITIATE_DOWNLOAD_REQ => Self::InitiateDownload {
                addr: addr_of(frame),
                data: InitiateData::take(frame),
            },
            cs::INITIATE_UPLOAD_REQ => Self::InitiateUpload {
                addr: addr_of(frame),
            },
            cs::UPLOAD_SEGMENT_REQ => Self::UploadSegment {
                toggle: toggled(frame),
            },
            cs::ABORT => Self::Abort {
                addr: addr_of(frame),
                code: code_of(frame),
            },
            ccs => {
                return Err(SdoFrameError::UnknownRequest {
                    byte: frame[0],
                    ccs,
                });
            }
        })
    }
}

impl SdoResponse {
    /// The 8 data bytes of the frame.
    pub fn encode(&self) -> [u8; FRAME_LEN] {
        match self {
            Self::InitiateDownload { addr } => put_header(cs::INITIATE_DOWNLOAD_RESP, 0, *addr),
            Self::DownloadSegment { toggle } => put_header(
                cs::DOWNLOAD_SEGMENT_RESP,
                toggle_bit(*toggle),
                ObjectAddress::default(),
            ),
            Self::InitiateUpload { addr, data } => {
                put_initiate(cs::INITIATE_UPLOAD_RESP, *addr, data)
            }
            Self::UploadSegment { toggle, data, last } => {
                put_segment(cs::UPLOAD_SEGMENT_RESP, *toggle, data, *last)
            }
            Self::Abort { addr, code } => put_abort(*addr, *code),
        }
    }

    /// Reads a response frame. Refuses a length other than 8 and an scs of 5, 6 or 7;
    /// reserved bits and bytes are ignored.
    pub fn decode(data: &[u8]) -> Result<Self, SdoFrameError> {
        let frame = frame8(data)?;
        Ok(match frame[0] >> 5 {
            cs::UPLOAD_SEGMENT_RESP => {
                let (toggle, data, last) = take_segment(frame);
                Self::UploadSegment { toggle, data, last }
            }
            cs::DOWNLOAD_SEGMENT_RESP => Self::DownloadSegment {
                toggle: toggled(frame),
            },
            cs::INITIATE_UPLOAD_RESP => Self::InitiateUpload {
                addr: addr_of(frame),
                data: InitiateData::take(frame),
            },
            cs::INITIATE_DOWNLOAD_RESP => Self::InitiateDownload {
                addr: addr_of(frame),
            },
            cs::ABORT => Self::Abort {
                addr: addr_of(frame),
                code: code_of(frame),
            },
            scs => {
                return Err(SdoFrameError::UnknownResponse {
                    byte: frame[0],
                    scs,
                });
            }
        })
    }
}

/// The abort frame for `addr` with `code` (the same bytes in both directions).
pub fn abort_frame(addr: ObjectAddress, code: AbortCode) -> [u8; FRAME_LEN] {
    put_abort(addr, code)
}

/// The object dictionary as the SDO server sees it; the node implements it.
///
/// An `Err` is sent to the client as the abort code it holds, so it should be one of
/// CiA 301 Table 22 ([`AbortCode`]): `0x06020000` no such object, `0x06090011` no such
/// subindex, `0x06010001` / `0x06010002` write-only / read-only, `0x06070010` /
/// `0x06070012` / `0x06070013` a length the object does not take, `0x06090030` … for a
/// value out of range.
pub trait ObjectAccess {
    /// The value of `addr` as the bytes an upload carries (numbers little-endian).
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode>;

    /// Stores `data`, the whole value a download carried, in `addr`.
    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode>;

    /// Whether `addr` can be written, and its length in bytes if it is fixed (`None` for a
    /// variable-length object such as a string or a domain). Called before the data of a
    /// segmented download come in, so that a missing object or a wrong indicated size
    /// (`0x06070012` too high, `0x06070013` too low, which the server derives from the
    /// length) aborts at once, and to take the object's bytes out of an expedited download
    /// without size indicated. The default (`Ok(None)`) leaves every check to
    /// [`write`](Self::write).
    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        let _ = addr;
        Ok(None)
    }
}

/// A refused SDO configuration value.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SdoConfigError {
    /// The SDO timeout must be a finite number of seconds above 0.
    #[error("SDO timeout {timeout_s} s: must be finite and above 0 s")]
    Timeout {
        /// The value given, s.
        timeout_s: f64,
    },
}

/// Checks an SDO timeout, s.
fn check_timeout(timeout_s: f64) -> Result<f64, SdoConfigError> {
    if timeout_s.is_finite() && timeout_s > 0.0 {
        Ok(timeout_s)
    } else {
        Err(SdoConfigError::Timeout { timeout_s })
    }
}
