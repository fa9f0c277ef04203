"""Tests of sim.voxelise: voxelising a PyBullet world against its known geometry.

Bounds start at (0, 0, -0.1) with 5 cm voxels, so voxel faces lie on multiples of 5 cm
and voxel (i, j, k) spans x in [0.05 i, 0.05 (i + 1)], z in [0.05 k - 0.1, ...].
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as p
import pybullet_data
import pytest

from planning.occupancy import OccupancyGrid
from sim.voxelise import occupancy_from_world

RES_M = 0.05
BOUNDS_MIN_M = (0.0, 0.0, -0.1)
BOUNDS_MAX_M = (3.0, 3.5, 2.0)
FLOOR_LAYERS = 2
"""Voxel layers below z = 0."""


def _box(client: int, center: tuple[float, ...], half: tuple[float, ...], yaw: float = 0.0) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    orientation = p.getQuaternionFromEuler((0.0, 0.0, yaw))
    return int(p.createMultiBody(0.0, shape, -1, center, orientation, physicsClientId=client))


@pytest.fixture(scope="module")
def world() -> Iterator[tuple[int, int]]:
    """A client with a floor plane, furniture and an ignored box; yields (client, ignored)."""
    client = p.connect(p.DIRECT)
    p.createMultiBody(
        0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client), physicsClientId=client
    )
    _box(client, (1.0, 1.0, 0.5), (0.2, 0.3, 0.5))  # x [0.8, 1.2], y [0.7, 1.3], z [0, 1]
    pole = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.015, height=1.5, physicsClientId=client)
    p.createMultiBody(0.0, pole, -1, (2.01, 1.01, 0.75), physicsClientId=client)
    # A table as one link of touching boxes: a slab (z [0.70, 0.74]) on four legs.
    legs = [(sx * 0.35, sy * 0.25, 0.35) for sx in (-1, 1) for sy in (-1, 1)]
    table = p.createCollisionShapeArray(
        [p.GEOM_BOX] * 5,
        halfExtents=[[0.4, 0.3, 0.02]] + [[0.02, 0.02, 0.35]] * 4,
        collisionFramePositions=[[0.0, 0.0, 0.72], *legs],
        physicsClientId=client,
    )
    p.createMultiBody(0.0, table, -1, (1.0, 2.5, 0.0), physicsClientId=client)
    cube = p.createCollisionShape(
        p.GEOM_MESH,
        fileName=f"{pybullet_data.getDataPath()}/cube.obj",
        meshScale=[0.5] * 3,
        flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
        physicsClientId=client,
    )  # a triangle mesh: x, y [2.25, 2.75], z [1.25, 1.75]
    p.createMultiBody(0.0, cube, -1, (2.5, 2.5, 1.5), physicsClientId=client)
    _box(client, (2.52, 0.5, 0.5), (0.005, 0.25, 0.5))  # a 1 cm plate, x [2.515, 2.525]
    _box(client, (0.5, 0.3, 1.5), (0.2, 0.2, 0.2), yaw=np.pi / 4)  # a turned cube
    ignored = _box(client, (0.5, 2.0, 0.5), (0.1, 0.1, 0.1))
    yield client, ignored
    p.disconnect(client)


@pytest.fixture(scope="module")
def grid(world: tuple[int, int]) -> OccupancyGrid:
    client, ignored = world
    return occupancy_from_world(
        client, BOUNDS_MIN_M, BOUNDS_MAX_M, RES_M, ignore_body_ids=[ignored]
    )


def _occupied(grid: OccupancyGrid, *points: tuple[float, float, float]) -> list[bool]:
    return grid.is_occupied(np.array(points)).tolist()


def test_grid_geometry(grid: OccupancyGrid) -> None:
    assert grid.shape == (60, 70, 42)
    assert np.allclose(grid.bounds_min_m, BOUNDS_MIN_M)
    assert np.allclose(grid.origin_m, [0.025, 0.025, -0.075])


def test_box_voxels_are_exactly_the_box(grid: OccupancyGrid) -> None:
    box = grid.occupied[16:24, 14:26, 2:22]
    assert box.all()
    around = grid.occupied[14:26, 12:28, 2:24].copy()
    around[2:10, 2:14, :20] = False
    assert not around.any()


def test_floor_fills_only_below_zero(grid: OccupancyGrid) -> None:
    assert grid.occupied[:, :, :FLOOR_LAYERS].all()
    assert _occupied(grid, (0.3, 3.3, -0.03), (0.3, 3.3, 0.03), (2.8, 3.4, 0.001)) == [
        True,
        False,
        False,
    ]


def test_thin_pole_is_occupied(grid: OccupancyGrid) -> None:
    column = grid.occupied[40, 20, FLOOR_LAYERS : FLOOR_LAYERS + 30]  # z in [0, 1.5]
    assert column.all()
    assert not grid.occupied[40, 20, FLOOR_LAYERS + 30 :].any()
    assert not grid.occupied[38, 18:23, FLOOR_LAYERS:].any()
    assert not grid.occupied[42, 18:23, FLOOR_LAYERS:].any()


def test_table_top_is_occupied_and_the_space_under_it_free(grid: OccupancyGrid) -> None:
    assert _occupied(grid, (1.0, 2.5, 0.72), (0.7, 2.3, 0.72), (1.37, 2.77, 0.72)) == [True] * 3
    assert not any(_occupied(grid, (1.0, 2.5, 0.1), (1.0, 2.5, 0.6), (1.2, 2.4, 0.675)))
    assert not any(_occupied(grid, (1.0, 2.5, 0.76), (1.0, 2.5, 1.2)))
    assert all(_occupied(grid, (1.35, 2.75, 0.3), (0.65, 2.25, 0.05)))  # legs


def test_triangle_mesh_is_solid(grid: OccupancyGrid) -> None:
    i, j, k = slice(45, 55), slice(45, 55), slice(27, 37)  # x, y [2.25, 2.75], z [1.25, 1.75]
    assert grid.occupied[i, j, k].all()
    assert grid.occupied[44:56, 44:56, 26:38].sum() == 10 * 10 * 10


def test_thin_plate_is_caught(grid: OccupancyGrid) -> None:
    plate = grid.occupied[50, 5:15, FLOOR_LAYERS : FLOOR_LAYERS + 20]  # y [0.25, 0.75], z [0, 1]
    assert plate.all()
    assert not grid.occupied[49, 5:15, FLOOR_LAYERS:].any()
    assert not grid.occupied[51, 5:15, FLOOR_LAYERS:].any()


def test_turned_box(grid: OccupancyGrid) -> None:
    # A 0.4 m cube turned 45 deg about z reaches 0.283 m from its axis along x and y.
    assert all(_occupied(grid, (0.5, 0.3, 1.5), (0.74, 0.3, 1.5), (0.5, 0.06, 1.4)))
    assert not any(_occupied(grid, (0.72, 0.52, 1.5), (0.3, 0.1, 1.5), (0.5, 0.3, 1.76)))


def test_ignored_body_is_free(grid: OccupancyGrid) -> None:
    assert not any(_occupied(grid, (0.5, 2.0, 0.5), (0.45, 1.95, 0.45)))


def test_only_the_floor_fills_an_empty_world() -> None:
    client = p.connect(p.DIRECT)
    try:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        p.createMultiBody(0.0, plane, physicsClientId=client)
        empty = occupancy_from_world(client, (-0.5, -0.5, -0.2), (0.5, 0.52, 0.5), 0.1)
    finally:
        p.disconnect(client)
    assert empty.shape == (10, 11, 7)  # 1.02 m of y takes 11 voxels
    assert empty.occupied[:, :, :2].all()
    assert not empty.occupied[:, :, 2:].any()


def test_open_meshes_occupy_their_surface_only() -> None:
    client = p.connect(p.DIRECT)
    try:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        p.createMultiBody(0.0, plane, physicsClientId=client)
        quads = (
            [[1.52, 0.5, 0.2], [1.52, 1.5, 0.2], [1.52, 1.5, 1.2], [1.52, 0.5, 1.2]],  # upright
            [[0.5, 2.0, 1.52], [1.5, 2.0, 1.52], [1.5, 2.8, 1.52], [0.5, 2.8, 1.52]],  # level
        )
        for vertices in quads:
            quad = p.createCollisionShape(
                p.GEOM_MESH, vertices=vertices, indices=[0, 1, 2, 0, 2, 3], physicsClientId=client
            )
            p.createMultiBody(0.0, quad, physicsClientId=client)
        sheets = occupancy_from_world(client, (0.0, 0.0, -0.1), (3.0, 3.0, 2.0), RES_M)
    finally:
        p.disconnect(client)
    above_floor = sheets.occupied[:, :, FLOOR_LAYERS:]
    assert above_floor[30, 10:30, 4:24].all()  # x [1.5, 1.55], y [0.5, 1.5], z [0.2, 1.2]
    assert above_floor[10:30, 40:56, 30].all()  # x [0.5, 1.5], y [2.0, 2.8], z [1.5, 1.55]
    assert above_floor.sum() == 20 * 20 + 20 * 16


def test_rays_grazing_turned_bars_leave_no_phantom_columns() -> None:
    # Vertical rays that graze a side of a thin turned bar see it from above only; that must
    # not read as a solid standing on the floor (a ray starting inside it).
    client = p.connect(p.DIRECT)
    try:
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        p.createMultiBody(0.0, plane, physicsClientId=client)
        rng = np.random.default_rng(0)
        for _ in range(200):
            x, y = rng.uniform(0.2, 2.8, 2)
            half = (rng.uniform(0.005, 0.15), rng.uniform(0.005, 0.02), 0.013)
            _box(client, (x, y, rng.uniform(1.0, 1.8)), half, yaw=rng.uniform(0.0, np.pi))
        bars = occupancy_from_world(client, (0.0, 0.0, -0.1), (3.0, 3.0, 2.0), RES_M)
    finally:
        p.disconnect(client)
    assert not bars.occupied[:, :, FLOOR_LAYERS : FLOOR_LAYERS + 19].any()  # z in [0, 0.95]
    assert bars.occupied[:, :, FLOOR_LAYERS + 20 :].sum() > 200


def test_bounds_under_the_floor_are_all_occupied(world: tuple[int, int]) -> None:
    under = occupancy_from_world(world[0], (0.0, 0.0, -0.5), (1.0, 1.0, -0.1), 0.1)
    assert under.occupied.all()


@pytest.mark.parametrize(
    ("lower", "upper", "resolution", "message"),
    [
        ((0.0, 0.0, 0.0), (1.0, 1.0), 0.1, "3-vectors"),
        ((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), 0.1, "below"),
        ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 0.0, "resolution_m"),
    ],
)
def test_bad_arguments_are_rejected(
    world: tuple[int, int],
    lower: tuple[float, ...],
    upper: tuple[float, ...],
    resolution: float,
    message: str,
) -> None:
    with pytest.raises(ValueError, match=message):
        occupancy_from_world(world[0], lower, upper, resolution)
