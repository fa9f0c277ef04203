"""Clocks and the paced loop that owns timing, per-stage latency and overruns."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from flight.interfaces import Clock


class WallClock:
    """The host's monotonic clock; used on hardware and by the real-time SITL."""

    def now_s(self) -> float:
        """Seconds from ``time.monotonic``."""
        return time.monotonic()

    def sleep_until_s(self, deadline_s: float) -> None:
        """Sleep until the deadline (returns at once if it is past)."""
        remaining_s = deadline_s - time.monotonic()
        if remaining_s > 0:
            time.sleep(remaining_s)


@dataclass(frozen=True)
class TimingReport:
    """Timing of a paced loop.

    Attributes:
        ticks: number of ticks run.
        rate_hz: achieved tick rate on the loop's clock.
        gap_max_ms: largest interval between consecutive ticks.
        gap_p99_ms: 99th percentile of the tick intervals.
        overruns: ticks that started later than one period after their deadline.
        stage_median_ms: median wall-clock latency of each named stage.
        stage_max_ms: largest wall-clock latency of each named stage.
        stage_p99_ms: 99th percentile of each named stage's latency.
    """

    ticks: int
    rate_hz: float
    gap_max_ms: float
    gap_p99_ms: float
    overruns: int
    stage_median_ms: dict[str, float]
    stage_max_ms: dict[str, float]
    stage_p99_ms: dict[str, float]


class Pacer:
    """Runs ticks at a fixed rate on a :class:`Clock` and measures them.

    Deadlines are absolute (``start + k / rate``) so a late tick does not shift the
    ones after it. Stage latencies are measured on the host's wall clock, because
    that is what costs real time on hardware even when the flight clock is simulated.
    """

    def __init__(self, clock: Clock, rate_hz: float) -> None:
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self._clock = clock
        self.period_s = 1.0 / rate_hz
        self._start_s: float | None = None
        self._index = 0
        self._tick_times_s: list[float] = []
        self._overruns = 0
        self._stages: dict[str, list[float]] = defaultdict(list)
        self._window_start = (0, 0)
        self._window_stages: dict[str, int] = {}

    def next_tick(self) -> float:
        """Wait for the next tick's deadline and return the flight-clock time."""
        if self._start_s is None:
            self._start_s = self._clock.now_s()
        deadline_s = self._start_s + self._index * self.period_s
        self._clock.sleep_until_s(deadline_s)
        now_s = self._clock.now_s()
        if now_s - deadline_s > self.period_s:
            self._overruns += 1
            self._index = int((now_s - self._start_s) / self.period_s)
        self._index += 1
        self._tick_times_s.append(now_s)
        return now_s

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the enclosed block as stage ``name``."""
        start_ns = time.perf_counter_ns()
        try:
            yield
        finally:
            self._stages[name].append((time.perf_counter_ns() - start_ns) / 1e6)

    def report(self) -> TimingReport:
        """The timing measured so far."""
        return _report(self._tick_times_s, self._overruns, self._stages)

    def window_report(self) -> TimingReport:
        """The timing since the previous call (or the start): for periodic logging."""
        ticks, overruns = self._window_start
        start = max(ticks - 1, 0)  # the gap into the window's first tick counts
        stages = {
            name: values[self._window_stages.get(name, 0) :]
            for name, values in self._stages.items()
        }
        report = _report(self._tick_times_s[start:], self._overruns - overruns, stages)
        self._window_start = (len(self._tick_times_s), self._overruns)
        self._window_stages = {name: len(values) for name, values in self._stages.items()}
        return report


def _report(
    tick_times_s: list[float], overruns: int, stages: dict[str, list[float]]
) -> TimingReport:
    times = np.asarray(tick_times_s)
    gaps_ms = np.diff(times) * 1e3 if len(times) > 1 else np.zeros(1)
    span_s = times[-1] - times[0] if len(times) > 1 else 0.0
    stages = {name: values for name, values in stages.items() if values}
    return TimingReport(
        ticks=len(times),
        rate_hz=float((len(times) - 1) / span_s) if span_s > 0 else 0.0,
        gap_max_ms=float(gaps_ms.max()),
        gap_p99_ms=float(np.percentile(gaps_ms, 99)),
        overruns=overruns,
        stage_median_ms={k: float(np.median(v)) for k, v in stages.items()},
        stage_max_ms={k: float(np.max(v)) for k, v in stages.items()},
        stage_p99_ms={k: float(np.percentile(v, 99)) for k, v in stages.items()},
    )
