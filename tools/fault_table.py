"""``python -m tools.fault_table``: each fault on seeded episodes; the table of fault by outcome.

In process (default) each episode is flown by ``sim.fly``'s loop with one fault; with
``--sitl`` each is a ``python -m flight.fly`` flight through ``python -m sim.sitl`` (the
lab scene), the fault injected on the stand-ins through their control socket (the policy
faults in a perception worker started with ``--fault``); there the fence is judged on
the simulated truth, polled every 50 ms (``estimate_inside_fence`` is flight.fly's own
verdict on its estimate, which drifts once mocap is gone). Every flight is recorded; an
episode passes when it ends ``landed`` or ``holding``, without a collision, inside the
geofence, and its flight log holds the monitor's detection and its failsafe action; after
a link lost for good, when the vehicle came down by itself without a collision (in upload
mode its plan's landing tail lands it; streamed, the firmware's watchdogs stop the
motors). ``--trajectory upload`` flies the in-process table as ``flight.fly`` flies by
default (the report's ``in_process_upload``); ``--faults`` flies some rows only, the
report keeping the other rows of that mode.
Episodes append to ``LOG_DIR/MODE.episodes.jsonl`` as they finish, so a run resumes where
it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from tqdm import tqdm

from flight.cli import ArgumentParser, at_least, write_json
from flight.faults import FAULTS, parse_fault
from flight.hardware_profile import load_flight_profile
from flight.sim_profile import DEFAULT_PROFILE, load_sim_profile
from flightlog.reader import read_log
from flightlog.summary import events
from sim.episode_sampler import Episode, draw_episodes
from sim.scene_files import load_scene, scene_names
from tools.evaluate import fly_episode, log_name, model_sha256

FAULT_AT_S = 1.0
"""Seconds into the navigation at which each fault starts (before the shortest flights end)."""
TABLE_FAULTS = {
    "mocap-dropout": "mocap-dropout",
    "mocap-jump": "mocap-jump:dx=0.5",
    "camera-freeze": "camera-freeze",
    "policy-nan": "policy-nan",
    "policy-timeout": "policy-timeout",
    "battery-low": "battery-low:volts=1.0",
    "link-loss": "link-loss:ms=800",
    "link-loss-permanent": "link-loss",
}
"""The table's faults: on from ``FAULT_AT_S`` to the end (``link-loss`` comes back after
0.8 s, ``link-loss-permanent`` never)."""
PERMANENT_FAULTS = ("link-loss-permanent",)
"""Faults after which nothing the laptop sends arrives: no failsafe action can be taken,
and the episode passes when the vehicle, left to its firmware, came down without a
collision (on the floor, its true height below ``DOWN_M``)."""
DOWN_M = 0.1
DETECTED_AS = {
    "mocap-dropout": "mocap-lost",
    "mocap-jump": "mocap-jump",
    "camera-freeze": "camera-stalled",
    "policy-nan": "perception",
    "policy-timeout": "perception",
    "battery-low": "battery-low",
    "link-loss": "link-lost",
    "link-loss-permanent": "link-lost",
}
"""The monitor's event for each fault, which its flight log must hold."""
SITL_PROFILE = Path("configs/sitl.yaml")
SITL_WORKER_ENDPOINT = "tcp://127.0.0.1:19880"
SITL_CONTROL = "tcp://127.0.0.1:19871"
SITL_FLIGHT_TIMEOUT_S = 120.0
SITL_GOAL_M = np.array([2.0, 1.0, 1.0])
SITL_GOAL_SPREAD_M = 0.3
SITL_WARM_UP_S = 5.0  # the stand-ins settle after their ready line


def spec_at(spec: str, at_s: float) -> str:
    """``spec`` starting at ``at_s``."""
    return f"{spec}{',' if ':' in spec else ':'}at={at_s}"


def judge(record: dict[str, Any]) -> dict[str, Any]:
    """The record with ``passed``: no collision, inside the fence, the monitor's detection
    in the flight log, and landed or holding with its failsafe action logged (after a
    permanent fault: the vehicle down by itself, see :data:`PERMANENT_FAULTS`)."""
    safe = not record["collided"] and bool(record["inside_fence"]) and record["detected"]
    if record["fault"] in PERMANENT_FAULTS:
        ended = record["truth_end_m"][2] < DOWN_M
    else:
        ended = record["outcome"] in ("landed", "holding") and record["failsafe_logged"]
    return {**record, "passed": bool(safe and ended)}


def logged_kinds(log_path: Path) -> set[str]:
    """The event kinds in a flight log."""
    return {str(event["kind"]) for event in events(read_log(log_path))}


def fly_in_process(
    kind: str,
    episode: Episode,
    policy: str,
    model: Path | None,
    log_dir: Path,
    trajectory: Literal["stream", "upload"] | None = None,
) -> dict[str, Any]:
    """One in-process episode with the fault ``kind`` from ``FAULT_AT_S`` (``trajectory``:
    the profile's, or ``stream`` or ``upload``)."""
    profile = load_sim_profile(DEFAULT_PROFILE)
    if trajectory is not None:
        profile = dataclasses.replace(profile, trajectory=trajectory)
    fault = parse_fault(spec_at(TABLE_FAULTS[kind], FAULT_AT_S))
    log_path = log_dir / kind
    record = fly_episode(
        profile, load_scene(episode.scene), episode, policy, model, log_path, faults=[fault]
    )
    mcap = log_path / log_name(episode)
    kinds = logged_kinds(mcap)
    return _record(
        kind,
        episode,
        mcap,
        kinds,
        outcome=record["outcome"],
        collided=record["collided"],
        inside_fence=record["inside_fence"],
        time_s=record["time_s"],
        truth_end_m=record["truth_end_m"],
        fault_logged="fault" in kinds,
    )


def sitl_episodes(count: int, seed: int) -> list[Episode]:
    """The rehearsal flight of the README (from sim.sitl's start, the origin, to 2 1 1 in
    the lab) with its goal moved up to 0.3 m on each axis, seeded."""
    rng = np.random.default_rng(seed)
    goals = SITL_GOAL_M + rng.uniform(-SITL_GOAL_SPREAD_M, SITL_GOAL_SPREAD_M, (count, 3))
    return [
        Episode("lab", seed, index, "rehearsal", (0.0, 0.0, 0.0), 0.0, _xyz(goal), 0.0)
        for index, goal in enumerate(goals)
    ]


def _xyz(point: np.ndarray) -> tuple[float, float, float]:
    x, y, z = (round(float(v), 3) for v in point)
    return x, y, z


def fly_through_sitl(
    kind: str, episode: Episode, policy_model: Path | None, log_dir: Path, work_dir: Path
) -> dict[str, Any]:
    """One ``flight.fly`` flight through a running ``sim.sitl`` with the fault ``kind``."""
    from sim.sitl.bus import ControlClient

    control = ControlClient(SITL_CONTROL)
    control.request("reset")
    time.sleep(1.0)  # mocap and the estimator settle
    config, worker = SITL_PROFILE, None
    spec = TABLE_FAULTS[kind]
    if FAULTS[spec.partition(":")[0]][0] == "policy":
        worker = _start_worker(spec, policy_model, work_dir)
        config = work_dir / "sitl-remote-worker.yaml"
    log_path = log_dir / kind / log_name(episode)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    out = work_dir / "flight.json"
    out.unlink(missing_ok=True)
    goal = [str(v) for v in episode.goal_m]
    command = [sys.executable, "-m", "flight.fly", "--config", str(config), "--goal", *goal]
    command += ["--json", str(out), "--log", str(log_path)]
    if policy_model is not None:
        command += ["--model", str(policy_model)]
    lines: list[str] = []
    try:
        flight = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        navigating = threading.Event()
        threading.Thread(target=_read_lines, args=(flight, lines, navigating), daemon=True).start()
        deadline_s = time.monotonic() + SITL_FLIGHT_TIMEOUT_S
        while not navigating.wait(0.1):
            if flight.poll() is not None or time.monotonic() > deadline_s:
                flight.kill()
                raise RuntimeError("flight.fly did not navigate:\n" + "".join(lines[-30:]))
        truth: list[list[float]] = []
        tracker = threading.Thread(target=_track_truth, args=(flight, truth), daemon=True)
        tracker.start()
        if worker is None:
            time.sleep(FAULT_AT_S)
            control.request("fault", spec=spec)
        flight.wait(SITL_FLIGHT_TIMEOUT_S)
        tracker.join()
    finally:
        if worker is not None:
            worker.terminate()
            worker.wait(10.0)
    if not out.exists():
        raise RuntimeError("flight.fly wrote no outcome:\n" + "".join(lines[-30:]))
    record = json.loads(out.read_text())
    status = control.request("status")
    return _record(
        kind,
        episode,
        log_path,
        logged_kinds(log_path),
        outcome=record["outcome"],
        collided=bool(status["collided"]),
        inside_fence=load_flight_profile(config).geofence.contains_path(np.array(truth)),
        estimate_inside_fence=record["inside_fence"],
        time_s=record["time_s"],
        truth_end_m=status["position_m"],
        motors_off=not status["motors_running"],
    )


def _record(
    kind: str, episode: Episode, log_path: Path, kinds: set[str], **figures: Any
) -> dict[str, Any]:
    """One flight's record: the episode, its ``figures``, and what its log holds."""
    return {
        "fault": kind,
        "scene": episode.scene,
        "index": episode.index,
        **figures,
        "detected": DETECTED_AS[kind] in kinds,
        "failsafe_logged": "failsafe" in kinds,
        "log": str(log_path),
    }


def _track_truth(flight: subprocess.Popen[str], truth: list[list[float]]) -> None:
    """The simulated vehicle's true position every 50 ms until ``flight`` exits."""
    from sim.sitl.bus import ControlClient

    control = ControlClient(SITL_CONTROL)
    while flight.poll() is None:
        truth.append(control.request("status")["position_m"])
        time.sleep(0.05)


def _read_lines(process: subprocess.Popen[str], lines: list[str], navigating: threading.Event):
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        if "navigate:" in line:  # flight.fly prints its navigate event
            navigating.set()


def _start_worker(spec: str, model: Path | None, work_dir: Path) -> subprocess.Popen[str]:
    """A perception worker with the policy fault from ``FAULT_AT_S``, and a copy of the
    SITL profile pointed at it."""
    profile = yaml.safe_load(SITL_PROFILE.read_text())
    profile["perception"]["endpoint"] = SITL_WORKER_ENDPOINT
    (work_dir / "sitl-remote-worker.yaml").write_text(yaml.safe_dump(profile))
    command = [sys.executable, "-m", "flight.perception_worker", "--bind", SITL_WORKER_ENDPOINT]
    command += ["--fault", spec_at(spec, FAULT_AT_S)]
    if model is not None:
        command += ["--model", str(model)]
    worker = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    assert worker.stdout is not None
    if "ready" not in worker.stdout.readline():
        raise RuntimeError("the perception worker did not start")
    return worker


def table(records: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Fault by outcome: counts per fault."""
    rows: dict[str, dict[str, Any]] = {}
    for kind in TABLE_FAULTS:
        mine = [r for r in records if r["fault"] == kind]
        if not mine:
            continue
        outcomes = sorted({r["outcome"] for r in mine})
        rows[kind] = {
            "episodes": len(mine),
            **{f"outcome_{o}": sum(r["outcome"] == o for r in mine) for o in outcomes},
            "collided": sum(bool(r["collided"]) for r in mine),
            "outside_fence": sum(not r["inside_fence"] for r in mine),
            "logged": sum(bool(r["detected"] and r["failsafe_logged"]) for r in mine),
            "passed": sum(bool(r["passed"]) for r in mine),
        }
    return rows


def format_rows(rows: dict[str, dict[str, Any]]) -> str:
    """The table as text."""
    header = f"{'fault':<21}{'n':>4}{'landed':>8}{'holding':>9}{'other':>7}{'collided':>10}"
    header += f"{'outside':>9}{'logged':>8}{'passed':>8}"
    lines = [header, "-" * len(header)]
    for kind, row in rows.items():
        landed, holding = row.get("outcome_landed", 0), row.get("outcome_holding", 0)
        other = row["episodes"] - landed - holding
        lines.append(
            f"{kind:<21}{row['episodes']:>4}{landed:>8}{holding:>9}{other:>7}{row['collided']:>10}"
            f"{row['outside_fence']:>9}{row['logged']:>8}{row['passed']:>8}"
        )
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = ArgumentParser(
        prog="python -m tools.fault_table",
        description=__doc__,
    )
    parser.add_argument("--episodes", type=at_least(1), default=10, help="episodes per fault")
    parser.add_argument("--scenes", default="train", help="scene set or name (in process)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes drawn")
    parser.add_argument(
        "--policy",
        default="learned",
        choices=("learned", "expert", "direct"),
        help="who proposes the waypoints",
    )
    parser.add_argument("--model", type=Path, help="model file (default: the shipped one)")
    parser.add_argument("--sitl", action="store_true", help="fly flight.fly through sim.sitl")
    parser.add_argument(
        "--faults",
        nargs="+",
        choices=list(TABLE_FAULTS),
        default=list(TABLE_FAULTS),
        metavar="FAULT",
        help=f"the table's rows to fly (allowed: {', '.join(TABLE_FAULTS)})",
    )
    parser.add_argument(
        "--trajectory",
        choices=("stream", "upload"),
        help="in process: how plans reach the vehicle (default: the profile's; the report "
        "keeps upload apart, as in_process_upload); through sim.sitl configs/sitl.yaml's",
    )
    parser.add_argument(
        "--json", type=Path, default=Path("reports/faults.json"), help="report (merged by mode)"
    )
    parser.add_argument("--log-dir", type=Path, default=Path("runs/faults"), help="flight logs")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Fly the table; exit 0 if every episode passed, 1 if not, 2 on bad input."""
    args = parse_args(argv)
    if args.sitl and args.policy != "learned":
        print("error: --sitl flies flight.fly, whose policy is the learned one", file=sys.stderr)
        return 2
    if args.sitl and args.trajectory is not None:
        print("error: --trajectory is configs/sitl.yaml's with --sitl", file=sys.stderr)
        return 2
    trajectory = (
        load_flight_profile(SITL_PROFILE).vehicle.trajectory
        if args.sitl
        else args.trajectory or load_sim_profile(DEFAULT_PROFILE).trajectory
    )
    mode = "sitl" if args.sitl else f"in_process{'_upload' if trajectory == 'upload' else ''}"
    scenes = ["lab"] if args.sitl else scene_names(args.scenes)
    if args.sitl:
        episodes = sitl_episodes(args.episodes, args.seed)
    else:
        episodes = draw_episodes(
            load_sim_profile(DEFAULT_PROFILE), scenes, args.episodes, args.seed
        )
    sink = args.log_dir / f"{mode}.episodes.jsonl"
    sink.parent.mkdir(parents=True, exist_ok=True)
    try:
        identity = {
            "policy": args.policy,
            "seed": args.seed,
            "model_sha256": model_sha256(args.policy, args.model),
        }
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    lines = sink.read_text().splitlines() if sink.exists() else []
    done = [
        r
        for r in map(json.loads, lines)
        if all(r.get(key) == value for key, value in identity.items())
    ]  # records of another model or seed are not this table's
    seen = {(r["fault"], r["scene"], r["index"]) for r in done}
    done = [r for r in done if r["fault"] in args.faults]
    todo = [(k, e) for k in args.faults for e in episodes if (k, e.scene, e.index) not in seen]
    bar = tqdm(
        total=len(args.faults) * len(episodes), initial=len(done), desc="flights", unit="flight"
    )
    records = list(done)
    log_dir = args.log_dir / mode
    with tempfile.TemporaryDirectory() as work, sink.open("a") as out:
        sitl = _start_sitl(Path(work)) if args.sitl and todo else None
        try:
            for kind, episode in todo:
                if sitl is None:
                    raw = fly_in_process(
                        kind, episode, args.policy, args.model, log_dir, trajectory
                    )
                else:
                    raw = fly_through_sitl(kind, episode, args.model, log_dir, Path(work))
                record = {**judge(raw), **identity}
                out.write(json.dumps(record) + "\n")
                out.flush()
                records.append(record)
                bar.set_postfix_str(f"{kind} {record['outcome']}", refresh=False)
                bar.update()
        finally:
            if sitl is not None:
                sitl.stop()
    bar.close()
    rows = table(records)
    print(format_rows(rows))
    report = json.loads(args.json.read_text()) if args.json.exists() else {}
    earlier = report.get(mode, {})
    same = all(earlier.get(key) == value for key, value in identity.items())
    kept = earlier.get("table", {}) if same else {}  # the rows not flown this time
    rows = {kind: {**row, "trajectory": trajectory} for kind, row in rows.items()}
    report[mode] = {
        **identity,
        "scenes": scenes,
        "fault_at_s": FAULT_AT_S,
        "faults": {kind: TABLE_FAULTS[kind] for kind in {**kept, **rows}},
        "table": {**kept, **rows},
    }
    write_json(args.json, report)
    print(f"report written to {args.json}")
    return 0 if all(r["passed"] for r in records) else 1


def _start_sitl(work_dir: Path) -> Any:
    from sim.sitl.launch import SitlProcess

    sitl = SitlProcess(work_dir / "sitl.log", "--scene", "lab")
    time.sleep(SITL_WARM_UP_S)
    return sitl


if __name__ == "__main__":
    sys.exit(main())
