"""``python -m tools.sitl_goals``: fly seeded goals through the hardware path, one by one.

Each goal is a ``tools.evaluate`` episode of the scene (drawn with ``--seed``): a fresh
``python -m sim.sitl`` puts the vehicle on the floor below the episode's start, facing its
heading, and ``python -m flight.fly --config CONFIG --goal ...`` flies it there over the
real protocols (cflib, NatNet, the AI-deck's CPX stream as the profile and ``sim.sitl``
serve it), taking off to the profile's height first. An episode whose start has no clear
column to take off in (a table above, an obstacle beside it) is passed over, with why, and
the next one drawn takes its place. After each flight the stand-in's own account says
whether the vehicle touched an obstacle, and when: before the navigation ended (a
collision) or after it, in the landing below where it stopped (on a table under the goal,
say). Results go to ``--out`` as each flight ends, and a second run with the same
arguments flies only the goals still missing.

Exit code: 0 once every goal was flown (whatever the outcomes), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from flight.cli import ArgumentParser, at_least, write_json
from flight.config import ConfigError
from flight.hardware_profile import SITL_PROFILE, load_flight_profile
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from perception.files import SHIPPED_MODEL, file_sha256
from sim.episode_sampler import Episode, draw_episodes
from sim.expert_maps import profile_maps
from sim.scene_files import load_scene
from sim.sitl.bus import ControlClient
from sim.sitl.launch import ROOT, SitlProcess

SITL_PORT = 19870  # sim.sitl's default bus port; its control and frames ports follow
TAKEOFF_CLEARANCE_M = 0.25
"""The least clearance to obstacles along the take-off column, from ``COLUMN_FLOOR_M`` up
to the take-off height (the vehicle's arm plus a margin)."""
COLUMN_FLOOR_M = 0.3  # below it the floor itself is near
COLUMN_POINTS = 12  # clearance samples up the take-off column
DRAW_FACTOR = 3  # episodes drawn per goal asked for, to replace those passed over
FLIGHT_TIMEOUT_S = 240.0
LANDING_GRACE_S = 0.25
"""A contact this long after the navigation's end still counts as a collision (the
stand-in's and flight.fly's clocks start the navigation a step apart)."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = ArgumentParser(prog="python -m tools.sitl_goals", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", default="lab", help="scene name or YAML path (default: lab)")
    parser.add_argument("--goals", type=at_least(1), default=10, help="goals to fly (10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes drawn (0)")
    parser.add_argument(
        "--config", type=Path, default=SITL_PROFILE, help="flight profile (configs/sitl.yaml)"
    )
    parser.add_argument("--model", type=Path, help="model file (default: the profile's)")
    parser.add_argument(
        "--policy",
        choices=("learned", "direct"),
        default="learned",
        help="who proposes the waypoints (flight.fly --policy; default: learned)",
    )
    parser.add_argument(
        "--sitl-port",
        type=int,
        default=SITL_PORT,
        help=f"sim.sitl's bus port; control and frames on the next two (default {SITL_PORT})",
    )
    parser.add_argument("--out", type=Path, required=True, help="report JSON, resumed if there")
    return parser.parse_args(argv)


def takeoff_blocked(clearance_m: np.ndarray) -> str | None:
    """Why a start cannot be a take-off spot, or None: ``clearance_m`` is the obstacle
    clearance along its column, from ``COLUMN_FLOOR_M`` up."""
    least_m = float(clearance_m.min())
    if least_m < TAKEOFF_CLEARANCE_M:
        return f"take-off column clears obstacles by {least_m:.2f} m"
    return None


def goals(
    scene_name: str, count: int, seed: int, takeoff_height_m: float
) -> tuple[list[Episode], list[dict[str, Any]]]:
    """The first ``count`` episodes drawn whose start can be taken off from, and those
    passed over (with why)."""
    profile = load_sim_profile(DEFAULT_PROFILE)
    maps, _ = profile_maps(profile, load_scene(scene_name))
    heights_m = np.linspace(COLUMN_FLOOR_M, takeoff_height_m, COLUMN_POINTS)
    chosen: list[Episode] = []
    passed_over: list[dict[str, Any]] = []
    for episode in draw_episodes(profile, [scene_name], DRAW_FACTOR * count, seed):
        x_m, y_m, _ = episode.start_m
        column = np.column_stack(
            [np.full(COLUMN_POINTS, x_m), np.full(COLUMN_POINTS, y_m), heights_m]
        )
        why = takeoff_blocked(maps.obstacle_distance.sample(column))
        if why is not None:
            passed_over.append({"index": episode.index, "why": why})
        elif len(chosen) < count:
            chosen.append(episode)
    if len(chosen) < count:
        raise ValueError(
            f"--goals {count}: only {len(chosen)} of the {DRAW_FACTOR * count} episodes drawn "
            f"in {scene_name} start where the vehicle can take off"
        )
    return chosen, passed_over


def sitl_ports(bus_port: int) -> list[str]:
    """sim.sitl's flags for its bus, control and frames ports from ``bus_port`` up."""
    names = ("--bus-port", "--control-port", "--frames-port")
    return [word for offset, name in enumerate(names) for word in (name, str(bus_port + offset))]


def fly_goal(args: argparse.Namespace, episode: Episode, folder: Path) -> dict[str, Any]:
    """One flight to ``episode``'s goal through a fresh sim.sitl: its record."""
    x_m, y_m, _ = episode.start_m
    sitl = SitlProcess(
        folder / "sitl.log",
        *("--config", str(args.config), "--scene", args.scene),
        *("--start", str(x_m), str(y_m), "--yaw", str(math.degrees(episode.start_yaw_rad))),
        *("--seed", str(args.seed + episode.index), *sitl_ports(args.sitl_port)),
    )
    command = [
        sys.executable,
        "-m",
        "flight.fly",
        *("--config", str(args.config), "--goal", *map(str, episode.goal_m)),
        *("--json", str(folder / "outcome.json"), "--log", str(folder / "flight.mcap")),
        *(["--model", str(args.model)] if args.model else []),
        *("--policy", args.policy),
    ]
    started_s = time.monotonic()
    try:
        with (folder / "flight.txt").open("w") as output:
            flight = subprocess.run(
                command, cwd=ROOT, stdout=output, stderr=subprocess.STDOUT,
                timeout=FLIGHT_TIMEOUT_S, check=False,
            )  # fmt: skip
        status = ControlClient(f"tcp://127.0.0.1:{args.sitl_port + 1}").request("status")
    finally:
        sitl.stop()
    outcome_path = folder / "outcome.json"
    outcome = json.loads(outcome_path.read_text()) if outcome_path.exists() else {}
    position_m = np.asarray(status["position_m"])
    contact = status["collision"]
    navigation_s = status["navigation_started_s"]
    in_flight = contact is not None and (
        navigation_s is None
        or "time_s" not in outcome
        or contact["time_s"] <= navigation_s + outcome["time_s"] + LANDING_GRACE_S
    )
    return {
        "index": episode.index,
        "category": episode.category,
        "start_m": list(episode.start_m),
        "goal_m": list(episode.goal_m),
        "exit_code": flight.returncode,
        "outcome": outcome.get("outcome", "no outcome written"),
        "reached": bool(outcome.get("success", False)),
        "collided": in_flight,
        "contact": contact,
        "contact_in_landing": contact is not None and not in_flight,
        "landed_from_goal_xy_m": round(
            float(np.linalg.norm(position_m[:2] - np.asarray(episode.goal_m[:2]))), 3
        ),
        "seconds": round(time.monotonic() - started_s, 1),
        "folder": str(folder),
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        profile = load_flight_profile(args.config)
        episodes, passed_over = goals(
            args.scene, args.goals, args.seed, profile.vehicle.takeoff_height_m
        )
    except (ConfigError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    model = profile.model_path(args.model) or SHIPPED_MODEL  # what flight.fly flies
    settings = {
        "scene": args.scene,
        "seed": args.seed,
        "config": str(args.config),
        "config_sha256": file_sha256(args.config),
        "camera": {
            "width_px": profile.camera.width_px,
            "height_px": profile.camera.height_px,
            "sensor": profile.camera.sensor,
        },
        "policy": args.policy,
        "model": str(model),
        "model_sha256": file_sha256(model),
    }
    flights: list[dict[str, Any]] = []
    if args.out.exists():
        previous = json.loads(args.out.read_text())
        if previous.get("settings") != settings:
            print(
                f"error: --out {args.out} was made with other settings; name another",
                file=sys.stderr,
            )
            return 2
        flights = previous["flights"]
    done = {flight["index"] for flight in flights}
    folder = args.out.with_suffix("")
    for number, episode in enumerate(episodes, 1):
        if episode.index in done:
            continue
        flight_folder = folder / f"goal-{episode.index:03d}"
        flight_folder.mkdir(parents=True, exist_ok=True)
        row = fly_goal(args, episode, flight_folder)
        flights = sorted([*flights, row], key=lambda flight: flight["index"])
        report = {
            "settings": settings,
            "goals": len(episodes),
            "flown": len(flights),
            "reached": sum(f["reached"] for f in flights),
            "collided": sum(f["collided"] for f in flights),
            "passed_over": passed_over,
            "flights": flights,
        }
        write_json(args.out, report)
        print(
            f"[{number}/{len(episodes)}] episode {episode.index} ({episode.category}): "
            f"{row['outcome']}{', collided' if row['collided'] else ''} in {row['seconds']} s; "
            f"{report['reached']} of {report['flown']} reached",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
