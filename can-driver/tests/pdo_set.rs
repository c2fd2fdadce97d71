//! The PDO set: a remap by CiA 301 §7.3.3's procedure through the store's SDO access, the
//! SYNC counting of the transmission types (§7.2.2.2: a type-n TPDO goes out at the n-th
//! SYNC after its previous transmission; the set's start counts as one), the COB-ID and
//! transmission type fields (§7.5.2.35, Table 72) on both sides of each limit, and the valid
//! PDOs the set leaves out. Expected bytes and lists are written out by hand.

mod pdo_common;

use can_driver::pdo::{CobId, PdoCommunication, PdoError, PdoId, PdoSet, TransmissionType};
use can_driver::sdo::{AbortCode, ObjectAddress};
use pdo_common::{Objects, sdo_write, store};

/// TPDO1 remapped to position then statusword: invalidate, sub 0 = 0, the words, sub 0 = 2,
/// validate.
#[test]
fn a_remapped_tpdo_packs_the_new_layout() {
    let mut s = store(3);
    s.set_integer(0x6041, 0, 0x0237).expect("statusword");
    s.set_integer(0x6064, 0, -1_234_567).expect("position");
    sdo_write(&mut s, 0x1800, 1, 0x8000_0185, 4);
    sdo_write(&mut s, 0x1A00, 0, 0, 1);
    sdo_write(&mut s, 0x1A00, 1, 0x6064_0020, 4);
    sdo_write(&mut s, 0x1A00, 2, 0x6041_0010, 4);
    sdo_write(&mut s, 0x1A00, 0, 2, 1);
    assert!(
        PdoSet::from_store(&s).tpdo(1).is_none(),
        "still invalid before the last step"
    );
    sdo_write(&mut s, 0x1800, 1, 0x185, 4);
    let set = PdoSet::from_store(&s);
    let tpdo1 = set.tpdo(1).expect("valid again");
    assert_eq!(tpdo1.mapping.len_bytes(), 6);
    // −1_234_567 = 0xFFED_2979 → 79 29 ED FF, then 0x0237 → 37 02.
    assert_eq!(
        tpdo1.pack(&mut s).expect("pack"),
        [0x79, 0x29, 0xED, 0xFF, 0x37, 0x02]
    );
    // TPDO2 kept its default 8 bytes.
    assert_eq!(set.tpdo(2).expect("TPDO2").mapping.len_bytes(), 8);
}

fn due(set: &PdoSet, syncs: std::ops::RangeInclusive<u64>) -> Vec<(u64, Vec<u16>)> {
    syncs
        .map(|k| (k, set.due_at_sync(k).map(|p| p.id().number).collect()))
        .collect()
}

#[test]
fn a_type_3_tpdo_goes_out_at_syncs_3_6_and_9() {
    let mut s = store(2);
    sdo_write(&mut s, 0x1800, 2, 3, 1);
    let set = PdoSet::from_store(&s);
    assert_eq!(
        set.tpdo(1).expect("TPDO1").communication.transmission,
        TransmissionType::SynchronousCyclic(3)
    );
    // TPDO2 keeps type 1: every SYNC.
    let expected: Vec<(u64, Vec<u16>)> = vec![
        (1, vec![2]),
        (2, vec![2]),
        (3, vec![1, 2]),
        (4, vec![2]),
        (5, vec![2]),
        (6, vec![1, 2]),
        (7, vec![2]),
        (8, vec![2]),
        (9, vec![1, 2]),
        (10, vec![2]),
    ];
    assert_eq!(due(&set, 1..=10), expected);
    assert_eq!(set.due_at_sync(0).count(), 0, "no SYNC yet");
}

#[test]
fn type_240_every_240th_sync_and_type_0_never_listed() {
    let mut s = store(2);
    sdo_write(&mut s, 0x1800, 2, 240, 1);
    sdo_write(&mut s, 0x1801, 2, 0, 1);
    let set = PdoSet::from_store(&s);
    assert_eq!(
        set.tpdo(2).expect("TPDO2").communication.transmission,
        TransmissionType::SynchronousAcyclic
    );
    let listed: Vec<u64> = (0..=720)
        .filter(|&k| set.due_at_sync(k).count() > 0)
        .collect();
    assert_eq!(listed, [240, 480, 720]);
    // Far past a 32-bit SYNC count the period holds: 2^40 = 240 · 4_581_298_449 + 16.
    assert_eq!(set.due_at_sync(1 << 40).count(), 0);
    assert_eq!(set.due_at_sync((1 << 40) - 16).count(), 1);
}

#[test]
fn transmission_types_0_to_240_are_run_and_241_to_255_refused() {
    let pdo = PdoId::tpdo(1);
    assert_eq!(
        TransmissionType::from_raw(pdo, 0),
        Ok(TransmissionType::SynchronousAcyclic)
    );
    assert_eq!(
        TransmissionType::from_raw(pdo, 1),
        Ok(TransmissionType::SynchronousCyclic(1))
    );
    assert_eq!(
        TransmissionType::from_raw(pdo, 240),
        Ok(TransmissionType::SynchronousCyclic(240))
    );
    for raw in 241..=255u8 {
        assert_eq!(
            TransmissionType::from_raw(pdo, raw),
            Err(PdoError::UnsupportedTransmission {
                pdo,
                transmission_type: raw
            })
        );
    }
    assert_eq!(TransmissionType::SynchronousCyclic(7).raw(), 7);
    assert_eq!(TransmissionType::SynchronousAcyclic.raw(), 0);
}

#[test]
fn cob_id_bits_31_30_29_and_the_reserved_bits() {
    let pdo = PdoId::rpdo(1);
    let c = CobId::from_raw(pdo, 0x205).expect("plain");
    assert_eq!((c.valid, c.rtr_allowed, c.id), (true, true, 0x205));
    let c = CobId::from_raw(pdo, 0x8000_0205).expect("invalid");
    assert_eq!((c.valid, c.rtr_allowed, c.id), (false, true, 0x205));
    let c = CobId::from_raw(pdo, 0x4000_07FF).expect("no RTR, highest id");
    assert_eq!((c.valid, c.rtr_allowed, c.id), (true, false, 0x7FF));
    assert_eq!(c.raw(), 0x4000_07FF);
    assert_eq!(
        CobId::from_raw(pdo, 0xC000_0001).expect("both").raw(),
        0xC000_0001
    );
    assert_eq!(
        CobId::from_raw(pdo, 0x2000_0205),
        Err(PdoError::ExtendedFrame {
            pdo,
            cob_id: 0x2000_0205
        })
    );
    // Bit 11 (the lowest reserved) and bit 28 (the highest).
    for (raw, reserved) in [(0x0000_0A05, 0x800), (0x1000_0205, 0x1000_0000)] {
        assert_eq!(
            CobId::from_raw(pdo, raw),
            Err(PdoError::CobIdReserved {
                pdo,
                cob_id: raw,
                reserved
            })
        );
    }
    let full = PdoCommunication::from_raw(pdo, 0x305, 1, 10, 20).expect("record");
    assert_eq!(full.inhibit_time_100us, 10);
    assert_eq!(full.event_timer_ms, 20);
}

/// Valid PDOs the set leaves out, each with its error, read from a map of objects that holds
/// what the store would refuse.
#[test]
fn valid_pdos_with_bad_parameters_are_left_out_and_listed() {
    let mut o = Objects::default();
    o.set(0x2100, 0, &[0x12, 0x34]);
    // RPDO1 fine; RPDO2 on RPDO1's id; RPDO3 maps a missing object; RPDO4 event-driven.
    o.pdo(0x1400, 0x201, 1, &[0x2100_0010]);
    o.pdo(0x1401, 0x201, 1, &[0x2100_0010]);
    o.pdo(0x1402, 0x203, 1, &[0x2101_0010]);
    o.pdo(0x1403, 0x204, 254, &[0x2100_0010]);
    // TPDO1 fine; TPDO2 empty; TPDO3 with 9 objects; TPDO4 invalid (not even looked at);
    // TPDO5 maps 16 bits of a 2-byte object as 24.
    o.pdo(0x1800, 0x181, 5, &[0x2100_0010]);
    o.pdo(0x1801, 0x182, 1, &[]);
    o.pdo(0x1802, 0x183, 1, &[0x2100_0008; 9]);
    o.pdo(0x1803, 0x8000_0184, 255, &[0x0000_0003]);
    o.pdo(0x1804, 0x185, 1, &[0x2100_0018]);
    let set = PdoSet::from_access(&mut o);
    assert_eq!(set.rpdos().len(), 1);
    assert_eq!(set.rpdo(0x201).expect("RPDO1").id(), PdoId::rpdo(1));
    assert_eq!(set.tpdos().len(), 1);
    assert_eq!(set.tpdo(1).expect("TPDO1").cob_id(), 0x181);
    let expected = vec![
        PdoError::DuplicateCobId {
            pdo: PdoId::rpdo(2),
            cob_id: 0x201,
            first: PdoId::rpdo(1),
        },
        PdoError::WriteRefused {
            pdo: PdoId::rpdo(3),
            object: ObjectAddress::new(0x2101, 0),
            code: AbortCode::NO_OBJECT,
        },
        PdoError::UnsupportedTransmission {
            pdo: PdoId::rpdo(4),
            transmission_type: 254,
        },
        PdoError::EmptyMapping {
            pdo: PdoId::tpdo(2),
        },
        PdoError::TooManyObjects {
            pdo: PdoId::tpdo(3),
            count: 9,
            max: 8,
        },
        PdoError::ObjectLength {
            pdo: PdoId::tpdo(5),
            object: ObjectAddress::new(0x2100, 0),
            len: 2,
            mapped: 3,
        },
    ];
    assert_eq!(set.rejected(), expected);
}

#[test]
fn an_rpdo_object_of_another_length_or_a_read_only_one_is_refused() {
    let mut s = store(1);
    // The store itself refuses such a mapping, so the map of objects stands in: an RPDO
    // mapping 16 bits of a 4-byte object.
    let mut o = Objects::default();
    o.set_u32(0x2100, 0, 0);
    o.pdo(0x1400, 0x201, 1, &[0x2100_0010]);
    assert_eq!(
        PdoSet::from_access(&mut o).rejected(),
        [PdoError::ObjectLength {
            pdo: PdoId::rpdo(1),
            object: ObjectAddress::new(0x2100, 0),
            len: 4,
            mapped: 2,
        }]
    );
    // In the store, RPDO1's objects are writable. A mapping of the read-only statusword
    // into an RPDO, made by hand past the store's mapping check, is refused at the write.
    let set = PdoSet::from_store(&s);
    assert_eq!(set.rejected(), []);
    let statusword =
        can_driver::pdo::PdoMapping::from_words(PdoId::rpdo(1), &[0x6041_0010]).expect("16 bits");
    assert_eq!(
        statusword.unpack(&[0x37, 0x02], &mut s),
        Err(PdoError::WriteRefused {
            pdo: PdoId::rpdo(1),
            object: ObjectAddress::new(0x6041, 0),
            code: AbortCode::READ_ONLY,
        })
    );
}

#[test]
fn pdo_numbers_name_their_objects() {
    assert_eq!(PdoId::rpdo(1).communication_index(), 0x1400);
    assert_eq!(PdoId::rpdo(1).mapping_index(), 0x1600);
    assert_eq!(PdoId::tpdo(6).communication_index(), 0x1805);
    assert_eq!(PdoId::tpdo(6).mapping_index(), 0x1A05);
    assert_eq!(PdoId::rpdo(512).communication_index(), 0x15FF);
    assert_eq!(PdoId::tpdo(512).mapping_index(), 0x1BFF);
    assert_eq!(PdoId::tpdo(6).to_string(), "TPDO6");
    assert_eq!(PdoId::rpdo(1).to_string(), "RPDO1");
}

#[test]
fn eight_objects_the_optional_subs_and_each_parameter_width() {
    let mut o = Objects::default();
    // Eight 1-byte objects 0x3000..=0x3007, all mapped by TPDO1: 8 objects of 8 bits, 64 bits,
    // both at their limits; its inhibit time 10 000 × 100 µs = 0x2710 and event timer
    // 1000 ms = 0x03E8 (subs 3 and 5, UNSIGNED16) are kept as read.
    let words: Vec<u32> = (0..8u32).map(|i| (0x3000 + i) << 16 | 8).collect();
    for i in 0..8u16 {
        o.set(0x3000 + i, 0, &[i as u8]);
    }
    o.pdo(0x1800, 0x181, 1, &words);
    o.set(0x1800, 3, &[0x10, 0x27]);
    o.set(0x1800, 5, &[0xE8, 0x03]);
    // TPDO2: a COB-ID of 5 bytes (one more than UNSIGNED32); TPDO3: a transmission type of
    // none.
    o.pdo(0x1801, 0x182, 1, &[0x3000_0008]);
    o.set(0x1801, 1, &[0x82, 0x01, 0, 0, 0]);
    o.pdo(0x1802, 0x183, 1, &[0x3000_0008]);
    o.set(0x1802, 2, &[]);
    let set = PdoSet::from_access(&mut o);
    let tpdo1 = set.tpdo(1).expect("TPDO1: 8 objects are allowed");
    assert_eq!(tpdo1.mapping.objects().len(), 8);
    assert_eq!(tpdo1.pack(&mut o).expect("packs"), [0, 1, 2, 3, 4, 5, 6, 7]);
    assert_eq!(tpdo1.communication.inhibit_time_100us, 10_000);
    assert_eq!(tpdo1.communication.event_timer_ms, 1000);
    assert_eq!(
        set.rejected(),
        vec![
            PdoError::ParameterLength {
                pdo: PdoId::tpdo(2),
                object: ObjectAddress::new(0x1801, 1),
                len: 5,
                max: 4,
            },
            PdoError::ParameterLength {
                pdo: PdoId::tpdo(3),
                object: ObjectAddress::new(0x1802, 2),
                len: 0,
                max: 1,
            },
        ]
    );
}
