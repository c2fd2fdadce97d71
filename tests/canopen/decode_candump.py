"""Decode every frame of a `candump -L` log with tools we did not write, and fail on any
frame they cannot account for.

    python3 tests/canopen/decode_candump.py CANDUMP.log [--dbc FILE] [--eds FILE]
        [--node N] [--controller-node N] [--frames]

Each frame's CAN id is looked up, in this order, as

| id                                   | service (CiA 301 v4.2)           | decoded by                  |
|--------------------------------------|----------------------------------|-----------------------------|
| 0x000                                | NMT node control (§7.2.8.3.1)    | `canopen.nmt.NMT_COMMANDS`  |
| COB-ID SYNC of the EDS (0x1005)      | SYNC (§7.2.5)                    | length rule                 |
| COB-ID EMCY of the EDS (0x1014)      | EMCY (§7.2.7, Table 21)          | `canopen.emcy.EmcyError`    |
| SDO COB-IDs of the EDS (0x1200:01/02)| SDO (§7.2.4, Table 22)           | `canopen.sdo.constants`, `SdoAbortedError` |
| 0x700 + node, 0x700 + controller     | heartbeat (§7.2.8.3.2)           | `canopen.nmt.NMT_STATES`    |
| RPDO / TPDO COB-IDs of the EDS       | PDO (§7.2.2)                     | the DBC, else the EDS mapping |
| a message of the DBC                 | (flexstage)                      | cantools                    |

and, whatever the service, a frame the DBC describes is also decoded by cantools, strictly:
its length is the message's length, CAN FD exactly when the DBC says so, every signal within
its DBC range (a signal with a value table only takes a listed value), and bits no signal
covers are 0 (the DBC's rule). The DBC describes node 1: a message whose id ends in node id 1
(or 65: node 1's frames on the ids of node 1 + 64) is moved to `--node`; one that ends in
another node id (0: broadcast; 127: the controller) stays. Nothing of the cyclic layouts is written here: they come from the DBC and the EDS.

SDO frames are followed as transfers on the node's one SDO channel: each response answers
the request before it (same index and subindex for initiate and abort), segment toggles
alternate from 0 and the response echoes the request's, the segment sizes add up to the
indicated size, reserved bits and bytes are 0, an object that answers without abort exists
in the EDS with that access and size, and no transfer is left open at the end of the log.

Any id none of the above accounts for is an UNKNOWN ID. The script prints one row per id
(service, DBC message, frame count), the totals, the SDO transfers, EMCYs, NMT commands and
heartbeat states, and `unknown ids: N` and `failures: N`; it exits 1 on any failure, each
printed with its line number and frame, and 2 on bad arguments or unreadable files.
"""
import argparse
import re
import sys
from collections import Counter, OrderedDict
from pathlib import Path

import cantools
import canopen
from canopen.emcy import EmcyError
from canopen.nmt import NMT_COMMANDS, NMT_STATES
from canopen.objectdictionary import ODArray, ODRecord, ODVariable
from canopen.sdo import constants as sdo
from canopen.sdo.exceptions import SdoAbortedError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_DBC = REPO / "can-driver" / "flexstage.dbc"
DEFAULT_EDS = REPO / "can-driver" / "flexstage.eds"

# candump -L: "(seconds) iface ID#DATA", "ID##F" + FD data, "ID#R" remote frames.
LINE = re.compile(
    r"^\((?P<ts>\d+\.\d+)\)\s+(?P<iface>\S+)\s+(?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})"
    r"#(?P<rest>.*)$"
)
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)

# CiA 301 Table 43: the COB-ID parameters of PDOs (communication 0x1400/0x1800, mapping +0x200).
PDO_RANGES = (("RPDO", 0x1400), ("TPDO", 0x1800))
# Bit 31 of a PDO's COB-ID: PDO not valid (CiA 301 Table 69); bits 0-10 the 11-bit id.
COB_ID_INVALID = 1 << 31
COB_ID_MASK = 0x7FF


class Frame:
    """One candump line: the line number, the id, the data and the frame's kind."""

    def __init__(self, number, text, can_id, data, fd, remote, extended):
        self.number = number
        self.text = text
        self.can_id = can_id
        self.data = data
        self.fd = fd
        self.remote = remote
        self.extended = extended


class Bad(Exception):
    """A frame that does not decode; the message says which rule it breaks."""


def parse_line(number, text):
    """The frame of one `candump -L` line (raises Bad for a line that is not one)."""
    m = LINE.match(text)
    if not m:
        raise Bad("not a candump -L line")
    ident, rest = m.group("id"), m.group("rest")
    can_id = int(ident, 16)
    extended = len(ident) == 8
    fd = rest.startswith("#")
    remote = rest.startswith("R")
    if remote:
        data = b""
    else:
        hexdata = rest[2:] if fd else rest
        if fd and not re.fullmatch(r"[0-9A-Fa-f]", rest[1:2]):
            raise Bad("CAN FD frame without its flags nibble")
        if len(hexdata) % 2 or not re.fullmatch(r"[0-9A-Fa-f]*", hexdata):
            raise Bad("data is not whole hex bytes")
        data = bytes.fromhex(hexdata)
        if len(data) > (64 if fd else 8) or (fd and len(data) not in FD_LENGTHS):
            raise Bad(f"{len(data)} data bytes is no {'CAN FD' if fd else 'CAN'} length")
    return Frame(number, text, can_id, data, fd, remote, extended)


def od_entry(od, index, sub):
    """The EDS variable at index:sub, or None."""
    if index not in od:
        return None
    obj = od[index]
    if isinstance(obj, ODVariable):
        return obj if sub == 0 else None
    if isinstance(obj, (ODRecord, ODArray)) and sub in obj:
        return obj[sub]
    return None


def default_int(od, index, sub, fallback):
    """The integer default of an EDS entry ($NODEID resolved), or `fallback`."""
    var = od_entry(od, index, sub)
    if var is None or not isinstance(var.default, int):
        return fallback
    return var.default


class Route:
    """What accounts for one CAN id: the CiA 301 service, the DBC message, the EDS PDO."""

    def __init__(self, service, message=None, pdo=None):
        self.service = service
        self.message = message
        self.pdo = pdo


def eds_pdos(od):
    """{COB-ID: (name, [(index, sub, bits)])} of every valid PDO of the EDS."""
    pdos = {}
    for kind, base in PDO_RANGES:
        for k in range(512):
            cob = default_int(od, base + k, 1, None)
            if cob is None or cob & COB_ID_INVALID:
                continue
            count = default_int(od, base + 0x200 + k, 0, 0)
            mapped = []
            for s in range(1, count + 1):
                m = default_int(od, base + 0x200 + k, s, 0)
                mapped.append((m >> 16, (m >> 8) & 0xFF, m & 0xFF))
            pdos[cob & COB_ID_MASK] = (f"{kind}{k + 1}", mapped)
    return pdos


def dbc_ids(db, node):
    """{id on the bus: DBC message}: node-1 messages moved to `node`, the others kept.

    Node 1's messages are those whose id ends in 1, and in 65: the fifth and sixth PDOs and
    the packed frames use the ids of node + 64 (a stage node's id is 1-63).
    """
    ids = {}
    for msg in db.messages:
        fid = msg.frame_id
        ids[fid - 1 + node if fid & 0x7F in (1, 65) else fid] = msg
    return ids


def build_routes(db, od, node, controller):
    """{id: Route} and the notes on where the DBC and the EDS disagree."""
    notes = []
    services = OrderedDict()
    services[0x000] = "NMT"
    services[default_int(od, 0x1005, 0, 0x80) & COB_ID_MASK] = "SYNC"
    services[default_int(od, 0x1014, 0, 0x80 + node) & COB_ID_MASK] = "EMCY"
    services[default_int(od, 0x1200, 1, 0x600 + node) & COB_ID_MASK] = "SDO request"
    services[default_int(od, 0x1200, 2, 0x580 + node) & COB_ID_MASK] = "SDO response"
    services[0x700 + node] = f"heartbeat {node}"
    services[0x700 + controller] = f"heartbeat {controller}"
    pdos = eds_pdos(od)
    messages = dbc_ids(db, node)
    routes = {}
    for cob, service in services.items():
        routes[cob] = Route(service, messages.get(cob))
    for cob, (name, mapped) in pdos.items():
        if cob in routes:
            notes.append(f"0x{cob:03X}: EDS {name} has the id of {routes[cob].service}")
            continue
        msg = messages.get(cob)
        bits = sum(b for _, _, b in mapped)
        if msg is not None and msg.length * 8 != bits:
            notes.append(
                f"0x{cob:03X}: DBC {msg.name} has {msg.length} bytes, EDS {name} maps "
                f"{bits // 8} bytes; decoded by the DBC"
            )
        routes[cob] = Route(name, msg, (name, mapped))
    for cob, msg in messages.items():
        if cob not in routes:
            routes[cob] = Route("(DBC)", msg)
    return routes, notes


def check_dbc(msg, frame):
    """cantools' decoding of `frame` as `msg`, strict; returns the decoded signals."""
    if len(frame.data) != msg.length:
        raise Bad(f"{msg.name}: {len(frame.data)} bytes, the DBC says {msg.length}")
    if frame.fd != bool(msg.is_fd):
        raise Bad(f"{msg.name}: {'CAN FD' if frame.fd else 'classic CAN'} frame, the DBC "
                  f"says {'CAN FD' if msg.is_fd else 'classic CAN'}")
    try:
        raw = msg.decode(frame.data, decode_choices=False, scaling=False)
    except Exception as e:  # cantools raises several types for frames it cannot decode
        raise Bad(f"{msg.name}: cantools cannot decode it: {e}") from e
    for name, value in raw.items():
        sig = msg.get_signal_by_name(name)
        if sig.choices is not None and value not in sig.choices:
            raise Bad(f"{msg.name}.{name} = {value}: not in the DBC's value table")
        physical = value * sig.scale + sig.offset
        lsb = abs(sig.scale) / 2
        if sig.minimum is not None and physical < sig.minimum - lsb:
            raise Bad(f"{msg.name}.{name} = {physical} below the DBC minimum {sig.minimum}")
        if sig.maximum is not None and physical > sig.maximum + lsb:
            raise Bad(f"{msg.name}.{name} = {physical} above the DBC maximum {sig.maximum}")
    again = msg.encode(raw, scaling=False, strict=False)
    if bytes(again) != frame.data:
        raise Bad(f"{msg.name}: bits no signal covers are not 0 (signals re-encode as "
                  f"{bytes(again).hex().upper()})")
    return msg.decode(frame.data, decode_choices=True, scaling=True)


def check_classic(frame, service, lengths):
    """A CiA 301 frame the DBC does not describe: classic CAN, one of `lengths`."""
    if frame.fd:
        raise Bad(f"{service}: CAN FD frame; CiA 301 services are classic CAN")
    if len(frame.data) not in lengths:
        raise Bad(f"{service}: {len(frame.data)} bytes, CiA 301 allows {lengths}")


NMT_NAMES = {code: name for name, code in NMT_COMMANDS.items()}


def decode_nmt(frame, route, report):
    """NMT node control, CiA 301 §7.2.8.3.1: byte 0 the command, byte 1 the node (0: all)."""
    if route.message is None:
        check_classic(frame, "NMT", (2,))
    command, target = frame.data[0], frame.data[1]
    if command not in NMT_NAMES:
        raise Bad(f"NMT command {command} is none of python-canopen's NMT_COMMANDS")
    if target > 127:
        raise Bad(f"NMT node {target} beyond 127")
    report.nmt.append(f"{NMT_NAMES[command]} to {'all nodes' if target == 0 else target}")
    return NMT_NAMES[command]


def decode_sync(frame, route, report):
    """SYNC, CiA 301 §7.2.5.3.1: no data, or one byte of counter 1..240."""
    check_classic(frame, "SYNC", (0, 1))
    if frame.data and not 1 <= frame.data[0] <= 240:
        raise Bad(f"SYNC counter {frame.data[0]} outside 1..240")
    return f"{len(frame.data)} bytes"


def decode_emcy(frame, route, report):
    """EMCY, CiA 301 §7.2.7.3.1: code (u16 LE), error register (1001h), 5 bytes of data."""
    if route.message is None:
        check_classic(frame, "EMCY", (8,))
    if len(frame.data) != 8:
        raise Bad(f"EMCY: {len(frame.data)} bytes, CiA 301 says 8")
    code = int.from_bytes(frame.data[0:2], "little")
    register = frame.data[2]
    err = EmcyError(code, register, frame.data[3:], 0.0)
    if not err.get_desc():
        raise Bad(f"EMCY code 0x{code:04X} is in no class of CiA 301 Table 21")
    # CiA 301 §7.5.2.2 (1001h): bit 0, generic error, is set while any error is present.
    if code != 0 and not register & 1:
        raise Bad(f"EMCY 0x{code:04X} with error register 0x{register:02X}: bit 0 (generic) clear")
    report.emcy.append(f"{err} (register 0x{register:02X}, data "
                       f"{frame.data[3:].hex().upper()}) at line {frame.number}")
    return str(err)


def decode_heartbeat(frame, route, report, dbc_fields):
    """Heartbeat, CiA 301 §7.2.8.3.2.1: byte 0 the NMT state (bit 7 reserved, 0)."""
    if route.message is None:
        check_classic(frame, "heartbeat", (1,))
    if not frame.data:
        raise Bad("heartbeat without its state byte")
    state = frame.data[0]
    if state & 0x80:
        raise Bad(f"heartbeat state 0x{state:02X}: bit 7 is reserved")
    name = NMT_STATES.get(state)
    if name is None:
        # A state CiA 301 does not have: only one the DBC's value table names (flexstage's).
        choice = dbc_fields.get("State") if dbc_fields else None
        if choice is None or isinstance(choice, (int, float)):
            raise Bad(f"heartbeat state {state} is none of NMT_STATES nor the DBC's")
        name = f"{choice} (DBC)"
    states = report.heartbeats.setdefault(route.service, [])
    if not states or states[-1] != name:
        states.append(name)
    return name


def decode_eds_pdo(frame, route, od):
    """A PDO the DBC does not describe, by its EDS mapping (CiA 301 §7.4.7.1)."""
    name, mapped = route.pdo
    bits = sum(b for _, _, b in mapped)
    if frame.fd or len(frame.data) * 8 != bits:
        raise Bad(f"{name}: {len(frame.data)} bytes, its EDS mapping has {bits} bits")
    values, offset = [], 0
    for index, sub, width in mapped:
        if width % 8:
            raise Bad(f"{name}: 0x{index:04X}:{sub:02X} maps {width} bits, not whole bytes")
        var = od_entry(od, index, sub)
        chunk = frame.data[offset // 8:(offset + width) // 8]
        offset += width
        if var is None:
            raise Bad(f"{name} maps 0x{index:04X}:{sub:02X}, which the EDS does not have")
        values.append(f"{var.name}={var.decode_raw(chunk)}")
    return ", ".join(values)


class Transfer:
    """One SDO transfer in progress on the channel."""

    def __init__(self, kind, index, sub, frame):
        self.kind = kind  # "download" or "upload"
        self.index = index
        self.sub = sub
        self.line = frame.number
        self.expedited = False
        self.size = None
        self.data = bytearray()
        self.toggle = 0
        self.awaiting = "initiate"  # the response the channel waits for, or None
        self.last = False

    def where(self):
        return f"0x{self.index:04X}:{self.sub:02X}"


def expedited_data(command, data):
    """Bytes 4-7 of an expedited initiate frame: the data, the size indicated or not."""
    if command & sdo.SIZE_SPECIFIED:
        return bytes(data[4:8 - ((command >> 2) & 3)])
    return bytes(data[4:8])


def require_zero(data, start, what):
    if any(data[start:]):
        raise Bad(f"{what}: reserved bytes {start}..7 are not 0")


def segment_payload(data, what):
    """Bytes 1..7-n of a segment; the unused ones must be 0 (the DBC's SegmentByte rule)."""
    unused = (data[0] >> 1) & 7
    payload = bytes(data[1:8 - unused])
    require_zero(data, 8 - unused, what)
    return payload


class SdoChannel:
    """The node's SDO channel: requests and responses followed as transfers."""

    def __init__(self, od, report):
        self.od = od
        self.report = report
        self.transfer = None

    def _object(self, data):
        _, index, sub = sdo.SDO_STRUCT.unpack_from(data)
        return index, sub

    def request(self, frame):
        data = frame.data
        command = data[0]
        ccs = command & 0xE0
        t = self.transfer
        if ccs == sdo.REQUEST_ABORTED:
            return self._abort(frame, "client")
        if ccs in (sdo.REQUEST_DOWNLOAD, sdo.REQUEST_UPLOAD):
            if t is not None:
                raise Bad(f"initiate request while the {t.kind} of {t.where()} from line "
                          f"{t.line} is in progress")
            index, sub = self._object(data)
            kind = "download" if ccs == sdo.REQUEST_DOWNLOAD else "upload"
            t = Transfer(kind, index, sub, frame)
            if kind == "download":
                if command & 0x10:
                    raise Bad("initiate download: bit 4 is reserved")
                if (command & 0x0C) and command & 0x03 != 0x03:
                    raise Bad("initiate download: n set without e and s")
                t.expedited = bool(command & sdo.EXPEDITED)
                if t.expedited:
                    t.data = bytearray(expedited_data(command, data))
                    require_zero(data, 4 + len(t.data), "expedited download")
                elif command & sdo.SIZE_SPECIFIED:
                    t.size = int.from_bytes(data[4:8], "little")
                else:
                    require_zero(data, 4, "initiate download without size")
            else:
                if command & 0x1F:
                    raise Bad("initiate upload request: bits 0-4 are reserved")
                require_zero(data, 4, "initiate upload request")
            self.transfer = t
            return f"initiate {kind} {t.where()}"
        if ccs in (sdo.REQUEST_SEGMENT_DOWNLOAD, sdo.REQUEST_SEGMENT_UPLOAD):
            kind = "download" if ccs == sdo.REQUEST_SEGMENT_DOWNLOAD else "upload"
            if t is None or t.kind != kind or t.expedited or t.awaiting is not None:
                raise Bad(f"{kind} segment request outside a segmented {kind}")
            toggle = (command >> 4) & 1
            if toggle != t.toggle:
                raise Bad(f"{kind} segment of {t.where()}: toggle {toggle}, expected "
                          f"{t.toggle} (CiA 301: alternates from 0)")
            if kind == "download":
                t.data += segment_payload(data, "download segment")
                t.last = bool(command & sdo.NO_MORE_DATA)
            else:
                if command & 0x0F:
                    raise Bad("upload segment request: bits 0-3 are reserved")
                require_zero(data, 1, "upload segment request")
            t.awaiting = "segment"
            return f"{kind} segment t={toggle} of {t.where()}"
        raise Bad(f"client command specifier {ccs >> 5} (block or invalid) not decoded")

    def response(self, frame):
        data = frame.data
        command = data[0]
        scs = command & 0xE0
        t = self.transfer
        if t is None or t.awaiting is None:
            raise Bad("SDO response with no request outstanding")
        if scs == sdo.RESPONSE_ABORTED:
            return self._abort(frame, "server")
        if t.awaiting == "initiate":
            index, sub = self._object(data)
            if (index, sub) != (t.index, t.sub):
                raise Bad(f"response names 0x{index:04X}:{sub:02X}, the request {t.where()}")
            if t.kind == "download":
                if scs != sdo.RESPONSE_DOWNLOAD or command & 0x1F:
                    raise Bad(f"answer to the download of {t.where()} is not 0x60")
                require_zero(data, 4, "initiate download response")
                t.awaiting = None
                return self._done(frame) if t.expedited else f"download {t.where()} taken"
            if scs != sdo.RESPONSE_UPLOAD:
                raise Bad(f"answer to the upload of {t.where()} has scs {scs >> 5}, not 2")
            if command & 0x10:
                raise Bad("initiate upload response: bit 4 is reserved")
            if (command & 0x0C) and command & 0x03 != 0x03:
                raise Bad("initiate upload response: n set without e and s")
            t.awaiting = None
            t.expedited = bool(command & sdo.EXPEDITED)
            if t.expedited:
                t.data = bytearray(expedited_data(command, data))
                require_zero(data, 4 + len(t.data), "expedited upload response")
                return self._done(frame)
            if command & sdo.SIZE_SPECIFIED:
                t.size = int.from_bytes(data[4:8], "little")
            else:
                require_zero(data, 4, "initiate upload response without size")
            return f"upload {t.where()}: segments follow"
        toggle = (command >> 4) & 1
        if toggle != t.toggle:
            raise Bad(f"segment response of {t.where()}: toggle {toggle}, the request's "
                      f"{t.toggle}")
        if t.kind == "download":
            if scs != sdo.RESPONSE_SEGMENT_DOWNLOAD or command & 0x0F:
                raise Bad(f"answer to a download segment of {t.where()} is not 0x20/0x30")
            require_zero(data, 1, "download segment response")
        else:
            if scs != sdo.RESPONSE_SEGMENT_UPLOAD:
                raise Bad(f"answer to an upload segment of {t.where()} has scs {scs >> 5}")
            t.data += segment_payload(data, "upload segment")
            t.last = bool(command & sdo.NO_MORE_DATA)
        t.awaiting = None
        t.toggle ^= 1
        if t.last:
            return self._done(frame)
        return f"{t.kind} segment t={toggle} of {t.where()}"

    def _abort(self, frame, side):
        data = frame.data
        if data[0] != sdo.REQUEST_ABORTED:
            raise Bad(f"abort command byte 0x{data[0]:02X}, CiA 301 says 0x80")
        index, sub = self._object(data)
        code = int.from_bytes(data[4:8], "little")
        err = SdoAbortedError(code)
        if code not in SdoAbortedError.CODES:
            raise Bad(f"abort code 0x{code:08X} is not in CiA 301 Table 22")
        t = self.transfer
        if t is None:
            raise Bad(f"{side} abort of 0x{index:04X}:{sub:02X} with no transfer in progress")
        if (index, sub) != (t.index, t.sub):
            raise Bad(f"abort names 0x{index:04X}:{sub:02X}, the transfer {t.where()}")
        self.transfer = None
        self.report.sdo[f"{t.kind} aborted by the {side}"] += 1
        self.report.aborts.append(f"{err} on {t.where()} ({t.kind}, by the {side}) at line "
                                  f"{frame.number}")
        return f"abort {t.where()}: {err}"

    def _done(self, frame):
        t = self.transfer
        self.transfer = None
        data = bytes(t.data)
        if t.size is not None and len(data) != t.size:
            raise Bad(f"{t.kind} of {t.where()}: segments carry {len(data)} bytes, the size "
                      f"indicated is {t.size}")
        var = od_entry(self.od, t.index, t.sub)
        if var is None:
            raise Bad(f"{t.kind} of {t.where()} succeeded; the EDS has no such object")
        if t.kind == "download" and var.access_type in ("ro", "const"):
            raise Bad(f"download of {t.where()} ({var.access_type}) succeeded")
        if t.kind == "upload" and var.access_type == "wo":
            raise Bad(f"upload of {t.where()} (wo) succeeded")
        if var.fixed_size:
            size = len(var) // 8
            exact = not t.expedited or t.size is not None or len(data) < 4
            if len(data) < size or (exact and len(data) != size):
                raise Bad(f"{t.kind} of {t.where()} carried {len(data)} bytes, the EDS type "
                          f"0x{var.data_type:04X} has {size}")
            data = data[:size]
        value = var.decode_raw(data)
        way = "expedited" if t.expedited else "segmented"
        self.report.sdo[f"{t.kind} {way}"] += 1
        self.report.values.append(f"{t.kind} {t.where()} {var.name} = {value!r}")
        return f"{t.kind} {t.where()} {var.name} = {value!r}"

    def finish(self):
        t = self.transfer
        if t is not None:
            raise Bad(f"the {t.kind} of {t.where()} from line {t.line} never ended")


class Report:
    """What the decoding found, for the summary."""

    def __init__(self):
        self.counts = Counter()
        self.sdo = Counter()
        self.aborts = []
        self.values = []
        self.emcy = []
        self.nmt = []
        self.heartbeats = OrderedDict()
        self.notes = []
        self.unknown = Counter()
        self.failures = []


def decode_frame(frame, routes, od, channel, report):
    """Decodes one frame; returns its description, raises Bad."""
    if frame.extended or frame.remote:
        kind = "extended-id" if frame.extended else "remote"
        raise Bad(f"{kind} frame: flexstage uses 11-bit data frames only")
    route = routes.get(frame.can_id)
    if route is None:
        report.unknown[frame.can_id] += 1
        raise Bad(f"UNKNOWN ID 0x{frame.can_id:03X}: neither the DBC nor a CiA 301 service")
    fields = check_dbc(route.message, frame) if route.message is not None else None
    service = route.service
    if service == "NMT":
        text = decode_nmt(frame, route, report)
    elif service == "SYNC":
        text = decode_sync(frame, route, report)
    elif service == "EMCY":
        text = decode_emcy(frame, route, report)
    elif service.startswith("SDO"):
        if route.message is None:
            check_classic(frame, service, (8,))
        if len(frame.data) != 8:
            raise Bad(f"{service}: {len(frame.data)} bytes, CiA 301 says 8")
        try:
            text = channel.request(frame) if service == "SDO request" else channel.response(frame)
        except Bad:
            channel.transfer = None  # a broken transfer is over: one failure, not two
            raise
    elif service.startswith("heartbeat"):
        text = decode_heartbeat(frame, route, report, fields)
    elif route.message is None and route.pdo is not None:
        text = decode_eds_pdo(frame, route, od)
    else:
        text = ", ".join(f"{k}={v}" for k, v in fields.items())
    report.counts[frame.can_id] += 1
    return text


def print_summary(path, routes, report, total):
    print(f"candump: {path}")
    print(f"{'id':<6} {'service':<14} {'DBC message':<22} {'frames':>7}")
    for can_id in sorted(report.counts):
        r = routes[can_id]
        name = r.message.name if r.message is not None else "-"
        print(f"0x{can_id:03X}  {r.service:<14} {name:<22} {report.counts[can_id]:>7}")
    print(f"{'total decoded':<44} {sum(report.counts.values()):>7}")
    print(f"{'total frames':<44} {total:>7}")
    done = sum(v for k, v in report.sdo.items() if "aborted" not in k)
    aborted = sum(v for k, v in report.sdo.items() if "aborted" in k)
    print(f"SDO transfers: {done} completed, {aborted} aborted")
    for k in sorted(report.sdo):
        print(f"  {k}: {report.sdo[k]}")
    for a in report.aborts:
        print(f"  SDO abort: {a}")
    print(f"EMCY: {len(report.emcy)}")
    for e in report.emcy:
        print(f"  EMCY {e}")
    print(f"NMT: {len(report.nmt)}" + ("".join(f"\n  NMT {n}" for n in report.nmt)))
    for service, states in report.heartbeats.items():
        print(f"{service} states: {' -> '.join(states)}")
    for n in report.notes:
        print(f"note: {n}")
    unknown = ", ".join(f"0x{i:03X} ({n})" for i, n in sorted(report.unknown.items()))
    print(f"unknown ids: {len(report.unknown)}" + (f" ({unknown})" if unknown else ""))
    print(f"failures: {len(report.failures)}")


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("candump", type=Path)
    ap.add_argument("--dbc", type=Path, default=DEFAULT_DBC)
    ap.add_argument("--eds", type=Path, default=DEFAULT_EDS)
    ap.add_argument("--node", type=int, default=1, help="the stage node's id (default 1)")
    ap.add_argument("--controller-node", type=int, default=127,
                    help="the controller's node id, whose heartbeat is on the bus (127)")
    ap.add_argument("--frames", action="store_true", help="print every frame's decoding")
    args = ap.parse_args(argv)
    for n in (args.node, args.controller_node):
        if not 1 <= n <= 127:
            ap.error(f"node id {n} outside 1..127")
    try:
        db = cantools.database.load_file(str(args.dbc), strict=True)
        od = canopen.import_od(str(args.eds), args.node)
        lines = args.candump.read_text().splitlines()
    except (OSError, ValueError) as e:
        print(f"decode_candump: {e}", file=sys.stderr)
        return 2
    routes, notes = build_routes(db, od, args.node, args.controller_node)
    report = Report()
    report.notes.extend(notes)
    channel = SdoChannel(od, report)
    total = 0
    for number, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        total += 1
        try:
            frame = parse_line(number, text)
            what = decode_frame(frame, routes, od, channel, report)
            if args.frames:
                print(f"{number}: {text}  {routes[frame.can_id].service}: {what}")
        except Bad as e:
            report.failures.append(f"line {number}: {text}: {e}")
    try:
        channel.finish()
    except Bad as e:
        report.failures.append(f"end of log: {e}")
    print_summary(args.candump, routes, report, total)
    for f in report.failures[:50]:
        print(f"FAIL {f}")
    if len(report.failures) > 50:
        print(f"FAIL ... and {len(report.failures) - 50} more")
    return 1 if report.failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
