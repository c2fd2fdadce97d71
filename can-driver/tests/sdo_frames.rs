//! The SDO frame codec against byte vectors derived by hand from CiA 301 v4.2 §7.2.4.3
//! (the command byte's bits are derived in a comment at each vector), the abort codes
//! against Table 22, and the COB-IDs against the predefined connection set.
#![allow(clippy::unwrap_used)]

use can_driver::NodeId;
use can_driver::sdo::{
    AbortCode, Expedited, InitiateData, ObjectAddress, SdoFrameError, SdoRequest, SdoResponse,
    Segment, request_cob_id, response_cob_id,
};

const HEARTBEAT_TIME: ObjectAddress = ObjectAddress::new(0x1017, 0x00);
const STATUSWORD: ObjectAddress = ObjectAddress::new(0x6041, 0x00);
const NAME: ObjectAddress = ObjectAddress::new(0x2000, 0x01);

fn expedited(data: &[u8]) -> InitiateData {
    InitiateData::Expedited(Expedited::new(data).unwrap())
}

fn segment(data: &[u8]) -> Segment {
    Segment::new(data).unwrap()
}

/// Encodes `request`, checks the bytes, and checks that they decode back to it.
fn request_is(request: SdoRequest, bytes: [u8; 8]) {
    assert_eq!(request.encode(), bytes, "{request:?}");
    assert_eq!(SdoRequest::decode(&bytes), Ok(request));
}

fn response_is(response: SdoResponse, bytes: [u8; 8]) {
    assert_eq!(response.encode(), bytes, "{response:?}");
    assert_eq!(SdoResponse::decode(&bytes), Ok(response));
}

#[test]
fn expedited_download_of_a_u32_and_its_response() {
    // ccs = 1 (bits 7-5 = 001 → 0x20), n = 0 (4 data bytes), e = 1 (0x02), s = 1 (0x01):
    // 0x23. Index 0x1017 little-endian 17 10, subindex 00, data 0x12345678 LE.
    request_is(
        SdoRequest::InitiateDownload {
            addr: HEARTBEAT_TIME,
            data: expedited(&0x1234_5678u32.to_le_bytes()),
        },
        [0x23, 0x17, 0x10, 0x00, 0x78, 0x56, 0x34, 0x12],
    );
    // scs = 3 (011 → 0x60), the other bits x = 0; bytes 4-7 reserved (0).
    response_is(
        SdoResponse::InitiateDownload {
            addr: HEARTBEAT_TIME,
        },
        [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0],
    );
}

#[test]
fn expedited_downloads_of_one_to_three_bytes_carry_n() {
    // 0x20 | n<<2 | e | s with n = 4 - length: 3 bytes n=1 → 0x27, 2 bytes n=2 → 0x2B,
    // 1 byte n=3 → 0x2F. The unused data bytes are 0.
    let cases: [(&[u8], [u8; 8]); 3] = [
        (
            &[0xAA, 0xBB, 0xCC],
            [0x27, 0x17, 0x10, 0x00, 0xAA, 0xBB, 0xCC, 0],
        ),
        (&[0xE8, 0x03], [0x2B, 0x17, 0x10, 0x00, 0xE8, 0x03, 0, 0]),
        (&[0x01], [0x2F, 0x17, 0x10, 0x00, 0x01, 0, 0, 0]),
    ];
    for (data, bytes) in cases {
        request_is(
            SdoRequest::InitiateDownload {
                addr: HEARTBEAT_TIME,
                data: expedited(data),
            },
            bytes,
        );
    }
    // e = 1, s = 0: 0x22, all four bytes as sent.
    request_is(
        SdoRequest::InitiateDownload {
            addr: HEARTBEAT_TIME,
            data: InitiateData::ExpeditedUnsized([1, 2, 3, 4]),
        },
        [0x22, 0x17, 0x10, 0x00, 1, 2, 3, 4],
    );
}

#[test]
fn expedited_upload_of_two_bytes() {
    // Request: ccs = 2 (010 → 0x40), the rest x = 0.
    request_is(
        SdoRequest::InitiateUpload { addr: STATUSWORD },
        [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0],
    );
    // Response: scs = 2 (0x40), n = 2 (bits 3-2 = 10 → 0x08), e = 1 (0x02), s = 1 (0x01):
    // 0x4B; statusword 0x0237 little-endian 37 02, bytes 6-7 unused.
    response_is(
        SdoResponse::InitiateUpload {
            addr: STATUSWORD,
            data: expedited(&[0x37, 0x02]),
        },
        [0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0],
    );
    // Four bytes: n = 0 → 0x43.
    response_is(
        SdoResponse::InitiateUpload {
            addr: STATUSWORD,
            data: expedited(&[1, 2, 3, 4]),
        },
        [0x43, 0x41, 0x60, 0x00, 1, 2, 3, 4],
    );
}

#[test]
fn segmented_upload_of_eleven_bytes() {
    // Initiate response: scs = 2 (0x40), e = 0, s = 1 (0x01): 0x41; size 11 = 0x0B LE.
    response_is(
        SdoResponse::InitiateUpload {
            addr: NAME,
            data: InitiateData::Segmented { size: Some(11) },
        },
        [0x41, 0x00, 0x20, 0x01, 0x0B, 0, 0, 0],
    );
    // Segment requests: ccs = 3 (011 → 0x60), t = 0 → 0x60, t = 1 (bit 4, 0x10) → 0x70.
    request_is(
        SdoRequest::UploadSegment { toggle: false },
        [0x60, 0, 0, 0, 0, 0, 0, 0],
    );
    request_is(
        SdoRequest::UploadSegment { toggle: true },
        [0x70, 0, 0, 0, 0, 0, 0, 0],
    );
    // First segment: scs = 0, t = 0, n = 0 (7 bytes), c = 0: 0x00, "flexsta".
    response_is(
        SdoResponse::UploadSegment {
            toggle: false,
            data: segment(b"flexsta"),
            last: false,
        },
        [0x00, b'f', b'l', b'e', b'x', b's', b't', b'a'],
    );
    // Second and last: t = 1 (0x10), n = 3 (7 - 4 bytes; bits 3-1 = 011 → 0x06), c = 1:
    // 0x17, "ge-1" and three unused bytes.
    response_is(
        SdoResponse::UploadSegment {
            toggle: true,
            data: segment(b"ge-1"),
            last: true,
        },
        [0x17, b'g', b'e', b'-', b'1', 0, 0, 0],
    );
}

#[test]
fn segmented_download_of_eleven_bytes() {
    // Initiate: ccs = 1 (0x20), e = 0, s = 1: 0x21, size 11. Without size (s = 0): 0x20.
    request_is(
        SdoRequest::InitiateDownload {
            addr: NAME,
            data: InitiateData::Segmented { size: Some(11) },
        },
        [0x21, 0x00, 0x20, 0x01, 0x0B, 0, 0, 0],
    );
    request_is(
        SdoRequest::InitiateDownload {
            addr: NAME,
            data: InitiateData::Segmented { size: None },
        },
        [0x20, 0x00, 0x20, 0x01, 0, 0, 0, 0],
    );
    // Segments: ccs = 0, so the same bits as the upload segment responses: 0x00 and 0x17.
    request_is(
        SdoRequest::DownloadSegment {
            toggle: false,
            data: segment(b"flexsta"),
            last: false,
        },
        [0x00, b'f', b'l', b'e', b'x', b's', b't', b'a'],
    );
    request_is(
        SdoRequest::DownloadSegment {
            toggle: true,
            data: segment(b"ge-1"),
            last: true,
        },
        [0x17, b'g', b'e', b'-', b'1', 0, 0, 0],
    );
    // Responses: scs = 1 (001 → 0x20), t = 0 → 0x20, t = 1 → 0x30.
    response_is(
        SdoResponse::DownloadSegment { toggle: false },
        [0x20, 0, 0, 0, 0, 0, 0, 0],
    );
    response_is(
        SdoResponse::DownloadSegment { toggle: true },
        [0x30, 0, 0, 0, 0, 0, 0, 0],
    );
    // An empty last segment: n = 7 (bits 3-1 = 111 → 0x0E), c = 1, t = 0: 0x0F.
    request_is(
        SdoRequest::DownloadSegment {
            toggle: false,
            data: segment(&[]),
            last: true,
        },
        [0x0F, 0, 0, 0, 0, 0, 0, 0],
    );
}

#[test]
fn abort_in_both_directions() {
    // cs = 4 (100 → 0x80); index 0x2001 LE 01 20, sub 03; code 0x06020000 LE 00 00 02 06.
    let bytes = [0x80, 0x01, 0x20, 0x03, 0x00, 0x00, 0x02, 0x06];
    let addr = ObjectAddress::new(0x2001, 0x03);
    request_is(
        SdoRequest::Abort {
            addr,
            code: AbortCode::NO_OBJECT,
        },
        bytes,
    );
    response_is(
        SdoResponse::Abort {
            addr,
            code: AbortCode::NO_OBJECT,
        },
        bytes,
    );
    assert_eq!(
        can_driver::sdo::abort_frame(addr, AbortCode::NO_OBJECT),
        bytes
    );
    // An unknown code is kept as it came.
    let odd = [0x80, 0x01, 0x20, 0x03, 0x78, 0x56, 0x34, 0x12];
    assert_eq!(
        SdoResponse::decode(&odd),
        Ok(SdoResponse::Abort {
            addr,
            code: AbortCode(0x1234_5678)
        })
    );
}

#[test]
fn the_same_specifier_is_a_different_frame_in_each_direction() {
    // 0x60: ccs 3 = upload segment request; scs 3 = initiate download response.
    let bytes = [0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0];
    assert_eq!(
        SdoRequest::decode(&bytes),
        Ok(SdoRequest::UploadSegment { toggle: false })
    );
    assert_eq!(
        SdoResponse::decode(&bytes),
        Ok(SdoResponse::InitiateDownload {
            addr: HEARTBEAT_TIME
        })
    );
}

#[test]
fn only_eight_byte_frames_are_read() {
    let frame = [0x40, 0x41, 0x60, 0x00, 0, 0, 0, 0, 0];
    for len in [0, 1, 4, 7, 9] {
        let expected = SdoFrameError::WrongLength { len, expected: 8 };
        assert_eq!(SdoRequest::decode(&frame[..len]), Err(expected), "{len}");
        assert_eq!(SdoResponse::decode(&frame[..len]), Err(expected), "{len}");
    }
    assert!(SdoRequest::decode(&frame[..8]).is_ok());
    assert!(SdoResponse::decode(&frame[..8]).is_ok());
}

#[test]
fn command_specifiers_five_to_seven_are_refused_and_zero_to_four_read() {
    // 5 and 6 are block transfer (not implemented), 7 is undefined. Byte 0 = cs << 5.
    for cs in 0u8..8 {
        let byte = cs << 5;
        let bytes = [byte, 0, 0, 0, 0, 0, 0, 0];
        if cs <= 4 {
            assert!(SdoRequest::decode(&bytes).is_ok(), "ccs {cs}");
            assert!(SdoResponse::decode(&bytes).is_ok(), "scs {cs}");
        } else {
            assert_eq!(
                SdoRequest::decode(&bytes),
                Err(SdoFrameError::UnknownRequest { byte, ccs: cs })
            );
            assert_eq!(
                SdoResponse::decode(&bytes),
                Err(SdoFrameError::UnknownResponse { byte, scs: cs })
            );
            assert_eq!(
                SdoRequest::decode(&bytes).unwrap_err().abort_code(),
                AbortCode::INVALID_COMMAND
            );
        }
    }
}

#[test]
fn reserved_bits_and_bytes_are_ignored_on_receive() {
    // Initiate download response 0x60 with x bits 4-0 set (0x7F) and bytes 4-7 set.
    assert_eq!(
        SdoResponse::decode(&[0x7F, 0x17, 0x10, 0x00, 0xFF, 0xFF, 0xFF, 0xFF]),
        Ok(SdoResponse::InitiateDownload {
            addr: HEARTBEAT_TIME
        })
    );
    // Upload segment request 0x70 (t = 1) with bits 3-0 set: 0x7F; bytes 1-7 set.
    assert_eq!(
        SdoRequest::decode(&[0x7F, 1, 2, 3, 4, 5, 6, 7]),
        Ok(SdoRequest::UploadSegment { toggle: true })
    );
    // Expedited 2 bytes (0x4B) with junk in the unused bytes 6-7: the data are 2 bytes.
    assert_eq!(
        SdoResponse::decode(&[0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0xEE, 0xEE]),
        Ok(SdoResponse::InitiateUpload {
            addr: STATUSWORD,
            data: expedited(&[0x37, 0x02]),
        })
    );
    // A last segment with n = 3 (0x17) and junk past its 4 data bytes.
    assert_eq!(
        SdoRequest::decode(&[0x17, b'g', b'e', b'-', b'1', 9, 9, 9]),
        Ok(SdoRequest::DownloadSegment {
            toggle: true,
            data: segment(b"ge-1"),
            last: true,
        })
    );
    // Segmented without size (0x20) with junk in bytes 4-7 and in bit 4 and n (0x3C).
    assert_eq!(
        SdoRequest::decode(&[0x3C, 0x00, 0x20, 0x01, 1, 2, 3, 4]),
        Ok(SdoRequest::InitiateDownload {
            addr: NAME,
            data: InitiateData::Segmented { size: None },
        })
    );
}

#[test]
fn expedited_data_take_one_to_four_bytes_and_segments_up_to_seven() {
    let bytes = [0u8; 9];
    assert_eq!(
        Expedited::new(&bytes[..0]),
        Err(SdoFrameError::ExpeditedLength { len: 0, max: 4 })
    );
    assert_eq!(Expedited::new(&bytes[..1]).unwrap().as_bytes().len(), 1);
    assert_eq!(Expedited::new(&bytes[..4]).unwrap().as_bytes().len(), 4);
    assert_eq!(
        Expedited::new(&bytes[..5]),
        Err(SdoFrameError::ExpeditedLength { len: 5, max: 4 })
    );
    assert_eq!(Segment::new(&bytes[..0]).unwrap().as_bytes().len(), 0);
    assert_eq!(Segment::new(&bytes[..7]).unwrap().as_bytes().len(), 7);
    assert_eq!(
        Segment::new(&bytes[..8]),
        Err(SdoFrameError::SegmentLength { len: 8, max: 7 })
    );
}

#[test]
fn object_addresses_print_as_index_colon_subindex() {
    assert_eq!(ObjectAddress::new(0x6064, 0).to_string(), "0x6064:00");
    assert_eq!(ObjectAddress::new(0x2001, 3).to_string(), "0x2001:03");
    assert_eq!(ObjectAddress::new(0x1A0F, 0xFE).to_string(), "0x1A0F:FE");
    assert_eq!(
        ObjectAddress::from_frame(&[0x40, 0x64, 0x60, 0x00]),
        Some(ObjectAddress::new(0x6064, 0))
    );
    assert_eq!(ObjectAddress::from_frame(&[0x40, 0x64, 0x60]), None);
}

#[test]
fn cob_ids_are_0x600_and_0x580_plus_the_node() {
    let first = NodeId::new(1).unwrap();
    let last = NodeId::new(127).unwrap();
    assert_eq!(request_cob_id(first), 0x601);
    assert_eq!(response_cob_id(first), 0x581);
    assert_eq!(request_cob_id(last), 0x67F);
    assert_eq!(response_cob_id(last), 0x5FF);
}

/// CiA 301 v4.2 Table 22, transcribed: code and meaning.
const TABLE_22: [(u32, &str); 31] = [
    (0x0503_0000, "Toggle bit not alternated."),
    (0x0504_0000, "SDO protocol timed out."),
    (
        0x0504_0001,
        "Client/server command specifier not valid or unknown.",
    ),
    (0x0504_0002, "Invalid block size (block mode only)."),
    (0x0504_0003, "Invalid sequence number (block mode only)."),
    (0x0504_0004, "CRC error (block mode only)."),
    (0x0504_0005, "Out of memory."),
    (0x0601_0000, "Unsupported access to an object."),
    (0x0601_0001, "Attempt to read a write only object."),
    (0x0601_0002, "Attempt to write a read only object."),
    (
        0x0602_0000,
        "Object does not exist in the object dictionary.",
    ),
    (0x0604_0041, "Object cannot be mapped to the PDO."),
    (
        0x0604_0042,
        "The number and length of the objects to be mapped would exceed PDO length.",
    ),
    (0x0604_0043, "General parameter incompatibility reason."),
    (
        0x0604_0047,
        "General internal incompatibility in the device.",
    ),
    (0x0606_0000, "Access failed due to a hardware error."),
    (
        0x0607_0010,
        "Data type does not match, length of service parameter does not match.",
    ),
    (
        0x0607_0012,
        "Data type does not match, length of service parameter too high.",
    ),
    (
        0x0607_0013,
        "Data type does not match, length of service parameter too low.",
    ),
    (0x0609_0011, "Sub-index does not exist."),
    (0x0609_0030, "Invalid value for parameter (download only)."),
    (
        0x0609_0031,
        "Value of parameter written too high (download only).",
    ),
    (
        0x0609_0032,
        "Value of parameter written too low (download only).",
    ),
    (0x0609_0036, "Maximum value is less than minimum value."),
    (0x060A_0023, "Resource not available: SDO connection."),
    (0x0800_0000, "General error."),
    (
        0x0800_0020,
        "Data cannot be transferred or stored to the application.",
    ),
    (
        0x0800_0021,
        "Data cannot be transferred or stored to the application because of local control.",
    ),
    (
        0x0800_0022,
        "Data cannot be transferred or stored to the application because of the present device state.",
    ),
    (
        0x0800_0023,
        "Object dictionary dynamic generation fails or no object dictionary is present.",
    ),
    (0x0800_0024, "No data available."),
];

#[test]
fn every_abort_code_of_table_22_has_the_standards_meaning() {
    for ((code, text), named) in TABLE_22.iter().zip(AbortCode::ALL) {
        assert_eq!(named.get(), *code);
        assert!(named.is_standard(), "{named}");
        // The standard's text with its first letter in lower case and no full stop.
        let mut expected = text.trim_end_matches('.').to_string();
        if !expected.starts_with("SDO") && !expected.starts_with("CRC") {
            expected[..1].make_ascii_lowercase();
        }
        assert_eq!(named.meaning(), expected, "{named}");
    }
    // The named constants are the table's codes.
    assert_eq!(AbortCode::TOGGLE_BIT_NOT_ALTERNATED, AbortCode(0x0503_0000));
    assert_eq!(AbortCode::TIMED_OUT, AbortCode(0x0504_0000));
    assert_eq!(AbortCode::INVALID_COMMAND, AbortCode(0x0504_0001));
    assert_eq!(AbortCode::NO_OBJECT, AbortCode(0x0602_0000));
    assert_eq!(AbortCode::LENGTH_MISMATCH, AbortCode(0x0607_0010));
    assert_eq!(AbortCode::LENGTH_TOO_HIGH, AbortCode(0x0607_0012));
    assert_eq!(AbortCode::LENGTH_TOO_LOW, AbortCode(0x0607_0013));
    assert_eq!(AbortCode::NO_DATA, AbortCode(0x0800_0024));
}

#[test]
fn a_code_outside_table_22_is_kept_and_said_to_be_undefined() {
    // Neighbours of standard codes: one below the first, one above the last, and a gap.
    for raw in [0x0502_FFFF, 0x0800_0025, 0x0607_0011, 0, u32::MAX] {
        let code = AbortCode(raw);
        assert!(!code.is_standard(), "{code}");
        assert_eq!(code.meaning(), "abort code not defined by CiA 301");
        assert_eq!(code.get(), raw);
    }
    assert_eq!(AbortCode::NO_OBJECT.to_string(), "0x06020000");
    assert_eq!(AbortCode(0x0A).to_string(), "0x0000000A");
}
