"""Tests of planning.slope_paths: distances and paths that never climb or dive too steeply."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planning.fields import GoalFieldCache, geodesic_distance
from planning.occupancy import OccupancyGrid
from planning.slope_paths import SlopeLimitedPaths, slope_limited_paths, step_offsets

RES_M = 0.05
ORIGIN_M = np.array([0.025, 0.025, 0.025])
SLOPE_DEG = 44.0


def _grid(occupied: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(ORIGIN_M, RES_M, occupied)


def _two_floors() -> OccupancyGrid:
    """3 m x 1 m x 1.2 m; a slab over z in [0.5, 0.7] with a 0.1 m square hole at x 0.4,
    y 0.5, and the slab's last metre (x in [2, 3]) open."""
    occupied = np.zeros((60, 20, 24), dtype=bool)
    occupied[:40, :, 10:14] = True
    occupied[8:10, 10:12, 10:14] = False  # the hole: x in [0.4, 0.5], y in [0.5, 0.6]
    return _grid(occupied)


def _steps_within_slope(path: np.ndarray) -> bool:
    steps = np.diff(path, axis=0)
    limit = math.tan(math.radians(SLOPE_DEG)) * np.hypot(steps[:, 0], steps[:, 1])
    return bool(np.all(np.abs(steps[:, 2]) <= limit + 1e-9))


def test_the_steps_keep_to_the_slope() -> None:
    offsets = step_offsets(math.tan(math.radians(SLOPE_DEG)))
    climbs = offsets[offsets[:, 2] != 0]
    assert len(offsets) == 56 and len(climbs) == 40
    horizontal = np.hypot(climbs[:, 0], climbs[:, 1])
    assert np.all(horizontal >= 1.0 / math.tan(math.radians(SLOPE_DEG)))
    # At 46 degrees the steps one up and one across are allowed too.
    assert len(step_offsets(math.tan(math.radians(46.0)))) == 64


def test_level_distance_is_close_to_euclidean() -> None:
    goal = np.array([0.15, 0.15, 0.15])  # a coarse voxel's centre
    paths = slope_limited_paths(_grid(np.zeros((60, 40, 8), dtype=bool)), goal, SLOPE_DEG)
    points = np.array([[2.85, 0.15, 0.15], [1.95, 1.85, 0.15], [0.95, 1.45, 0.15]])
    exact = np.linalg.norm(points - goal, axis=1)
    assert np.allclose(paths.field.sample(points), exact, rtol=0.03)


def test_a_goal_straight_below_is_reached_along_the_slope() -> None:
    grid = _grid(np.zeros((40, 40, 40), dtype=bool))
    goal = np.array([1.0, 1.0, 0.2])
    start = np.array([1.0, 1.0, 1.2])
    paths = slope_limited_paths(grid, goal, SLOPE_DEG)
    # Isotropic: 1 m. Along the slope at least 1 m / sin(44 deg) = 1.44 m.
    assert geodesic_distance(grid, goal).sample(start)[0] == pytest.approx(1.0, abs=0.03)
    assert paths.field.sample(start)[0] >= 1.0 / math.sin(math.radians(SLOPE_DEG)) - 0.02
    path = paths.path_from(start)
    assert _steps_within_slope(path)
    assert np.linalg.norm(path[-1] - goal) < 0.1


def test_the_path_leaves_a_shaft_it_cannot_fly_down_for_the_open_end() -> None:
    grid = _two_floors()
    goal = np.array([0.45, 0.55, 0.25])
    start = np.array([0.45, 0.55, 0.95])
    # Fast Marching goes straight down the hole ...
    assert geodesic_distance(grid, goal).sample(start)[0] < 0.8
    # ... which no step within the slope can: the way down is the open end beyond x 2 m.
    paths = slope_limited_paths(grid, goal, SLOPE_DEG)
    assert paths.field.sample(start)[0] > 3.0
    path = paths.path_from(start)
    assert _steps_within_slope(path)
    assert path[:, 0].max() > 2.0
    assert not grid.is_occupied(path).any()


def test_blocked_voxels_carry_finite_distances_that_grow_away_from_the_free_ones() -> None:
    paths = slope_limited_paths(_two_floors(), [0.45, 0.55, 0.25], SLOPE_DEG)
    inside_slab = paths.field.sample(np.array([[1.0, 0.5, 0.6]]))[0]
    above = paths.field.sample(np.array([[1.0, 0.5, 0.8]]))[0]
    below = paths.field.sample(np.array([[1.0, 0.5, 0.4]]))[0]
    assert np.isfinite(inside_slab) and inside_slab > min(above, below)
    # A path asked for from inside the slab starts at the nearest reachable voxel.
    path = paths.path_from([1.0, 0.5, 0.6])
    assert not _two_floors().is_occupied(path).any()
    assert np.linalg.norm(path[0] - [1.0, 0.5, 0.6]) <= 0.2


def test_the_cache_keeps_one_set_of_paths_per_goal_voxel() -> None:
    cache: GoalFieldCache[SlopeLimitedPaths] = GoalFieldCache(
        _two_floors(), compute=lambda grid, goal: slope_limited_paths(grid, goal, SLOPE_DEG)
    )
    first = cache.get([0.45, 0.55, 0.25])
    assert cache.get([0.46, 0.56, 0.26]) is first and len(cache) == 1


def test_bad_slopes_are_refused() -> None:
    for slope in (0.0, 90.0, -5.0):
        with pytest.raises(ValueError, match="max_slope_deg"):
            slope_limited_paths(_two_floors(), [0.45, 0.55, 0.25], slope)
