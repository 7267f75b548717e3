#!/usr/bin/env python3
"""A ground station for the firmware tests, in pymavlink (what users script with).

It listens where tandem's --gcs sends (``--listen PORT``), speaks as system 254, heart-beats
at 1 Hz, and may also have links of its own straight to the vehicles (``--direct PORT``,
repeatable: a SITL's SERIAL1 sends there), as an operator's second radio would. It records
what it sees and, on a schedule in tandem's navigation time (tandem's NAMED_VALUE_FLOAT
``phase`` and its time_boot_ms), sends commands to tandem (system 255, component 190):

    --at 20:pause --at 30:continue --at 20:recall

Every 2 s it asks the UAV (system 2) for HOME_POSITION through tandem's router and pairs each
answer with the UGV's latest GLOBAL_POSITION_INT.

Lines on stdout tell the test where things are: ``PHASE n T_S`` when tandem's phase changes,
``MODE sysid custom_mode T_MS`` for each vehicle mode change seen on a direct link. A line
``killed`` on stdin marks the moment the test killed tandem (each vehicle's time then is kept).
It ends after ``--quiet-s`` wall seconds without a frame from tandem (or, with direct links,
``--after-kill-s`` after the kill), then writes its JSON to ``--out``.
"""
import argparse
import json
import math
import os
import select
import sys
import time
from collections import Counter

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

TANDEM = (255, 190)
UGV, UAV = 1, 2


def flat_distance_m(lat1, lon1, lat2, lon2):
    """Metres between two points close together (degrees)."""
    k = 111_319.49
    dy = (lat2 - lat1) * k
    dx = (lon2 - lon1) * k * math.cos(math.radians((lat1 + lat2) / 2))
    return math.hypot(dx, dy)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--listen", type=int, required=True)
    ap.add_argument("--direct", type=int, action="append", default=[])
    ap.add_argument("--at", action="append", default=[], help="NAV_S:pause|continue|recall|land")
    ap.add_argument("--quiet-s", type=float, default=8.0)
    ap.add_argument("--after-kill-s", type=float, default=20.0)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    def link(port):
        return mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=254, source_component=190
        )

    router = link(args.listen)
    direct = [link(p) for p in args.direct]
    schedule = sorted(
        (float(a.split(":")[0]), a.split(":")[1]) for a in args.at
    )
    counts = Counter()  # "sysid:TYPE" -> n, on the router link
    stamps = {}  # sysid -> [first, last] time_boot_ms of GLOBAL_POSITION_INT
    texts, acks, named = [], [], Counter()
    phase, phase_t_s, nav_start_s, tandem_t_s = None, None, None, None
    sent = []
    home = []  # (home-to-UGV distance m, UAV relative altitude m)
    ugv_global, uav_rel_alt = None, 0.0
    modes = {}  # sysid -> custom_mode on the direct links
    mode_log = []
    direct_time_ms = {}  # sysid -> latest time_boot_ms on a direct link
    killed_at = None  # sysid -> time_boot_ms when tandem was killed
    wall0 = time.time()
    last_hb = last_home_ask = 0.0
    last_from_tandem = time.time()
    asked_direct_streams = set()

    def command(conn, target, cmd, *params):
        p = list(params) + [0] * (7 - len(params))
        conn.mav.command_long_send(target[0], target[1], cmd, 0, *p)

    while True:
        now = time.time()
        if now - last_hb >= 1.0:
            last_hb = now
            for c in [router] + direct:
                c.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4)
        if ugv_global is not None and now - last_home_ask >= 2.0:
            last_home_ask = now
            command(router, (UAV, 1), mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 242)
        while schedule and nav_start_s is not None and tandem_t_s is not None and tandem_t_s - nav_start_s >= schedule[0][0]:
            _, what = schedule.pop(0)
            if what == "pause":
                command(router, TANDEM, mavutil.mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0)
            elif what == "continue":
                command(router, TANDEM, mavutil.mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1)
            elif what == "recall":
                command(router, TANDEM, mavutil.mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
            elif what == "land":
                command(router, TANDEM, mavutil.mavlink.MAV_CMD_NAV_LAND)
            sent.append({"what": what, "tandem_t_s": tandem_t_s})
        # The test says when it killed tandem.
        if select.select([sys.stdin], [], [], 0)[0]:
            line = sys.stdin.readline()
            if line.strip() == "killed" and killed_at is None:
                killed_at = dict(direct_time_ms)
                killed_wall = time.time()
        if killed_at is not None and time.time() - killed_wall > args.after_kill_s:
            break
        if killed_at is None and time.time() - last_from_tandem > args.quiet_s:
            break
        for c in direct:
            m = c.recv_match(blocking=False)
            while m is not None:
                s = m.get_srcSystem()
                if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    if s not in asked_direct_streams:
                        asked_direct_streams.add(s)
                        command(c, (s, 1), mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 100000)
                    if modes.get(s) != m.custom_mode:
                        modes[s] = m.custom_mode
                        t_ms = direct_time_ms.get(s)
                        mode_log.append({"sysid": s, "custom_mode": m.custom_mode, "time_boot_ms": t_ms})
                        print(f"MODE {s} {m.custom_mode} {t_ms}", flush=True)
                elif m.get_type() == "GLOBAL_POSITION_INT":
                    direct_time_ms[s] = m.time_boot_ms
                m = c.recv_match(blocking=False)
        m = router.recv_match(blocking=True, timeout=0.05)
        if m is None:
            continue
        t = m.get_type()
        s = m.get_srcSystem()
        if t == "BAD_DATA":
            continue
        counts[f"{s}:{t}"] += 1
        if s == TANDEM[0]:
            last_from_tandem = time.time()
        if t in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
            st = stamps.setdefault(s, [m.time_boot_ms, m.time_boot_ms])
            st[0], st[1] = min(st[0], m.time_boot_ms), max(st[1], m.time_boot_ms)
        if t == "GLOBAL_POSITION_INT":
            if s == UGV:
                ugv_global = (m.lat / 1e7, m.lon / 1e7)
            elif s == UAV:
                uav_rel_alt = m.relative_alt / 1000.0
        if t == "HOME_POSITION" and s == UAV and ugv_global is not None:
            d = flat_distance_m(m.latitude / 1e7, m.longitude / 1e7, *ugv_global)
            home.append({"distance_m": d, "uav_alt_m": uav_rel_alt})
        elif s == TANDEM[0] and t == "STATUSTEXT":
            texts.append({"severity": m.severity, "text": m.text})
        elif s == TANDEM[0] and t == "COMMAND_ACK":
            acks.append({"command": m.command, "result": m.result})
        elif t == "NAMED_VALUE_FLOAT" and s == TANDEM[0]:
            name = m.name if isinstance(m.name, str) else m.name.decode()
            named[name] += 1
            tandem_t_s = m.time_boot_ms / 1000.0
            if name == "phase" and m.value != phase:
                phase, phase_t_s = m.value, tandem_t_s
                if int(phase) == 2 and nav_start_s is None:
                    nav_start_s = tandem_t_s
                print(f"PHASE {int(phase)} {tandem_t_s:.2f}", flush=True)
    rates = {}
    for sysid, (first, last) in stamps.items():
        span_s = (last - first) / 1000.0
        rates[str(sysid)] = {
            "span_s": span_s,
            "global_position_hz": counts[f"{sysid}:GLOBAL_POSITION_INT"] / span_s if span_s > 0 else 0.0,
            "local_position_hz": counts[f"{sysid}:LOCAL_POSITION_NED"] / span_s if span_s > 0 else 0.0,
            "heartbeats": counts[f"{sysid}:HEARTBEAT"],
        }
    out = {
        "wall_s": time.time() - wall0,
        "counts": counts,
        "rates": rates,
        "tandem_heartbeats": counts[f"{TANDEM[0]}:HEARTBEAT"],
        "statustexts": texts,
        "acks": acks,
        "named": named,
        "sent": sent,
        "home": home,
        "modes": mode_log,
        "killed_at_ms": killed_at,
    }
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
