"""``python -m tools.replay LOG.mcap``: look at a flight log, replay it, judge a model on it.

    python -m tools.replay LOG.mcap [--json PATH]         summary (and its JSON)
    python -m tools.replay LOG.mcap --plots DIR           path, setpoints, battery, latency
    python -m tools.replay LOG.mcap --video PATH.mp4      camera with waypoint and plan
    python -m tools.replay LOG.mcap --rerun-perception [--model PATH]
    python -m tools.replay LOG.mcap --resim               fly the waypoints again in the sim
    python -m tools.replay recover LOG.mcap OUT.mcap      repair a log cut short by a crash

``--rerun-perception`` runs a model (default: the one that flew, else the shipped one) on
the recorded network inputs (``/policy/input``, lossless) and reports how its waypoints
differ from those flown, so a new model can be judged on old flights. ``--resim`` flies
the recorded waypoint sequence again in the simulator, through the same loop, and
compares the tracks. With ``--json`` the chosen analysis is written as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from flight.cli import ArgumentParser, write_json
from flight.frames import wrap_angle
from flight.types import Observation, Waypoint
from flightlog.messages import decode_image, stamp_key
from flightlog.reader import FlightLog, read_log, recover
from flightlog.summary import format_summary, navigation_span_s, positions, summarise


def _flown(step: dict[str, Any]) -> np.ndarray:
    return np.append(step["proposed"]["position_m"], step["proposed"]["yaw_rad"])


def rerun_perception(log: FlightLog, model: Path | None = None) -> dict[str, Any]:
    """Run a model on the recorded observations; its waypoints against those flown.

    The per-step difference is the largest of the position differences (m) and the
    wrapped yaw difference (rad).
    """
    from perception.files import SHIPPED_MODEL, file_sha256
    from perception.model import load_model
    from perception.policy import LearnedPolicy

    recorded = log.metadata.get("model")
    model_path = Path(
        model or (recorded if recorded and Path(recorded).is_file() else SHIPPED_MODEL)
    )
    policy = LearnedPolicy(load_model(model_path))
    images = {stamp_key(row.data): row.data for row in log.messages("/policy/input")}
    origin_s, _ = navigation_span_s(log)
    steps = []
    for row in log.messages("/policy"):
        step = row.data
        image = images.get(stamp_key(step))
        if image is None:
            continue
        waypoint = policy.waypoint(
            decode_image(image),
            np.asarray(step["goal_heading_m"]),
            np.asarray(step["velocity_heading_mps"]),
            step["yaw_rate_radps"],
        )
        rerun = np.append(waypoint.position_m, waypoint.yaw_rad)
        flown = _flown(step)
        difference = np.abs(rerun - flown)
        difference[3] = abs(float(wrap_angle(rerun[3] - flown[3])))
        steps.append(
            {
                "t_s": round(row.t_s - origin_s, 4),
                "flown": flown.round(6).tolist(),
                "rerun": rerun.round(6).tolist(),
                "diff": float(difference.max()),
            }
        )
    if not steps:
        raise ValueError(f"{log.path} holds no network inputs (/policy/input) to run a model on")
    diffs = np.array([step["diff"] for step in steps])
    return {
        "model": str(model_path),
        "model_sha256": file_sha256(model_path),
        "steps": steps,
        "waypoint_diff_max": float(diffs.max()),
        "waypoint_diff_mean": float(diffs.mean()),
    }


class ReplayPolicy:
    """Proposes recorded waypoints in order (then stays where it is)."""

    name = "replay"
    needs_image = False

    def __init__(self, waypoints: list[Waypoint]) -> None:
        self._waypoints = list(waypoints)
        self._next = 0

    def propose(self, observation: Observation) -> Waypoint:
        """The next recorded waypoint."""
        if self._next >= len(self._waypoints):
            return Waypoint(np.zeros(3), 0.0)
        self._next += 1
        return self._waypoints[self._next - 1]


def resimulate(log: FlightLog) -> dict[str, Any]:
    """Fly the log's waypoint sequence again in the sim; both tracks compared.

    The deviation is the distance between the two tracks at the recorded pose times
    (from the start of navigation), up to the end of the shorter one.
    """
    import dataclasses

    from flight.sim_profile import load_sim_profile
    from sim.episode_runner import run_episode
    from sim.scene_files import load_scene

    meta = log.metadata
    missing = [key for key in ("scene", "start_m", "goal_m", "config_path") if key not in meta]
    if missing:
        raise ValueError(f"{log.path} is not a simulated flight's log (no {', '.join(missing)})")
    profile = load_sim_profile(Path(meta["config_path"]))
    start_s, end_s = navigation_span_s(log)
    navigation = dataclasses.replace(
        profile.navigation, timeout_s=max(profile.navigation.timeout_s, end_s - start_s + 2.0)
    )
    profile = dataclasses.replace(profile, navigation=navigation)
    waypoints = [
        Waypoint(np.asarray(row.data["proposed"]["position_m"]), row.data["proposed"]["yaw_rad"])
        for row in log.messages("/policy")
    ]
    outcome, result = run_episode(
        profile,
        load_scene(meta["scene"]),
        json.loads(meta["start_m"]),
        json.loads(meta["goal_m"]),
        ReplayPolicy(waypoints),
        float(json.loads(meta.get("start_yaw_rad", "0.0"))),
    )
    times, points = positions(log)
    flown = (times >= start_s) & (times <= end_s)
    recorded_t = times[flown] - start_s
    track_t = result.track[:, 0] - result.track[0, 0]
    shared = recorded_t <= track_t[-1]
    again = np.column_stack(
        [np.interp(recorded_t[shared], track_t, result.track[:, i]) for i in (1, 2, 3)]
    )
    deviation = np.linalg.norm(again - points[flown][shared], axis=1)
    recorded = summarise(log)
    return {
        "recorded_outcome": recorded["outcome"],
        "resim_outcome": outcome.outcome,
        "recorded_duration_s": recorded["duration_s"],
        "resim_duration_s": outcome.time_s,
        "recorded_distance_m": recorded["distance_flown_m"],
        "resim_distance_m": outcome.path_length_m,
        "track_deviation_max_m": round(float(deviation.max()), 4) if len(deviation) else None,
        "track_deviation_mean_m": round(float(deviation.mean()), 4) if len(deviation) else None,
        "waypoints": len(waypoints),
    }


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line arguments (``recover`` is handled before these)."""
    parser = ArgumentParser(
        prog="python -m tools.replay",
        description=__doc__,
    )
    parser.add_argument("log", type=Path, help="flight log (.mcap)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the result as JSON")
    parser.add_argument("--plots", type=Path, metavar="DIR", help="write PNG figures here")
    parser.add_argument("--video", type=Path, metavar="PATH", help="write the camera as MP4")
    parser.add_argument(
        "--rerun-perception", action="store_true", help="run a model on the recorded inputs"
    )
    parser.add_argument("--model", type=Path, help="model file for --rerun-perception")
    parser.add_argument(
        "--resim", action="store_true", help="fly the recorded waypoints again in the sim"
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the replay; exit 2 on bad input."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "recover":
        return _recover(argv[1:])
    args = parse_args(argv)
    if args.model is not None and not args.rerun_perception:
        print("error: --model goes with --rerun-perception", file=sys.stderr)
        return 2
    try:
        log = read_log(args.log)
        result: dict[str, Any]
        if args.rerun_perception:
            result = rerun_perception(log, args.model)
            for step in result["steps"]:
                print(f"{step['t_s']:8.3f} s  waypoint difference {step['diff']:.2e}")
            print(
                f"{len(result['steps'])} steps: largest difference "
                f"{result['waypoint_diff_max']:.2e}, mean {result['waypoint_diff_mean']:.2e} "
                f"({result['model']})"
            )
        elif args.resim:
            result = resimulate(log)
            print("\n".join(f"{key:<24} {value}" for key, value in result.items()))
        else:
            result = summarise(log)
            print(format_summary(result))
        if args.plots is not None:
            from tools.replay_figures import write_plots

            for path in write_plots(log, args.plots):
                print(f"figure written to {path}")
        if args.video is not None:
            from tools.replay_figures import write_video

            frames = write_video(log, args.video)
            print(f"video written to {args.video} ({frames} frames)")
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.json is not None:
        write_json(args.json, result)
    return 0


def _recover(argv: list[str]) -> int:
    parser = ArgumentParser(
        prog="python -m tools.replay recover",
        description="Rewrite a flight log cut short by a crash (no footer) into a valid, "
        "indexed MCAP file, keeping every complete record.",
    )
    parser.add_argument("log", type=Path, help="the damaged log")
    parser.add_argument("out", type=Path, help="the file to write")
    args = parser.parse_args(argv)
    try:
        recovery = recover(args.log, args.out)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    reason = "the file was whole" if recovery.stopped_by is None else recovery.stopped_by
    if recovery.messages == 0:
        print(f"error: {args.log} holds no complete message ({reason})", file=sys.stderr)
        return 1
    print(f"{recovery.messages} messages written to {args.out} (reading stopped: {reason})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
