"""Aggregating evaluation episodes into the paper's table: rates, intervals, breakdowns."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

Z_95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if trials == 0:
        return (0.0, 1.0)
    rate = successes / trials
    denominator = 1 + z * z / trials
    centre = (rate + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def _rates(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    successes = sum(bool(r["success"]) for r in rows)
    reached = [r for r in rows if r["success"]]
    ratios = [r["path_length_m"] / r["geodesic_m"] for r in reached if r["geodesic_m"] > 0]
    return {
        "episodes": n,
        "success_rate": successes / n if n else 0.0,
        "collision_rate": sum(bool(r["collided"]) for r in rows) / n if n else 0.0,
        "timeout_rate": sum(r["outcome"] == "timeout" for r in rows) / n if n else 0.0,
        "failsafe_rate": sum(r["outcome"] in ("landed", "holding") for r in rows) / n if n else 0.0,
        "ci95": list(wilson_interval(successes, n)),
        "mean_time_to_goal_s": sum(r["time_s"] for r in reached) / len(reached)
        if reached
        else None,
        "path_over_geodesic": sum(ratios) / len(ratios) if ratios else None,
    }


def summarise(policy: str, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The evaluation report: overall rates, by category, by scene, and every episode."""

    def grouped(key: str) -> dict[str, dict[str, Any]]:
        names = sorted({str(r[key]) for r in rows})
        return {name: _rates([r for r in rows if r[key] == name]) for name in names}

    return {
        "policy": policy,
        **_rates(rows),
        "by_category": grouped("category"),
        "by_scene": grouped("scene"),
        "episodes_detail": list(rows),
    }


def format_table(report: dict[str, Any]) -> str:
    """The report as a plain-text table."""

    def line(label: str, stats: dict[str, Any]) -> str:
        low, high = stats["ci95"]
        time_s = stats["mean_time_to_goal_s"]
        ratio = stats["path_over_geodesic"]
        return (
            f"{label:<22}{stats['episodes']:>6}{100 * stats['success_rate']:>9.1f}"
            f"{f'[{100 * low:.0f}, {100 * high:.0f}]':>12}{100 * stats['collision_rate']:>9.1f}"
            f"{100 * stats['timeout_rate']:>9.1f}"
            f"{'-' if time_s is None else f'{time_s:.1f}':>9}"
            f"{'-' if ratio is None else f'{ratio:.2f}':>9}"
        )

    header = (
        f"{'policy ' + report['policy']:<22}{'n':>6}{'success%':>9}{'95% CI':>12}"
        f"{'collide%':>9}{'timeout%':>9}{'time s':>9}{'path/geo':>9}"
    )
    lines = [header, "-" * len(header), line("all", report)]
    for group in ("by_category", "by_scene"):
        lines.append(f"{group.replace('_', ' ')}:")
        lines += [line(f"  {name}", stats) for name, stats in report[group].items()]
    return "\n".join(lines)
