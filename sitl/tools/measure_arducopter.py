#!/usr/bin/env python3
"""Measure how the real ArduCopter SITL answers GUIDED targets, for tandem-sitl.

What it does, in one flight of the real firmware (all times are simulated
time, from the vehicle's time_boot_ms, so the speed-up does not matter):
  1. arm in GUIDED and MAV_CMD_NAV_TAKEOFF to --alt-m: climb rate, how and
     when EXTENDED_SYS_STATE goes ON_GROUND -> TAKEOFF -> IN_AIR;
  2. velocity steps from hover (SET_POSITION_TARGET_LOCAL_NED, LOCAL_NED,
     mask 1479 = velocity + yaw rate 0, streamed at 10 Hz): vx 0.5, 1, 2 m/s
     and back to 0, vy 1 m/s, vz 0.5 m/s down and up; one vx 1 m/s step with
     mask 0x0DC7 (velocity only: the copter turns to face its travel);
     63 % rise time, peak acceleration, overshoot, 5 % settling time, final;
  3. yaw-rate steps of 1 and 2 rad/s (mask 1479): 63 % time, peak yaw
     acceleration, where the rate settles; a heading target 90 deg away
     (mask 0x09C7): 63 % / 95 % times, fastest rate, overshoot;
  4. tracking a reference that moves along the thesis figure eight
     (x = 0.8 sin(2 pi s/100), y = 1.2 sin(pi s/100) in ENU, 0.5 m/s along the
     path) with targets streamed at 10 Hz in LOCAL_NED, for --track-s:
     velocity only (1479), position + velocity (0x0DC0, 0x05C0 with yaw rate
     0, 0x09C0 with a fixed yaw) and position + velocity + acceleration
     (0x0C00, 0x0400 with yaw rate 0, 0x0800 with a fixed yaw); horizontal
     error against the reference at the same instant: rms and max over the
     whole run and after its first 5 s;
  5. GUID_TIMEOUT: what each kind of target does when the stream stops
     (velocity; position + velocity moving at 1 m/s with yaw rate 0.5 rad/s;
     a single position target);
  6. a descent onto the ground with a streamed velocity setpoint (vz +0.5):
     time from touchdown to ON_GROUND, whether and when it disarms by itself;
  7. a second take-off (--alt2-m) and LAND mode: descent rate, touchdown to
     ON_GROUND and to disarm.

How to run it (from the repository root; the SITL gets its own working
folder, UDP port and instance number so that it does not meet anybody
else's):

    python3 sitl/tools/measure_arducopter.py --ardupilot ../shared/ardupilot \
        --port 14700 --speedup 5 --json /tmp/arducopter.json

With --ardupilot the script starts `bin/arducopter` itself (instance -I7,
`--serial0 udpclient:127.0.0.1:PORT`, the autotest `copter.parm`) and kills it
with SIGKILL by its PID at the end. Without it, it connects to a copter that
already sends to udp PORT. It prints one line per measurement ("step vx
0.5: rise63 0.636 s, peak accel 0.763 m/s^2, overshoot ..."); --json also
writes every figure and, with --traces, the raw samples.

It first reads back the firmware parameters that set these behaviours
(WPNAV_*, PSC_*, ATC_*, LAND_*, ...) and prints them. Step figures remove the
hover offset of the reported velocity first (see step_metrics).

Needs only pymavlink. Takes about 5 minutes of wall time at --speedup 5
(`--only steps` about 1 minute; take-off is always flown).
"""

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

from pymavlink import mavutil

MODE_GUIDED = 4
MODE_LAND = 9
GUIDED_STREAM_PERIOD_S = 0.1  # tandem's control period (10 Hz)
SAMPLE_PERIOD_US = 20_000  # LOCAL_POSITION_NED / ATTITUDE at 50 Hz
PATH_SPEED_MPS = 0.5
LANDED = {1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING", 0: "UNDEFINED"}

# type_mask bits (MAVLink POSITION_TARGET_TYPEMASK)
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
MASK_VEL_YAWRATE = POS_IGNORE | ACC_IGNORE | YAW_IGNORE  # 1479
MASK_VEL_ONLY = MASK_VEL_YAWRATE | YAW_RATE_IGNORE  # 0x0DC7
MASK_POS_ONLY = VEL_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE


class Copter:
    """One MAVLink link to the copter, with the latest state and traces."""

    def __init__(self, port, speedup):
        self.m = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=255, source_component=190
        )
        self.speedup = speedup
        self.t_s = 0.0  # latest time_boot_ms seen, s
        self.t_wall = time.monotonic()
        self.pos = None  # NED, m (relative to the EKF origin)
        self.vel = None
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.landed = 0
        self.armed = False
        self.mode = None
        self.prearm_ok = False
        self.pos_trace = []  # (t, x, y, z, vx, vy, vz)
        self.att_trace = []  # (t, yaw, yawspeed)
        self.target_trace = []  # (t, vx, vy, vz) from POSITION_TARGET_LOCAL_NED
        self.events = []  # (t, what)
        self.acks = []
        self.texts = []
        self.sysid = None
        self.params = {}

    def pump(self, timeout_s=0.05):
        msg = self.m.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            self.handle(msg)
            msg = self.m.recv_match(blocking=False)

    def handle(self, msg):
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if self.sysid is None and kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.sysid = msg.get_srcSystem()
        if msg.get_srcSystem() != self.sysid:
            return
        if hasattr(msg, "time_boot_ms"):
            t = msg.time_boot_ms * 1e-3
            if t >= self.t_s:
                self.t_s = t
                self.t_wall = time.monotonic()
        if kind == "LOCAL_POSITION_NED":
            self.pos = (msg.x, msg.y, msg.z)
            self.vel = (msg.vx, msg.vy, msg.vz)
            self.pos_trace.append((msg.time_boot_ms * 1e-3,) + self.pos + self.vel)
        elif kind == "ATTITUDE":
            self.yaw = msg.yaw
            self.yaw_rate = msg.yawspeed
            self.att_trace.append((msg.time_boot_ms * 1e-3, msg.yaw, msg.yawspeed))
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.target_trace.append((msg.time_boot_ms * 1e-3, msg.vx, msg.vy, msg.vz))
        elif kind == "EXTENDED_SYS_STATE":
            if msg.landed_state != self.landed:
                self.events.append((self.t_s, "landed " + LANDED.get(msg.landed_state, "?")))
            self.landed = msg.landed_state
        elif kind == "HEARTBEAT":
            armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed != self.armed:
                self.events.append((self.t_s, "armed" if armed else "disarmed"))
            self.armed = armed
            if msg.custom_mode != self.mode:
                self.events.append((self.t_s, f"mode {msg.custom_mode}"))
            self.mode = msg.custom_mode
        elif kind == "SYS_STATUS":
            bit = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
            self.prearm_ok = bool(msg.onboard_control_sensors_health & bit)
        elif kind == "PARAM_VALUE":
            self.params[msg.param_id] = msg.param_value
        elif kind == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
        elif kind == "STATUSTEXT":
            self.texts.append((self.t_s, msg.text))
            self.events.append((self.t_s, "text " + msg.text))

    def wait(self, cond, timeout_sim_s, what, stream=None):
        """Pumps (and streams `stream`) until cond() or the sim timeout."""
        start = self.t_s
        deadline_wall = time.monotonic() + 600
        while not cond():
            if self.t_s - start > timeout_sim_s or time.monotonic() > deadline_wall:
                raise TimeoutError(f"timed out waiting for {what}")
            if stream is not None:
                stream.tick()
            self.pump()

    def sleep(self, duration_s, stream=None):
        end = self.t_s + duration_s
        self.wait(lambda: self.t_s >= end, duration_s + 60, "time", stream)

    def command(self, cmd, params, timeout_s=5.0):
        self.acks.clear()
        self.m.mav.command_long_send(self.sysid, 1, cmd, 0, *params)
        start = self.t_s
        wall = time.monotonic()
        while True:
            self.pump()
            for c, r in self.acks:
                if c == cmd:
                    return r
            if self.t_s - start > timeout_s and time.monotonic() - wall > 2:
                return None

    def interval(self, msg_id, period_us):
        return self.command(
            mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, period_us, 0, 0, 0, 0, 0]
        )

    def set_mode(self, mode):
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, [1, mode, 0, 0, 0, 0, 0])

    def target(self, mask, pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0):
        self.m.mav.set_position_target_local_ned_send(
            int(self.t_s * 1000) & 0xFFFFFFFF,
            self.sysid,
            1,
            mavutil.mavlink.MAV_FRAME_LOCAL_NED,
            mask,
            *pos,
            *vel,
            *acc,
            yaw,
            yaw_rate,
        )


class Stream:
    """Sends fn(t - t0) every GUIDED_STREAM_PERIOD_S of sim time (first at once)."""

    def __init__(self, copter, fn):
        self.c = copter
        self.fn = fn
        self.t0 = copter.t_s
        self.next = copter.t_s
        self.sent = []  # sim times of the sends

    def tick(self):
        if self.c.t_s + 1e-9 >= self.next:
            t_rel = self.c.t_s - self.t0
            kwargs = self.fn(t_rel)
            self.c.target(**kwargs)
            self.sent.append(self.c.t_s)
            self.next += GUIDED_STREAM_PERIOD_S
            if self.next < self.c.t_s:
                self.next = self.c.t_s + GUIDED_STREAM_PERIOD_S


# The firmware parameters that set the behaviour measured here (read back from
# the running firmware, so the figures say which defaults produced them).
PARAMS = [
    "WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "WPNAV_ACCEL", "WPNAV_ACCEL_Z",
    "WPNAV_ACCEL_C", "PSC_JERK_XY", "PSC_JERK_Z", "PSC_POSXY_P", "PSC_VELXY_P", "PSC_VELXY_I",
    "PSC_VELXY_D", "PSC_POSZ_P", "PSC_VELZ_P", "PSC_ACCZ_P", "PSC_ACCZ_I", "ATC_ACCEL_Y_MAX",
    "ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_INPUT_TC", "ATC_SLEW_YAW", "ATC_RATE_Y_MAX",
    "ATC_ANG_YAW_P", "ATC_RAT_YAW_P", "ATC_RAT_YAW_I", "ATC_RAT_YAW_FLTT", "ATC_RATE_FF_ENAB",
    "ANGLE_MAX", "LAND_SPEED", "LAND_SPEED_HIGH", "LAND_ALT_LOW", "DISARM_DELAY",
    "GUID_TIMEOUT", "GUID_OPTIONS", "WP_YAW_BEHAVIOR", "PILOT_TKOFF_ALT", "TKOFF_SLEW_TIME",
    "TKOFF_RPM_MIN", "MOT_SPOOL_TIME", "MOT_SPOOL_TIM_DN", "FENCE_ENABLE", "PILOT_SPEED_UP",
    "PILOT_SPEED_DN", "PILOT_ACCEL_Z", "SYSID_ENFORCE",
]


def read_params(c, names):
    for name in names:
        c.m.mav.param_request_read_send(c.sysid, 1, name.encode(), -1)
        c.pump(0.02)
    c.sleep(2.0)
    return {n: c.params.get(n) for n in names}


def hold_velocity():
    return lambda _t: dict(mask=MASK_VEL_YAWRATE)


def slope(ts, vs, i, half=2):
    """Least-squares slope of vs around index i over 2*half+1 samples (100 ms)."""
    lo, hi = max(0, i - half), min(len(ts), i + half + 1)
    t = ts[lo:hi]
    v = vs[lo:hi]
    n = len(t)
    if n < 3:
        return 0.0
    tm = sum(t) / n
    vm = sum(v) / n
    den = sum((a - tm) ** 2 for a in t)
    return sum((a - tm) * (b - vm) for a, b in zip(t, v)) / den if den > 0 else 0.0


def step_metrics(ts, vs, t0, v_from, v_to, window_s):
    """63 % rise, peak |accel|, overshoot %, 5 % settling, final of one step.

    The firmware's reported velocity carries a small offset in hover (about
    -0.02 m/s in vx here, while the position does not drift): the mean over
    the 0.5 s before the step is taken as v_from and removed, so the figures
    describe the response, not the estimator's offset (`offset` reports it).
    """
    pre = [v for t, v in zip(ts, vs) if t0 - 0.5 <= t <= t0]
    offset = (sum(pre) / len(pre) - v_from) if pre else 0.0
    idx = [i for i, t in enumerate(ts) if t0 - 0.2 <= t <= t0 + window_s]
    ts = [ts[i] for i in idx]
    vs = [vs[i] - offset for i in idx]
    dv = v_to - v_from
    frac = [(v - v_from) / dv for v in vs]
    rise = None
    for k in range(1, len(ts)):
        if ts[k] >= t0 and frac[k] >= 0.63:
            f0, f1 = frac[k - 1], frac[k]
            tk = ts[k - 1] + (ts[k] - ts[k - 1]) * ((0.63 - f0) / (f1 - f0) if f1 != f0 else 0)
            rise = max(tk, t0) - t0
            break
    acc = [abs(slope(ts, vs, k)) for k in range(len(ts)) if ts[k] >= t0]
    settle = None
    for k in range(len(ts) - 1, -1, -1):
        if abs(frac[k] - 1.0) > 0.05:
            settle = ts[k] - t0 if k + 1 < len(ts) else None
            break
    tail = [v for t, v in zip(ts, vs) if t >= t0 + window_s - 2.0]
    return {
        "rise63_s": rise,
        "peak_accel_mps2": max(acc) if acc else None,
        "overshoot_pct": max(0.0, (max(f for t, f in zip(ts, frac) if t >= t0) - 1.0) * 100),
        "settle5_s": settle,
        "final": sum(tail) / len(tail) if tail else None,
        "offset": offset,
    }


def trace_since(trace, t0, col):
    ts = [r[0] for r in trace if r[0] >= t0 - 0.3]
    vs = [r[col] for r in trace if r[0] >= t0 - 0.3]
    return ts, vs


def velocity_step(c, axis, v_to, window_s=8.0, mask=MASK_VEL_YAWRATE, v_from=0.0):
    """Hover (or v_from) 3 s, then a step to v_to for window_s; returns metrics."""
    def vec(v):
        out = [0.0, 0.0, 0.0]
        out[axis] = v
        return tuple(out)

    c.sleep(3.0, Stream(c, lambda _t: dict(mask=mask, vel=vec(v_from))))
    s = Stream(c, lambda _t: dict(mask=mask, vel=vec(v_to)))
    s.tick()
    t0 = s.sent[0]
    c.sleep(window_s, s)
    ts, vs = trace_since(c.pos_trace, t0, 4 + axis)
    m = step_metrics(ts, vs, t0, v_from, v_to, window_s)
    m["t0_s"] = t0
    return m


def yaw_step(c, rate=1.0, window_s=4.0):
    """A yaw-rate step from hover and back (mask 1479, velocity zero)."""
    c.sleep(3.0, Stream(c, hold_velocity()))
    s = Stream(c, lambda _t: dict(mask=MASK_VEL_YAWRATE, yaw_rate=rate))
    s.tick()
    t0 = s.sent[0]
    c.sleep(window_s, s)
    ts, vs = trace_since(c.att_trace, t0, 2)
    m = step_metrics(ts, vs, t0, 0.0, rate, window_s)
    m["t0_s"] = t0
    s = Stream(c, hold_velocity())
    s.tick()
    t1 = s.sent[0]
    c.sleep(window_s, s)
    ts, vs = trace_since(c.att_trace, t1, 2)
    m["back"] = step_metrics(ts, vs, t1, rate, 0.0, window_s)
    m["back"]["t0_s"] = t1
    return m


def heading_step(c, turn_rad=math.pi / 2, window_s=6.0):
    """A yaw-angle target turn_rad clockwise of the current heading (mask 0x09C7)."""
    mask = POS_IGNORE | ACC_IGNORE | YAW_RATE_IGNORE
    c.sleep(3.0, Stream(c, hold_velocity()))
    yaw0 = c.yaw
    target = yaw0 + turn_rad
    s = Stream(c, lambda _t: dict(mask=mask, yaw=target))
    s.tick()
    t0 = s.sent[0]
    c.sleep(window_s, s)
    rows = [r for r in c.att_trace if t0 <= r[0] <= t0 + window_s]
    turned = [(r[0] - t0, math.remainder(r[1] - yaw0, 2 * math.pi)) for r in rows]
    t63 = next((t for t, a in turned if a >= 0.63 * turn_rad), None)
    t95 = next((t for t, a in turned if a >= 0.95 * turn_rad), None)
    return {
        "turn_rad": turn_rad,
        "rise63_s": t63,
        "rise95_s": t95,
        "max_rate_radps": max(abs(r[2]) for r in rows),
        "overshoot_rad": max(a for _, a in turned) - turn_rad,
        "t0_s": t0,
    }


# ---- the thesis figure eight, arc-length parametrised -----------------------

def path(s):
    """ENU point, first and second derivative in s."""
    a, b = 2 * math.pi / 100, math.pi / 100
    p = (0.8 * math.sin(a * s), 1.2 * math.sin(b * s))
    d1 = (0.8 * a * math.cos(a * s), 1.2 * b * math.cos(b * s))
    d2 = (-0.8 * a * a * math.sin(a * s), -1.2 * b * b * math.sin(b * s))
    return p, d1, d2


class Reference:
    """The point moving along the path at PATH_SPEED_MPS, s(t) integrated finely."""

    def __init__(self, duration_s, h=0.001):
        self.h = h
        self.s = [0.0]
        s = 0.0
        for _ in range(int(duration_s / h) + 2):
            # midpoint rule on ds/dt = V / |c'(s)|
            _, d1, _ = path(s)
            k1 = PATH_SPEED_MPS / math.hypot(*d1)
            _, d1m, _ = path(s + 0.5 * h * k1)
            s += h * PATH_SPEED_MPS / math.hypot(*d1m)
            self.s.append(s)

    def at(self, t):
        """ENU position, velocity, acceleration at time t."""
        t = max(0.0, t)
        i = min(int(t / self.h), len(self.s) - 2)
        f = t / self.h - i
        s = self.s[i] + (self.s[i + 1] - self.s[i]) * f
        p, d1, d2 = path(s)
        n2 = d1[0] ** 2 + d1[1] ** 2
        sd = PATH_SPEED_MPS / math.sqrt(n2)
        sdd = -PATH_SPEED_MPS**2 * (d1[0] * d2[0] + d1[1] * d2[1]) / n2**2
        vel = (d1[0] * sd, d1[1] * sd)
        acc = (d2[0] * sd * sd + d1[0] * sdd, d2[1] * sd * sd + d1[1] * sdd)
        return p, vel, acc


def enu_to_ned_xy(v):
    return (v[1], v[0])


def track(c, mask, ref, duration_s, yaw_fixed=None):
    """Streams the moving reference with `mask`; returns error statistics."""
    origin = c.pos
    z = origin[2]
    uses_pos = not (mask & POS_IGNORE)

    def target(t):
        p, v, a = ref.at(t)
        pn, vn, an = enu_to_ned_xy(p), enu_to_ned_xy(v), enu_to_ned_xy(a)
        return dict(
            mask=mask,
            pos=(origin[0] + pn[0], origin[1] + pn[1], z),
            vel=(vn[0], vn[1], 0.0),
            acc=(an[0], an[1], 0.0),
            yaw=yaw_fixed if yaw_fixed is not None else 0.0,
            yaw_rate=0.0,
        )

    s = Stream(c, target)
    s.tick()
    t0 = s.sent[0]
    c.sleep(duration_s, s)
    errs = []
    for r in c.pos_trace:
        if t0 <= r[0] <= t0 + duration_s:
            p, _, _ = ref.at(r[0] - t0)
            pn = enu_to_ned_xy(p)
            e = math.hypot(r[1] - origin[0] - pn[0], r[2] - origin[1] - pn[1])
            errs.append((r[0] - t0, e, r[3] - z))
    after = [e for t, e, _ in errs if t >= 5.0]
    out = {
        "mask": hex(mask),
        "uses_position": uses_pos,
        "rms_m": math.sqrt(sum(e * e for _, e, _ in errs) / len(errs)),
        "max_m": max(e for _, e, _ in errs),
        "rms_after5_m": math.sqrt(sum(e * e for e in after) / len(after)),
        "max_after5_m": max(after),
        "z_dev_max_m": max(abs(dz) for _, _, dz in errs),
        "samples": len(errs),
    }
    # back to the start and hover there
    home = dict(mask=MASK_POS_ONLY, pos=origin)
    c.sleep(8.0, Stream(c, lambda _t: home))
    return out


def hold_position(c, duration_s):
    here = c.pos
    c.sleep(duration_s, Stream(c, lambda _t: dict(mask=MASK_POS_ONLY, pos=here)))


# ---- take-off, landing, timeouts --------------------------------------------

def arm_and_takeoff(c, alt_m):
    if c.set_mode(MODE_GUIDED) != 0:
        raise RuntimeError("GUIDED refused")
    for _ in range(120):
        r = c.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
        if r == 0:
            break
        c.sleep(1.0)
    else:
        raise RuntimeError("arming refused: " + repr(c.texts[-3:]))
    t_arm = c.t_s
    c.sleep(1.0)
    z_ground = c.pos[2]
    r = c.command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, alt_m])
    if r != 0:
        raise RuntimeError(f"takeoff refused ({r}): {c.texts[-3:]}")
    t0 = c.t_s
    n_events = len(c.events)
    c.wait(lambda: c.landed == 2, 60, "IN_AIR")
    t_in_air = c.t_s
    alt_in_air = -(c.pos[2] - z_ground)
    c.sleep(8.0)
    trace = [r for r in c.pos_trace if r[0] >= t0]
    climb = [-r[6] for r in trace]
    alts = [-(r[3] - z_ground) for r in trace]
    # mean climb rate between 20 % and 80 % of the height
    t20 = next(r[0] for r, a in zip(trace, alts) if a >= 0.2 * alt_m)
    t80 = next(r[0] for r, a in zip(trace, alts) if a >= 0.8 * alt_m)
    t_lift = next(r[0] for r, a in zip(trace, alts) if a >= 0.05)
    return {
        "target_alt_m": alt_m,
        "ack_to_liftoff_s": t_lift - t0,
        "max_climb_mps": max(climb),
        "mean_climb_20_80_mps": 0.6 * alt_m / (t80 - t20),
        "ack_to_in_air_s": t_in_air - t0,
        "alt_at_in_air_m": alt_in_air,
        "alt_after_8s_m": alts[-1],
        "max_alt_m": max(alts),
        "arm_to_takeoff_s": t0 - t_arm,
        "events": [(round(t - t0, 2), e) for t, e in c.events[n_events:]],
        "z_ground_m": z_ground,
    }


def timeouts(c):
    out = {}
    # velocity: 1 m/s north for 3 s, then silence
    s = Stream(c, lambda _t: dict(mask=MASK_VEL_YAWRATE, vel=(1.0, 0, 0)))
    c.sleep(3.0, s)
    t_last = s.sent[-1]
    c.sleep(8.0)
    tr = [r for r in c.pos_trace if r[0] >= t_last]
    t_decel = next(r[0] for r in tr if r[4] < 0.9)
    out["velocity"] = {
        "last_setpoint_to_slowing_s": t_decel - t_last,
        "speed_after_8s_mps": math.hypot(tr[-1][4], tr[-1][5]),
    }
    hold_position(c, 5.0)
    # position + velocity, target moving north at 1 m/s with yaw rate 0.5 rad/s
    start = c.pos

    def pv(t):
        return dict(
            mask=ACC_IGNORE | YAW_IGNORE,  # 0x05C0: pos + vel + yaw rate
            pos=(start[0] + 1.0 * t, start[1], start[2]),
            vel=(1.0, 0, 0),
            yaw_rate=0.5,
        )

    s = Stream(c, pv)
    c.sleep(4.0, s)
    t_last = s.sent[-1]
    x_last_target = start[0] + 1.0 * (t_last - s.t0)
    c.sleep(10.0)
    tr = [r for r in c.pos_trace if r[0] >= t_last]
    at = [r for r in c.att_trace if r[0] >= t_last]
    t_decel = next((r[0] for r in tr if r[4] < 0.9), None)
    t_yaw_stop = next((r[0] for r in at if abs(r[2]) < 0.1), None)
    out["pos_vel"] = {
        "last_setpoint_to_slowing_s": None if t_decel is None else t_decel - t_last,
        "travel_after_last_target_m": tr[-1][1] - x_last_target,
        "last_setpoint_to_yaw_stop_s": None if t_yaw_stop is None else t_yaw_stop - t_last,
        "speed_after_10s_mps": math.hypot(tr[-1][4], tr[-1][5]),
    }
    hold_position(c, 3.0)
    # one position target 3 m east, then silence for 15 s
    start = c.pos
    c.target(mask=MASK_POS_ONLY, pos=(start[0], start[1] + 3.0, start[2]))
    t_sent = c.t_s
    c.sleep(15.0)
    tr = [r for r in c.pos_trace if r[0] >= t_sent]
    out["position_only"] = {
        "east_after_15s_m": tr[-1][2] - start[1],
        "max_speed_mps": max(math.hypot(r[4], r[5]) for r in tr),
        "speed_after_15s_mps": math.hypot(tr[-1][4], tr[-1][5]),
    }
    return out


def land_events(c, t_touch, n_events):
    evs = [(t, e) for t, e in c.events[n_events:]]
    on_ground = next((t for t, e in evs if e == "landed ON_GROUND"), None)
    disarmed = next((t for t, e in evs if e == "disarmed"), None)
    return {
        "touchdown_to_on_ground_s": None if on_ground is None else on_ground - t_touch,
        "touchdown_to_disarm_s": None if disarmed is None else disarmed - t_touch,
        "events": [(round(t - t_touch, 2), e) for t, e in evs],
    }


def touchdown_time(c, t_from, z_ground):
    """First sample after t_from within 0.3 m of the ground and (nearly) stopped."""
    for r in c.pos_trace:
        if r[0] >= t_from and -(r[3] - z_ground) < 0.3 and abs(r[6]) < 0.1:
            return r[0]
    return None


def velocity_landing(c, z_ground, descent_mps=0.5, after_s=20.0):
    n_events = len(c.events)
    s = Stream(c, lambda _t: dict(mask=MASK_VEL_YAWRATE, vel=(0, 0, descent_mps)))
    t0 = c.t_s
    c.wait(lambda: -(c.pos[2] - z_ground) < 0.3 and abs(c.vel[2]) < 0.1 and c.t_s - t0 > 2,
           120, "touchdown", s)
    t_touch = touchdown_time(c, t0, z_ground)
    c.sleep(after_s, s)
    out = land_events(c, t_touch, n_events)
    tr = [r for r in c.pos_trace if t0 + 3 <= r[0] <= t_touch - 1.0]
    out["descent_mps"] = sum(r[6] for r in tr) / len(tr) if tr else None
    out["streamed_after_touchdown_s"] = after_s
    return out


def land_mode(c, z_ground, after_s=15.0):
    n_events = len(c.events)
    if c.set_mode(MODE_LAND) != 0:
        raise RuntimeError("LAND refused")
    t0 = c.t_s
    c.wait(lambda: -(c.pos[2] - z_ground) < 0.3 and abs(c.vel[2]) < 0.1 and c.t_s - t0 > 2,
           120, "touchdown")
    t_touch = touchdown_time(c, t0, z_ground)
    c.sleep(after_s)
    out = land_events(c, t_touch, n_events)
    tr = [r for r in c.pos_trace if t0 + 3 <= r[0] <= t_touch - 1.0]
    out["descent_mps"] = sum(r[6] for r in tr) / len(tr) if tr else None
    out["max_descent_mps"] = max(r[6] for r in c.pos_trace if t0 <= r[0] <= t_touch)
    return out


# ---- the run ----------------------------------------------------------------

def start_sitl(ardupilot, port, speedup, instance):
    work = tempfile.mkdtemp(prefix="measure_arducopter_")
    cmd = [
        os.path.join(ardupilot, "bin", "arducopter"), "-w", f"-I{instance}", "--model", "+",
        "--speedup", str(speedup), "--sysid", "2",
        "--defaults", os.path.join(ardupilot, "params", "copter.parm"),
        "--home", "-20.2764,-40.2914,0,53",
        "--serial0", f"udpclient:127.0.0.1:{port}",
    ]
    log = open(os.path.join(work, "out.txt"), "w")
    proc = subprocess.Popen(cmd, cwd=work, stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)
    print(f"started arducopter pid {proc.pid} in {work}: {' '.join(cmd)}", file=sys.stderr)
    return proc


def fmt(v, unit=""):
    return "-" if v is None else f"{v:.3g}{unit}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ardupilot", help="folder with bin/arducopter and params/ (start it)")
    ap.add_argument("--port", type=int, default=14700, help="UDP port (14700-14749 here)")
    ap.add_argument("--instance", type=int, default=7, help="SITL instance (-I)")
    ap.add_argument("--speedup", type=float, default=5.0)
    ap.add_argument("--alt-m", type=float, default=10.0)
    ap.add_argument("--alt2-m", type=float, default=5.0)
    ap.add_argument("--track-s", type=float, default=50.0)
    ap.add_argument("--only", default="all",
                    help="comma list of: steps,yaw,track,timeout,land (take-off always)")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--traces", action="store_true", help="also put the raw samples in --json")
    args = ap.parse_args()
    want = set(args.only.split(",")) if args.only != "all" else {
        "steps", "yaw", "track", "timeout", "land"}

    proc = start_sitl(args.ardupilot, args.port, args.speedup, args.instance) \
        if args.ardupilot else None
    results = {"speedup": args.speedup, "command": " ".join(sys.argv)}
    try:
        c = Copter(args.port, args.speedup)
        c.wait(lambda: c.sysid is not None, 1e9, "a heartbeat")
        c.m.target_system = c.sysid
        for msg_id, us in [(32, SAMPLE_PERIOD_US), (30, SAMPLE_PERIOD_US), (85, SAMPLE_PERIOD_US),
                           (245, 100_000), (1, 500_000)]:
            c.interval(msg_id, us)
        c.wait(lambda: c.pos is not None and c.prearm_ok, 300, "position and pre-arm")
        results["ready_at_s"] = c.t_s
        results["params"] = read_params(c, PARAMS)
        print("params: " + ", ".join(f"{k} {v:g}" if v is not None else f"{k} -"
                                     for k, v in results["params"].items()))
        print(f"ready at {c.t_s:.1f} s", file=sys.stderr)

        to = arm_and_takeoff(c, args.alt_m)
        results["takeoff"] = to
        z_ground = to["z_ground_m"]
        print(f"take-off to {args.alt_m} m: lift-off {fmt(to['ack_to_liftoff_s'], ' s')} after "
              f"the ack, climb max {fmt(to['max_climb_mps'], ' m/s')}, mean 20-80 % "
              f"{fmt(to['mean_climb_20_80_mps'], ' m/s')}, IN_AIR {fmt(to['ack_to_in_air_s'], ' s')}"
              f" after the ack at {fmt(to['alt_at_in_air_m'], ' m')}; {to['events']}")

        if "steps" in want:
            steps = {}
            for name, axis, v_to, mask in [
                ("vx 0.5", 0, 0.5, MASK_VEL_YAWRATE),
                ("vx 1.0", 0, 1.0, MASK_VEL_YAWRATE),
                ("vx 2.0", 0, 2.0, MASK_VEL_YAWRATE),
                ("vx -1.0", 0, -1.0, MASK_VEL_YAWRATE),
                ("vy 1.0", 1, 1.0, MASK_VEL_YAWRATE),
                ("vx 1.0 mask 0x0DC7", 0, 1.0, MASK_VEL_ONLY),
                ("vz 0.5 down", 2, 0.5, MASK_VEL_YAWRATE),
                ("vz 0.5 up", 2, -0.5, MASK_VEL_YAWRATE),
                ("vz 1.0 up", 2, -1.0, MASK_VEL_YAWRATE),
            ]:
                up = velocity_step(c, axis, v_to, mask=mask)
                # and straight back to zero from the settled step
                s = Stream(c, lambda _t, mask=mask: dict(mask=mask))
                s.tick()
                t0 = s.sent[0]
                c.sleep(8.0, s)
                ts, vs = trace_since(c.pos_trace, t0, 4 + axis)
                down = step_metrics(ts, vs, t0, v_to, 0.0, 8.0)
                down["t0_s"] = t0
                for label, m in [(name, up), (name + " -> 0", down)]:
                    steps[label] = m
                    print(f"step {label}: rise63 {fmt(m['rise63_s'], ' s')}, peak accel "
                          f"{fmt(m['peak_accel_mps2'], ' m/s^2')}, overshoot "
                          f"{fmt(m['overshoot_pct'], ' %')}, settle5 {fmt(m['settle5_s'], ' s')},"
                          f" final {fmt(m['final'], ' m/s')}")
                hold_position(c, 3.0)
            results["steps"] = steps

        if "yaw" in want:
            m = yaw_step(c)
            results["yaw_rate_step"] = m
            print(f"yaw rate 1 rad/s: rise63 {fmt(m['rise63_s'], ' s')}, peak yaw accel "
                  f"{fmt(m['peak_accel_mps2'], ' rad/s^2')}, overshoot {fmt(m['overshoot_pct'], ' %')}"
                  f", final {fmt(m['final'], ' rad/s')}; back to 0: rise63 "
                  f"{fmt(m['back']['rise63_s'], ' s')}")
            m2 = yaw_step(c, rate=2.0)
            results["yaw_rate_step_2"] = m2
            print(f"yaw rate 2 rad/s: rise63 {fmt(m2['rise63_s'], ' s')}, final "
                  f"{fmt(m2['final'], ' rad/s')}, overshoot {fmt(m2['overshoot_pct'], ' %')}")
            h = heading_step(c)
            results["heading_step"] = h
            print(f"heading +90 deg: 63 % in {fmt(h['rise63_s'], ' s')}, 95 % in "
                  f"{fmt(h['rise95_s'], ' s')}, max rate {fmt(h['max_rate_radps'], ' rad/s')}, "
                  f"overshoot {fmt(h['overshoot_rad'], ' rad')}")
            hold_position(c, 3.0)

        if "track" in want:
            ref = Reference(args.track_s + 1.0)
            tracks = {}
            for name, mask, fixed_yaw in [
                ("vel 1479", MASK_VEL_YAWRATE, False),
                ("pos+vel 0x0DC0", 0x0DC0, False),
                ("pos+vel 0x05C0 yaw rate 0", 0x05C0, False),
                ("pos+vel 0x09C0 fixed yaw", 0x09C0, True),
                ("pos+vel+acc 0x0C00", 0x0C00, False),
                ("pos+vel+acc 0x0400 yaw rate 0", 0x0400, False),
                ("pos+vel+acc 0x0800 fixed yaw", 0x0800, True),
            ]:
                hold_position(c, 4.0)
                m = track(c, mask, ref, args.track_s, c.yaw if fixed_yaw else None)
                tracks[name] = m
                print(f"track {name}: rms {m['rms_m']:.3f} m, max {m['max_m']:.3f} m; after 5 s "
                      f"rms {m['rms_after5_m']:.3f} m, max {m['max_after5_m']:.3f} m; |dz| max "
                      f"{m['z_dev_max_m']:.3f} m")
            results["track"] = tracks

        if "timeout" in want:
            hold_position(c, 3.0)
            m = timeouts(c)
            results["timeouts"] = m
            print(f"timeouts: {json.dumps(m)}")

        if "land" in want:
            hold_position(c, 2.0)
            m = velocity_landing(c, z_ground)
            results["velocity_landing"] = m
            print(f"velocity landing (vz +0.5 streamed): descent {fmt(m['descent_mps'], ' m/s')}, "
                  f"touchdown -> ON_GROUND {fmt(m['touchdown_to_on_ground_s'], ' s')}, -> disarm "
                  f"{fmt(m['touchdown_to_disarm_s'], ' s')}; {m['events']}")
            if c.armed:
                c.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                          [0, 21196, 0, 0, 0, 0, 0])
            c.sleep(2.0)
            to2 = arm_and_takeoff(c, args.alt2_m)
            results["takeoff2"] = to2
            print(f"take-off to {args.alt2_m} m: climb max {fmt(to2['max_climb_mps'], ' m/s')}, "
                  f"mean 20-80 % {fmt(to2['mean_climb_20_80_mps'], ' m/s')}, IN_AIR "
                  f"{fmt(to2['ack_to_in_air_s'], ' s')} at {fmt(to2['alt_at_in_air_m'], ' m')}")
            m = land_mode(c, z_ground)
            results["land_mode"] = m
            print(f"LAND mode: descent {fmt(m['descent_mps'], ' m/s')} (max "
                  f"{fmt(m['max_descent_mps'], ' m/s')}), touchdown -> ON_GROUND "
                  f"{fmt(m['touchdown_to_on_ground_s'], ' s')}, -> disarm "
                  f"{fmt(m['touchdown_to_disarm_s'], ' s')}; {m['events']}")
        if args.traces:
            results["traces"] = {"pos": c.pos_trace, "att": c.att_trace,
                                 "target": c.target_trace, "events": c.events}
    finally:
        if proc is not None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            print(f"killed arducopter pid {proc.pid}", file=sys.stderr)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
