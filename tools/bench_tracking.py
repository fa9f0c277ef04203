"""Closed-loop tracking of the onboard controllers on fixed reference trajectories, this
tree against a baseline revision (``git worktree``, as ``tools.bench datagen``).

Each controller flies, from a hover at (0, 0, 1) m on the vehicle of ``configs/sim.yaml``:
a 5 s hover; a 0.5 m step in x and one in z (4 s each); and a min-snap tour of a
2 m square with a 0.5 m climb and a 90 degree turn at every corner (the heading along
the leg), one rest-to-rest segment per leg as the navigation loop flies them
(``segment_end: rest``), timed for a peak speed of 0.5, 1.0 and 1.5 m/s.
Full-state setpoints are streamed at 100 Hz as ``flight.fly`` streams them. A figure is
the RMS and the largest distance between the vehicle and the reference over the
manoeuvre (for steps, the step's setpoint). This tree flies every simulated firmware
controller, with the firmware's defaults and with the vehicle file's ``firmware_params``
(its mass), as ``flight.fly`` sets them; the baseline flies what it has.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from tools.worktree import ROOT, checked_out

SCRIPT = r"""
import inspect, json, math, sys
import numpy as np
from flight.types import FlatState, FullStateSetpoint
from planning.flatness import setpoint_from_flat
from planning.minsnap import EndCondition, plan_segment
from sim.physics import Physics
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from sim.vehicle_params import load_vehicle

profile = load_sim_profile(DEFAULT_PROFILE)
vehicle = load_vehicle(profile.vehicle)
START = np.array([0.0, 0.0, 1.0])
CORNERS = [(2.0, 0.0, 1.0), (2.0, 2.0, 1.5), (0.0, 2.0, 1.5), (0.0, 0.0, 1.0)]
STREAM_S = 0.01
PEAK_PER_MEAN_SPEED = 35.0 / 16.0  # a rest-to-rest min-snap segment's peak over mean speed

def tour(speed_mps):
    plans, state, yaw = [], FlatState.at_rest(START, 0.0), 0.0
    previous = START
    for index, corner in enumerate(CORNERS):
        corner = np.array(corner)
        leg = corner - previous
        yaw = math.atan2(leg[1], leg[0])
        duration_s = PEAK_PER_MEAN_SPEED * float(np.linalg.norm(leg)) / speed_mps
        plan = plan_segment(state, np.append(corner, yaw), duration_s, EndCondition.REST)
        plans.append(plan)
        state = plan.sample(plan.duration_s)
        previous = corner
    return plans

def reference(plans):
    def sample(t):
        for plan in plans:
            if t <= plan.duration_s:
                return plan.sample(t)
            t -= plan.duration_s
        return plans[-1].sample(plans[-1].duration_s)
    return sum(p.duration_s for p in plans), sample

PHYSICS_HZ = float(sys.argv[1]) if len(sys.argv) > 1 else profile.physics_hz

def fly(kwargs, manoeuvre):
    with Physics(vehicle, PHYSICS_HZ, **kwargs) as physics:
        physics.restart(START, 0.0)
        hold = FullStateSetpoint.hover(START)
        physics.commander.set_setpoint(hold, 0.0)
        for _ in range(200):  # settle, streaming as the loop does
            physics.commander.set_setpoint(hold, physics.time_s)
            physics.step_for(STREAM_S)
        errors = []
        if manoeuvre.startswith("step"):
            axis = "xyz".index(manoeuvre[-1])
            target = START.copy(); target[axis] += 0.5
            duration, wanted = 4.0, (lambda t: target)
            setpoint = lambda t: FullStateSetpoint.hover(target)
        elif manoeuvre == "hover":
            duration, wanted, setpoint = 5.0, (lambda t: START), (lambda t: hold)
        else:
            duration, sample = reference(tour(float(manoeuvre.split("-")[1])))
            wanted = lambda t: sample(t).position_m
            setpoint = lambda t: setpoint_from_flat(sample(t))
        start_s = physics.time_s
        steps_per_stream = round(STREAM_S * physics.physics_hz)
        for k in range(round((duration + 1.0) * physics.physics_hz)):
            t = physics.time_s - start_s
            if k % steps_per_stream == 0:
                physics.commander.set_setpoint(setpoint(min(t, duration)), physics.time_s)
            physics.step()
            error = physics.state().position_m - wanted(min(t, duration))
            errors.append(float(np.linalg.norm(error)))
        errors = np.array(errors)
        return {"rms_m": float(np.sqrt(np.mean(errors ** 2))), "max_m": float(errors.max())}

manoeuvres = ["hover", "step-x", "step-z", "tour-0.5", "tour-1.0", "tour-1.5"]
variants = {"default": {}}
parameters = inspect.signature(Physics).parameters
if "controller" in parameters:
    variants = {}
    for controller in ("pid", "mellinger"):
        variants[f"{controller}"] = {"controller": controller, "firmware_params": {}}
        variants[f"{controller}+vehicle"] = {"controller": controller}
rows = {name: {m: fly(kwargs, m) for m in manoeuvres} for name, kwargs in variants.items()}
print(json.dumps(rows))
"""


def run(baseline: str = "cb8d59c", current: str = "", physics_hz: str = "") -> dict[str, float]:
    """Tracking RMS and max (m) per controller and manoeuvre, this tree and ``baseline``.

    Args:
        baseline: a git revision of this repository (default: the last one with the
            project's own geometric controller and 0.14 s motors).
        current: a revision to measure instead of the working tree.
        physics_hz: fly this tree's controllers at this physics rate instead of the
            profile's (the baseline keeps its own).
    """
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="bench-tracking-") as folder:
        revisions = {"baseline": baseline, **({"current": current} if current else {})}
        with checked_out(revisions, Path(folder)) as checkouts:
            for tree_name, tree in ({"current": ROOT} | checkouts).items():
                rate = [physics_hz] if physics_hz and tree_name == "current" else []
                done = subprocess.run(
                    [sys.executable, "-c", SCRIPT, *rate], cwd=tree, capture_output=True, text=True
                )
                if done.returncode:
                    raise RuntimeError(f"{tree_name} ({tree}): {done.stderr.strip()[-2000:]}")
                rows = json.loads(done.stdout.strip().splitlines()[-1])
                for variant, manoeuvres in rows.items():
                    for manoeuvre, errors in manoeuvres.items():
                        for figure, value in errors.items():
                            figures[f"{tree_name}/{variant}/{manoeuvre}/{figure}"] = value
    return figures
