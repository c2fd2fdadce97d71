//! The SDO server against the SDO client over every length 0..=40 in both directions, and
//! every abort path of both with its code (CiA 301 v4.2 Table 22) and the object it names.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod sdo_common;

use can_driver::sdo::{
    AbortCode, ClientStep, ObjectAddress, SdoClient, SdoConfigError, SdoError, SdoRequest,
    SdoResponse, SdoServer, abort_frame,
};
use sdo_common::*;

const TIMEOUT_S: f64 = 0.5;

fn pair() -> (SdoClient, SdoServer, Dictionary) {
    (
        SdoClient::new(TIMEOUT_S).unwrap(),
        SdoServer::new(TIMEOUT_S).unwrap(),
        dictionary(),
    )
}

/// Runs a transfer from its first request to its end; the client's last step and every
/// request sent.
fn run(
    client: &mut SdoClient,
    server: &mut SdoServer,
    od: &mut Dictionary,
    first: [u8; 8],
) -> (ClientStep, Vec<[u8; 8]>) {
    let mut requests = vec![first];
    loop {
        let request = *requests.last().unwrap();
        let response = server.on_request(&request, 0.0, od).expect("an answer");
        match client.on_response(&response, 0.0) {
            ClientStep::Send(next) => requests.push(next),
            end => return (end, requests),
        }
        assert!(requests.len() < 100, "runaway transfer");
    }
}

/// The request frames a transfer of `len` bytes takes: one expedited initiate for 1 to 4
/// bytes; otherwise the initiate and one segment per started 7 bytes, at least one
/// (CiA 301 §7.2.4.3: n has 2 bits in an initiate frame, 3 in a segment of 7 bytes).
fn requests_for(len: usize) -> usize {
    match len {
        1..=4 => 1,
        0 => 2,
        _ => 1 + len.div_ceil(7),
    }
}

fn pattern(len: usize) -> Vec<u8> {
    (0..len).map(|i| (i * 37 + 11) as u8).collect()
}

/// Checks the toggle bits of the segment requests: 0, 1, 0, ….
fn toggles_alternate(segments: &[[u8; 8]]) {
    for (i, frame) in segments.iter().enumerate() {
        assert_eq!(
            frame[0] & 0x10 != 0,
            i % 2 == 1,
            "segment {i}: {frame:02X?}"
        );
    }
}

#[test]
fn writes_of_every_length_up_to_40_bytes_arrive_whole() {
    for len in 0..=40 {
        let (mut client, mut server, mut od) = pair();
        let data = pattern(len);
        let first = client.start_write(DOMAIN, &data, 0.0).unwrap();
        let (end, requests) = run(&mut client, &mut server, &mut od, first);
        assert_eq!(end, ClientStep::Written, "{len} bytes");
        assert_eq!(od.entries[&DOMAIN].value, data, "{len} bytes");
        assert_eq!(od.writes, 1, "{len} bytes");
        assert_eq!(requests.len(), requests_for(len), "{len} bytes");
        // Byte 0 of the initiate: 1..=4 bytes expedited 0x23 | (4 - len) << 2; otherwise
        // segmented with size 0x21 and the size in bytes 4-7.
        match len {
            1..=4 => assert_eq!(requests[0][0], 0x23 | ((4 - len as u8) << 2)),
            _ => {
                assert_eq!(requests[0][0], 0x21);
                assert_eq!(requests[0][4..8], (len as u32).to_le_bytes());
            }
        }
        toggles_alternate(&requests[1..]);
        assert_eq!(server.transfer(), None);
        assert_eq!(client.transfer(), None);
    }
}

#[test]
fn reads_of_every_length_up_to_40_bytes_arrive_whole() {
    for len in 0..=40 {
        let (mut client, mut server, mut od) = pair();
        let data = pattern(len);
        od.entries.get_mut(&DOMAIN).unwrap().value = data.clone();
        let first = client.start_read(DOMAIN, 0.0).unwrap();
        let (end, requests) = run(&mut client, &mut server, &mut od, first);
        assert_eq!(end, ClientStep::Read(data), "{len} bytes");
        assert_eq!(requests.len(), requests_for(len), "{len} bytes");
        assert_eq!(requests[0], [0x40, 0x00, 0x20, 0x01, 0, 0, 0, 0]);
        // Upload segment requests: 0x60 then 0x70, alternating.
        toggles_alternate(&requests[1..]);
        assert_eq!(server.transfer(), None);
        assert_eq!(client.transfer(), None);
    }
}

#[test]
fn the_segmented_upload_of_the_device_name_frame_by_frame() {
    let (_, mut server, mut od) = pair();
    let mut ask = |frame: [u8; 8]| server.on_request(&frame, 0.0, &mut od).unwrap();
    // 0x41: scs 2, s = 1; size 11 (module docs of can_driver::sdo).
    assert_eq!(
        ask([0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0]),
        [0x41, 0x08, 0x10, 0x00, 11, 0, 0, 0]
    );
    // 0x00: t = 0, n = 0, c = 0; 0x17: t = 1, n = 3, c = 1.
    assert_eq!(ask([0x60, 0, 0, 0, 0, 0, 0, 0]), *b"\x00flexsta");
    assert_eq!(ask([0x70, 0, 0, 0, 0, 0, 0, 0]), *b"\x17ge-1\0\0\0");
}

fn abort_of(frame: [u8; 8]) -> (ObjectAddress, AbortCode) {
    match SdoResponse::decode(&frame) {
        Ok(SdoResponse::Abort { addr, code }) => (addr, code),
        other => panic!("not an abort: {other:?} from {frame:02X?}"),
    }
}

/// Begins a segmented download of `size` bytes to DOMAIN; the server's answer.
fn begin_download(server: &mut SdoServer, od: &mut Dictionary, size: u32) -> [u8; 8] {
    let mut first = [0x21, 0x00, 0x20, 0x01, 0, 0, 0, 0];
    first[4..].copy_from_slice(&size.to_le_bytes());
    server.on_request(&first, 0.0, od).unwrap()
}

#[test]
fn a_download_segment_with_the_wrong_toggle_aborts_and_drops_the_transfer() {
    let (_, mut server, mut od) = pair();
    assert_eq!(begin_download(&mut server, &mut od, 14)[0], 0x60);
    // The first segment must carry t = 0; 0x10 has t = 1.
    let answer = server.on_request(&[0x10, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0503_0000)));
    assert_eq!(server.transfer(), None);
    // The transfer is gone: a segment now has none to belong to.
    let answer = server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(
        abort_of(answer.unwrap()),
        (ObjectAddress::new(0, 0), AbortCode(0x0504_0001))
    );
    assert_eq!(od.writes, 0);
}

#[test]
fn the_second_download_segment_needs_toggle_one() {
    let (_, mut server, mut od) = pair();
    begin_download(&mut server, &mut od, 14);
    assert_eq!(
        server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od),
        Some([0x20, 0, 0, 0, 0, 0, 0, 0])
    );
    // t = 0 again (0x01: n = 0, c = 1): refused.
    let answer = server.on_request(&[0x01, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0503_0000)));
    assert_eq!(od.writes, 0);
}

#[test]
fn an_upload_segment_request_with_the_wrong_toggle_aborts() {
    let (_, mut server, mut od) = pair();
    server.on_request(&[0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0, &mut od);
    // The first upload segment request must be 0x60 (t = 0); 0x70 has t = 1.
    let answer = server.on_request(&[0x70, 0, 0, 0, 0, 0, 0, 0], 0.0, &mut od);
    assert_eq!(
        abort_of(answer.unwrap()),
        (DEVICE_NAME, AbortCode(0x0503_0000))
    );
    assert_eq!(server.transfer(), None);
}

#[test]
fn invalid_command_specifiers_get_0x05040001_with_the_frames_object() {
    let (_, mut server, mut od) = pair();
    // ccs 5 (0xA0, block upload), 6 (0xC0, block download), 7 (0xE0): 0x2001:03 in bytes 1-3.
    for byte in [0xA0, 0xC0, 0xE0, 0xFF] {
        let answer = server.on_request(&[byte, 0x01, 0x20, 0x03, 0, 0, 0, 0], 0.0, &mut od);
        assert_eq!(
            answer,
            Some([0x80, 0x01, 0x20, 0x03, 0x01, 0x00, 0x04, 0x05]),
            "{byte:02X}"
        );
    }
}

#[test]
fn frames_of_the_wrong_length_get_0x05040001_naming_what_they_can() {
    let (_, mut server, mut od) = pair();
    let long = [0x40, 0x01, 0x20, 0x03, 0, 0, 0, 0, 0];
    let none = ObjectAddress::new(0, 0);
    let addr = ObjectAddress::new(0x2001, 3);
    // Fewer than 4 bytes carry no object: 0x0000:00; from 4 bytes on, bytes 1-3.
    for (len, named) in [(0, none), (3, none), (4, addr), (7, addr), (9, addr)] {
        let answer = server.on_request(&long[..len], 0.0, &mut od);
        assert_eq!(
            abort_of(answer.unwrap()),
            (named, AbortCode(0x0504_0001)),
            "{len} bytes"
        );
    }
    // A malformed frame during a transfer ends it and names its object.
    begin_download(&mut server, &mut od, 14);
    let answer = server.on_request(&long[..3], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0504_0001)));
    assert_eq!(server.transfer(), None);
}

#[test]
fn a_segment_with_no_transfer_or_of_the_other_kind_gets_0x05040001() {
    let (_, mut server, mut od) = pair();
    for frame in [[0x00; 8], [0x60, 0, 0, 0, 0, 0, 0, 0]] {
        let answer = server.on_request(&frame, 0.0, &mut od);
        assert_eq!(
            abort_of(answer.unwrap()),
            (ObjectAddress::new(0, 0), AbortCode(0x0504_0001))
        );
    }
    // An upload segment request during a download: the download ends.
    begin_download(&mut server, &mut od, 14);
    let answer = server.on_request(&[0x60, 0, 0, 0, 0, 0, 0, 0], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0504_0001)));
    assert_eq!(server.transfer(), None);
    // A download segment during an upload.
    server.on_request(&[0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0, &mut od);
    let answer = server.on_request(&[0x00; 8], 0.0, &mut od);
    assert_eq!(
        abort_of(answer.unwrap()),
        (DEVICE_NAME, AbortCode(0x0504_0001))
    );
}

#[test]
fn downloads_of_the_wrong_length_get_the_objects_length_codes() {
    let (_, mut server, mut od) = pair();
    let word = |first: [u8; 8], server: &mut SdoServer, od: &mut Dictionary| {
        abort_of(server.on_request(&first, 0.0, od).unwrap()).1
    };
    // 0x2001:01 takes 4 bytes. Expedited 2 bytes (0x2B): too low, from the write.
    let too_low = word([0x2B, 0x01, 0x20, 0x01, 1, 2, 0, 0], &mut server, &mut od);
    assert_eq!(too_low, AbortCode(0x0607_0013));
    // Segmented with size 5 (0x21): too high; size 3: too low; from size_of, at once.
    let too_high = word([0x21, 0x01, 0x20, 0x01, 5, 0, 0, 0], &mut server, &mut od);
    assert_eq!(too_high, AbortCode(0x0607_0012));
    let too_low = word([0x21, 0x01, 0x20, 0x01, 3, 0, 0, 0], &mut server, &mut od);
    assert_eq!(too_low, AbortCode(0x0607_0013));
    assert_eq!(server.transfer(), None);
    // Size 4 exactly is taken.
    let taken = server.on_request(&[0x21, 0x01, 0x20, 0x01, 4, 0, 0, 0], 0.0, &mut od);
    assert_eq!(taken, Some([0x60, 0x01, 0x20, 0x01, 0, 0, 0, 0]));
    assert_eq!(od.writes, 0);
}

#[test]
fn segments_that_disagree_with_the_indicated_size_get_0x06070010() {
    let (_, mut server, mut od) = pair();
    // Size 10, but two full segments (14 bytes): refused at the overrun, 11 > 10.
    begin_download(&mut server, &mut od, 10);
    server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    let answer = server.on_request(&[0x10, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0607_0010)));
    // Size 10, one last segment of 7 (0x01: n = 0, c = 1): 7 < 10.
    begin_download(&mut server, &mut od, 10);
    let answer = server.on_request(&[0x01, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(abort_of(answer.unwrap()), (DOMAIN, AbortCode(0x0607_0010)));
    // Size 10, 7 then a last 3 (0x19: t = 1, n = 4, c = 1): exactly 10, written.
    begin_download(&mut server, &mut od, 10);
    server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    let answer = server.on_request(&[0x19, 8, 9, 10, 0, 0, 0, 0], 0.0, &mut od);
    assert_eq!(answer, Some([0x30, 0, 0, 0, 0, 0, 0, 0]));
    assert_eq!(od.entries[&DOMAIN].value, (1..=10).collect::<Vec<u8>>());
    assert_eq!(od.writes, 1);
}

#[test]
fn an_expedited_download_without_size_takes_the_objects_length() {
    let (_, mut server, mut od) = pair();
    // 0x22: e = 1, s = 0. 0x1017:00 is UNSIGNED16: bytes 4-5 are its value.
    let answer = server.on_request(
        &[0x22, 0x17, 0x10, 0x00, 0xF4, 0x01, 0xAA, 0xBB],
        0.0,
        &mut od,
    );
    assert_eq!(answer, Some([0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]));
    assert_eq!(od.entries[&HEARTBEAT_TIME].value, [0xF4, 0x01]);
    // A DOMAIN (no fixed length) takes all four bytes.
    server.on_request(&[0x22, 0x00, 0x20, 0x01, 1, 2, 3, 4], 0.0, &mut od);
    assert_eq!(od.entries[&DOMAIN].value, [1, 2, 3, 4]);
}

#[test]
fn downloads_over_the_limit_get_0x05040005() {
    let mut od = dictionary();
    let mut server = SdoServer::new(TIMEOUT_S).unwrap().with_max_download(14);
    assert_eq!(server.max_download(), 14);
    // Indicated 15 > 14: refused at once; 14 is taken.
    assert_eq!(
        abort_of(begin_download(&mut server, &mut od, 15)),
        (DOMAIN, AbortCode(0x0504_0005))
    );
    assert_eq!(begin_download(&mut server, &mut od, 14)[0], 0x60);
    // Without size (0x20): the 15th byte is refused, after 14 that fit.
    server.on_request(&[0x20, 0x00, 0x20, 0x01, 0, 0, 0, 0], 0.0, &mut od);
    server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    let fits = server.on_request(&[0x10, 1, 2, 3, 4, 5, 6, 7], 0.0, &mut od);
    assert_eq!(fits, Some([0x30, 0, 0, 0, 0, 0, 0, 0]));
    // 0x0D: t = 0, n = 6 (one byte), c = 1.
    let over = server.on_request(&[0x0D, 1, 0, 0, 0, 0, 0, 0], 0.0, &mut od);
    assert_eq!(abort_of(over.unwrap()), (DOMAIN, AbortCode(0x0504_0005)));
    assert_eq!(od.writes, 0);
}

#[test]
fn the_object_dictionarys_refusals_are_sent_as_they_are() {
    let (_, mut server, mut od) = pair();
    let mut ask = |frame: [u8; 8]| abort_of(server.on_request(&frame, 0.0, &mut od).unwrap());
    // Upload of a missing object, of a write-only one; download to a read-only one.
    let missing = ObjectAddress::new(0x2001, 3);
    assert_eq!(
        ask([0x40, 0x01, 0x20, 0x03, 0, 0, 0, 0]),
        (missing, AbortCode(0x0602_0000))
    );
    assert_eq!(
        ask([0x40, 0x02, 0x20, 0x00, 0, 0, 0, 0]),
        (WRITE_ONLY, AbortCode(0x0601_0001))
    );
    assert_eq!(
        ask([0x21, 0x08, 0x10, 0x00, 1, 0, 0, 0]),
        (DEVICE_NAME, AbortCode(0x0601_0002))
    );
    assert_eq!(
        ask([0x2F, 0x08, 0x10, 0x00, 1, 0, 0, 0]),
        (DEVICE_NAME, AbortCode(0x0601_0002))
    );
}

#[test]
fn a_transfer_silent_for_longer_than_the_timeout_is_aborted_by_poll() {
    let (_, mut server, mut od) = pair();
    assert_eq!(server.timeout_s(), TIMEOUT_S);
    assert_eq!(server.poll(100.0), None, "no transfer, nothing to time out");
    let start = [0x21, 0x00, 0x20, 0x01, 14, 0, 0, 0];
    server.on_request(&start, 10.0, &mut od);
    // Exactly the timeout is not late; the segment at 10.5 restarts the clock.
    assert_eq!(server.poll(10.5), None);
    let answer = server.on_request(&[0x00, 1, 2, 3, 4, 5, 6, 7], 10.5, &mut od);
    assert_eq!(answer, Some([0x20, 0, 0, 0, 0, 0, 0, 0]));
    assert_eq!(server.poll(11.0), None);
    // 0x05040000 LE: 00 00 04 05.
    assert_eq!(
        server.poll(11.0001),
        Some([0x80, 0x00, 0x20, 0x01, 0x00, 0x00, 0x04, 0x05])
    );
    assert_eq!(server.transfer(), None);
    assert_eq!(server.poll(12.0), None, "aborted once");
}

#[test]
fn a_segment_after_the_timeout_is_answered_with_the_timeout_abort() {
    let (_, mut server, mut od) = pair();
    server.on_request(&[0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0], 1.0, &mut od);
    let late = server.on_request(&[0x60, 0, 0, 0, 0, 0, 0, 0], 1.6, &mut od);
    assert_eq!(
        abort_of(late.unwrap()),
        (DEVICE_NAME, AbortCode(0x0504_0000))
    );
    assert_eq!(server.transfer(), None);
}

#[test]
fn an_abort_from_the_client_ends_the_transfer_without_an_answer() {
    let (_, mut server, mut od) = pair();
    begin_download(&mut server, &mut od, 14);
    assert_eq!(server.transfer(), Some(DOMAIN));
    let abort = abort_frame(DOMAIN, AbortCode::GENERAL_ERROR);
    assert_eq!(server.on_request(&abort, 0.0, &mut od), None);
    assert_eq!(server.transfer(), None);
    // Also with no transfer in progress: no answer.
    assert_eq!(server.on_request(&abort, 0.0, &mut od), None);
}

#[test]
fn a_new_initiate_gives_up_the_transfer_in_progress() {
    let (_, mut server, mut od) = pair();
    begin_download(&mut server, &mut od, 14);
    let answer = server.on_request(&[0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0, &mut od);
    assert_eq!(answer, Some([0x41, 0x08, 0x10, 0x00, 11, 0, 0, 0]));
    assert_eq!(server.transfer(), Some(DEVICE_NAME));
}

#[test]
fn a_server_abort_reaches_the_client_as_an_error_naming_object_code_and_meaning() {
    let (mut client, mut server, mut od) = pair();
    let first = client.start_read(MISSING, 0.0).unwrap();
    let (end, _) = run(&mut client, &mut server, &mut od, first);
    let ClientStep::Failed { error, send } = end else {
        panic!("{end:?}")
    };
    assert_eq!(send, None, "an abort is not answered");
    assert_eq!(
        error.to_string(),
        "SDO abort 0x06020000 on 0x2001:03: object does not exist in the object dictionary"
    );
    assert_eq!(error.addr(), MISSING);
    assert_eq!(error.abort_code(), Some(AbortCode(0x0602_0000)));
    assert_eq!(client.transfer(), None);
}

/// A client that has sent the initiate request of reading DEVICE_NAME (segmented).
fn reading_client() -> SdoClient {
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    client.start_read(DEVICE_NAME, 0.0).unwrap();
    client
}

fn client_abort(step: ClientStep) -> (SdoError, (ObjectAddress, AbortCode)) {
    match step {
        ClientStep::Failed {
            error,
            send: Some(frame),
        } => (error, abort_of(frame)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_client_refuses_a_segment_with_the_wrong_toggle() {
    let mut client = reading_client();
    let step = client.on_response(&[0x41, 0x08, 0x10, 0x00, 11, 0, 0, 0], 0.0);
    assert_eq!(step, ClientStep::Send([0x60, 0, 0, 0, 0, 0, 0, 0]));
    // The first segment must have t = 0; 0x10 has t = 1.
    let (error, sent) = client_abort(client.on_response(b"\x10flexsta", 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0503_0000)));
    assert_eq!(
        error.to_string(),
        "SDO transfer of 0x1008:00 aborted by the client with 0x05030000: toggle bit not alternated"
    );
    // A download's segment response with the wrong toggle: write 5 bytes (segmented).
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    client.start_write(DOMAIN, &[1, 2, 3, 4, 5], 0.0).unwrap();
    let step = client.on_response(&[0x60, 0x00, 0x20, 0x01, 0, 0, 0, 0], 0.0);
    // 0x05: t = 0, n = 2, c = 1.
    assert_eq!(step, ClientStep::Send([0x05, 1, 2, 3, 4, 5, 0, 0]));
    let (_, sent) = client_abort(client.on_response(&[0x30, 0, 0, 0, 0, 0, 0, 0], 0.0));
    assert_eq!(sent, (DOMAIN, AbortCode(0x0503_0000)));
}

#[test]
fn the_client_refuses_a_response_for_another_object() {
    let mut client = reading_client();
    // The statusword's expedited value instead of the device name.
    let (error, sent) = client_abort(client.on_response(&[0x4B, 0x41, 0x60, 0, 1, 2, 0, 0], 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0604_0043)));
    assert_eq!(
        error,
        SdoError::WrongObject {
            addr: DEVICE_NAME,
            got: ObjectAddress::new(0x6041, 0)
        }
    );
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    client.start_write(WORD, &[1, 2, 3, 4], 0.0).unwrap();
    let (_, sent) = client_abort(client.on_response(&[0x60, 0x02, 0x20, 0x01, 0, 0, 0, 0], 0.0));
    assert_eq!(sent, (WORD, AbortCode(0x0604_0043)));
}

#[test]
fn the_client_refuses_a_wrong_server_command_specifier() {
    // Reading, but the answer is an initiate download response (scs 3, 0x60).
    let mut client = reading_client();
    let (_, sent) = client_abort(client.on_response(&[0x60, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0001)));
    // A segment before the initiate response.
    let mut client = reading_client();
    let (_, sent) = client_abort(client.on_response(b"\x00flexsta", 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0001)));
    // scs 5 (0xA0, block download response) and a 7-byte frame.
    for frame in [
        &[0xA0, 0x08, 0x10, 0x00, 0, 0, 0, 0][..],
        &[0x41, 0x08, 0x10, 0, 11, 0, 0],
    ] {
        let mut client = reading_client();
        let (_, sent) = client_abort(client.on_response(frame, 0.0));
        assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0001)));
        assert_eq!(client.transfer(), None);
    }
}

#[test]
fn the_client_times_out_after_the_timeout_and_not_at_it() {
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    assert_eq!(client.poll(9.0), None);
    client.start_read(DEVICE_NAME, 1.0).unwrap();
    assert_eq!(client.poll(1.5), None);
    let (error, sent) = client_abort(client.poll(1.5001).unwrap());
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0000)));
    assert_eq!(
        error.to_string(),
        "SDO timeout on 0x1008:00: no response for more than 0.5 s \
         (abort 0x05040000: SDO protocol timed out)"
    );
    assert_eq!(client.transfer(), None);
    // A response after the deadline: the same timeout.
    let mut client = reading_client();
    let (error, _) = client_abort(client.on_response(&[0x41, 0x08, 0x10, 0, 11, 0, 0, 0], 0.6));
    assert!(matches!(error, SdoError::Timeout { .. }), "{error:?}");
}

#[test]
fn the_client_refuses_uploads_over_its_limit_or_off_their_size() {
    let mut client = SdoClient::new(TIMEOUT_S).unwrap().with_max_upload(11);
    assert_eq!(client.max_upload(), 11);
    client.start_read(DEVICE_NAME, 0.0).unwrap();
    let (_, sent) = client_abort(client.on_response(&[0x41, 0x08, 0x10, 0, 12, 0, 0, 0], 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0005)));
    client.start_read(DEVICE_NAME, 0.0).unwrap();
    let step = client.on_response(&[0x41, 0x08, 0x10, 0, 11, 0, 0, 0], 0.0);
    assert_eq!(step, ClientStep::Send([0x60, 0, 0, 0, 0, 0, 0, 0]));
    // Size 11 indicated, the last segment after 7 bytes (0x01: c = 1): 7 ≠ 11.
    let mut client = reading_client();
    client.on_response(&[0x41, 0x08, 0x10, 0, 11, 0, 0, 0], 0.0);
    let (_, sent) = client_abort(client.on_response(b"\x01flexsta", 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0607_0010)));
    // Size 8 indicated, two full segments: 14 > 8 at the second.
    let mut client = reading_client();
    client.on_response(&[0x41, 0x08, 0x10, 0, 8, 0, 0, 0], 0.0);
    client.on_response(b"\x00flexsta", 0.0);
    let (_, sent) = client_abort(client.on_response(b"\x10flexsta", 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0607_0010)));
}

#[test]
fn the_client_runs_one_transfer_at_a_time_and_ignores_strays() {
    let mut client = reading_client();
    assert_eq!(
        client.start_write(WORD, &[1], 0.0),
        Err(SdoError::Busy {
            addr: WORD,
            in_progress: DEVICE_NAME
        })
    );
    assert_eq!(
        client.abort(AbortCode::GENERAL_ERROR),
        Some([0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x00, 0x08])
    );
    assert_eq!(client.abort(AbortCode::GENERAL_ERROR), None);
    assert_eq!(
        client.on_response(&[0x60, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0),
        ClientStep::Ignored
    );
}

#[test]
fn an_expedited_upload_without_size_gives_its_four_bytes() {
    let mut client = reading_client();
    // 0x42: scs 2, e = 1, s = 0.
    let step = client.on_response(&[0x42, 0x08, 0x10, 0x00, 9, 8, 7, 6], 0.0);
    assert_eq!(step, ClientStep::Read(vec![9, 8, 7, 6]));
}

#[test]
fn timeouts_must_be_finite_and_positive() {
    for bad in [0.0, -0.5, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(SdoServer::new(bad), Err(SdoConfigError::Timeout { .. })),
            "{bad}"
        );
        assert!(SdoClient::new(bad).is_err(), "{bad}");
    }
    assert!(SdoServer::new(1e-9).is_ok());
    assert!(SdoClient::new(1e-9).is_ok());
    assert_eq!(
        SdoServer::new(0.0).unwrap_err().to_string(),
        "SDO timeout 0 s: must be finite and above 0 s"
    );
}

#[test]
fn the_request_types_round_trip_what_the_client_sends() {
    let mut client = SdoClient::new(TIMEOUT_S).unwrap();
    let first = client.start_write(WORD, &[1, 2, 3, 4], 0.0).unwrap();
    assert!(matches!(
        SdoRequest::decode(&first),
        Ok(SdoRequest::InitiateDownload { addr: WORD, .. })
    ));
}

#[test]
fn an_upload_without_size_is_cut_off_past_the_clients_limit() {
    let start = || {
        let mut client = SdoClient::new(TIMEOUT_S).unwrap().with_max_upload(14);
        client.start_read(DEVICE_NAME, 0.0).unwrap();
        // 0x40: scs 2, e = 0, s = 0: segmented, size not indicated.
        let step = client.on_response(&[0x40, 0x08, 0x10, 0x00, 0, 0, 0, 0], 0.0);
        assert_eq!(step, ClientStep::Send([0x60, 0, 0, 0, 0, 0, 0, 0]));
        client.on_response(b"\x00flexsta", 0.0);
        client
    };
    // 7 + 7 = 14 bytes, the limit, ending with the second segment (0x11: t = 1, c = 1).
    let mut client = start();
    let step = client.on_response(b"\x11flexsta", 0.0);
    assert_eq!(step, ClientStep::Read(b"flexstaflexsta".to_vec()));
    // 7 + 7, then one more byte (0x0D: t = 0, n = 6, c = 1): 15 > 14.
    let mut client = start();
    let step = client.on_response(b"\x10flexsta", 0.0);
    assert_eq!(step, ClientStep::Send([0x60, 0, 0, 0, 0, 0, 0, 0]));
    let (_, sent) = client_abort(client.on_response(b"\x0D!\0\0\0\0\0\0", 0.0));
    assert_eq!(sent, (DEVICE_NAME, AbortCode(0x0504_0005)));
}
