//! The controller's voltage commands, applied at the next SYNC: one axis per frame
//! (AXIS_COMMAND, the axis's RPDO) or all axes in one CAN FD frame (PACKED_COMMANDS,
//! `0x440 + node`). Byte layouts in the [module docs](super).

use super::wire::{Fixed, check_reserved, decode_mask, le_i32, le_u16};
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

/// One axis's voltage command: its RPDO (axis *a*: RPDO *a+1*,
/// [`MessageKind::axis_base`]), taking effect at the next SYNC.
///
/// [`MessageKind::axis_base`]: crate::MessageKind::axis_base
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisCommand {
    /// The node.
    pub node: NodeId,
    /// The axis.
    pub axis: AxisIndex,
    /// Sequence number of this axis's command stream (`0x2005`).
    pub seq: u8,
    /// Target voltage (`0x2000`), V (1 µV steps, ±500 V).
    pub voltage_v: f64,
    /// The CiA 402 controlword (`0x6040`); a master in cyclic voltage mode sends
    /// Enable operation (`0x000F`) with each command.
    pub controlword: u16,
}

impl AxisCommand {
    /// CiA 402's Enable operation controlword (Table 27: `0xxx 1111`), the controlword of a
    /// running master's commands.
    pub const ENABLE_OPERATION: u16 = 0x000F;

    pub(super) fn encode(&self, id: CanId) -> Result<Frame, Error> {
        let raw = VOLTAGE.encode(self.voltage_v)? as i32;
        let mut d = [0u8; 7];
        d[0..4].copy_from_slice(&raw.to_le_bytes());
        d[4] = self.seq;
        d[5..7].copy_from_slice(&self.controlword.to_le_bytes());
        Frame::new(id, &d)
    }

    /// The voltage a target voltage (`0x2000`) of `raw` µV stands for, V; refused beyond
    /// ±500 V.
    pub fn voltage_of_raw(raw: i32) -> Result<f64, Error> {
        VOLTAGE.decode(i64::from(raw))
    }

    pub(super) fn decode(node: NodeId, axis: AxisIndex, d: &[u8; 7]) -> Result<Self, Error> {
        Ok(Self {
            node,
            axis,
            seq: d[4],
            voltage_v: Self::voltage_of_raw(le_i32(d, 0))?,
            controlword: le_u16(d, 5),
        })
    }
}

/// Commands for all axes of a node in one CAN FD frame (`0x440 + node`).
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
        // Axis 2 is RPDO3 of node 1: 0x400 + 1. 12.345678 V = 12_345_678 µV = 0x00BC614E;
        // controlword Enable operation 0x000F.
        let m = Message::AxisCommand(AxisCommand {
            node: node(1),
            axis: axis(2),
            seq: 7,
            voltage_v: 12.345678,
            controlword: AxisCommand::ENABLE_OPERATION,
        });
        let f = m.encode().unwrap();
        assert_eq!(f.to_string(), "401#4E61BC00070F00");
        assert_eq!(Message::decode(&f).unwrap(), m);
        // -1 µV = 0xFFFFFFFF; axis 4 of node 3 is RPDO5 on node 67's RPDO1, 0x243;
        // controlword quick stop 0x0002.
        let m = Message::AxisCommand(AxisCommand {
            node: node(3),
            axis: axis(4),
            seq: 255,
            voltage_v: -1e-6,
            controlword: 0x0002,
        });
        assert_eq!(m.encode().unwrap().to_string(), "243#FFFFFFFFFF0200");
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
            controlword: 0,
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
            controlword: 0,
        });
        assert_eq!(m.encode().unwrap_err().kind(), ErrorKind::NotFinite);
    }
}
