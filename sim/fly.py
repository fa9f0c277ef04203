"""``python -m sim.fly``: fly one simulated flight to a goal and report the outcome."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from flight.config import ConfigError
from flight.policies import POLICY_NAMES, make_policy
from sim.episode import run_episode
from sim.profile import DEFAULT_PROFILE, load_sim_profile
from sim.scene import load_scene
from sim.world import StartBlockedError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of ``sim.fly``."""
    parser = argparse.ArgumentParser(prog="python -m sim.fly", description=__doc__)
    parser.add_argument(
        "--start",
        nargs=3,
        type=float,
        default=[0.0, 0.0, 1.0],
        metavar=("X", "Y", "Z"),
        help="start position in m (hovering)",
    )
    parser.add_argument(
        "--goal",
        nargs=3,
        type=float,
        default=[2.0, 1.0, 1.0],
        metavar=("X", "Y", "Z"),
        help="goal position in m",
    )
    parser.add_argument(
        "--yaw", type=float, default=0.0, metavar="DEG", help="start heading in degrees"
    )
    parser.add_argument("--scene", default="empty", help="scene name or YAML path")
    parser.add_argument("--policy", default="direct", choices=POLICY_NAMES)
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the episode (recorded; the sim has no random choices yet)",
    )
    parser.add_argument(
        "--config", type=Path, default=DEFAULT_PROFILE, help="simulation profile YAML"
    )
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the outcome as JSON")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the flight; exit 0 on success, 1 on failure, 2 on bad input."""
    args = parse_args(argv)
    for flag in ("start", "goal"):
        if not np.all(np.isfinite(getattr(args, flag))):
            print(f"error: --{flag} must be three finite numbers", file=sys.stderr)
            return 2
    if args.gui and not os.environ.get("DISPLAY"):
        print("error: --gui needs a display (DISPLAY is not set)", file=sys.stderr)
        return 2
    try:
        profile = load_sim_profile(args.config)
        scene = load_scene(args.scene)
        policy = make_policy(args.policy, profile.direct_max_step_m)
        outcome, _ = run_episode(
            profile, scene, args.start, args.goal, policy, np.radians(args.yaw), gui=args.gui
        )
    except (ConfigError, StartBlockedError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    record = {**outcome.to_dict(), "seed": args.seed}
    print(
        f"{'SUCCESS' if outcome.success else 'FAILURE'}: {outcome.outcome} in "
        f"{outcome.time_s:.2f} s simulated ({outcome.wall_time_s:.2f} s wall), "
        f"final distance {outcome.final_distance_m:.3f} m, path {outcome.path_length_m:.2f} m, "
        f"{outcome.replans} replans, min clearance "
        f"{'n/a' if outcome.min_clearance_m is None else f'{outcome.min_clearance_m:.2f} m'}"
        f" [{outcome.policy} in {outcome.scene}]"
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=2) + "\n")
    return 0 if outcome.success else 1


if __name__ == "__main__":
    sys.exit(main())
