"""Tests of planning.astar: shortest voxel paths, the field heuristic, shortcuts."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from planning.astar import NoPathError, astar, path_length_m, shortcut
from planning.fields import geodesic_distance
from planning.occupancy import OccupancyGrid

RES_M = 0.05
ORIGIN_M = np.array([0.025, 0.025, 0.025])
START_M = np.array([0.525, 0.525, 0.075])
GOAL_M = np.array([3.525, 0.525, 0.075])


def _doorway_grid() -> OccupancyGrid:
    """4 m x 3 m x 0.2 m; a wall over x in [1.9, 2.1] with a doorway over y in [2.0, 2.4]."""
    occupied = np.zeros((80, 60, 4), dtype=bool)
    occupied[38:42, :, :] = True
    occupied[38:42, 40:48, :] = False
    return OccupancyGrid(ORIGIN_M, RES_M, occupied)


def _check_path(grid: OccupancyGrid, path: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
    """Free voxel centres, 26-connected, from the start's voxel to the goal's."""
    assert not grid.is_occupied(path).any()
    indices = grid.world_to_index(path)
    assert np.array_equal(grid.index_to_world(indices), path)  # voxel centres
    assert np.array_equal(indices[0], grid.world_to_index(start)[0])
    assert np.array_equal(indices[-1], grid.world_to_index(goal)[0])
    steps = np.abs(np.diff(indices, axis=0))
    assert np.all(steps.max(axis=1) == 1)


def test_path_goes_through_the_doorway() -> None:
    grid = _doorway_grid()
    path = astar(grid, START_M, GOAL_M)
    _check_path(grid, path, START_M, GOAL_M)
    in_wall = (path[:, 0] > 1.9) & (path[:, 0] < 2.1)
    assert in_wall.any()
    assert np.all((path[in_wall, 1] > 2.0) & (path[in_wall, 1] < 2.4))


def test_path_length_is_close_to_the_geodesic_distance() -> None:
    grid = _doorway_grid()
    geodesic_m = geodesic_distance(grid, GOAL_M).sample(START_M)[0]
    path = astar(grid, START_M, GOAL_M)
    # A voxel path zig-zags a little: never shorter, at most a few % longer.
    assert geodesic_m * 0.99 <= path_length_m(path) <= geodesic_m * 1.06
    smooth = shortcut(grid, path)
    assert path_length_m(smooth) == pytest.approx(geodesic_m, rel=0.02)


def test_field_heuristic_gives_a_near_shortest_path() -> None:
    grid = _doorway_grid()
    field = geodesic_distance(grid, GOAL_M)
    optimal_m = path_length_m(astar(grid, START_M, GOAL_M))
    path = astar(grid, START_M, GOAL_M, heuristic=field)
    _check_path(grid, path, START_M, GOAL_M)
    assert optimal_m - 1e-9 <= path_length_m(path) <= 1.1 * optimal_m


def test_field_on_other_voxels_is_sampled() -> None:
    grid = _doorway_grid()
    coarse_occupied = grid.occupied[::2, ::2, ::2]
    coarse = OccupancyGrid(ORIGIN_M + RES_M / 2, 2 * RES_M, coarse_occupied)
    field = geodesic_distance(coarse, GOAL_M)
    path = astar(grid, START_M, GOAL_M, heuristic=field)
    _check_path(grid, path, START_M, GOAL_M)


def test_a_reused_field_gives_each_search_the_path_of_a_fresh_field() -> None:
    """A field and a grid are prepared once per search pair; later searches reuse that."""
    grid = _doorway_grid()
    closed = grid.occupied.copy()
    closed[38:42, 40:48, :] = True
    closed[38:42, 10:18, :] = False  # the door moves to y in [0.5, 0.9]
    other = OccupancyGrid(ORIGIN_M, RES_M, closed)
    field = geodesic_distance(grid, GOAL_M)
    for start in (START_M, np.array([0.525, 2.525, 0.125])):
        fresh = geodesic_distance(grid, GOAL_M)
        assert np.array_equal(astar(grid, start, GOAL_M, field), astar(grid, start, GOAL_M, fresh))
    # The same field on a grid with the same voxels but another wall: that grid's obstacles.
    path = astar(other, START_M, GOAL_M, field)
    _check_path(other, path, START_M, GOAL_M)
    in_wall = (path[:, 0] > 1.9) & (path[:, 0] < 2.1)
    assert np.all((path[in_wall, 1] > 0.5) & (path[in_wall, 1] < 0.9))


def test_straight_path_in_free_space() -> None:
    grid = OccupancyGrid(ORIGIN_M, RES_M, np.zeros((20, 20, 20), dtype=bool))
    start, goal = np.array([0.025, 0.025, 0.025]), np.array([0.525, 0.525, 0.525])
    path = astar(grid, start, goal)
    assert len(path) == 11
    assert path_length_m(path) == pytest.approx(10 * math.sqrt(3) * RES_M)
    single = astar(grid, start, start + 0.01)
    assert single.shape == (1, 3)


def test_enclosed_goal_has_no_path() -> None:
    occupied = np.zeros((30, 30, 10), dtype=bool)
    occupied[10:20, 10:20, 2:8] = True
    occupied[12:18, 12:18, 4:6] = False  # a closed box around the goal
    grid = OccupancyGrid(ORIGIN_M, RES_M, occupied)
    start, goal = np.array([0.1, 0.1, 0.1]), np.array([0.775, 0.775, 0.225])
    with pytest.raises(NoPathError, match="goal"):
        astar(grid, start, goal)
    with pytest.raises(NoPathError, match="no free path"):
        astar(grid, start, goal, heuristic=geodesic_distance(grid, start))


@pytest.mark.parametrize(
    ("start", "goal", "message"),
    [
        ([2.0, 0.5, 0.1], GOAL_M, "start .* occupied"),
        (START_M, [2.0, 0.5, 0.1], "goal .* occupied"),
        ([-1.0, 0.5, 0.1], GOAL_M, "start .* outside"),
        (START_M, [3.5, 9.0, 0.1], "goal .* outside"),
    ],
)
def test_blocked_ends_raise(start: object, goal: object, message: str) -> None:
    with pytest.raises(NoPathError, match=message):
        astar(_doorway_grid(), start, goal)


def test_shortcut_keeps_free_segments_and_ends() -> None:
    grid = _doorway_grid()
    path = astar(grid, START_M, GOAL_M)
    smooth = shortcut(grid, path)
    assert 2 < len(smooth) < len(path)
    assert np.array_equal(smooth[0], path[0]) and np.array_equal(smooth[-1], path[-1])
    for a, b in itertools.pairwise(smooth):
        samples = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        assert not grid.is_occupied(samples).any()
    assert path_length_m(smooth) < path_length_m(path)


def test_path_length() -> None:
    assert path_length_m(np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 2.0]])) == 7.0
    assert path_length_m(np.zeros((1, 3))) == 0.0
    with pytest.raises(ValueError, match="path"):
        path_length_m(np.zeros((2, 2)))
