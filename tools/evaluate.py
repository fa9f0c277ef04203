"""``python -m tools.evaluate``: fly a policy on seeded episodes and report the paper's table.

Episodes are spread over the scenes of the set, flown through the one navigation loop
in parallel worker processes (local, or on a Ray cluster with ``--ray``), and appended
to ``PATH.episodes.jsonl`` as they finish, so an interrupted evaluation resumes where it
stopped when run again with the same arguments. Each episode's time limit is the
profile's ``timeout_s`` or three times its geodesic length at the maximum speed,
whichever is longer. No episode is filtered out: the rates are unfiltered.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from flight.atomic_write import atomic_write
from flight.cli import ArgumentParser, at_least, write_json
from flight.config import ConfigError
from flight.faults import Fault
from flight.sim_profile import (
    DEFAULT_PROFILE,
    CameraModel,
    SimProfile,
    add_camera_argument,
    load_sim_profile,
    with_camera,
)
from flightlog.provenance import flight_metadata
from perception.files import file_sha256
from sim.batch import Batch, RayMissingError, add_ray_argument, require_ray
from sim.episode_runner import FlightLogRequest, run_episode, with_time_limit
from sim.episode_sampler import Episode, draw_episodes
from sim.policies import SIM_POLICY_NAMES, make_sim_policy
from sim.scene import Scene
from sim.scene_content import scene_sha256
from sim.scene_files import load_scene, scene_names
from tools.eval_report import format_table, summarise

_worker_profile: SimProfile | None = None
_worker_config: Path = DEFAULT_PROFILE
_worker_scenes: dict[str, Scene] = {}
RECORD_DEFAULTS = {"camera_model": "ideal"}
"""What a record without the key was flown with (made before the key existed)."""


def fly_episode(
    profile: SimProfile,
    scene: Scene,
    episode: Episode,
    policy_name: str,
    model: Path | None = None,
    log_dir: Path | None = None,
    config: Path = DEFAULT_PROFILE,
    faults: Sequence[Fault] = (),
) -> dict[str, Any]:
    """Fly one episode (with ``faults`` injected); its definition and outcome as one
    record. With ``log_dir`` the flight is recorded to ``LOG_DIR/SCENE-SEED-INDEX.mcap``."""
    profile = with_time_limit(profile, episode.geodesic_m)
    seed = episode.seed + episode.index
    policy = make_sim_policy(policy_name, profile, scene, seed, model)
    extra = {
        **dataclasses.asdict(episode),
        "scene": episode.scene,
        "start": list(episode.start_m),
        "goal": list(episode.goal_m),
    }
    log = None
    if log_dir is not None:
        log = FlightLogRequest(
            Path(log_dir) / log_name(episode),
            flight_metadata(config, policy_name, model, seed),
            extra,
        )
    outcome, _ = run_episode(
        profile,
        scene,
        episode.start_m,
        episode.goal_m,
        policy,
        episode.start_yaw_rad,
        log=log,
        faults=faults,
    )
    return {**outcome.to_dict(), **extra}


def log_name(episode: Episode) -> str:
    """The file name of an episode's flight log: ``SCENE-SEED-INDEX.mcap``."""
    return f"{episode.scene}-{episode.seed}-{episode.index:04d}.mcap"


def _init_worker(config: str, policy_name: str, camera_model: CameraModel | None) -> None:
    global _worker_profile, _worker_config
    _worker_profile = with_camera(load_sim_profile(config), camera_model)
    _worker_config = Path(config)
    if policy_name == "learned":
        from perception.policy import use_threads

        use_threads(1)


def _work(
    task: tuple[Episode, str, Path | None, bool],
) -> tuple[dict[str, Any], tuple[str, bytes] | None]:
    """Fly one episode: its record and, if asked for, its flight log's name and bytes (the
    driver writes the file, so a worker on another machine needs no shared folder)."""
    if _worker_profile is None:
        raise RuntimeError("worker used before initialisation")
    episode, policy_name, model, recorded = task
    if episode.scene not in _worker_scenes:
        _worker_scenes[episode.scene] = load_scene(episode.scene)
    scene = _worker_scenes[episode.scene]
    if not recorded:
        record = fly_episode(
            _worker_profile, scene, episode, policy_name, model, None, _worker_config
        )
        return record, None
    with tempfile.TemporaryDirectory() as folder:
        record = fly_episode(
            _worker_profile, scene, episode, policy_name, model, Path(folder), _worker_config
        )
        name = log_name(episode)
        return record, (name, (Path(folder) / name).read_bytes())


def _key(record: dict[str, Any]) -> tuple[str, int, int]:
    return (str(record["scene"]), int(record["seed"]), int(record["index"]))


def evaluate(
    policy_name: str,
    scenes: Sequence[str],
    count: int,
    seed: int,
    workers: int,
    results_path: Path,
    config: Path = DEFAULT_PROFILE,
    model: Path | None = None,
    log_dir: Path | None = None,
    ray_address: str | None = None,
    camera_model: CameraModel | None = None,
) -> dict[str, Any]:
    """Run (or resume) an evaluation and return its report.

    A record resumes only if flown with the same policy, model, profile file and scene
    content (:func:`sim.scene_content.scene_sha256`); the others are flown again.
    ``model`` is the learned policy's model file (default: the shipped one); with
    ``log_dir`` every episode flown is recorded there (one MCAP file each). Episodes are
    flown on a local pool of ``workers`` processes, or on Ray at ``ray_address``
    (:mod:`sim.batch`); every file is written here. ``camera_model`` replaces the
    profile's (``ideal``, ``aideck-mono``, ``aideck-color``).
    """
    profile = with_camera(load_sim_profile(config), camera_model)
    episodes = draw_episodes(profile, scenes, count, seed)
    results_path.parent.mkdir(parents=True, exist_ok=True)
    wanted = {_key(dataclasses.asdict(e)) for e in episodes}
    identity = {
        "policy": policy_name,
        "model_sha256": model_sha256(policy_name, model),
        "config_sha256": file_sha256(config),
        "camera_model": profile.camera_model,
    }
    scene_keys = {name: scene_sha256(load_scene(name)) for name in dict.fromkeys(scenes)}
    records = [
        r
        for r in _read_jsonl(results_path)
        if _key(r) in wanted
        and all(r.get(k, RECORD_DEFAULTS.get(k)) == v for k, v in identity.items())
        and r.get("scene_sha256") == scene_keys[r["scene"]]
    ]
    done = {_key(r) for r in records}
    todo = [
        (e, policy_name, model, log_dir is not None)
        for e in episodes
        if _key(dataclasses.asdict(e)) not in done
    ]
    if records:
        print(
            f"resuming: {len(records)} of {len(episodes)} episodes already flown in "
            f"{results_path} (delete it to fly them again)",
            file=sys.stderr,
            flush=True,
        )
    started_s = time.monotonic()
    successes = sum(bool(r["success"]) for r in records)
    bar = tqdm(total=len(episodes), initial=len(records), desc="episodes", unit="episode")
    with (
        results_path.open("a") as sink,
        Batch(workers, _init_worker, (str(config), policy_name, camera_model), ray_address) as pool,
    ):
        for fresh_record, log in pool.imap_unordered(_work, todo):
            if log is not None:
                assert log_dir is not None
                with atomic_write(log_dir / log[0]) as partial:
                    partial.write_bytes(log[1])
            record = {**fresh_record, **identity, "scene_sha256": scene_keys[fresh_record["scene"]]}
            sink.write(json.dumps(record) + "\n")
            sink.flush()
            records.append(record)
            successes += bool(record["success"])
            bar.set_postfix_str(f"success {100 * successes / len(records):5.1f}%", refresh=False)
            bar.update()
    bar.close()
    records.sort(key=_key)
    report = summarise(policy_name, records)
    report["camera_model"] = profile.camera_model
    report["elapsed_s"] = round(time.monotonic() - started_s, 1)  # this run (resumed: its part)
    if identity["model_sha256"] is not None:
        from perception.files import SHIPPED_MODEL

        report["model"] = str(model or SHIPPED_MODEL)
        report["model_sha256"] = identity["model_sha256"]
    return report


def model_sha256(policy_name: str, model: Path | None) -> str | None:
    """The SHA-256 of the learned policy's model file (None for other policies)."""
    if policy_name != "learned":
        return None
    from perception.files import SHIPPED_MODEL

    path = model or SHIPPED_MODEL
    if not path.is_file():
        raise ValueError(f"--model {path} does not exist")
    return file_sha256(path)


def _read_jsonl(path: Path) -> Iterable[dict[str, Any]]:
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a line cut short by an interruption
    return rows


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line arguments of ``tools.evaluate``."""
    parser = ArgumentParser(
        prog="python -m tools.evaluate",
        description=__doc__,
    )
    parser.add_argument(
        "--policy", default="expert", choices=SIM_POLICY_NAMES, help="who proposes the waypoints"
    )
    parser.add_argument(
        "--scenes",
        nargs="+",
        default=["novel"],
        help="scene sets (train, novel, wild), scene names or YAML paths",
    )
    parser.add_argument("--episodes", type=at_least(1), default=200, help="episodes in all")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the episodes drawn (a seed gives the same episodes)",
    )
    parser.add_argument(
        "--workers",
        type=at_least(1),
        default=os.cpu_count() or 1,
        help="flight processes (default: one per CPU)",
    )
    parser.add_argument(
        "--config", type=Path, default=DEFAULT_PROFILE, help="simulated-flight profile YAML"
    )
    parser.add_argument(
        "--model", type=Path, help="model file of the learned policy (default: the shipped one)"
    )
    parser.add_argument(
        "--json",
        type=Path,
        metavar="PATH",
        help="write the report here (default runs/eval-POLICY-SCENES.json)",
    )
    parser.add_argument(
        "--log-dir", type=Path, metavar="DIR", help="record every episode flown (MCAP) here"
    )
    add_camera_argument(parser)
    add_ray_argument(parser)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the evaluation; exit 2 on bad input."""
    args = parse_args(argv)
    try:
        if args.ray is not None:
            require_ray()
        scenes = [name for token in args.scenes for name in scene_names(token)]
        out = args.json or Path("runs") / f"eval-{args.policy}-{'-'.join(args.scenes)}.json"
        report = evaluate(
            args.policy,
            scenes,
            args.episodes,
            args.seed,
            args.workers,
            out.with_suffix(".episodes.jsonl"),
            args.config,
            args.model,
            args.log_dir,
            args.ray,
            args.camera,
        )
    except (ConfigError, RayMissingError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(format_table(report))
    write_json(out, report)
    print(f"report written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
