//! The controller's voltage commands, applied at the next SYNC: one axis per frame
//! (AXIS_COMMAND, `0x200 + node`) or all axes in one CAN FD frame (PACKED_COMMANDS,
//! `0x300 + node`). Byte layouts in the [module docs](super).

use super::wire::{Fixed, check_reserved, decode_axis, decode_mask, le_i32};
use crate::errors::Error;
use crate::frame::Frame;
use crate::ids::{AxisIndex, AxisMask, CanId, MAX_AXES, NodeId};

const VOLTAGE: Fixed = Fixed::voltage("Voltage");
const VOLTAGE_I: [Fixed; MAX_AXES] = [
    Fixed::voltage("Voltage_0"),
    Fixed::voltage("Voltage_1"),
    Fixed::voltage("Voltage_2"),
    Fixed::voltage("Voltage_3"),
    Fixed::voltage("Voltage_4"),
    Fixed::voltage("Voltage_5"),
];

/// One axis's voltage command (`0x200 + node`), applied at the next SYNC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisCommand {
    /// The node.
    pub node: NodeId,
    /// The axis.
    pub axis: AxisIndex,
    /// Sequence number of this axis's command stream.
    pub seq: u8,
    /// Amplifier voltage setpoint, V (1 µV steps, ±500 V).
    pub voltage_v: f64,
}

impl AxisCommand {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let raw = VOLTAGE.encode(self.voltage_v)? as i32;
        let mut d = [0u8; 6];
        d[0] = self.axis.get();
        d[1] = self.seq;
        d[2..6].copy_from_slice(&raw.to_le_bytes());
        Frame::new(id, &d)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 6]) -> Result<Self, Error> {
        Ok(Self {
            node,
            axis: decode_axis(d[0])?,
            seq: d[1],
            voltage_v: VOLTAGE.decode(i64::from(le_i32(d, 2)))?,
        })
    }
}

/// Commands for all axes of a node in one CAN FD frame (`0x300 + node`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackedCommands {
    /// The node.
    pub node: NodeId,
    /// Sequence number of the node's packed command stream.
    pub seq: u8,
    /// Voltage setpoints by axis index, V (1 µV steps, ±500 V); `None` = axis not commanded.
    pub voltages_v: [Option<f64>; MAX_AXES],
}

impl PackedCommands {
    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let mut d = [0u8; 32];
        let mut mask = AxisMask::NONE;
        for (i, axis) in AxisIndex::all().enumerate() {
            if let Some(v) = self.voltages_v[i] {
                let raw = VOLTAGE_I[i].encode(v)? as i32;
                mask = mask.with(axis);
                d[4 + 4 * i..8 + 4 * i].copy_from_slice(&raw.to_le_bytes());
            }
        }
        d[0] = self.seq;
        d[1] = mask.bits();
        Frame::new_fd(id, &d, true)
    }

    pub(super) fn decode(node: NodeId, d: &[u8; 32]) -> Result<Self, Error> {
        let mask = decode_mask("AxisMask", d[1])?;
        check_reserved("reserved", &d[2..4])?;
        check_reserved("reserved", &d[28..32])?;
        let mut voltages_v = [None; MAX_AXES];
        for (i, axis) in AxisIndex::all().enumerate() {
            let raw = le_i32(d, 4 + 4 * i);
            if mask.contains(axis) {
                voltages_v[i] = Some(VOLTAGE_I[i].decode(i64::from(raw))?);
            } else if raw != 0 {
                return Err(Error::Reserved {
                    field: VOLTAGE_I[i].field,
                    raw: u64::from(raw as u32),
                });
            }
        }
        Ok(Self {
            node,
            seq: d[0],
            voltages_v,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    //! Byte-level expectations here are written out by hand from the layout tables in
    //! the module docs, not computed by the codec.
    use super::*;
    use crate::errors::ErrorKind;
    use crate::protocol::Message;

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }
    fn axis(a: u8) -> AxisIndex {
        AxisIndex::new(a).unwrap()
    }

    #[test]
    fn axis_command_bytes() {
        // 12.345678 V = 12_345_678 µV = 0x00BC614E.
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(2),
            seq: 7,
            voltage_v: 12.345678,
        });
        let f = m.encode().unwrap();
        assert_eq!(f.to_string(), "201#02074E61BC00");
        // -1 µV = 0xFFFFFFFF.
        let m = Message::AxisCommand(AxisCommand {
            node: node(3),
            axis: axis(0),
            seq: 255,
            voltage_v: -1e-6,
        });
        assert_eq!(m.encode().unwrap().to_string(), "203#00FFFFFFFFFF");
    }

    #[test]
    fn packed_commands_layout() {
        let m = Message::PackedCommands(PackedCommands {
            node: node(1),
            seq: 3,
            voltages_v: [Some(1e-6), None, Some(-1e-6), None, None, Some(500.0)],
        });
        let f = m.encode().unwrap();
        assert!(f.is_fd());
        let mut want = [0u8; 32];
        want[0] = 3;
        want[1] = 0b10_0101;
        want[4] = 1; // axis 0: +1 µV
        want[12..16].copy_from_slice(&[0xFF; 4]); // axis 2: -1 µV
        want[24..28].copy_from_slice(&[0x00, 0x65, 0xCD, 0x1D]); // axis 5: 500_000_000 µV
        assert_eq!(f.data(), &want);
        assert_eq!(Message::decode(&f).unwrap(), m);
    }

    #[test]
    fn encode_refuses_out_of_range_naming_field_value_and_limit() {
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(0),
            seq: 0,
            voltage_v: 500.1,
        });
        let e = m.encode().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
        assert_eq!(
            e.to_string(),
            "Voltage = 500.1 V is outside its range [-500, 500] V"
        );
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(0),
            seq: 0,
            voltage_v: f64::NAN,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::NotFinite);
    }
}
