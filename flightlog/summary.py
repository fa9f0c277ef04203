"""A flight's summary from its log: how long, how far, how close, how fast, how steady."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from flightlog.messages import LOG_LEVELS
from flightlog.reader import FlightLog

NAVIGATE_EVENT = "navigate"
OUTCOMES = ("reached", "collided", "timeout", "landed")
SPEED_FILTER_SAMPLES = 5
SPEED_WINDOW_S = 0.1
SPEED_GRID_S = 0.02


def poses(
    log: FlightLog, topic: str = "/vehicle/pose"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (N,), positions (N, 3) and quaternions (N, 4) of a pose topic."""
    rows = log.messages(topic)
    times = np.array([row.t_s for row in rows])
    points = np.array([[row.data["pose"]["position"][k] for k in "xyz"] for row in rows])
    quats = np.array([[row.data["pose"]["orientation"][k] for k in "xyzw"] for row in rows])
    return times, points.reshape(-1, 3), quats.reshape(-1, 4)


def positions(log: FlightLog, topic: str = "/vehicle/pose") -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and positions (N, 3) of a pose topic."""
    times, points, _ = poses(log, topic)
    return times, points


def events(log: FlightLog) -> list[dict[str, Any]]:
    """Every event: ``{"t_s", "kind", "level", "detail"}``, times from the recording's start."""
    origin_s = _origin_s(log)
    levels = {value: name for name, value in LOG_LEVELS.items()}
    return [
        {
            "t_s": round(row.t_s - origin_s, 4),
            "kind": row.data["name"],
            "level": levels.get(row.data["level"], "unknown"),
            "detail": row.data["message"],
        }
        for row in log.messages("/events")
    ]


def navigation_span_s(log: FlightLog) -> tuple[float, float]:
    """Flight-clock start and end of navigation: the ``navigate`` event to the outcome
    event (or the last pose of a log cut short)."""
    rows = log.messages("/events")
    starts = [row.t_s for row in rows if row.data["name"] == NAVIGATE_EVENT]
    ends = [row.t_s for row in rows if row.data["name"] in OUTCOMES]
    times, _ = positions(log)
    start_s = starts[0] if starts else (float(times[0]) if len(times) else 0.0)
    end_s = ends[0] if ends else (float(times[-1]) if len(times) else start_s)
    return start_s, end_s


def summarise(log: FlightLog) -> dict[str, Any]:
    """The summary ``tools.replay`` prints and writes with ``--json``."""
    start_s, end_s = navigation_span_s(log)
    times, points = positions(log)
    flown = (times >= start_s - 1e-9) & (times <= end_s + 1e-9)
    path = points[flown]
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1) if len(path) > 1 else np.zeros(0)
    record = _outcome_record(log)
    goal = goal_m(log)
    final_distance = record.get("final_distance_m")
    if final_distance is None and goal is not None and len(path):
        final_distance = float(np.linalg.norm(path[-1] - goal))
    flight_events = events(log)
    moments = {event["kind"]: event["t_s"] for event in reversed(flight_events)}
    navigation_s = start_s - _origin_s(log)  # on the events' clock
    setpoints = np.array([row.t_s for row in log.messages("/setpoint")])
    setpoints = setpoints[(setpoints >= start_s - 1e-9) & (setpoints <= end_s + 1e-9)]
    gaps_ms = np.diff(setpoints) * 1e3
    battery = [row.data["battery_v"] for row in log.messages("/telemetry")]
    return {
        "duration_s": round(end_s - start_s, 4),
        "outcome": record.get("outcome", "incomplete"),
        "success": record.get("success"),
        "distance_flown_m": round(float(steps.sum()), 4),
        "final_distance_m": None if final_distance is None else round(final_distance, 4),
        "min_clearance_m": record.get("min_clearance_m"),
        "max_speed_mps": round(peak_speed_mps(times[flown], path), 4),
        "touchdown_s": _after(moments.get("touchdown"), navigation_s),
        "motors_off_s": _after(moments.get("motors-off"), navigation_s),
        "battery_used_v": round(battery[0] - battery[-1], 4) if battery else None,
        "setpoint_rate_hz": round((len(setpoints) - 1) / (setpoints[-1] - setpoints[0]), 3)
        if len(setpoints) > 1 and setpoints[-1] > setpoints[0]
        else 0.0,
        "setpoint_gap_max_ms": round(float(gaps_ms.max()), 3) if len(gaps_ms) else None,
        "decisions": len(log.messages("/policy")),
        "events": flight_events,
    }


def goal_m(log: FlightLog) -> np.ndarray | None:
    """The flight's goal (3,), from its outcome record or its metadata; None if neither says."""
    goal = _outcome_record(log).get("goal") or json.loads(
        log.metadata.get("goal_m", "null") or "null"
    )
    return None if goal is None else np.asarray(goal, dtype=float)


def peak_speed_mps(times_s: np.ndarray, path_m: np.ndarray) -> float:
    """The highest speed of a flown path: positions median-filtered over
    ``SPEED_FILTER_SAMPLES`` (a pose that jumps for a tick is dropped), then differenced over
    ``SPEED_WINDOW_S`` (not tick to tick, where a late or early stamp reads as a burst)."""
    if len(times_s) < SPEED_FILTER_SAMPLES or times_s[-1] - times_s[0] <= SPEED_WINDOW_S:
        return 0.0
    windows = np.lib.stride_tricks.sliding_window_view(path_m, SPEED_FILTER_SAMPLES, axis=0)
    smooth = np.median(windows, axis=-1)
    middle = times_s[SPEED_FILTER_SAMPLES // 2 : len(times_s) - SPEED_FILTER_SAMPLES // 2]
    starts = np.arange(middle[0], middle[-1] - SPEED_WINDOW_S, SPEED_GRID_S)
    if len(starts) == 0:
        return 0.0

    def at(t_s: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t_s, middle, smooth[:, axis]) for axis in range(3)])

    moved_m = np.linalg.norm(at(starts + SPEED_WINDOW_S) - at(starts), axis=1)
    return float(moved_m.max() / SPEED_WINDOW_S)


def _after(t_s: float | None, origin_s: float) -> float | None:
    return None if t_s is None else round(t_s - origin_s, 3)


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as lines for a terminal."""

    def show(value: Any, unit: str = "") -> str:
        return "n/a" if value is None else f"{value}{unit}"

    lines = [
        f"outcome            {summary['outcome']}",
        f"duration           {show(summary['duration_s'], ' s')}",
        f"distance flown     {show(summary['distance_flown_m'], ' m')}",
        f"final distance     {show(summary['final_distance_m'], ' m')}",
        f"min clearance      {show(summary['min_clearance_m'], ' m')}",
        f"peak speed         {show(summary['max_speed_mps'], ' m/s')}",
        "touchdown          "
        + (
            "none (no landing)"
            if summary["touchdown_s"] is None and summary["motors_off_s"] is None
            else f"{show(summary['touchdown_s'], ' s')} after navigation began"
            f" (motors off {show(summary['motors_off_s'], ' s')})"
        ),
        f"battery used       {show(summary['battery_used_v'], ' V')}",
        f"setpoint rate      {show(summary['setpoint_rate_hz'], ' Hz')}"
        f" (largest gap {show(summary['setpoint_gap_max_ms'], ' ms')})",
        f"decisions          {summary['decisions']}",
        "events:",
    ]
    lines += [
        f"  {event['t_s']:8.3f} s  {event['level']:<7} {event['kind']}: {event['detail']}"
        for event in summary["events"]
    ]
    return "\n".join(lines)


def _outcome_record(log: FlightLog) -> dict[str, Any]:
    rows = log.messages("/outcome")
    return json.loads(rows[-1].data["record_json"]) if rows else {}


def _origin_s(log: FlightLog) -> float:
    return float(log.metadata.get("clock_origin_s", 0.0))
