"""``python -m tools.paired A.json B.json``: two evaluation reports of the same episodes,
compared episode by episode.

Both reports must hold the same episodes (scene, start, goal, in order: the same
``--scenes``, ``--episodes`` and ``--seed``). Prints each success rate, their difference,
the discordant pairs (episodes only one of them flies) and the exact two-sided McNemar
p-value of those pairs; ``--json PATH`` writes the same.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from flight.cli import ArgumentParser


class UnpairedReportsError(ValueError):
    """The two reports do not hold the same episodes."""


def compare(first: dict[str, Any], second: dict[str, Any]) -> dict[str, Any]:
    """Success rates and discordant pairs of two reports of the same episodes.

    Raises:
        UnpairedReportsError: different episodes, or a report without per-episode rows.
    """
    if "episodes_detail" not in first or "episodes_detail" not in second:
        raise UnpairedReportsError("a report has no episodes_detail (tools.evaluate --json)")
    rows = [first["episodes_detail"], second["episodes_detail"]]
    if len(rows[0]) != len(rows[1]):
        raise UnpairedReportsError(f"{len(rows[0])} episodes against {len(rows[1])}")
    for index, (a, b) in enumerate(zip(rows[0], rows[1], strict=True)):
        if (a["scene"], a["start_m"], a["goal_m"]) != (b["scene"], b["start_m"], b["goal_m"]):
            raise UnpairedReportsError(
                f"episode {index} differs: {a['scene']} {a['start_m']} -> {a['goal_m']} against "
                f"{b['scene']} {b['start_m']} -> {b['goal_m']} (the same --scenes, --episodes "
                "and --seed give the same episodes)"
            )
    only_first = sum(a["success"] and not b["success"] for a, b in zip(*rows, strict=True))
    only_second = sum(b["success"] and not a["success"] for a, b in zip(*rows, strict=True))
    n = len(rows[0])
    rates = [sum(row["success"] for row in episodes) / n for episodes in rows]
    return {
        "episodes": n,
        "success_rate_first": rates[0],
        "success_rate_second": rates[1],
        "difference": rates[1] - rates[0],
        "only_first": only_first,
        "only_second": only_second,
        "mcnemar_p": mcnemar_p(only_first, only_second),
    }


def mcnemar_p(only_first: int, only_second: int) -> float:
    """Exact two-sided McNemar p-value: the binomial test of the discordant pairs at 1/2."""
    n = only_first + only_second
    if n == 0:
        return 1.0
    k = min(only_first, only_second)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def main(argv: list[str] | None = None) -> int:
    """Compare two reports and print the result."""
    parser = ArgumentParser(prog="python -m tools.paired", description=__doc__)
    parser.add_argument("first", type=Path, help="an evaluation report (tools.evaluate --json)")
    parser.add_argument("second", type=Path, help="another of the same episodes")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the comparison")
    args = parser.parse_args(argv)
    try:
        reports = [json.loads(path.read_text()) for path in (args.first, args.second)]
        result = compare(*reports)
    except (OSError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    result |= {"first": str(args.first), "second": str(args.second)}
    print(
        f"{result['episodes']} episodes: {result['success_rate_first']:.1%} -> "
        f"{result['success_rate_second']:.1%} ({result['difference']:+.1%}); only the first "
        f"flies {result['only_first']}, only the second {result['only_second']} "
        f"(McNemar p = {result['mcnemar_p']:.3g})"
    )
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
