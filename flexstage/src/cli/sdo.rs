//! `flexstage sdo`: read and write any object of a node by CiA 301 SDO, as a CANopen tool
//! does. The object's type comes from the node's dictionary (the EDS's table), or from
//! `--type` for an object it does not hold.

use anyhow::{Context, Result, bail};
use can_driver::dictionary::{DataType, Dictionary, Entry};
use can_driver::sdo::ObjectAddress;
use can_driver::transport::sdo as blocking;
use can_driver::{NodeId, SocketCanTransport};

/// Arguments of `flexstage sdo`.
#[derive(Debug, clap::Args)]
pub struct SdoArgs {
    /// CAN interface, e.g. vcan0 or can0.
    #[arg(long, value_name = "IFACE")]
    pub iface: String,
    /// The node's id, 1..=127.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=127))]
    pub node: u8,
    /// The node's axis count, 1..=6: which dictionary gives the objects' types.
    #[arg(long, global = true, value_name = "N", default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=6))]
    pub axes: u8,
    /// Seconds the node may take to answer each SDO frame.
    #[arg(long, global = true, value_name = "S", default_value_t = 1.0, value_parser = super::positive_f64(), allow_hyphen_values = true)]
    pub timeout: f64,
    /// The value's type, for an object the dictionary does not hold (or to override it).
    /// `--type`, `--axes` and `--timeout` may also follow `read` / `write`.
    #[arg(long = "type", global = true, value_name = "TYPE", value_enum)]
    pub data_type: Option<ValueType>,
    /// What to do.
    #[command(subcommand)]
    pub action: SdoAction,
}

/// `read` or `write`.
#[derive(Debug, clap::Subcommand)]
pub enum SdoAction {
    /// Read an object: `read 0x1018:02`.
    Read {
        /// INDEX:SUB, both hexadecimal (`0x` optional), e.g. 0x6064:00.
        #[arg(value_parser = parse_address)]
        address: ObjectAddress,
    },
    /// Write an object: `write 0x1017:00 250`.
    Write {
        /// INDEX:SUB, both hexadecimal (`0x` optional), e.g. 0x1017:00.
        #[arg(value_parser = parse_address)]
        address: ObjectAddress,
        /// The value: an integer (decimal, or hexadecimal with 0x), a real, or text.
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
}

/// A value's type on the command line (CiA 301's basic types that the node uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ValueType {
    /// UNSIGNED8.
    U8,
    /// UNSIGNED16.
    U16,
    /// UNSIGNED32.
    U32,
    /// INTEGER8.
    I8,
    /// INTEGER16.
    I16,
    /// INTEGER32.
    I32,
    /// REAL64.
    F64,
    /// VISIBLE_STRING.
    Text,
}

impl ValueType {
    fn of(t: DataType) -> Self {
        match t {
            DataType::Boolean | DataType::Unsigned8 => Self::U8,
            DataType::Unsigned16 => Self::U16,
            DataType::Unsigned32 => Self::U32,
            DataType::Integer8 => Self::I8,
            DataType::Integer16 => Self::I16,
            DataType::Integer32 => Self::I32,
            DataType::Real64 => Self::F64,
            DataType::VisibleString => Self::Text,
        }
    }

    /// `(min, max, bytes)` of an integer type.
    fn integer(self) -> Option<(i64, i64, usize)> {
        Some(match self {
            Self::U8 => (0, 0xFF, 1),
            Self::U16 => (0, 0xFFFF, 2),
            Self::U32 => (0, 0xFFFF_FFFF, 4),
            Self::I8 => (i64::from(i8::MIN), i64::from(i8::MAX), 1),
            Self::I16 => (i64::from(i16::MIN), i64::from(i16::MAX), 2),
            Self::I32 => (i64::from(i32::MIN), i64::from(i32::MAX), 4),
            Self::F64 | Self::Text => return None,
        })
    }
}

/// `INDEX:SUB`, both hexadecimal with an optional `0x`: `0x6064:00`, `1017:0`.
pub fn parse_address(text: &str) -> Result<ObjectAddress, String> {
    let hex = |s: &str| {
        let digits = s
            .strip_prefix("0x")
            .or_else(|| s.strip_prefix("0X"))
            .unwrap_or(s);
        u32::from_str_radix(digits, 16).ok()
    };
    let (index, sub) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: expected INDEX:SUB in hexadecimal, e.g. 0x6064:00"))?;
    match (hex(index), hex(sub)) {
        (Some(i), Some(s)) if i <= 0xFFFF && s <= 0xFF => Ok(ObjectAddress::new(i as u16, s as u8)),
        (Some(i), _) if i > 0xFFFF => Err(format!("index {index} is above 0xFFFF")),
        (_, Some(s)) if s > 0xFF => Err(format!("sub-index {sub} is above 0xFF")),
        _ => Err(format!(
            "{text:?}: INDEX and SUB must be hexadecimal, e.g. 0x6064:00"
        )),
    }
}

/// The bytes of `value` as type `t` (little-endian), or why not, naming the limit.
pub fn encode_value(t: ValueType, value: &str) -> Result<Vec<u8>, String> {
    if let Some((min, max, len)) = t.integer() {
        let parsed = match value
            .strip_prefix("0x")
            .or_else(|| value.strip_prefix("0X"))
        {
            Some(hex) => i64::from_str_radix(hex, 16).ok(),
            None => value.parse::<i64>().ok(),
        };
        let v = parsed.ok_or_else(|| format!("{value:?} is not an integer"))?;
        if v < min || v > max {
            return Err(format!("{v} is outside {t:?}'s range {min}..={max}"));
        }
        return Ok(v.to_le_bytes()[..len].to_vec());
    }
    match t {
        ValueType::F64 => {
            let v: f64 = value
                .parse()
                .map_err(|_| format!("{value:?} is not a number"))?;
            if !v.is_finite() {
                return Err(format!("{value} is not finite"));
            }
            Ok(v.to_le_bytes().to_vec())
        }
        _ => Ok(value.as_bytes().to_vec()),
    }
}

/// The value of `bytes` as type `t`, as a person reads it; the bytes in hex when they do
/// not fit the type.
pub fn format_value(t: ValueType, bytes: &[u8]) -> String {
    if let Some((min, _, len)) = t.integer()
        && bytes.len() == len
    {
        let mut raw = [0u8; 8];
        raw[..len].copy_from_slice(bytes);
        let unsigned = u64::from_le_bytes(raw);
        if min == 0 {
            return format!("{unsigned} (0x{unsigned:0w$X})", w = 2 * len);
        }
        let shift = 64 - 8 * len as u32;
        return (((unsigned << shift) as i64) >> shift).to_string();
    }
    match t {
        ValueType::F64 if bytes.len() == 8 => {
            let mut raw = [0u8; 8];
            raw.copy_from_slice(bytes);
            f64::from_le_bytes(raw).to_string()
        }
        ValueType::Text if std::str::from_utf8(bytes).is_ok() => {
            format!("{:?}", String::from_utf8_lossy(bytes))
        }
        _ => format!("{bytes:02X?}"),
    }
}

/// The entry the dictionary of `axes` axes holds at `addr`.
fn entry(axes: u8, addr: ObjectAddress) -> Result<Option<Entry>> {
    let d = Dictionary::node(usize::from(axes)).context("--axes")?;
    Ok(d.entry(addr.index, addr.sub).cloned())
}

/// Runs `flexstage sdo`.
pub fn sdo(args: &SdoArgs) -> Result<()> {
    let node = NodeId::new(args.node).context("--node")?;
    let (address, value) = match &args.action {
        SdoAction::Read { address } => (*address, None),
        SdoAction::Write { address, value } => (*address, Some(value.as_str())),
    };
    let known = entry(args.axes, address)?;
    let data_type = args
        .data_type
        .or_else(|| known.as_ref().map(|e| ValueType::of(e.data_type)));
    let name = known
        .as_ref()
        .map_or("(not in the dictionary)", |e| e.name.as_str());
    // A value is checked before the bus is opened: a bad one never reaches a node.
    let write = match value {
        None => None,
        Some(text) => {
            let Some(t) = data_type else {
                bail!(
                    "{address} is not in the dictionary of a {}-axis node: give its --type",
                    args.axes
                );
            };
            let bytes = encode_value(t, text).map_err(|e| anyhow::anyhow!("{address}: {e}"))?;
            Some((t, text, bytes))
        }
    };
    let transport =
        SocketCanTransport::open(&args.iface).with_context(|| format!("opening {}", args.iface))?;
    match write {
        None => {
            let bytes = blocking::read(&transport, node, address, args.timeout)
                .with_context(|| format!("node {node}: reading {address}"))?;
            let shown =
                data_type.map_or_else(|| format!("{bytes:02X?}"), |t| format_value(t, &bytes));
            let unit = known.as_ref().map_or("", |e| e.unit);
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(" [{unit}]")
            };
            println!("{address} {name} = {shown}{unit}");
        }
        Some((t, text, bytes)) => {
            blocking::write(&transport, node, address, &bytes, args.timeout)
                .with_context(|| format!("node {node}: writing {text} to {address}"))?;
            println!("{address} {name} := {}", format_value(t, &bytes));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_in_hex_and_refuse_what_is_not() {
        assert_eq!(
            parse_address("0x6064:00"),
            Ok(ObjectAddress::new(0x6064, 0))
        );
        assert_eq!(parse_address("1A00:8"), Ok(ObjectAddress::new(0x1A00, 8)));
        assert_eq!(
            parse_address("0x1018:0x02"),
            Ok(ObjectAddress::new(0x1018, 2))
        );
        assert_eq!(
            parse_address("0x10000:00"),
            Err("index 0x10000 is above 0xFFFF".into())
        );
        assert_eq!(
            parse_address("0x1018:100"),
            Err("sub-index 100 is above 0xFF".into())
        );
        assert!(parse_address("0x1018").is_err());
        assert!(parse_address("x:y").is_err());
    }

    /// Little-endian bytes by hand.
    #[test]
    fn values_encode_by_type_within_its_range() {
        assert_eq!(encode_value(ValueType::U16, "250"), Ok(vec![250, 0]));
        assert_eq!(
            encode_value(ValueType::U32, "0x4653_0192".replace('_', "").as_str()),
            Ok(vec![0x92, 0x01, 0x53, 0x46])
        );
        assert_eq!(encode_value(ValueType::I8, "-1"), Ok(vec![0xFF]));
        assert_eq!(
            encode_value(ValueType::I32, "-20000000"),
            Ok(vec![0x00, 0xD3, 0xCE, 0xFE])
        );
        assert_eq!(
            encode_value(ValueType::U8, "256"),
            Err("256 is outside U8's range 0..=255".into())
        );
        assert_eq!(
            encode_value(ValueType::I16, "-32769"),
            Err("-32769 is outside I16's range -32768..=32767".into())
        );
        assert_eq!(
            encode_value(ValueType::U8, "x"),
            Err("\"x\" is not an integer".into())
        );
        assert_eq!(
            encode_value(ValueType::F64, "1.5"),
            Ok(1.5f64.to_le_bytes().to_vec())
        );
        assert_eq!(
            encode_value(ValueType::F64, "inf"),
            Err("inf is not finite".into())
        );
        assert_eq!(encode_value(ValueType::Text, "ab"), Ok(vec![b'a', b'b']));
    }

    #[test]
    fn values_format_by_type() {
        assert_eq!(
            format_value(ValueType::U32, &[0x92, 0x01, 0x53, 0x46]),
            "1179845010 (0x46530192)"
        );
        assert_eq!(format_value(ValueType::I8, &[0xFC]), "-4");
        assert_eq!(
            format_value(ValueType::I32, &[0x00, 0xD3, 0xCE, 0xFE]),
            "-20000000"
        );
        assert_eq!(format_value(ValueType::Text, b"flexstage"), "\"flexstage\"");
        assert_eq!(format_value(ValueType::U16, &[1, 2, 3]), "[01, 02, 03]");
    }
}
