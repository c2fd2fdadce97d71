//! SDO abort codes (CiA 301 v4.2 §7.2.4.3, "Protocol SDO abort transfer", Table 22).
//!
//! An abort code is the `u32` in bytes 4–7 of an abort frame (little-endian). The set is
//! open: device profiles and manufacturers add codes, so a code this table does not name is
//! kept as it came ([`AbortCode::meaning`] says so) and never refused.
//!
//! | Code         | Meaning (Table 22)                                                        |
//! |--------------|---------------------------------------------------------------------------|
//! | `0x05030000` | toggle bit not alternated                                                 |
//! | `0x05040000` | SDO protocol timed out                                                    |
//! | `0x05040001` | client/server command specifier not valid or unknown                      |
//! | `0x05040002` | invalid block size (block mode only)                                      |
//! | `0x05040003` | invalid sequence number (block mode only)                                 |
//! | `0x05040004` | CRC error (block mode only)                                               |
//! | `0x05040005` | out of memory                                                             |
//! | `0x06010000` | unsupported access to an object                                           |
//! | `0x06010001` | attempt to read a write only object                                       |
//! | `0x06010002` | attempt to write a read only object                                       |
//! | `0x06020000` | object does not exist in the object dictionary                            |
//! | `0x06040041` | object cannot be mapped to the PDO                                        |
//! | `0x06040042` | the number and length of the objects to be mapped would exceed PDO length |
//! | `0x06040043` | general parameter incompatibility reason                                  |
//! | `0x06040047` | general internal incompatibility in the device                            |
//! | `0x06060000` | access failed due to a hardware error                                     |
//! | `0x06070010` | data type does not match, length of service parameter does not match      |
//! | `0x06070012` | data type does not match, length of service parameter too high            |
//! | `0x06070013` | data type does not match, length of service parameter too low             |
//! | `0x06090011` | sub-index does not exist                                                  |
//! | `0x06090030` | invalid value for parameter (download only)                               |
//! | `0x06090031` | value of parameter written too high (download only)                       |
//! | `0x06090032` | value of parameter written too low (download only)                        |
//! | `0x06090036` | maximum value is less than minimum value                                  |
//! | `0x060A0023` | resource not available: SDO connection                                    |
//! | `0x08000000` | general error                                                             |
//! | `0x08000020` | data cannot be transferred or stored to the application                   |
//! | `0x08000021` | … because of local control                                                |
//! | `0x08000022` | … because of the present device state                                     |
//! | `0x08000023` | object dictionary dynamic generation fails or no object dictionary is present |
//! | `0x08000024` | no data available                                                         |
//!
//! The meanings are the standard's text with a lower-case first letter and no final full
//! stop, so that they read inside a sentence.

use std::fmt;

/// An SDO abort code (CiA 301 Table 22), or any other `u32` a device sent.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// `0x05030000`: toggle bit not alternated.
    pub const TOGGLE_BIT_NOT_ALTERNATED: Self = Self(0x0503_0000);
    /// `0x05040000`: SDO protocol timed out.
    pub const TIMED_OUT: Self = Self(0x0504_0000);
    /// `0x05040001`: client/server command specifier not valid or unknown.
    pub const INVALID_COMMAND: Self = Self(0x0504_0001);
    /// `0x05040002`: invalid block size (block mode only).
    pub const INVALID_BLOCK_SIZE: Self = Self(0x0504_0002);
    /// `0x05040003`: invalid sequence number (block mode only).
    pub const INVALID_SEQUENCE_NUMBER: Self = Self(0x0504_0003);
    /// `0x05040004`: CRC error (block mode only).
    pub const CRC_ERROR: Self = Self(0x0504_0004);
    /// `0x05040005`: out of memory.
    pub const OUT_OF_MEMORY: Self = Self(0x0504_0005);
    /// `0x06010000`: unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: Self = Self(0x0601_0000);
    /// `0x06010001`: attempt to read a write only object.
    pub const WRITE_ONLY: Self = Self(0x0601_0001);
    /// `0x06010002`: attempt to write a read only object.
    pub const READ_ONLY: Self = Self(0x0601_0002);
    /// `0x06020000`: object does not exist in the object dictionary.
    pub const NO_OBJECT: Self = Self(0x0602_0000);
    /// `0x06040041`: object cannot be mapped to the PDO.
    pub const NOT_MAPPABLE: Self = Self(0x0604_0041);
    /// `0x06040042`: the number and length of the objects to be mapped would exceed PDO length.
    pub const PDO_LENGTH_EXCEEDED: Self = Self(0x0604_0042);
    /// `0x06040043`: general parameter incompatibility reason.
    pub const PARAMETER_INCOMPATIBLE: Self = Self(0x0604_0043);
    /// `0x06040047`: general internal incompatibility in the device.
    pub const INTERNAL_INCOMPATIBLE: Self = Self(0x0604_0047);
    /// `0x06060000`: access failed due to a hardware error.
    pub const HARDWARE_ERROR: Self = Self(0x0606_0000);
    /// `0x06070010`: data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: Self = Self(0x0607_0010);
    /// `0x06070012`: data type does not match, length of service parameter too high.
    pub const LENGTH_TOO_HIGH: Self = Self(0x0607_0012);
    /// `0x06070013`: data type does not match, length of service parameter too low.
    pub const LENGTH_TOO_LOW: Self = Self(0x0607_0013);
    /// `0x06090011`: sub-index does not exist.
    pub const NO_SUBINDEX: Self = Self(0x0609_0011);
    /// `0x06090030`: invalid value for parameter (download only).
    pub const INVALID_VALUE: Self = Self(0x0609_0030);
    /// `0x06090031`: value of parameter written too high (download only).
    pub const VALUE_TOO_HIGH: Self = Self(0x0609_0031);
    /// `0x06090032`: value of parameter written too low (download only).
    pub const VALUE_TOO_LOW: Self = Self(0x0609_0032);
    /// `0x06090036`: maximum value is less than minimum value.
    pub const MAX_LESS_THAN_MIN: Self = Self(0x0609_0036);
    /// `0x060A0023`: resource not available: SDO connection.
    pub const NO_SDO_CONNECTION: Self = Self(0x060A_0023);
    /// `0x08000000`: general error.
    pub const GENERAL_ERROR: Self = Self(0x0800_0000);
    /// `0x08000020`: data cannot be transferred or stored to the application.
    pub const CANNOT_STORE: Self = Self(0x0800_0020);
    /// `0x08000021`: data cannot be transferred or stored to the application because of
    /// local control.
    pub const CANNOT_STORE_LOCAL_CONTROL: Self = Self(0x0800_0021);
    /// `0x08000022`: data cannot be transferred or stored to the application because of
    /// the present device state.
    pub const CANNOT_STORE_DEVICE_STATE: Self = Self(0x0800_0022);
    /// `0x08000023`: object dictionary dynamic generation fails or no object dictionary
    /// is present.
    pub const NO_DICTIONARY: Self = Self(0x0800_0023);
    /// `0x08000024`: no data available.
    pub const NO_DATA: Self = Self(0x0800_0024);

    /// Every code of CiA 301 v4.2 Table 22, in the table's order (ascending).
    pub const ALL: [Self; 31] = [
        Self::TOGGLE_BIT_NOT_ALTERNATED,
        Self::TIMED_OUT,
        Self::INVALID_COMMAND,
        Self::INVALID_BLOCK_SIZE,
        Self::INVALID_SEQUENCE_NUMBER,
        Self::CRC_ERROR,
        Self::OUT_OF_MEMORY,
        Self::UNSUPPORTED_ACCESS,
        Self::WRITE_ONLY,
        Self::READ_ONLY,
        Self::NO_OBJECT,
        Self::NOT_MAPPABLE,
        Self::PDO_LENGTH_EXCEEDED,
        Self::PARAMETER_INCOMPATIBLE,
        Self::INTERNAL_INCOMPATIBLE,
        Self::HARDWARE_ERROR,
        Self::LENGTH_MISMATCH,
        Self::LENGTH_TOO_HIGH,
        Self::LENGTH_TOO_LOW,
        Self::NO_SUBINDEX,
        Self::INVALID_VALUE,
        Self::VALUE_TOO_HIGH,
        Self::VALUE_TOO_LOW,
        Self::MAX_LESS_THAN_MIN,
        Self::NO_SDO_CONNECTION,
        Self::GENERAL_ERROR,
        Self::CANNOT_STORE,
        Self::CANNOT_STORE_LOCAL_CONTROL,
        Self::CANNOT_STORE_DEVICE_STATE,
        Self::NO_DICTIONARY,
        Self::NO_DATA,
    ];

    /// The raw code, as carried in bytes 4–7 of an abort frame.
    pub const fn get(self) -> u32 {
        self.0
    }

    /// Whether Table 22 names this code.
    pub const fn is_standard(self) -> bool {
        self.standard_meaning().is_some()
    }

    /// The meaning of the code, from Table 22; for a code the table does not name,
    /// "abort code not defined by CiA 301".
    pub const fn meaning(self) -> &'static str {
        match self.standard_meaning() {
            Some(text) => text,
            None => "abort code not defined by CiA 301",
        }
    }

    const fn standard_meaning(self) -> Option<&'static str> {
        Some(match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0504_0002 => "invalid block size (block mode only)",
            0x0504_0003 => "invalid sequence number (block mode only)",
            0x0504_0004 => "CRC error (block mode only)",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write only object",
            0x0601_0002 => "attempt to write a read only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => {
                "the number and length of the objects to be mapped would exceed PDO length"
            }
            0x0604_0043 => "general parameter incompatibility reason",
            0x0604_0047 => "general internal incompatibility in the device",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0607_0012 => "data type does not match, length of service parameter too high",
            0x0607_0013 => "data type does not match, length of service parameter too low",
            0x0609_0011 => "sub-index does not exist",
            0x0609_0030 => "invalid value for parameter (download only)",
            0x0609_0031 => "value of parameter written too high (download only)",
            0x0609_0032 => "value of parameter written too low (download only)",
            0x0609_0036 => "maximum value is less than minimum value",
            0x060A_0023 => "resource not available: SDO connection",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => {
                "data cannot be transferred or stored to the application because of local control"
            }
            0x0800_0022 => {
                "data cannot be transferred or stored to the application because of the present \
                 device state"
            }
            0x0800_0023 => {
                "object dictionary dynamic generation fails or no object dictionary is present"
            }
            0x0800_0024 => "no data available",
            _ => return None,
        })
    }
}

impl fmt::Debug for AbortCode {
    /// `AbortCode(0x06020000)`, in hexadecimal as CiA 301 writes codes.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "AbortCode({self})")
    }
}

impl fmt::Display for AbortCode {
    /// `0x06020000`: the code as eight hexadecimal digits, as CiA 301 writes it.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "0x{:08X}", self.0)
    }
}
