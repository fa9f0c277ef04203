"""``python -m tools.relabel``: label a DAgger data folder again with another expert.

Every sample of every flight in ``--data`` is labelled again by the expert of the
profile ``--config`` (its ``expert:`` settings: weights, cutoff, clearance, lookahead),
planned from the state the sample was recorded at (``perception.dataset``: the pose
and the plan start). The flights are written to ``--out`` with the same layout, images
and inputs, and only ``expert_waypoint`` changed; ``perception.train`` trains on that
folder as on any other. The encoder features cached in ``--data`` (every view: plain,
mirrored, recoloured) belong to the same images, so they are hard-linked into ``--out``
(copied where links are not possible) rather than computed again. Each flight's expert
draws its candidates from the flight's own seed, so relabelling with the profile the
data was made with gives back the labels it holds.

Resumable: a flight is done if and only if its file exists in ``--out``.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from flight.atomic_write import atomic_write, is_partial
from flight.cli import ArgumentParser, at_least
from flight.config import ConfigError
from flight.frames import heading_to_world, quat_to_yaw, world_to_heading
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from flight.types import Observation, VehicleState
from perception.dataset import (
    RECORDED_DTYPES,
    STATE_ARRAYS,
    flight_files,
    plan_start_from_row,
    read_flight,
    read_manifest,
    write_flight,
    write_manifest,
)
from planning.expert import ExpertPolicy
from sim.policies import make_sim_policy
from sim.scene import Scene
from sim.scene_files import load_scene

RECORDED_STATE = (*STATE_ARRAYS, "goal_m")


def relabelled(flight: dict[str, Any], expert: ExpertPolicy) -> np.ndarray:
    """The expert's waypoints (N, 4) for the samples of a flight (with its recorded
    state), in recorded order."""
    goal = np.asarray(flight["goal_m"], dtype=float)
    labels = np.zeros((len(flight["step"]), 4), np.float32)
    for index, (position, quat, start_row, velocity_heading, yaw_rate) in enumerate(
        zip(
            flight["position_m"],
            flight["quat_xyzw"],
            flight["plan_start"],
            flight["velocity_heading_mps"].astype(float),
            flight["yaw_rate_radps"].astype(float),
            strict=True,
        )
    ):
        yaw = quat_to_yaw(quat)
        velocity = heading_to_world(velocity_heading, yaw)
        observation = Observation(
            stamp_s=0.0,
            image=None,
            goal_heading_m=world_to_heading(goal - position, yaw),
            velocity_heading_mps=velocity_heading,
            yaw_rate_radps=float(yaw_rate),
            state=VehicleState(0.0, position, velocity, quat, np.array([0.0, 0.0, yaw_rate])),
            goal_world_m=goal,
            plan_start=plan_start_from_row(start_row),
        )
        labels[index] = expert.propose(observation).as_array()
    return labels


_worker: dict[str, Any] = {}


def _init_worker(config: str, scene_tokens: dict[str, str]) -> None:
    _worker["profile"] = load_sim_profile(config)
    _worker["tokens"] = scene_tokens
    _worker["scenes"] = {}


def _relabel(task: tuple[Path, Path]) -> None:
    source, target = task
    flight = read_flight(source)
    scenes: dict[str, Scene] = _worker["scenes"]
    name = flight["scene"]
    if name not in scenes:
        scenes[name] = load_scene(_worker["tokens"].get(name, name))
    expert = make_sim_policy("expert", _worker["profile"], scenes[name], int(flight["seed"]))
    assert isinstance(expert, ExpertPolicy)
    samples = {key: value for key, value in flight.items() if key in RECORDED_DTYPES}
    meta = {key: value for key, value in flight.items() if key not in RECORDED_DTYPES}
    write_flight(target, {**samples, "expert_waypoint": relabelled(flight, expert)}, meta)


def _lacking_state(path: Path) -> list[str]:
    with np.load(path, allow_pickle=False) as data:
        return [name for name in RECORDED_STATE if name not in data.files]


def relabel(data: Path, out: Path, config: Path, workers: int) -> int:
    """Relabel every flight of ``data`` into ``out``; the number of flights relabelled now.

    Raises:
        ValueError: ``data`` holds no flights, or a flight holds no recorded state.
    """
    files = flight_files(data)
    if not files:
        raise ValueError(f"{data} holds no flight files (run tools.datagen first)")
    for path in files:
        if lacking := _lacking_state(path):
            raise ValueError(
                f"{path} lacks {', '.join(lacking)}: it was recorded before tools.datagen "
                "stored each sample's state, so it cannot be relabelled"
            )
    manifest = read_manifest(data)
    tokens = {load_scene(t).name: t for t in manifest.get("settings", {}).get("scenes", [])}
    tasks = [(path, out / path.relative_to(data)) for path in files]
    todo = [task for task in tasks if not task[1].exists()]
    write_manifest(out, {**manifest, "relabelled": {"from": str(data), "config": str(config)}})
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc="flights", unit="flight")
    with multiprocessing.get_context("spawn").Pool(
        workers, initializer=_init_worker, initargs=(str(config), tokens)
    ) as pool:
        for _ in pool.imap_unordered(_relabel, todo):
            bar.update()
    bar.close()
    share_features(data, out)
    return len(todo)


def share_features(data: Path, out: Path) -> None:
    """Hard-link (or copy) the feature cache of ``data`` into ``out``, file by file (not
    the partial files an interrupted encoding left)."""
    for source in sorted((data / "features").rglob("*.npy")):
        target = out / source.relative_to(data)
        if target.exists() or is_partial(source):
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(source, target)
        except OSError:  # a copy is written whole or not at all, as the cache's files are
            with atomic_write(target) as partial:
                shutil.copyfile(source, partial)


def main(argv: list[str] | None = None) -> int:
    """Relabel a data folder; exit 2 on bad input."""
    parser = ArgumentParser(
        prog="python -m tools.relabel",
        description=__doc__,
    )
    parser.add_argument("--data", type=Path, required=True, help="tools.datagen output folder")
    parser.add_argument("--out", type=Path, required=True, help="folder for the relabelled data")
    parser.add_argument(
        "--config", type=Path, default=DEFAULT_PROFILE, help="sim profile whose expert labels"
    )
    parser.add_argument("--workers", type=at_least(1), default=2, help="labelling processes")
    args = parser.parse_args(argv)
    if args.out.resolve() == args.data.resolve():
        print("error: --out must be another folder than --data", file=sys.stderr)
        return 2
    try:
        load_sim_profile(args.config)
        count = relabel(args.data, args.out, args.config, args.workers)
    except (ConfigError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"{count} flights relabelled into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
