"""Whole simulated flights through the navigation loop, asserting on their outcomes."""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from flight.direct_policy import DirectPolicy
from flight.geofence import Geofence, GeofenceError
from flight.loop import NavigationLoop
from flight.sim_profile import load_sim_profile
from flight.types import Observation, Waypoint
from planning.polynomial import PiecewisePolynomial
from sim.episode_runner import run_episode
from sim.scene_files import load_scene
from sim.world import SimWorld

ROOT = Path(__file__).resolve().parents[2]
OUTCOME_KEYS = {
    "success",
    "outcome",
    "collided",
    "final_distance_m",
    "time_s",
    "path_length_m",
    "min_clearance_m",
    "replans",
    "policy",
    "scene",
}


def fly(scene: str, start: tuple, goal: tuple, yaw_rad: float = 0.0, **navigation: object):
    profile = load_sim_profile()
    if navigation:
        profile = dataclasses.replace(
            profile, navigation=dataclasses.replace(profile.navigation, **navigation)
        )
    policy = DirectPolicy(profile.direct_max_step_m)
    return run_episode(profile, load_scene(scene), start, goal, policy, yaw_rad)


def test_direct_flight_in_the_empty_scene_reaches_the_goal() -> None:
    outcome, result = fly("empty", (0, 0, 1), (2, 1, 1))
    assert outcome.success and outcome.outcome == "reached" and not outcome.collided
    assert outcome.final_distance_m <= 0.3
    assert outcome.time_s <= 15.0
    assert outcome.min_clearance_m is None
    assert outcome.path_length_m >= np.hypot(2, 1) - 0.3
    assert outcome.path_length_m < 1.3 * np.hypot(2, 1)
    assert outcome.replans >= 2
    assert outcome.wall_time_s < outcome.time_s
    assert result.timing.rate_hz == pytest.approx(100.0, rel=0.01)
    assert result.timing.gap_max_ms <= 10.0 + 2.0 + 1e-6  # one physics step of jitter at most
    heights = result.track[:, 3]
    assert np.all(np.abs(heights - 1.0) < 0.15)  # a level flight stays level


def test_flight_in_the_room_keeps_clear_of_the_boxes() -> None:
    outcome, _ = fly("room", (0, 0, 1), (3, 1, 1.2))
    assert outcome.success and not outcome.collided
    # The straight line passes 0.08 m above and 0.1 m beside the top edge of the 1 m box at
    # (1.2, 0, 0.5): the closest approach is that box's (measured 0.03 m), not a wall or the
    # floor (0.9 m and more away).
    assert outcome.min_clearance_m is not None and 0.0 < outcome.min_clearance_m < 0.1


def test_flying_straight_into_a_box_is_a_collision() -> None:
    outcome, result = fly("room", (0, 0, 0.5), (2.5, 0, 0.5))
    assert outcome.outcome == "collided" and outcome.collided and not outcome.success
    assert 0.8 < result.track[-1, 1] < 1.2  # stopped at the box's face (x = 1.0 m)


def test_a_flight_that_runs_out_of_time_is_a_timeout() -> None:
    outcome, _ = fly("empty", (0, 0, 1), (8, 0, 1), timeout_s=2.0)
    assert outcome.outcome == "timeout" and not outcome.success
    assert outcome.time_s == pytest.approx(2.0, abs=0.02)
    assert outcome.final_distance_m > 4.0


def test_a_goal_behind_turns_in_place_first() -> None:
    outcome, result = fly("empty", (0, 0, 1), (-2, 0.5, 1), yaw_rad=0.0)
    assert outcome.success
    first = result.decisions[0]
    assert first.turn_in_place
    assert np.linalg.norm(first.clipped.position_m) == 0.0
    assert abs(first.clipped.yaw_rad) > np.radians(90)


def test_landing_after_arrival_sets_the_vehicle_down() -> None:
    profile = load_sim_profile()
    navigation = dataclasses.replace(profile.navigation, after_arrival="land")
    profile = dataclasses.replace(profile, navigation=navigation)
    with SimWorld(profile, load_scene("empty"), (0, 0, 1)) as world:
        loop = NavigationLoop(
            world.vehicle, world.camera, world.clock, DirectPolicy(), navigation, [world.check]
        )
        result = loop.fly_to((1.5, 0.5, 1.0))
        assert result.outcome == "reached"
        kinds = [event.kind for event in result.events]
        assert kinds[kinds.index("reached") :] == [
            "reached",
            "land",
            "landing",
            "touchdown",
            "motors-off",
        ]
        touchdown = next(event for event in result.events if event.kind == "touchdown")
        state = world.vehicle.state()
        telemetry = world.vehicle.telemetry()
    assert state.position_m[2] < 0.05 and np.linalg.norm(state.position_m[:2] - (1.5, 0.5)) < 0.3
    assert not telemetry.flying and not telemetry.locked
    assert touchdown.t_s > next(e.t_s for e in result.events if e.kind == "landing") + 1.0


class Events:
    """Collects the loop's events (a minimal flight observer)."""

    def __init__(self) -> None:
        self.kinds: list[str] = []
        self.details: list[tuple[str, str]] = []

    def tick(self, *_: object) -> None: ...

    def decision(self, *_: object) -> None: ...

    def timing(self, *_: object) -> None: ...

    def event(self, now_s: float, kind: str, detail: str, level: str = "info") -> None:
        self.kinds.append(kind)
        self.details.append((kind, detail))


class SlowAfterTwo(DirectPolicy):
    """The direct policy, which from its third decision on takes 1.5 s of wall time."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def propose(self, observation: Observation) -> Waypoint:
        self.calls += 1
        if self.calls > 2:
            time.sleep(1.5)
        return super().propose(observation)


def test_a_decision_slower_than_its_timeout_holds_then_lands() -> None:
    profile = load_sim_profile()
    events = Events()
    with (
        SimWorld(profile, load_scene("empty"), (0.0, 0.0, 1.0)) as world,
        ThreadPoolExecutor(1) as decider,
    ):
        loop = NavigationLoop(
            world.vehicle,
            world.camera,
            world.clock,
            SlowAfterTwo(),
            profile.navigation,
            [world.check],
            observer=events,
            decider=decider,
            failsafe=profile.failsafe,
        )
        result = loop.fly_to((6.0, 0.0, 1.0))
    # The lockstep clock runs far ahead of the sleeping policy: every decision from the
    # third on is late by the simulated second of perception.after_s.
    assert "decision-timeout" in events.kinds, events.kinds
    assert result.outcome == "landed" and not world.collided
    failsafes = [detail for kind, detail in events.details if kind == "failsafe"]
    assert failsafes[0].startswith("hold") and failsafes[-1].startswith("land"), failsafes


def test_the_geofence_keeps_every_segment_inside() -> None:
    profile = load_sim_profile()
    navigation = dataclasses.replace(profile.navigation, timeout_s=8.0)
    # An L-shaped room; the straight line to the goal crosses the missing square.
    fence = Geofence(
        polygon_m=((-1.0, -1.0), (3.0, -1.0), (3.0, 0.0), (0.0, 0.0), (0.0, 2.0), (-1.0, 2.0)),
        floor_m=0.0,
        ceiling_m=2.0,
        margin_m=0.2,
    )
    events = Events()
    with SimWorld(profile, load_scene("empty"), (-0.5, 1.5, 1.0)) as world:
        loop = NavigationLoop(
            world.vehicle,
            world.camera,
            world.clock,
            DirectPolicy(),
            navigation,
            [world.check],
            observer=events,
            fence=fence,
        )
        result = loop.fly_to((2.5, -0.5, 1.0))
        with pytest.raises(GeofenceError, match=r"the goal \[1.0, 1.0, 1.0\] is outside"):
            loop.fly_to((1.0, 1.0, 1.0))
    assert result.outcome == "timeout"  # the direct policy cannot turn the corner
    assert result.inside_fence
    assert fence.contains_path(result.track[:, 1:])
    assert result.track[:, 1].max() > -0.25  # it went as far as the fence lets it: x = -0.2
    assert "geofence" in events.kinds
    for decision in result.decisions:
        assert fence.contains_path(decision.plan.sample_path(64))


def test_the_same_flight_twice_is_identical() -> None:
    first, _ = fly("room", (0, 0, 1), (3, 1, 1.2))
    second, _ = fly("room", (0, 0, 1), (3, 1, 1.2))
    keys = ("final_distance_m", "time_s", "path_length_m", "min_clearance_m", "replans")
    assert [getattr(first, k) for k in keys] == [getattr(second, k) for k in keys]


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    command = [sys.executable, "-m", "sim.fly", *args]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)


def test_sim_fly_writes_the_outcome_json(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    args = ["--scene", "empty", "--start", "0", "0", "1", "--goal", "2", "1", "1"]
    completed = run_cli(*args, "--policy", "direct", "--json", str(out))
    assert completed.returncode == 0, completed.stderr
    assert "SUCCESS" in completed.stdout
    record = json.loads(out.read_text())
    assert set(record) >= OUTCOME_KEYS
    assert record["success"] is True and record["final_distance_m"] <= 0.3


def test_sim_fly_without_arguments_flies_the_shipped_network_in_the_held_out_scene(
    tmp_path: Path,
) -> None:
    out = tmp_path / "out.json"
    completed = run_cli("--json", str(out))
    record = json.loads(out.read_text())
    assert (record["policy"], record["scene"]) == ("learned", "novel_0")
    # Whatever the shipped network does in this episode, the record says it consistently.
    assert record["replans"] >= 2 and record["outcome"] in ("reached", "collided", "timeout")
    assert record["success"] == (record["outcome"] == "reached")
    assert record["collided"] == (record["outcome"] == "collided")
    assert record["final_distance_m"] <= 0.3 or not record["success"]
    assert completed.returncode == (0 if record["success"] else 1), completed.stderr
    assert record["start"] != record["goal"]


def test_sim_fly_refuses_a_missing_or_corrupt_model(tmp_path: Path) -> None:
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a model")
    for path, message in ((tmp_path / "none.pt", "does not exist"), (corrupt, "corrupt")):
        completed = run_cli("--scene", "empty", "--model", str(path))
        assert completed.returncode == 2
        assert str(path) in completed.stderr and message in completed.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scene", "attic"], "unknown scene 'attic'"),
        (["--start", "1.2", "0", "0.5", "--goal", "2", "1", "1"], "inside an obstacle"),
        (["--start", "1", "1", "1"], "give both --start and --goal, or neither"),
        (
            ["--start", "0", "0", "1", "--goal", "nan", "0", "1"],
            "--goal must be three finite numbers",
        ),
        (["--gui"], "--gui needs a display"),
    ],
)
def test_sim_fly_refuses_bad_input_with_a_clear_error(args: list[str], message: str) -> None:
    completed = run_cli("--scene", "room", *args) if args[0] != "--scene" else run_cli(*args)
    assert completed.returncode == 2
    assert message in completed.stderr


def test_an_uploaded_plan_is_timed_from_when_its_upload_ends() -> None:
    """With a plan sink (``vehicle.trajectory: upload``) the firmware starts each plan when
    its start packet arrives, after the upload: the loop's next plan must begin where the
    vehicle's commander is on the previous one, not an upload's time further along."""
    profile = load_sim_profile()
    upload_s = 0.2
    handed: list[tuple[PiecewisePolynomial, float, float]] = []  # plan, upload began, started
    with SimWorld(profile, load_scene("empty"), (0.0, 0.0, 1.0)) as world:
        commander, clock = world.physics.commander, world.clock
        commander.notify_setpoint_stop(clock.now_s(), world.physics.state())  # it holds

        def upload(plan: PiecewisePolynomial) -> None:
            began_s = clock.now_s()
            clock.sleep_until_s(began_s + upload_s)  # the radio's time; the old plan flies on
            commander.fly_plan(plan, clock.now_s())
            handed.append((plan, began_s, clock.now_s()))

        loop = NavigationLoop(
            world.vehicle,
            world.camera,
            clock,
            DirectPolicy(profile.direct_max_step_m),
            profile.navigation,
            [world.check],
            plan_sink=upload,
        )
        result = loop.fly_to((2.0, 0.5, 1.0))
    assert result.outcome == "reached" and len(handed) >= 3
    for (previous, _, started_s), (plan, began_s, _) in itertools.pairwise(handed):
        flown = previous.sample(began_s - started_s).position_m
        assert np.linalg.norm(plan.sample(0.0).position_m - flown) < 1e-9
