//! The node's CANopen object dictionary: one table, from which the EDS is generated.
//!
//! A flexstage node is a CiA 301 device with one CiA 402 drive per piezo axis (1 to 6 axes),
//! the axes at the multi-axis offset of `0x800` ([`AXIS_OFFSET`]). [`Dictionary::node`]
//! builds the table for an axis count; [`eds::write`] turns it into the electronic data sheet
//! (CiA 306) that CANopen masters load (`can-driver/flexstage.eds` is the 3-axis one).
//!
//! # Where the objects are
//!
//! | Range            | Holds                                                            | Module            |
//! |------------------|------------------------------------------------------------------|-------------------|
//! | `0x1000–0x1FFF`  | CiA 301 communication: identity, error register and history, SYNC, EMCY, heartbeats, SDO server, PDO communication and mapping parameters | [`communication`] |
//! | `0x2000 + 0x800·a` | axis *a*'s manufacturer objects: target voltage of the cyclic voltage mode, output stage limits, sequence counters, the law's PEA constants | [`drive`] |
//! | `0x5000–0x5FFF`  | node-wide manufacturer objects: loop rate, command watchdog, axis count | [`drive`] |
//! | `0x6000 + 0x800·a` | axis *a*'s CiA 402 drive objects: controlword, statusword, modes, positions, limits, interpolation period | [`drive`] |
//!
//! # Units on the wire
//!
//! | Quantity         | Step (1 LSB)   | Objects                                     |
//! |------------------|----------------|---------------------------------------------|
//! | position         | 1 pm (`i32`, one CiA 402 *increment*) | `0x6062`, `0x6064`, `0x6065`, `0x607A`, `0x607D`, `0x60F4` |
//! | voltage          | 1 µV (`i32`)   | `0x2000`, `0x2001`, `0x2002:01/02/05`       |
//! | ramp / slew rate | 0.01 V/s (`u32`) | `0x2002:03/04`                            |
//! | time             | as each object says (µs, ms, or 10^index s for `0x60C2`) |         |
//! | law constants    | SI, `REAL64`   | `0x2010–0x2013`                             |

pub mod communication;
pub mod drive;
pub mod eds;
pub mod store;

use crate::ids::MAX_AXES;

/// Offset between the CiA 402 objects of consecutive axes (CiA 402-1, multiple logical
/// devices), applied to the profile area `0x6000–0x67FF` and, by the same rule, to the axis
/// manufacturer objects from `0x2000`.
pub const AXIS_OFFSET: u16 = 0x800;

/// A CANopen basic data type (CiA 301 Table 44), with its index in the dictionary's data type
/// area (the `DataType=` code of an EDS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataType {
    /// `0x0001` BOOLEAN.
    Boolean,
    /// `0x0002` INTEGER8.
    Integer8,
    /// `0x0003` INTEGER16.
    Integer16,
    /// `0x0004` INTEGER32.
    Integer32,
    /// `0x0005` UNSIGNED8.
    Unsigned8,
    /// `0x0006` UNSIGNED16.
    Unsigned16,
    /// `0x0007` UNSIGNED32.
    Unsigned32,
    /// `0x0009` VISIBLE_STRING.
    VisibleString,
    /// `0x0011` REAL64 (IEEE 754 double).
    Real64,
}

impl DataType {
    /// The type's code (CiA 301 Table 44).
    pub const fn code(self) -> u16 {
        match self {
            DataType::Boolean => 0x0001,
            DataType::Integer8 => 0x0002,
            DataType::Integer16 => 0x0003,
            DataType::Integer32 => 0x0004,
            DataType::Unsigned8 => 0x0005,
            DataType::Unsigned16 => 0x0006,
            DataType::Unsigned32 => 0x0007,
            DataType::VisibleString => 0x0009,
            DataType::Real64 => 0x0011,
        }
    }

    /// Size of a value, bits; `None` for a string, whose length is its value's.
    pub const fn bits(self) -> Option<u8> {
        match self {
            DataType::Boolean | DataType::Integer8 | DataType::Unsigned8 => Some(8),
            DataType::Integer16 | DataType::Unsigned16 => Some(16),
            DataType::Integer32 | DataType::Unsigned32 => Some(32),
            DataType::Real64 => Some(64),
            DataType::VisibleString => None,
        }
    }

    /// The range of an integer type, as `(min, max)`; `None` for strings and reals.
    pub const fn integer_range(self) -> Option<(i64, i64)> {
        match self {
            DataType::Boolean => Some((0, 1)),
            DataType::Integer8 => Some((i8::MIN as i64, i8::MAX as i64)),
            DataType::Integer16 => Some((i16::MIN as i64, i16::MAX as i64)),
            DataType::Integer32 => Some((i32::MIN as i64, i32::MAX as i64)),
            DataType::Unsigned8 => Some((0, u8::MAX as i64)),
            DataType::Unsigned16 => Some((0, u16::MAX as i64)),
            DataType::Unsigned32 => Some((0, u32::MAX as i64)),
            DataType::VisibleString | DataType::Real64 => None,
        }
    }
}

/// Who may read and write an entry, by SDO (CiA 306 `AccessType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Access {
    /// Read only, and the value never changes.
    Const,
    /// Read only; the node changes it.
    ReadOnly,
    /// Read and write.
    ReadWrite,
}

/// Whether an entry may be mapped into a PDO, and in which direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PdoMapping {
    /// Not mappable.
    No,
    /// Into a transmit PDO (node → master): a value the node produces.
    Transmit,
    /// Into a receive PDO (master → node): a value the master writes cyclically.
    Receive,
}

/// An entry's default value, as it is written in the EDS.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// An integer (signed or unsigned, within the entry's type).
    Integer(i64),
    /// The node id plus a constant (a COB-ID of the pre-defined connection set):
    /// `$NODEID+0x…` in the EDS.
    NodeIdPlus(u32),
    /// A REAL64.
    Real(f64),
    /// A VISIBLE_STRING.
    Text(String),
}

impl Value {
    /// The value for a node id (`NodeIdPlus` resolved).
    pub fn resolve(&self, node_id: u8) -> Value {
        match self {
            Value::NodeIdPlus(base) => Value::Integer(i64::from(*base) + i64::from(node_id)),
            other => other.clone(),
        }
    }
}

/// One sub-index of an object: what a master reads or writes at `index:sub`.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The sub-index (0 for a variable).
    pub sub: u8,
    /// The parameter name (CiA 301/402 wording for standard objects).
    pub name: String,
    /// Data type.
    pub data_type: DataType,
    /// Access by SDO.
    pub access: Access,
    /// PDO mapping.
    pub pdo: PdoMapping,
    /// Default value (what the node holds after reset).
    pub default: Value,
    /// Lowest value accepted by a write, if narrower than the type.
    pub low: Option<i64>,
    /// Highest value accepted by a write, if narrower than the type.
    pub high: Option<i64>,
    /// Unit of one LSB, for documentation ("1 pm", "ms", "" for none).
    pub unit: &'static str,
}

impl Entry {
    /// An entry with no limits narrower than its type.
    pub fn new(
        sub: u8,
        name: impl Into<String>,
        data_type: DataType,
        access: Access,
        pdo: PdoMapping,
        default: Value,
        unit: &'static str,
    ) -> Self {
        Self {
            sub,
            name: name.into(),
            data_type,
            access,
            pdo,
            default,
            low: None,
            high: None,
            unit,
        }
    }

    /// The same entry with a write range `low ..= high`.
    pub fn limited(mut self, low: i64, high: i64) -> Self {
        self.low = Some(low);
        self.high = Some(high);
        self
    }

    /// The PDO mapping word of this entry (CiA 301 §7.5.2.36): index in bits 16–31,
    /// sub-index in 8–15, length in bits in 0–7; `None` for an entry that is not mappable.
    pub fn mapping_word(&self, index: u16) -> Option<u32> {
        if self.pdo == PdoMapping::No {
            return None;
        }
        let bits = self.data_type.bits()?;
        Some(u32::from(index) << 16 | u32::from(self.sub) << 8 | u32::from(bits))
    }
}

/// The object code of an object (CiA 301 Table 42; CiA 306 `ObjectType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectKind {
    /// `0x7` VAR: one value at sub-index 0.
    Var,
    /// `0x8` ARRAY: sub-index 0 is the count, the rest share one type.
    Array,
    /// `0x9` RECORD: sub-index 0 is the highest sub-index, the rest have their own types.
    Record,
}

impl ObjectKind {
    /// The object code.
    pub const fn code(self) -> u8 {
        match self {
            ObjectKind::Var => 0x7,
            ObjectKind::Array => 0x8,
            ObjectKind::Record => 0x9,
        }
    }
}

/// One object of the dictionary, with its entries in sub-index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The index.
    pub index: u16,
    /// The object's name.
    pub name: String,
    /// VAR, ARRAY or RECORD.
    pub kind: ObjectKind,
    /// The entries: one (sub 0) for a VAR; sub 0 first for an ARRAY or RECORD.
    pub entries: Vec<Entry>,
}

impl Object {
    /// A VAR object: one entry at sub-index 0 with the object's name.
    pub fn var(index: u16, entry: Entry) -> Self {
        Self {
            index,
            name: entry.name.clone(),
            kind: ObjectKind::Var,
            entries: vec![entry],
        }
    }

    /// A RECORD or ARRAY: sub-index 0 ("Highest sub-index supported", UNSIGNED8, read only)
    /// holds the highest sub-index of `entries`, which come after it.
    pub fn compound(
        index: u16,
        name: impl Into<String>,
        kind: ObjectKind,
        entries: Vec<Entry>,
    ) -> Self {
        let highest = entries.iter().map(|e| e.sub).max().unwrap_or(0);
        let mut all = Vec::with_capacity(entries.len() + 1);
        all.push(Entry::new(
            0,
            "Highest sub-index supported",
            DataType::Unsigned8,
            Access::ReadOnly,
            PdoMapping::No,
            Value::Integer(i64::from(highest)),
            "",
        ));
        all.extend(entries);
        Self {
            index,
            name: name.into(),
            kind,
            entries: all,
        }
    }

    /// The entry at a sub-index.
    pub fn entry(&self, sub: u8) -> Option<&Entry> {
        self.entries.iter().find(|e| e.sub == sub)
    }
}

/// The identity of the node (object `0x1018`) and its device information in the EDS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    /// `0x1018:01` vendor id. flexstage has no CiA vendor id: 0, which a lab building its own
    /// node replaces with its own.
    pub vendor_id: u32,
    /// `0x1018:02` product code.
    pub product_code: u32,
    /// `0x1018:03` revision number: major version in bits 16–31, minor in 0–15.
    pub revision: u32,
    /// `0x1008` manufacturer device name.
    pub device_name: &'static str,
    /// `0x100A` manufacturer software version.
    pub software_version: &'static str,
}

impl Identity {
    /// The reference node of this crate version.
    pub fn flexstage() -> Self {
        let major: u32 = env!("CARGO_PKG_VERSION_MAJOR").parse().unwrap_or(0);
        let minor: u32 = env!("CARGO_PKG_VERSION_MINOR").parse().unwrap_or(0);
        Self {
            vendor_id: 0,
            product_code: PRODUCT_CODE,
            revision: major << 16 | minor,
            device_name: "flexstage stage node",
            software_version: env!("CARGO_PKG_VERSION"),
        }
    }
}

/// `0x1018:02` of a flexstage node: "FS" and the profile number 402 (`0x4653_0192`).
pub const PRODUCT_CODE: u32 = 0x4653_0192;

/// The table could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DictionaryError {
    /// The axis count is outside 1 ..= 6.
    #[error("axis count {axes} is outside 1..={max}")]
    AxisCount {
        /// The count asked for.
        axes: usize,
        /// The largest supported.
        max: usize,
    },
}

/// A node's object dictionary: every object, in index order.
#[derive(Debug, Clone, PartialEq)]
pub struct Dictionary {
    axes: usize,
    identity: Identity,
    objects: Vec<Object>,
}

impl Dictionary {
    /// The dictionary of a flexstage node with `axes` CiA 402 axes (1 ..= 6).
    pub fn node(axes: usize) -> Result<Self, DictionaryError> {
        if axes == 0 || axes > MAX_AXES {
            return Err(DictionaryError::AxisCount {
                axes,
                max: MAX_AXES,
            });
        }
        let identity = Identity::flexstage();
        let mut objects = communication::objects(axes, &identity);
        objects.extend(drive::objects(axes));
        objects.sort_by_key(|o| o.index);
        Ok(Self {
            axes,
            identity,
            objects,
        })
    }

    /// The number of axes.
    pub fn axes(&self) -> usize {
        self.axes
    }

    /// The node's identity.
    pub fn identity(&self) -> &Identity {
        &self.identity
    }

    /// Every object, in index order.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// The object at an index.
    pub fn object(&self, index: u16) -> Option<&Object> {
        self.objects
            .binary_search_by_key(&index, |o| o.index)
            .ok()
            .map(|i| &self.objects[i])
    }

    /// The entry at `index:sub`.
    pub fn entry(&self, index: u16, sub: u8) -> Option<&Entry> {
        self.object(index)?.entry(sub)
    }
}

/// The index of a per-axis object: `base + 0x800·axis` (CiA 402 multi-axis offset).
pub const fn axis_index(base: u16, axis: usize) -> u16 {
    base + AXIS_OFFSET * axis as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_counts_outside_one_to_six_are_refused() {
        assert_eq!(
            Dictionary::node(0),
            Err(DictionaryError::AxisCount { axes: 0, max: 6 })
        );
        assert_eq!(
            Dictionary::node(7),
            Err(DictionaryError::AxisCount { axes: 7, max: 6 })
        );
        for axes in 1..=6 {
            assert_eq!(Dictionary::node(axes).map(|d| d.axes()), Ok(axes));
        }
    }

    /// CiA 301 §7.5.2.36's example form: index 0x6041, sub 0, 16 bits → 0x6041_0010.
    #[test]
    fn mapping_words_by_hand() {
        let d = Dictionary::node(2).expect("two axes");
        let statusword = d.entry(0x6041, 0).expect("0x6041");
        assert_eq!(statusword.mapping_word(0x6041), Some(0x6041_0010));
        let position = d.entry(0x6864, 0).expect("axis 1 position actual value");
        assert_eq!(position.mapping_word(0x6864), Some(0x6864_0020));
        let name = d.entry(0x1008, 0).expect("0x1008");
        assert_eq!(name.mapping_word(0x1008), None);
    }

    #[test]
    fn lookup_finds_every_object_and_nothing_else() {
        let d = Dictionary::node(3).expect("three axes");
        for o in d.objects() {
            assert_eq!(d.object(o.index).map(|f| f.index), Some(o.index));
        }
        assert!(d.object(0x1002).is_none());
        assert!(d.entry(0x1018, 5).is_none());
    }
}
