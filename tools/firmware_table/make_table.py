#!/usr/bin/env python3

"""Write tests/data/firmware_controllers.json from the firmware harness.

    python3 tools/firmware_table/make_table.py --harness BUILD_DIR/harness \
        --commit <40-hex> --out tests/data/firmware_controllers.json

Every input is generated here from fixed seeds (Python's random.Random, only
its uniform() and gauss()), rounded to float32 and handed to the harness as
the shortest decimal that reads back as that float32; each case runs in a
fresh harness process. See docs/firmware-reference-data.md.

No firmware code is in this file: it only builds inputs and collects what the
harness prints.
"""

import argparse
import json
import math
import platform
import random
import struct
import subprocess
import sys
from pathlib import Path

DIS, ABS, VEL = 0, 1, 2  # stab_mode_t: modeDisable, modeAbs, modeVelocity
MODE_KEYS = ("x", "y", "z", "roll", "pitch", "yaw", "quat")
DT = 0.001  # one stabilizer step (RATE_MAIN_LOOP 1000 Hz)
G = 9.81


# ----------------------------------------------------------------- numbers


def f32(x):
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


def s32(x):
    """Shortest decimal string that reads back as float32(x)."""
    v = f32(x)
    if v == 0.0:
        return "0"
    for digits in range(1, 10):
        s = f"{v:.{digits}g}"
        if f32(float(s)) == v:
            return s
    return f"{v:.9g}"


def num(x):
    """A float32 value as the JSON number of its shortest decimal."""
    return float(s32(x))


def r(x, nd=4):
    return round(float(x), nd)


# ------------------------------------------------------------- rotations


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_from_rpy_deg(roll, pitch, yaw):
    """Body-to-world Hamilton quaternion (x, y, z, w) of ZYX Euler angles in
    degrees, standard right-handed signs (not the legacy pitch sign)."""
    cr, sr = math.cos(math.radians(roll) / 2), math.sin(math.radians(roll) / 2)
    cp, sp = math.cos(math.radians(pitch) / 2), math.sin(math.radians(pitch) / 2)
    cy, sy = math.cos(math.radians(yaw) / 2), math.sin(math.radians(yaw) / 2)
    q = quat_mul(quat_mul((0, 0, sy, cy), (0, sp, 0, cp)), (sr, 0, 0, cr))
    n = math.sqrt(sum(c * c for c in q))
    q = tuple(c / n for c in q)
    if q[3] < 0:
        q = tuple(-c for c in q)
    return q


def rotate_world_to_body(q, v):
    x, y, z, w = q
    qc = (-x, -y, -z, w)
    p = quat_mul(quat_mul(qc, (v[0], v[1], v[2], 0.0)), q)
    return p[:3]


def body_rates_deg(euler_fn, t, h=1e-5):
    """Body angular velocity (deg/s) of the attitude euler_fn(t) -> rpy deg."""
    q0 = quat_from_rpy_deg(*euler_fn(t - h))
    q1 = quat_from_rpy_deg(*euler_fn(t + h))
    if sum(a * b for a, b in zip(q0, q1, strict=True)) < 0:
        q1 = tuple(-c for c in q1)
    q = quat_from_rpy_deg(*euler_fn(t))
    dq = tuple((b - a) / (2 * h) for a, b in zip(q0, q1, strict=True))
    qc = (-q[0], -q[1], -q[2], q[3])
    w = quat_mul(qc, dq)
    return tuple(math.degrees(2 * c) for c in w[:3])


# --------------------------------------------------------- smooth motions


class Smooth:
    """Sum of k sinusoids with seeded amplitudes, frequencies and phases."""

    def __init__(self, rng, amp, fmin=0.3, fmax=2.0, k=3):
        self.terms = []
        for _ in range(k):
            a = amp * rng.uniform(0.3, 1.0) / k
            f = rng.uniform(fmin, fmax)
            ph = rng.uniform(0, 2 * math.pi)
            self.terms.append((a, 2 * math.pi * f, ph))

    def __call__(self, t):
        return sum(a * math.sin(w * t + ph) for a, w, ph in self.terms)

    def d(self, t):
        return sum(a * w * math.cos(w * t + ph) for a, w, ph in self.terms)

    def dd(self, t):
        return sum(-a * w * w * math.sin(w * t + ph) for a, w, ph in self.terms)


class Approach:
    """x(t) = target + (start - target) * exp(-t / tau), with derivatives."""

    def __init__(self, start, target, tau):
        self.s, self.g, self.tau = start, target, tau

    def __call__(self, t):
        return self.g + (self.s - self.g) * math.exp(-t / self.tau)

    def d(self, t):
        return -(self.s - self.g) / self.tau * math.exp(-t / self.tau)

    def dd(self, t):
        return (self.s - self.g) / self.tau**2 * math.exp(-t / self.tau)


class Const:
    def __init__(self, v):
        self.v = v

    def __call__(self, t):
        return self.v

    def d(self, t):
        return 0.0

    def dd(self, t):
        return 0.0


class Ramp:
    def __init__(self, v0, rate):
        self.v0, self.rate = v0, rate

    def __call__(self, t):
        return self.v0 + self.rate * t

    def d(self, t):
        return self.rate

    def dd(self, t):
        return 0.0


class Sum:
    def __init__(self, *parts):
        self.parts = parts

    def __call__(self, t):
        return sum(p(t) for p in self.parts)

    def d(self, t):
        return sum(p.d(t) for p in self.parts)

    def dd(self, t):
        return sum(p.dd(t) for p in self.parts)


def as_fn(v):
    return v if hasattr(v, "d") else Const(float(v))


class Motion:
    """A vehicle state along smooth functions of time: position (m), attitude
    (ZYX Euler angles in degrees, standard signs), optional gyro noise."""

    def __init__(self, pos, rpy, rng=None, gyro_noise=0.0):
        self.pos = [as_fn(p) for p in pos]
        self.rpy = [as_fn(a) for a in rpy]
        self.rng = rng
        self.gyro_noise = gyro_noise

    def euler(self, t):
        return tuple(a(t) for a in self.rpy)

    def at(self, t):
        p = [f(t) for f in self.pos]
        v = [f.d(t) for f in self.pos]
        a = [f.dd(t) for f in self.pos]
        rpy = self.euler(t)
        gyro = list(body_rates_deg(self.euler, t))
        if self.gyro_noise:
            gyro = [g + self.rng.gauss(0.0, self.gyro_noise) for g in gyro]
        return state(p, v, rpy, acc_world=a, gyro=gyro)


# ------------------------------------------------------------ tick inputs


def state(
    pos=(0.0, 0.0, 1.0),
    vel=(0.0, 0.0, 0.0),
    rpy=(0.0, 0.0, 0.0),
    acc_world=(0.0, 0.0, 0.0),
    gyro=(0.0, 0.0, 0.0),
):
    """State and sensor inputs. rpy in degrees, standard signs; the harness
    derives state.attitude (legacy pitch) from the quaternion."""
    q = quat_from_rpy_deg(*rpy)
    acc_g = [r(a / G) for a in acc_world]
    specific = [acc_world[0] / G, acc_world[1] / G, acc_world[2] / G + 1.0]
    body = rotate_world_to_body(q, specific)
    return {
        "position": [r(x) for x in pos],
        "velocity": [r(x) for x in vel],
        "quat": [f32(c) for c in q],
        "acc": acc_g,
        "gyro": [r(g, 3) for g in gyro],
        "sensor_acc": [r(c) for c in body],
    }


def mode(x=DIS, y=DIS, z=DIS, roll=DIS, pitch=DIS, yaw=DIS, quat=DIS):
    return dict(zip(MODE_KEYS, (x, y, z, roll, pitch, yaw, quat), strict=True))


POS = mode(x=ABS, y=ABS, z=ABS, yaw=ABS)  # position + absolute yaw
POS_YAWRATE = mode(x=ABS, y=ABS, z=ABS, yaw=VEL)
VEL_ALL = mode(x=VEL, y=VEL, z=VEL, yaw=VEL)  # velocity world/body
HOVER = mode(x=VEL, y=VEL, z=ABS, yaw=VEL)  # crtp hover setpoint style
MANUAL = mode(roll=ABS, pitch=ABS, yaw=VEL)  # crtp rpyt style, z disabled
MANUAL_YAWABS = mode(roll=ABS, pitch=ABS, yaw=ABS)
ATT_ALT = mode(z=ABS, roll=ABS, pitch=ABS, yaw=ABS)  # attitude + altitude hold
RATE = mode(roll=VEL, pitch=VEL, yaw=VEL)  # rate mode, z disabled


def setpoint(
    m,
    position=(0.0, 0.0, 1.0),
    velocity=(0.0, 0.0, 0.0),
    acceleration=(0.0, 0.0, 0.0),
    attitude=(0.0, 0.0, 0.0),
    attitude_rate=(0.0, 0.0, 0.0),
    quat=(0.0, 0.0, 0.0, 1.0),
    thrust=0.0,
    velocity_body=False,
):
    return {
        "mode": dict(m),
        "position": [r(x) for x in position],
        "velocity": [r(x) for x in velocity],
        "acceleration": [r(x) for x in acceleration],
        "attitude": [r(x) for x in attitude],
        "attitude_rate": [r(x) for x in attitude_rate],
        "quat": [f32(c) for c in quat],
        "thrust": r(thrust, 2),
        "velocity_body": bool(velocity_body),
    }


def tick(step, st, sp, vbat=3.9):
    return {"step": int(step), "st": st, "sp": sp, "vbat": r(vbat, 3)}


def seq(n, fn, start=0):
    """n ticks at steps start, start+1, ...; fn(i, t) -> (state, setpoint, vbat)."""
    out = []
    for i in range(n):
        step = start + i
        st, sp, vbat = fn(i, step * DT)
        out.append(tick(step, st, sp, vbat))
    return out


# ----------------------------------------------------------------- harness


def tick_line(tk):
    st, sp = tk["st"], tk["sp"]
    vals = (
        [tk["step"]]
        + st["position"]
        + st["velocity"]
        + st["quat"]
        + st["acc"]
        + st["gyro"]
        + st["sensor_acc"]
        + [sp["mode"][k] for k in MODE_KEYS]
        + sp["position"]
        + sp["velocity"]
        + sp["acceleration"]
        + sp["attitude"]
        + sp["attitude_rate"]
        + sp["quat"]
        + [sp["thrust"]]
        + [1 if sp["velocity_body"] else 0]
        + [tk["vbat"]]
    )
    parts = []
    for v in vals:
        parts.append(str(v) if isinstance(v, int) and not isinstance(v, bool) else s32(v))
    return "tick " + " ".join(parts)


def run_harness(harness, lines):
    text = "\n".join(lines) + "\n"
    res = subprocess.run([harness], input=text, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"harness failed ({res.returncode}): {res.stderr}")
    return res.stdout.splitlines()


def motors_out(fields):
    ints = [int(v) for v in fields]
    return {
        "motors_uncapped": ints[0:4],
        "motors_compensated": ints[4:8],
        "pwm": ints[8:12],
        "capped": bool(ints[12]),
    }


def check_params(out_lines, params):
    echoed = {}
    for ln in out_lines:
        if ln.startswith("param "):
            _, name, _typ, value = ln.split()
            echoed[name] = value
    for name, value in params.items():
        got = echoed.get(name)
        if got is None or f32(float(got)) != f32(value):
            sys.exit(f"parameter {name} not applied ({got})")


def run_controller_case(harness, case):
    lines = ["controller " + case["controller"]]
    for name, value in case.get("params", {}).items():
        lines.append(f"param {name} {s32(value) if isinstance(value, float) else value}")
    lines += [tick_line(tk) for tk in case["ticks"]]
    out = run_harness(harness, lines)
    check_params(out, case.get("params", {}))
    atts = [ln.split()[1:] for ln in out if ln.startswith("att ")]
    outs = [ln.split()[1:] for ln in out if ln.startswith("out ")]
    assert len(atts) == len(outs) == len(case["ticks"]), case["name"]
    ticks = []
    for tk, att, o in zip(case["ticks"], atts, outs, strict=True):
        st, sp = tk["st"], tk["sp"]
        attitude = [num(float(a)) for a in att]
        if any(math.isnan(a) for a in attitude):
            sys.exit("NaN attitude in " + case["name"])
        res = {"thrust": num(float(o[0])), "roll": int(o[1]), "pitch": int(o[2]), "yaw": int(o[3])}
        res.update(motors_out(o[4:]))
        ticks.append(
            {
                "step": tk["step"],
                "state": {
                    "position": [num(v) for v in st["position"]],
                    "velocity": [num(v) for v in st["velocity"]],
                    "quat": [num(v) for v in st["quat"]],
                    "attitude": attitude,
                    "acc": [num(v) for v in st["acc"]],
                },
                "sensors": {
                    "gyro": [num(v) for v in st["gyro"]],
                    "acc": [num(v) for v in st["sensor_acc"]],
                },
                "setpoint": {
                    "mode": sp["mode"],
                    "position": [num(v) for v in sp["position"]],
                    "velocity": [num(v) for v in sp["velocity"]],
                    "acceleration": [num(v) for v in sp["acceleration"]],
                    "attitude": [num(v) for v in sp["attitude"]],
                    "attitude_rate": [num(v) for v in sp["attitude_rate"]],
                    "quat": [num(v) for v in sp["quat"]],
                    "thrust": num(sp["thrust"]),
                    "velocity_body": sp["velocity_body"],
                },
                "supply_voltage": num(tk["vbat"]),
                "out": res,
            }
        )
    return ticks


def run_power_case(harness, case):
    lines = ["controller power"]
    for c in case["ticks"]:
        lines.append(f"ptick {s32(c[0])} {c[1]} {c[2]} {c[3]} {s32(c[4])}")
    out = [ln.split()[1:] for ln in run_harness(harness, lines) if ln.startswith("pout ")]
    assert len(out) == len(case["ticks"]), case["name"]
    ticks = []
    for o in out:
        ticks.append(
            {
                "control": {
                    "thrust": num(float(o[0])),
                    "roll": int(o[1]),
                    "pitch": int(o[2]),
                    "yaw": int(o[3]),
                },
                "supply_voltage": None,  # filled below
                "out": motors_out(o[4:]),
            }
        )
    for tk, c in zip(ticks, case["ticks"], strict=True):
        tk["supply_voltage"] = num(c[4])
    return ticks


def harness_info(harness):
    consts, config, build, defaults = {}, {}, {}, {}
    for ln in run_harness(harness, ["info", "params"]):
        kind, rest = ln.split(" ", 1)
        if kind == "const":
            k, v = rest.split()
            consts[k] = v
        elif kind == "config":
            k, v = rest.split()
            config[k] = None if v == "undefined" else int(v)
        elif kind == "build":
            k, v = rest.split(" ", 1)
            build[k] = v
        elif kind == "default":
            name, typ, core, persistent, value = rest.split()
            defaults[name] = {
                "type": typ,
                "core": core == "core",
                "persistent": persistent == "persistent",
                "value": num(float(value)) if typ == "PARAM_FLOAT" else int(value),
            }
    return consts, config, build, defaults


# ------------------------------------------------------------------ cases


def mellinger_cases():
    cases = []
    p0 = (0.3, -0.2, 0.8)

    def single(name, desc, st, sp, vbat=3.9, step=0, params=None):
        cases.append(
            {
                "name": "mellinger/" + name,
                "controller": "mellinger",
                "description": desc,
                "params": params or {},
                "ticks": [tick(step, st, sp, vbat)],
            }
        )

    def add(p, d):
        return tuple(a + b for a, b in zip(p, d, strict=True))

    single(
        "hover-level",
        "level, still, exactly at the position setpoint, yaw 0",
        state(p0),
        setpoint(POS, p0),
    )
    single(
        "hover-level-yawed",
        "at the setpoint, yaw 30 deg state and setpoint",
        state(p0, rpy=(0, 0, 30)),
        setpoint(POS, p0, attitude=(0, 0, 30)),
    )
    single(
        "hover-vbat-4.2",
        "hover at the setpoint, full battery",
        state(p0),
        setpoint(POS, p0),
        vbat=4.2,
    )
    single(
        "hover-vbat-3.2",
        "hover at the setpoint, low battery",
        state(p0),
        setpoint(POS, p0),
        vbat=3.2,
    )
    for axis, err in (
        ("x", 0.05),
        ("x", 0.5),
        ("x", 2.0),
        ("y", 0.3),
        ("y", -1.5),
        ("z", 0.1),
        ("z", -0.15),
        ("z", 0.6),
    ):
        d = [0.0, 0.0, 0.0]
        d["xyz".index(axis)] = err
        single(
            f"pos-error-{axis}-{err}",
            f"setpoint offset {err} m in {axis}",
            state(p0),
            setpoint(POS, add(p0, d)),
        )
    rng = random.Random(101)
    dxyz = tuple(rng.uniform(-1, 1) for _ in range(3))
    single(
        "pos-error-xyz-seed101",
        "random position error (seed 101, uniform +-1 m)",
        state(p0, rpy=(2, -3, 10)),
        setpoint(POS, add(p0, dxyz), attitude=(0, 0, 10)),
    )
    single(
        "vel-feedforward",
        "setpoint velocity (0.5,-0.3,0.2) m/s, still state",
        state(p0),
        setpoint(POS, p0, velocity=(0.5, -0.3, 0.2)),
    )
    single(
        "vel-error",
        "state moving (0.4,0.1,-0.3) m/s, setpoint still",
        state(p0, vel=(0.4, 0.1, -0.3)),
        setpoint(POS, p0),
    )
    single(
        "acc-feedforward",
        "setpoint acceleration (1.0,-0.5,0.8) m/s^2",
        state(p0),
        setpoint(POS, p0, acceleration=(1.0, -0.5, 0.8)),
    )
    for name, ys, yd in (
        ("yaw-error-5", 0, 5),
        ("yaw-error-45", 10, 55),
        ("yaw-error-170", -20, 150),
        ("yaw-error-minus-100", 30, -70),
        ("yaw-across-180", 175, -175),
        ("yaw-across-minus-180", -170, 170),
    ):
        single(
            name,
            f"state yaw {ys} deg, absolute yaw setpoint {yd} deg",
            state(p0, rpy=(0, 0, ys)),
            setpoint(POS, p0, attitude=(0, 0, yd)),
        )
    single(
        "rolled-hover",
        "at the setpoint rolled 12 deg (level setpoint)",
        state(p0, rpy=(12, 0, 0)),
        setpoint(POS, p0),
    )
    single(
        "pitched-hover",
        "at the setpoint pitched 8 deg (standard sign: nose down)",
        state(p0, rpy=(0, 8, 0)),
        setpoint(POS, p0),
    )
    single(
        "body-rates",
        "gyro (30,-20,10) deg/s, first tick: kd_omega_rp sees prev=0",
        state(p0, gyro=(30, -20, 10)),
        setpoint(POS, p0),
    )
    single(
        "rate-setpoints",
        "attitude_rate setpoint (20,10,-15) deg/s, still gyro",
        state(p0),
        setpoint(POS, p0, attitude_rate=(20, 10, -15)),
    )
    single(
        "yaw-velocity-mode",
        "mode.yaw velocity 90 deg/s from state yaw 30",
        state(p0, rpy=(0, 0, 30)),
        setpoint(POS_YAWRATE, p0, attitude_rate=(0, 0, 90)),
    )
    single(
        "quat-yaw-mode",
        "mode.yaw disabled, mode.quat abs: yaw 60 (roll 5) from the quaternion",
        state(p0, rpy=(0, 0, 20)),
        setpoint(mode(x=ABS, y=ABS, z=ABS, quat=ABS), p0, quat=quat_from_rpy_deg(5, 0, 60)),
    )
    single(
        "manual-attitude",
        "mode.z disabled, roll/pitch/yaw abs (10,-5,20), thrust 40000",
        state(p0, rpy=(3, 2, 15)),
        setpoint(MANUAL_YAWABS, p0, attitude=(10, -5, 20), thrust=40000),
    )
    single(
        "manual-attitude-yaw-velocity",
        "manual mode, yaw velocity 45 deg/s from yaw 10",
        state(p0, rpy=(-4, 1, 10), gyro=(5, -3, 2)),
        setpoint(MANUAL, p0, attitude=(-6, 4, 0), attitude_rate=(0, 0, 45), thrust=36000),
    )
    single(
        "manual-thrust-zero",
        "manual mode, thrust 0: reset path, zero torques",
        state(p0, rpy=(3, 2, 15), gyro=(10, 10, 10)),
        setpoint(MANUAL_YAWABS, p0, attitude=(10, -5, 20), thrust=0),
    )
    single(
        "unknown-mode-xy-velocity",
        "mode x/y velocity, z abs: the unknown-combination hover branch",
        state(p0, rpy=(4, -2, 25), vel=(0.2, 0.1, -0.1)),
        setpoint(HOVER, add(p0, (0, 0, 0.2)), velocity=(0.3, 0.1, 0)),
    )
    single(
        "unknown-mode-all-velocity",
        "mode x/y/z velocity: unknown-combination branch",
        state(p0, rpy=(0, 0, -60)),
        setpoint(VEL_ALL, p0, velocity=(0.2, 0.2, 0.2)),
    )
    single(
        "unknown-mode-all-disabled",
        "all modes disabled, thrust 30000 from the setpoint",
        state(p0, rpy=(5, 5, 5)),
        setpoint(mode(), p0, thrust=30000),
    )
    single(
        "negative-thrust-reset",
        "setpoint 1.5 m below: thrust <= 0, reset path",
        state(p0, gyro=(5, 5, 5)),
        setpoint(POS, add(p0, (0, 0, -1.5))),
    )
    single(
        "torque-clamp-positive",
        "large attitude/yaw error and rates: +-32000 clamp",
        state(p0, rpy=(-40, 30, 0), gyro=(-300, 250, -200)),
        setpoint(POS, p0, attitude=(0, 0, 170)),
    )
    single(
        "torque-clamp-negative",
        "mirror of torque-clamp-positive",
        state(p0, rpy=(40, -30, 0), gyro=(300, -250, 200)),
        setpoint(POS, p0, attitude=(0, 0, -170)),
    )
    single(
        "odd-step-skips",
        "step 1: the controller returns before computing (control stays zero)",
        state(p0, gyro=(5, 5, 5)),
        setpoint(POS, add(p0, (0.5, 0, 0))),
        step=1,
    )

    # ---- sequences
    def mcase(name, desc, ticks, params=None, seed=None):
        c = {
            "name": "mellinger/" + name,
            "controller": "mellinger",
            "description": desc,
            "params": params or {},
            "ticks": ticks,
        }
        if seed is not None:
            c["seed"] = seed
        cases.append(c)

    rng = random.Random(201)
    mo = Motion(
        [Sum(Const(c), Smooth(rng, 0.05)) for c in p0],
        [Smooth(rng, 3), Smooth(rng, 3), Sum(Const(10), Smooth(rng, 5))],
        rng,
        gyro_noise=1.0,
    )
    mcase(
        "seq-hover-smooth-path",
        "60 steps; fixed setpoint, state on a smooth random path near it",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, p0, attitude=(0, 0, 10)), 3.9)),
        seed=201,
    )

    rng = random.Random(202)
    ref = [Sum(Const(c), Smooth(rng, 0.4, 0.2, 1.0)) for c in p0]
    yaw_ref = Sum(Const(-30), Smooth(rng, 20, 0.2, 0.8))
    lag = [Smooth(rng, 0.03) for _ in range(3)]
    mo = Motion(
        [Sum(a, b) for a, b in zip(ref, lag, strict=True)],
        [Smooth(rng, 4), Smooth(rng, 4), Sum(yaw_ref, Smooth(rng, 2))],
        rng,
        0.5,
    )
    mcase(
        "seq-trajectory-tracking",
        "80 steps; setpoint moves on a smooth path with velocity/acceleration feed-forward",
        seq(
            80,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    POS,
                    [f(t) for f in ref],
                    [f.d(t) for f in ref],
                    [f.dd(t) for f in ref],
                    attitude=(0, 0, yaw_ref(t)),
                ),
                3.8,
            ),
        ),
        seed=202,
    )

    rng = random.Random(203)
    sx, sy, sz = Smooth(rng, 40, 2, 8), Smooth(rng, 40, 2, 8), Smooth(rng, 20, 2, 8)
    rr, rp = Smooth(rng, 30, 1, 5), Smooth(rng, 30, 1, 5)
    mcase(
        "seq-rate-derivative",
        "60 steps; gyro and rate setpoints vary fast: the kd_omega_rp derivative term",
        seq(
            60,
            lambda i, t: (
                state(p0, gyro=(sx(t), sy(t), sz(t))),
                setpoint(POS, p0, attitude_rate=(rr(t), rp(t), 0)),
                3.9,
            ),
        ),
        seed=203,
    )
    mcase(
        "seq-first-tick-derivative",
        "20 steps; constant gyro (20,-15,5): derivative kick on the first executed step only",
        seq(20, lambda i, t: (state(p0, gyro=(20, -15, 5)), setpoint(POS, p0), 3.9)),
    )

    rng = random.Random(205)
    yaw_state = Sum(Ramp(160, 55), Smooth(rng, 2))
    mo = Motion([Const(c) for c in p0], [Smooth(rng, 2), Smooth(rng, 2), yaw_state], rng, 0.5)
    mcase(
        "seq-yaw-velocity",
        "60 steps; yaw velocity mode 60 deg/s, state yaw turns through 180",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS_YAWRATE, p0, attitude_rate=(0, 0, 60)), 3.9)),
        seed=205,
    )

    rng = random.Random(206)
    spr, spp = Smooth(rng, 15, 0.5, 2), Smooth(rng, 15, 0.5, 2)
    thr = Sum(Const(38000), Smooth(rng, 4000, 0.5, 2))
    mo = Motion(
        [Const(c) for c in p0], [Smooth(rng, 10), Smooth(rng, 10), Smooth(rng, 20)], rng, 1.0
    )
    mcase(
        "seq-manual-attitude",
        "60 steps; manual attitude mode with moving roll/pitch/thrust",
        seq(
            60,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    MANUAL,
                    p0,
                    attitude=(spr(t), spp(t), 0),
                    attitude_rate=(0, 0, 20),
                    thrust=thr(t),
                ),
                3.9,
            ),
        ),
        seed=206,
    )

    def cut(i, t):
        below = 24 <= i < 32
        return (state(p0), setpoint(POS, add(p0, (0.3, -0.2, -1.5 if below else 0.25))), 3.9)

    mcase(
        "seq-thrust-cut-reset",
        "60 steps; integrals build, setpoint 1.5 m below for steps 24-31 (thrust<=0 reset), back",
        seq(60, cut),
    )

    mcase(
        "seq-position-integral-saturation",
        "60 steps; constant errors with ki_xy/ki_z 2 and i_range_xy/z 0.02/0.01",
        seq(60, lambda i, t: (state(p0), setpoint(POS, add(p0, (0.5, -0.4, 0.3))), 3.9)),
        params={
            "ctrlMel.ki_xy": 2.0,
            "ctrlMel.i_range_xy": 0.02,
            "ctrlMel.ki_z": 2.0,
            "ctrlMel.i_range_z": 0.01,
        },
    )
    mcase(
        "seq-attitude-integral-saturation",
        "80 steps; small roll/yaw errors with ki_m_xy 20000, ki_m_z 50000, small i_range_m",
        seq(80, lambda i, t: (state(p0, rpy=(1.5, -1.0, 2.0)), setpoint(POS, p0), 3.9)),
        params={
            "ctrlMel.ki_m_xy": 20000.0,
            "ctrlMel.i_range_m_xy": 0.003,
            "ctrlMel.ki_m_z": 50000.0,
            "ctrlMel.i_range_m_z": 0.005,
        },
    )

    rng = random.Random(210)
    mo = Motion(
        [Sum(Const(c), Smooth(rng, 0.2)) for c in p0],
        [Smooth(rng, 6), Smooth(rng, 6), Smooth(rng, 10)],
        rng,
        1.0,
    )
    mcase(
        "seq-params-gains",
        "40 steps; path with changed gains",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, p0), 3.9)),
        params={
            "ctrlMel.kp_xy": 0.8,
            "ctrlMel.kd_xy": 0.3,
            "ctrlMel.kp_z": 2.0,
            "ctrlMel.kR_xy": 50000.0,
            "ctrlMel.kw_xy": 15000.0,
            "ctrlMel.kR_z": 40000.0,
            "ctrlMel.kd_omega_rp": 100.0,
        },
        seed=210,
    )
    rng = random.Random(211)
    mo = Motion(
        [Sum(Const(c), Smooth(rng, 0.05)) for c in p0],
        [Smooth(rng, 2), Smooth(rng, 2), Smooth(rng, 2)],
        rng,
        0.5,
    )
    mcase(
        "seq-params-mass",
        "30 steps; mass 0.035 kg, massThrust 120000",
        seq(30, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0.1, 0, 0.1))), 3.9)),
        params={"ctrlMel.mass": 0.035, "ctrlMel.massThrust": 120000.0},
        seed=211,
    )

    rng = random.Random(212)
    mo = Motion(
        [Sum(Const(c), Smooth(rng, 0.05)) for c in p0],
        [Smooth(rng, 3), Smooth(rng, 3), Smooth(rng, 3)],
        rng,
        0.5,
    )
    mcase(
        "seq-odd-start",
        "40 steps from step 1: odd steps return, control_t persists",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0.2, 0.1, 0))), 3.9), start=1),
        seed=212,
    )

    rng = random.Random(213)
    mo = Motion([Const(c) for c in p0], [Smooth(rng, 2), Smooth(rng, 2), Ramp(170, 400)], rng, 0.5)
    mcase(
        "seq-yaw-abs-wrap",
        "40 steps; state yaw turns from 170 through 180, setpoint yaw 180",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, p0, attitude=(0, 0, 180)), 3.9)),
        seed=213,
    )

    rng = random.Random(214)
    mo = Motion(
        [Sum(Const(c), Smooth(rng, 0.05)) for c in p0],
        [Smooth(rng, 3), Smooth(rng, 3), Smooth(rng, 3)],
        rng,
        0.5,
    )
    mcase(
        "seq-voltage-sag",
        "40 steps; supply voltage from 4.2 down to 1.95 V (last below 2 V)",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0, 0, 0.3))), 4.2 - 2.25 * i / 39)),
        seed=214,
    )
    return cases


def pid_cases():
    cases = []
    p0 = (0.5, 0.2, 1.0)

    def add(p, d):
        return tuple(a + b for a, b in zip(p, d, strict=True))

    def pcase(name, desc, ticks, params=None, seed=None):
        c = {
            "name": "pid/" + name,
            "controller": "pid",
            "description": desc,
            "params": params or {},
            "ticks": ticks,
        }
        if seed is not None:
            c["seed"] = seed
        cases.append(c)

    def near(rng, base, pos_amp=0.02, att_amp=1.0, yaw=0.0, noise=0.5):
        return Motion(
            [Sum(Const(c), Smooth(rng, pos_amp)) for c in base],
            [Smooth(rng, att_amp), Smooth(rng, att_amp), Sum(as_fn(yaw), Smooth(rng, att_amp))],
            rng,
            noise,
        )

    def toward(rng, start, target, tau=0.3, yaw=0.0, att_amp=2.0, noise=0.5):
        return Motion(
            [
                Sum(Approach(s, g, tau), Smooth(rng, 0.01))
                for s, g in zip(start, target, strict=True)
            ],
            [Smooth(rng, att_amp), Smooth(rng, att_amp), Sum(as_fn(yaw), Smooth(rng, 1.0))],
            rng,
            noise,
        )

    rng = random.Random(301)
    mo = near(rng, p0)
    pcase(
        "hover-steady",
        "60 steps at the setpoint with small noise",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, p0), 3.9)),
        seed=301,
    )
    rng = random.Random(302)
    mo = near(rng, p0, 0.08, 4.0, 0.0, 2.0)
    pcase(
        "hover-smooth-path",
        "200 steps; fixed setpoint, state on a smooth random path",
        seq(200, lambda i, t: (mo.at(t), setpoint(POS, p0), 3.9)),
        seed=302,
    )
    for name, d, yaw, n, seed in (
        ("pos-step-x", (1.0, 0, 0), 0.0, 100, 303),
        ("pos-step-y-yaw60", (0, -0.5, 0), 60.0, 80, 304),
        ("pos-step-z", (0, 0, 0.3), 0.0, 80, 305),
        ("pos-step-xyz-yaw135", (0.4, 0.3, -0.2), 135.0, 80, 306),
    ):
        rng = random.Random(seed)
        mo = toward(rng, p0, add(p0, d), 0.4, yaw)

        def step_fn(i, t, mo=mo, d=d, yaw=yaw):
            return mo.at(t), setpoint(POS, add(p0, d), attitude=(0, 0, yaw)), 3.9

        pcase(
            name,
            f"{n} steps; position setpoint step {d} m, yaw {yaw} deg",
            seq(n, step_fn),
            seed=seed,
        )
    for name, body, seed in (
        ("velocity-world-yaw45", False, 307),
        ("velocity-body-yaw45", True, 308),
    ):
        rng = random.Random(seed)
        mo = near(rng, p0, 0.02, 1.0, 45.0)

        def vel_fn(i, t, mo=mo, body=body):
            sp = setpoint(VEL_ALL, p0, velocity=(0.5, 0.2, 0.1), velocity_body=body)
            return mo.at(t), sp, 3.9

        pcase(
            name,
            "60 steps; mode x/y/z velocity (0.5,0.2,0.1) m/s, "
            f"velocity_body {str(body).lower()}, yaw 45",
            seq(60, vel_fn),
            seed=seed,
        )
    rng = random.Random(309)
    mo = near(rng, p0, 0.02, 1.0, Ramp(-20, 25), 0.5)
    pcase(
        "hover-setpoint-style",
        "80 steps; x/y body velocity, z abs, yaw velocity 30 deg/s",
        seq(
            80,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    HOVER,
                    add(p0, (0, 0, 0.1)),
                    velocity=(0.3, -0.2, 0),
                    attitude_rate=(0, 0, 30),
                    velocity_body=True,
                ),
                3.9,
            ),
        ),
        seed=309,
    )
    rng = random.Random(310)
    mo = toward(rng, p0, p0, 0.5, Approach(0, 90, 0.3))
    pcase(
        "yaw-abs-step",
        "60 steps; absolute yaw setpoint 90 from 0",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, p0, attitude=(0, 0, 90)), 3.9)),
        seed=310,
    )
    rng = random.Random(311)
    mo = near(rng, p0, 0.01, 1.0, Ramp(10, 50), 0.5)
    pcase(
        "yaw-velocity",
        "80 steps; yaw velocity mode 60 deg/s, state yaw lags at 50 deg/s",
        seq(80, lambda i, t: (mo.at(t), setpoint(POS_YAWRATE, p0, attitude_rate=(0, 0, 60)), 3.9)),
        seed=311,
    )
    rng = random.Random(312)
    mo = near(rng, p0, 0.01, 1.0, Ramp(170, 90), 0.5)
    pcase(
        "yaw-velocity-wrap",
        "100 steps; yaw velocity 150 deg/s, desired and state yaw cross 180",
        seq(
            100, lambda i, t: (mo.at(t), setpoint(POS_YAWRATE, p0, attitude_rate=(0, 0, 150)), 3.9)
        ),
        seed=312,
    )
    rng = random.Random(313)
    mo = near(rng, p0, 0.01, 1.0, Ramp(178, 120), 0.5)
    pcase(
        "yaw-abs-wrap",
        "60 steps; state yaw 178 turning through 180, absolute setpoint -176",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, p0, attitude=(0, 0, -176)), 3.9)),
        seed=313,
    )
    rng = random.Random(314)
    mo = near(rng, p0, 0.01, 1.0, -100.0, 0.5)
    pcase(
        "quat-yaw",
        "40 steps; mode.yaw disabled, mode.quat abs with yaw -120",
        seq(
            40,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    mode(x=ABS, y=ABS, z=ABS, quat=ABS), p0, quat=quat_from_rpy_deg(3, -2, -120)
                ),
                3.9,
            ),
        ),
        seed=314,
    )
    rng = random.Random(315)
    mo = near(rng, p0, 0.02, 3.0, 15.0, 1.0)
    pcase(
        "attitude-alt-hold",
        "60 steps; mode x/y disabled: roll/pitch abs (5,-3), z abs",
        seq(
            60,
            lambda i, t: (
                mo.at(t),
                setpoint(ATT_ALT, add(p0, (0, 0, 0.1)), attitude=(5, -3, 15)),
                3.9,
            ),
        ),
        seed=315,
    )
    rng = random.Random(316)
    mo = near(rng, p0, 0.02, 5.0, Ramp(0, 20), 2.0)
    spr, spp = Smooth(rng, 10, 0.5, 2), Smooth(rng, 10, 0.5, 2)
    pcase(
        "manual-rpyt",
        "60 steps; mode.z disabled thrust 38000, roll/pitch abs moving, yaw velocity 20",
        seq(
            60,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    MANUAL, p0, attitude=(spr(t), spp(t), 0), attitude_rate=(0, 0, 20), thrust=38000
                ),
                3.9,
            ),
        ),
        seed=316,
    )
    rng = random.Random(317)
    mo = near(rng, p0, 0.02, 3.0, 0.0, 3.0)
    pcase(
        "rate-mode",
        "40 steps; roll/pitch rate mode (30,-20) deg/s, thrust 40000",
        seq(
            40,
            lambda i, t: (
                mo.at(t),
                setpoint(RATE, p0, attitude_rate=(30, -20, 10), thrust=40000),
                3.9,
            ),
        ),
        seed=317,
    )
    pcase(
        "rate-int16-saturation",
        "20 steps; rate setpoints (800,-800) deg/s: rate outputs saturate",
        seq(
            20,
            lambda i, t: (
                state(p0),
                setpoint(RATE, p0, attitude_rate=(800, -800, 400), thrust=40000),
                3.9,
            ),
        ),
    )
    rng = random.Random(319)
    mo = near(rng, p0, 0.01, 1.0, 30.0, 0.5)
    pcase(
        "rp-limit-and-velmax",
        "40 steps; position error (5,-4) m: velocity max and 20 deg roll/pitch limit",
        seq(
            40,
            lambda i, t: (mo.at(t), setpoint(POS, add(p0, (5, -4, 0)), attitude=(0, 0, 30)), 3.9),
        ),
        seed=319,
    )
    rng = random.Random(320)
    mo = near(rng, p0, 0.01, 1.0, 0.0, 0.5)
    pcase(
        "z-velmax",
        "40 steps; z setpoint 3 m above: z velocity limit 1.1 m/s",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0, 0, 3))), 3.9)),
        seed=320,
    )
    pcase(
        "thrust-max",
        "30 steps; z velocity setpoint 3 m/s, state falling 1 m/s: thrust 65535",
        seq(
            30,
            lambda i, t: (
                state(p0, vel=(0, 0, -1)),
                setpoint(VEL_ALL, p0, velocity=(0, 0, 3)),
                3.9,
            ),
        ),
    )
    pcase(
        "thrust-min",
        "30 steps; z setpoint 2 m below: thrust held at thrustMin 20000",
        seq(30, lambda i, t: (state(p0), setpoint(POS, add(p0, (0, 0, -2))), 3.9)),
    )
    rng = random.Random(323)
    mo = near(rng, p0, 0.03, 2.0, 20.0, 1.0)
    pcase(
        "mode-change-midway",
        "100 steps; position mode, then velocity mode from step 50 (reinitialise)",
        seq(
            100,
            lambda i, t: (
                mo.at(t),
                setpoint(POS, add(p0, (0.3, 0, 0)), attitude=(0, 0, 20))
                if i < 50
                else setpoint(HOVER, p0, velocity=(0.2, 0.1, 0), attitude_rate=(0, 0, 10)),
                3.9,
            ),
        ),
        seed=323,
    )
    rng = random.Random(324)
    mo = near(rng, p0, 0.01, 3.0, 5.0, 2.0)
    pcase(
        "thrust-zero-reset",
        "70 steps; manual thrust 38000, 0 for steps 30-39 (reset), 38000 again",
        seq(
            70,
            lambda i, t: (
                mo.at(t),
                setpoint(
                    MANUAL,
                    p0,
                    attitude=(4, -2, 0),
                    attitude_rate=(0, 0, 15),
                    thrust=0 if 30 <= i < 40 else 38000,
                ),
                3.9,
            ),
        ),
        seed=324,
    )
    rng = random.Random(325)
    mo = near(rng, p0, 0.1, 4.0, 0.0, 3.0)
    pcase(
        "d-filters",
        "250 steps; smooth random path with position/velocity kd set: the lpf2p D filters",
        seq(250, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0.1, -0.1, 0.05))), 3.9)),
        params={
            "velCtlPid.vxKd": 0.5,
            "velCtlPid.vyKd": 0.5,
            "velCtlPid.vzKd": 0.3,
            "posCtlPid.xKd": 0.4,
            "posCtlPid.yKd": 0.4,
            "posCtlPid.zKd": 0.2,
        },
        seed=325,
    )

    def integ(i, t):
        big = i < 170
        st = state(p0, rpy=(0, 60, 0))  # legacy attitude.pitch = -60
        sp = setpoint(
            mode(roll=VEL, pitch=ABS, yaw=VEL),
            p0,
            attitude=(0, 60 if big else -55, 0),
            attitude_rate=(1000 if big else 10, 0, 0),
            thrust=40000,
        )
        return st, sp, 3.9

    pcase(
        "integral-limits",
        "200 steps; roll rate error 1000 deg/s and pitch error 120 deg "
        "until step 170 (rate and attitude integrals hit 33.3 and 20), then small errors",
        seq(200, integ),
    )
    rng = random.Random(327)
    mo = toward(rng, p0, add(p0, (0.5, 0.3, 0.2)), 0.5, 10.0)
    pcase(
        "params-xkp-thrustbase-rollkp",
        "80 steps; posCtlPid.xKp 3, thrustBase 40000, pid_rate.roll_kp 300",
        seq(
            80,
            lambda i, t: (
                mo.at(t),
                setpoint(POS, add(p0, (0.5, 0.3, 0.2)), attitude=(0, 0, 10)),
                3.9,
            ),
        ),
        params={"posCtlPid.xKp": 3.0, "posCtlPid.thrustBase": 40000, "pid_rate.roll_kp": 300.0},
        seed=327,
    )
    rng = random.Random(328)
    mo = near(rng, p0, 0.01, 1.0, 0.0, 0.5)
    pcase(
        "params-limits",
        "60 steps; rLimit/pLimit 10, xVelMax 0.5, zVelMax 0.3 (floored at 0.5), thrustMin 25000",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (3, -3, 2 if i < 30 else -2))), 3.9)),
        params={
            "posCtlPid.rLimit": 10.0,
            "posCtlPid.pLimit": 10.0,
            "posCtlPid.xVelMax": 0.5,
            "posCtlPid.zVelMax": 0.3,
            "posCtlPid.thrustMin": 25000,
        },
        seed=328,
    )
    rng = random.Random(329)
    mo = near(rng, p0, 0.01, 1.0, 0.0, 0.5)
    pcase(
        "yaw-max-delta",
        "60 steps; pid_attitude.yawMaxDelta 20, yaw velocity 200 deg/s, still state",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS_YAWRATE, p0, attitude_rate=(0, 0, 200)), 3.9)),
        params={"pid_attitude.yawMaxDelta": 20.0},
        seed=329,
    )
    rng = random.Random(330)
    mo = near(rng, p0, 0.02, 1.0, 0.0, 0.5)
    pcase(
        "start-at-step-1",
        "60 steps from step 1, as the stabilizer counts: odd first step",
        seq(60, lambda i, t: (mo.at(t), setpoint(POS, add(p0, (0.2, 0, 0))), 3.9), start=1),
        seed=330,
    )
    pcase(
        "all-modes-disabled",
        "40 steps; every mode disabled (no first-tick reinitialise), thrust 30000, state rolled",
        seq(
            40,
            lambda i, t: (
                state(p0, rpy=(5, -3, 40), gyro=(2, 1, 0)),
                setpoint(mode(), p0, attitude=(0, 0, 0), thrust=30000),
                3.9,
            ),
        ),
    )
    rng = random.Random(332)
    mo = near(rng, p0, 0.02, 3.0, 0.0, 5.0)
    pcase(
        "filter-enable-params-after-init",
        "40 steps; pid_rate.rateFiltEn and pid_attitude.attFiltEn set to 1 after init",
        seq(40, lambda i, t: (mo.at(t), setpoint(POS, p0), 3.9)),
        params={"pid_rate.rateFiltEn": 1, "pid_attitude.attFiltEn": 1},
        seed=332,
    )
    rng = random.Random(333)
    mo = near(rng, p0, 0.02, 2.0, 0.0, 1.0)
    pcase(
        "vbat-sweep",
        "50 steps; hover with the supply voltage swept 4.2 -> 3.0 V",
        seq(50, lambda i, t: (mo.at(t), setpoint(POS, p0), 4.2 - 1.2 * i / 49)),
        seed=333,
    )
    return cases


def power_cases():
    cases = []

    def p(name, desc, ticks):
        cases.append(
            {"name": "power/" + name, "controller": "power", "description": desc, "ticks": ticks}
        )

    p(
        "hover-voltages",
        "thrust 36000, no torque, at 4.2, 3.9, 3.7, 3.2, 2.5, 2.0, 1.99, 1.9 V",
        [(36000, 0, 0, 0, v) for v in (4.2, 3.9, 3.7, 3.2, 2.5, 2.0, 1.99, 1.9)],
    )
    p(
        "normal",
        "moderate torques",
        [
            (36000, 1200, -800, 300, 3.9),
            (40000, -2500, 1500, -1000, 3.8),
            (30000, 500, 500, 500, 4.0),
        ],
    )
    p(
        "odd-roll-pitch",
        "odd and small roll/pitch: int16 truncation of x/2",
        [
            (30000, 1001, -999, 0, 3.9),
            (30000, -1, 1, 0, 3.9),
            (30000, 3, -3, 7, 3.9),
            (30000, 32767, -32767, 0, 3.9),
            (30000, -32768, 32767, -32768, 3.9),
        ],
    )
    p(
        "negative-motors",
        "torques larger than thrust: negative uncapped motors",
        [(1000, 20000, 0, 0, 3.9), (5000, -3000, 9000, 4000, 3.9), (0, 0, 0, -5000, 3.9)],
    )
    p(
        "over-65535",
        "uncapped motors above 65535; the cap acts on the compensated values (all four "
        "lowered by the excess of the highest) only where those exceed 65535",
        [
            (60000, 0, 20000, 5000, 3.9),
            (65535, 0, 32767, 32767, 3.9),
            (65535, 20000, -20000, 10000, 3.5),
            (50000, 0, 0, 0, 3.2),
            (60000, 8000, -6000, 3000, 3.0),
            (55000, 30000, 0, 0, 2.6),
        ],
    )
    p(
        "below-thrust-min",
        "per-motor thrust below THRUST_MIN after scaling: 0",
        [
            (5000, 0, 0, 0, 3.9),
            (6999, 0, 0, 0, 3.9),
            (7000, 0, 0, 0, 3.9),
            (7001, 0, 0, 0, 3.9),
            (8000, 4000, 0, 0, 3.9),
        ],
    )
    p(
        "thrust-zero",
        "thrust 0 with and without torques",
        [(0, 0, 0, 0, 3.9), (0, 100, 100, 100, 3.9)],
    )
    p(
        "fractional-thrust",
        "fractional float thrust: truncation to int32",
        [(36000.75, 0, 0, 0, 3.9), (36000.25, 3, 5, -1, 3.9), (123.5, 0, 0, 0, 3.9)],
    )
    p(
        "full-thrust",
        "thrust 65535 at several voltages",
        [(65535, 0, 0, 0, v) for v in (4.2, 3.7, 3.0)],
    )
    p(
        "low-voltage-2.0",
        "just above and below the 2 V sanity limit",
        [
            (30000, 1000, 1000, 1000, 2.0),
            (30000, 1000, 1000, 1000, 2.01),
            (30000, 1000, 1000, 1000, 1.999),
        ],
    )
    for k in range(12):
        seed = 400 + k
        rng = random.Random(seed)
        ticks = []
        for _ in range(8):
            thrust = r(rng.uniform(0, 65535), 2)
            ticks.append(
                (
                    thrust,
                    int(rng.uniform(-32767, 32767)),
                    int(rng.uniform(-32767, 32767)),
                    int(rng.uniform(-32767, 32767)) // (4 if k % 2 else 1),
                    r(rng.uniform(2.8, 4.3), 3),
                )
            )
        cases.append(
            {
                "name": f"power/random-seed{seed}",
                "controller": "power",
                "description": f"8 random control_t values and voltages (seed {seed})",
                "seed": seed,
                "ticks": ticks,
            }
        )
    return cases


# ------------------------------------------------------------------- main


def dump(doc):
    """JSON with one tick per line."""
    head = {k: v for k, v in doc.items() if k != "cases"}
    out = ["{"]
    for k, v in head.items():
        out.append(" {}: {},".format(json.dumps(k), json.dumps(v, separators=(", ", ": "))))
    out.append(' "cases": [')
    for ci, c in enumerate(doc["cases"]):
        meta = {k: v for k, v in c.items() if k != "ticks"}
        m = json.dumps(meta, separators=(", ", ": "))
        out.append("  " + m[:-1] + ', "ticks": [')
        for ti, t in enumerate(c["ticks"]):
            out.append(
                "   "
                + json.dumps(t, separators=(",", ":"))
                + ("," if ti + 1 < len(c["ticks"]) else "")
            )
        out.append("  ]}" + ("," if ci + 1 < len(doc["cases"]) else ""))
    out.append(" ]")
    out.append("}")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--harness", required=True, help="the built firmware harness")
    ap.add_argument("--commit", required=True, help="the firmware commit it was built from")
    ap.add_argument("--out", required=True, help="the table (JSON) to write")
    args = ap.parse_args()

    consts, config, build, defaults = harness_info(args.harness)
    cflags_file = Path(args.harness).with_name("cflags.txt")
    build["compiler"] = "gcc {}, {}".format(build.get("compiler", "?"), platform.machine())
    build["autoconf"] = (
        "generated by the firmware's own scripts/kconfig from configs/cf2_defconfig "
        "(make cf2_defconfig; make silentoldconfig)"
    )
    if cflags_file.exists():
        build["cflags"] = cflags_file.read_text().strip()

    def cf(k):
        return num(float(consts[k]))

    constants = {
        "ATTITUDE_RATE": int(consts["ATTITUDE_RATE"]),
        "POSITION_RATE": int(consts["POSITION_RATE"]),
        "RATE_MAIN_LOOP": int(consts["RATE_MAIN_LOOP"]),
        "THRUST_MAX": cf("THRUST_MAX"),
        "THRUST_MIN": cf("THRUST_MIN"),
        "VMOTOR2THRUST": [cf(f"VMOTOR2THRUST{i}") for i in range(4)],
        "THRUST2TORQUE": cf("THRUST2TORQUE"),
        "CF_MASS": cf("CF_MASS"),
        "ARM_LENGTH": cf("ARM_LENGTH"),
        "GRAVITY_MAGNITUDE": cf("GRAVITY_MAGNITUDE"),
        "IDLE_THRUST": int(consts["IDLE_THRUST"]),
        "stab_mode_t": {
            "modeDisable": int(consts["modeDisable"]),
            "modeAbs": int(consts["modeAbs"]),
            "modeVelocity": int(consts["modeVelocity"]),
        },
        "controlModeLegacy": int(consts["controlModeLegacy"]),
    }
    cases = []
    for c in mellinger_cases() + pid_cases():
        c = dict(c)
        c["ticks"] = run_controller_case(args.harness, c)
        cases.append(c)
    for c in power_cases():
        c = dict(c)
        c["ticks"] = run_power_case(args.harness, c)
        cases.append(c)
    for c in cases:
        if "params" in c:
            c["params"] = {
                k: (num(v) if isinstance(v, float) else v) for k, v in c["params"].items()
            }
    names = [c["name"] for c in cases]
    assert len(names) == len(set(names))
    doc = {
        "firmware": {
            "repository": "bitcraze/crazyflie-firmware",
            "commit": args.commit,
            "config": config,
            "build": build,
        },
        "constants": constants,
        "param_defaults": defaults,
        "generator": "tools/firmware_table/make_table.py",
        "cases": cases,
    }
    Path(args.out).write_text(dump(doc))
    counts: dict[str, int] = {}
    for c in cases:
        counts[c["controller"]] = counts.get(c["controller"], 0) + 1
    print(args.out, counts, sum(len(c["ticks"]) for c in cases), "ticks")


if __name__ == "__main__":
    main()
