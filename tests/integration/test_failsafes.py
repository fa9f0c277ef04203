"""Faults in the in-process sim end in a failsafe landing or hold inside the fence, logged."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import pytest

from flight.failsafe import Failsafe
from flight.sim_profile import load_sim_profile
from flightlog.reader import read_log
from flightlog.summary import events
from sim import fly
from sim.episode_runner import run_episode
from sim.policies import make_sim_policy
from sim.scene_files import load_scene
from tools import fault_table
from tools.fault_table import (
    DETECTED_AS,
    DOWN_M,
    FAULT_AT_S,
    PERMANENT_FAULTS,
    TABLE_FAULTS,
    spec_at,
)

# A doorway episode of the training scenes, flown by the expert (not the shipped weights,
# which a retraining changes) for several seconds after the fault at FAULT_AT_S.
EPISODE = ["--scene", "train_1", "--seed", "1", "--policy", "expert"]


@pytest.mark.parametrize("kind", [kind for kind in TABLE_FAULTS if kind not in PERMANENT_FAULTS])
def test_each_fault_lands_inside_the_fence_and_the_log_keeps_it(kind: str, tmp_path: Path) -> None:
    out, log = tmp_path / "out.json", tmp_path / "flight.mcap"
    spec = spec_at(TABLE_FAULTS[kind], FAULT_AT_S)
    code = fly.main([*EPISODE, "--fault", spec, "--json", str(out), "--log", str(log)])
    record = json.loads(out.read_text())
    assert code == 1 and record["outcome"] == "landed" and not record["success"]
    assert record["inside_fence"] and not record["collided"]
    kinds = [event["kind"] for event in record["events"]]
    assert kinds.index("fault") < kinds.index(DETECTED_AS[kind]) < kinds.index("failsafe")
    fault_t_s = next(event["t_s"] for event in record["events"] if event["kind"] == "fault")
    assert fault_t_s == pytest.approx(FAULT_AT_S, abs=0.02)
    logged = [event["kind"] for event in events(read_log(log))]
    assert {"fault", DETECTED_AS[kind], "failsafe", "landed"} <= set(logged)


def test_a_flight_without_faults_reports_its_fence_and_events(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    assert fly.main([*EPISODE, "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["inside_fence"] and record["outcome"] == "reached"
    assert [event["kind"] for event in record["events"]][:2] == ["navigate", "reached"]


def test_a_hold_without_a_landing_time_ends_holding() -> None:
    profile = load_sim_profile()
    failsafe = dataclasses.replace(profile.failsafe, camera_stalled=Failsafe("hold", 0.5))
    navigation = dataclasses.replace(profile.navigation, timeout_s=5.0)
    profile = dataclasses.replace(profile, failsafe=failsafe, navigation=navigation)
    scene = load_scene("room")
    policy = make_sim_policy("direct", profile, scene, 0)
    from flight.faults import parse_fault

    outcome, result = run_episode(
        profile, scene, (0, 0, 1), (3, 2, 1), policy, faults=[parse_fault("camera-freeze:at=1")]
    )
    assert outcome.outcome == "holding" and outcome.inside_fence and not outcome.collided
    assert float(abs(result.track[-1, 1:] - result.track[-60, 1:]).max()) < 0.05  # hovering


def test_a_late_answer_in_process_is_given_up_at_the_loops_decision_timeout() -> None:
    profile = load_sim_profile()
    scene = load_scene("room")
    policy = make_sim_policy("direct", profile, scene, 0)
    from flight.faults import parse_fault

    outcome, _ = run_episode(
        profile, scene, (0, 0, 1), (3, 2, 1), policy, faults=[parse_fault("policy-timeout:at=1")]
    )
    times = {}
    for event in outcome.events:
        times.setdefault(event["kind"], event["t_s"])
    assert "decision-failed" not in times  # the answer is late, not an error
    timeout_s = profile.failsafe.perception.after_s
    late_s = times["decision-timeout"] - times["fault"]
    assert timeout_s <= late_s <= timeout_s + profile.navigation.replan_period_s + 0.05
    assert outcome.outcome == "landed" and not outcome.collided


# A doorway episode of the held-out scene: the expert flies 1 m/s at the fault.
LOST_FOR_GOOD = ["--scene", "novel_0", "--policy", "expert", "--fault", "link-loss:at=3"]


def test_a_link_lost_for_good_while_streaming_ends_in_a_fall(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    for seed in ("11", "12"):
        fly.main([*LOST_FOR_GOOD, "--seed", seed, "--trajectory", "stream", "--json", str(out)])
        record = json.loads(out.read_text())
        assert record["outcome"] == "collided" and record["collided"], record["events"]


def test_a_link_lost_for_good_with_uploaded_plans_lands_by_itself(tmp_path: Path) -> None:
    out, log = tmp_path / "out.json", tmp_path / "flight.mcap"
    for seed in ("11", "12"):
        argv = [*LOST_FOR_GOOD, "--seed", seed, "--trajectory", "upload"]
        assert fly.main([*argv, "--json", str(out), "--log", str(log)]) == 1
        record = json.loads(out.read_text())
        assert record["outcome"] == "landed" and not record["collided"], record["events"]
        assert record["truth_end_m"][2] < DOWN_M and record["inside_fence"]
        kinds = [event["kind"] for event in record["events"]]
        assert kinds.index("fault") < kinds.index("plan-lost") < kinds.index("landed-alone")
        assert kinds.index("link-lost") < kinds.index("landed-alone")
        assert "landing" not in kinds  # nothing was sent: the plan's landing tail landed it
        assert "landed-alone" in [event["kind"] for event in events(read_log(log))]


def test_with_uploaded_plans_a_long_hold_is_handed_over_again_and_does_not_descend() -> None:
    profile = load_sim_profile()
    failsafe = dataclasses.replace(profile.failsafe, camera_stalled=Failsafe("hold", 0.5))
    navigation = dataclasses.replace(profile.navigation, timeout_s=10.0)
    profile = dataclasses.replace(
        profile, failsafe=failsafe, navigation=navigation, trajectory="upload"
    )
    scene = load_scene("room")
    policy = make_sim_policy("direct", profile, scene, 0)
    from flight.faults import parse_fault

    outcome, result = run_episode(
        profile, scene, (0, 0, 1), (3, 2, 1), policy, faults=[parse_fault("camera-freeze:at=1")]
    )
    # Held for some 8 s, longer than a landing tail's hold: still at its height.
    assert outcome.outcome == "holding" and not outcome.collided
    assert outcome.truth_end_m[2] > 0.9
    assert float(abs(result.track[-1, 1:] - result.track[-60, 1:]).max()) < 0.05


BAD_INPUT = {
    "sim.fly": [
        (["--start", "0", "0", "1", "--goal", "x", "1", "1"], "invalid float value: 'x'"),
        (["--start", "0", "0", "1", "--goal", "nan", "1", "1"], "three finite numbers"),
        (["--scene", "room", "--start", "0", "0", "1", "--goal", "9", "0", "1"], "outside"),
        (["--scene", "nowhere"], "unknown scene 'nowhere'"),
        (["--policy", "nobody"], "invalid choice: 'nobody'"),
        (["--fault", "smoke"], "unknown fault 'smoke'"),
        (["--fault", "camera-disconnect"], "not in the in-process sim"),
    ],
    "flight.fly": [
        (["--goal", "x", "1", "1"], "invalid float value: 'x'"),
        (["--goal", "nan", "1", "1"], "three finite numbers"),
        (["--config", "configs/sitl.yaml", "--goal", "9", "1", "1"], "outside the geofence"),
        (["--goal", "1", "1", "1", "--policy", "nobody"], "invalid choice: 'nobody'"),
        (["--goal", "1", "1", "1", "--config", "nowhere.yaml"], "nowhere.yaml: file not found"),
    ],
    "tools.evaluate": [
        (["--scenes", "nowhere"], "unknown scene 'nowhere'"),
        (["--policy", "nobody"], "invalid choice: 'nobody'"),
        (["--episodes", "0"], "at least 1"),
        (["--episodes", "x"], "invalid int value: 'x'"),
    ],
}


def _main(command: str) -> Callable[[list[str] | None], int]:
    if command == "sim.fly":
        return fly.main
    if command == "flight.fly":
        from flight import fly as flight_fly

        return flight_fly.main
    from tools import evaluate

    return evaluate.main


@pytest.mark.parametrize(
    ("command", "argv", "message"),
    [(command, argv, message) for command, cases in BAD_INPUT.items() for argv, message in cases],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(
    command: str, argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = _main(command)(argv)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "error" in err and message in err, err


def test_the_fault_table_resumes_only_its_own_records(tmp_path: Path) -> None:
    def table(seed: int) -> list[dict]:
        args = ["--policy", "direct", "--episodes", "1", "--scenes", "train_0", "--seed", str(seed)]
        args += ["--log-dir", str(tmp_path), "--json", str(tmp_path / "t.json")]
        code = fault_table.main(args)
        lines = (tmp_path / "in_process.episodes.jsonl").read_text().splitlines()
        records = [json.loads(line) for line in lines]
        mine = [r for r in records if r["seed"] == seed]
        assert code == (0 if all(r["passed"] for r in mine) else 1)  # exit 0 only if all passed
        return records

    first = table(0)
    assert len(first) == len(TABLE_FAULTS) and {r["seed"] for r in first} == {0}
    assert table(0) == first  # resumed: nothing flown again
    other = table(1)  # another seed's table flies its own episodes
    assert len(other) == 2 * len(TABLE_FAULTS) and other[: len(first)] == first
    report = json.loads((tmp_path / "t.json").read_text())["in_process"]
    assert report["seed"] == 1 and report["policy"] == "direct"
    assert sum(row["episodes"] for row in report["table"].values()) == len(TABLE_FAULTS)
