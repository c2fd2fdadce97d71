//! Each axis's CiA 402 drive objects and the node's manufacturer objects.
//!
//! Axis *a*'s objects are at the index below plus `0x800·a` ([`super::AXIS_OFFSET`]).
//!
//! # CiA 402 (`0x6000 + 0x800·a`)
//!
//! | Index    | Object                          | Type | Access | PDO | Default | Unit |
//! |----------|---------------------------------|------|--------|-----|---------|------|
//! | `0x603F` | Error code                      | u16  | ro | T | 0 | |
//! | `0x6040` | Controlword                     | u16  | rw | R | 0 | |
//! | `0x6041` | Statusword                      | u16  | ro | T | 0 | |
//! | `0x605A` | Quick stop option code          | i16  | rw |   | 2 (ramp, then switch on disabled) | |
//! | `0x605E` | Fault reaction option code      | i16  | rw |   | 2 (quick stop ramp) | |
//! | `0x6060` | Modes of operation              | i8   | rw | R | 0 (none) | |
//! | `0x6061` | Modes of operation display      | i8   | ro | T | 0 | |
//! | `0x6062` | Position demand value           | i32  | ro | T | 0 | 1 pm |
//! | `0x6064` | Position actual value           | i32  | ro | T | 0 | 1 pm |
//! | `0x6065` | Following error window          | u32  | rw |   | `0xFFFF_FFFF` (off) | 1 pm |
//! | `0x6066` | Following error time out        | u16  | rw |   | 0 | ms |
//! | `0x607A` | Target position (CSP)           | i32  | rw | R | 0 | 1 pm |
//! | `0x607D` | Software position limit: 1 min, 2 max | i32 | rw | | full `i32` range | 1 pm |
//! | `0x60B1` | Velocity offset (CSP)           | i32  | rw | R | 0 | 1 pm/s |
//! | `0x60B2` | Torque offset (CSP)             | i16  | rw | R | 0 | 0.1 % of the voltage range |
//! | `0x60C2` | Interpolation time period: 1 value, 2 index | u8, i8 | rw | | 5, −4 (500 µs) | 10^index s |
//! | `0x60F4` | Following error actual value    | i32  | ro | T | 0 | 1 pm |
//! | `0x6502` | Supported drive modes           | u32  | ro |   | bit 16: the cyclic voltage mode | |
//! | `0x67FF` | Device type of the axis         | u32  | ro |   | `0x0002_0192` | |
//!
//! One position increment is 1 pm, as the rest of the wire (CiA 402's position factor is 1).
//!
//! # Modes of operation (`0x6060`)
//!
//! | Value | Mode | Here |
//! |-------|------|------|
//! | 0 | no mode | after reset |
//! | −1 | **cyclic voltage** (manufacturer-specific): the master closes the loop and writes the amplifier voltage `0x2000` each SYNC | implemented |
//! | 8 | cyclic synchronous position (CSP, CiA 402): `0x607A` + offsets each SYNC, the node closes the loop | objects defined; not supported yet (`0x6502` does not list it) |
//!
//! # Manufacturer objects of an axis (`0x2000 + 0x800·a`)
//!
//! | Index    | Object | Type | Access | PDO | Default | Unit |
//! |----------|--------|------|--------|-----|---------|------|
//! | `0x2000` | Target voltage (cyclic voltage mode) | i32 | rw | R | 0 | 1 µV |
//! | `0x2001` | Voltage actual value (after limits and ramps) | i32 | ro | T | 0 | 1 µV |
//! | `0x2002` | Output stage: 1 voltage min, 2 voltage max, 3 slew limit (0 = off), 4 safe stop ramp, 5 rest voltage | i32/u32 | rw | | −500 V, +500 V, 0, 1000 V/s, 0 (the node sets its stage's range and rest at boot) | 1 µV, 0.01 V/s |
//! | `0x2003` | Reading sequence (+1 per TPDO, wraps) | u8 | ro | T | 0 | |
//! | `0x2004` | Applied command sequence (the command sequence in effect at the sample) | u8 | ro | T | 0 | |
//! | `0x2005` | Command sequence (+1 per RPDO, wraps) | u8 | rw | R | 0 | |
//! | `0x2010` | PEA estimate: 1 m̂ (V·s²/m), 2 b̂ (V·s/m), 3 k̂ (V/m) | REAL64 | rw | | Table I of the seed paper | SI |
//! | `0x2011` | PEA bounds: 1 δm, 2 δb, 3 δk, 4 δv_h (V), 5 δv_h′ (V/m) | REAL64 | rw | | the law's defaults | SI |
//! | `0x2012` | Target performance: 1 ζ, 2 w_n (rad/s), 3 α (1/s), 4 e_pss (m) | REAL64 | rw | | the law's defaults | SI |
//! | `0x2013` | Law gains: 1 k_s (V·s/m), 2 ε (V), 3 f_e (V), 4 bias (V) | REAL64 | rw | | the law's defaults | SI |
//!
//! # Node-wide manufacturer objects
//!
//! | Index    | Object | Type | Access | Default | Unit |
//! |----------|--------|------|--------|---------|------|
//! | `0x5000` | Loop rate (expected SYNC rate) | u32 | rw | 2000 (1 ..= 100 000) | Hz |
//! | `0x5001` | Command watchdog (command silence that safe-stops the axes) | u32 | rw | 5000 (100 ..= 10 000 000) | µs |
//! | `0x5002` | Axis count | u8 | const | the node's | |

use super::{
    Access, DataType, Entry, Object, ObjectKind, PdoMapping, Value, axis_index,
    communication::{DEVICE_TYPE_SERVO, LOOP_RATE_HZ},
};

/// `0x6060` value of the manufacturer-specific cyclic voltage mode.
pub const MODE_CYCLIC_VOLTAGE: i8 = -1;
/// `0x6060` value of cyclic synchronous position (CiA 402).
pub const MODE_CSP: i8 = 8;
/// `0x6502` bit of the cyclic voltage mode (bit 16: the first manufacturer-specific mode).
pub const SUPPORTED_CYCLIC_VOLTAGE: u32 = 1 << 16;
/// Default command watchdog, µs: 10 periods of the default loop rate.
pub const COMMAND_WATCHDOG_US: u32 = 10 * 1_000_000 / LOOP_RATE_HZ;
/// Default safe-stop ramp, 0.01 V/s (1000 V/s).
pub const SAFE_STOP_RAMP_CENTI_V_PER_S: u32 = 100_000;
/// The amplifier range the wire can carry, µV (±500 V).
pub const VOLTAGE_LIMIT_UV: i64 = 500_000_000;

/// `0x6040`, the controlword of an axis.
pub const CONTROLWORD: u16 = 0x6040;
/// `0x6041`, the statusword of an axis.
pub const STATUSWORD: u16 = 0x6041;
/// `0x6060`, the modes of operation of an axis.
pub const MODES_OF_OPERATION: u16 = 0x6060;
/// `0x6061`, the modes of operation display of an axis.
pub const MODES_DISPLAY: u16 = 0x6061;
/// `0x6064`, the position actual value of an axis.
pub const POSITION_ACTUAL: u16 = 0x6064;
/// `0x2000`, the target voltage of an axis.
pub const TARGET_VOLTAGE: u16 = 0x2000;
/// `0x2003`, the reading sequence of an axis.
pub const READING_SEQUENCE: u16 = 0x2003;
/// `0x2004`, the applied command sequence of an axis.
pub const APPLIED_SEQUENCE: u16 = 0x2004;
/// `0x2005`, the command sequence of an axis.
pub const COMMAND_SEQUENCE: u16 = 0x2005;

struct Spec {
    index: u16,
    name: &'static str,
    data_type: DataType,
    access: Access,
    pdo: PdoMapping,
    default: i64,
    unit: &'static str,
}

const fn spec(
    index: u16,
    name: &'static str,
    data_type: DataType,
    access: Access,
    pdo: PdoMapping,
    default: i64,
    unit: &'static str,
) -> Spec {
    Spec {
        index,
        name,
        data_type,
        access,
        pdo,
        default,
        unit,
    }
}

use Access::{Const, ReadOnly as Ro, ReadWrite as Rw};
use DataType::{
    Integer8 as I8, Integer16 as I16, Integer32 as I32, Unsigned8 as U8, Unsigned16 as U16,
    Unsigned32 as U32,
};
use PdoMapping::{No, Receive as R, Transmit as T};

/// The VAR objects of one axis, at their axis-0 index.
const AXIS_VARS: [Spec; 20] = [
    spec(TARGET_VOLTAGE, "Target voltage", I32, Rw, R, 0, "1 µV"),
    spec(0x2001, "Voltage actual value", I32, Ro, T, 0, "1 µV"),
    spec(READING_SEQUENCE, "Reading sequence", U8, Ro, T, 0, ""),
    spec(
        APPLIED_SEQUENCE,
        "Applied command sequence",
        U8,
        Ro,
        T,
        0,
        "",
    ),
    spec(COMMAND_SEQUENCE, "Command sequence", U8, Rw, R, 0, ""),
    spec(0x603F, "Error code", U16, Ro, T, 0, ""),
    spec(CONTROLWORD, "Controlword", U16, Rw, R, 0, ""),
    spec(STATUSWORD, "Statusword", U16, Ro, T, 0, ""),
    spec(0x605A, "Quick stop option code", I16, Rw, No, 2, ""),
    spec(0x605E, "Fault reaction option code", I16, Rw, No, 2, ""),
    spec(0x6060, "Modes of operation", I8, Rw, R, 0, ""),
    spec(0x6061, "Modes of operation display", I8, Ro, T, 0, ""),
    spec(0x6062, "Position demand value", I32, Ro, T, 0, "1 pm"),
    spec(
        POSITION_ACTUAL,
        "Position actual value",
        I32,
        Ro,
        T,
        0,
        "1 pm",
    ),
    spec(
        0x6065,
        "Following error window",
        U32,
        Rw,
        No,
        u32::MAX as i64,
        "1 pm",
    ),
    spec(0x6066, "Following error time out", U16, Rw, No, 0, "ms"),
    spec(0x607A, "Target position", I32, Rw, R, 0, "1 pm"),
    spec(0x60B1, "Velocity offset", I32, Rw, R, 0, "1 pm/s"),
    spec(
        0x60B2,
        "Torque offset",
        I16,
        Rw,
        R,
        0,
        "0.1 % of the voltage range",
    ),
    spec(
        0x60F4,
        "Following error actual value",
        I32,
        Ro,
        T,
        0,
        "1 pm",
    ),
];

/// One REAL64 constant of a law record: name, default, unit.
type LawConstant = (&'static str, f64, &'static str);

/// The law's constants (REAL64 records `0x2010–0x2013`): name and default of each sub-index
/// from 1. The defaults are `axis_control::LawConfig::default()`'s (a test keeps them equal).
const LAW_RECORDS: [(u16, &str, &[LawConstant]); 4] = [
    (
        0x2010,
        "PEA estimate",
        &[
            ("m estimate", 4e-4, "V·s²/m"),
            ("b estimate", 16.0, "V·s/m"),
            ("k estimate", 4e5, "V/m"),
        ],
    ),
    (
        0x2011,
        "PEA bounds",
        &[
            ("delta m", 2e-4, "V·s²/m"),
            ("delta b", 8.0, "V·s/m"),
            ("delta k", 2e5, "V/m"),
            ("delta vh", 20.0, "V"),
            ("delta vh slope", 0.0, "V/m"),
        ],
    ),
    (
        0x2012,
        "Target performance",
        &[
            ("zeta", 1.0, ""),
            ("omega n", 1256.64, "rad/s"),
            ("alpha", -1.0, "1/s"),
            ("e pss", 1e-7, "m"),
        ],
    ),
    (
        0x2013,
        "Law gains",
        &[
            ("ks", 500.0, "V·s/m"),
            ("epsilon", 1.0, "V"),
            ("fe", 0.0, "V"),
            ("bias", 5.0, "V"),
        ],
    ),
];

/// The name of an axis's object: the standard name, with " axis a" on a node of several axes.
fn axis_name(name: &str, axis: usize, axes: usize) -> String {
    if axes == 1 {
        name.to_string()
    } else {
        format!("{name} axis {axis}")
    }
}

/// Every drive and manufacturer object of a node with `axes` axes.
pub fn objects(axes: usize) -> Vec<Object> {
    let mut list = Vec::new();
    for axis in 0..axes {
        for s in &AXIS_VARS {
            let entry = Entry::new(
                0,
                axis_name(s.name, axis, axes),
                s.data_type,
                s.access,
                s.pdo,
                Value::Integer(s.default),
                s.unit,
            );
            list.push(Object::var(axis_index(s.index, axis), entry));
        }
        list.extend(axis_compounds(axis, axes));
    }
    list.extend(node_objects(axes));
    list
}

fn rw(sub: u8, name: &str, t: DataType, default: i64, unit: &'static str) -> Entry {
    Entry::new(sub, name, t, Rw, No, Value::Integer(default), unit)
}

/// The ARRAY and RECORD objects of one axis, and its device type.
fn axis_compounds(axis: usize, axes: usize) -> Vec<Object> {
    let name = |n: &str| axis_name(n, axis, axes);
    let volt = |sub, n, d| rw(sub, n, I32, d, "1 µV").limited(-VOLTAGE_LIMIT_UV, VOLTAGE_LIMIT_UV);
    let mut list = vec![
        Object::compound(
            axis_index(0x2002, axis),
            name("Output stage"),
            ObjectKind::Record,
            vec![
                volt(1, "Voltage min", -VOLTAGE_LIMIT_UV),
                volt(2, "Voltage max", VOLTAGE_LIMIT_UV),
                rw(3, "Slew limit", U32, 0, "0.01 V/s").limited(0, 1_000_000_000),
                rw(
                    4,
                    "Safe stop ramp",
                    U32,
                    i64::from(SAFE_STOP_RAMP_CENTI_V_PER_S),
                    "0.01 V/s",
                )
                .limited(1, 1_000_000_000),
                volt(5, "Rest voltage", 0),
            ],
        ),
        Object::compound(
            axis_index(0x607D, axis),
            name("Software position limit"),
            ObjectKind::Array,
            vec![
                rw(1, "Min position limit", I32, i64::from(i32::MIN), "1 pm"),
                rw(2, "Max position limit", I32, i64::from(i32::MAX), "1 pm"),
            ],
        ),
        Object::compound(
            axis_index(0x60C2, axis),
            name("Interpolation time period"),
            ObjectKind::Record,
            vec![
                rw(1, "Interpolation time period value", U8, 5, "10^index s"),
                rw(2, "Interpolation time index", I8, -4, "").limited(-6, 0),
            ],
        ),
        Object::var(
            axis_index(0x6502, axis),
            Entry::new(
                0,
                name("Supported drive modes"),
                U32,
                Ro,
                No,
                Value::Integer(i64::from(SUPPORTED_CYCLIC_VOLTAGE)),
                "",
            ),
        ),
        Object::var(
            axis_index(0x67FF, axis),
            Entry::new(
                0,
                name("Device type"),
                U32,
                Ro,
                No,
                Value::Integer(i64::from(DEVICE_TYPE_SERVO)),
                "",
            ),
        ),
    ];
    list.extend(law_objects(axis, axes));
    list
}

/// The law's REAL64 records of one axis (`0x2010–0x2013`).
fn law_objects(axis: usize, axes: usize) -> Vec<Object> {
    let mut list = Vec::new();
    for (index, record, subs) in LAW_RECORDS {
        let entries = subs
            .iter()
            .zip(1u8..)
            .map(|(&(n, d, unit), sub)| {
                Entry::new(sub, n, DataType::Real64, Rw, No, Value::Real(d), unit)
            })
            .collect();
        list.push(Object::compound(
            axis_index(index, axis),
            axis_name(record, axis, axes),
            ObjectKind::Record,
            entries,
        ));
    }
    list
}

/// The node-wide manufacturer objects (`0x5000–`).
fn node_objects(axes: usize) -> Vec<Object> {
    vec![
        Object::var(
            0x5000,
            rw(0, "Loop rate", U32, i64::from(LOOP_RATE_HZ), "Hz").limited(1, 100_000),
        ),
        Object::var(
            0x5001,
            rw(
                0,
                "Command watchdog",
                U32,
                i64::from(COMMAND_WATCHDOG_US),
                "µs",
            )
            .limited(100, 10_000_000),
        ),
        Object::var(
            0x5002,
            Entry::new(
                0,
                "Axis count",
                U8,
                Const,
                No,
                Value::Integer(axes as i64),
                "",
            ),
        ),
    ]
}

/// The default RPDO mapping of an axis: target voltage, command sequence, controlword
/// (56 bits).
pub fn receive_mapping(axis: usize) -> Vec<u32> {
    mapping(
        axis,
        &[
            (TARGET_VOLTAGE, 32),
            (COMMAND_SEQUENCE, 8),
            (CONTROLWORD, 16),
        ],
    )
}

/// The default TPDO mapping of an axis: statusword, position actual value, reading sequence,
/// applied command sequence (64 bits).
pub fn transmit_mapping(axis: usize) -> Vec<u32> {
    mapping(
        axis,
        &[
            (STATUSWORD, 16),
            (POSITION_ACTUAL, 32),
            (READING_SEQUENCE, 8),
            (APPLIED_SEQUENCE, 8),
        ],
    )
}

fn mapping(axis: usize, objects: &[(u16, u32)]) -> Vec<u32> {
    objects
        .iter()
        .map(|&(index, bits)| u32::from(axis_index(index, axis)) << 16 | bits)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::{Dictionary, PdoMapping};
    use super::*;

    /// Every word of every default mapping names a mappable entry of the right size, in the
    /// right direction, and fills at most the 64 bits of a classical CAN frame.
    #[test]
    fn default_mappings_name_mappable_objects_of_their_size() {
        for axes in 1..=6 {
            let d = Dictionary::node(axes).expect("axes");
            for axis in 0..axes {
                for (words, dir) in [
                    (receive_mapping(axis), PdoMapping::Receive),
                    (transmit_mapping(axis), PdoMapping::Transmit),
                ] {
                    let mut total = 0u32;
                    for w in words {
                        let (index, sub, bits) = ((w >> 16) as u16, (w >> 8) as u8, w & 0xFF);
                        let e = d.entry(index, sub).expect("mapped object exists");
                        assert_eq!(e.pdo, dir, "0x{index:04X}");
                        assert_eq!(e.mapping_word(index), Some(w));
                        total += bits;
                    }
                    assert!(total <= 64, "{total} bits");
                }
            }
        }
    }

    /// By hand: axis 2's TPDO = 0x7041:00 16 bits, 0x7064:00 32, 0x3003:00 8, 0x3004:00 8.
    #[test]
    fn axis_two_mappings_by_hand() {
        assert_eq!(
            transmit_mapping(2),
            vec![0x7041_0010, 0x7064_0020, 0x3003_0008, 0x3004_0008]
        );
        assert_eq!(
            receive_mapping(2),
            vec![0x3000_0020, 0x3005_0008, 0x7040_0010]
        );
    }

    /// The law objects' defaults are the law's own (`axis_control::LawConfig::default()`), on
    /// every axis.
    #[test]
    fn law_objects_default_to_the_laws_defaults() {
        let law = axis_control::LawConfig::default();
        let (p, b, t) = (law.estimate, law.bounds, law.target);
        let want: [(u16, &[f64]); 4] = [
            (0x2010, &[p.m, p.b, p.k]),
            (0x2011, &[b.dm, b.db, b.dk, b.dvh, b.dvh_slope]),
            (0x2012, &[t.zeta, t.omega_n_rad_s, t.alpha_per_s, t.e_pss_m]),
            (0x2013, &[law.ks, law.epsilon_v, law.f_e_v, law.bias_v]),
        ];
        let d = Dictionary::node(6).expect("six axes");
        for axis in 0..6 {
            for (index, values) in want {
                let o = d.object(axis_index(index, axis)).expect("law object");
                assert_eq!(o.entries.len(), values.len() + 1);
                for (sub, &v) in (1u8..).zip(values) {
                    let e = o.entry(sub).expect("sub");
                    assert_eq!(e.default, Value::Real(v), "0x{index:04X}:{sub}");
                }
            }
        }
    }

    #[test]
    fn axis_objects_sit_at_their_offsets_and_no_further() {
        let d = Dictionary::node(3).expect("three axes");
        assert_eq!(
            d.entry(0x6040, 0).map(|e| e.name.as_str()),
            Some("Controlword axis 0")
        );
        assert_eq!(
            d.entry(0x7040, 0).map(|e| e.name.as_str()),
            Some("Controlword axis 2")
        );
        assert!(d.object(0x7840).is_none());
        assert_eq!(
            d.entry(0x5002, 0).map(|e| e.default.clone()),
            Some(Value::Integer(3))
        );
        let one = Dictionary::node(1).expect("one axis");
        assert_eq!(
            one.entry(0x6040, 0).map(|e| e.name.as_str()),
            Some("Controlword")
        );
    }
}
