//! The node's PDOs as its dictionary holds them, through the CiA 301 engine
//! (`can_driver::pdo`): which TPDOs a SYNC sends and what they carry, and what an RPDO's
//! objects become.
//!
//! The set of PDOs in force is read from the communication and mapping parameters
//! (`0x1400–0x1BFF`) when the node is built and each time it enters NMT operational, so a
//! mapping written by SDO in pre-operational is the one used after the NMT start. The
//! default set is each axis's TPDO and RPDO of `can_driver::dictionary::communication`,
//! which the codec's `AXIS_READING` and `AXIS_COMMAND` match byte for byte.
//!
//! # TPDOs (classical readings; the packed CAN FD reading replaces them when it is on)
//!
//! | Transmission type | Sent |
//! |-------------------|------|
//! | 1–240 (*n*) | at every *n*-th SYNC since the NMT start ([`PdoSet::due_at_sync`]) |
//! | 0 (synchronous acyclic) | at a SYNC whose data differs from the data last sent (the event is a changed value), and at the first SYNC |
//!
//! The objects a SYNC samples ([`SampleObjects`]) read as that SYNC's reading: statusword
//! `0x6041` with the sensor bits, position actual value `0x6064`, reading sequence `0x2003`
//! and applied command sequence `0x2004` of each axis. Any other mapped object reads as an
//! SDO upload of it would. An SDO upload reads the same objects of the last SYNC's reading
//! but the statusword, which is the drive's state at the request.
//!
//! # RPDOs
//!
//! A frame on a valid RPDO's COB-ID is unpacked into [`CommandObjects`]: the target voltage
//! `0x2000`, command sequence `0x2005` and controlword `0x6040` of each axis are staged
//! (they take effect at the next SYNC, as CiA 301 has a synchronous RPDO's data do); any
//! other mapped object is written as an SDO download would write it, at once. A frame
//! shorter than the mapping writes nothing and gets EMCY `0x8210`; a longer one is processed
//! and gets EMCY `0x8220` (CiA 301 §7.2.2.3, Table 21). An RPDO with a voltage and no
//! sequence counts as the one after the newest received for the axis.

use can_driver::dictionary::axis_index;
use can_driver::dictionary::drive::{
    APPLIED_SEQUENCE, COMMAND_SEQUENCE, CONTROLWORD, POSITION_ACTUAL, READING_SEQUENCE, STATUSWORD,
    TARGET_VOLTAGE,
};
use can_driver::frame::ReceiveFilter;
use can_driver::pdo::{PdoError, PdoSet, TransmissionType};
use can_driver::protocol::AxisReading;
use can_driver::sdo::{AbortCode, ObjectAccess, ObjectAddress};
use can_driver::{MAX_AXES, NodeId};

/// The PDOs in force and the SYNCs counted since they were read.
#[derive(Debug, Default)]
pub(crate) struct NodePdos {
    set: PdoSet,
    /// SYNCs since the set was read: *k* of [`PdoSet::due_at_sync`].
    syncs: u64,
    /// The data each type-0 TPDO last went out with, by PDO number.
    acyclic_sent: Vec<(u16, Vec<u8>)>,
}

/// One TPDO to send: its 11-bit COB-ID and data.
pub(crate) type TpdoFrame = (u16, Vec<u8>);

impl NodePdos {
    /// The PDOs `access` holds, counted from no SYNC.
    pub(crate) fn read(access: &mut impl ObjectAccess) -> Self {
        Self {
            set: PdoSet::from_access(access),
            ..Self::default()
        }
    }

    /// The PDOs left out for a refused parameter.
    pub(crate) fn rejected(&self) -> &[PdoError] {
        self.set.rejected()
    }

    /// The valid RPDO on COB-ID `cob_id`.
    pub(crate) fn rpdo(&self, cob_id: u16) -> Option<&can_driver::pdo::Pdo> {
        self.set.rpdo(cob_id)
    }

    /// The COB-ID of each TPDO in force.
    pub(crate) fn tpdo_ids(&self) -> impl Iterator<Item = u16> + '_ {
        self.set.tpdos().iter().map(|p| p.cob_id())
    }

    /// The receive filters the RPDOs need beyond the node's own (`node_filters`): one exact
    /// filter per COB-ID whose low 7 bits are neither `node` nor `node + 64`.
    pub(crate) fn extra_filters(&self, node: NodeId) -> Vec<ReceiveFilter> {
        let own = |id: u16| {
            let low = u16::from(node.get());
            id & 0x7F == low || id & 0x7F == low + 64
        };
        self.set
            .rpdos()
            .iter()
            .map(|p| p.cob_id())
            .filter(|&id| !own(id))
            .filter_map(|id| can_driver::CanId::standard(id).map(ReceiveFilter::exact))
            .collect()
    }

    /// The TPDOs of one SYNC, packed through `access` (see the module docs for which), in
    /// PDO number order; the errors of those that could not be packed.
    pub(crate) fn at_sync(
        &mut self,
        access: &mut impl ObjectAccess,
    ) -> (Vec<TpdoFrame>, Vec<PdoError>) {
        self.syncs += 1;
        let mut frames = Vec::with_capacity(self.set.tpdos().len());
        let mut errors = Vec::new();
        for pdo in self.set.tpdos() {
            let cyclic = match pdo.communication.transmission {
                TransmissionType::SynchronousCyclic(n) => self.syncs.is_multiple_of(u64::from(n)),
                TransmissionType::SynchronousAcyclic => true,
            };
            if !cyclic {
                continue;
            }
            let data = match pdo.pack(access) {
                Ok(d) => d,
                Err(e) => {
                    errors.push(e);
                    continue;
                }
            };
            if pdo.communication.transmission == TransmissionType::SynchronousAcyclic
                && !changed(&mut self.acyclic_sent, pdo.id().number, &data)
            {
                continue;
            }
            frames.push((pdo.cob_id(), data));
        }
        (frames, errors)
    }
}

/// Whether a type-0 TPDO's `data` differs from what it last went out with, by the record
/// `sent` of each one's last data (updated).
fn changed(sent: &mut Vec<(u16, Vec<u8>)>, number: u16, data: &[u8]) -> bool {
    match sent.iter_mut().find(|(n, _)| *n == number) {
        Some((_, last)) if last.as_slice() == data => false,
        Some((_, last)) => {
            *last = data.to_vec();
            true
        }
        None => {
            sent.push((number, data.to_vec()));
            true
        }
    }
}

/// The objects one SYNC's readings hold, over the node's other objects (`inner`).
pub(crate) struct SampleObjects<'a, A> {
    /// The SYNC's reading of each axis, axis *i* at index *i*.
    pub(crate) readings: &'a [AxisReading],
    /// Whether the statusword is the reading's (a TPDO: the state at the SYNC, with the
    /// sensor bits) or `inner`'s (an SDO upload: the drive's state now).
    pub(crate) sampled_statusword: bool,
    /// Every other object.
    pub(crate) inner: A,
}

impl<A> SampleObjects<'_, A> {
    /// The bytes of a sampled object at `addr`, if it is one.
    fn sampled(&self, addr: ObjectAddress) -> Option<Result<Vec<u8>, AbortCode>> {
        if addr.sub != 0 {
            return None;
        }
        self.readings.iter().enumerate().find_map(|(axis, r)| {
            let at = |base| addr.index == axis_index(base, axis);
            if at(STATUSWORD) && self.sampled_statusword {
                Some(Ok(r.statusword.0.to_le_bytes().to_vec()))
            } else if at(POSITION_ACTUAL) {
                // Beyond the object's range: the reading is clamped before, so not reached.
                Some(
                    r.position_raw()
                        .map(|raw| raw.to_le_bytes().to_vec())
                        .map_err(|_| AbortCode::INTERNAL_INCOMPATIBLE),
                )
            } else if at(READING_SEQUENCE) {
                Some(Ok(vec![r.seq]))
            } else if at(APPLIED_SEQUENCE) {
                Some(Ok(vec![r.applied_seq]))
            } else {
                None
            }
        })
    }
}

impl<A: ObjectAccess> ObjectAccess for SampleObjects<'_, A> {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        match self.sampled(addr) {
            Some(bytes) => bytes,
            None => self.inner.read(addr),
        }
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        self.inner.write(addr, data)
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        self.inner.size_of(addr)
    }
}

/// What one RPDO carried for an axis: each staged object, when the mapping has it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct StagedCommand {
    /// Target voltage `0x2000`, 1 µV.
    pub(crate) voltage_raw: Option<i32>,
    /// Command sequence `0x2005`.
    pub(crate) seq: Option<u8>,
    /// Controlword `0x6040`.
    pub(crate) controlword: Option<u16>,
}

/// The objects an RPDO is unpacked into: the staged command objects of `axes` axes, over
/// the node's other objects (`inner`).
pub(crate) struct CommandObjects<A> {
    /// What the RPDO staged, axis *i* at index *i*.
    pub(crate) staged: [StagedCommand; MAX_AXES],
    /// The node's axis count.
    pub(crate) axes: usize,
    /// Every other object.
    pub(crate) inner: A,
}

impl<A> CommandObjects<A> {
    /// Stages `data` if `addr` is a command object of an axis; `None` if it is not one.
    fn stage(&mut self, addr: ObjectAddress, data: &[u8]) -> Option<Result<(), AbortCode>> {
        if addr.sub != 0 {
            return None;
        }
        let (axis, base) = (0..self.axes).find_map(|a| {
            base_of(addr.index, a)
                .filter(|b| [TARGET_VOLTAGE, COMMAND_SEQUENCE, CONTROLWORD].contains(b))
                .map(|b| (a, b))
        })?;
        let staged = &mut self.staged[axis];
        Some(if base == TARGET_VOLTAGE {
            exact::<4>(data).map(|b| staged.voltage_raw = Some(i32::from_le_bytes(b)))
        } else if base == COMMAND_SEQUENCE {
            exact::<1>(data).map(|[b]| staged.seq = Some(b))
        } else {
            exact::<2>(data).map(|b| staged.controlword = Some(u16::from_le_bytes(b)))
        })
    }
}

/// `index` as the base index of an object of axis `axis` (`index − 0x800·axis`); `None`
/// below the axis's offset.
fn base_of(index: u16, axis: usize) -> Option<u16> {
    index.checked_sub(axis_index(0, axis))
}

/// `data` as exactly `N` bytes; `0x06070012` / `0x06070013` for more / fewer.
fn exact<const N: usize>(data: &[u8]) -> Result<[u8; N], AbortCode> {
    match data.len().cmp(&N) {
        std::cmp::Ordering::Greater => Err(AbortCode::LENGTH_TOO_HIGH),
        std::cmp::Ordering::Less => Err(AbortCode::LENGTH_TOO_LOW),
        std::cmp::Ordering::Equal => {
            let mut b = [0u8; N];
            b.copy_from_slice(data);
            Ok(b)
        }
    }
}

impl<A: ObjectAccess> ObjectAccess for CommandObjects<A> {
    fn read(&mut self, addr: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
        self.inner.read(addr)
    }

    fn write(&mut self, addr: ObjectAddress, data: &[u8]) -> Result<(), AbortCode> {
        match self.stage(addr, data) {
            Some(done) => done,
            None => self.inner.write(addr, data),
        }
    }

    fn size_of(&mut self, addr: ObjectAddress) -> Result<Option<usize>, AbortCode> {
        self.inner.size_of(addr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_driver::AxisIndex;
    use can_driver::dictionary::Dictionary;
    use can_driver::dictionary::store::ObjectStore;
    use can_driver::protocol::Statusword;

    /// No object at all: what the sampled objects do not answer is refused.
    struct Nothing;

    impl ObjectAccess for Nothing {
        fn read(&mut self, _: ObjectAddress) -> Result<Vec<u8>, AbortCode> {
            Err(AbortCode::NO_OBJECT)
        }
        fn write(&mut self, _: ObjectAddress, _: &[u8]) -> Result<(), AbortCode> {
            Err(AbortCode::NO_OBJECT)
        }
        fn size_of(&mut self, _: ObjectAddress) -> Result<Option<usize>, AbortCode> {
            Err(AbortCode::NO_OBJECT)
        }
    }

    /// Node 5, one axis, its TPDO1 of transmission type `tpdo_type`.
    fn pdos(tpdo_type: u8) -> NodePdos {
        let mut store = ObjectStore::new(Dictionary::node(1).expect("1 axis"), 5);
        store
            .write(ObjectAddress::new(0x1800, 2), &[tpdo_type])
            .expect("pre-operational");
        NodePdos::read(&mut store)
    }

    fn reading(position_m: f64) -> AxisReading {
        AxisReading {
            node: NodeId::new(5).expect("node"),
            axis: AxisIndex::FIRST,
            seq: 0x21,
            statusword: Statusword(0x0737),
            applied_seq: 0x20,
            position_m,
        }
    }

    fn sync(p: &mut NodePdos, position_m: f64) -> Vec<TpdoFrame> {
        let readings = [reading(position_m)];
        let mut objects = SampleObjects {
            readings: &readings,
            sampled_statusword: true,
            inner: Nothing,
        };
        let (frames, errors) = p.at_sync(&mut objects);
        assert!(errors.is_empty(), "{errors:?}");
        frames
    }

    #[test]
    fn the_default_tpdo_carries_the_sample_as_the_codec_does() {
        // 0x0737 LE, 1.5 µm = 1_500_000 pm = 0x0016E360 LE, seq 0x21, applied 0x20.
        let frames = sync(&mut pdos(1), 1.5e-6);
        assert_eq!(
            frames,
            vec![(0x185, vec![0x37, 0x07, 0x60, 0xE3, 0x16, 0x00, 0x21, 0x20])]
        );
    }

    #[test]
    fn a_cyclic_tpdo_goes_out_every_nth_sync() {
        let mut p = pdos(3);
        let sent: Vec<usize> = (1..=7).map(|_| sync(&mut p, 0.0).len()).collect();
        assert_eq!(sent, [0, 0, 1, 0, 0, 1, 0]);
    }

    #[test]
    fn an_acyclic_tpdo_goes_out_when_its_data_changed() {
        let mut p = pdos(0);
        let sent: Vec<usize> = [0.0, 0.0, 1e-9, 1e-9, 0.0]
            .iter()
            .map(|&x| sync(&mut p, x).len())
            .collect();
        assert_eq!(sent, [1, 0, 1, 0, 1]);
    }

    #[test]
    fn a_pdo_the_engine_refuses_is_left_out_and_listed() {
        // Transmission type 254 (event-driven), set past the store's write rules.
        let mut store = ObjectStore::new(Dictionary::node(1).expect("1 axis"), 5);
        store
            .set_integer(0x1800, 2, 254)
            .expect("in the type's range");
        let p = NodePdos::read(&mut store);
        assert_eq!(p.rejected().len(), 1, "{:?}", p.rejected());
        assert!(sync(&mut NodePdos::read(&mut store), 0.0).is_empty());
        assert!(p.rpdo(0x205).is_some());
    }

    #[test]
    fn an_rpdo_off_the_nodes_own_ids_gets_a_filter_of_its_own() {
        let mut store = ObjectStore::new(Dictionary::node(1).expect("1 axis"), 5);
        let node = NodeId::new(5).expect("node");
        // The defaults: 0x205 (low bits 5) passes the node's own filters.
        assert_eq!(NodePdos::read(&mut store).extra_filters(node), vec![]);
        // RPDO1 on 0x245 (node + 64's id, low bits 69) needs none either; on 0x211 it does.
        for (cob, extra) in [(0x245u32, false), (0x211, true)] {
            store.set_integer(0x1400, 1, i64::from(cob)).expect("cob");
            let want: Vec<ReceiveFilter> = extra
                .then(|| ReceiveFilter::exact(can_driver::CanId::standard(cob as u16).expect("id")))
                .into_iter()
                .collect();
            assert_eq!(
                NodePdos::read(&mut store).extra_filters(node),
                want,
                "0x{cob:X}"
            );
        }
    }

    #[test]
    fn what_the_staged_and_sampled_objects_do_not_hold_goes_to_the_node() {
        let readings = [reading(0.0)];
        let mut sampled = SampleObjects {
            readings: &readings,
            sampled_statusword: true,
            inner: Nothing,
        };
        let statusword = ObjectAddress::new(0x6041, 0);
        assert_eq!(sampled.read(statusword), Ok(vec![0x37, 0x07]));
        let other = ObjectAddress::new(0x2001, 0);
        assert_eq!(sampled.read(other), Err(AbortCode::NO_OBJECT));
        // An SDO upload: the statusword is the drive's now, the reading's sequence stays.
        sampled.sampled_statusword = false;
        assert_eq!(sampled.read(statusword), Err(AbortCode::NO_OBJECT));
        assert_eq!(sampled.read(ObjectAddress::new(0x2003, 0)), Ok(vec![0x21]));
        assert_eq!(sampled.write(other, &[0; 4]), Err(AbortCode::NO_OBJECT));
        assert_eq!(sampled.size_of(other), Err(AbortCode::NO_OBJECT));
        let mut staged = CommandObjects {
            staged: [StagedCommand::default(); MAX_AXES],
            axes: 1,
            inner: Nothing,
        };
        let voltage = ObjectAddress::new(0x2000, 0);
        assert_eq!(staged.read(voltage), Err(AbortCode::NO_OBJECT));
        assert_eq!(staged.size_of(voltage), Err(AbortCode::NO_OBJECT));
    }

    #[test]
    fn an_rpdo_stages_the_command_objects_and_passes_the_rest_on() {
        let mut objects = CommandObjects {
            staged: [StagedCommand::default(); MAX_AXES],
            axes: 2,
            inner: Nothing,
        };
        // Axis 1's objects: 0x2800, 0x2805, 0x6840.
        objects
            .write(ObjectAddress::new(0x2800, 0), &[0x40, 0x42, 0x0F, 0x00])
            .expect("voltage");
        objects
            .write(ObjectAddress::new(0x2805, 0), &[7])
            .expect("seq");
        objects
            .write(ObjectAddress::new(0x6840, 0), &[0x02, 0x00])
            .expect("controlword");
        assert_eq!(
            objects.staged[1],
            StagedCommand {
                voltage_raw: Some(1_000_000),
                seq: Some(7),
                controlword: Some(0x0002),
            }
        );
        assert_eq!(objects.staged[0], StagedCommand::default());
        assert_eq!(
            objects.write(ObjectAddress::new(0x2800, 0), &[0; 3]),
            Err(AbortCode::LENGTH_TOO_LOW)
        );
        // Axis 2 the node does not have, and another object: to the node's objects.
        assert_eq!(
            objects.write(ObjectAddress::new(0x3000, 0), &[0; 4]),
            Err(AbortCode::NO_OBJECT)
        );
        assert_eq!(
            objects.write(ObjectAddress::new(0x2002, 3), &[0; 4]),
            Err(AbortCode::NO_OBJECT)
        );
    }
}
