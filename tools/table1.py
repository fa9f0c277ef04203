"""``python -m tools.table1 REPORT.json ...``: evaluation reports as the paper's Table 1.

One Markdown row per report (as written by ``tools.evaluate --json``): policy, scenes,
success rate with its 95 % interval (unfiltered: every episode counts), the success rate
over the episodes the expert solves (filtered, as the paper's table, whose expert has
100 %: shown where an expert report over the same episodes is among the reports),
collision and timeout rates, and success by category. ``--json PATH`` also writes the
rows with the paper's figures beside them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from flight.cli import ArgumentParser, write_json
from sim.episode_sampler import CATEGORIES

PAPER_SUCCESS = {"expert": 1.00, "learned train": 0.93, "learned novel": 0.76}


def episode_key(record: dict[str, Any]) -> tuple[str, int, int]:
    """What names an episode across reports: scene, seed and index."""
    return record["scene"], int(record["seed"]), int(record["index"])


def episode_keys(report: dict[str, Any]) -> set[tuple[str, int, int]]:
    """The episodes a report flew."""
    return {episode_key(record) for record in report["episodes_detail"]}


def filtered(report: dict[str, Any], expert: dict[str, Any]) -> dict[str, Any] | None:
    """The success over the episodes ``expert`` solves, if both flew the same episodes."""
    records = {episode_key(record): record for record in report["episodes_detail"]}
    solved = {episode_key(r) for r in expert["episodes_detail"] if r["success"]}
    if episode_keys(expert) != set(records) or not solved:
        return None
    successes = sum(bool(records[key]["success"]) for key in solved)
    return {"episodes": len(solved), "success_rate": successes / len(solved)}


def table_row(report: dict[str, Any], expert: dict[str, Any] | None = None) -> dict[str, Any]:
    """The figures of one report that the table shows; filtered by ``expert``'s successes."""
    scenes = sorted(report["by_scene"])
    return {
        "policy": report["policy"],
        "scenes": scenes,
        "episodes": report["episodes"],
        "success_rate": report["success_rate"],
        "ci95": report["ci95"],
        "filtered": None if expert is None else filtered(report, expert),
        "collision_rate": report["collision_rate"],
        "timeout_rate": report["timeout_rate"],
        "by_category": {
            name: report["by_category"][name]["success_rate"]
            for name in CATEGORIES
            if name in report["by_category"]
        },
        "model_sha256": report.get("model_sha256"),
    }


def read_report(path: Path) -> dict[str, Any]:
    """A ``tools.evaluate`` report, checked for the figures the table takes from it.

    Raises:
        OSError, ValueError, KeyError, TypeError: it cannot be read or lacks a figure.
    """
    report = json.loads(path.read_text())
    table_row(report)
    episode_keys(report)
    return report


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    header = ["policy", "scenes", "episodes", "success", "95 % CI", "expert-solved"]
    header += ["collisions", "timeouts"]
    header += list(CATEGORIES)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        low, high = row["ci95"]
        cells = [
            row["policy"],
            ", ".join(row["scenes"]),
            str(row["episodes"]),
            f"{100 * row['success_rate']:.1f} %",
            f"{100 * low:.0f}-{100 * high:.0f}",
            _filtered_cell(row.get("filtered")),
            f"{100 * row['collision_rate']:.1f} %",
            f"{100 * row['timeout_rate']:.1f} %",
        ]
        cells += [
            f"{100 * row['by_category'][name]:.0f} %" if name in row["by_category"] else "-"
            for name in CATEGORIES
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _filtered_cell(figures: dict[str, Any] | None) -> str:
    if figures is None:
        return "-"
    return f"{100 * figures['success_rate']:.1f} % of {figures['episodes']}"


def main(argv: list[str] | None = None) -> int:
    """Print the table; exit 2 when a report cannot be read."""
    parser = ArgumentParser(prog="python -m tools.table1", description=__doc__)
    parser.add_argument("reports", nargs="+", type=Path, help="tools.evaluate JSON reports")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    reports = []
    for path in args.reports:
        try:
            reports.append(read_report(path))
        except (OSError, ValueError, KeyError, TypeError) as error:
            print(f"error: {path}: not a tools.evaluate report ({error})", file=sys.stderr)
            return 2
    experts = [report for report in reports if report["policy"] == "expert"]
    rows = []
    for report in reports:
        same = [expert for expert in experts if episode_keys(expert) == episode_keys(report)]
        rows.append(table_row(report, same[0] if same else None))
    print(markdown(rows))
    if args.json:
        write_json(args.json, {"rows": rows, "paper": PAPER_SUCCESS})
    return 0


if __name__ == "__main__":
    sys.exit(main())
