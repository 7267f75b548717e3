#!/usr/bin/env python3
"""Reads a tandem .tlog with pymavlink and prints message counts as JSON.

Usage: read_tlog.py RUN/telemetry.tlog
Prints {"total": n, "by_type": {...}, "by_system": {"255": n, ...}, "bad_data": n}.
Exit 3 when pymavlink is missing (pip install pymavlink).
"""
import json
import sys

try:
    from pymavlink import mavutil
except ImportError:
    print("pymavlink is not installed: pip install pymavlink", file=sys.stderr)
    sys.exit(3)


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    log = mavutil.mavlink_connection(sys.argv[1], dialect="ardupilotmega")
    by_type, by_system = {}, {}
    total = bad = 0
    while True:
        msg = log.recv_match(blocking=False)
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "BAD_DATA":
            bad += 1
            continue
        total += 1
        by_type[kind] = by_type.get(kind, 0) + 1
        src = str(msg.get_srcSystem())
        by_system[src] = by_system.get(src, 0) + 1
    print(json.dumps({"total": total, "by_type": by_type, "by_system": by_system, "bad_data": bad}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
