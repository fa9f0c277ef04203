"""Benchmark of the in-process sim: physics real-time factor and camera frame time.

Run it as ``python -m tools.bench sim``.
"""

from __future__ import annotations

import statistics
import time

from flight.sim_profile import load_sim_profile
from flight.types import FullStateSetpoint
from sim.physics import Physics
from sim.scene_files import load_scene
from sim.vehicle_params import load_vehicle
from sim.world import SimWorld

SETPOINT_PERIOD_S = 0.01
"""The setpoint stream's period, as the flight loop streams them (100 Hz)."""
RUNS = 3


def physics_real_time_factor(seconds: float = 10.0) -> float:
    """Simulated seconds per wall-clock second of a hover with the controller in the loop.

    One Crazyflie at the default physics rate, a hover setpoint streamed at 100 Hz, no
    camera. The median of a few runs.

    Args:
        seconds: simulated duration of each run (s).

    Raises:
        ValueError: ``seconds`` is not positive.
    """
    if not seconds > 0.0:
        raise ValueError(f"seconds must be positive, got {seconds}")
    params = load_vehicle("cf21")
    factors = []
    for _ in range(RUNS):
        with Physics(params) as physics:
            start_m = (0.0, 0.0, 1.0)
            physics.reset(start_m, hovering=True)
            setpoint = FullStateSetpoint.hover(start_m)
            ticks = round(seconds / SETPOINT_PERIOD_S)
            wall_start_s = time.perf_counter()
            for _ in range(ticks):
                physics.commander.set_setpoint(setpoint, physics.time_s)
                physics.step_for(SETPOINT_PERIOD_S)
            wall_s = time.perf_counter() - wall_start_s
            factors.append(physics.time_s / wall_s)
    return statistics.median(factors)


def camera_ms(frames: int = 30) -> float:
    """Median milliseconds to render one camera frame in the ``room`` scene, at the sim
    profile's resolution (``configs/sim.yaml``: the network's 128 x 128)."""
    profile = load_sim_profile()
    with SimWorld(profile, load_scene("room"), (0.0, 0.0, 1.0)) as world:
        world.camera.latest()  # warm-up
        times_ms = []
        for _ in range(frames):
            start_ns = time.perf_counter_ns()
            world.camera.latest()
            times_ms.append((time.perf_counter_ns() - start_ns) / 1e6)
    return statistics.median(times_ms)


def run() -> dict[str, float]:
    """The sim benchmark's figures."""
    return {"physics_real_time_factor": physics_real_time_factor(), "camera_ms": camera_ms()}
