"""``python -m tools.table1 REPORT.json ...``: evaluation reports as the paper's Table 1.

One Markdown row per report (as written by ``tools.evaluate --json``): policy, scenes,
success rate with its 95 % interval, collision and timeout rates, and success by
category. ``--json PATH`` also writes the rows with the paper's figures beside them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from flight.cli import write_json
from sim.episodes import CATEGORIES

PAPER_SUCCESS = {"expert": 1.00, "learned train": 0.93, "learned novel": 0.76}


def table_row(report: dict[str, Any]) -> dict[str, Any]:
    """The figures of one report that the table shows."""
    scenes = sorted(report["by_scene"])
    return {
        "policy": report["policy"],
        "scenes": scenes,
        "episodes": report["episodes"],
        "success_rate": report["success_rate"],
        "ci95": report["ci95"],
        "collision_rate": report["collision_rate"],
        "timeout_rate": report["timeout_rate"],
        "by_category": {
            name: report["by_category"][name]["success_rate"]
            for name in CATEGORIES
            if name in report["by_category"]
        },
        "model_sha256": report.get("model_sha256"),
    }


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    header = ["policy", "scenes", "episodes", "success", "95 % CI", "collisions", "timeouts"]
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
            f"{100 * row['collision_rate']:.1f} %",
            f"{100 * row['timeout_rate']:.1f} %",
        ]
        cells += [
            f"{100 * row['by_category'][name]:.0f} %" if name in row["by_category"] else "-"
            for name in CATEGORIES
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the table; exit 2 when a report cannot be read."""
    parser = argparse.ArgumentParser(prog="python -m tools.table1", description=__doc__)
    parser.add_argument("reports", nargs="+", type=Path, help="tools.evaluate JSON reports")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the rows as JSON")
    args = parser.parse_args(argv)
    rows = []
    for path in args.reports:
        try:
            rows.append(table_row(json.loads(path.read_text())))
        except (OSError, ValueError, KeyError) as error:
            print(f"error: {path}: not a tools.evaluate report ({error})", file=sys.stderr)
            return 2
    print(markdown(rows))
    if args.json:
        write_json(args.json, {"rows": rows, "paper": PAPER_SUCCESS})
    return 0


if __name__ == "__main__":
    sys.exit(main())
