//! Shared pieces of the PDO tests: the node's store with set values, and a map of objects
//! that can hold what the store refuses (a valid PDO mapping a missing object, ...).
#![allow(dead_code)]

use std::collections::BTreeMap;

use can_driver::dictionary::Dictionary;
use can_driver::dictionary::store::ObjectStore;
use can_driver::sdo::{AbortCode, ObjectAccess, ObjectAddress};

/// The node id of every test: the pre-defined COB-IDs end in 5 (TPDO1 0x185, RPDO1 0x205).
pub const NODE: u8 = 5;

/// The store of a node with `axes` axes, node id 5, every default.
pub fn store(axes: usize) -> ObjectStore {
    ObjectStore::new(Dictionary::node(axes).expect("1 to 6 axes"), NODE)
}

/// Writes `value`'s `len` low bytes (little-endian) to `index:sub` through the SDO access,
/// as a master's download would; the abort code if the store refuses it.
pub fn sdo_write(store: &mut ObjectStore, index: u16, sub: u8, value: u32, len: usize) {
    let bytes = value.to_le_bytes();
    store
        .write(ObjectAddress::new(index, sub), &bytes[..len])
        .unwrap_or_else(|code| panic!("{index:04X}:{sub:02X} = {value:#X} refused: {code}"));
}

/// Objects as raw bytes: reads answer the bytes held, `0x06020000` for an index with no
/// entry, `0x06090011` for a missing sub of a present index; a write must have the held
/// length (`0x06070012` / `0x06070013`).
#[derive(Debug, Clone, Default)]
pub struct Objects {
    pub values: BTreeMap<ObjectAddress, Vec<u8>>,
}

impl Objects {
    pub fn set(&mut self, index: u16, sub: u8, bytes: &[u8]) {
        self.values
            .insert(ObjectAddress::new(index, sub), bytes.to_vec());
    }

    pub fn set_u32(&mut self, index: u16, sub: u8, value: u32) {
        self.set(index, sub, &value.to_le_bytes());
    }

    /// A TPDO or RPDO communication record (subs 1, 2) and its mapping (sub 0 and words).
    pub fn pdo(&mut self, communication_index: u16, cob_id: u32, transmission: u8, words: &[u32]) {
        self.set_u32(communication_index, 1, cob_id);
        self.set(communication_index, 2, &[transmission]);
        let mapping = communication_index + 0x200;
        self.set(mapping, 0, &[words.len() as u8]);
        for (sub, word) in (1u8..).zip(words) {
            self.set_u32(mapping, sub, *word);
        }
    }

    fn get(&self, addr: ObjectAddress) -> Result<&Vec<u8>, AbortCode> {
        self.values.get(&addr).ok_or_else(|| {
            let index_present = self.values.keys().any(|a| a.index == addr.index);
            if index_present {
                AbortCode::NO_SUBINDEX
            } else {
                AbortCode::NO_OBJECT
            }
        })
    }
}

impl ObjectAccess for Objects {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        self.get(addr).cloned()
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        let held = self.get(addr)?.len();
        if data.len() > held {
            return Err(AbortCode::LENGTH_TOO_HIGH);
        }
        if data.len() < held {
            return Err(AbortCode::LENGTH_TOO_LOW);
        }
        self.values.insert(addr, data.to_vec());
        Ok(())
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        Ok(Some(self.get(addr)?.len()))
    }
}
