//! The default PDOs of a flexstage node (node id 5) packed and unpacked through the object
//! store. Every byte vector is written out by hand from the mapping table of
//! `dictionary/communication.rs` (TPDO: statusword 16, position actual value 32, reading
//! sequence 8, applied command sequence 8; RPDO: target voltage 32, command sequence 8,
//! controlword 16) and CiA 301 §7.4.8.2 (objects LSB first, in mapping order); the
//! two's-complement forms of the negative values are worked out in the comments.

mod pdo_common;

use can_driver::pdo::{Direction, PdoId, PdoSet, Received, TransmissionType};
use can_driver::sdo::ObjectAccess;
use pdo_common::{NODE, store};

#[test]
fn tpdo1_packs_statusword_position_and_sequences_lsb_first() {
    let mut s = store(3);
    s.set_integer(0x6041, 0, 0x0237).expect("statusword");
    s.set_integer(0x6064, 0, -1_234_567).expect("position, pm");
    s.set_integer(0x2003, 0, 0x2A).expect("reading sequence");
    s.set_integer(0x2004, 0, 0x29).expect("applied sequence");
    let set = PdoSet::from_store(&s);
    let tpdo1 = set.tpdo(1).expect("TPDO1 valid by default");
    assert_eq!(tpdo1.cob_id(), 0x185);
    assert_eq!(
        tpdo1.communication.transmission,
        TransmissionType::SynchronousCyclic(1)
    );
    assert_eq!(tpdo1.mapping.len_bytes(), 8);
    // 0x0237 → 37 02. 1_234_567 = 0x0012_D687, so −1_234_567 = 0xFFED_2979 → 79 29 ED FF.
    // Then 0x2A and 0x29.
    let expected = [0x37, 0x02, 0x79, 0x29, 0xED, 0xFF, 0x2A, 0x29];
    assert_eq!(tpdo1.pack(&mut s).expect("pack"), expected);
    // The set read through the store's SDO access is the one read from the store itself.
    assert_eq!(PdoSet::from_access(&mut s), set);
}

#[test]
fn rpdo1_unpacks_target_voltage_sequence_and_controlword() {
    let mut s = store(3);
    let set = PdoSet::from_store(&s);
    let rpdo1 = set.rpdo(0x205).expect("RPDO1 on 0x205");
    assert_eq!(rpdo1.id(), PdoId::rpdo(1));
    assert_eq!(rpdo1.mapping.len_bytes(), 7);
    // −12.5 V = −12_500_000 µV; 12_500_000 = 0x00BE_BC20, its negative 0xFF41_43E0 → E0 43 41
    // FF. Command sequence 7, controlword 0x000F (enable operation) → 0F 00.
    let frame = [0xE0, 0x43, 0x41, 0xFF, 0x07, 0x0F, 0x00];
    assert_eq!(rpdo1.unpack(&frame, &mut s), Ok(Received::Exact));
    assert_eq!(s.integer(0x2000, 0), Some(-12_500_000));
    assert_eq!(s.integer(0x2005, 0), Some(7));
    assert_eq!(s.integer(0x6040, 0), Some(0x000F));
    // Axis 1's objects are untouched.
    assert_eq!(s.integer(0x2800, 0), Some(0));
    assert_eq!(s.integer(0x6840, 0), Some(0));
}

#[test]
fn axis_1_pdos_map_the_objects_0x800_up() {
    let mut s = store(3);
    s.set_integer(0x6841, 0, 0x1234).expect("axis 1 statusword");
    s.set_integer(0x6864, 0, 1_000_000)
        .expect("axis 1 position");
    s.set_integer(0x2803, 0, 1)
        .expect("axis 1 reading sequence");
    s.set_integer(0x2804, 0, 0xFF)
        .expect("axis 1 applied sequence");
    // Axis 0's values differ, so a TPDO2 reading axis 0 would show.
    s.set_integer(0x6041, 0, 0x0237).expect("axis 0 statusword");
    let set = PdoSet::from_store(&s);
    let tpdo2 = set.tpdo(2).expect("TPDO2");
    assert_eq!(tpdo2.cob_id(), 0x280 + u16::from(NODE));
    assert_eq!(
        tpdo2.mapping.words(),
        [0x6841_0010, 0x6864_0020, 0x2803_0008, 0x2804_0008]
    );
    // 1_000_000 = 0x000F_4240 → 40 42 0F 00.
    let expected = [0x34, 0x12, 0x40, 0x42, 0x0F, 0x00, 0x01, 0xFF];
    assert_eq!(tpdo2.pack(&mut s).expect("pack"), expected);
    let rpdo2 = set.rpdo(0x305).expect("RPDO2 on 0x305");
    assert_eq!(
        rpdo2.mapping.words(),
        [0x2800_0020, 0x2805_0008, 0x6840_0010]
    );
    // +1 µV, sequence 0x80, controlword 0x0006 (shutdown).
    let frame = [0x01, 0x00, 0x00, 0x00, 0x80, 0x06, 0x00];
    assert_eq!(rpdo2.unpack(&frame, &mut s), Ok(Received::Exact));
    assert_eq!(s.integer(0x2800, 0), Some(1));
    assert_eq!(s.integer(0x2805, 0), Some(0x80));
    assert_eq!(s.integer(0x6840, 0), Some(6));
    assert_eq!(s.integer(0x2000, 0), Some(0), "axis 0 untouched");
}

#[test]
fn three_axes_have_three_pdos_each_way_on_the_predefined_ids() {
    let set = PdoSet::from_store(&store(3));
    let cobs = |list: &[can_driver::pdo::Pdo]| list.iter().map(|p| p.cob_id()).collect::<Vec<_>>();
    assert_eq!(cobs(set.tpdos()), [0x185, 0x285, 0x385]);
    assert_eq!(cobs(set.rpdos()), [0x205, 0x305, 0x405]);
    assert_eq!(set.rejected(), []);
    assert!(set.rpdo(0x185).is_none(), "a TPDO's id is no RPDO");
    assert!(set.rpdo(0x505).is_none(), "no RPDO4 with three axes");
}

#[test]
fn pdos_5_and_6_are_valid_on_node_plus_64s_first_ids() {
    let s = store(6);
    let set = PdoSet::from_store(&s);
    assert_eq!(set.tpdos().len(), 6);
    assert_eq!(set.rpdos().len(), 6);
    assert_eq!(set.rejected(), []);
    // TPDO5 0x1C5 and TPDO6 0x2C5, RPDO5 0x245 and RPDO6 0x345: node 69's TPDO1–2 and
    // RPDO1–2 (communication.rs).
    let tpdo5 = set.tpdo(5).expect("TPDO5");
    assert_eq!(tpdo5.cob_id(), 0x1C5);
    assert_eq!(set.tpdo(6).expect("TPDO6").cob_id(), 0x2C5);
    // Axis 4: 0x6041 + 4·0x800 = 0x8041, 0x2003 + 0x2000 = 0x4003.
    assert_eq!(
        tpdo5.mapping.words(),
        [0x8041_0010, 0x8064_0020, 0x4003_0008, 0x4004_0008]
    );
    assert!(set.rpdo(0x245).is_some());
    let rpdo6 = set.rpdo(0x345).expect("RPDO6");
    assert_eq!(rpdo6.id().direction, Direction::Receive);
    assert_eq!(rpdo6.id().number, 6);
    // Axis 5: 0x2000 + 5·0x800 = 0x4800, 0x6040 + 0x2800 = 0x8840.
    assert_eq!(
        rpdo6.mapping.words(),
        [0x4800_0020, 0x4805_0008, 0x8840_0010]
    );
}

/// The codec's AXIS_READING and AXIS_COMMAND of every axis are the default TPDO and RPDO:
/// the same COB-ID and the same bytes as the PDO engine packs from (and unpacks into) the
/// node's objects.
#[test]
fn the_codecs_axis_frames_are_the_default_pdos_of_every_axis() {
    use can_driver::protocol::{AxisCommand, AxisReading, Statusword};
    use can_driver::{AxisIndex, Message, NodeId};
    let mut s = store(6);
    let node = NodeId::new(NODE).expect("node 5");
    let set = PdoSet::from_store(&s);
    for a in AxisIndex::all() {
        let i = usize::from(a.get());
        let off = 0x800 * u16::from(a.get());
        let n = u16::from(a.get()) + 1;
        // Distinct values per axis: statusword 0x0737 + a, −(a + 1)·1.25 µm, seq 3a + 1.
        let (sw, pos_pm, seq) = (
            0x0737 + i as i64,
            -(i as i64 + 1) * 1_250_000,
            3 * i as i64 + 1,
        );
        s.set_integer(0x6041 + off, 0, sw).expect("statusword");
        s.set_integer(0x6064 + off, 0, pos_pm).expect("position");
        s.set_integer(0x2003 + off, 0, seq)
            .expect("reading sequence");
        s.set_integer(0x2004 + off, 0, seq - 1)
            .expect("applied sequence");
        let tpdo = set.tpdo(n).expect("TPDO");
        let reading = Message::AxisReading(AxisReading {
            node,
            axis: a,
            seq: seq as u8,
            statusword: Statusword(sw as u16),
            applied_seq: (seq - 1) as u8,
            position_m: pos_pm as f64 * 1e-12,
        })
        .encode()
        .expect("encode");
        assert_eq!(u32::from(tpdo.cob_id()), reading.id().raw(), "axis {a}");
        assert_eq!(tpdo.pack(&mut s).expect("pack"), reading.data(), "axis {a}");

        let command = Message::AxisCommand(AxisCommand {
            node,
            axis: a,
            seq: seq as u8,
            voltage_v: -(i as f64 + 1.0) * 2.5,
            controlword: 0x000F,
        })
        .encode()
        .expect("encode");
        let rpdo = set
            .rpdo(command.id().raw() as u16)
            .unwrap_or_else(|| panic!("axis {a}: no RPDO on {}", command.id()));
        assert_eq!(rpdo.id(), PdoId::rpdo(n));
        assert_eq!(rpdo.unpack(command.data(), &mut s), Ok(Received::Exact));
        assert_eq!(
            s.integer(0x2000 + off, 0),
            Some(-(i as i64 + 1) * 2_500_000)
        );
        assert_eq!(s.integer(0x2005 + off, 0), Some(seq));
        assert_eq!(s.integer(0x6040 + off, 0), Some(0x000F));
    }
}

#[test]
fn pdo_parameters_read_back_through_the_sdo_access() {
    // The store's own SDO read of TPDO1's COB-ID, to tie the set to what a master sees.
    let mut s = store(1);
    let raw = s
        .read(can_driver::sdo::ObjectAddress::new(0x1800, 1))
        .expect("0x1800:01");
    assert_eq!(raw, [0x85, 0x01, 0x00, 0x00]);
    let set = PdoSet::from_store(&s);
    let tpdo1 = set.tpdo(1).expect("TPDO1");
    assert!(tpdo1.communication.cob_id.valid);
    assert!(tpdo1.communication.cob_id.rtr_allowed);
    assert_eq!(tpdo1.communication.cob_id.raw(), 0x185);
    assert_eq!(tpdo1.communication.inhibit_time_100us, 0);
    assert_eq!(tpdo1.communication.event_timer_ms, 0);
}
