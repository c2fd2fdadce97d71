//! The electronic data sheet (EDS, CiA 306 v1.3) of a [`Dictionary`].
//!
//! An EDS is an INI file: `[FileInfo]`, `[DeviceInfo]`, `[DummyUsage]`, `[Comments]`, the
//! three object lists (`[MandatoryObjects]`, `[OptionalObjects]`, `[ManufacturerObjects]`),
//! then one section per object (`[6041]`) and, for an ARRAY or RECORD, one per sub-index
//! (`[1018sub2]`, sub-index in hex). Each entry gives `ParameterName`, `ObjectType`,
//! `DataType` (CiA 301 Table 44 code), `AccessType` (`const`, `ro`, `rw`, and `rww` / `rwr`
//! for an entry a receive / transmit PDO carries), `DefaultValue` (`$NODEID+0x180` where the
//! node id is added), `PDOMapping`, and `LowLimit` / `HighLimit` where narrower than the type.
//!
//! The output is deterministic (no creation date), so the committed file can be compared with
//! the generated one byte for byte.

use std::fmt::Write;

use super::{Access, DataType, Dictionary, Entry, Object, ObjectKind, PdoMapping, Value};

/// The file name an EDS of `axes` axes is published under: `flexstage.eds` for the default
/// three axes, `flexstage-{axes}axes.eds` otherwise.
pub fn file_name(axes: usize) -> String {
    if axes == 3 {
        "flexstage.eds".to_string()
    } else {
        format!("flexstage-{axes}axes.eds")
    }
}

/// The EDS text of a dictionary.
pub fn write(d: &Dictionary) -> String {
    let mut out = String::new();
    header(&mut out, d);
    let lists = [
        (
            "MandatoryObjects",
            d.objects()
                .iter()
                .filter(|o| is_mandatory(o.index))
                .collect::<Vec<_>>(),
        ),
        (
            "OptionalObjects",
            d.objects()
                .iter()
                .filter(|o| !is_mandatory(o.index) && !is_manufacturer(o.index))
                .collect(),
        ),
        (
            "ManufacturerObjects",
            d.objects()
                .iter()
                .filter(|o| is_manufacturer(o.index))
                .collect(),
        ),
    ];
    for (section, objects) in &lists {
        let _ = writeln!(out, "[{section}]");
        let _ = writeln!(out, "SupportedObjects={}", objects.len());
        for (i, o) in objects.iter().enumerate() {
            let _ = writeln!(out, "{}=0x{:04X}", i + 1, o.index);
        }
        out.push('\n');
    }
    for o in d.objects() {
        object(&mut out, o);
    }
    out
}

/// CiA 306 §4.6.2: device type, error register and identity are mandatory.
fn is_mandatory(index: u16) -> bool {
    matches!(index, 0x1000 | 0x1001 | 0x1018)
}

fn is_manufacturer(index: u16) -> bool {
    (0x2000..0x6000).contains(&index)
}

fn header(out: &mut String, d: &Dictionary) {
    let id = d.identity();
    let axes = d.axes();
    let _ = write!(
        out,
        "[FileInfo]\n\
         FileName={file}\n\
         FileVersion=1\n\
         FileRevision=0\n\
         EDSVersion=4.0\n\
         Description=flexstage piezo stage node, {axes} CiA 402 axes (generated from can-driver's object dictionary)\n\
         CreatedBy=flexstage {version}\n\
         \n\
         [DeviceInfo]\n\
         VendorName=flexstage\n\
         VendorNumber=0x{vendor:08X}\n\
         ProductName={name}\n\
         ProductNumber=0x{product:08X}\n\
         RevisionNumber=0x{revision:08X}\n\
         OrderCode=flexstage-{axes}\n\
         BaudRate_10=0\n\
         BaudRate_20=0\n\
         BaudRate_50=0\n\
         BaudRate_125=1\n\
         BaudRate_250=1\n\
         BaudRate_500=1\n\
         BaudRate_800=0\n\
         BaudRate_1000=1\n\
         SimpleBootUpMaster=0\n\
         SimpleBootUpSlave=1\n\
         Granularity=8\n\
         DynamicChannelsSupported=0\n\
         GroupMessaging=0\n\
         NrOfRXPDO={axes}\n\
         NrOfTXPDO={axes}\n\
         LSS_Supported=0\n\
         \n\
         [DummyUsage]\n\
         Dummy0001=0\n\
         Dummy0002=0\n\
         Dummy0003=0\n\
         Dummy0004=0\n\
         Dummy0005=0\n\
         Dummy0006=0\n\
         Dummy0007=0\n\
         \n",
        file = file_name(axes),
        version = id.software_version,
        vendor = id.vendor_id,
        name = id.device_name,
        product = id.product_code,
        revision = id.revision,
    );
    let comments = [
        "Positions: 1 increment = 1 pm. Voltages: 1 uV. Ramps: 0.01 V/s.".to_string(),
        format!(
            "Axis a's objects are at the index plus 0x800*a (a = 0..{}).",
            axes - 1
        ),
        "Mode of operation -1 (0x6060): cyclic voltage, target voltage in 0x2000 each SYNC."
            .to_string(),
        "Defaults: loop rate 2000 Hz (0x5000), command watchdog 5000 us (0x5001),".to_string(),
        "heartbeat 100 ms (0x1017), controller heartbeat not watched (0x1016:01 = 0).".to_string(),
    ];
    let _ = writeln!(out, "[Comments]\nLines={}", comments.len());
    for (i, line) in comments.iter().enumerate() {
        let _ = writeln!(out, "Line{}={line}", i + 1);
    }
    out.push('\n');
}

fn object(out: &mut String, o: &Object) {
    let _ = writeln!(out, "[{:04X}]", o.index);
    match o.kind {
        ObjectKind::Var => {
            entry_keys(out, &o.entries[0]);
            out.push('\n');
        }
        ObjectKind::Array | ObjectKind::Record => {
            let _ = write!(
                out,
                "ParameterName={}\nObjectType=0x{:X}\nSubNumber={}\n\n",
                o.name,
                o.kind.code(),
                o.entries.len()
            );
            for e in &o.entries {
                let _ = writeln!(out, "[{:04X}sub{:X}]", o.index, e.sub);
                entry_keys(out, e);
                out.push('\n');
            }
        }
    }
}

fn entry_keys(out: &mut String, e: &Entry) {
    let access = match (e.access, e.pdo) {
        (Access::Const, _) => "const",
        (Access::ReadOnly, _) => "ro",
        (Access::ReadWrite, PdoMapping::Receive) => "rww",
        (Access::ReadWrite, PdoMapping::Transmit) => "rwr",
        (Access::ReadWrite, PdoMapping::No) => "rw",
    };
    let _ = write!(
        out,
        "ParameterName={}\nObjectType=0x7\nDataType=0x{:04X}\nAccessType={access}\nDefaultValue={}\nPDOMapping={}\n",
        e.name,
        e.data_type.code(),
        value_text(&e.default, e.data_type),
        u8::from(e.pdo != PdoMapping::No),
    );
    if let Some(low) = e.low {
        let _ = writeln!(out, "LowLimit={}", integer_text(low, e.data_type));
    }
    if let Some(high) = e.high {
        let _ = writeln!(out, "HighLimit={}", integer_text(high, e.data_type));
    }
}

fn value_text(v: &Value, t: DataType) -> String {
    match v {
        Value::Integer(i) => integer_text(*i, t),
        Value::NodeIdPlus(base) => format!("$NODEID+0x{base:X}"),
        Value::Real(r) => format!("{r:?}"),
        Value::Text(s) => s.clone(),
    }
}

/// Unsigned types in hex (as masks and COB-IDs read), signed ones in decimal.
fn integer_text(i: i64, t: DataType) -> String {
    match t {
        DataType::Unsigned8 | DataType::Unsigned16 | DataType::Unsigned32 => format!("0x{i:X}"),
        _ => i.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sections of 0x1018 and 0x6041, written out by hand from CiA 306 §4.6.
    #[test]
    fn identity_and_statusword_sections_by_hand() {
        let eds = write(&Dictionary::node(1).expect("one axis"));
        assert!(eds.contains(
            "[1018]\nParameterName=Identity object\nObjectType=0x9\nSubNumber=5\n\n\
             [1018sub0]\nParameterName=Highest sub-index supported\nObjectType=0x7\nDataType=0x0005\nAccessType=ro\nDefaultValue=0x4\nPDOMapping=0\n\n\
             [1018sub1]\nParameterName=Vendor-ID\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\nDefaultValue=0x0\nPDOMapping=0\n\n"
        ));
        assert!(eds.contains(
            "[6041]\nParameterName=Statusword\nObjectType=0x7\nDataType=0x0006\nAccessType=ro\nDefaultValue=0x0\nPDOMapping=1\n\n"
        ));
        assert!(eds.contains(
            "[6040]\nParameterName=Controlword\nObjectType=0x7\nDataType=0x0006\nAccessType=rww\nDefaultValue=0x0\nPDOMapping=1\n\n"
        ));
        assert!(eds.contains("[1800sub1]\nParameterName=COB-ID used by TPDO\nObjectType=0x7\nDataType=0x0007\nAccessType=rw\nDefaultValue=$NODEID+0x180\n"));
        assert!(
            eds.contains("[MandatoryObjects]\nSupportedObjects=3\n1=0x1000\n2=0x1001\n3=0x1018\n")
        );
    }

    #[test]
    fn file_names() {
        assert_eq!(file_name(3), "flexstage.eds");
        assert_eq!(file_name(6), "flexstage-6axes.eds");
    }
}
