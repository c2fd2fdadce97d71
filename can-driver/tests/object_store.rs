//! The node's object store behind the SDO server, driven by the SDO client: what a CANopen
//! master sees of a flexstage node's dictionary. Every value and abort code below is written
//! out by hand from the dictionary's tables and CiA 301 Table 22 / §7.3.3 (the PDO mapping
//! procedure), not computed by the code under test.

use can_driver::dictionary::Dictionary;
use can_driver::dictionary::store::ObjectStore;
use can_driver::sdo::{AbortCode, ClientStep, ObjectAddress, SdoClient, SdoError, SdoServer};

const NODE: u8 = 5;

struct Master {
    client: SdoClient,
    server: SdoServer,
    store: ObjectStore,
    frames: usize,
}

impl Master {
    fn new(axes: usize) -> Self {
        let store = ObjectStore::new(Dictionary::node(axes).expect("axes"), NODE);
        Self {
            client: SdoClient::new(1.0).expect("timeout"),
            server: SdoServer::new(1.0).expect("timeout"),
            store,
            frames: 0,
        }
    }

    /// Runs one transfer to its end: the client's frames to the server and back.
    fn run(&mut self, first: [u8; 8]) -> Result<Option<Vec<u8>>, SdoError> {
        let mut request = first;
        loop {
            self.frames += 1;
            let response = self
                .server
                .on_request(&request, 0.0, &mut self.store)
                .expect("the server answers every request of a transfer");
            match self.client.on_response(&response, 0.0) {
                ClientStep::Send(next) => request = next,
                ClientStep::Read(data) => return Ok(Some(data)),
                ClientStep::Written => return Ok(None),
                ClientStep::Failed { error, .. } => return Err(error),
                ClientStep::Ignored => panic!("response ignored"),
            }
        }
    }

    fn read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, SdoError> {
        let first = self
            .client
            .start_read(ObjectAddress::new(index, sub), 0.0)
            .expect("idle");
        self.run(first).map(|d| d.expect("read data"))
    }

    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), SdoError> {
        let first = self
            .client
            .start_write(ObjectAddress::new(index, sub), data, 0.0)
            .expect("idle");
        self.run(first).map(|_| ())
    }

    /// The abort code a write gets, `None` if it is taken.
    fn write_code(&mut self, index: u16, sub: u8, data: &[u8]) -> Option<u32> {
        self.write(index, sub, data)
            .err()
            .map(|e| e.abort_code().expect("an abort").get())
    }
}

#[test]
fn identity_names_and_device_type_read_back() {
    let mut m = Master::new(3);
    // 0x1018:02, product code "FS" and 402: 0x4653_0192, little-endian.
    assert_eq!(
        m.read(0x1018, 2).expect("product"),
        [0x92, 0x01, 0x53, 0x46]
    );
    // Three axes: several logical devices, 0xFFFF_0192; axis 1's own at 0x6FFF: 0x0002_0192.
    assert_eq!(m.read(0x1000, 0).expect("type"), [0x92, 0x01, 0xFF, 0xFF]);
    assert_eq!(
        m.read(0x6FFF, 0).expect("axis type"),
        [0x92, 0x01, 0x02, 0x00]
    );
    // 0x1008, 20 characters: a segmented upload (initiate + 3 segments of 7, 7, 6 bytes).
    m.frames = 0;
    assert_eq!(m.read(0x1008, 0).expect("name"), b"flexstage stage node");
    assert_eq!(m.frames, 4);
    // 0x1200:01, the SDO request COB-ID of node 5: 0x605.
    assert_eq!(m.read(0x1200, 1).expect("cob"), [0x05, 0x06, 0, 0]);
    // 0x60C2 of axis 2 (0x70C2): 5 × 10^-4 s.
    assert_eq!(m.read(0x70C2, 1).expect("value"), [5]);
    assert_eq!(m.read(0x70C2, 2).expect("index"), [(-4i8) as u8]);
}

#[test]
fn missing_objects_and_access_rights_abort_with_their_codes() {
    let mut m = Master::new(3);
    let code = |r: Result<Vec<u8>, SdoError>| r.err().and_then(|e| e.abort_code()).map(|c| c.get());
    assert_eq!(code(m.read(0x1002, 0)), Some(0x0602_0000));
    assert_eq!(code(m.read(0x1018, 5)), Some(0x0609_0011));
    // Three axes: no axis 3 (0x7840).
    assert_eq!(code(m.read(0x7840, 0)), Some(0x0602_0000));
    assert_eq!(m.write_code(0x6041, 0, &[0, 0]), Some(0x0601_0002));
    assert_eq!(m.write_code(0x1008, 0, b"x"), Some(0x0601_0002));
    assert_eq!(m.write_code(0x5002, 0, &[2]), Some(0x0601_0002));
}

#[test]
fn lengths_and_limits_abort_with_their_codes() {
    let mut m = Master::new(1);
    // 0x1017 UNSIGNED16: 250 ms taken; 4 bytes too many, 1 too few.
    assert_eq!(m.write_code(0x1017, 0, &[250, 0]), None);
    assert_eq!(m.read(0x1017, 0).expect("read"), [250, 0]);
    assert_eq!(m.write_code(0x1017, 0, &[1, 0, 0, 0]), Some(0x0607_0012));
    assert_eq!(m.write_code(0x1017, 0, &[1]), Some(0x0607_0013));
    // 0x5000 loop rate 1 ..= 100 000 Hz: both edges in, one past each out.
    assert_eq!(m.write_code(0x5000, 0, &1u32.to_le_bytes()), None);
    assert_eq!(m.write_code(0x5000, 0, &100_000u32.to_le_bytes()), None);
    assert_eq!(
        m.write_code(0x5000, 0, &0u32.to_le_bytes()),
        Some(0x0609_0032)
    );
    assert_eq!(
        m.write_code(0x5000, 0, &100_001u32.to_le_bytes()),
        Some(0x0609_0031)
    );
    // Output stage voltage min, ±500 V in µV.
    assert_eq!(
        m.write_code(0x2002, 1, &(-500_000_000i32).to_le_bytes()),
        None
    );
    assert_eq!(
        m.write_code(0x2002, 1, &(-500_000_001i32).to_le_bytes()),
        Some(0x0609_0032)
    );
    // The node's parameters may change in operational too (the node applies them at once).
    m.store.set_operational(true);
    assert_eq!(m.write_code(0x5000, 0, &2000u32.to_le_bytes()), None);
    assert_eq!(m.store.integer(0x5000, 0), Some(2000));
}

#[test]
fn modes_option_codes_and_reals_take_only_what_the_node_runs() {
    let mut m = Master::new(6);
    // Modes: 0 and -1 (cyclic voltage); CSP (8) is not run yet; the same on axis 5 (0x8860).
    assert_eq!(m.write_code(0x6060, 0, &[(-1i8) as u8]), None);
    assert_eq!(m.write_code(0x6060, 0, &[8]), Some(0x0609_0030));
    assert_eq!(m.write_code(0x8860, 0, &[8]), Some(0x0609_0030));
    assert_eq!(m.write_code(0x8860, 0, &[0]), None);
    // Quick stop option codes 0, 1, 2, 5, 6; 3 is refused.
    assert_eq!(m.write_code(0x605A, 0, &6i16.to_le_bytes()), None);
    assert_eq!(
        m.write_code(0x605A, 0, &3i16.to_le_bytes()),
        Some(0x0609_0030)
    );
    // REAL64: 1.5 taken (8 bytes, a segmented download), NaN refused.
    assert_eq!(m.write_code(0x2010, 1, &1.5f64.to_le_bytes()), None);
    assert_eq!(m.store.real(0x2010, 1), Some(1.5));
    assert_eq!(
        m.write_code(0x2010, 1, &f64::NAN.to_le_bytes()),
        Some(0x0609_0030)
    );
    // COB-ID SYNC with bit 30 (this node would produce SYNC) refused.
    assert_eq!(
        m.write_code(0x1005, 0, &0x4000_0080u32.to_le_bytes()),
        Some(0x0609_0030)
    );
    // Consumer heartbeat: producer 0x7F, 500 ms = 0x007F_01F4 taken; a reserved bit refused.
    assert_eq!(m.write_code(0x1016, 1, &0x007F_01F4u32.to_le_bytes()), None);
    assert_eq!(
        m.write_code(0x1016, 1, &0x017F_01F4u32.to_le_bytes()),
        Some(0x0609_0030)
    );
}

/// The fault reaction option code takes only 2 (the quick stop ramp, the one the drive runs);
/// an INTEGER16 is stored with its sign (the CSP torque offset `0x60B2`, −5); a mapping word
/// names its sub-index (`0x6041:03` does not exist, so it is not mappable: `0x06040041`).
#[test]
fn the_fault_reaction_a_signed_word_and_a_mapped_sub_index_by_hand() {
    let mut m = Master::new(1);
    assert_eq!(m.write_code(0x605E, 0, &2i16.to_le_bytes()), None);
    assert_eq!(
        m.write_code(0x605E, 0, &0i16.to_le_bytes()),
        Some(0x0609_0030)
    );
    assert_eq!(m.write_code(0x60B2, 0, &(-5i16).to_le_bytes()), None);
    assert_eq!(m.store.integer(0x60B2, 0), Some(-5));
    // TPDO1 invalid, sub 0 = 0, then the word of 0x6041:03 (16 bits).
    assert_eq!(m.write_code(0x1800, 1, &0x8000_0185u32.to_le_bytes()), None);
    assert_eq!(m.write_code(0x1A00, 0, &[0]), None);
    assert_eq!(
        m.write_code(0x1A00, 1, &0x6041_0310u32.to_le_bytes()),
        Some(0x0604_0041)
    );
    assert_eq!(m.write_code(0x1A00, 1, &0x6041_0010u32.to_le_bytes()), None);
}

/// The node sets an integer anywhere in its type's range, both ends included: 0x1001
/// (UNSIGNED8) 255, 0x607D:01 (INTEGER32) −2³¹; one past either end is refused.
#[test]
fn the_node_sets_an_integer_up_to_both_ends_of_its_type() {
    let mut m = Master::new(1);
    assert_eq!(m.store.set_integer(0x1001, 0, 255), Ok(()));
    assert_eq!(
        m.store.set_integer(0x1001, 0, 256),
        Err(AbortCode::VALUE_TOO_HIGH)
    );
    let min = i64::from(i32::MIN);
    assert_eq!(m.store.set_integer(0x607D, 1, min), Ok(()));
    assert_eq!(
        m.store.set_integer(0x607D, 1, min - 1),
        Err(AbortCode::VALUE_TOO_LOW)
    );
}

/// An expedited download without its size (`22`) takes the object's own length from the
/// store: 250 ms into the 2-byte heartbeat time `0x1017`.
#[test]
fn an_expedited_download_without_size_takes_the_length_the_store_gives() {
    let mut m = Master::new(1);
    let request = [0x22, 0x17, 0x10, 0x00, 0xFA, 0x00, 0x00, 0x00];
    let answer = m.server.on_request(&request, 0.0, &mut m.store);
    assert_eq!(answer, Some([0x60, 0x17, 0x10, 0x00, 0, 0, 0, 0]));
    assert_eq!(m.store.integer(0x1017, 0), Some(250));
}

#[test]
fn the_error_history_clears_with_zero_only() {
    let mut m = Master::new(1);
    m.store.set_integer(0x1003, 0, 2).expect("count");
    m.store.set_integer(0x1003, 1, 0x8611).expect("newest");
    m.store.set_integer(0x1003, 2, 0x5000).expect("older");
    assert_eq!(m.read(0x1003, 1).expect("newest"), [0x11, 0x86, 0, 0]);
    assert_eq!(m.write_code(0x1003, 0, &[1]), Some(0x0609_0030));
    assert_eq!(m.write_code(0x1003, 0, &[0]), None);
    for sub in 0..=2 {
        assert_eq!(m.store.integer(0x1003, sub), Some(0));
    }
    assert_eq!(
        m.store.set_integer(0x6041, 0, 0x1_0000),
        Err(AbortCode::VALUE_TOO_HIGH)
    );
    assert_eq!(
        m.store.set_integer(0x6064, 0, -(1 << 31) - 1),
        Err(AbortCode::VALUE_TOO_LOW)
    );
}

#[test]
fn the_error_history_holds_the_newest_first_up_to_eight() {
    // CiA 301 §7.5.2.5: sub 0 the number of errors, sub 1 the newest; the field is 8 deep.
    let mut m = Master::new(1);
    for k in 1..=10u32 {
        m.store.record_error(0x0001_FF00 + k);
        let held = k.min(8);
        assert_eq!(m.read(0x1003, 0).expect("count"), [held as u8], "after {k}");
        assert_eq!(
            m.read(0x1003, 1).expect("newest"),
            (0x0001_FF00 + k).to_le_bytes(),
            "after {k}"
        );
    }
    // After ten: 10 at sub 1 down to 3 at sub 8; 1 and 2 dropped.
    for sub in 1..=8u8 {
        let want = 0x0001_FF00 + 11 - u32::from(sub);
        assert_eq!(
            m.store.integer(0x1003, sub),
            Some(i64::from(want)),
            "sub {sub}"
        );
    }
    assert_eq!(m.write_code(0x1003, 0, &[0]), None);
    assert_eq!(m.read(0x1003, 0).expect("count"), [0]);
    m.store.record_error(0x8130);
    assert_eq!(m.read(0x1003, 0).expect("count"), [1]);
    assert_eq!(m.store.integer(0x1003, 2), Some(0), "cleared before");
}

/// CiA 301 §7.3.3's procedure to remap TPDO1 to the position alone, with each wrong step
/// refused on the way.
#[test]
fn a_tpdo_is_remapped_by_the_standard_procedure_only() {
    let mut m = Master::new(1);
    let u32le = |v: u32| v.to_le_bytes();
    // While TPDO1 is valid its mapping is locked.
    assert_eq!(m.write_code(0x1A00, 0, &[0]), Some(0x0601_0000));
    assert_eq!(
        m.write_code(0x1A00, 1, &u32le(0x6064_0020)),
        Some(0x0601_0000)
    );
    // Its COB-ID cannot move while it stays valid; a 29-bit id is refused.
    assert_eq!(m.write_code(0x1800, 1, &u32le(0x186)), Some(0x0609_0030));
    assert_eq!(
        m.write_code(0x1800, 1, &u32le(0xA000_0185)),
        Some(0x0609_0030)
    );
    // 1. invalidate, 2. mapping off.
    assert_eq!(m.write_code(0x1800, 1, &u32le(0x8000_0185)), None);
    assert_eq!(
        m.write_code(0x1A00, 1, &u32le(0x6064_0020)),
        Some(0x0601_0000)
    );
    assert_eq!(m.write_code(0x1A00, 0, &[0]), None);
    // 3. words: a receive-only object, a wrong length and a missing object are refused.
    assert_eq!(
        m.write_code(0x1A00, 2, &u32le(0x6040_0010)),
        Some(0x0604_0041)
    );
    assert_eq!(
        m.write_code(0x1A00, 2, &u32le(0x6064_0010)),
        Some(0x0604_0041)
    );
    assert_eq!(
        m.write_code(0x1A00, 2, &u32le(0x6099_0020)),
        Some(0x0604_0041)
    );
    for sub in 1..=3 {
        assert_eq!(m.write_code(0x1A00, sub, &u32le(0x6064_0020)), None);
    }
    // 4. three 32-bit words are 96 bits: too long; two (64) are taken.
    assert_eq!(m.write_code(0x1A00, 0, &[3]), Some(0x0604_0042));
    assert_eq!(m.write_code(0x1A00, 0, &[2]), None);
    // With sub 0 non-zero the words are locked again.
    assert_eq!(
        m.write_code(0x1A00, 1, &u32le(0x6041_0010)),
        Some(0x0601_0000)
    );
    // 5. valid again on a new id; transmission types past 240 are not run here.
    assert_eq!(m.write_code(0x1800, 2, &[254]), Some(0x0609_0030));
    assert_eq!(m.write_code(0x1800, 2, &[240]), None);
    assert_eq!(m.write_code(0x1800, 1, &u32le(0x0000_0186)), None);
    assert_eq!(m.store.mapping(0x1A00), vec![0x6064_0020, 0x6064_0020]);
    // Operational: no PDO parameter changes at all.
    m.store.set_operational(true);
    assert_eq!(m.write_code(0x1800, 2, &[1]), Some(0x0800_0022));
}
