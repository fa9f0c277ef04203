"""``python -m tools.preflight``: the checks before take-off, without taking off.

The same checks ``python -m flight.fly`` runs before it arms, and the steps before them
(the profile, the model, the perception worker, the camera, mocap, the link, the
estimator), as a table: check, PASS or FAIL, why. Nothing arms the vehicle and no
setpoint is sent: it connects, sets the estimator and the controller, resets the
estimator and reads. Exit code 0 only if every check passes, else 1.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flight.cli import ArgumentParser, write_json
from flight.config import ConfigError
from flight.crazyflie import keep_cflib_logs
from flight.fly import DEFAULT_CONFIG, POLICIES, HardwareFlight, StartError
from flight.hardware_profile import FlightProfile, load_flight_profile
from flight.preflight import CheckResult, format_table


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = ArgumentParser(prog="python -m tools.preflight", description=__doc__)
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="flight profile YAML")
    parser.add_argument(
        "--goal",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="the goal to check against the geofence, world frame, metres",
    )
    parser.add_argument("--uri", help="Crazyflie URI (overrides radio.uri)")
    parser.add_argument("--model", type=Path, help="model file (overrides perception.model)")
    parser.add_argument(
        "--policy", default="learned", choices=POLICIES, help="who proposes the waypoints"
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the checks as JSON")
    return parser.parse_args(argv)


def model_check(path: Path | None) -> CheckResult:
    """The model file loads (the shipped one when ``path`` is None)."""
    from perception.files import SHIPPED_MODEL, file_sha256
    from perception.model import load_model

    path = Path(path or SHIPPED_MODEL)
    try:
        load_model(path)
    except (FileNotFoundError, ValueError) as error:
        return CheckResult("model", False, str(error))
    return CheckResult("model", True, f"{path} (sha256 {file_sha256(path)[:12]})")


def run(args: argparse.Namespace) -> list[CheckResult]:
    """Every check that can run, in order."""
    try:
        profile: FlightProfile = load_flight_profile(args.config)
    except ConfigError as error:
        return [CheckResult("config", False, str(error))]
    results = [CheckResult("config", True, str(args.config))]
    profile = profile.with_uri(args.uri)
    policy = args.policy
    model = profile.model_path(args.model)
    if policy == "learned":
        results.append(model_check(model))
        if not results[-1].passed:
            policy = "direct"  # the other checks still run, without the network
    goal = (float(args.goal[0]), float(args.goal[1]), float(args.goal[2])) if args.goal else None
    if goal is not None and not all(math.isfinite(v) for v in goal):
        return [*results, CheckResult("goal", False, f"--goal must be finite, got {list(goal)}")]
    keep_cflib_logs(debug=False)
    try:
        flight = HardwareFlight(profile, policy, model)
    except StartError as error:
        return [*results, CheckResult(error.check, False, error.detail)]
    with flight.stack:
        checks = flight.preflight(goal)
    return results + checks


def main(argv: list[str] | None = None) -> int:
    """Print the table; exit 0 only if every check passed."""
    args = parse_args(argv)
    results = run(args)
    print(format_table(results))
    passed = all(result.passed for result in results)
    print(
        "preflight: "
        + (
            "all passed"
            if passed
            else "FAILED: " + ", ".join(result.name for result in results if not result.passed)
        )
    )
    if args.json:
        rows = [{"check": r.name, "passed": r.passed, "detail": r.detail} for r in results]
        write_json(args.json, {"passed": passed, "checks": rows})
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
