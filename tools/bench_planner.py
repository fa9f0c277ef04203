"""Benchmark: min-snap closed forms (single and batched) against the stacked linear solve.

Run through ``python -m tools.bench planner [--json PATH]``. Medians of repeated timings
(``time.perf_counter_ns``, after a warm-up), seeded random segments of 1-3 s.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np

from flight.types import FlatState
from planning.minsnap import (
    EndCondition,
    StartStates,
    plan_segment,
    plan_segments,
    solve_segments_linear,
)

BATCH_SIZE = 4096
SEED = 0


def _median_us(function: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time (us) of ``calls`` calls, after a warm-up."""
    function()
    times_us = []
    for _ in range(repeats):
        start_ns = time.perf_counter_ns()
        for _ in range(calls):
            function()
        times_us.append((time.perf_counter_ns() - start_ns) / 1e3 / calls)
    return statistics.median(times_us)


def run() -> dict[str, float]:
    """Time the planners and compare their coefficients.

    Returns:
        ``minsnap_single_us`` (one 4-axis segment by :func:`plan_segment`),
        ``minsnap_batch_us_per_segment`` and ``linear_solve_batch_us_per_segment``
        (4096 segments in one call, divided by 4096), ``speedup`` (their ratio) and
        ``max_abs_error`` (largest coefficient difference, both end conditions).
    """
    rng = np.random.default_rng(SEED)
    n = BATCH_SIZE
    starts = StartStates(
        position_m=rng.uniform(-2.0, 2.0, (n, 3)),
        velocity_mps=rng.normal(0.0, 1.0, (n, 3)),
        acceleration_mps2=rng.normal(0.0, 2.0, (n, 3)),
        jerk_mps3=rng.normal(0.0, 5.0, (n, 3)),
        yaw_rad=rng.uniform(-np.pi, np.pi, n),
        yaw_rate_radps=rng.normal(0.0, 1.0, n),
    )
    waypoints = np.column_stack([rng.uniform(-3.0, 3.0, (n, 3)), rng.uniform(-np.pi, np.pi, n)])
    durations_s = rng.uniform(1.0, 3.0, n)
    single_start = FlatState(
        starts.position_m[0],
        starts.velocity_mps[0],
        starts.acceleration_mps2[0],
        starts.jerk_mps3[0],
        float(starts.yaw_rad[0]),
        float(starts.yaw_rate_radps[0]),
    )
    end = EndCondition.FREE
    single_us = _median_us(
        lambda: plan_segment(single_start, waypoints[0], float(durations_s[0]), end), 200, 25
    )
    batch_us = _median_us(lambda: plan_segments(starts, waypoints, durations_s, end), 1, 25)
    linear_us = _median_us(lambda: solve_segments_linear(starts, waypoints, durations_s, end), 1, 7)
    max_abs_error = max(
        float(
            np.abs(
                plan_segments(starts, waypoints, durations_s, condition)
                - solve_segments_linear(starts, waypoints, durations_s, condition)
            ).max()
        )
        for condition in EndCondition
    )
    return {
        "minsnap_single_us": single_us,
        "minsnap_batch_us_per_segment": batch_us / n,
        "linear_solve_batch_us_per_segment": linear_us / n,
        "speedup": linear_us / batch_us,
        "max_abs_error": max_abs_error,
    }
