#!/usr/bin/env python3
"""Interoperability check of tandem-sitl against pymavlink (the reference
MAVLink implementation used by MAVProxy and ArduPilot's own autotest).

Usage: pymavlink_check.py --ugv udpout:127.0.0.1:PORT --uav udpout:127.0.0.1:PORT
       [--speedup N] [--ugv-sysid 1] [--uav-sysid 1]
       [--signing-key-file FILE [--expect-refused]] [--expect-refused]

For each vehicle: send our heartbeat (so the SITL learns our address), see
its heartbeat, request streams with MAV_CMD_SET_MESSAGE_INTERVAL, set
GUIDED, wait for the EKF origin (GPS_GLOBAL_ORIGIN), arm, (copter) take off
and wait for landed_state IN_AIR, stream a velocity setpoint and see the
local position move by more than 0.5 m. Exits 0 on success, 1 with a
message naming the failed step otherwise. Every wait is bounded.

--signing-key-file: sign everything with the key in FILE (64 hex digits,
or a passphrase whose SHA-256 is the key, as MAVProxy's `signing setup`
derives it; the key is derived here, independently of tandem) and accept
only frames signed with it; the check then also fails unless every frame
heard was signed with that key.

--expect-refused: the vehicles are keyed and we are not: send GUIDED and
ARM, and pass only if nothing is acknowledged, the vehicles stay as they
were, and every frame heard from them is signed.
"""

import argparse
import hashlib
import math
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

COPTER_GUIDED = 4
ROVER_GUIDED = 15
# Velocity + yaw rate: position, acceleration and yaw ignored.
MASK_COPTER_VEL_YAWRATE = 1479
# Same without vz, as ArduRover wants in MAV_FRAME_BODY_NED.
MASK_ROVER_VEL_YAWRATE = 1511


class CheckFailed(Exception):
    pass


def signing_key(path):
    """The 32-byte key a key file holds (64 hex digits, or a passphrase)."""
    with open(path, encoding="utf-8") as f:
        text = f.read().rstrip("\r\n")
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


class Vehicle:
    def __init__(self, name, url, sysid, speedup, key=None, link_id=0):
        self.name = name
        self.sysid = sysid
        self.speedup = speedup
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        if key is not None:
            # No unsigned frame is accepted: allow_unsigned_callback=None.
            self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
        self.heard = 0
        self.heard_signed = 0
        self.landed_state = None
        self.origin = None
        self.local = None

    def sim_s(self, seconds):
        """Wall seconds for `seconds` of sim time, with margin for a slow machine."""
        return max(2.0, 3.0 * seconds / self.speedup)

    def heartbeat(self):
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, types, timeout_s, cond=None):
        deadline = time.time() + timeout_s
        last_hb = 0.0
        while time.time() < deadline:
            if time.time() - last_hb > 0.2:
                self.heartbeat()
                last_hb = time.time()
            m = self.conn.recv_match(type=types, blocking=True, timeout=0.05)
            if m is None:
                continue
            self.heard += 1
            if m._header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED:
                self.heard_signed += 1
            self.note(m)
            if cond is None or cond(m):
                return m
        return None

    def note(self, m):
        t = m.get_type()
        if t == "EXTENDED_SYS_STATE":
            self.landed_state = m.landed_state
        elif t == "GPS_GLOBAL_ORIGIN":
            self.origin = (m.latitude, m.longitude, m.altitude)
        elif t == "LOCAL_POSITION_NED":
            self.local = (m.x, m.y, m.z)

    def expect(self, what, types, timeout_s, cond=None):
        m = self.recv(types, timeout_s, cond)
        if m is None:
            raise CheckFailed(f"{self.name}: no {what} within {timeout_s:.1f} s")
        return m

    def command(self, command, params, timeout_s=3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(self.sysid, 1, command, 0, *p)
        ack = self.expect(
            f"COMMAND_ACK for command {command}",
            ["COMMAND_ACK", "EXTENDED_SYS_STATE", "GPS_GLOBAL_ORIGIN", "LOCAL_POSITION_NED"],
            timeout_s,
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
        )
        return ack.result

    def accepted(self, what, command, params):
        result = self.command(command, params)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise CheckFailed(f"{self.name}: {what} refused (MAV_RESULT {result})")

    def start(self, guided_mode, streams):
        self.heartbeat()
        # The rover's companion computer heartbeats on the same system id
        # (as on a real vehicle): the autopilot is component 1.
        hb = self.expect("HEARTBEAT", ["HEARTBEAT"], 5.0, lambda m: m.get_srcComponent() == 1)
        if hb.autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            raise CheckFailed(f"{self.name}: heartbeat autopilot {hb.autopilot}, expected ArduPilot")
        for msg_id in streams:
            self.accepted(f"SET_MESSAGE_INTERVAL {msg_id}", mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, 100000])
        self.accepted("GUIDED", mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, guided_mode])
        hb = self.expect("HEARTBEAT in GUIDED", ["HEARTBEAT"], 5.0, lambda m: m.get_srcComponent() == 1 and m.custom_mode == guided_mode)
        # The EKF origin: announced once, and on request.
        deadline = time.time() + self.sim_s(60.0)
        while self.origin is None and time.time() < deadline:
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, [mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN])
            self.recv(["GPS_GLOBAL_ORIGIN"], 0.3)
        if self.origin is None:
            raise CheckFailed(f"{self.name}: no GPS_GLOBAL_ORIGIN (EKF origin never set)")
        self.accepted("arming", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1])
        self.expect("armed HEARTBEAT", ["HEARTBEAT"], 5.0,
                    lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def position(self):
        self.local = None
        self.expect("LOCAL_POSITION_NED", ["LOCAL_POSITION_NED"], 5.0)
        return self.local

    def drive(self, frame, mask, vx, vy, sim_seconds):
        start = self.position()
        deadline = time.time() + self.sim_s(sim_seconds) * 2.0
        moved = 0.0
        while time.time() < deadline:
            self.conn.mav.set_position_target_local_ned_send(
                0, self.sysid, 1, frame, mask, 0, 0, 0, vx, vy, 0, 0, 0, 0, 0, 0)
            self.recv(["LOCAL_POSITION_NED"], 0.1 / self.speedup + 0.01)
            if self.local is not None:
                moved = math.dist(start[:2], self.local[:2])
                if moved > 0.5:
                    return moved
        raise CheckFailed(f"{self.name}: moved only {moved:.2f} m under a velocity setpoint")


def check_copter(v):
    v.start(COPTER_GUIDED, [mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                            mavlink.MAVLINK_MSG_ID_ATTITUDE])
    v.accepted("NAV_TAKEOFF", mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 1.5])
    v.expect("landed_state IN_AIR", ["EXTENDED_SYS_STATE"], v.sim_s(30.0),
             lambda m: m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR)
    moved = v.drive(mavlink.MAV_FRAME_LOCAL_NED, MASK_COPTER_VEL_YAWRATE, 1.0, 0.0, 10.0)
    print(f"uav: took off and moved {moved:.2f} m")


def check_signed(v):
    """Every frame heard was signed with our key; none refused."""
    s = v.conn.mav.signing
    print(f"{v.name}: signed frames verified {s.goodsig_count}, bad {s.badsig_count}, "
          f"refused unsigned {s.reject_count}")
    if s.goodsig_count == 0 or s.badsig_count or s.reject_count:
        raise CheckFailed(f"{v.name}: not every frame was signed with the key "
                          f"({s.goodsig_count} good, {s.badsig_count} bad, {s.reject_count} unsigned)")


def check_refused(v, guided_mode):
    """Keyless: the vehicle's signed telemetry comes, our commands do nothing."""
    hb = v.expect("HEARTBEAT", ["HEARTBEAT"], 5.0, lambda m: m.get_srcComponent() == 1)
    for command, params in [(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, guided_mode]),
                            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1])]:
        p = list(params) + [0.0] * (7 - len(params))
        v.conn.mav.command_long_send(v.sysid, 1, command, 0, *p)
        ack = v.recv(["COMMAND_ACK"], v.sim_s(2.0))
        if ack is not None:
            raise CheckFailed(f"{v.name}: command {command} was answered ({ack}) without the key")
    later = v.expect("HEARTBEAT", ["HEARTBEAT"], 5.0, lambda m: m.get_srcComponent() == 1)
    if later.custom_mode != hb.custom_mode or later.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
        raise CheckFailed(f"{v.name}: the vehicle obeyed (mode {hb.custom_mode} -> {later.custom_mode})")
    if v.heard_signed < v.heard:
        raise CheckFailed(f"{v.name}: {v.heard - v.heard_signed} of {v.heard} messages read were not signed")
    print(f"{v.name}: refused as expected; {v.heard} messages read, all signed")


def check_rover(v):
    v.start(ROVER_GUIDED, [mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED])
    moved = v.drive(mavlink.MAV_FRAME_BODY_NED, MASK_ROVER_VEL_YAWRATE, 0.5, 0.0, 10.0)
    print(f"ugv: drove {moved:.2f} m")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ugv", required=True, help="pymavlink URL of the rover, e.g. udpout:127.0.0.1:14551")
    ap.add_argument("--uav", required=True, help="pymavlink URL of the copter")
    ap.add_argument("--ugv-sysid", type=int, default=1)
    ap.add_argument("--uav-sysid", type=int, default=1)
    ap.add_argument("--speedup", type=float, default=1.0, help="the SITL's speed-up (scales the waits)")
    ap.add_argument("--signing-key-file", help="sign with the key in this file and accept only frames signed with it")
    ap.add_argument("--expect-refused", action="store_true",
                    help="the vehicles are keyed and we are not: pass if our commands do nothing")
    args = ap.parse_args()
    key = signing_key(args.signing_key_file) if args.signing_key_file else None
    try:
        ugv = Vehicle("ugv", args.ugv, args.ugv_sysid, args.speedup, key, link_id=1)
        uav = Vehicle("uav", args.uav, args.uav_sysid, args.speedup, key, link_id=2)
        if args.expect_refused:
            check_refused(ugv, ROVER_GUIDED)
            check_refused(uav, COPTER_GUIDED)
            print("pymavlink interop: refused without the key, as expected")
            return 0
        check_rover(ugv)
        check_copter(uav)
        if key is not None:
            check_signed(ugv)
            check_signed(uav)
    except CheckFailed as e:
        print(f"FAILED: {e}", file=sys.stderr)
        return 1
    print("pymavlink interop: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
