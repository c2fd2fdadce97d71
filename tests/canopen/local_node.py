"""A python-canopen LocalNode of the EDS: a CiA 301 SDO server none of us wrote, for
`flexstage sdo` (our SDO client) to read and write.

    python3 local_node.py --iface vcan0 --node 5 --eds can-driver/flexstage.eds

Serves on IFACE until SIGTERM or SIGINT. Prints "local_node: ready" once it listens, a line
"local_node: 0xIIII:SS <- HEX" for every value written into it (the bytes as received, after
python-canopen's own checks), and at the end "local_node: N transfers served": the SDO
initiate requests (upload or download, CiA 301 §7.2.4.3) it received, each one transfer of
the client, whether it completed or was aborted.
"""
import argparse
import signal
import sys
import threading

import canopen


class Served:
    """Counts the initiate requests of the SDO server's channel (0x600 + node)."""

    def __init__(self):
        self.transfers = 0

    def on_request(self, can_id, data, timestamp):
        """Command specifier 1 (initiate download) or 2 (initiate upload) starts a transfer."""
        if data and data[0] >> 5 in (1, 2):
            self.transfers += 1


def on_write(index, subindex, od, data):
    """Shows every value written into the node, as bytes."""
    print(f"local_node: 0x{index:04X}:{subindex:02X} <- {bytes(data).hex().upper()}", flush=True)


def serve(iface, node_id, eds):
    """Serves the LocalNode on IFACE until SIGTERM or SIGINT; returns the transfers served."""
    network = canopen.Network()
    network.connect(interface="socketcan", channel=iface)
    node = canopen.LocalNode(node_id, eds)
    node.add_write_callback(on_write)
    served = Served()
    network.add_node(node)
    network.subscribe(0x600 + node_id, served.on_request)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    print(f"local_node: ready, node {node_id} on {iface}", flush=True)
    try:
        while not stop.wait(0.2):
            pass
    finally:
        network.disconnect()
    return served.transfers


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iface", required=True)
    p.add_argument("--node", type=int, required=True)
    p.add_argument("--eds", required=True)
    args = p.parse_args()
    n = serve(args.iface, args.node, args.eds)
    print(f"local_node: {n} transfers served", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
