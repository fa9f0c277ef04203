"""Benchmark ``ray_overhead``: flights on Ray against the local process pool.

The same ``FLIGHTS`` cheap flights (``tools.evaluate``, the ``direct`` policy in the
``room`` scene, seed 0) are flown ``REPEATS`` times each way, alternately, by
``WORKERS`` workers: on the local spawn pool, and with ``--ray local`` (one Ray started
here with ``WORKERS`` CPUs, before the timing). A run's time is the whole evaluation's
wall time: the pool's start (process spawn and imports) is in every pool run, while
Ray's worker processes stay up from one run to the next (each run initialises them
again on its first task, without new processes).

- ``pool_s_per_100_flights`` / ``ray_s_per_100_flights``: the median run time per 100
  flights;
- ``ray_over_pool``: the ratio of the two;
- ``ray_start_s``: the time ``ray.init`` took to start the local Ray.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

from flight.sim_profile import load_sim_profile
from sim.batch import LOCAL_RAY, require_ray
from sim.episode_sampler import draw_episodes
from tools.evaluate import evaluate

FLIGHTS = 100
REPEATS = 3
WORKERS = 2
SCENE = "room"
POLICY = "direct"


def _timed_evaluation_s(folder: Path, ray_address: str | None) -> float:
    started_s = time.perf_counter()
    results = folder / "e.episodes.jsonl"
    report = evaluate(POLICY, [SCENE], FLIGHTS, 0, WORKERS, results, ray_address=ray_address)
    elapsed_s = time.perf_counter() - started_s
    if report["episodes"] != FLIGHTS:
        raise RuntimeError(f"{report['episodes']} of {FLIGHTS} flights were flown")
    return elapsed_s


def ray_overhead() -> dict[str, float]:
    """Time ``REPEATS`` evaluations of ``FLIGHTS`` flights on the pool and on Ray."""
    ray = require_ray()
    draw_episodes(load_sim_profile(), [SCENE], FLIGHTS, 0)  # drawn once, cached on disk
    started_s = time.perf_counter()
    ray.init(num_cpus=WORKERS)
    ray_start_s = time.perf_counter() - started_s
    times_s: dict[str, list[float]] = {"pool": [], "ray": []}
    try:
        with tempfile.TemporaryDirectory() as folder:
            for repeat in range(REPEATS):
                for mode, address in (("pool", None), ("ray", LOCAL_RAY)):
                    run_folder = Path(folder) / f"{mode}-{repeat}"
                    times_s[mode].append(_timed_evaluation_s(run_folder, address))
    finally:
        ray.shutdown()
    pool_s = statistics.median(times_s["pool"]) * 100 / FLIGHTS
    ray_s = statistics.median(times_s["ray"]) * 100 / FLIGHTS
    return {
        "pool_s_per_100_flights": pool_s,
        "ray_s_per_100_flights": ray_s,
        "ray_over_pool": ray_s / pool_s,
        "ray_start_s": ray_start_s,
        "flights": float(FLIGHTS),
        "repeats": float(REPEATS),
    }
