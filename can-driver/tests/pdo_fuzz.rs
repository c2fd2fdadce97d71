//! Deterministic fuzz of the PDO engine (SplitMix64, fixed seeds): random frames of 0 to 8
//! bytes into two RPDO mappings, random mapping words into `PdoMapping::from_words`, and
//! random PDO parameters into `PdoSet::from_access`. Nothing panics, and the count of each
//! outcome equals the count predicted from the generated input by the standard's rules
//! (CiA 301 §7.2.2.3 for the length, Table 74 for the words), tallied separately from the
//! code's answers; the counts add up to the number of cases.

mod pdo_common;

use can_driver::pdo::{PdoError, PdoId, PdoMapping, PdoSet, Received};
use can_driver::sdo::{AbortCode, ObjectAddress};
use pdo_common::{Objects, store};

const CASES: u64 = 100_000;

/// SplitMix64 (Steele, Lea & Flood 2014).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    fn frame(&mut self) -> Vec<u8> {
        let len = self.below(9) as usize;
        (0..len).map(|_| self.next() as u8).collect()
    }
}

#[derive(Debug, Default, PartialEq, Eq)]
struct Tally {
    short: u64,
    refused: u64,
    exact: u64,
    excess: u64,
}

impl Tally {
    fn sum(&self) -> u64 {
        self.short + self.refused + self.exact + self.excess
    }
}

#[test]
fn random_frames_into_two_rpdos() {
    let mut rng = SplitMix64(0x5EED_0001);
    let mut s = store(1);
    let rpdo1 = PdoSet::from_store(&s).rpdo(0x205).expect("RPDO1").clone();
    // Modes of operation (i8, only 0 and −1 taken) then the controlword: 3 bytes.
    let modes =
        PdoMapping::from_words(PdoId::rpdo(1), &[0x6060_0008, 0x6040_0010]).expect("24 bits");
    let (mut got1, mut want1) = (Tally::default(), Tally::default());
    let (mut got2, mut want2) = (Tally::default(), Tally::default());
    for _ in 0..CASES {
        let frame = rng.frame();
        // RPDO1: 7 bytes; every value of its objects is in range.
        match frame.len() {
            0..=6 => want1.short += 1,
            7 => want1.exact += 1,
            _ => want1.excess += 1,
        }
        match rpdo1.unpack(&frame, &mut s) {
            Err(PdoError::TooShort { .. }) => got1.short += 1,
            Err(e) => panic!("RPDO1 refused {frame:02X?}: {e}"),
            Ok(Received::Exact) => got1.exact += 1,
            Ok(Received::Excess { .. }) => got1.excess += 1,
        }
        // The modes mapping: 3 bytes; byte 0 other than 0x00 or 0xFF is refused.
        match (frame.len(), frame.first()) {
            (0..=2, _) => want2.short += 1,
            (_, Some(0x00 | 0xFF)) if frame.len() == 3 => want2.exact += 1,
            (_, Some(0x00 | 0xFF)) => want2.excess += 1,
            _ => want2.refused += 1,
        }
        match modes.unpack(&frame, &mut s) {
            Err(PdoError::TooShort { .. }) => got2.short += 1,
            Err(PdoError::WriteRefused {
                object,
                code: AbortCode::INVALID_VALUE,
                ..
            }) if object == ObjectAddress::new(0x6060, 0) => got2.refused += 1,
            Err(e) => panic!("modes mapping refused {frame:02X?}: {e}"),
            Ok(Received::Exact) => got2.exact += 1,
            Ok(Received::Excess { .. }) => got2.excess += 1,
        }
    }
    assert_eq!(got1, want1);
    assert_eq!(got2, want2);
    assert_eq!(got1.sum(), CASES);
    assert_eq!(got2.sum(), CASES);
    // Lengths 0..=8 uniform: each of the four outcomes occurs.
    assert!(got2.short > 0 && got2.refused > 0 && got2.exact > 0 && got2.excess > 0);
}

/// A random word: a length from 0 to 72 bits about half the time a whole number of bytes.
fn word(rng: &mut SplitMix64) -> u32 {
    let bits = if rng.below(2) == 0 {
        8 * (1 + rng.below(8)) as u32
    } else {
        rng.below(73) as u32
    };
    (rng.next() as u32 & 0xFFFF_FF00) | bits
}

#[test]
fn random_mapping_words() {
    let mut rng = SplitMix64(0x5EED_0002);
    let pdo = PdoId::tpdo(1);
    let (mut ok, mut unaligned, mut too_many, mut too_long) = (0u64, 0u64, 0u64, 0u64);
    let (mut want_ok, mut want_unaligned, mut want_many, mut want_long) = (0, 0, 0, 0);
    for _ in 0..CASES {
        let count = rng.below(10) as usize;
        let words: Vec<u32> = (0..count).map(|_| word(&mut rng)).collect();
        // Table 74 and the classical frame: at most 8 words, each 8..=64 bits in whole
        // bytes, at most 64 bits in all; checked in that order.
        let aligned = |w: &u32| [8, 16, 24, 32, 40, 48, 56, 64].contains(&(w & 0xFF));
        let total: u32 = words.iter().map(|w| w & 0xFF).sum();
        if count > 8 {
            want_many += 1;
        } else if !words.iter().all(aligned) {
            want_unaligned += 1;
        } else if total > 64 {
            want_long += 1;
        } else {
            want_ok += 1;
        }
        match PdoMapping::from_words(pdo, &words) {
            Ok(m) => {
                assert_eq!(m.words(), words);
                assert_eq!(m.len_bytes() as u32 * 8, total);
                ok += 1;
            }
            Err(PdoError::UnalignedLength { .. }) => unaligned += 1,
            Err(PdoError::TooManyObjects { .. }) => too_many += 1,
            Err(PdoError::TooLong { .. }) => too_long += 1,
            Err(e) => panic!("{words:08X?}: {e}"),
        }
    }
    assert_eq!(
        (ok, unaligned, too_many, too_long),
        (want_ok, want_unaligned, want_many, want_long)
    );
    assert_eq!(ok + unaligned + too_many + too_long, CASES);
    assert!(ok > 0 && unaligned > 0 && too_many > 0 && too_long > 0);
}

/// Random TPDO1 parameters in a map of objects holding one 4-byte object: the set keeps
/// TPDO1, leaves it out as invalid, or lists it as rejected; never two of these.
#[test]
fn random_pdo_parameters() {
    let mut rng = SplitMix64(0x5EED_0003);
    let (mut kept, mut invalid, mut rejected) = (0u64, 0u64, 0u64);
    let mut want_invalid = 0u64;
    for _ in 0..CASES / 10 {
        let mut o = Objects::default();
        o.set_u32(0x2100, 0, 0xDEAD_BEEF);
        let cob = rng.next() as u32 & 0xE000_0FFF;
        let transmission = rng.next() as u8;
        let count = rng.below(3) as usize;
        let words: Vec<u32> = (0..count)
            .map(|_| match rng.below(3) {
                0 => 0x2100_0020,
                1 => 0x2100_0008,
                _ => word(&mut rng),
            })
            .collect();
        o.pdo(0x1800, cob, transmission, &words);
        if cob & 0x8000_0000 != 0 {
            want_invalid += 1;
        }
        let set = PdoSet::from_access(&mut o);
        assert_eq!(set.rpdos().len(), 0);
        match (set.tpdos().len(), set.rejected().len()) {
            (1, 0) => kept += 1,
            (0, 1) => rejected += 1,
            (0, 0) => invalid += 1,
            other => panic!("{cob:08X} {transmission} {words:08X?}: {other:?}"),
        }
    }
    assert_eq!(invalid, want_invalid);
    assert_eq!(kept + invalid + rejected, CASES / 10);
    assert!(kept > 0 && rejected > 0);
}
