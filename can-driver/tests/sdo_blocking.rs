//! Whole SDO transfers over the in-process bus: the blocking client in this thread, a node's
//! SDO server over its object store in another, and a third endpoint's foreign frames in
//! between. Values and codes by hand from the dictionary's tables.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use can_driver::dictionary::Dictionary;
use can_driver::dictionary::store::ObjectStore;
use can_driver::protocol::{Message, SdoFrame};
use can_driver::sdo::{AbortCode, ObjectAddress, SdoError, SdoServer};
use can_driver::transport::sdo::{self as blocking, TransferError};
use can_driver::{BusConfig, InProcessBus, MonotonicClock, NodeId, Transport};

const NODE: u8 = 3;

/// A node answering SDO on `bus` until `stop`, and sending a foreign frame (another node's
/// SDO response) before each answer.
fn serve(bus: &InProcessBus, stop: Arc<AtomicBool>, answer: bool) -> thread::JoinHandle<usize> {
    let endpoint = bus.endpoint();
    thread::spawn(move || {
        let node = NodeId::new(NODE).expect("node");
        let mut store = ObjectStore::new(Dictionary::node(3).expect("axes"), NODE);
        let mut server = SdoServer::new(1.0).expect("timeout");
        let mut answered = 0;
        while !stop.load(Ordering::SeqCst) {
            let Ok(Some(rx)) = endpoint.recv_timeout(Duration::from_millis(5)) else {
                continue;
            };
            let Ok(Message::SdoRequest(f)) = rx
                .frame()
                .map_or(Err(()), |f| Message::decode(f).map_err(|_| ()))
            else {
                continue;
            };
            if f.node != node || !answer {
                continue;
            }
            let now = endpoint.now().as_secs_f64();
            let foreign = NodeId::new(NODE + 1).expect("node");
            let noise = Message::SdoResponse(SdoFrame {
                node: foreign,
                data: [0x60; 8],
            });
            endpoint.send_message(&noise).expect("send");
            if let Some(data) = server.on_request(&f.data, now, &mut store) {
                endpoint
                    .send_message(&Message::SdoResponse(SdoFrame { node, data }))
                    .expect("send");
                answered += 1;
            }
        }
        answered
    })
}

fn bus() -> InProcessBus {
    InProcessBus::new(BusConfig::default(), Arc::new(MonotonicClock::new())).expect("bus")
}

#[test]
fn reads_and_writes_run_to_their_end_past_foreign_frames() {
    let bus = bus();
    let me = bus.endpoint();
    let stop = Arc::new(AtomicBool::new(false));
    let server = serve(&bus, stop.clone(), true);
    let node = NodeId::new(NODE).expect("node");
    // 0x1008, 20 bytes: initiate + 3 segments = 4 answers.
    let name = blocking::read(&me, node, ObjectAddress::new(0x1008, 0), 1.0).expect("read");
    assert_eq!(name, b"flexstage stage node");
    // 0x1017 UNSIGNED16 = 250 ms, read back.
    blocking::write(&me, node, ObjectAddress::new(0x1017, 0), &[250, 0], 1.0).expect("write");
    let back = blocking::read(&me, node, ObjectAddress::new(0x1017, 0), 1.0).expect("read");
    assert_eq!(back, [250, 0]);
    // A read-only object: the server's abort, named.
    let e =
        blocking::write(&me, node, ObjectAddress::new(0x6041, 0), &[0, 0], 1.0).expect_err("ro");
    match &e {
        TransferError::Sdo(SdoError::ServerAbort { addr, code }) => {
            assert_eq!(
                (*addr, *code),
                (ObjectAddress::new(0x6041, 0), AbortCode::READ_ONLY)
            );
        }
        other => panic!("{other}"),
    }
    assert_eq!(
        e.to_string(),
        "SDO abort 0x06010002 on 0x6041:00: attempt to write a read only object"
    );
    stop.store(true, Ordering::SeqCst);
    // 4 + 1 + 1 + 1 answers.
    assert_eq!(server.join().expect("server"), 7);
}

#[test]
fn a_silent_node_times_out_and_gets_the_clients_abort() {
    let bus = bus();
    let me = bus.endpoint();
    let watcher = bus.endpoint();
    let stop = Arc::new(AtomicBool::new(false));
    let server = serve(&bus, stop.clone(), false);
    let node = NodeId::new(NODE).expect("node");
    let e = blocking::read(&me, node, ObjectAddress::new(0x1000, 0), 0.05).expect_err("silent");
    assert!(
        matches!(e, TransferError::Sdo(SdoError::Timeout { .. })),
        "{e}"
    );
    // On the bus: the request, then the client's abort 0x05040000 (CiA 301 Table 22).
    let mut frames = Vec::new();
    while let Ok(Some(rx)) = watcher.try_recv() {
        if let Some(f) = rx.frame() {
            frames.push(f.to_string());
        }
    }
    assert_eq!(frames, ["603#4000100000000000", "603#8000100000000405"]);
    stop.store(true, Ordering::SeqCst);
    server.join().expect("server");
}
