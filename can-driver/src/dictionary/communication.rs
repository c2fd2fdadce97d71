//! The CiA 301 communication objects (`0x1000–0x1FFF`) of a flexstage node.
//!
//! | Index           | Object                              | Default                                  |
//! |-----------------|-------------------------------------|------------------------------------------|
//! | `0x1000`        | device type                         | `0x0002_0192` (one servo drive, CiA 402); `0xFFFF_0192` with several axes, each axis's own at `0x67FF + 0x800·a` |
//! | `0x1001`        | error register                      | 0; a node sets it with each EMCY         |
//! | `0x1003`        | pre-defined error field, 8 deep: error code in bits 0–15, the axis in 16–23 (`0xFF` the node) | empty; a node records each EMCY's error, newest at sub 1; writing 0 to sub 0 clears it |
//! | `0x1005`        | COB-ID SYNC                         | `0x80` (consumer)                        |
//! | `0x1006`        | communication cycle period, µs      | 500 (2 kHz, [`LOOP_RATE_HZ`])            |
//! | `0x1019`        | synchronous counter overflow value: 0 the SYNC has no data, 2–240 it carries a counter (1 and 241–255 reserved); changed only while `0x1006` is 0 | 0 |
//! | `0x1008–0x100A` | device name, hardware and software version | text                              |
//! | `0x1014`        | COB-ID EMCY                         | `0x80 + node`                            |
//! | `0x1016:01`     | consumer heartbeat time: producer node in bits 16–23, ms in 0–15 | 0 (not watched) |
//! | `0x1017`        | producer heartbeat time, ms         | 100 ([`HEARTBEAT_PERIOD_MS`])            |
//! | `0x1018`        | identity: vendor, product, revision, serial | [`super::Identity`]              |
//! | `0x1029:01`     | error behaviour on a communication error: 0 to pre-operational (if operational), 1 no change, 2 to stopped | 0 ([`ERROR_BEHAVIOUR_PRE_OPERATIONAL`]) |
//! | `0x1200`        | SDO server: COB-IDs                 | `0x600 + node`, `0x580 + node`           |
//! | `0x1400 + a`    | RPDO *a+1* communication: COB-ID, transmission type | see below                |
//! | `0x1600 + a`    | RPDO *a+1* mapping                  | axis *a*: target voltage, command sequence, controlword |
//! | `0x1800 + a`    | TPDO *a+1* communication: COB-ID, transmission type, inhibit time, event timer | see below |
//! | `0x1A00 + a`    | TPDO *a+1* mapping                  | axis *a*: statusword, position actual value, reading sequence, applied command sequence |
//!
//! # Default PDOs
//!
//! One receive and one transmit PDO per axis, both synchronous (transmission type 1): the TPDO
//! is sampled and sent at each SYNC, and what an RPDO carries takes effect at the next SYNC.
//!
//! | PDO     | Axis | Default COB-ID (valid)     | Mapping (bits)                                       |
//! |---------|------|----------------------------|------------------------------------------------------|
//! | RPDO a+1 | a   | `0x200 + 0x100·a + node` for a < 4 | `0x2000+0x800a:00` target voltage (32), `0x2005+0x800a:00` command sequence (8), `0x6040+0x800a:00` controlword (16) |
//! | TPDO a+1 | a   | `0x180 + 0x100·a + node` for a < 4 | `0x6041+0x800a:00` statusword (16), `0x6064+0x800a:00` position actual value (32), `0x2003+0x800a:00` reading sequence (8), `0x2004+0x800a:00` applied command sequence (8) |
//!
//! CiA 301's pre-defined connection set has four PDOs of each direction per node. The fifth
//! and sixth (axes 4 and 5) are valid with the ids `0x1C0 + 0x100·(a−4) + node` (RPDO
//! `0x240 + …`): the pre-defined ids of node `node + 64`, which is why a stage node's id is
//! 1–63 ([`NodeId::MAX_STAGE`](crate::NodeId::MAX_STAGE)) and why the bus must have no node
//! above 64 but the controller (127) and tools that use no PDOs. A master remaps them, or
//! others, by SDO in pre-operational.

use super::{
    Access, DataType, Entry, Identity, Object, ObjectKind, PdoMapping, Value, axis_index, drive,
};

/// The node's default loop (SYNC) rate, Hz.
pub const LOOP_RATE_HZ: u32 = 2000;
/// The node's default heartbeat period, ms.
pub const HEARTBEAT_PERIOD_MS: u16 = 100;
/// CiA 402's profile number in the device type (`0x1000` bits 0–15).
pub const PROFILE_402: u32 = 0x0192;
/// Object `0x1001`, the error register (CiA 301 §7.5.2.2).
pub const ERROR_REGISTER: u16 = 0x1001;
/// Depth of the pre-defined error field (`0x1003`).
pub const ERROR_HISTORY_DEPTH: u8 = 8;
/// Bit 31 of a PDO COB-ID: the PDO is not valid (not sent or received).
pub const COB_ID_INVALID: u32 = 0x8000_0000;
/// Object `0x1019`, the synchronous counter overflow value (CiA 301 §7.5.2.22): the SYNC
/// length a node expects, 0 bytes while it is 0, 1 byte (the counter) while it is 2–240.
pub const SYNC_COUNTER_OVERFLOW: u16 = 0x1019;
/// The largest synchronous counter overflow value, and so the largest SYNC counter.
pub const SYNC_COUNTER_MAX: u8 = 240;
/// Object `0x1006`, the communication cycle period, µs (CiA 301 §7.5.2.6).
pub const COMMUNICATION_CYCLE_PERIOD: u16 = 0x1006;
/// Object `0x1029` (error behaviour); its sub 1 is the communication error's.
pub const ERROR_BEHAVIOUR: u16 = 0x1029;
/// `0x1029:01` = 0: a communication error moves an operational node to pre-operational
/// (CiA 301 §7.5.2.32; the default).
pub const ERROR_BEHAVIOUR_PRE_OPERATIONAL: u8 = 0;
/// `0x1029:01` = 1: a communication error leaves the NMT state as it is.
pub const ERROR_BEHAVIOUR_NO_CHANGE: u8 = 1;
/// `0x1029:01` = 2: a communication error moves the node to stopped.
pub const ERROR_BEHAVIOUR_STOPPED: u8 = 2;
/// Transmission type of a synchronous PDO sent (TPDO) or applied (RPDO) at every SYNC.
pub const SYNCHRONOUS_EVERY_SYNC: u8 = 1;

/// The device type of one CiA 402 servo drive (CiA 402-1: additional information 0x0002).
pub const DEVICE_TYPE_SERVO: u32 = 0x0002_0000 | PROFILE_402;
/// The device type of a node with several logical devices (CiA 301 §7.5.2.1: additional
/// information `0xFFFF`; each device's own at `0x67FF + 0x800·a`).
pub const DEVICE_TYPE_MULTIPLE: u32 = 0xFFFF_0000 | PROFILE_402;

fn ro(sub: u8, name: &str, t: DataType, default: Value, unit: &'static str) -> Entry {
    Entry::new(
        sub,
        name,
        t,
        Access::ReadOnly,
        PdoMapping::No,
        default,
        unit,
    )
}

fn rw(sub: u8, name: &str, t: DataType, default: Value, unit: &'static str) -> Entry {
    Entry::new(
        sub,
        name,
        t,
        Access::ReadWrite,
        PdoMapping::No,
        default,
        unit,
    )
}

fn text(name: &str, value: &str) -> Entry {
    Entry::new(
        0,
        name,
        DataType::VisibleString,
        Access::Const,
        PdoMapping::No,
        Value::Text(value.to_string()),
        "",
    )
}

/// The communication objects of a node with `axes` axes.
pub fn objects(axes: usize, identity: &Identity) -> Vec<Object> {
    let mut list = device_objects(axes, identity);
    list.extend(service_objects());
    for axis in 0..axes {
        list.extend(pdo_objects(axis));
    }
    list
}

fn u32_ro(sub: u8, name: &str, default: Value) -> Entry {
    ro(sub, name, DataType::Unsigned32, default, "")
}

fn u32_rw(sub: u8, name: &str, default: Value, unit: &'static str) -> Entry {
    rw(sub, name, DataType::Unsigned32, default, unit)
}

/// Device type, error register and history, names and identity.
fn device_objects(axes: usize, identity: &Identity) -> Vec<Object> {
    let device_type = if axes == 1 {
        DEVICE_TYPE_SERVO
    } else {
        DEVICE_TYPE_MULTIPLE
    };
    let errors = (1..=ERROR_HISTORY_DEPTH)
        .map(|sub| u32_ro(sub, "Standard error field", int(0)))
        .collect();
    let mut error_field =
        Object::compound(0x1003, "Pre-defined error field", ObjectKind::Array, errors);
    // Sub 0 counts the errors held (not the highest sub-index) and is written 0 to clear.
    error_field.entries[0] =
        rw(0, "Number of errors", DataType::Unsigned8, int(0), "").limited(0, 0);
    let error_register = Entry::new(
        0,
        "Error register",
        DataType::Unsigned8,
        Access::ReadOnly,
        PdoMapping::Transmit,
        int(0),
        "",
    );
    let identity_entries = vec![
        u32_ro(1, "Vendor-ID", int(identity.vendor_id)),
        u32_ro(2, "Product code", int(identity.product_code)),
        u32_ro(3, "Revision number", int(identity.revision)),
        u32_ro(4, "Serial number", int(0)),
    ];
    vec![
        Object::var(0x1000, u32_ro(0, "Device type", int(device_type))),
        Object::var(ERROR_REGISTER, error_register),
        error_field,
        Object::var(
            0x1008,
            text("Manufacturer device name", identity.device_name),
        ),
        Object::var(0x1009, text("Manufacturer hardware version", "reference")),
        Object::var(
            0x100A,
            text("Manufacturer software version", identity.software_version),
        ),
        Object::compound(
            0x1018,
            "Identity object",
            ObjectKind::Record,
            identity_entries,
        ),
    ]
}

/// SYNC, EMCY, heartbeats and the SDO server's COB-IDs.
fn service_objects() -> Vec<Object> {
    let period_us = int(1_000_000 / LOOP_RATE_HZ);
    let heartbeat_ms = int(u32::from(HEARTBEAT_PERIOD_MS));
    vec![
        Object::var(0x1005, u32_rw(0, "COB-ID SYNC", int(0x80), "")),
        Object::var(
            COMMUNICATION_CYCLE_PERIOD,
            u32_rw(0, "Communication cycle period", period_us, "µs"),
        ),
        Object::var(
            SYNC_COUNTER_OVERFLOW,
            rw(
                0,
                "Synchronous counter overflow value",
                DataType::Unsigned8,
                int(0),
                "",
            )
            .limited(0, i64::from(SYNC_COUNTER_MAX)),
        ),
        Object::var(
            0x1014,
            u32_rw(0, "COB-ID EMCY", Value::NodeIdPlus(0x80), ""),
        ),
        Object::compound(
            0x1016,
            "Consumer heartbeat time",
            ObjectKind::Array,
            vec![u32_rw(1, "Consumer heartbeat time", int(0), "ms")],
        ),
        Object::var(
            0x1017,
            rw(
                0,
                "Producer heartbeat time",
                DataType::Unsigned16,
                heartbeat_ms,
                "ms",
            ),
        ),
        Object::compound(
            ERROR_BEHAVIOUR,
            "Error behavior",
            ObjectKind::Array,
            vec![rw(
                1,
                "Communication error",
                DataType::Unsigned8,
                int(u32::from(ERROR_BEHAVIOUR_PRE_OPERATIONAL)),
                "",
            )],
        ),
        Object::compound(
            0x1200,
            "SDO server parameter",
            ObjectKind::Record,
            vec![
                u32_ro(1, "COB-ID client to server", Value::NodeIdPlus(0x600)),
                u32_ro(2, "COB-ID server to client", Value::NodeIdPlus(0x580)),
            ],
        ),
    ]
}

fn int(v: u32) -> Value {
    Value::Integer(i64::from(v))
}

/// The default COB-ID of PDO number `axis + 1`, `base` 0x180 (TPDO) or 0x200 (RPDO).
fn default_cob_id(base: u32, axis: usize) -> Value {
    let axis = axis as u32;
    if axis < 4 {
        Value::NodeIdPlus(base + 0x100 * axis)
    } else {
        Value::NodeIdPlus(base + 0x40 + 0x100 * (axis - 4))
    }
}

/// A PDO mapping parameter: sub 0 the number of mapped objects, subs 1–8 the words.
fn mapping_object(index: u16, name: String, words: &[u32]) -> Object {
    let entries = (1..=8u8)
        .map(|sub| {
            let word = words.get(usize::from(sub) - 1).copied().unwrap_or(0);
            u32_rw(sub, &format!("Mapped object {sub}"), int(word), "")
        })
        .collect();
    let mut object = Object::compound(index, name, ObjectKind::Record, entries);
    let count = int(words.len() as u32);
    object.entries[0] = rw(
        0,
        "Number of mapped objects",
        DataType::Unsigned8,
        count,
        "",
    )
    .limited(0, 8);
    object
}

/// The four objects of axis `axis`'s two PDOs: RPDO and TPDO communication and mapping.
fn pdo_objects(axis: usize) -> [Object; 4] {
    let n = axis + 1;
    let a = axis as u16;
    let transmission = || {
        let sync = int(u32::from(SYNCHRONOUS_EVERY_SYNC));
        rw(2, "Transmission type", DataType::Unsigned8, sync, "")
    };
    let rpdo = vec![
        u32_rw(1, "COB-ID used by RPDO", default_cob_id(0x200, axis), ""),
        transmission(),
    ];
    let tpdo = vec![
        u32_rw(1, "COB-ID used by TPDO", default_cob_id(0x180, axis), ""),
        transmission(),
        rw(3, "Inhibit time", DataType::Unsigned16, int(0), "100 µs"),
        rw(5, "Event timer", DataType::Unsigned16, int(0), "ms"),
    ];
    [
        Object::compound(
            0x1400 + a,
            format!("RPDO{n} communication parameter"),
            ObjectKind::Record,
            rpdo,
        ),
        mapping_object(
            0x1600 + a,
            format!("RPDO{n} mapping parameter"),
            &drive::receive_mapping(axis),
        ),
        Object::compound(
            0x1800 + a,
            format!("TPDO{n} communication parameter"),
            ObjectKind::Record,
            tpdo,
        ),
        mapping_object(
            0x1A00 + a,
            format!("TPDO{n} mapping parameter"),
            &drive::transmit_mapping(axis),
        ),
    ]
}

/// The index of axis `axis`'s own device type (CiA 301 §7.5.2.1, several logical devices).
pub const fn axis_device_type_index(axis: usize) -> u16 {
    axis_index(0x67FF, axis)
}

#[cfg(test)]
mod tests {
    use super::super::Dictionary;
    use super::*;

    /// The pre-defined connection set (CiA 301 Table 72) for node 5, by hand: TPDO1 0x185,
    /// RPDO1 0x205, TPDO4 0x485, RPDO4 0x505; the fifth and sixth on node 69's TPDO1 and RPDO2.
    #[test]
    fn pdo_cob_ids_follow_the_predefined_connection_set() {
        let d = Dictionary::node(6).expect("six axes");
        let cob = |index: u16| d.entry(index, 1).expect("sub 1").default.resolve(5);
        assert_eq!(cob(0x1800), Value::Integer(0x185));
        assert_eq!(cob(0x1400), Value::Integer(0x205));
        assert_eq!(cob(0x1803), Value::Integer(0x485));
        assert_eq!(cob(0x1403), Value::Integer(0x505));
        assert_eq!(cob(0x1804), Value::Integer(0x1C5));
        assert_eq!(cob(0x1405), Value::Integer(0x345));
        assert!(d.object(0x1806).is_none());
        assert!(d.object(0x1A06).is_none());
    }

    #[test]
    fn device_type_names_one_drive_or_several() {
        let one = Dictionary::node(1).expect("one axis");
        assert_eq!(
            one.entry(0x1000, 0).expect("0x1000").default,
            Value::Integer(0x0002_0192)
        );
        let three = Dictionary::node(3).expect("three axes");
        assert_eq!(
            three.entry(0x1000, 0).expect("0x1000").default,
            Value::Integer(0xFFFF_0192)
        );
        for axis in 0..3 {
            let own = three
                .entry(axis_device_type_index(axis), 0)
                .expect("axis device type");
            assert_eq!(own.default, Value::Integer(0x0002_0192));
        }
        assert_eq!(axis_device_type_index(1), 0x6FFF);
    }
}
