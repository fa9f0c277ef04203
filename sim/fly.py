"""``python -m sim.fly``: fly one simulated flight to a goal and report the outcome."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

from flight.cli import ArgumentParser, write_json
from flight.config import ConfigError
from flight.faults import IN_PROCESS_FAULTS, parse_fault
from flight.sim_profile import (
    DEFAULT_PROFILE,
    SimProfile,
    add_camera_argument,
    load_sim_profile,
    with_camera,
)
from flightlog.provenance import flight_metadata
from sim.episode_runner import FlightLogRequest, run_episode
from sim.episode_sampler import draw_episodes
from sim.policies import SIM_POLICY_NAMES, make_sim_policy
from sim.scene import Scene
from sim.scene_files import load_scene
from sim.world import StartBlockedError

DEFAULT_START_M = (0.0, 0.0, 1.0)
DEFAULT_GOAL_M = (2.0, 1.0, 1.0)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of ``sim.fly``."""
    parser = ArgumentParser(prog="python -m sim.fly", description=__doc__)
    xyz = ("X", "Y", "Z")
    parser.add_argument(
        "--start",
        nargs=3,
        type=float,
        metavar=xyz,
        help="start position in m (hovering); with --goal",
    )
    parser.add_argument(
        "--goal",
        nargs=3,
        type=float,
        metavar=xyz,
        help="goal position in m; without --start and --goal an episode is "
        "drawn from the scene with --seed (empty scene: 0 0 1 to 2 1 1)",
    )
    parser.add_argument(
        "--yaw",
        type=float,
        metavar="DEG",
        help="start heading in degrees (default 0, or the drawn episode's)",
    )
    parser.add_argument(
        "--scene", default="novel_0", help="scene name or YAML path (default: the held-out scene)"
    )
    parser.add_argument(
        "--policy",
        default="learned",
        choices=SIM_POLICY_NAMES,
        help="who proposes the waypoints (default: the shipped network)",
    )
    parser.add_argument(
        "--model", type=Path, metavar="PATH", help="model file of the learned policy"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the drawn episode and of the policy's random choices",
    )
    parser.add_argument(
        "--config", type=Path, default=DEFAULT_PROFILE, help="simulation profile YAML"
    )
    parser.add_argument(
        "--trajectory",
        choices=("stream", "upload"),
        help="how plans reach the vehicle (default: the profile's): stream setpoints, or "
        "upload each plan to the high-level commander as flight.fly does by default",
    )
    add_camera_argument(parser)
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window")
    parser.add_argument(
        "--real-time",
        action="store_true",
        help="keep pace with the wall clock, as on hardware (default: as fast as it runs)",
    )
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND[:KEY=VALUE,...]",
        help="inject a fault (repeatable): "
        + ", ".join(IN_PROCESS_FAULTS)
        + "; keys at=S (start, simulated s), ms=MS (length; default: to the end) and the "
        "kind's own: mocap-jump dx,dy,dz (m), battery-low volts",
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the outcome as JSON")
    parser.add_argument(
        "--log", type=Path, metavar="PATH", help="record the flight to this MCAP file"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the flight; exit 0 on success, 1 on failure, 2 on bad input."""
    args = parse_args(argv)
    if (args.start is None) != (args.goal is None):
        print("error: give both --start and --goal, or neither", file=sys.stderr)
        return 2
    for flag in ("start", "goal"):
        value = getattr(args, flag)
        if value is not None and not np.all(np.isfinite(value)):
            print(f"error: --{flag} must be three finite numbers", file=sys.stderr)
            return 2
    if args.gui and not os.environ.get("DISPLAY"):
        print("error: --gui needs a display (DISPLAY is not set)", file=sys.stderr)
        return 2
    try:
        faults = [parse_fault(spec) for spec in args.fault]
        profile = load_sim_profile(args.config)
        if args.trajectory is not None:
            profile = dataclasses.replace(profile, trajectory=args.trajectory)
        profile = with_camera(profile, args.camera)
        scene = load_scene(args.scene)
        start, goal, yaw_rad = _start_and_goal(args, profile, scene)
        policy = make_sim_policy(args.policy, profile, scene, args.seed, args.model)
        extra = {"seed": args.seed, "start": start, "goal": goal}
        log = None
        if args.log is not None:
            metadata = flight_metadata(args.config, args.policy, args.model, args.seed)
            log = FlightLogRequest(args.log, metadata, extra)
        outcome, _ = run_episode(
            profile,
            scene,
            start,
            goal,
            policy,
            yaw_rad,
            gui=args.gui,
            log=log,
            real_time=args.real_time,
            faults=faults,
        )
    except (ConfigError, FileNotFoundError, StartBlockedError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    record = {**outcome.to_dict(), **extra}
    print(
        f"{'SUCCESS' if outcome.success else 'FAILURE'}: {outcome.outcome} in "
        f"{outcome.time_s:.2f} s simulated ({outcome.wall_time_s:.2f} s wall), "
        f"final distance {outcome.final_distance_m:.3f} m, path {outcome.path_length_m:.2f} m, "
        f"{outcome.replans} replans, min clearance "
        f"{'n/a' if outcome.min_clearance_m is None else f'{outcome.min_clearance_m:.2f} m'}"
        f" [{outcome.policy} in {outcome.scene}]"
    )
    for event in outcome.events:
        print(f"  {event['t_s']:7.2f} s  {event['kind']}: {event['detail']}")
    if args.json:
        write_json(args.json, record)
    return 0 if outcome.success else 1


def _start_and_goal(
    args: argparse.Namespace, profile: SimProfile, scene: Scene
) -> tuple[list[float], list[float], float]:
    """The flight's start, goal and start yaw: given, drawn from the scene, or the default."""
    yaw_rad = float(np.radians(args.yaw or 0.0))
    if args.start is not None:
        return list(args.start), list(args.goal), yaw_rad
    if not (scene.obstacles() or scene.assets):
        return list(DEFAULT_START_M), list(DEFAULT_GOAL_M), yaw_rad
    (episode,) = draw_episodes(profile, [args.scene], 1, args.seed)
    print(f"episode: {episode.category} from {episode.start_m} to {episode.goal_m}")
    yaw_rad = episode.start_yaw_rad if args.yaw is None else yaw_rad
    return list(episode.start_m), list(episode.goal_m), yaw_rad


if __name__ == "__main__":
    sys.exit(main())
