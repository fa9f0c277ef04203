"""Benchmark of the flight recorder's cost to the flight loop.

The same simulated flight (the held-out scene's first episode, the shipped model) is
flown in real time, as on hardware, alternately without and with a flight log, in one
process. A tick's latency is the host time of its work (state, checks, decision,
setpoint, observer), without the wait for the next tick.

- ``loop_p99_ms_off`` / ``loop_p99_ms_recording``: the median over the flights of each
  flight's 99th-percentile tick latency;
- ``loop_median_ms_off`` / ``loop_median_ms_recording``: the same for the median;
- ``recording_over_off_p99``: the ratio of the two p99 figures;
- ``log_mb_per_min``: the log's size per minute of flight.
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from flight.sim_profile import load_sim_profile
from sim.episode_runner import FlightLogRequest, run_episode
from sim.episode_sampler import draw_episodes
from sim.policies import make_sim_policy
from sim.scene_files import load_scene

PAIRS = 4
SCENE = "novel_0"


def run() -> dict[str, float]:
    """Fly ``PAIRS`` pairs of flights (off, recording) and compare their tick latency."""
    profile = load_sim_profile()
    scene = load_scene(SCENE)
    (episode,) = draw_episodes(profile, [SCENE], 1, 0)
    figures: dict[str, list[float]] = {"off": [], "recording": []}
    medians: dict[str, list[float]] = {"off": [], "recording": []}
    sizes_mb_per_min = []
    with tempfile.TemporaryDirectory() as folder:
        for pair in range(PAIRS):
            for mode in ("off", "recording"):
                path = Path(folder) / f"flight-{pair}.mcap"
                log = FlightLogRequest(path) if mode == "recording" else None
                policy = make_sim_policy("learned", profile, scene, 0)
                outcome, result = run_episode(
                    profile,
                    scene,
                    episode.start_m,
                    episode.goal_m,
                    policy,
                    episode.start_yaw_rad,
                    log=log,
                    real_time=True,
                )
                figures[mode].append(result.timing.stage_p99_ms["tick"])
                medians[mode].append(result.timing.stage_median_ms["tick"])
                if log is not None:
                    sizes_mb_per_min.append(path.stat().st_size / 1e6 / (outcome.time_s / 60))
    off, recording = statistics.median(figures["off"]), statistics.median(figures["recording"])
    return {
        "loop_p99_ms_off": off,
        "loop_p99_ms_recording": recording,
        "recording_over_off_p99": recording / off,
        "loop_median_ms_off": statistics.median(medians["off"]),
        "loop_median_ms_recording": statistics.median(medians["recording"]),
        "log_mb_per_min": statistics.median(sizes_mb_per_min),
        "flights": 2.0 * PAIRS,
    }
