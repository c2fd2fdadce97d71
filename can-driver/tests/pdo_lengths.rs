//! The length rules of CiA 301 §7.2.2.3 with the EMCY codes of Table 21, on both sides of
//! each boundary: the received PDO's length against the mapped length, and the mapping's
//! limits (a mapped length of 8 ..= 64 bits in whole bytes, at most 64 bits and 8 objects in
//! all). Mapping words and expected values are written out by hand from Table 74's layout
//! (index bits 31–16, sub-index 15–8, length 7–0).

mod pdo_common;

use can_driver::pdo::{
    EMCY_PDO_LENGTH_EXCEEDED, MappedObject, PdoError, PdoId, PdoMapping, PdoSet, Received,
};
use can_driver::protocol::FaultCode;
use can_driver::sdo::{AbortCode, ObjectAddress};
use pdo_common::{Objects, store};

const RPDO1: PdoId = PdoId::rpdo(1);

/// RPDO1 (7 bytes) given 6, 7 and 8 bytes: not processed with 0x8210; processed; processed
/// from the first 7 bytes with 0x8220 to report.
#[test]
fn rpdo1_with_six_seven_and_eight_bytes() {
    let mut s = store(3);
    let set = PdoSet::from_store(&s);
    let rpdo1 = set.rpdo(0x205).expect("RPDO1");
    // +100 µV = 0x64, sequence 3, controlword 0x0007.
    let eight = [0x64, 0x00, 0x00, 0x00, 0x03, 0x07, 0x00, 0xAA];
    assert_eq!(
        rpdo1.unpack(&eight[..6], &mut s),
        Err(PdoError::TooShort {
            pdo: RPDO1,
            len: 6,
            mapped: 7,
            emcy: FaultCode(0x8210),
        })
    );
    assert_eq!(s.integer(0x2000, 0), Some(0), "a short PDO writes nothing");
    assert_eq!(s.integer(0x2005, 0), Some(0));
    assert_eq!(rpdo1.unpack(&eight[..7], &mut s), Ok(Received::Exact));
    assert_eq!(Received::Exact.emcy(), None);
    assert_eq!(s.integer(0x2000, 0), Some(100));
    assert_eq!(s.integer(0x2005, 0), Some(3));
    assert_eq!(s.integer(0x6040, 0), Some(7));
    // Eight bytes: the same objects from the first seven, the 0xAA ignored.
    let next = [0xC8, 0x00, 0x00, 0x00, 0x04, 0x0F, 0x00, 0xAA];
    let received = rpdo1.unpack(&next, &mut s);
    assert_eq!(received, Ok(Received::Excess { len: 8, mapped: 7 }));
    assert_eq!(received.expect("processed").emcy(), Some(FaultCode(0x8220)));
    assert_eq!(EMCY_PDO_LENGTH_EXCEEDED, FaultCode(0x8220));
    assert_eq!(s.integer(0x2000, 0), Some(200));
    assert_eq!(s.integer(0x2005, 0), Some(4));
    assert_eq!(s.integer(0x6040, 0), Some(0x0F));
}

#[test]
fn an_empty_frame_and_a_two_byte_mapping_on_both_sides() {
    let mut s = store(1);
    let controlword = PdoMapping::from_words(RPDO1, &[0x6040_0010]).expect("16 bits");
    assert_eq!(controlword.len_bytes(), 2);
    for (len, mapped) in [(0, 2), (1, 2)] {
        assert_eq!(
            controlword.unpack(&[0x0F, 0x00, 0x55][..len], &mut s),
            Err(PdoError::TooShort {
                pdo: RPDO1,
                len,
                mapped,
                emcy: FaultCode(0x8210)
            })
        );
    }
    assert_eq!(
        controlword.unpack(&[0x0F, 0x00], &mut s),
        Ok(Received::Exact)
    );
    assert_eq!(
        controlword.unpack(&[0x06, 0x00, 0x55], &mut s),
        Ok(Received::Excess { len: 3, mapped: 2 })
    );
    assert_eq!(s.integer(0x6040, 0), Some(6));
}

/// A refused write stops the unpacking: the objects before it stay written, the ones after
/// it are not.
#[test]
fn a_refused_write_names_the_object_and_stops() {
    let mut s = store(1);
    // Controlword, modes of operation (allowed 0 and −1 only), command sequence.
    let m =
        PdoMapping::from_words(RPDO1, &[0x6040_0010, 0x6060_0008, 0x2005_0008]).expect("32 bits");
    assert_eq!(
        m.unpack(&[0x06, 0x00, 0x08, 0x09], &mut s),
        Err(PdoError::WriteRefused {
            pdo: RPDO1,
            object: ObjectAddress::new(0x6060, 0),
            code: AbortCode::INVALID_VALUE,
        })
    );
    assert_eq!(s.integer(0x6040, 0), Some(6), "written before the refusal");
    assert_eq!(s.integer(0x2005, 0), Some(0), "not written after it");
    // −1 (0xFF), the cyclic voltage mode, passes.
    assert_eq!(
        m.unpack(&[0x07, 0x00, 0xFF, 0x09], &mut s),
        Ok(Received::Exact)
    );
    assert_eq!(s.integer(0x6060, 0), Some(-1));
    assert_eq!(s.integer(0x2005, 0), Some(9));
}

#[test]
fn mapped_lengths_are_whole_bytes_from_8_to_64_bits() {
    let pdo = PdoId::tpdo(1);
    for bits in [8u8, 16, 24, 32, 40, 48, 56, 64] {
        let word = 0x2000_0000 | u32::from(bits);
        let o = MappedObject::from_word(pdo, word).expect("whole bytes");
        assert_eq!(usize::from(bits) / 8, o.len_bytes());
    }
    for bits in [0u8, 1, 7, 9, 15, 17, 63, 65, 72, 0xFF] {
        let word = 0x6041_0000 | u32::from(bits);
        assert_eq!(
            MappedObject::from_word(pdo, word),
            Err(PdoError::UnalignedLength {
                pdo,
                word,
                object: ObjectAddress::new(0x6041, 0),
                bits,
            }),
            "{bits} bits"
        );
    }
}

#[test]
fn the_mapping_word_fields() {
    let pdo = PdoId::rpdo(2);
    let o = MappedObject::from_word(pdo, 0x1234_5618).expect("24 bits");
    assert_eq!((o.index, o.sub, o.bits), (0x1234, 0x56, 24));
    assert_eq!(o.word(), 0x1234_5618);
    assert_eq!(o.address(), ObjectAddress::new(0x1234, 0x56));
    let o = MappedObject::from_word(pdo, 0xFFFF_FF40).expect("64 bits");
    assert_eq!((o.index, o.sub, o.bits), (0xFFFF, 0xFF, 64));
}

#[test]
fn a_mapping_holds_at_most_64_bits_and_8_objects() {
    let pdo = PdoId::tpdo(3);
    let eight_bytes = [0x2003_0008; 8];
    assert_eq!(
        PdoMapping::from_words(pdo, &eight_bytes)
            .expect("64")
            .len_bytes(),
        8
    );
    assert_eq!(
        PdoMapping::from_words(pdo, &[0x2003_0008; 9]),
        Err(PdoError::TooManyObjects {
            pdo,
            count: 9,
            max: 8
        })
    );
    // 32 + 24 + 8 = 64 bits; 32 + 32 + 8 = 72.
    let sixty_four = [0x6064_0020, 0x2000_0018, 0x2003_0008];
    assert_eq!(
        PdoMapping::from_words(pdo, &sixty_four)
            .expect("64")
            .len_bytes(),
        8
    );
    assert_eq!(
        PdoMapping::from_words(pdo, &[0x6064_0020, 0x6064_0020, 0x2003_0008]),
        Err(PdoError::TooLong {
            pdo,
            bits: 72,
            max: 64
        })
    );
    assert_eq!(
        PdoMapping::from_words(pdo, &[0x6064_0020, 0x6064_0028]),
        Err(PdoError::TooLong {
            pdo,
            bits: 72,
            max: 64
        })
    );
    assert_eq!(
        PdoMapping::from_words(pdo, &[]).expect("empty").len_bytes(),
        0
    );
}

/// Pack: a read shorter than the mapped length, and a read refused.
#[test]
fn pack_refuses_a_short_or_refused_read() {
    let pdo = PdoId::tpdo(1);
    let mut objects = Objects::default();
    objects.set(0x2100, 1, &[0x11, 0x22]);
    objects.set(0x2100, 2, &[0x33, 0x44, 0x55, 0x66]);
    // 16 bits of a 2-byte object: fits; 24 bits of it: one byte short.
    let fits = PdoMapping::from_words(pdo, &[0x2100_0110, 0x2100_0210]).expect("32 bits");
    // The low 2 bytes of the 4-byte object.
    assert_eq!(fits.pack(&mut objects), Ok(vec![0x11, 0x22, 0x33, 0x44]));
    let short = PdoMapping::from_words(pdo, &[0x2100_0118]).expect("24 bits");
    assert_eq!(
        short.pack(&mut objects),
        Err(PdoError::ObjectLength {
            pdo,
            object: ObjectAddress::new(0x2100, 1),
            len: 2,
            mapped: 3,
        })
    );
    let missing = PdoMapping::from_words(pdo, &[0x2100_0110, 0x2100_0308]).expect("24 bits");
    assert_eq!(
        missing.pack(&mut objects),
        Err(PdoError::ReadRefused {
            pdo,
            object: ObjectAddress::new(0x2100, 3),
            code: AbortCode::NO_SUBINDEX,
        })
    );
}
