"""python-canopen as the CANopen master of `flexstage sim`: a CiA 301 stack none of us wrote
reads and writes the node's object dictionary by SDO, as the EDS describes it.

    python3 master_vs_sim.py --iface vcan1 --node 1 --eds can-driver/flexstage.eds

`flexstage sim` must be running on IFACE with that node id and the EDS's axis count (3 for
`flexstage.eds`), in NMT pre-operational (its boot state). Steps, each a function:

1. identity: 0x1018:01..04 read by SDO equal the EDS's [DeviceInfo] and defaults;
2. every readable entry of the EDS read by SDO: its size is its type's, its value the EDS's
   default, except the entries of `NOT_DEFAULT` (the value the sim runs with, and why);
3. PDO mapping in pre-operational: TPDO1 read with python-canopen's pdo API equals the
   EDS's mapping; remapped to two other mappable objects with `tpdo.save()` (CiA 301
   §7.3.3's procedure: COB-ID invalid, sub 0 = 0, the words, sub 0 = n, COB-ID valid), read
   back by raw SDO and by `tpdo.read()`; then the EDS's mapping restored the same way;
4. refusals: each a standard abort code (CiA 301 Table 22), as `dictionary/store.rs` and
   `stage_node/objects.rs` document them, and a refused value is not stored;
5. NMT: start and pre-operational commands, seen in the node's heartbeat; a PDO parameter
   written while operational is refused;
6. CiA 402: each axis's drive state machine walked by SDO writes of its controlword (0x6040 +
   0x800·a), every statusword (0x6041 + 0x800·a) checked as a word and as the state
   python-canopen's own p402 table (`State402.SW_MASK`) names: Enable operation refused in
   pre-operational; in operational 0x6060 = -1 on every axis, every axis to Operation enabled,
   one quick-stopped, the others disabled, a fault reset outside Fault.

7. the cyclic voltage mode on the PDOs: the default TPDOs and RPDOs read with the pdo API;
   in operational every axis walked to Operation enabled by its RPDO's controlword, then
   300 SYNCs (CiA 301's, without counter) moving every axis by +10 V, each TPDO checked
   (statusword, sequences) and the positions moved and settled; then a quick stop and a
   disable by RPDO (`check_voltage_mode_on_pdos`);
8. a remapped TPDO1 (position, statusword: 6 bytes) and RPDO1 (the target voltage alone: 4
   bytes) saved in pre-operational are the ones on the wire in operational: axis 0 driven
   by them for 100 SYNCs, every TPDO1 decoded with the new map; then both restored
   (`check_remapped_pdos_on_the_wire`);
9. a communication error: the command watchdog run out, seen as EMCYs by python-canopen's
   EMCY consumer, the heartbeat PRE-OPERATIONAL (0x1029:01 = 0), the EMCYs' axes in Fault
   and the others stopped, 0x1001 and the error field 0x1003 as the EMCYs said; the fault
   reset by SDO sends EMCY 0x0000, and NMT start makes the node operational again
   (`check_communication_error`);
10. the SYNC consumer's length check (CiA 301 §7.5.2.22, 0x1019): with 0x1019 = 0 a SYNC
   with counter (`sync.transmit(3)`) is answered by EMCY 0x8240 and sends no TPDO (axis 0's
   reading sequence 0x2003, read by SDO, does not move), and the node stays operational; 0x1019 refused while 0x1006 is not 0, and 1 refused; with
   0x1006 = 0 and 0x1019 = 5 a SYNC without counter gets the EMCY and one with counter 1
   its TPDO; then both restored (`check_sync_length`).

Prints "python-canopen: N SDO transfers, M objects read, K checked, F failed; S SDO frames
from the node; R RPDOs sent, T TPDOs checked". N is counted on the bus, from the node's answers: every initiate response
(upload or download) and every abort the node sent; S is every frame of its SDO channel
(0x580 + node), which `flexstage sim` counts too (its "heartbeats / EMCY / SDO" line). Exit 0 when every check passed, 1 on any mismatch (each printed as FAIL).
"""
import argparse
import struct
import sys

import canopen
from canopen.objectdictionary import ODArray, ODRecord, ODVariable
from canopen.profiles.p402 import State402
from canopen.sdo import SdoAbortedError

# Entries whose value in `flexstage sim` is not the EDS's default, and the value it is. The
# amplifier parameters of each axis a are those in effect (stage_node/objects.rs), from the
# shipped stage (models/stages/flexstage_3prr.urdf, every actuator): voltage_min_v = -20 V,
# voltage_max_v = 120 V, and the rest voltage rest_extension_m * k_v_per_m = 5e-5 m * 5e5 V/m
# = 25 V; in µV (the objects' unit). The EDS's defaults (-500 V, 500 V, 0 V) are the
# dictionary's, for a node without a stage.
#
# The CiA 402 objects the drive state machine of each axis produces (stage_node/objects.rs):
# the statusword of Switch on disabled after boot (CiA 402's state coding, as in axis-control's
# drive_state module docs: bits 0-3 = 0, bit 6 switch on disabled = 1), with bit 5 quick stop
# (active low) = 1, bit 9 remote = 1 and bit 10 target reached = 1 (the output at its rest
# target): 0x0040 + 0x0020 + 0x0200 + 0x0400 = 0x0660; the modes of operation display -1, the
# cyclic voltage mode, which the node runs also while 0x6060 is 0. The EDS's defaults (0) are
# those of values the device produces.
AXIS_OFFSET = 0x800
NOT_DEFAULT = {}
for _a in range(3):
    NOT_DEFAULT[(0x2002 + AXIS_OFFSET * _a, 1)] = (-20_000_000, "voltage min of the stage's amplifier (-20 V)")
    NOT_DEFAULT[(0x2002 + AXIS_OFFSET * _a, 2)] = (120_000_000, "voltage max of the stage's amplifier (120 V)")
    NOT_DEFAULT[(0x2002 + AXIS_OFFSET * _a, 5)] = (25_000_000, "rest voltage of the stage's actuator (25 V)")
    NOT_DEFAULT[(0x6041 + AXIS_OFFSET * _a, 0)] = (0x0660, "statusword: Switch on disabled, quick stop off, remote, target reached")
    NOT_DEFAULT[(0x6061 + AXIS_OFFSET * _a, 0)] = (-1, "modes of operation display: the cyclic voltage mode the node runs")

# The statuswords of the node's axes (virtual-stage/tests/node_drive_state.rs, README "The node
# as a CANopen device"): CiA 402-2's state coding in bits 0-3, 5 and 6, with bit 9 remote
# (always), bit 10 target reached (the output at its target) and bit 4 voltage enabled (the
# output driven: Operation enabled, and the quick stop ramp).
#   Switch on disabled 0x0040 + quick stop 0x0020 + remote + target reached = 0x0660
#   Ready to switch on 0x0021 + remote + target reached                       = 0x0621
#   Switched on        0x0023 + remote + target reached                       = 0x0623
#   Operation enabled  0x0027 + voltage enabled 0x0010 + remote + reached     = 0x0637
#   Quick stop active  0x0007 + voltage enabled + remote (ramping, not reached) = 0x0217,
#                      at rest (the ramp zero long, its target reached) 0x0217 + 0x0400 = 0x0617
SW_SWITCH_ON_DISABLED = 0x0660
SW_READY_TO_SWITCH_ON = 0x0621
SW_SWITCHED_ON = 0x0623
SW_OPERATION_ENABLED = 0x0637
SW_QUICK_STOP_AT_REST = 0x0617
# CiA 402's controlwords (bits 0-3 and 7): Shutdown, Switch on, Enable operation (transitions 2,
# 3, 4 from Switch on disabled), Quick stop (11), Disable voltage (9), Fault reset (15).
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_QUICK_STOP = 0x0002
CW_DISABLE_VOLTAGE = 0x0000
CW_FAULT_RESET = 0x0080
# The walk to Operation enabled: each word, the statusword after it, and the two states it is a
# transition between (as python-canopen's State402.TRANSITIONTABLE names them).
WALK = [(CW_SHUTDOWN, SW_READY_TO_SWITCH_ON, "SWITCH ON DISABLED", "READY TO SWITCH ON"),
        (CW_SWITCH_ON, SW_SWITCHED_ON, "READY TO SWITCH ON", "SWITCHED ON"),
        (CW_ENABLE_OPERATION, SW_OPERATION_ENABLED, "SWITCHED ON", "OPERATION ENABLED")]
AXES = 3

# CiA 301 Table 22, the codes the node answers with (dictionary/store.rs's table).
READ_ONLY = 0x06010002
NO_OBJECT = 0x06020000
NO_SUBINDEX = 0x06090011
UNSUPPORTED_ACCESS = 0x06010000
CANNOT_MAP = 0x06040041
PDO_TOO_LONG = 0x06040042
LENGTH_TOO_HIGH = 0x06070012
LENGTH_TOO_LOW = 0x06070013
VALUE_TOO_HIGH = 0x06090031
VALUE_TOO_LOW = 0x06090032
INVALID_VALUE = 0x06090030
DEVICE_STATE = 0x08000022

# The sizes in bytes of the numeric CiA 301 types the EDS uses (Table 44's data type codes).
TYPE_BYTES = {0x0001: 1, 0x0002: 1, 0x0003: 2, 0x0004: 4, 0x0005: 1, 0x0006: 2, 0x0007: 4,
              0x0011: 8}
VISIBLE_STRING = 0x0009

# TPDO1's mapping in the EDS (0x1A00): statusword 0x6041 (16 bits), position actual value
# 0x6064 (32), reading sequence 0x2003 (8), applied command sequence 0x2004 (8): 64 bits.
TPDO1_DEFAULT = [0x60410010, 0x60640020, 0x20030008, 0x20040008]
# The new mapping: voltage actual value 0x2001 (INTEGER32) then statusword 0x6041 (UNSIGNED16).
TPDO1_NEW = [(0x2001, 0, 32), (0x6041, 0, 16)]
TPDO1_NEW_WORDS = [0x20010020, 0x60410010]


class Tally:
    """Counts of the run: SDO transfers seen on the bus, objects read, checks, failures."""

    def __init__(self):
        self.transfers = 0
        self.frames = 0
        self.read = 0
        self.checked = 0
        self.failed = 0
        self.rpdos = 0
        self.tpdos = 0

    def on_server_frame(self, can_id, data, timestamp):
        """A frame of the node's SDO server (0x580 + node): an initiate response of an
        upload (command specifier 2) or a download (3), or an abort (4), ends or starts one
        transfer each; segment responses do not count (`frames` counts every frame)."""
        self.frames += 1
        if data and data[0] >> 5 in (2, 3, 4):
            self.transfers += 1

    def check(self, ok, what):
        """One check: counted; printed with FAIL when it does not hold."""
        self.checked += 1
        if not ok:
            self.failed += 1
            print(f"FAIL: {what}")
        return ok


def connect(iface, node_id, eds, tally):
    """The network on IFACE (SocketCAN, classical frames) and the node as a RemoteNode of the
    EDS, its SDO server's answers counted by `tally`."""
    network = canopen.Network()
    network.connect(interface="socketcan", channel=iface)
    node = canopen.RemoteNode(node_id, eds)
    network.add_node(node)
    # Under emulation (the test VM) the node may take longer than python-canopen's 0.3 s.
    node.sdo.RESPONSE_TIMEOUT = 3.0
    network.subscribe(0x580 + node_id, tally.on_server_frame)
    return network, node


def entries(od):
    """Every variable of the dictionary, in index and sub-index order."""
    for index in sorted(od.indices):
        obj = od.indices[index]
        if isinstance(obj, ODVariable):
            yield obj
        elif isinstance(obj, (ODRecord, ODArray)):
            for sub in sorted(obj.subindices):
                yield obj.subindices[sub]


def upload(node, tally, index, sub):
    """The bytes of index:sub by SDO upload."""
    tally.read += 1
    return node.sdo.upload(index, sub)


def decode(var, data):
    """The value of `data` as the entry's type (little-endian), or None for a wrong size."""
    if var.data_type == VISIBLE_STRING:
        return data.decode("ascii", "replace")
    size = TYPE_BYTES.get(var.data_type)
    if size is None or len(data) != size:
        return None
    return var.decode_raw(data)


def check_identity(node, tally):
    """0x1018:01..04 by SDO against the EDS: its [DeviceInfo] (vendor, product, revision
    numbers) and 0x1018's defaults (serial number)."""
    info = node.object_dictionary.device_information
    want = {1: info.vendor_number, 2: info.product_number, 3: info.revision_number,
            4: node.object_dictionary[0x1018][4].default}
    for sub, value in want.items():
        got = struct.unpack("<I", upload(node, tally, 0x1018, sub))[0]
        tally.check(got == value, f"0x1018:{sub:02X} = 0x{got:08X}, the EDS says 0x{value:08X}")
        print(f"  identity 0x1018:{sub:02X} = 0x{got:08X}")


def expected_value(var):
    """What the sim holds at the entry: `NOT_DEFAULT`'s value, else the EDS's default."""
    return NOT_DEFAULT.get((var.index, var.subindex), (var.default, None))[0]


def check_every_readable(node, tally):
    """Every readable entry of the EDS by SDO: its size is its type's, its value the EDS's
    default (or `NOT_DEFAULT`'s). Returns how many entries were read."""
    n = 0
    for var in entries(node.object_dictionary):
        if not var.readable:
            continue
        n += 1
        where = f"0x{var.index:04X}:{var.subindex:02X} {var.name}"
        try:
            data = upload(node, tally, var.index, var.subindex)
        except SdoAbortedError as e:
            tally.check(False, f"{where}: read refused with 0x{e.code:08X}")
            continue
        value = decode(var, data)
        if not tally.check(value is not None, f"{where}: {len(data)} bytes, not its type's size"):
            continue
        want = expected_value(var)
        tally.check(value == want, f"{where} = {value!r}, expected {want!r}")
    for (index, sub), (value, why) in sorted(NOT_DEFAULT.items()):
        print(f"  0x{index:04X}:{sub:02X} = {value} rather than the EDS's default: {why}")
    print(f"  {n} entries read: {n - len(NOT_DEFAULT)} at the EDS's default, "
          f"{len(NOT_DEFAULT)} at the stage's or the drive's values")
    return n


def mapping_words(node, tally, index):
    """Sub 0 and the mapping words of a PDO mapping object, by raw SDO."""
    count = upload(node, tally, index, 0)[0]
    return [struct.unpack("<I", upload(node, tally, index, s))[0] for s in range(1, count + 1)]


def expect_abort(tally, code, what, action):
    """`action` must be refused with abort `code`."""
    try:
        action()
    except SdoAbortedError as e:
        tally.check(e.code == code, f"{what}: abort 0x{e.code:08X}, expected 0x{code:08X}")
        print(f"  {what}: abort 0x{e.code:08X} ({SdoAbortedError.CODES.get(e.code, '?')})")
        return
    tally.check(False, f"{what}: accepted, expected abort 0x{code:08X}")


def enter(node, tally, command, state):
    """Sends an NMT command and checks the node's heartbeat shows `state`. The first heartbeat
    after the command may be one the node sent before it took the command (its heartbeat timer
    fired while the command was on its way: seen once in the VM, at a period of about 100 ms):
    only then is the next one waited for, and it must show `state`."""
    node.nmt.send_command(command)
    got = node.nmt.wait_for_heartbeat(timeout=5)
    if got != state:
        print(f"  NMT 0x{command:02X}: a heartbeat {got} crossed the command; waiting for the next")
        got = node.nmt.wait_for_heartbeat(timeout=5)
    tally.check(got == state, f"after NMT command 0x{command:02X}: heartbeat says {got}, expected {state}")
    print(f"  NMT 0x{command:02X}: heartbeat {got}")


def save_pdo1(pdos, variables):
    """PDO 1 of `pdos` (a node's `tpdo` or `rpdo`) mapped to `variables` ((index, sub,
    bits)...) and saved by python-canopen."""
    pdos.read()
    pdo = pdos[1]
    pdo.clear()
    for index, sub, bits in variables:
        pdo.add_variable(index, sub, bits)
    pdo.enabled = True
    pdo.save()


def save_tpdo1(node, variables):
    """TPDO1 mapped to `variables` and saved."""
    save_pdo1(node.tpdo, variables)


def check_tpdo_remap(node, tally):
    """In pre-operational: TPDO1 read by the pdo API is the EDS's mapping; remapped with
    `tpdo.save()`, read back; restored."""
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.tpdo.read()
    tpdo = node.tpdo[1]
    got = [v.index << 16 | v.subindex << 8 | v.length for v in tpdo.map]
    tally.check(got == TPDO1_DEFAULT, f"TPDO1 mapping {got}, the EDS's is {TPDO1_DEFAULT}")
    tally.check(tpdo.cob_id == 0x180 + node.id and tpdo.enabled,
                f"TPDO1 COB-ID 0x{tpdo.cob_id:X} enabled {tpdo.enabled}")
    save_tpdo1(node, TPDO1_NEW)
    words = mapping_words(node, tally, 0x1A00)
    tally.check(words == TPDO1_NEW_WORDS, f"0x1A00 after save: {[hex(w) for w in words]}")
    cob = struct.unpack("<I", upload(node, tally, 0x1800, 1))[0]
    tally.check(cob == 0x180 + node.id, f"0x1800:01 after save: 0x{cob:08X}, expected valid 0x{0x180 + node.id:X}")
    node.tpdo.read()
    names = [(v.index, v.subindex, v.length) for v in node.tpdo[1].map]
    tally.check(names == TPDO1_NEW, f"tpdo.read() after save: {names}")
    print(f"  TPDO1 remapped to {[hex(w) for w in words]} and read back")
    check_mapping_refusals(node, tally)
    save_tpdo1(node, [(w >> 16, (w >> 8) & 0xFF, w & 0xFF) for w in TPDO1_DEFAULT])
    words = mapping_words(node, tally, 0x1A00)
    tally.check(words == TPDO1_DEFAULT, f"0x1A00 restored: {[hex(w) for w in words]}")


def download(node, index, sub, data):
    """A raw SDO download (the node's answer counted by the tally's subscription)."""
    return lambda: node.sdo.download(index, sub, data)


def u32(value):
    """UNSIGNED32, little-endian."""
    return struct.pack("<I", value)


def check_mapping_refusals(node, tally):
    """CiA 301 §7.3.3's rules, with store.rs's codes: a mapping changed while the PDO is
    valid, or while sub 0 is not 0; a word naming no entry, or an entry a TPDO cannot carry;
    more than 64 bits; a COB-ID changed while the PDO stays valid; a transmission type the
    node does not run."""
    expect_abort(tally, INVALID_VALUE, "0x1800:01 = 0x182 while TPDO1 stays valid on 0x181",
                 download(node, 0x1800, 1, u32(0x182)))
    expect_abort(tally, INVALID_VALUE, "0x1800:02 = 254 (event-driven; the node runs only 0..=240)",
                 download(node, 0x1800, 2, b"\xfe"))
    expect_abort(tally, UNSUPPORTED_ACCESS, "0x1A00:01 written while TPDO1 is valid",
                 download(node, 0x1A00, 1, u32(0x60640020)))
    node.sdo.download(0x1800, 1, u32(0x8000_0000 | 0x180 + node.id))
    node.sdo.download(0x1A00, 0, b"\x00")
    expect_abort(tally, CANNOT_MAP, "0x1A00:01 naming 0x1002:00, which does not exist",
                 download(node, 0x1A00, 1, u32(0x10020020)))
    expect_abort(tally, CANNOT_MAP, "0x1A00:01 naming 0x6040:00 (controlword: RPDO only)",
                 download(node, 0x1A00, 1, u32(0x60400010)))
    # 0x1A00:01..03 (32 + 32 + 16 bits) then sub 0 = 3 is 80 bits: over a classical PDO's 64.
    for sub, word in ((1, 0x60640020), (2, 0x20010020), (3, 0x60410010)):
        node.sdo.download(0x1A00, sub, u32(word))
    expect_abort(tally, PDO_TOO_LONG, "0x1A00:00 = 3 enabling 80 bits",
                 download(node, 0x1A00, 0, b"\x03"))
    node.sdo.download(0x1A00, 0, b"\x02")
    expect_abort(tally, UNSUPPORTED_ACCESS, "0x1A00:01 written while 0x1A00:00 = 2 (TPDO1 not valid)",
                 download(node, 0x1A00, 1, u32(0x60410010)))
    node.sdo.download(0x1800, 1, u32(0x180 + node.id))


def check_refusals(node, tally):
    """Refused reads and writes with CiA 301 Table 22's codes (store.rs, objects.rs)."""
    expect_abort(tally, READ_ONLY, "write 0x1018:01 (vendor-id, read-only)",
                 download(node, 0x1018, 1, b"\x01\x00\x00\x00"))
    expect_abort(tally, READ_ONLY, "write 0x1008:00 (device name, const)",
                 download(node, 0x1008, 0, b"renamed node"))
    expect_abort(tally, NO_OBJECT, "read 0x1002:00 (no such object)",
                 lambda: node.sdo.upload(0x1002, 0))
    expect_abort(tally, NO_OBJECT, "write 0x1002:00 (no such object)",
                 download(node, 0x1002, 0, b"\x00\x00\x00\x00"))
    expect_abort(tally, NO_SUBINDEX, "read 0x1018:05 (no such sub-index)",
                 lambda: node.sdo.upload(0x1018, 5))
    expect_abort(tally, LENGTH_TOO_HIGH, "write 4 bytes to 0x1017:00 (UNSIGNED16)",
                 download(node, 0x1017, 0, b"\x64\x00\x00\x00"))
    expect_abort(tally, LENGTH_TOO_LOW, "write 1 byte to 0x1006:00 (UNSIGNED32)",
                 download(node, 0x1006, 0, b"\x64"))
    # 0x5000 loop rate: 1 ..= 100 000 Hz (README's defaults table); 100 001 is above.
    expect_abort(tally, VALUE_TOO_HIGH, "write 100001 to 0x5000:00 (loop rate, at most 100000 Hz)",
                 download(node, 0x5000, 0, u32(100_001)))
    expect_abort(tally, VALUE_TOO_LOW, "write 0 to 0x5000:00 (loop rate, at least 1 Hz)",
                 download(node, 0x5000, 0, u32(0)))
    # the loop rate refused twice is still the default
    tally.check(upload(node, tally, 0x5000, 0) == u32(2000), "0x5000:00 after the refusals")


def check_operational_refusal(node, tally):
    """In operational, a PDO parameter is not written (CiA 301 §7.3.3: 0x08000022); back in
    pre-operational it is."""
    enter(node, tally, 0x01, "OPERATIONAL")
    expect_abort(tally, DEVICE_STATE, "write 0x1800:02 while operational",
                 download(node, 0x1800, 2, b"\x01"))
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x1800, 2, b"\x01")
    tally.check(upload(node, tally, 0x1800, 2) == b"\x01", "0x1800:02 written back in pre-operational")


def p402_state(word):
    """The state python-canopen's p402 names for statusword `word`: the one entry of
    `State402.SW_MASK` whose mask and value it matches (None when none or several do)."""
    names = [name for name, (mask, bits) in State402.SW_MASK.items() if word & mask == bits]
    return names[0] if len(names) == 1 else None


def axis_index(base, axis):
    """The index of a CiA 402 object of `axis`: `base + 0x800·axis` (stage_node/objects.rs)."""
    return base + AXIS_OFFSET * axis


def statusword(node, tally, axis, want, state, after):
    """Reads axis's statusword (0x6041) and checks it is `want` and that python-canopen's
    p402 names it `state`."""
    word = struct.unpack("<H", upload(node, tally, axis_index(0x6041, axis), 0))[0]
    name = p402_state(word)
    tally.check(word == want, f"axis {axis} after {after}: statusword 0x{word:04X}, expected 0x{want:04X}")
    tally.check(name == state, f"axis {axis} after {after}: p402 names 0x{word:04X} {name}, expected {state}")
    return word, name


def controlword(node, axis, cw):
    """The download of controlword `cw` (UNSIGNED16) to axis's 0x6040."""
    return download(node, axis_index(0x6040, axis), 0, struct.pack("<H", cw))


def transition(node, tally, axis, cw, want, before, state):
    """Writes `cw` to axis's controlword, checks it is python-canopen's word for the transition
    `before` -> `state` (State402.TRANSITIONTABLE), then the statusword after it."""
    table = State402.TRANSITIONTABLE.get((before, state))
    tally.check(table == cw, f"p402's word for {before} -> {state} is {table}, we write 0x{cw:04X}")
    controlword(node, axis, cw)()
    statusword(node, tally, axis, want, state, f"0x{cw:04X}")


def check_enable_refused_pre_operational(node, tally, axis):
    """In pre-operational, Shutdown and Switch on walk the axis to Switched on; Enable
    operation is refused with 0x08000022 (objects.rs: only while NMT operational) and the axis
    stays Switched on; Disable voltage (transition 10) takes it back to Switch on disabled."""
    for cw, want, before, state in WALK[:2]:
        transition(node, tally, axis, cw, want, before, state)
    expect_abort(tally, DEVICE_STATE, f"axis {axis}: 0x6040 = 0x000F (Enable operation) in pre-operational",
                 controlword(node, axis, CW_ENABLE_OPERATION))
    statusword(node, tally, axis, SW_SWITCHED_ON, "SWITCHED ON", "the refused 0x000F")
    transition(node, tally, axis, CW_DISABLE_VOLTAGE, SW_SWITCH_ON_DISABLED, "SWITCHED ON",
               "SWITCH ON DISABLED")


def check_modes_of_operation(node, tally):
    """0x6060 = -1 (the cyclic voltage mode) on every axis, read back, and 0x6061 reads -1; a
    mode the node does not run (8, cyclic synchronous position) is refused with 0x06090030
    and the -1 is kept."""
    for axis in range(AXES):
        node.sdo.download(axis_index(0x6060, axis), 0, struct.pack("<b", -1))
        for base in (0x6060, 0x6061):
            got = struct.unpack("<b", upload(node, tally, axis_index(base, axis), 0))[0]
            tally.check(got == -1, f"axis {axis}: 0x{axis_index(base, axis):04X} = {got}, expected -1")
    expect_abort(tally, INVALID_VALUE, "axis 0: 0x6060 = 8 (CSP, not run)",
                 download(node, 0x6060, 0, struct.pack("<b", 8)))
    got = struct.unpack("<b", upload(node, tally, 0x6060, 0))[0]
    tally.check(got == -1, f"0x6060 after the refused 8: {got}, expected -1 kept")
    print(f"  0x6060 = -1 on {AXES} axes; 0x6061 reads -1")


def check_quick_stop(node, tally, axis):
    """Quick stop (transition 11) from Operation enabled: Quick stop active while the output
    ramps to its rest voltage, which takes (output - rest) / ramp s, then on to Switch on
    disabled (12, quick stop option 2). The word while ramping is 0x0217 (bit 10 target
    reached clear). Here no command was ever sent, so the output sat at rest when Operation
    enabled was entered (it holds its voltage then): the ramp is zero long, its target reached
    at once (0x0217 + bit 10 = 0x0617), and the node ends it (12) as soon as its clock moves
    on, which a frame received later does, usually our read itself. So the first read is
    0x0617 or 0x0660; 0x0217 would say the output was away from rest, which nothing in this run
    drives. A read after it must find Switch on disabled."""
    table = State402.TRANSITIONTABLE.get(("OPERATION ENABLED", "QUICK STOP ACTIVE"))
    tally.check(table == CW_QUICK_STOP, f"p402's quick stop word is {table}")
    controlword(node, axis, CW_QUICK_STOP)()
    word = struct.unpack("<H", upload(node, tally, axis_index(0x6041, axis), 0))[0]
    ok = {SW_QUICK_STOP_AT_REST: "QUICK STOP ACTIVE", SW_SWITCH_ON_DISABLED: "SWITCH ON DISABLED"}
    tally.check(word in ok, f"axis {axis} after 0x0002: statusword 0x{word:04X}, expected 0x0617 or 0x0660")
    tally.check(p402_state(word) == ok.get(word), f"axis {axis}: p402 names 0x{word:04X} {p402_state(word)}")
    print(f"  axis {axis} quick stop: 0x{word:04X} ({p402_state(word)}) at the first read")
    statusword(node, tally, axis, SW_SWITCH_ON_DISABLED, "SWITCH ON DISABLED", "the zero-long ramp")


def check_drive_states(node, tally):
    """CiA 402 by SDO on every axis, with python-canopen's p402 tables as the decode: the
    pre-operational refusal on axis 0; NMT start; 0x6060 = -1; every axis walked to Operation
    enabled; axis 0 quick-stopped, the others disabled; a fault reset outside Fault changes
    nothing; back to pre-operational. Prints the SDO transfers it took."""
    first = tally.transfers
    for axis in range(AXES):
        statusword(node, tally, axis, SW_SWITCH_ON_DISABLED, "SWITCH ON DISABLED", "the earlier steps")
    check_enable_refused_pre_operational(node, tally, 0)
    enter(node, tally, 0x01, "OPERATIONAL")
    check_modes_of_operation(node, tally)
    for axis in range(AXES):
        for cw, want, before, state in WALK:
            transition(node, tally, axis, cw, want, before, state)
        print(f"  axis {axis}: 0x0006, 0x0007, 0x000F -> 0x0621, 0x0623, 0x0637 (OPERATION ENABLED)")
    check_quick_stop(node, tally, 0)
    for axis in range(1, AXES):
        transition(node, tally, axis, CW_DISABLE_VOLTAGE, SW_SWITCH_ON_DISABLED, "OPERATION ENABLED",
                   "SWITCH ON DISABLED")
    # 0x0080 in Switch on disabled: bits 0-3 = 0 decode as Disable voltage, which is no
    # transition there, and the fault reset (15) needs Fault: the word is stored, nothing moves.
    controlword(node, 1, CW_FAULT_RESET)()
    statusword(node, tally, 1, SW_SWITCH_ON_DISABLED, "SWITCH ON DISABLED", "0x0080 outside Fault")
    got = struct.unpack("<H", upload(node, tally, axis_index(0x6040, 1), 0))[0]
    tally.check(got == CW_FAULT_RESET, f"axis 1: 0x6040 reads 0x{got:04X}, expected the last word 0x0080")
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    for axis in range(AXES):
        statusword(node, tally, axis, SW_SWITCH_ON_DISABLED, "SWITCH ON DISABLED", "NMT pre-operational")
    print(f"  CiA 402: {tally.transfers - first} SDO transfers")


# The cyclic voltage mode on the PDOs (step 7). Each axis's default TPDO a+1 maps statusword,
# position actual value (1 pm), reading sequence, applied command sequence; its RPDO a+1 target
# voltage (1 uV), command sequence, controlword (can-driver/src/dictionary/communication.rs).
# The statusword in a TPDO has the sample's bit 8, sensor valid, on top of the SDO's word.
SW_SENSOR_VALID = 0x0100
# The rest voltage of every axis (NOT_DEFAULT above), and the step the run moves them by.
REST_UV = 25_000_000
STEP_UV = 10_000_000
MOTION_SYNCS = 300
RAMP_SYNCS = 100
# The command watchdog while python drives (0x5001, us): python's pace under emulation is far
# from the node's 2 kHz, and the run judges behaviour, not timing.
WATCHDOG_US = 2_000_000


class Cyclic:
    """python-canopen's PDO maps of the node's axes, with the TPDOs python-canopen decoded
    queued as they arrive (one SYNC's worth at a time)."""

    def __init__(self, network, node, tally):
        import queue
        self.network, self.node, self.tally = network, node, tally
        self.received = queue.Queue()
        self.rpdos, self.tpdos = 0, 0
        self.seq = 0
        node.tpdo.read()
        node.rpdo.read()
        for axis in range(AXES):
            tpdo, rpdo = node.tpdo[axis + 1], node.rpdo[axis + 1]
            want_t = [(axis_index(i, axis), 0, b) for i, b in ((0x6041, 16), (0x6064, 32), (0x2003, 8), (0x2004, 8))]
            want_r = [(axis_index(i, axis), 0, b) for i, b in ((0x2000, 32), (0x2005, 8), (0x6040, 16))]
            got_t = [(v.index, v.subindex, v.length) for v in tpdo.map]
            got_r = [(v.index, v.subindex, v.length) for v in rpdo.map]
            tally.check(got_t == want_t, f"TPDO{axis + 1} mapping {got_t}, expected {want_t}")
            tally.check(got_r == want_r, f"RPDO{axis + 1} mapping {got_r}, expected {want_r}")
            cob_t, cob_r = 0x180 + 0x100 * axis + node.id, 0x200 + 0x100 * axis + node.id
            tally.check(tpdo.cob_id == cob_t and tpdo.enabled and tpdo.trans_type == 1,
                        f"TPDO{axis + 1}: COB-ID 0x{tpdo.cob_id:X} type {tpdo.trans_type}, expected 0x{cob_t:X} type 1")
            tally.check(rpdo.cob_id == cob_r and rpdo.enabled and rpdo.trans_type == 1,
                        f"RPDO{axis + 1}: COB-ID 0x{rpdo.cob_id:X} type {rpdo.trans_type}, expected 0x{cob_r:X} type 1")
            tpdo.add_callback(lambda m, a=axis: self.received.put((a, [v.raw for v in m.map])))

    def cycle(self, targets_uv, controlwords):
        """One cycle: each axis's RPDO (target voltage, sequence, controlword), then a SYNC
        without counter (CiA 301's, python-canopen's `sync.transmit()`), then every axis's
        TPDO of that SYNC: {axis: (statusword, position m, reading seq, applied seq)}."""
        import queue
        self.seq = (self.seq + 1) & 0xFF
        for axis in range(AXES):
            rpdo = self.node.rpdo[axis + 1]
            rpdo.map[0].raw = targets_uv[axis]
            rpdo.map[1].raw = self.seq
            rpdo.map[2].raw = controlwords[axis]
            rpdo.transmit()
            self.rpdos += 1
        self.network.sync.transmit()
        got = {}
        while len(got) < AXES:
            try:
                axis, (word, pos_pm, seq, applied) = self.received.get(timeout=5)
            except queue.Empty:
                what = f"SYNC {self.seq}: TPDOs of axes {sorted(got)} only within 5 s"
                self.tally.check(False, what)
                raise TimeoutError(what) from None
            self.tpdos += 1
            got[axis] = (word, pos_pm * 1e-12, seq, applied)
        return got


def check_voltage_mode_on_pdos(network, node, tally):
    """CiA 402 and the cyclic voltage mode on the PDOs, as a CANopen master drives a drive: in
    pre-operational the command watchdog set to 2 s (0x5001) and the PDOs read with
    python-canopen's pdo API (the defaults: one TPDO and one RPDO per axis, synchronous);
    in operational each axis walked to Operation enabled by its RPDO's controlword, one
    transition per SYNC, every TPDO's statusword checked as a word and by p402; then
    `MOTION_SYNCS` SYNCs with every axis's target voltage ramped from its rest 25 V up by 10
    V over `RAMP_SYNCS`: each TPDO in Operation enabled with sensor valid, its reading
    sequence +1 per SYNC and its applied sequence the one the RPDO before that SYNC carried,
    and every axis moved (the node's position actual value) and settled; then axis 0
    quick-stopped by RPDO (Quick stop active, then Switch on disabled when its ramp is over)
    and axes 1 and 2 disabled (Disable voltage: Switch on disabled at the SYNC)."""
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x5001, 0, struct.pack("<I", WATCHDOG_US))
    cyc = Cyclic(network, node, tally)
    enter(node, tally, 0x01, "OPERATIONAL")
    rest = [REST_UV] * AXES
    for cw, word, before, state in WALK:
        got = cyc.cycle(rest, [cw] * AXES)
        for axis, (w, _, _, _) in sorted(got.items()):
            tally.check(w == word | SW_SENSOR_VALID,
                        f"axis {axis} after RPDO controlword 0x{cw:04X}: TPDO statusword 0x{w:04X}, expected 0x{word | SW_SENSOR_VALID:04X}")
            tally.check(p402_state(w) == state, f"axis {axis}: p402 names TPDO 0x{w:04X} {p402_state(w)}, expected {state}")
    print(f"  every axis walked to Operation enabled by RPDO controlwords 0x0006, 0x0007, 0x000F")
    start, last_seq, positions = None, {}, {a: [] for a in range(AXES)}
    for k in range(MOTION_SYNCS):
        target = REST_UV + STEP_UV * min(k + 1, RAMP_SYNCS) // RAMP_SYNCS
        got = cyc.cycle([target] * AXES, [CW_ENABLE_OPERATION] * AXES)
        for axis, (w, pos_m, seq, applied) in sorted(got.items()):
            tally.check(w & 0x6F == 0x27 and w & SW_SENSOR_VALID and p402_state(w) == "OPERATION ENABLED",
                        f"SYNC {k} axis {axis}: TPDO statusword 0x{w:04X} not Operation enabled with sensor valid")
            tally.check(applied == cyc.seq, f"SYNC {k} axis {axis}: applied sequence {applied}, the RPDO carried {cyc.seq}")
            if axis in last_seq:
                tally.check(seq == (last_seq[axis] + 1) & 0xFF,
                            f"SYNC {k} axis {axis}: reading sequence {seq} after {last_seq[axis]}")
            last_seq[axis] = seq
            positions[axis].append(pos_m)
    for axis in range(AXES):
        p = positions[axis]
        moved, spread = sum(p[-20:]) / 20 - p[0], max(p[-20:]) - min(p[-20:])
        tally.check(2e-6 < moved < 40e-6, f"axis {axis}: moved {moved * 1e6:.3f} um for +10 V, expected 2 to 40 um")
        tally.check(spread < 0.5e-6, f"axis {axis}: the last 20 positions spread {spread * 1e9:.1f} nm, not settled")
        print(f"  axis {axis}: +10 V over {RAMP_SYNCS} SYNCs moved it {moved * 1e6:.3f} um "
              f"(last 20 of {MOTION_SYNCS} within {spread * 1e9:.1f} nm)")
    top = REST_UV + STEP_UV
    got = cyc.cycle([top] * AXES, [CW_QUICK_STOP, CW_DISABLE_VOLTAGE, CW_DISABLE_VOLTAGE])
    w0 = got.get(0, (0,))[0]
    tally.check(p402_state(w0) in ("QUICK STOP ACTIVE", "SWITCH ON DISABLED"),
                f"axis 0 after RPDO 0x0002: TPDO 0x{w0:04X} ({p402_state(w0)})")
    for axis in (1, 2):
        w = got.get(axis, (0,))[0]
        tally.check(w == SW_SWITCH_ON_DISABLED | SW_SENSOR_VALID,
                    f"axis {axis} after RPDO 0x0000: TPDO 0x{w:04X}, expected 0x{SW_SWITCH_ON_DISABLED | SW_SENSOR_VALID:04X}")
    ramping = 0
    while p402_state(w0) == "QUICK STOP ACTIVE" and ramping < 200:
        w0 = cyc.cycle([top] * AXES, [CW_QUICK_STOP, CW_DISABLE_VOLTAGE, CW_DISABLE_VOLTAGE]).get(0, (0,))[0]
        ramping += 1
    tally.check(w0 == SW_SWITCH_ON_DISABLED | SW_SENSOR_VALID,
                f"axis 0 after its quick stop ramp: TPDO 0x{w0:04X}, expected Switch on disabled")
    print(f"  axis 0 quick-stopped by RPDO (Quick stop active for {ramping} more SYNCs, then "
          f"SWITCH ON DISABLED); axes 1 and 2 disabled by RPDO at once")
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    tally.rpdos += cyc.rpdos
    tally.tpdos += cyc.tpdos
    print(f"  PDOs: {cyc.rpdos} RPDOs sent, {cyc.tpdos} TPDOs checked")


# The remap of step 8: TPDO1 position actual value then statusword (6 bytes), RPDO1 the
# target voltage alone (4 bytes).
TPDO1_WIRE = [(0x6064, 0, 32), (0x6041, 0, 16)]
RPDO1_DEFAULT = [(0x2000, 0, 32), (0x2005, 0, 8), (0x6040, 0, 16)]
RPDO1_WIRE = [(0x2000, 0, 32)]
WIRE_SYNCS = 100


def check_remapped_pdos_on_the_wire(network, node, tally):
    """A mapping saved in pre-operational is the one the node sends and takes in operational:
    TPDO1 remapped to position then statusword and RPDO1 to the target voltage alone (both
    read back by raw SDO); in operational axis 0 walked to Operation enabled by SDO, then
    `WIRE_SYNCS` cycles of a 4-byte RPDO1 at rest + 10 V and a SYNC, each TPDO1 6 bytes long,
    decoded by python-canopen with the new map, in Operation enabled with sensor valid, and
    axis 0 moved; then axis 0 disabled by SDO and both PDOs restored to the EDS's mapping."""
    import queue
    save_tpdo1(node, TPDO1_WIRE)
    save_pdo1(node.rpdo, RPDO1_WIRE)
    words_t = mapping_words(node, tally, 0x1A00)
    words_r = mapping_words(node, tally, 0x1600)
    tally.check(words_t == [0x60640020, 0x60410010], f"0x1A00 after save: {[hex(w) for w in words_t]}")
    tally.check(words_r == [0x20000020], f"0x1600 after save: {[hex(w) for w in words_r]}")
    received = queue.Queue()
    node.tpdo[1].add_callback(lambda m: received.put((len(m.data), [v.raw for v in m.map])))
    enter(node, tally, 0x01, "OPERATIONAL")
    for cw in (CW_SHUTDOWN, CW_SWITCH_ON, CW_ENABLE_OPERATION):
        node.sdo.download(0x6040, 0, struct.pack("<H", cw))
    rpdo, positions, sent, checked = node.rpdo[1], [], 0, 0
    while not received.empty():
        received.get()
    for k in range(WIRE_SYNCS):
        rpdo.map[0].raw = REST_UV + STEP_UV
        rpdo.transmit()
        sent += 1
        network.sync.transmit()
        try:
            length, (pos_pm, word) = received.get(timeout=5)
        except queue.Empty:
            tally.check(False, f"cycle {k}: no TPDO1 within 5 s")
            break
        checked += 1
        tally.check(length == 6, f"cycle {k}: TPDO1 of {length} bytes, the new mapping has 6")
        tally.check(w_enabled(word), f"cycle {k}: TPDO1 statusword 0x{word:04X} not Operation enabled with sensor valid")
        positions.append(pos_pm * 1e-12)
    if positions:
        moved = positions[-1] - positions[0]
        tally.check(2e-6 < moved < 40e-6, f"axis 0 on the remapped PDOs: moved {moved * 1e6:.3f} um for +10 V, expected 2 to 40 um")
        print(f"  TPDO1 remapped to position + statusword (6 bytes), RPDO1 to the target voltage "
              f"(4 bytes): {sent} RPDOs, {checked} TPDOs; axis 0 moved {moved * 1e6:.3f} um for +10 V")
    node.sdo.download(0x6040, 0, struct.pack("<H", CW_DISABLE_VOLTAGE))
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    save_tpdo1(node, [(w >> 16, (w >> 8) & 0xFF, w & 0xFF) for w in TPDO1_DEFAULT])
    save_pdo1(node.rpdo, RPDO1_DEFAULT)
    tally.check(mapping_words(node, tally, 0x1600) == [0x20000020, 0x20050008, 0x60400010], "0x1600 restored")
    tally.check(mapping_words(node, tally, 0x1A00) == TPDO1_DEFAULT, "0x1A00 restored")
    tally.rpdos += sent
    tally.tpdos += checked


# Step 9: the command watchdog of the communication error, 50 ms; python-canopen waits 10
# times that for its EMCYs (the VM's emulated CPU stalls: behaviour is judged, not timing).
TRIP_WATCHDOG_US = 50_000
EMCY_COMMAND_WATCHDOG = 0xFF01
ERROR_REGISTER_COMMUNICATION = 0x11


def check_communication_error(network, node, tally):
    """A communication error as CiA 301 describes it, seen by python-canopen: in operational
    every axis enabled by RPDO, one cycle sent and then silence, so the command watchdog
    (0x5001 = 50 ms) runs out. The first axis whose watchdog runs out trips it, with every
    axis silent as long at that instant (the RPDOs went out microseconds apart, so one to
    three): python-canopen's EMCY consumer gets one EMCY 0xFF01 per such axis (the axis in
    its data byte 0) with error register 0x11 (generic, communication); every axis stops,
    those in Fault, the others quick-stopped to Switch on disabled; the heartbeat says
    PRE-OPERATIONAL (the error behaviour 0x1029:01 = 0, the default); 0x1001 reads 0x11
    and the pre-defined error field 0x1003 holds the errors, the newest at sub 1, each with
    its axis in bits 16-23. Then the fault reset of each axis by SDO controlword: EMCY
    0x0000 (python-canopen clears its active list), 0x1001 = 0; the history cleared by
    writing 0 to 0x1003:00; NMT start: operational again."""
    import time
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x5001, 0, struct.pack("<I", TRIP_WATCHDOG_US))
    behaviour = upload(node, tally, 0x1029, 1)
    tally.check(behaviour == b"\x00", f"0x1029:01 reads {behaviour.hex()}, the default is 00")
    cyc = Cyclic(network, node, tally)
    enter(node, tally, 0x01, "OPERATIONAL")
    rest = [REST_UV] * AXES
    for cw, _, _, _ in WALK:
        cyc.cycle(rest, [cw] * AXES)
    node.emcy.reset()
    cyc.cycle(rest, [CW_ENABLE_OPERATION] * AXES)
    deadline = time.time() + 10 * TRIP_WATCHDOG_US * 1e-6
    while not node.emcy.log and time.time() < deadline:
        node.emcy.wait(timeout=0.1)
    # The heartbeat of the new state comes after the trip's EMCYs: they are all in by then.
    state = node.nmt.wait_for_heartbeat(timeout=5)
    if state == "OPERATIONAL":
        state = node.nmt.wait_for_heartbeat(timeout=5)
    tally.check(state == "PRE-OPERATIONAL", f"heartbeat after the communication error: {state}")
    log = list(node.emcy.log)
    codes = [(e.code, e.register) for e in log]
    tally.check(1 <= len(log) <= AXES and codes == [(EMCY_COMMAND_WATCHDOG, ERROR_REGISTER_COMMUNICATION)] * len(log),
                f"EMCYs after the silence: {[(hex(c), hex(r)) for c, r in codes]}, expected 1 to "
                f"{AXES} x (0xff01, 0x11)")
    faulted = [e.data[0] for e in log]
    tally.check(len(set(faulted)) == len(faulted) and all(a < AXES for a in faulted),
                f"the EMCYs' axes {faulted}: each axis once")
    for axis in range(AXES):
        w = struct.unpack("<H", upload(node, tally, axis_index(0x6041, axis), 0))[0]
        want = "FAULT" if axis in faulted else "SWITCH ON DISABLED"
        tally.check(p402_state(w) == want, f"axis {axis} after the watchdog: 0x{w:04X} ({p402_state(w)}), expected {want}")
    register = upload(node, tally, 0x1001, 0)
    tally.check(register == bytes([ERROR_REGISTER_COMMUNICATION]), f"0x1001 reads {register.hex()}, the EMCYs said 11")
    held = upload(node, tally, 0x1003, 0)
    tally.check(held == bytes([len(log)]), f"0x1003:00 reads {held.hex()}, {len(log)} EMCYs came")
    for sub in range(1, len(log) + 1):
        word = struct.unpack("<I", upload(node, tally, 0x1003, sub))[0]
        want = EMCY_COMMAND_WATCHDOG | faulted[len(log) - sub] << 16
        tally.check(word == want, f"0x1003:{sub:02X} = 0x{word:08X}, expected 0x{want:08X}")
    print(f"  {len(log)} EMCY 0xFF01 (register 0x11) for axes {faulted}, heartbeat {state}; "
          f"those axes in FAULT, the others SWITCH ON DISABLED; 0x1001 = 0x{register.hex()}, "
          f"0x1003 holds {held[0]}")
    for axis in range(AXES):
        controlword(node, axis, CW_DISABLE_VOLTAGE)()
        controlword(node, axis, CW_FAULT_RESET)()
    deadline = time.time() + 5
    while node.emcy.log[-1].code != 0 and time.time() < deadline:
        node.emcy.wait(timeout=0.1)
    last = node.emcy.log[-1]
    tally.check(last.code == 0 and last.register == 0 and len(node.emcy.log) == len(log) + 1,
                f"after the fault resets: {[str(e) for e in node.emcy.log[len(log):]]}, expected "
                f"one EMCY 0x0000 with register 0")
    tally.check(node.emcy.active == [], f"python-canopen's active EMCYs after the reset: {node.emcy.active}")
    register = upload(node, tally, 0x1001, 0)
    tally.check(register == b"\x00", f"0x1001 after the resets reads {register.hex()}, expected 00")
    node.sdo.download(0x1003, 0, b"\x00")
    held = upload(node, tally, 0x1003, 0)
    tally.check(held == b"\x00", f"0x1003:00 after writing 0 reads {held.hex()}")
    print(f"  fault reset by SDO controlword on every axis: EMCY 0x0000, 0x1001 = 00; "
          f"0x1003 cleared by writing 0 to sub 0")
    enter(node, tally, 0x01, "OPERATIONAL")
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x5001, 0, struct.pack("<I", WATCHDOG_US))
    tally.rpdos += cyc.rpdos
    tally.tpdos += cyc.tpdos


EMCY_SYNC_LENGTH = 0x8240


def wait_emcys(node, count, timeout=5):
    """python-canopen's EMCY log once it holds `count` EMCYs, or after `timeout` s."""
    import time
    deadline = time.time() + timeout
    while len(node.emcy.log) < count and time.time() < deadline:
        node.emcy.wait(timeout=0.1)
    return list(node.emcy.log)


def readings_sent(node, tally):
    """Axis 0's reading sequence 0x2003 (+1 per TPDO the node sends), read by SDO: the node
    handles frames in order, so it counts every SYNC sent before the request."""
    return upload(node, tally, 0x2003, 0)[0]


def check_sync_length(network, node, tally):
    """CiA 301 §7.5.2.22: the synchronous counter overflow value 0x1019 says the SYNC's
    length, 0 bytes while it is 0 (the default), 1 (the counter) while it is 2-240. A SYNC of
    another length is not processed (no TPDO) and is answered by EMCY 0x8240 (unexpected SYNC
    data length, CiA 301 Table 21): flexstage's EMCY data is the axis byte 0xFF (the node)
    and the length; the error field 0x1003 records it, and the NMT state does not change.
    0x1019 is changed only while the communication cycle period 0x1006 is 0 (0x08000022),
    and 1 is reserved (0x06090030)."""
    expect_abort(tally, DEVICE_STATE, "0x1019 = 5 while 0x1006 = 500 us", download(node, 0x1019, 0, b"\x05"))
    expect_abort(tally, INVALID_VALUE, "0x1019 = 1 (reserved)", download(node, 0x1019, 0, b"\x01"))
    enter(node, tally, 0x01, "OPERATIONAL")
    node.emcy.reset()
    seq = readings_sent(node, tally)
    network.sync.transmit(3)
    # The SDO answer after the SYNC is the barrier: the node handles frames in order and
    # python-canopen logs its EMCY before that answer, so the log is complete after it.
    answered = (readings_sent(node, tally) - seq) & 0xFF
    log = wait_emcys(node, 1)
    got = [(hex(e.code), e.register, e.data.hex()) for e in log]
    tally.check(got == [(hex(EMCY_SYNC_LENGTH), 0, "ff01000000")],
                f"after a SYNC with counter 3 (0x1019 = 0): EMCYs {got}, expected one 0x8240, "
                f"register 0, data ff01000000 (the node, 1 byte)")
    tally.check(answered == 0, f"a SYNC with counter 3 (0x1019 = 0) was answered by {answered} TPDO")
    state = node.nmt.wait_for_heartbeat(timeout=5)
    tally.check(state == "OPERATIONAL", f"heartbeat after the SYNC of the wrong length: {state}")
    newest = struct.unpack("<I", upload(node, tally, 0x1003, 1))[0]
    tally.check(newest == 0x00FF8240, f"0x1003:01 = 0x{newest:08X}, expected 0x00FF8240")
    print(f"  0x1019 = 0: a SYNC with counter 3 got EMCY 0x8240 (data {log[0].data.hex() if log else '-'}) "
          f"and {answered} TPDO; heartbeat {state}; 0x1003:01 = 0x{newest:08X}")
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x1006, 0, struct.pack("<I", 0))
    node.sdo.download(0x1019, 0, b"\x05")
    enter(node, tally, 0x01, "OPERATIONAL")
    node.emcy.reset()
    seq = readings_sent(node, tally)
    network.sync.transmit()
    unanswered = (readings_sent(node, tally) - seq) & 0xFF
    log = wait_emcys(node, 1)
    got = [(hex(e.code), e.data.hex()) for e in log]
    tally.check(unanswered == 0, f"a SYNC without counter (0x1019 = 5) was answered by {unanswered} TPDO")
    tally.check(got == [(hex(EMCY_SYNC_LENGTH), "ff00000000")],
                f"after a SYNC without counter (0x1019 = 5): EMCYs {got}, expected one 0x8240 of 0 bytes")
    seq = readings_sent(node, tally)
    network.sync.transmit(1)
    answered = (readings_sent(node, tally) - seq) & 0xFF
    tally.check(answered == 1 and len(node.emcy.log) == 1,
                f"0x1019 = 5: a SYNC with counter 1 answered by {answered} TPDO (expected 1), "
                f"{len(node.emcy.log)} EMCYs in all (expected 1)")
    print(f"  0x1019 = 5 (0x1006 = 0): a SYNC without counter got EMCY 0x8240, one with counter 1 "
          f"{answered} TPDO")
    enter(node, tally, 0x80, "PRE-OPERATIONAL")
    node.sdo.download(0x1019, 0, b"\x00")
    node.sdo.download(0x1006, 0, struct.pack("<I", 500))
    node.sdo.download(0x1003, 0, b"\x00")


def w_enabled(word):
    """A statusword of Operation enabled (CiA 402 Table 30: xxxx xxxx x01x 0111) with
    flexstage's sensor-valid bit 8."""
    return word & 0x6F == 0x27 and word & SW_SENSOR_VALID != 0


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iface", required=True)
    p.add_argument("--node", type=int, required=True)
    p.add_argument("--eds", required=True)
    args = p.parse_args()
    tally = Tally()
    network, node = connect(args.iface, args.node, args.eds, tally)
    try:
        print("python-canopen: identity")
        check_identity(node, tally)
        print("python-canopen: every readable entry of the EDS")
        check_every_readable(node, tally)
        print("python-canopen: TPDO1 mapping in pre-operational")
        check_tpdo_remap(node, tally)
        print("python-canopen: refusals")
        check_refusals(node, tally)
        check_operational_refusal(node, tally)
        print("python-canopen: CiA 402 drive states by SDO")
        check_drive_states(node, tally)
        print("python-canopen: the cyclic voltage mode on the PDOs")
        check_voltage_mode_on_pdos(network, node, tally)
        print("python-canopen: a remapped TPDO1 and RPDO1 on the wire")
        check_remapped_pdos_on_the_wire(network, node, tally)
        print("python-canopen: a communication error (the command watchdog)")
        check_communication_error(network, node, tally)
        print("python-canopen: the SYNC length (0x1019)")
        check_sync_length(network, node, tally)
    finally:
        network.disconnect()
    print(f"python-canopen: {tally.transfers} SDO transfers, {tally.read} objects read, "
          f"{tally.checked} checked, {tally.failed} failed; {tally.frames} SDO frames from the node; "
          f"{tally.rpdos} RPDOs sent, {tally.tpdos} TPDOs checked")
    return 1 if tally.failed else 0


if __name__ == "__main__":
    sys.exit(main())
