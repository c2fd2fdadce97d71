//! Field checks of the codec with hand-derived values: the status-bit test every safety
//! decision above the codec relies on, and what a PDO's COB-ID names.
#![allow(clippy::unwrap_used)]

use can_driver::protocol::{AxisCommand, AxisStatus, Parameter, Statusword};
use can_driver::{AxisIndex, Error, Frame, Message, NodeId};

#[test]
fn status_contains_means_all_of_the_bits_are_set() {
    // 0xA1 = WatchdogExpired | AxisFault | SensorValid (bits 7, 5, 0).
    let s = AxisStatus::from_bits(0xA1);
    assert!(s.contains(AxisStatus::WATCHDOG_EXPIRED));
    assert!(s.contains(AxisStatus::AXIS_FAULT));
    assert!(s.contains(AxisStatus::SENSOR_VALID));
    assert!(s.contains(AxisStatus::AXIS_FAULT | AxisStatus::WATCHDOG_EXPIRED));
    assert!(s.contains(0), "the empty set is always contained");
    assert!(!s.contains(AxisStatus::OUTPUT_ENABLED));
    assert!(!s.contains(AxisStatus::SAFE_STOP));
    // All of the bits, not any of them: SensorValid is set, OutputEnabled is not.
    assert!(!s.contains(AxisStatus::SENSOR_VALID | AxisStatus::OUTPUT_ENABLED));
    assert!(!AxisStatus::from_bits(0).contains(AxisStatus::AXIS_FAULT));
    assert!(AxisStatus::from_bits(0xFF).contains(0xFF));
}

#[test]
fn the_axis_of_a_pdo_is_its_cob_id_and_an_unused_pdo_id_is_refused() {
    // Node 3's RPDO3 (0x403) is axis 2's command: 1 V = 1_000_000 µV = 0x000F4240.
    let f = Frame::new(
        can_driver::CanId::standard(0x403).unwrap(),
        &[0x40, 0x42, 0x0F, 0x00, 9, 0x0F, 0x00],
    )
    .unwrap();
    match Message::decode(&f) {
        Ok(Message::AxisCommand(c)) => {
            assert_eq!((c.node.get(), c.axis.get(), c.seq), (3, 2, 9));
            assert_eq!(c.controlword, AxisCommand::ENABLE_OPERATION);
            assert!((c.voltage_v - 1.0).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    // 0x4C3 would be node 67's TPDO4: the sixth-axis scheme leaves it unused.
    let f = Frame::new(can_driver::CanId::standard(0x4C3).unwrap(), &[0; 8]).unwrap();
    match Message::decode(&f) {
        Err(Error::UnknownId { id }) => assert_eq!(id.raw(), 0x4C3),
        other => panic!("{other:?}"),
    }
    // The statusword flags: 0x0217 is Quick stop active.
    let s = Statusword(0x0217).status();
    assert!(s.contains(AxisStatus::SAFE_STOP | AxisStatus::OUTPUT_ENABLED));
    assert!(!s.contains(AxisStatus::AXIS_FAULT));
    let _ = AxisIndex::FIRST;
}

#[test]
fn the_sequence_streams_are_per_node_and_axis_for_axis_frames_and_per_node_for_packed() {
    use can_driver::protocol::{
        AxisReading, Heartbeat, NodeState, PackedCommands, PackedReadings, StreamId,
    };
    use can_driver::{MAX_AXES, MessageKind};
    let node = NodeId::new(7).unwrap();
    let axis = AxisIndex::new(4).unwrap();
    let cases = [
        (
            Message::AxisReading(AxisReading {
                node,
                axis,
                seq: 11,
                statusword: Statusword::from_status(AxisStatus::from_bits(0)),
                applied_seq: 3,
                position_m: 0.0,
            }),
            Some((MessageKind::AxisReading, Some(axis), 11)),
        ),
        (
            Message::AxisCommand(AxisCommand {
                node,
                axis,
                seq: 12,
                voltage_v: 0.0,
                controlword: AxisCommand::ENABLE_OPERATION,
            }),
            Some((MessageKind::AxisCommand, Some(axis), 12)),
        ),
        (
            Message::PackedReadings(PackedReadings {
                node,
                seq: 13,
                applied_seq: 1,
                samples: [None; MAX_AXES],
            }),
            Some((MessageKind::PackedReadings, None, 13)),
        ),
        (
            Message::PackedCommands(PackedCommands {
                node,
                seq: 14,
                voltages_v: [None; MAX_AXES],
            }),
            Some((MessageKind::PackedCommands, None, 14)),
        ),
        (
            // CiA 301's heartbeat has no counter: no stream.
            Message::Heartbeat(Heartbeat {
                node,
                state: NodeState::Operational,
            }),
            None,
        ),
    ];
    for (m, want) in cases {
        let want = want.map(|(kind, axis, seq)| (StreamId { kind, node, axis }, seq));
        assert_eq!(m.sequence(), want, "{m:?}");
    }
}

#[test]
fn parameter_objects_are_unsigned_or_signed_as_the_dictionary_says() {
    use can_driver::sdo::ObjectAddress;
    // The dictionary (flexstage.eds): 0x5000 loop rate is UNSIGNED32, 0x2002:01 voltage min
    // INTEGER32. The same bytes FF FF FF FF are 4294967295 Hz (out of its range [1, 100000])
    // for one and −1 µV for the other.
    let ones = [0xFF; 4];
    match Parameter::from_object(ObjectAddress::new(0x5000, 0), &ones) {
        Some(Err(Error::RawOutOfRange { field, raw, .. })) => {
            assert_eq!((field, raw), ("LoopRate", 4_294_967_295))
        }
        other => panic!("{other:?}"),
    }
    match Parameter::from_object(ObjectAddress::new(0x2002, 1), &ones) {
        Some(Ok(p)) => assert!((p.value() + 1e-6).abs() < 1e-15),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bytes_of_an_absent_packed_axis_are_refused_with_status_and_position() {
    use can_driver::CanId;
    // PACKED_READINGS of node 1 (0x3C1): mask 0b000001 (axis 0 only); axis 1 is absent but its
    // status byte (4 + 1) is 0x21 and its position (bytes 16-19) is 5: the error reports both,
    // the status above the 32 position bits: 0x21_0000_0005.
    let mut d = [0u8; 48];
    d[1] = 0b1;
    d[5] = 0x21;
    d[16] = 5;
    let f = Frame::new_fd(CanId::standard(0x3C1).unwrap(), &d, true).unwrap();
    match Message::decode(&f) {
        Err(Error::Reserved { field, raw }) => {
            assert_eq!((field, raw), ("Position_1", 0x21_0000_0005))
        }
        other => panic!("{other:?}"),
    }
}
