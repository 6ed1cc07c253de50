"""Sends a Rokoko Studio JSON recording (a list of packets) to a UDP port at a fixed rate, as
Rokoko Studio's live stream would: for `dexforge teleop --live PORT` without gloves, and for
its latency benchmark (BENCHMARKS.md). Standard library only.

    python3 scripts/teleop_sender.py examples/data/glove.json --port 14043 --hz 100 --seconds 10
"""

import argparse
import json
import socket
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording", help="Rokoko Studio JSON recording (a list of packets)")
    ap.add_argument("--port", type=int, default=14043)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--hz", type=float, default=100.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    with open(a.recording) as f:
        packets = [json.dumps(p).encode() for p in json.load(f)]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start, k = time.monotonic(), 0
    while k / a.hz < a.seconds:
        due = start + k / a.hz
        time.sleep(max(0.0, due - time.monotonic()))
        sock.sendto(packets[k % len(packets)], (a.host, a.port))
        k += 1
    print(f"sent {k} packets in {time.monotonic() - start:.2f} s")


if __name__ == "__main__":
    main()
