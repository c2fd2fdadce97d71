//! A small object dictionary for the SDO tests: a `BTreeMap` of entries with an access
//! right and, for the fixed-length ones, their length.
#![allow(dead_code)]

use std::collections::BTreeMap;

use can_driver::sdo::{AbortCode, ObjectAccess, ObjectAddress};

/// CiA 301 access rights, the three the tests need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    ReadWrite,
    ReadOnly,
    WriteOnly,
}

#[derive(Debug, Clone)]
pub struct Entry {
    pub value: Vec<u8>,
    /// The length of a fixed-length object (UNSIGNED16: 2), `None` for a DOMAIN.
    pub fixed: Option<usize>,
    pub access: Access,
}

#[derive(Debug, Clone, Default)]
pub struct Dictionary {
    pub entries: BTreeMap<ObjectAddress, Entry>,
    /// Successful writes.
    pub writes: usize,
}

/// 0x1017:00 producer heartbeat time, UNSIGNED16, rw.
pub const HEARTBEAT_TIME: ObjectAddress = ObjectAddress::new(0x1017, 0);
/// 0x1008:00 manufacturer device name, VISIBLE_STRING, ro.
pub const DEVICE_NAME: ObjectAddress = ObjectAddress::new(0x1008, 0);
/// 0x2000:01 a DOMAIN, rw, any length.
pub const DOMAIN: ObjectAddress = ObjectAddress::new(0x2000, 1);
/// 0x2001:01 an UNSIGNED32, rw.
pub const WORD: ObjectAddress = ObjectAddress::new(0x2001, 1);
/// 0x2002:00 an UNSIGNED32, wo.
pub const WRITE_ONLY: ObjectAddress = ObjectAddress::new(0x2002, 0);
/// Not in the dictionary.
pub const MISSING: ObjectAddress = ObjectAddress::new(0x2001, 3);

/// The codes [`Dictionary`] answers with.
pub const DICTIONARY_CODES: [AbortCode; 5] = [
    AbortCode::WRITE_ONLY,
    AbortCode::READ_ONLY,
    AbortCode::NO_OBJECT,
    AbortCode::LENGTH_TOO_HIGH,
    AbortCode::LENGTH_TOO_LOW,
];

pub fn dictionary() -> Dictionary {
    let mut d = Dictionary::default();
    let mut add = |addr, value: &[u8], fixed, access| {
        d.entries.insert(
            addr,
            Entry {
                value: value.to_vec(),
                fixed,
                access,
            },
        );
    };
    add(HEARTBEAT_TIME, &[0xE8, 0x03], Some(2), Access::ReadWrite);
    add(DEVICE_NAME, b"flexstage-1", None, Access::ReadOnly);
    add(DOMAIN, &[], None, Access::ReadWrite);
    add(WORD, &[0, 0, 0, 0], Some(4), Access::ReadWrite);
    add(WRITE_ONLY, &[0, 0, 0, 0], Some(4), Access::WriteOnly);
    d
}

impl Dictionary {
    fn entry(&mut self, addr: ObjectAddress) -> Result<&mut Entry, AbortCode> {
        self.entries.get_mut(&addr).ok_or(AbortCode::NO_OBJECT)
    }

    fn writable(&mut self, addr: ObjectAddress) -> Result<&mut Entry, AbortCode> {
        let entry = self.entry(addr)?;
        if entry.access == Access::ReadOnly {
            return Err(AbortCode::READ_ONLY);
        }
        Ok(entry)
    }
}

impl ObjectAccess for Dictionary {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        let entry = self.entry(addr)?;
        if entry.access == Access::WriteOnly {
            return Err(AbortCode::WRITE_ONLY);
        }
        Ok(entry.value.clone())
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        let entry = self.writable(addr)?;
        match entry.fixed {
            Some(len) if data.len() > len => return Err(AbortCode::LENGTH_TOO_HIGH),
            Some(len) if data.len() < len => return Err(AbortCode::LENGTH_TOO_LOW),
            _ => {}
        }
        entry.value = data.to_vec();
        self.writes += 1;
        Ok(())
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        Ok(self.writable(addr)?.fixed)
    }
}
