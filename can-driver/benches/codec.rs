//! Encode and decode cost per frame, per message type.
//!
//! `cargo bench -p can-driver --bench codec`

use std::hint::black_box;

use can_driver::protocol::*;
use can_driver::{AxisIndex, MAX_AXES, Message, NodeId};
use criterion::{Criterion, criterion_group, criterion_main};

fn examples() -> Vec<Message> {
    let node = NodeId::DEFAULT;
    let axis = AxisIndex::new(2).unwrap_or_else(|| unreachable!());
    let mut samples = [None; MAX_AXES];
    for (i, s) in samples.iter_mut().enumerate() {
        *s = Some(AxisSample {
            status: AxisStatus::from_bits(0x03),
            position_m: 1e-6 * i as f64,
        });
    }
    vec![
        Message::Sync(Sync { counter: Some(123) }),
        Message::AxisCommand(AxisCommand {
            node,
            axis,
            seq: 7,
            voltage_v: 12.345_678,
            controlword: AxisCommand::ENABLE_OPERATION,
        }),
        Message::AxisReading(AxisReading {
            node,
            axis,
            seq: 7,
            statusword: Statusword::from_status(AxisStatus::from_bits(0x03)),
            applied_seq: 6,
            position_m: 1.234_567e-4,
        }),
        Message::PackedCommands(PackedCommands {
            node,
            seq: 1,
            voltages_v: [
                Some(1.0),
                Some(2.0),
                Some(3.0),
                Some(-4.0),
                Some(5.0),
                Some(-6.0),
            ],
        }),
        Message::PackedReadings(PackedReadings {
            node,
            seq: 1,
            applied_seq: 0,
            samples,
        }),
        Message::Heartbeat(Heartbeat {
            node,
            state: NodeState::Operational,
        }),
        Message::Emergency(Emergency {
            node,
            code: FaultCode::COMMAND_WATCHDOG,
            error_register: ErrorRegister::default(),
            axis: Some(axis),
            data: 1000,
        }),
        // An expedited SDO download of a 2 ms watchdog to 0x5001:00 (2000 µs = 0x07D0).
        Message::SdoRequest(SdoFrame {
            node,
            data: [0x23, 0x01, 0x50, 0x00, 0xD0, 0x07, 0x00, 0x00],
        }),
    ]
}

fn codec(c: &mut Criterion) {
    for m in examples() {
        let name = m.kind().name();
        let Ok(frame) = m.encode() else {
            panic!("example {name} does not encode")
        };
        c.bench_function(&format!("encode/{name}"), |b| {
            b.iter(|| black_box(black_box(&m).encode()))
        });
        c.bench_function(&format!("decode/{name}"), |b| {
            b.iter(|| black_box(Message::decode(black_box(&frame))))
        });
    }
}

criterion_group!(benches, codec);
criterion_main!(benches);
