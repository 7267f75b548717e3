#!/usr/bin/env python3
"""Measure what the real ArduCopter SITL does about MAVLink 2 signing and
foreign system ids, for tandem-sitl (sitl/FIRMWARE.md, "Signing").

Starts `bin/arducopter` (instance -I8, SERIAL0 and SERIAL1 as udpclient to
two ports of ours, a fresh eeprom in its own folder) and, with a REQUEST_MESSAGE
command whose COMMAND_ACK says whether the vehicle listened:
  1. unkeyed: an unsigned command on SERIAL1;
  2. SETUP_SIGNING (unsigned: the vehicle is not keyed yet) with the key
     SHA-256(passphrase) and the time now, then on SERIAL1: unsigned, signed
     with the key, that frame again (a replay), signed with another key; on
     SERIAL0 (USB): unsigned;
     whether the vehicle's answers are signed;
  3. an all-zero SETUP_SIGNING (signed), then unsigned again;
  4. DO_SET_MODE BRAKE from system id 99 with MAV_OPTIONS = 0 and = 1 (4.7's
     SYSID_ENFORCE), and GUIDED from 255.

    python3 sitl/tools/measure_signing.py --ardupilot ../shared/ardupilot

Prints one line per check. Needs pymavlink.
"""

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
SYSID = 2
BRAKE, GUIDED = 17, 4


def signed(m):
    return bool(m._header.incompat_flags & mav.MAVLINK_IFLAG_SIGNED)


def request(c):
    """A REQUEST_MESSAGE (AUTOPILOT_VERSION) frame as sent (signed if keyed)."""
    msg = c.mav.command_long_encode(SYSID, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    return msg.pack(c.mav)


def ack(c, frame=None, wait_s=3.0):
    """Sends `frame` (default: a new request); the ack, and whether it was signed."""
    c.write(frame if frame is not None else request(c))
    deadline = time.time() + wait_s
    while time.time() < deadline:
        m = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == mav.MAV_CMD_REQUEST_MESSAGE:
            return f"ACK {m.result} ({'signed' if signed(m) else 'unsigned'})"
    return "no ACK"


def mode_now(c):
    """The mode of the next HEARTBEAT sent after now (older ones are dropped)."""
    while c.recv_match(blocking=False) is not None:
        pass
    deadline = time.time() + 3
    while time.time() < deadline:
        h = c.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
        if h is not None and h.get_srcComponent() == 1:
            return h.custom_mode
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ardupilot", required=True, help="folder with bin/arducopter and params/copter.parm")
    ap.add_argument("--port", type=int, default=14780, help="SERIAL0 goes to PORT, SERIAL1 to PORT+1")
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="measure-signing-")
    sitl = subprocess.Popen(
        [os.path.join(args.ardupilot, "bin", "arducopter"), "-w", "-I8", "--model", "+",
         "--speedup", "1", "--sysid", str(SYSID),
         "--defaults", os.path.join(args.ardupilot, "params", "copter.parm"),
         "--home", "-20.2764,-40.2914,0,53",
         "--serial0", f"udpclient:127.0.0.1:{args.port}",
         "--serial1", f"udpclient:127.0.0.1:{args.port + 1}"],
        cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    try:
        usb = mavutil.mavlink_connection(f"udpin:127.0.0.1:{args.port}", source_system=255, source_component=190)
        telem = mavutil.mavlink_connection(f"udpin:127.0.0.1:{args.port + 1}", source_system=255, source_component=190)
        for name, c in (("SERIAL0", usb), ("SERIAL1", telem)):
            if c.wait_heartbeat(timeout=60) is None:
                print(f"{name}: no HEARTBEAT", file=sys.stderr)
                return 1
        print("unkeyed, SERIAL1 unsigned:", ack(telem))
        key = hashlib.sha256(b"tandem field key").digest()
        now = int((time.time() - 1420070400) * 1e5)
        telem.mav.setup_signing_send(SYSID, 1, list(key), now)
        time.sleep(1.0)
        print("keyed, SERIAL1 unsigned:", ack(telem))
        print("keyed, SERIAL0 unsigned:", ack(usb))
        telem.setup_signing(key, sign_outgoing=True, link_id=1)
        frame = request(telem)
        print("keyed, SERIAL1 signed with the key:", ack(telem, frame))
        print("keyed, SERIAL1 the same signed frame again:", ack(telem, frame))
        telem.setup_signing(hashlib.sha256(b"another key").digest(), sign_outgoing=True, link_id=2)
        print("keyed, SERIAL1 signed with another key:", ack(telem))
        telem.setup_signing(key, sign_outgoing=True, link_id=3)
        telem.mav.setup_signing_send(SYSID, 1, [0] * 32, 0)
        time.sleep(0.5)
        telem.disable_signing()
        print("after an all-zero SETUP_SIGNING, SERIAL1 unsigned:", ack(telem))

        intruder = mav.MAVLink(usb, srcSystem=99, srcComponent=190)
        for options in (0, 1):
            usb.mav.param_set_send(SYSID, 1, b"MAV_OPTIONS", options, mav.MAV_PARAM_TYPE_INT32)
            usb.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
            usb.mav.command_long_send(SYSID, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 0, 0, 0, 0, 0, 0)
            time.sleep(1.0)
            intruder.command_long_send(SYSID, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, BRAKE, 0, 0, 0, 0, 0)
            time.sleep(1.5)
            print(f"MAV_OPTIONS={options}: system 99 asked BRAKE, mode now {mode_now(usb)}")
        usb.mav.command_long_send(SYSID, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, GUIDED, 0, 0, 0, 0, 0)
        time.sleep(1.0)
        print(f"MAV_OPTIONS=1: system 255 asked GUIDED, mode now {mode_now(usb)}")
        return 0
    finally:
        sitl.kill()
        sitl.wait()


if __name__ == "__main__":
    sys.exit(main())
