"""The expert's cost terms and choice, on a hand-made map with one wall."""

from __future__ import annotations

import numpy as np
import pytest

from flight.frames import heading_to_world
from flight.types import FlatState, Observation, VehicleState, Waypoint
from planning.expert import (
    DESCENT_STEP_M,
    ExpertConfig,
    ExpertMaps,
    ExpertPolicy,
    descent_path,
)
from planning.fields import GoalFieldCache, signed_distance
from planning.minsnap import MotionLimits
from planning.occupancy import OccupancyGrid
from planning.view_cone import ViewCone, in_view

RESOLUTION_M = 0.05
RADIUS_M = 0.07
LIMITS = MotionLimits(1.0, 2.0, 1.5, 0.5)
CONE = ViewCone(88.0, 88.0, 0.3, 1.5, 0.0, 90.0)
GOAL = np.array([3.5, 1.0, 1.0])
START = np.array([0.5, 1.0, 1.0])


@pytest.fixture(scope="module")
def maps() -> ExpertMaps:
    """A 4 m x 4 m x 2 m box with a wall at x = 2 m from y = 0 to y = 2.5 m."""
    shape = (80, 80, 40)
    occupied = np.zeros(shape, dtype=bool)
    occupied[:, :, 0] = True  # floor
    x = np.arange(shape[0]) * RESOLUTION_M
    y = np.arange(shape[1]) * RESOLUTION_M
    wall_x = (x >= 1.95) & (x <= 2.05)
    wall_y = y <= 2.5
    occupied[np.ix_(wall_x, wall_y, np.ones(shape[2], bool))] = True
    raw = OccupancyGrid(np.zeros(3), RESOLUTION_M, occupied)
    planning = raw.inflated(RADIUS_M)
    return ExpertMaps(planning, signed_distance(raw), GoalFieldCache(planning), RADIUS_M)


def expert(maps: ExpertMaps) -> ExpertPolicy:
    return ExpertPolicy(maps, LIMITS, CONE, ExpertConfig(), seed=1)


def test_obstacle_cost_grows_inside_the_cutoff(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    start = FlatState.at_rest(np.array([1.2, 1.0, 1.0]))
    near_wall = [1.65, 1.0, 1.0, 0.0]  # 0.3 m from the wall's face
    clear = [1.2, 2.0, 1.0, 0.0]
    scores = expert(maps).score(start, np.array([near_wall, clear]), field)
    assert scores.obstacle_cost[0] > 0.1
    assert scores.obstacle_cost[1] == pytest.approx(0.0, abs=1e-9)
    assert scores.min_clearance_m[0] == pytest.approx(0.3 - RADIUS_M, abs=0.06)


def test_progress_cost_rewards_geodesic_progress(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    start = FlatState.at_rest(START)
    # Toward the wall's open end is progress; straight at the wall (the Euclidean
    # direction to the goal) is much less.
    around = [1.0, 2.0, 1.0, np.pi / 2]
    straight = [1.5, 1.0, 1.0, 0.0]
    back = [0.5, 0.3, 1.0, 0.0]
    scores = expert(maps).score(start, np.array([around, straight, back]), field)
    assert scores.progress_cost[0] < scores.progress_cost[1] < 0.0 < scores.progress_cost[2]


def test_heading_cost_is_lowest_along_the_field(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    start = FlatState.at_rest(np.array([3.0, 3.2, 1.0]), yaw_rad=-np.pi / 2)
    # Past the wall's end the geodesic runs down toward the goal (-y).
    aligned = [3.0, 2.6, 1.0, -np.pi / 2]
    opposed = [3.0, 2.6, 1.0, np.pi / 2]
    scores = expert(maps).score(start, np.array([aligned, opposed]), field)
    assert scores.heading_cost[0] < 0.3 < scores.heading_cost[1]


def test_a_trajectory_into_the_wall_is_infeasible(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    start = FlatState.at_rest(np.array([1.5, 1.0, 1.0]))
    through = [2.5, 1.0, 1.0, 0.0]
    scores = expert(maps).score(start, np.array([through]), field)
    assert not scores.feasible[0]


def observe(position: np.ndarray, yaw_rad: float, goal: np.ndarray) -> Observation:
    quat = np.array([0.0, 0.0, np.sin(yaw_rad / 2), np.cos(yaw_rad / 2)])
    state = VehicleState(0.0, position, np.zeros(3), quat, np.zeros(3))
    return Observation(
        stamp_s=0.0,
        image=None,
        goal_heading_m=goal - position,
        velocity_heading_mps=np.zeros(3),
        yaw_rate_radps=0.0,
        state=state,
        goal_world_m=goal,
        plan_start=FlatState.at_rest(position, yaw_rad),
    )


def test_the_expert_picks_a_visible_feasible_waypoint_around_the_wall(maps: ExpertMaps) -> None:
    policy = expert(maps)
    waypoint = policy.propose(observe(START, np.pi / 4, GOAL))
    assert policy.last_scores is not None and policy.last_scores.feasible.any()
    assert in_view(waypoint.position_m[None], CONE)[0]
    world = START + np.array(
        [
            np.cos(np.pi / 4) * waypoint.position_m[0] - np.sin(np.pi / 4) * waypoint.position_m[1],
            np.sin(np.pi / 4) * waypoint.position_m[0] + np.cos(np.pi / 4) * waypoint.position_m[1],
            waypoint.position_m[2],
        ]
    )
    assert world[1] > START[1] + 0.2  # heads for the wall's open end, not into it


def test_with_the_path_behind_it_turns_in_place(maps: ExpertMaps) -> None:
    waypoint = expert(maps).propose(observe(START, np.pi, GOAL))
    assert np.linalg.norm(waypoint.position_m) == 0.0
    assert abs(waypoint.yaw_rad) > np.pi / 2


def chosen_target(position: np.ndarray, yaw_rad: float, waypoint: Waypoint) -> np.ndarray:
    """The world-frame target ``[x, y, z, yaw]`` of a waypoint proposed at a pose."""
    offset = heading_to_world(waypoint.position_m, yaw_rad)
    return np.append(position + offset, yaw_rad + waypoint.yaw_rad)


def test_a_preferred_clearance_gives_the_corner_a_wide_berth(maps: ExpertMaps) -> None:
    position, yaw = np.array([1.2, 2.4, 1.0]), 0.0  # short of the wall's end at (2.0, 2.5)
    field = maps.goal_fields.get(GOAL)
    start = FlatState.at_rest(position, yaw)
    clearance_m, progress = [], []
    for preferred in (None, 0.3):
        config = ExpertConfig(preferred_clearance_m=preferred)
        policy = ExpertPolicy(maps, LIMITS, CONE, config, seed=1)
        target = chosen_target(position, yaw, policy.propose(observe(position, yaw, GOAL)))
        scores = policy.score(start, target[None], field)
        clearance_m.append(float(scores.min_clearance_m[0]))
        progress.append(float(scores.progress_cost[0]))
    assert clearance_m[0] < 0.3 <= clearance_m[1]
    assert progress[1] < 0.0  # still makes progress


def test_a_preferred_clearance_must_exceed_the_minimum() -> None:
    with pytest.raises(ValueError, match="preferred_clearance_m"):
        ExpertConfig(min_clearance_m=0.2, preferred_clearance_m=0.15)


def test_a_slope_limit_must_lie_between_level_and_vertical() -> None:
    with pytest.raises(ValueError, match="max_path_slope_deg"):
        ExpertConfig(max_path_slope_deg=90.0)


def test_with_a_slope_limit_it_takes_the_ramp_instead_of_the_shaft() -> None:
    """Above a hole in a floor, the goal below: the way the view cone allows is round the
    floor's open end, not straight down the hole."""
    shape = (80, 30, 48)  # 4 m x 1.5 m x 2.4 m
    occupied = np.zeros(shape, dtype=bool)
    occupied[:, :, 0] = True
    occupied[:52, :, 22:26] = True  # a floor over z in [1.1, 1.3], open beyond x 2.6 m
    occupied[12:18, 12:18, 22:26] = False  # a 0.3 m hole at x, y in [0.6, 0.9]
    raw = OccupancyGrid(np.zeros(3), RESOLUTION_M, occupied)
    planning = raw.inflated(RADIUS_M)
    shaft = ExpertMaps(planning, signed_distance(raw), GoalFieldCache(planning), RADIUS_M)
    start, goal = np.array([0.75, 0.75, 1.8]), np.array([0.75, 0.75, 0.6])
    advance_m = []
    for slope in (None, 44.0):
        policy = ExpertPolicy(shaft, LIMITS, CONE, ExpertConfig(max_path_slope_deg=slope), seed=1)
        advance_m.append(policy.propose(observe(start, 0.0, goal)).position_m[0])
    assert advance_m[0] < 0.2 < advance_m[1]


def test_the_descent_path_goes_round_the_wall_and_ends_at_the_goal(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    path = descent_path(field, START, GOAL, length_m=20.0)
    assert path is not None
    np.testing.assert_array_equal(path[-1], GOAL)
    assert not maps.planning_grid.is_occupied(path).any()
    assert path[:, 1].max() > 2.5  # round the wall's open end (the wall ends at y = 2.5 m)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps[:-1] == pytest.approx(DESCENT_STEP_M)
    # A short walk stops after its length, still on the way.
    short = descent_path(field, START, GOAL, length_m=1.3)
    assert short is not None and len(short) == 1 + round(1.3 / DESCENT_STEP_M)
    np.testing.assert_allclose(short, path[: len(short)])


def test_no_descent_from_where_the_goal_cannot_be_reached(maps: ExpertMaps) -> None:
    field = maps.goal_fields.get(GOAL)
    inside_the_floor = np.array([1.0, 1.0, 0.0])
    assert descent_path(field, inside_the_floor, GOAL, length_m=1.0) is None


@pytest.mark.parametrize("method", ["descent", "astar"])
def test_both_path_methods_lead_round_the_wall(maps: ExpertMaps, method: str) -> None:
    policy = ExpertPolicy(maps, LIMITS, CONE, ExpertConfig(path_method=method), seed=1)
    waypoint = policy.propose(observe(START, 0.0, GOAL))
    target = START + heading_to_world(waypoint.position_m, 0.0)
    assert target[1] > START[1] + 0.3  # toward the wall's open end, not straight at the wall


def test_proposing_several_views_at_once_gives_each_one_s_waypoint(maps: ExpertMaps) -> None:
    poses = [(START, np.pi / 4), (START, np.pi), (np.array([1.2, 2.4, 1.0]), 0.0)]
    observations = [observe(position, yaw, GOAL) for position, yaw in poses]
    one_by_one = expert(maps)
    alone = [one_by_one.propose(observation) for observation in observations]
    batched = expert(maps).propose_many(observations)
    assert len(batched) == 3
    for single, together in zip(alone, batched, strict=True):
        np.testing.assert_allclose(together.position_m, single.position_m, atol=1e-12)
        assert together.yaw_rad == pytest.approx(single.yaw_rad, abs=1e-12)
    assert np.linalg.norm(batched[1].position_m) == 0.0  # the view facing away turns in place


def test_proposing_at_once_refuses_views_of_different_goals(maps: ExpertMaps) -> None:
    observations = [observe(START, 0.0, GOAL), observe(START, 0.0, GOAL + 0.5)]
    with pytest.raises(ValueError, match="one goal"):
        expert(maps).propose_many(observations)
