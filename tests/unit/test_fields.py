"""Tests of planning.fields: trilinear fields, signed distance, FMM geodesic distance, headings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planning.fields import (
    UNREACHABLE_M,
    GoalFieldCache,
    ScalarField,
    coarse_geodesic_distance,
    coarsened,
    geodesic_distance,
    optimal_heading_rad,
    signed_distance,
)
from planning.occupancy import OccupancyGrid

RES_M = 0.05
ORIGIN_M = np.array([0.025, 0.025, 0.025])
"""Voxel i spans [0.05 i, 0.05 (i + 1)] on every axis: faces on multiples of 5 cm."""


def _grid(occupied: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(ORIGIN_M, RES_M, occupied)


def _doorway_grid() -> OccupancyGrid:
    """4 m x 3 m x 0.2 m; a wall over x in [1.9, 2.1] with a doorway over y in [2.0, 2.4]."""
    occupied = np.zeros((80, 60, 4), dtype=bool)
    occupied[38:42, :, :] = True
    occupied[38:42, 40:48, :] = False
    return _grid(occupied)


def _l_corridor_grid() -> OccupancyGrid:
    """An L corridor 0.6 m wide: along x over y in [0, 0.6], then along y over x in [2.4, 3]."""
    occupied = np.ones((60, 60, 6), dtype=bool)
    occupied[:, :12, :] = False  # first arm, x in [0, 3], y in [0, 0.6]
    occupied[48:, :, :] = False  # second arm, x in [2.4, 3], y in [0, 3]
    return _grid(occupied)


def test_sampling_and_gradient_of_a_linear_field_are_exact() -> None:
    shape = (10, 12, 8)
    centres = ORIGIN_M + RES_M * np.indices(shape).reshape(3, -1).T
    slope = np.array([1.5, -2.0, 0.5])
    field = ScalarField(ORIGIN_M, RES_M, (centres @ slope + 3.0).reshape(shape))
    rng = np.random.default_rng(1)
    points = rng.uniform(ORIGIN_M, ORIGIN_M + RES_M * (np.array(shape) - 1), size=(100, 3))
    assert np.allclose(field.sample(points), points @ slope + 3.0)
    assert np.allclose(field.gradient(points), slope)
    # Outside the grid the value is that of the nearest point inside (clamped).
    outside = np.array([[-1.0, 0.1, 0.1]])
    assert field.sample(outside)[0] == pytest.approx(field.sample(np.array([[0.025, 0.1, 0.1]]))[0])


def test_gradient_never_differences_across_invalid_voxels() -> None:
    values = np.zeros((5, 3, 3))
    values[:, :, :] = np.arange(5.0)[:, None, None]
    values[4] = 1e3  # an "obstacle" value
    valid = np.ones(values.shape, dtype=bool)
    valid[4] = False
    field = ScalarField(np.zeros(3), 1.0, values, valid=valid)
    gradient = field.gradient(np.array([[3.0, 1.0, 1.0], [2.0, 1.0, 1.0]]))
    assert np.allclose(gradient, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])


def test_signed_distance_to_a_wall() -> None:
    occupied = np.zeros((40, 10, 10), dtype=bool)
    occupied[:10] = True  # a wall whose face is the plane x = 0.5 m
    field = signed_distance(_grid(occupied))
    y = z = 0.225
    points = np.array([[0.5 + 0.5, y, z], [0.5 + 0.475, y, z], [0.5, y, z], [0.5 - 0.225, y, z]])
    # 0.5 m and 0.475 m in front of the face, on it, 0.225 m inside (negative).
    assert np.allclose(field.sample(points), [0.5, 0.475, 0.0, -0.225], atol=1e-9)
    assert np.allclose(field.gradient(points[:2]), [[1.0, 0.0, 0.0]] * 2)


def test_signed_distance_without_obstacles_is_far() -> None:
    field = signed_distance(_grid(np.zeros((3, 3, 3), dtype=bool)))
    assert np.all(field.values >= 100.0)


def test_geodesic_distance_through_a_doorway() -> None:
    grid = _doorway_grid()
    start, goal = np.array([0.525, 0.525, 0.075]), np.array([3.525, 0.525, 0.075])
    field = geodesic_distance(grid, goal)
    # Around the doorway's lower edge: its corners (1.9, 2.0) and (2.1, 2.0).
    corner_a, corner_b = np.array([1.9, 2.0]), np.array([2.1, 2.0])
    expected_m = np.linalg.norm(corner_a - start[:2]) + 0.2 + np.linalg.norm(goal[:2] - corner_b)
    assert field.sample(start)[0] == pytest.approx(expected_m, abs=2 * RES_M)
    assert field.sample(goal)[0] == pytest.approx(0.0, abs=1e-9)
    assert np.all(field.values[grid.occupied] == UNREACHABLE_M)


def test_fmm_matches_the_true_geodesic_in_an_l_corridor() -> None:
    grid = _l_corridor_grid()
    goal = np.array([2.725, 2.725, 0.125])
    field = geodesic_distance(grid, goal)
    inner_corner = np.array([2.4, 0.6])
    starts = np.array([[0.325, 0.325, 0.125], [1.025, 0.175, 0.125], [2.525, 0.125, 0.125]])
    for start in starts:
        if start[0] < inner_corner[0]:
            true_m = np.linalg.norm(inner_corner - start[:2]) + np.linalg.norm(
                goal[:2] - inner_corner
            )
        else:  # in sight of the goal
            true_m = float(np.linalg.norm(goal - start))
        assert field.sample(start)[0] == pytest.approx(true_m, rel=0.03)


def test_heading_points_along_the_corridor_toward_the_goal() -> None:
    grid = _l_corridor_grid()
    goal = np.array([2.725, 2.725, 0.125])
    field = geodesic_distance(grid, goal)
    inner_corner = np.array([2.4, 0.6])
    first_arm = np.array([[0.525, 0.325, 0.125], [1.225, 0.275, 0.125], [1.825, 0.325, 0.125]])
    second_arm = np.array([[2.675, 1.225, 0.125], [2.725, 2.025, 0.125]])
    headings = optimal_heading_rad(field, np.vstack([first_arm, second_arm]))
    toward = np.vstack([inner_corner - first_arm[:, :2], goal[:2] - second_arm[:, :2]])
    expected = np.arctan2(toward[:, 1], toward[:, 0])
    error = np.angle(np.exp(1j * (headings - expected)))
    assert np.all(np.abs(error) < math.radians(5.0))
    assert np.all(np.cos(headings[:3]) > math.cos(math.radians(30.0)))  # +x in the first arm
    assert np.all(np.abs(headings[3:] - math.pi / 2) < math.radians(10.0))  # +y in the second


def test_heading_in_free_space_points_at_the_goal() -> None:
    grid = _grid(np.zeros((40, 40, 3), dtype=bool))
    goal = np.array([1.025, 1.025, 0.075])
    field = geodesic_distance(grid, goal)
    points = np.array([[0.2, 0.3, 0.075], [1.8, 0.5, 0.075], [0.6, 1.9, 0.075]])
    toward = goal[:2] - points[:, :2]
    expected = np.arctan2(toward[:, 1], toward[:, 0])
    error = np.angle(np.exp(1j * (optimal_heading_rad(field, points) - expected)))
    assert np.all(np.abs(error) < math.radians(3.0))


def test_cut_off_voxels_are_unreachable_but_finite() -> None:
    occupied = np.zeros((30, 30, 5), dtype=bool)
    occupied[10:20, 10:20, :] = True
    occupied[12:18, 12:18, :] = False  # a hollow room with no door
    grid = _grid(occupied)
    field = geodesic_distance(grid, np.array([0.1, 0.1, 0.1]))
    inside = np.array([[0.775, 0.775, 0.125]])  # a voxel centre
    assert field.sample(inside)[0] == pytest.approx(UNREACHABLE_M)
    assert np.all(np.isfinite(field.gradient(inside)))
    enclosed = geodesic_distance(grid, inside[0])
    assert enclosed.sample(np.array([0.1, 0.1, 0.1]))[0] == pytest.approx(UNREACHABLE_M)
    assert enclosed.sample(inside)[0] == pytest.approx(0.0)


def test_geodesic_rejects_bad_goals() -> None:
    grid = _doorway_grid()
    with pytest.raises(ValueError, match="occupied"):
        geodesic_distance(grid, np.array([2.0, 0.5, 0.1]))
    with pytest.raises(ValueError, match="outside"):
        geodesic_distance(grid, np.array([-1.0, 0.5, 0.1]))


def test_goal_field_cache_computes_each_goal_voxel_once() -> None:
    grid = _doorway_grid()
    cache = GoalFieldCache(grid, capacity=2)
    first = cache.get(np.array([3.51, 0.51, 0.06]))
    assert cache.get(np.array([3.54, 0.54, 0.09])) is first  # same voxel
    second = cache.get(np.array([0.52, 2.52, 0.07]))
    assert second is not first
    cache.get(np.array([3.51, 0.51, 0.06]))  # refreshes the first goal
    cache.get(np.array([1.02, 1.02, 0.07]))  # evicts the least recently used: the second
    assert len(cache) == 2
    assert cache.get(np.array([3.51, 0.51, 0.06])) is first
    assert cache.get(np.array([0.52, 2.52, 0.07])) is not second
    with pytest.raises(ValueError, match="capacity"):
        GoalFieldCache(grid, capacity=0)


def test_one_point_value_and_gradient_equal_the_batched_ones() -> None:
    rng = np.random.default_rng(4)
    field = ScalarField(ORIGIN_M, RES_M, rng.random((9, 7, 5)))
    for point in rng.uniform(-0.1, 0.6, size=(50, 3)):  # inside, and clamped outside
        value, gradient = field.value_and_gradient_at(point)
        assert value == pytest.approx(field.sample(point)[0])
        np.testing.assert_allclose(gradient, field.gradient(point)[0])


def test_coarsening_keeps_every_passage_and_every_thick_obstacle() -> None:
    fine = _doorway_grid()
    coarse = coarsened(fine, 2)
    assert coarse.shape == (40, 30, 2) and coarse.resolution_m == pytest.approx(2 * RES_M)
    np.testing.assert_allclose(coarse.origin_m, ORIGIN_M + 0.5 * RES_M)
    # Every free fine voxel lies in a free coarse voxel (no passage closes) ...
    free_centres = fine.index_to_world(np.argwhere(~fine.occupied))
    assert not coarse.is_occupied(free_centres).any()
    # ... and the 0.2 m wall, two coarse voxels thick, stays closed beside the doorway.
    assert coarse.is_occupied(np.array([[2.0, 1.0, 0.1]]))[0]
    assert not coarse.is_occupied(np.array([[2.0, 2.2, 0.1]]))[0]


def test_the_coarse_field_is_the_fine_one_to_a_few_centimetres_and_never_unreachable() -> None:
    grid = _doorway_grid()
    goal = np.array([3.51, 0.51, 0.11])  # in the voxel centred on (3.525, 0.525, 0.125)
    fine = geodesic_distance(grid, goal)
    coarse = coarse_geodesic_distance(grid, goal, factor=2)
    free = fine.valid & ~grid.occupied
    points = grid.index_to_world(np.argwhere(free))
    difference = np.abs(coarse.sample(points) - fine.sample(points))
    assert np.median(difference) < 0.03 and difference.max() < 0.15
    # Beside the doorway's jambs the fine field reads unreachable voxels, the coarse never.
    assert coarse.sample(points).max() < 0.5 * UNREACHABLE_M
    # A field depends only on the goal's fine voxel.
    same_voxel = coarse_geodesic_distance(grid, goal + 0.02, factor=2)
    np.testing.assert_array_equal(same_voxel.values, coarse.values)


def test_a_coarse_field_of_factor_one_is_the_fine_field() -> None:
    grid = _l_corridor_grid()
    goal = np.array([2.7, 2.7, 0.15])
    np.testing.assert_allclose(
        coarse_geodesic_distance(grid, goal, factor=1).values,
        geodesic_distance(grid, goal).values,
    )
    with pytest.raises(ValueError, match="factor"):
        coarse_geodesic_distance(grid, goal, factor=0)
