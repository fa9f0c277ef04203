"""Tests of planning.occupancy: voxel indexing, out-of-bounds, inflation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planning.occupancy import OccupancyGrid

RES_M = 0.05


def _grid(shape: tuple[int, int, int] = (20, 30, 10)) -> OccupancyGrid:
    return OccupancyGrid(np.array([-0.5, 1.0, 0.025]), RES_M, np.zeros(shape, dtype=bool))


def test_world_index_round_trip() -> None:
    grid = _grid()
    rng = np.random.default_rng(0)
    indices = rng.integers(0, grid.shape, size=(200, 3))
    assert np.array_equal(grid.world_to_index(grid.index_to_world(indices)), indices)
    points = rng.uniform(grid.bounds_min_m, grid.bounds_max_m, size=(200, 3))
    centres = grid.index_to_world(grid.world_to_index(points))
    assert np.all(np.abs(centres - points) <= RES_M / 2 + 1e-12)
    assert grid.in_bounds(points).all()


def test_bounds_are_the_outer_faces() -> None:
    grid = _grid((20, 30, 10))
    assert np.allclose(grid.bounds_min_m, [-0.525, 0.975, 0.0])
    assert np.allclose(grid.bounds_max_m, [-0.525 + 1.0, 0.975 + 1.5, 0.5])
    inside = grid.bounds_max_m - 1e-6
    outside = grid.bounds_max_m + np.array([1e-6, -1e-6, -1e-6])
    assert grid.in_bounds(np.array([inside, outside])).tolist() == [True, False]


def test_out_of_bounds_counts_as_occupied() -> None:
    grid = _grid()
    points = np.array([[0.0, 1.5, 0.2], [-2.0, 1.5, 0.2], [0.0, 1.5, -0.01], [0.0, 9.0, 0.2]])
    assert grid.is_occupied(points).tolist() == [False, True, True, True]
    assert grid.in_bounds(points).tolist() == [True, False, False, False]
    assert grid.is_occupied(np.array([0.0, 1.5, 0.2])).shape == (1,)


def test_is_occupied_reads_the_voxel() -> None:
    occupied = np.zeros((4, 4, 4), dtype=bool)
    occupied[1, 2, 3] = True
    grid = OccupancyGrid(np.zeros(3), 1.0, occupied)
    points = np.array([[1.2, 1.8, 3.4], [1.6, 2.0, 3.0], [1.0, 2.0, 2.4]])
    assert grid.is_occupied(points).tolist() == [True, False, False]


def test_inflating_one_voxel_gives_a_ball() -> None:
    size, radius_voxels = 31, 10
    occupied = np.zeros((size, size, size), dtype=bool)
    occupied[15, 15, 15] = True
    grid = OccupancyGrid(np.zeros(3), RES_M, occupied)
    inflated = grid.inflated(radius_voxels * RES_M)
    ball_voxels = 4.0 / 3.0 * math.pi * radius_voxels**3
    assert inflated.occupied.sum() == pytest.approx(ball_voxels, rel=0.02)
    offsets = np.argwhere(inflated.occupied) - 15
    assert np.linalg.norm(offsets, axis=1).max() <= radius_voxels + 1e-9
    assert inflated.occupied[15 + radius_voxels, 15, 15]  # exactly on the radius
    assert not inflated.occupied[15 + radius_voxels, 1 + 15, 15]
    assert not grid.occupied[15 + radius_voxels, 15, 15]  # the original is untouched


def test_inflation_below_one_voxel_changes_nothing() -> None:
    occupied = np.zeros((5, 5, 5), dtype=bool)
    occupied[2, 2, 2] = True
    grid = OccupancyGrid(np.zeros(3), RES_M, occupied)
    assert np.array_equal(grid.inflated(0.0).occupied, occupied)
    assert np.array_equal(grid.inflated(0.9 * RES_M).occupied, occupied)
    assert grid.inflated(RES_M).occupied.sum() == 7
    with pytest.raises(ValueError, match="radius_m"):
        grid.inflated(-0.1)


def test_free_points_are_the_free_voxel_centres() -> None:
    occupied = np.zeros((3, 4, 5), dtype=bool)
    occupied[0] = True
    grid = OccupancyGrid(np.array([1.0, 2.0, 3.0]), 0.1, occupied)
    free = grid.free_points()
    assert free.shape == (2 * 4 * 5, 3)
    assert not grid.is_occupied(free).any()
    assert np.allclose(free.min(axis=0), [1.1, 2.0, 3.0])


def test_arrays_are_copied_and_read_only() -> None:
    occupied = np.zeros((2, 2, 2), dtype=bool)
    grid = OccupancyGrid(np.zeros(3), 1.0, occupied)
    occupied[0, 0, 0] = True
    assert not grid.occupied[0, 0, 0]
    with pytest.raises(ValueError):
        grid.occupied[0, 0, 0] = True


@pytest.mark.parametrize(
    ("origin", "resolution", "occupied", "message"),
    [
        ([0.0, 0.0], 0.1, np.zeros((2, 2, 2)), "origin_m"),
        ([0.0, 0.0, np.nan], 0.1, np.zeros((2, 2, 2)), "origin_m"),
        ([0.0, 0.0, 0.0], 0.0, np.zeros((2, 2, 2)), "resolution_m"),
        ([0.0, 0.0, 0.0], 0.1, np.zeros((2, 2)), "3-D"),
        ([0.0, 0.0, 0.0], 0.1, np.zeros((2, 0, 2)), "3-D"),
    ],
)
def test_invalid_grids_are_rejected(
    origin: list[float], resolution: float, occupied: np.ndarray, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        OccupancyGrid(np.array(origin), resolution, occupied)


def test_points_must_be_n_by_3() -> None:
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        _grid().is_occupied(np.zeros((4, 2)))


def test_a_cropped_grid_keeps_its_voxels_where_they_were() -> None:
    rng = np.random.default_rng(2)
    grid = OccupancyGrid(np.array([0.05, 0.05, 0.05]), 0.1, rng.random((20, 10, 5)) < 0.3)
    part = grid.cropped([0.42, 0.22, -1.0], [1.22, 0.62, 9.0])
    assert part.shape == (9, 5, 5)  # x 0.4..1.3 and y 0.2..0.7 hold the corners; z clipped
    centres = part.index_to_world(np.argwhere(np.ones(part.shape, dtype=bool)))
    np.testing.assert_array_equal(part.is_occupied(centres), grid.is_occupied(centres))
    far = grid.cropped([50.0, 50.0, 50.0], [60.0, 60.0, 60.0])
    assert far.shape == (1, 1, 1)  # clipped to the grid's last voxel
