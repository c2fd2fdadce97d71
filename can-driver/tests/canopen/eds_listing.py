"""List every entry of an EDS as python-canopen reads it, one line per index:sub.

    python3 eds_listing.py FILE.eds NODE_ID

Each line is tab-separated: address (0xIIII:SS), name, data type (0xTTTT), access type,
PDO mappable (0/1), default (with $NODEID resolved for NODE_ID; repr of a float), low limit
and high limit ("-" when absent). The Rust test `eds_agreement` compares these lines with the
object dictionary the EDS was generated from, so python-canopen's EDS parser is the second,
independent reader of the file.
"""
import sys

import canopen
from canopen.objectdictionary import ODArray, ODRecord, ODVariable


def entries(obj):
    if isinstance(obj, ODVariable):
        yield obj
    elif isinstance(obj, (ODRecord, ODArray)):
        for sub in sorted(obj.subindices):
            yield obj.subindices[sub]


def text(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def main():
    path, node_id = sys.argv[1], int(sys.argv[2])
    od = canopen.import_od(path, node_id)
    for index in sorted(od.indices):
        for var in entries(od.indices[index]):
            print("\t".join([
                f"0x{var.index:04X}:{var.subindex:02X}",
                var.name,
                f"0x{var.data_type:04X}",
                var.access_type,
                str(int(bool(var.pdo_mappable))),
                text(var.default),
                text(var.min),
                text(var.max),
            ]))
    info = od.device_information
    print("\t".join(["device", info.product_name or "-", str(info.product_number),
                     str(info.revision_number), str(info.nr_of_RXPDO), str(info.nr_of_TXPDO)]))


if __name__ == "__main__":
    main()
